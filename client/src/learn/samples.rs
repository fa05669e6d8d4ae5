//! The sample log: every observed push appended as it arrives, so an interrupted learn
//! resumes where it stopped and loses nothing.

use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One observed push: which model it belongs to and the displacement in the object's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The model's key: an object id, or `class:NAME` when classes share samples.
    pub key: String,
    /// The object pushed.
    pub object: String,
    /// Primitive name (`push+x`, …).
    pub primitive: String,
    /// `[dx, dy, dθ]`.
    pub displacement: [f64; 3],
}

/// An append-only JSON-lines file of samples.
pub struct SampleLog {
    path: PathBuf,
    file: File,
}

/// Errors of the sample log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The log file.
        path: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A line is not a sample.
    #[error("{path} line {line}: {source}")]
    Parse {
        /// The log file.
        path: String,
        /// The line (1-based) that does not parse.
        line: usize,
        /// What went wrong.
        source: serde_json::Error,
    },
}

impl SampleLog {
    /// Opens (creating if needed) the log at `path` and returns the samples already in it. A
    /// last line cut short by an interruption is cut off the file, not fatal; any other bad
    /// line is an error, so nothing recorded is silently dropped.
    pub fn open(path: &Path) -> Result<(SampleLog, Vec<Sample>), LogError> {
        let name = path.display().to_string();
        let io = |source| LogError::Io {
            path: name.clone(),
            source,
        };
        let bytes = if path.exists() {
            std::fs::read(path).map_err(io)?
        } else {
            Vec::new()
        };
        let complete = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
        let mut samples = Vec::new();
        for (i, line) in bytes[..complete].split(|b| *b == b'\n').enumerate() {
            if line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let s = serde_json::from_slice(line).map_err(|source| LogError::Parse {
                path: name.clone(),
                line: i + 1,
                source,
            })?;
            samples.push(s);
        }
        let tail = &bytes[complete..];
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        let mut log = SampleLog {
            path: path.to_path_buf(),
            file,
        };
        if !tail.is_empty() {
            match serde_json::from_slice::<Sample>(tail) {
                // A whole sample missing only its newline.
                Ok(s) => {
                    log.file.write_all(b"\n").map_err(io)?;
                    samples.push(s);
                }
                // Half a line: the write it belonged to never finished.
                Err(_) => log.file.set_len(complete as u64).map_err(io)?,
            }
        }
        Ok((log, samples))
    }

    /// Appends one sample and flushes it to disk.
    pub fn append(&mut self, s: &Sample) -> Result<(), LogError> {
        let io = |source| LogError::Io {
            path: self.path.display().to_string(),
            source,
        };
        let mut line = serde_json::to_string(s).map_err(|e| LogError::Parse {
            path: self.path.display().to_string(),
            line: 0,
            source: e,
        })?;
        line.push('\n');
        self.file.write_all(line.as_bytes()).map_err(io)?;
        self.file.sync_data().map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(i: usize) -> Sample {
        Sample {
            key: "eraser".into(),
            object: "eraser".into(),
            primitive: "push+x".into(),
            displacement: [0.04 + i as f64 * 1e-4, 0.0, 0.001],
        }
    }

    #[test]
    fn reopening_returns_every_sample_and_survives_a_cut_line() {
        let dir = std::env::temp_dir().join(format!("taskspace-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("samples.jsonl");
        let _ = std::fs::remove_file(&path);
        {
            let (mut log, old) = SampleLog::open(&path).unwrap();
            assert!(old.is_empty());
            for i in 0..3 {
                log.append(&sample(i)).unwrap();
            }
        }
        // An interruption mid-write leaves half a line.
        std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(b"{\"key\":\"era")
            .unwrap();
        let (mut log, old) = SampleLog::open(&path).unwrap();
        assert_eq!(old, vec![sample(0), sample(1), sample(2)]);
        log.append(&sample(3)).unwrap();
        drop(log);
        let (_, again) = SampleLog::open(&path).unwrap();
        assert_eq!(again.len(), 4);
        assert_eq!(again[3], sample(3));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
