//! One way in for every command: [`open_scans`] opens a scan file by its first bytes
//! (LAS/LAZ, or MCAP with PointCloud2 messages) and yields its scans one at a time, so a
//! caller holds one scan, not the file. The rows of every scan are assembled by
//! [`crate::rows`], whatever the format.

use super::las::{read_las, LasScan};
use super::mcap::{McapReadOptions, McapReadStats, McapScan, McapScanReader};
use super::rows::{ReadOptions, RowProvenance};
use crate::scan::Scan;
use crate::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The formats a scan file can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanFormat {
    /// LAS or LAZ (`LASF` signature): one scan per file.
    Las,
    /// MCAP: one scan per PointCloud2 message on the selected topics.
    Mcap,
}

impl ScanFormat {
    /// The format of `path`, from its first 8 bytes: the MCAP magic means MCAP, anything
    /// else is read as LAS/LAZ (whose reader then names what is wrong). A file too short
    /// to hold the magic counts as MCAP when it is named `*.mcap`.
    ///
    /// Errors: `path` cannot be opened, or is not a regular file (a pipe or a device
    /// would be consumed by this look and could not be read again).
    pub fn sniff(path: &Path) -> Result<ScanFormat> {
        // Look before opening: opening a FIFO for reading blocks until a writer comes.
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        if !meta.is_file() {
            return Err(Error::format(
                path,
                "not a regular file (a pipe, socket or device): scans are read from files, \
                 so save it to a file first",
            ));
        }
        let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut magic = [0u8; 8];
        let is_mcap = match file.read_exact(&mut magic) {
            Ok(()) => magic == ::mcap::MAGIC,
            Err(_) => path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap")),
        };
        Ok(if is_mcap {
            ScanFormat::Mcap
        } else {
            ScanFormat::Las
        })
    }
}

/// How to open a scan file.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenOptions {
    /// Origin and row settings applied to every scan.
    pub read: ReadOptions,
    /// MCAP topics to read; empty = every topic whose schema is a PointCloud2.
    pub topics: Vec<String>,
    /// Largest decompressed MCAP chunk accepted, bytes.
    pub max_chunk_bytes: u64,
}

impl Default for OpenOptions {
    fn default() -> Self {
        let mcap = McapReadOptions::default();
        OpenOptions {
            read: mcap.scan,
            topics: mcap.topics,
            max_chunk_bytes: mcap.max_chunk_bytes,
        }
    }
}

impl OpenOptions {
    /// Options with these read settings and topics.
    pub fn new(read: ReadOptions, topics: &[String]) -> Self {
        OpenOptions {
            read,
            topics: topics.to_vec(),
            ..OpenOptions::default()
        }
    }

    fn mcap(&self) -> McapReadOptions {
        McapReadOptions {
            topics: self.topics.clone(),
            scan: self.read,
            max_chunk_bytes: self.max_chunk_bytes,
        }
    }
}

/// One scan of a file, with what its format tells about it.
#[derive(Debug, Clone)]
pub enum FileScan {
    /// The scan of a LAS/LAZ file, with its header summary.
    Las(Box<LasScan>),
    /// One PointCloud2 message of an MCAP file, with its topic, times and raw message.
    Mcap(Box<McapScan>),
}

impl FileScan {
    /// The scan, points relative to its origin.
    pub fn scan(&self) -> &Scan {
        match self {
            FileScan::Las(l) => &l.scan,
            FileScan::Mcap(m) => &m.cloud.scan,
        }
    }

    /// The scan, taken out.
    pub fn into_scan(self) -> Scan {
        match self {
            FileScan::Las(l) => l.scan,
            FileScan::Mcap(m) => m.cloud.scan,
        }
    }

    /// Where its rows come from.
    pub fn rows(&self) -> &RowProvenance {
        match self {
            FileScan::Las(l) => &l.rows,
            FileScan::Mcap(m) => &m.cloud.rows,
        }
    }

    /// Index of the scan in its file: 0 for LAS/LAZ, the index among the selected
    /// messages for MCAP.
    pub fn index(&self) -> usize {
        match self {
            FileScan::Las(_) => 0,
            FileScan::Mcap(m) => m.index,
        }
    }

    /// The MCAP topic, `None` for LAS/LAZ.
    pub fn topic(&self) -> Option<&str> {
        match self {
            FileScan::Las(_) => None,
            FileScan::Mcap(m) => Some(&m.topic),
        }
    }
}

/// The scans of one file, in file order (see [`open_scans`]).
pub struct ScanFile {
    path: PathBuf,
    inner: Inner,
}

enum Inner {
    Las { read: ReadOptions, done: bool },
    Mcap(Box<McapScanReader>),
}

