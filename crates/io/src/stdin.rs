//! `-` as an input file: standard input copied into a temporary file (LAS/LAZ readers
//! seek, MCAP readers read the summary at the end), removed when dropped or when the
//! process is interrupted ([`super::atomic::remove_pending`]).

use crate::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Standard input, held in a temporary file.
#[derive(Debug)]
pub struct StdinInput {
    tmp: tempfile::NamedTempFile,
    bytes: u64,
}

impl StdinInput {
    /// Copies `from` (standard input) into a temporary file in the system's temporary
    /// folder, named `trunkline-stdin-XXXXXX`.
    ///
    /// Errors: nothing to read (an empty standard input), or the copy failed.
    pub fn read_from(from: &mut dyn Read) -> Result<Self> {
        let what = Path::new("standard input");
        let mut tmp = tempfile::Builder::new()
            .prefix("trunkline-stdin-")
            .tempfile()
            .map_err(|e| Error::io(what, e))?;
        super::atomic::track_pending(tmp.path());
        let bytes = std::io::copy(from, tmp.as_file_mut()).map_err(|e| Error::io(what, e))?;
        let input = StdinInput { tmp, bytes };
        if input.bytes == 0 {
            return Err(Error::Usage(
                "standard input (`-`) is empty: pipe a LAS/LAZ or MCAP file into it, e.g. \
                 `cat scan.laz | trunkline extract -`"
                    .into(),
            ));
        }
        Ok(input)
    }

    /// Where the copy is.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Bytes read.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}

impl Drop for StdinInput {
    fn drop(&mut self) {
        super::atomic::untrack_pending(self.tmp.path());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_and_refuses_empty_input() {
        let s = StdinInput::read_from(&mut &b"LASF and more"[..]).unwrap();
        assert_eq!(std::fs::read(s.path()).unwrap(), b"LASF and more");
        assert_eq!(s.bytes(), 13);
        let p = s.path().to_path_buf();
        drop(s);
        assert!(!p.exists());
        let e = StdinInput::read_from(&mut &b""[..]).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
    }
}
