//! The multi-view front for LAS/LAZ clouds without row/column: the file streamed once
//! into the points the stem pipeline can use, its ground model, and the view decision
//! (the occlusion test, or the mode forced). `extract` and `report` share it, so both
//! treat a registered plot or a SLAM submap the same way.

use crate::las::read_las_info;
use crate::las_points::{read_las_scale_offset, stream_las_points, PointBatch};
use crate::{Error, Result};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;
use trunkline_core::stems::{
    extract_stems_tiled, BandCloud, BandCollector, Dtm, HeightBand, Quantum, SpillStore,
    StemParams, StemRun, TileProgress, ViewEvidence, ViewMode,
};

/// A cloud read for the stem pipeline: the kept points and their ground model.
#[derive(Debug)]
pub struct BandRead {
    /// The points up to the stem band above the ground, relative to `origin_m`; `None`
    /// when they outgrew the memory budget and went to a temporary file
    /// ([`StemParams::read_memory_mib`]), which is gone once read.
    pub cloud: Option<BandCloud>,
    /// The ground model of the whole cloud.
    pub dtm: Dtm,
    /// The points of `cloud` in the stem pipeline's height band above `dtm`.
    pub band: HeightBand,
    /// Time to build the ground model, seconds.
    pub ground_s: f64,
    /// Height span of the file (header bounds), metres.
    pub height_span_m: f64,
    /// Origin the points are relative to, file coordinates, metres ([`working_origin`]).
    pub origin_m: [f64; 3],
    /// The origin asked for was replaced by the cloud's centre ([`working_origin`]).
    pub origin_moved: bool,
    /// Points written to the temporary file (0 when the cloud fitted the budget).
    pub spilled: u64,
}

/// The [`SpillStore`] of [`read_band`]: an unnamed temporary file in the system's
/// temporary folder (`TMPDIR`), made at the first write and deleted by the system when
/// it is closed, even when the process is killed.
#[derive(Debug, Default)]
pub struct TempFileStore {
    file: Option<std::fs::File>,
    len: u64,
}

impl TempFileStore {
    fn file(&mut self) -> Result<&mut std::fs::File> {
        if self.file.is_none() {
            let f = tempfile::tempfile().map_err(|e| Error::io(temp_folder(), e))?;
            self.file = Some(f);
        }
        self.file
            .as_mut()
            .ok_or_else(|| Error::Input("temporary file of kept points: none".into()))
    }
}

fn temp_folder() -> PathBuf {
    std::env::temp_dir().join("(temporary file of kept points)")
}

impl SpillStore for TempFileStore {
    fn append(&mut self, bytes: &[u8]) -> Result<u64> {
        let at = self.len;
        let file = self.file()?;
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.write_all(bytes))
            .map_err(|e| Error::io(temp_folder(), e))?;
        self.len += bytes.len() as u64;
        Ok(at)
    }

    fn read_at(&mut self, offset: u64, out: &mut [u8]) -> Result<()> {
        let file = self.file()?;
        file.seek(SeekFrom::Start(offset))
            .and_then(|_| file.read_exact(out))
            .map_err(|e| Error::io(temp_folder(), e))
    }
}

/// Height of the working origin above the lowest point of a geo-referenced cloud,
/// metres (about a scanner's, as a plot's origin usually is).
const WORKING_ORIGIN_HEIGHT_M: f64 = 1.5;

/// The origin the stem pipeline works relative to: `requested_m`, unless the cloud
/// (its header `bounds_m`: min x, y, z, max x, y, z) lies farther from it than points can
/// be held in the sensor frame — a geo-referenced plot read without `--origin`. A plot
/// has no sensor, so the centre of its bounds, 1.5 m above its lowest point, serves
/// instead; results are reported in the file's coordinates either way.
pub fn working_origin(requested_m: [f64; 3], bounds_m: [f64; 6]) -> [f64; 3] {
    let far = (0..3)
        .map(|k| {
            (bounds_m[k] - requested_m[k])
                .abs()
                .max((bounds_m[k + 3] - requested_m[k]).abs())
        })
        .fold(0.0, f64::max);
    if far <= crate::rows::MAX_OFFSET_M || !bounds_m.iter().all(|v| v.is_finite()) {
        return requested_m;
    }
    [
        (bounds_m[0] + bounds_m[3]) / 2.0,
        (bounds_m[1] + bounds_m[4]) / 2.0,
        bounds_m[2] + WORKING_ORIGIN_HEIGHT_M,
    ]
}

/// What a cloud without rows goes through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViewDecision {
    /// The stem pipeline: the occlusion test found it multi-view (`Some`), or the mode
    /// forces it (`None`).
    Multiview(Option<ViewEvidence>),
    /// Virtual rows: the occlusion test found one viewpoint.
    SingleView(ViewEvidence),
    /// Virtual rows: no point lies in the test's height band, so there is no evidence
    /// (a thin slice of a cloud).
    NoEvidence,
}

impl ViewDecision {
    /// Whether the stem pipeline runs.
    pub fn is_multiview(&self) -> bool {
        matches!(self, ViewDecision::Multiview(_))
    }
}

