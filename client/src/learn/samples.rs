//! The sample log: every observed push appended as it arrives, so an interrupted learn
//! resumes where it stopped and loses nothing.
//!
//! A log begins with a header naming the scene it was learned on and a fingerprint of that
//! scene's movable objects (ids, classes, shapes, physics); logs written before the header
//! existed are still read. On resume every line is checked against the scene being learned
//! ([`LogScene::check`]), and the first line that fails refuses the whole log, by its line
//! number — a log of another scene (header or object ids) says so — rather than mixing scenes
//! or dropping samples: the user moves the log away or learns into another `--out`.

use crate::output::strip_bom_bytes;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use taskspace_core::Primitive;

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

/// The format named in a log's header.
pub const LOG_FORMAT: &str = "taskspace-samples/1";

/// A log's first line: the scene its samples belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// [`LOG_FORMAT`].
    pub format: String,
    /// The scenario's name.
    pub scene: String,
    /// [`LogScene::fingerprint`] of the scene.
    pub fingerprint: String,
}

/// What a log's samples must agree with: the scene being learned.
#[derive(Clone, Debug)]
pub struct LogScene {
    name: String,
    fingerprint: String,
    /// Movable object id → class.
    classes: BTreeMap<String, String>,
    /// The longest plausible move of one push: the table's diagonal (m).
    max_move: f64,
}

/// The largest plausible turn of one push (rad): displacements are wrapped to [−π, π).
pub const MAX_TURN: f64 = std::f64::consts::PI;

impl LogScene {
    /// The checks for `scenario`.
    pub fn of(scenario: &Scenario) -> LogScene {
        let t = scenario.table;
        let mut movable: Vec<_> = scenario.objects.iter().filter(|o| o.movable).collect();
        movable.sort_by(|a, b| a.id.cmp(&b.id));
        let described: Vec<_> = movable
            .iter()
            .map(|o| (&o.id, &o.class, &o.shape, &o.physics))
            .collect();
        let text = serde_json::to_string(&described).unwrap_or_default();
        LogScene {
            name: scenario.name.clone(),
            fingerprint: format!("{:016x}", fnv1a(text.as_bytes())),
            classes: movable
                .iter()
                .map(|o| (o.id.clone(), o.class.clone()))
                .collect(),
            max_move: (t.x_max - t.x_min).hypot(t.y_max - t.y_min),
        }
    }

    /// A stable hash of the movable objects' ids, classes, shapes and physics — what the
    /// models depend on (not the poses).
    pub fn fingerprint(&self) -> &str {
        &self.fingerprint
    }

    /// The header a new log of this scene begins with.
    pub fn header(&self) -> Header {
        Header {
            format: LOG_FORMAT.into(),
            scene: self.name.clone(),
            fingerprint: self.fingerprint.clone(),
        }
    }

    /// The class of movable object `id`, if the scene has it.
    pub fn class_of(&self, id: &str) -> Option<&str> {
        self.classes.get(id).map(String::as_str)
    }

    /// Why `s` cannot be a sample of this scene, if it cannot: its object must be a movable
    /// object of the scene, its key that object's id or `class:` its class, its primitive one
    /// of the six, its displacement finite, moving at most the table's diagonal and turning at
    /// most [`MAX_TURN`].
    pub fn check(&self, s: &Sample) -> Result<(), String> {
        let Some(class) = self.class_of(&s.object) else {
            return Err(format!(
                "object {:?} is not a movable object of scene {:?}: the log belongs to another scene",
                s.object, self.name
            ));
        };
        if s.key != s.object && s.key != format!("class:{class}") {
            return Err(format!(
                "key {:?} is neither the object {:?} nor its class \"class:{class}\"",
                s.key, s.object
            ));
        }
        if Primitive::from_name(&s.primitive).is_none() {
            let known: Vec<_> = Primitive::ALL.iter().map(|p| p.name()).collect();
            return Err(format!(
                "unknown primitive {:?} (one of {})",
                s.primitive,
                known.join(", ")
            ));
        }
        let [dx, dy, dtheta] = s.displacement;
        if !(dx.is_finite() && dy.is_finite() && dtheta.is_finite()) {
            return Err(format!("displacement {:?} is not finite", s.displacement));
        }
        let moved = dx.hypot(dy);
        if moved > self.max_move {
            return Err(format!(
                "displacement {:?} moves {moved:e} m, more than the table's diagonal ({:.3} m)",
                s.displacement, self.max_move
            ));
        }
        if dtheta.abs() > MAX_TURN {
            return Err(format!(
                "displacement {:?} turns {dtheta:e} rad, more than pi",
                s.displacement
            ));
        }
        Ok(())
    }
}