impl std::fmt::Debug for ScanFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScanFile")
            .field("path", &self.path)
            .field("format", &self.format())
            .finish()
    }
}

impl ScanFile {
    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its format.
    pub fn format(&self) -> ScanFormat {
        match self.inner {
            Inner::Las { .. } => ScanFormat::Las,
            Inner::Mcap(_) => ScanFormat::Mcap,
        }
    }

    /// MCAP reading counts so far (final once the iterator is exhausted); `None` for
    /// LAS/LAZ.
    pub fn mcap_stats(&self) -> Option<&McapReadStats> {
        match &self.inner {
            Inner::Las { .. } => None,
            Inner::Mcap(r) => Some(r.stats()),
        }
    }
}

impl Iterator for ScanFile {
    type Item = Result<FileScan>;

    /// The next scan. After an error an MCAP file may go on (one bad message) or end
    /// (a file-level error); a LAS/LAZ file ends (the file is the scan).
    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.inner {
            Inner::Las { read, done } => {
                if std::mem::replace(done, true) {
                    return None;
                }
                Some(read_las(&self.path, read).map(|l| FileScan::Las(Box::new(l))))
            }
            Inner::Mcap(r) => r.next().map(|m| m.map(|m| FileScan::Mcap(Box::new(m)))),
        }
    }
}

/// Opens `path` by its first bytes ([`ScanFormat::sniff`]) and yields its scans.
///
/// Errors (naming the file): it cannot be opened, is not a regular file, or (MCAP) its
/// header cannot be read. Reading errors come with each scan.
pub fn open_scans(path: &Path, opts: &OpenOptions) -> Result<ScanFile> {
    let inner = match ScanFormat::sniff(path)? {
        ScanFormat::Las => Inner::Las {
            read: opts.read,
            done: false,
        },
        ScanFormat::Mcap => Inner::Mcap(Box::new(McapScanReader::open(path, &opts.mcap())?)),
    };
    Ok(ScanFile {
        path: path.to_path_buf(),
        inner,
    })
}

/// Scan `index` of `path` (0 for LAS/LAZ; the index among the selected messages for
/// MCAP).
///
/// Errors: those of [`open_scans`] and of reading, or the file has no such scan.
pub fn read_scan_at(path: &Path, index: usize, opts: &OpenOptions) -> Result<FileScan> {
    let mut file = open_scans(path, opts)?;
    let skip = match file.format() {
        ScanFormat::Las => 0,
        ScanFormat::Mcap => index,
    };
    match file.nth(skip) {
        Some(r) => r,
        None => Err(Error::format(path, format!("has no scan {index}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sniffs_by_content_not_name() {
        let d = tempfile::tempdir().unwrap();
        let mcap_named_las = d.path().join("drive.las");
        let mut bytes = ::mcap::MAGIC.to_vec();
        bytes.extend_from_slice(b"rest");
        std::fs::write(&mcap_named_las, &bytes).unwrap();
        assert_eq!(
            ScanFormat::sniff(&mcap_named_las).unwrap(),
            ScanFormat::Mcap
        );
        let las_named_mcap = d.path().join("scan.mcap");
        std::fs::write(&las_named_mcap, b"LASF and more bytes").unwrap();
        assert_eq!(ScanFormat::sniff(&las_named_mcap).unwrap(), ScanFormat::Las);
        let short = d.path().join("short.mcap");
        std::fs::write(&short, b"x").unwrap();
        assert_eq!(ScanFormat::sniff(&short).unwrap(), ScanFormat::Mcap);
        let e = ScanFormat::sniff(d.path()).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let missing = d.path().join("missing.laz");
        assert!(matches!(ScanFormat::sniff(&missing), Err(Error::Io { .. })));
    }

    #[test]
    fn las_file_is_one_scan() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("one.las");
        let scan = Scan::from_points(
            (0..40u32)
                .map(|c| crate::scan::Point::new(5.0, c as f32 * 0.01, 0.0, 0, c))
                .collect(),
            crate::scan::RowSource::Real,
        )
        .unwrap();
        crate::las::write_las(&path, &scan).unwrap();
        let mut file = open_scans(&path, &OpenOptions::default()).unwrap();
        assert_eq!(file.format(), ScanFormat::Las);
        let first = file.next().unwrap().unwrap();
        assert_eq!(
            (first.index(), first.topic(), first.rows()),
            (0, None, &RowProvenance::Recorded)
        );
        assert_eq!(first.scan().point_count(), 40);
        assert!(file.next().is_none());
        let e = read_scan_at(&d.path().join("none.las"), 0, &OpenOptions::default());
        assert!(matches!(e, Err(Error::Io { .. })));
    }
}
