//! Inputs must be regular files: the readers seek (LAS/LAZ headers, chunk tables) and the
//! format is sniffed before the file is opened for reading, so a FIFO would be read twice
//! and block the second time.

use crate::{Error, Result};
use std::path::Path;

/// Errors unless `path` (symlinks followed) is a regular file: a FIFO, socket or device
/// is refused with a message saying how to read it; a folder says it is one, an empty
/// file that it is empty. Never
/// opens `path` (opening a FIFO blocks until a writer comes).
pub fn require_regular_file(path: &Path) -> Result<()> {
    let m = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if m.is_file() {
        if m.len() == 0 {
            return Err(Error::format(path, "file is empty (0 bytes)"));
        }
        return Ok(());
    }
    if m.is_dir() {
        return Err(Error::format(path, "is a folder, expected a scan file"));
    }
    Err(Error::format(
        path,
        "is not a regular file (a FIFO, socket or device): scans are read with seeks; \
         save the stream to a file first",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_pass_folders_and_fifos_do_not() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("a.las");
        std::fs::write(&f, b"x").unwrap();
        assert!(require_regular_file(&f).is_ok());
        std::fs::write(&f, b"").unwrap();
        let e = require_regular_file(&f).unwrap_err().to_string();
        assert!(e.contains("file is empty"), "{e}");
        let e = require_regular_file(dir.path()).unwrap_err().to_string();
        assert!(e.contains("folder"), "{e}");
        assert!(require_regular_file(&dir.path().join("missing")).is_err());
        let fifo = dir.path().join("p.las");
        if std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success())
        {
            let e = require_regular_file(&fifo).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
    }
}