/// FNV-1a, 64 bits: a hash that stays the same across builds and platforms.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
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
    /// A line is a sample, but not one of this scene (or not a plausible one).
    #[error("{path} line {line}: {reason}; move the log away or learn into another --out")]
    Refused {
        /// The log file.
        path: String,
        /// The line (1-based).
        line: usize,
        /// Why.
        reason: String,
    },
}

/// One line of a log.
enum Line {
    Header(Header),
    Sample(Sample),
}

/// Parses one line; the first line of a log may be its header.
fn parse_line(bytes: &[u8], first: bool) -> Result<Line, serde_json::Error> {
    if first && let Ok(h) = serde_json::from_slice::<Header>(bytes) {
        return Ok(Line::Header(h));
    }
    serde_json::from_slice(bytes).map(Line::Sample)
}

impl SampleLog {
    /// Opens (creating if needed, with its header) the log at `path` and returns the samples
    /// already in it, each checked against `scene` ([`LogScene::check`]). A last line cut short
    /// by an interruption is cut off the file, not fatal; any other bad line, a header of
    /// another scene, or a sample that fails the check is an error naming its line, so nothing
    /// recorded is silently dropped and no two scenes mix.
    pub fn open(path: &Path, scene: &LogScene) -> Result<(SampleLog, Vec<Sample>), LogError> {
        let name = path.display().to_string();
        let io = |source| LogError::Io {
            path: name.clone(),
            source,
        };
        let raw = if path.exists() {
            std::fs::read(path).map_err(io)?
        } else {
            Vec::new()
        };
        let bytes = strip_bom_bytes(&raw);
        let bom = raw.len() - bytes.len();
        let complete = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
        let mut samples = read_lines(&name, &bytes[..complete], scene)?;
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
        let kept = match parse_line(tail, complete == 0) {
            _ if tail.is_empty() => complete,
            // A whole sample missing only its newline.
            Ok(Line::Sample(s)) => {
                let line = bytes[..complete].split(|b| *b == b'\n').count();
                checked(&name, line, scene, &s)?;
                log.file.write_all(b"\n").map_err(io)?;
                samples.push(s);
                bytes.len()
            }
            // Half a line: the write it belonged to never finished.
            _ => {
                log.file.set_len((bom + complete) as u64).map_err(io)?;
                complete
            }
        };
        if kept == 0 {
            log.write_line(&serde_json::to_string(&scene.header()).unwrap_or_default())?;
        }
        Ok((log, samples))
    }

    /// Appends one sample and flushes it to disk.
    pub fn append(&mut self, s: &Sample) -> Result<(), LogError> {
        let line = serde_json::to_string(s).map_err(|e| LogError::Parse {
            path: self.path.display().to_string(),
            line: 0,
            source: e,
        })?;
        self.write_line(&line)
    }

    /// Appends `line` and a newline, synced to disk.
    fn write_line(&mut self, line: &str) -> Result<(), LogError> {
        let io = |source| LogError::Io {
            path: self.path.display().to_string(),
            source,
        };
        let mut line = line.to_string();
        line.push('\n');
        self.file.write_all(line.as_bytes()).map_err(io)?;
        self.file.sync_data().map_err(io)
    }
}

/// `s` of line `line` if it passes `scene`'s check, else the refusal.
fn checked(path: &str, line: usize, scene: &LogScene, s: &Sample) -> Result<(), LogError> {
    scene.check(s).map_err(|reason| LogError::Refused {
        path: path.to_string(),
        line,
        reason,
    })
}

/// The samples of the complete lines `bytes`, checked against `scene`; a header, if any, must
/// be the first line and name this scene's fingerprint.
fn read_lines(path: &str, bytes: &[u8], scene: &LogScene) -> Result<Vec<Sample>, LogError> {
    let mut samples = Vec::new();
    let mut first = true;
    for (i, line) in bytes.split(|b| *b == b'\n').enumerate() {
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let parsed = parse_line(line, first).map_err(|source| LogError::Parse {
            path: path.to_string(),
            line: i + 1,
            source,
        })?;
        first = false;
        match parsed {
            Line::Header(h) => check_header(path, i + 1, &h, scene)?,
            Line::Sample(s) => {
                checked(path, i + 1, scene, &s)?;
                samples.push(s);
            }
        }
    }
    Ok(samples)
}

