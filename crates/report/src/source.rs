//! Report inputs: files and folders → scan sources that yield one scan at a time.
//!
//! A folder contributes its `*.las`, `*.laz` and `*.mcap` files and those of its direct
//! subfolders (one level); `*.truth.json` sidecars are read with their scan, other files
//! are ignored. A folder without any scan file is an [`InputProblem`], as is a path that
//! does not exist. A file named explicitly is taken whatever its extension (reading it
//! then says what is wrong).
//!
//! A [`ScanSource`] yields the scans of one input, opened by its first bytes whatever its
//! name: one for LAS/LAZ, one per message for MCAP (streamed one message at a time).

use crate::io::multiview::{read_band, wants_band, BandRead};
use crate::io::{open_scans, FileScan, OpenOptions, ReadOptions, ScanFile, ScanFormat};
use crate::params::Params;
use crate::scan::Scan;
use crate::sim::Truth;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;
use trunkline_core::stems::StemRun;

/// Extensions of scan files found in folders (lower case).
pub const SCAN_EXTENSIONS: [&str; 3] = ["las", "laz", "mcap"];

/// An input that gave no scan to process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputProblem {
    /// The input path.
    pub path: PathBuf,
    /// What is wrong, in words.
    pub message: String,
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

fn is_scan_file(path: &Path) -> bool {
    extension(path).is_some_and(|e| SCAN_EXTENSIONS.contains(&e.as_str()))
}

/// Scan files of `dir` (sorted), recursing `depth` more levels; counts other files and
/// lists the scan-named entries that are not regular files (a FIFO would block the run).
fn scan_folder(
    dir: &Path,
    depth: u32,
    out: &mut Vec<PathBuf>,
    other: &mut usize,
    not_regular: &mut Vec<PathBuf>,
) -> Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .map(|e| e.map(|e| e.path()).map_err(|err| Error::io(dir, err)))
        .collect::<Result<_>>()?;
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if depth > 0 {
                scan_folder(&p, depth - 1, out, other, not_regular)?;
            }
        } else if is_scan_file(&p) {
            if p.is_file() {
                out.push(p);
            } else {
                not_regular.push(p);
            }
        } else if !p.to_string_lossy().ends_with(".truth.json") {
            *other += 1;
        }
    }
    Ok(())
}

/// Expands files and folders into scan files, in order, and lists the inputs that gave
/// nothing (missing path, unreadable or scan-less folder).
pub fn collect_inputs(inputs: &[PathBuf]) -> (Vec<PathBuf>, Vec<InputProblem>) {
    let mut files = Vec::new();
    let mut problems = Vec::new();
    for input in inputs {
        let problem = |message: String| InputProblem {
            path: input.clone(),
            message,
        };
        match std::fs::metadata(input) {
            Err(e) => problems.push(problem(e.to_string())),
            Ok(m) if m.is_dir() => {
                let (mut found, mut other, mut not_regular) = (Vec::new(), 0usize, Vec::new());
                let listed = scan_folder(input, 1, &mut found, &mut other, &mut not_regular);
                for p in not_regular {
                    problems.push(InputProblem {
                        path: p,
                        message: "not a regular file (a FIFO, socket or device): skipped"
                            .to_string(),
                    });
                }
                match listed {
                    Err(e) => problems.push(problem(e.to_string())),
                    Ok(()) if found.is_empty() => problems.push(problem(if other == 0 {
                        "empty folder: no .las, .laz or .mcap file".to_string()
                    } else {
                        format!("no .las, .laz or .mcap file in the folder ({other} other files ignored)")
                    })),
                    Ok(()) => files.extend(found),
                }
            }
            Ok(_) => files.push(input.clone()),
        }
    }
    (files, problems)
}

/// One scan from a source.
#[derive(Debug)]
pub struct ScanItem {
    /// Index within the source.
    pub index: usize,
    /// The MCAP topic it came from (`None` for LAS/LAZ).
    pub topic: Option<String>,
    /// The scan, points relative to its origin.
    pub scan: Scan,
    /// The simulated truth, when a sidecar is beside the file.
    pub truth: Option<Truth>,
    /// Time to read and decode it, seconds.
    pub read_s: f64,
}

/// The scans of one input, one at a time (so a worker never holds more than one).
pub trait ScanSource: Send {
    /// The input path as shown in reports.
    fn name(&self) -> &str;
    /// The next scan, `None` at the end. After an error the source may go on (MCAP: a
    /// bad message) or end (LAS: the file is the scan).
    fn next_scan(&mut self) -> Option<Result<ScanItem>>;
}

