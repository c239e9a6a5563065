//! The `*.truth.json` sidecar of simulated scans.

use crate::Truth;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use trunkline_io::atomic::{write_atomic, write_err};

/// `scans/normal.laz` → `scans/normal.truth.json`.
pub fn truth_path(scan_path: &Path) -> PathBuf {
    scan_path.with_extension("truth.json")
}

/// Writes the sidecar atomically (compact JSON).
pub fn write_truth(path: &Path, truth: &Truth) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer(&mut *w, truth).map_err(|e| Error::io(path, e.into()))?;
        w.write_all(b"\n").map_err(write_err(path))
    })
}

/// Reads a sidecar.
pub fn read_truth(path: &Path) -> Result<Truth> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_reader(std::io::BufReader::new(file))
        .map_err(|e| Error::format(path, format!("not a truth sidecar: {e}")))
}

/// The sidecar of `scan_path`, if it exists.
pub fn find_truth(scan_path: &Path) -> Result<Option<Truth>> {
    let p = truth_path(scan_path);
    if p.exists() {
        read_truth(&p).map(Some)
    } else {
        Ok(None)
    }
}
