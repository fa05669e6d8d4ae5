//! Output paths checked before the work that fills them, so a typo in `--out` fails in
//! milliseconds rather than after the whole budget; and the JSON readers' one tolerance, a
//! leading UTF-8 byte-order mark.

use std::fs::OpenOptions;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

/// An output path that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The path names a directory where a file is to go.
    #[error("cannot write {path}: it is a directory")]
    IsDirectory {
        /// The output path.
        path: PathBuf,
    },
    /// The folder the file would go in does not exist (or is not a folder).
    #[error("cannot write {path}: {dir} is not an existing directory")]
    NoDirectory {
        /// The output path.
        path: PathBuf,
        /// Its parent.
        dir: PathBuf,
    },
    /// Creating, opening or removing failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path that failed.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
}

/// The folder `path` goes in (`.` for a bare file name).
fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks that the file `path` can be written, without touching an existing file's content: an
/// existing file is opened for appending (nothing appended); a missing one is created empty and
/// removed again. With `create_parent`, missing folders above it are created first (as the
/// command would create them anyway); without, its folder must exist.
pub fn check_file(path: &Path, create_parent: bool) -> Result<(), OutputError> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| OutputError::Io { path: p, source }
    };
    if path.is_dir() {
        return Err(OutputError::IsDirectory {
            path: path.to_path_buf(),
        });
    }
    let dir = parent_of(path);
    if create_parent {
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    } else if !dir.is_dir() {
        return Err(OutputError::NoDirectory {
            path: path.to_path_buf(),
            dir,
        });
    }
    match OpenOptions::new().write(true).create_new(true).open(path) {
        Ok(_) => std::fs::remove_file(path).map_err(io(path)),
        Err(e) if e.kind() == ErrorKind::AlreadyExists => OpenOptions::new()
            .append(true)
            .open(path)
            .map(drop)
            .map_err(io(path)),
        Err(e) => Err(io(path)(e)),
    }
}

/// Checks that the folder `dir` (created if missing) can take the files named `files`.
pub fn check_dir(dir: &Path, files: &[&str]) -> Result<(), OutputError> {
    if dir.exists() && !dir.is_dir() {
        return Err(OutputError::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::new(ErrorKind::AlreadyExists, "it is not a directory"),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    files
        .iter()
        .try_for_each(|f| check_file(&dir.join(f), false))
}

/// `text` without a leading UTF-8 byte-order mark (which some Windows editors write and JSON
/// parsers refuse as "expected value at line 1 column 1").
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// `bytes` without a leading UTF-8 byte-order mark.
pub fn strip_bom_bytes(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_existing_file_is_checked_without_losing_its_content() {
        let dir = std::env::temp_dir().join(format!("taskspace-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let kept = dir.join("kept.json");
        std::fs::write(&kept, "{}").unwrap();
        check_file(&kept, false).unwrap();
        assert_eq!(std::fs::read_to_string(&kept).unwrap(), "{}");
        let fresh = dir.join("fresh.json");
        check_file(&fresh, false).unwrap();
        assert!(!fresh.exists(), "the probe is removed");
        let e = check_file(&dir.join("missing/x.json"), false).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
        check_file(&dir.join("made/x.json"), true).unwrap();
        assert!(dir.join("made").is_dir());
        let e = check_file(&dir, false).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_byte_order_mark_is_dropped() {
        assert_eq!(strip_bom("\u{feff}{}"), "{}");
        assert_eq!(strip_bom("{}"), "{}");
        assert_eq!(strip_bom_bytes(b"\xef\xbb\xbf{}"), b"{}");
    }
}