/// A header must name [`LOG_FORMAT`] and this scene's fingerprint.
fn check_header(path: &str, line: usize, h: &Header, scene: &LogScene) -> Result<(), LogError> {
    let reason = if h.format != LOG_FORMAT {
        format!("format {:?} is not {LOG_FORMAT}", h.format)
    } else if h.fingerprint != scene.fingerprint {
        format!(
            "the log belongs to another scene: {:?} (objects {}), not {:?} (objects {})",
            h.scene, h.fingerprint, scene.name, scene.fingerprint
        )
    } else {
        return Ok(());
    };
    Err(LogError::Refused {
        path: path.to_string(),
        line,
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.json"));
        Scenario::load(&path).unwrap()
    }

    fn sample(i: usize) -> Sample {
        Sample {
            key: "eraser".into(),
            object: "eraser".into(),
            primitive: "push+x".into(),
            displacement: [0.04 + i as f64 * 1e-4, 0.0, 0.001],
        }
    }

    /// A fresh log file in a folder of its own.
    fn fresh(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("taskspace-log-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("samples.jsonl")
    }

    fn line(s: &Sample) -> String {
        serde_json::to_string(s).unwrap() + "\n"
    }

    #[test]
    fn reopening_returns_every_sample_and_survives_a_cut_line() {
        let scene = LogScene::of(&scenario("clean"));
        let path = fresh("cut");
        {
            let (mut log, old) = SampleLog::open(&path, &scene).unwrap();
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
        let (mut log, old) = SampleLog::open(&path, &scene).unwrap();
        assert_eq!(old, vec![sample(0), sample(1), sample(2)]);
        log.append(&sample(3)).unwrap();
        drop(log);
        let (_, again) = SampleLog::open(&path, &scene).unwrap();
        assert_eq!(again.len(), 4);
        assert_eq!(again[3], sample(3));
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("{\"format\":\"taskspace-samples/1\""),
            "{text}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn a_log_of_another_scene_is_refused_by_its_header() {
        let path = fresh("other");
        drop(SampleLog::open(&path, &LogScene::of(&scenario("clean"))).unwrap());
        let e = SampleLog::open(&path, &LogScene::of(&scenario("tset3")))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("another scene") && e.contains("\"clean\""),
            "{e}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn an_old_log_without_a_header_is_read_and_its_samples_checked() {
        let scene = LogScene::of(&scenario("clean"));
        let path = fresh("legacy");
        // A BOM, two good samples of the old format (no header).
        let good = format!("\u{feff}{}{}", line(&sample(0)), line(&sample(1)));
        std::fs::write(&path, &good).unwrap();
        let (_, old) = SampleLog::open(&path, &scene).unwrap();
        assert_eq!(old, vec![sample(0), sample(1)]);
        let bad = |s: Sample| {
            std::fs::write(&path, format!("{good}{}", line(&s))).unwrap();
            let e = SampleLog::open(&path, &scene).err().unwrap().to_string();
            assert!(e.contains("line 3"), "{e}");
            assert_eq!(
                std::fs::read_to_string(&path).unwrap(),
                format!("{good}{}", line(&s)),
                "a refused log is left as it was"
            );
            e
        };
        let other = Sample {
            key: "plate-1".into(),
            object: "plate-1".into(),
            ..sample(2)
        };
        assert!(bad(other).contains("another scene"));
        let push_z = Sample {
            primitive: "push+z".into(),
            ..sample(2)
        };
        assert!(bad(push_z).contains("unknown primitive \"push+z\""));
        let far = Sample {
            displacement: [1e300, 0.0, 0.0],
            ..sample(2)
        };
        assert!(bad(far).contains("diagonal"));
        let spun = Sample {
            displacement: [0.0, 0.0, 7.0],
            ..sample(2)
        };
        assert!(bad(spun).contains("turns"));
        let wrong_key = Sample {
            key: "class:plate".into(),
            ..sample(2)
        };
        assert!(bad(wrong_key).contains("neither"));
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}
