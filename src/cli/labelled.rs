//! `trunkline extract SCAN --labelled-out FILE.laz`: the scan's points with the trunk
//! each was made of (extra-bytes dimension `trunk_id`) and a classification; see
//! [`trunkline::io::labelled`] and docs/outputs.md.

use super::common::ScanInput;
use super::robot::ExtractRun;
use anyhow::Result;
use std::path::Path;
use trunkline::io::atomic::Staged;
use trunkline::io::labelled::{
    stage_labelled_las, LabelCounts, LabelledPoints, PointLabel, SourcePoint,
};
use trunkline::io::ScanFormat;
use trunkline::params::Params;
use trunkline::stems::Dtm;
use trunkline::trunk::TrunkMembership;

/// Points within this height of the stem pipeline's ground model, over a cell with
/// measured ground, are classed ground: the band the model fits its cell planes to
/// (0.1 m, crates/core/src/stems/ground.rs).
const GROUND_BAND_M: f64 = 0.1;

/// The point relative to the origin, as the pipeline held it (f32 after the shift in
/// f64, as the readers compute it).
fn relative(p: [f64; 3], origin_m: [f64; 3]) -> [f32; 3] {
    [
        (p[0] - origin_m[0]) as f32,
        (p[1] - origin_m[1]) as f32,
        (p[2] - origin_m[2]) as f32,
    ]
}

/// Whether the ground model marks the point at `q` (relative to the origin) ground.
fn on_ground(dtm: &Dtm, q: [f64; 3]) -> bool {
    (q[2] - dtm.height_at(q[0], q[1])).abs() <= GROUND_BAND_M && dtm.measured_at(q[0], q[1])
}

/// Runs one input (LAS/LAZ or MCAP) and stages its labelled points at `out`; the
/// `--mcap-out` file, when asked, is in the returned run.
pub fn extract_labelled(
    file: &Path,
    input: &ScanInput,
    topics: &[String],
    mcap_out: Option<&Path>,
    max_chunk_bytes: u64,
    params: &Params,
    out: &Path,
) -> Result<(ExtractRun, Staged)> {
    let format = ScanFormat::sniff(file)?;
    let mut writer = match mcap_out {
        Some(p) => Some(trunkline::io::foxglove::LandmarkMcapWriter::create(p)?),
        None => None,
    };
    let mut run = ExtractRun {
        records: Vec::new(),
        problems: 0,
        mcap: None,
    };
    let staged = if format == ScanFormat::Mcap {
        let origin_m = input.read_options()?.origin_m;
        let mut points = LabelledPoints::create(out, origin_m)?;
        let mut on_scan =
            |s: &trunkline::io::mcap::McapScan, ex: &trunkline::trunk::Extraction| -> Result<()> {
                let members = TrunkMembership::from_sections(ex);
                let scan = &s.cloud.scan;
                let [ox, oy, oz] = scan.origin_m;
                for p in scan.points() {
                    let label = PointLabel {
                        trunk_id: members.trunk_of([p.x, p.y, p.z]),
                        ground: false,
                    };
                    let sp = SourcePoint {
                        xyz_m: [p.x as f64 + ox, p.y as f64 + oy, p.z as f64 + oz],
                        intensity: p.intensity(),
                        time_s: p.time_s().or(scan.timestamp_s),
                        scan: s.index as u32,
                    };
                    points.write(&sp, label)?;
                }
                Ok(())
            };
        super::robot::extract_mcap(
            file,
            input,
            topics,
            max_chunk_bytes,
            params,
            super::robot::McapSinks {
                writer: writer.as_mut(),
                on_scan: Some(&mut on_scan),
            },
            &mut run,
        )?;
        let (staged, counts) = points.finish()?;
        note(out, &counts, "no CRS: MCAP clouds carry none");
        staged
    } else {
        let (record, scan, ex, staged) = las_labelled(file, input, params, out)?;
        if let Some(w) = writer.as_mut() {
            super::robot::write_las_scene(w, file, 0, &scan, &ex)?;
        }
        run.records.push(record);
        staged
    };
    if let Some(w) = writer {
        run.mcap = Some(w.finish_staged()?);
    }
    Ok((run, staged))
}

/// One LAS/LAZ file through the stem pipeline (multi-view) or the row pipeline, then a
/// copy of its points labelled from what the pipeline kept.
fn las_labelled(
    file: &Path,
    input: &ScanInput,
    params: &Params,
    out: &Path,
) -> Result<(
    trunkline::io::landmarks::SourceRecord,
    trunkline::scan::Scan,
    trunkline::trunk::Extraction,
    Staged,
)> {
    let mut stems: Option<(TrunkMembership, Dtm)> = None;
    let multiview = super::stems::extract_multiview_with(file, input, params, &mut |run| {
        stems = Some((TrunkMembership::from_stems(run), run.dtm.clone()));
    })?;
    let (done, members, dtm) = match (multiview, stems) {
        (Some(done), Some((members, dtm))) => (done, members, Some(dtm)),
        _ => {
            let done = super::las_input::extract_las_rows(file, input, params)?;
            let members = TrunkMembership::from_sections(&done.2);
            (done, members, None)
        }
    };
    // The frame the trunks were found in (a geo-referenced plot's working origin).
    let origin_m = done.1.origin_m;
    let t0 = std::time::Instant::now();
    let (staged, counts) = stage_labelled_las(file, out, &mut |_, p| {
        let q = relative(p, origin_m);
        let ground = dtm.as_ref().is_some_and(|d| {
            on_ground(
                d,
                [p[0] - origin_m[0], p[1] - origin_m[1], p[2] - origin_m[2]],
            )
        });
        PointLabel {
            trunk_id: members.trunk_of(q),
            ground,
        }
    })?;
    super::output::detail!(
        "trunkline: {}: {} trunk points looked up, file copied and labelled in {:.1} ms",
        out.display(),
        members.len(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    let crs = trunkline::io::read_las_info(file)?.crs;
    let crs = match crs {
        Some(c) => format!("CRS copied: {c}"),
        None => "the input declares no CRS".to_string(),
    };
    note(out, &counts, &crs);
    let (record, scan, ex) = done;
    Ok((record, scan, ex, staged))
}

/// The summary line of the labelled file (stderr, informational).
fn note(out: &Path, c: &LabelCounts, crs: &str) {
    super::output::info(&format!(
        "{}: {} points, {} of them on trunks, {} ground; {crs}",
        out.display(),
        c.points,
        c.trunk,
        c.ground
    ));
}