/// Whether `path` is a candidate for the stem pipeline under `mode`: a LAS/LAZ file
/// without row/column dimensions (or any LAS/LAZ file when multi-view is forced).
///
/// Errors: the header cannot be read.
pub fn wants_band(path: &Path, mode: ViewMode) -> Result<bool> {
    if mode == ViewMode::SingleView {
        return Ok(false);
    }
    let header = read_las_info(path)?;
    Ok(!header.has_rows || mode == ViewMode::Multiview)
}

/// Hands a batch of [`stream_las_points`] to `collector`, whose quantum must be the
/// file's scale and offset, less the origin (the file's integers are then stored as they
/// are); returns the points in the batch.
pub fn collect_batch(collector: &mut BandCollector, batch: PointBatch<'_>) -> usize {
    match batch {
        PointBatch::Meters(points) => {
            collector.extend(points);
            points.len()
        }
        PointBatch::Integers(points) => {
            collector.extend_quantized(points);
            points.len()
        }
    }
}

/// Streams `path` once (LAZ chunks decoded in parallel) into the points the stem
/// pipeline can use, kept as the file's integers relative to the
/// [`working_origin`] for `origin_m`, and builds the ground model. `on_points` hears of
/// each decoded batch (its size). Kept points beyond `read_memory_mib` go through a
/// temporary file; then, unless `keep_points` (the caller wants points in memory
/// afterwards: [`BandRead::kept_cloud`]), the height band does too, and the run holds
/// no point list that grows with the plot.
///
/// Errors: the file cannot be read, its points are not finite, the parameters are
/// invalid, the ground grid would be too large, or a temporary file fails.
pub fn read_band(
    path: &Path,
    origin_m: [f64; 3],
    p: &StemParams,
    keep_points: bool,
    on_points: &mut (dyn FnMut(u64) + Send),
) -> Result<BandRead> {
    let header = read_las_info(path)?;
    let b = header.bounds_m;
    let requested_m = origin_m;
    let origin_m = working_origin(requested_m, b);
    let anchor = [b[0] - origin_m[0], b[1] - origin_m[1], b[2] - origin_m[2]];
    let (scale_m, offset_m) = read_las_scale_offset(path)?;
    let quantum = Quantum {
        scale_m,
        offset_m,
        shift_m: origin_m,
    };
    let budget_bytes = u64::from(p.read_memory_mib) << 20;
    let mut collector = BandCollector::new(p, anchor, Some(quantum))?
        .with_spill(budget_bytes, Box::<TempFileStore>::default());
    stream_las_points(path, origin_m, true, &mut |batch| {
        on_points(collect_batch(&mut collector, batch) as u64);
        collector.check_budget()
    })?;
    if collector.spilled() > 0 {
        // The rest goes too: the ground model and the height band read blocks.
        collector.spill_all()?;
        give_back_freed_memory();
    }
    let spilled = collector.spilled();
    let cloud = collector.finish();
    let t = Instant::now();
    let dtm = cloud.dtm(p)?;
    let ground_s = t.elapsed().as_secs_f64();
    let band = if keep_points {
        HeightBand::new(&cloud, &dtm, p)?
    } else {
        HeightBand::new_spilled(&cloud, &dtm, p, Box::<TempFileStore>::default())?
    };
    Ok(BandRead {
        cloud: (!cloud.is_spilled()).then_some(cloud),
        spilled,
        dtm,
        band,
        ground_s,
        height_span_m: b[5] - b[2],
        origin_m,
        origin_moved: origin_m != requested_m,
    })
}

/// Hands the pages of the freed point lists back to the system: the allocator keeps
/// them otherwise (they lie between blocks still in use), and the stages after the
/// reading would add their memory on top.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn give_back_freed_memory() {
    // SAFETY: malloc_trim only releases free memory (under the allocator's lock).
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn give_back_freed_memory() {}

impl BandRead {
    /// The kept points in memory: the whole kept cloud, or the height band's points when
    /// the kept cloud went to a temporary file; `None` when the band did too (read
    /// without `keep_points`).
    pub fn kept_cloud(&self) -> Option<&BandCloud> {
        self.cloud.as_ref().or_else(|| self.band.cloud())
    }

    /// The view decision under `mode` ([`ViewMode::Auto`] runs the occlusion test).
    ///
    /// Errors: the temporary file of the band fails.
    pub fn decide(&self, mode: ViewMode, p: &StemParams) -> Result<ViewDecision> {
        Ok(match mode {
            ViewMode::Multiview => ViewDecision::Multiview(None),
            _ => {
                let e = self.band.detect_multiview(p)?;
                if e.points == 0 {
                    ViewDecision::NoEvidence
                } else if e.multiview {
                    ViewDecision::Multiview(Some(e))
                } else {
                    ViewDecision::SingleView(e)
                }
            }
        })
    }

    /// The stem pipeline on the kept points, tile by tile (in parallel); `progress`
    /// hears of each finished tile.
    ///
    /// Errors: invalid parameters, too many tiles, the temporary file of the band fails.
    pub fn stems(&self, p: &StemParams, progress: TileProgress<'_>) -> Result<StemRun> {
        extract_stems_tiled(&self.band, self.dtm.clone(), self.ground_s, p, progress)
    }
}