/// The scans of one file opened by [`open_scans`], with the simulated truth of a LAS/LAZ
/// file when a sidecar is beside it.
struct FileSource {
    name: String,
    file: ScanFile,
}

impl ScanSource for FileSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn next_scan(&mut self) -> Option<Result<ScanItem>> {
        let t0 = Instant::now();
        let item = self.file.next()?;
        let read = (|| {
            let scan = item?;
            let truth = match scan {
                FileScan::Las(_) => crate::sim::truth_file::find_truth(self.file.path())?,
                FileScan::Mcap(_) => None,
            };
            Ok(ScanItem {
                index: scan.index(),
                topic: scan.topic().map(str::to_string),
                scan: scan.into_scan(),
                truth,
                read_s: t0.elapsed().as_secs_f64(),
            })
        })();
        Some(read)
    }
}

/// A multi-view cloud read and run through the stem pipeline ([`open_plot`]).
#[derive(Debug)]
pub struct PlotRun {
    /// The kept points and the ground model.
    pub band: BandRead,
    /// The stems.
    pub run: StemRun,
    /// Time to read the file and build the ground model, seconds.
    pub read_s: f64,
    /// Time of the occlusion test and the stem pipeline, seconds.
    pub extract_s: f64,
}

/// Runs a LAS/LAZ cloud without row/column through the stem pipeline when it is
/// multi-view (the occlusion test, or `params.stems.view` forcing it), as `extract`
/// does; `None` for every other input (MCAP, recorded rows, a single view), which the
/// row pipeline reads ([`open_source`]).
///
/// Errors: the file cannot be read, or the stem pipeline fails on it.
pub fn open_plot(path: &Path, read: &ReadOptions, params: &Params) -> Result<Option<PlotRun>> {
    let p = &params.stems;
    if ScanFormat::sniff(path)? != ScanFormat::Las || !wants_band(path, p.view)? {
        return Ok(None);
    }
    let t0 = Instant::now();
    let band = read_band(path, read.origin_m, p, true, &mut |_| {})?;
    let read_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    if !band.decide(p.view, p)?.is_multiview() {
        return Ok(None);
    }
    let run = band.stems(p, &|_, _| {})?;
    Ok(Some(PlotRun {
        band,
        run,
        read_s,
        extract_s: t1.elapsed().as_secs_f64(),
    }))
}

/// Opens the scans of one file, by its first bytes ([`open_scans`]). LAS/LAZ is read on
/// the first call; MCAP is streamed one message at a time, and a bad message is one
/// failure while the file goes on.
pub fn open_source(path: &Path, options: &ReadOptions) -> Result<Box<dyn ScanSource>> {
    Ok(Box::new(FileSource {
        name: path.display().to_string(),
        file: open_scans(path, &OpenOptions::new(*options, &[]))?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_and_problems() {
        let d = tempfile::tempdir().unwrap();
        let empty = d.path().join("empty");
        let junk = d.path().join("junk");
        let good = d.path().join("good");
        for f in [&empty, &junk, &good, &good.join("sub")] {
            std::fs::create_dir(f).unwrap();
        }
        std::fs::write(junk.join("notes.txt"), "x").unwrap();
        std::fs::write(good.join("b.LAZ"), "x").unwrap();
        std::fs::write(good.join("a.las"), "x").unwrap();
        std::fs::write(good.join("a.truth.json"), "x").unwrap();
        std::fs::write(good.join("sub").join("c.mcap"), "x").unwrap();
        let inputs = [empty, junk, good.clone(), d.path().join("missing.laz")];
        let (files, problems) = collect_inputs(&inputs);
        assert_eq!(
            files,
            vec![
                good.join("a.las"),
                good.join("b.LAZ"),
                good.join("sub/c.mcap")
            ]
        );
        assert_eq!(problems.len(), 3);
        assert!(problems[0].message.contains("empty folder"));
        assert!(problems[1].message.contains("1 other files ignored"));
        // A one-byte "MCAP" file: opening or the first read is a clear error naming it.
        let err = match open_source(&good.join("sub/c.mcap"), &ReadOptions::default()) {
            Err(e) => e.to_string(),
            Ok(mut src) => src.next_scan().unwrap().err().unwrap().to_string(),
        };
        assert!(err.contains("c.mcap"), "{err}");
    }
}
