//! The robot front end of `trunkline extract`: MCAP inputs (`--topic`), `--mcap-out`
//! (Foxglove scene + landmark arrays + clouds passed through) and `--format ply`.
//!
//! MCAP files are streamed: messages are read in small batches, extracted in parallel
//! and written out in order, so memory holds a batch, not the file. A message or chunk
//! that cannot be read is reported on stderr (naming file, topic, message index and
//! cause) and counted; the others are processed, outputs hold them, and the command
//! then exits with code 2.

use super::common::ScanInput;
use super::las_input::{extract_las, extract_las_streamed, note_rows};
use anyhow::Result;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;
use trunkline::geometry::{frustum, TriMesh, Vec3};
use trunkline::io::foxglove::{
    pointcloud2_schema, seconds_to_ns, LandmarkMcapWriter, PassThrough, SceneScan,
};
use trunkline::io::landmarks::{ScanRecord, SourceRecord, VirtualRowsRecord};
use trunkline::io::mcap::McapScan;
use trunkline::io::pointcloud2::{encode_pointcloud2, pointcloud2_from_scan, CloudEncoding};
use trunkline::io::{open_scans, FileScan, OpenOptions, ScanFormat};
use trunkline::params::Params;
use trunkline::scan::Scan;
use trunkline::trunk::Extraction;

/// What the inputs gave.
pub struct ExtractRun {
    /// One record per LAS file, one per (MCAP file, topic).
    pub records: Vec<SourceRecord>,
    /// Messages, chunks or files that could not be read (already reported on stderr).
    pub problems: u64,
    /// The finished `--mcap-out` file, to publish with the other outputs.
    pub mcap: Option<trunkline::io::atomic::Staged>,
}

/// Runs every input; MCAP files stream, LAS files run in parallel unless `--mcap-out`
/// needs them in order.
pub fn extract_inputs(
    files: &[std::path::PathBuf],
    input: &ScanInput,
    topics: &[String],
    mcap_out: Option<&Path>,
    max_chunk_bytes: u64,
    params: &Params,
) -> Result<ExtractRun> {
    let mut writer = match mcap_out {
        Some(p) => Some(LandmarkMcapWriter::create(p)?),
        None => None,
    };
    let mut run = ExtractRun {
        records: Vec::new(),
        problems: 0,
        mcap: None,
    };
    // With several inputs, one that cannot be read is reported and counted, and the
    // others go on (exit code 1); a single input's error is the command's.
    let single = files.len() == 1;
    let failed = |e: anyhow::Error, run: &mut ExtractRun| -> Result<()> {
        if single {
            return Err(e);
        }
        super::output::warning!("trunkline: error: {}", super::output::message(&e));
        run.problems += 1;
        Ok(())
    };
    let mut formats = Vec::with_capacity(files.len());
    for f in files {
        match ScanFormat::sniff(f) {
            Ok(format) => formats.push(Some(format)),
            Err(e) => {
                failed(e.into(), &mut run)?;
                formats.push(None);
            }
        }
    }
    if writer.is_none() && !formats.contains(&Some(ScanFormat::Mcap)) {
        let results: Vec<Result<SourceRecord>> = files
            .par_iter()
            .zip(&formats)
            .filter(|(_, format)| format.is_some())
            .map(|(f, _)| extract_las_streamed(f, input, params))
            .collect();
        for r in results {
            match r {
                Ok(record) => run.records.push(record),
                Err(e) => failed(e, &mut run)?,
            }
        }
        return Ok(run);
    }
    for (k, (f, format)) in files.iter().zip(formats).enumerate() {
        let Some(format) = format else { continue };
        if format == ScanFormat::Mcap {
            let done = extract_mcap(
                f,
                input,
                topics,
                max_chunk_bytes,
                params,
                McapSinks {
                    writer: writer.as_mut(),
                    on_scan: None,
                },
                &mut run,
            );
            if let Err(e) = done {
                failed(e, &mut run)?;
            }
            continue;
        }
        let (record, scan, ex) = match extract_las(f, input, params) {
            Ok(done) => done,
            Err(e) => {
                failed(e, &mut run)?;
                continue;
            }
        };
        if let Some(w) = writer.as_mut() {
            write_las_scene(w, f, k, &scan, &ex)?;
        }
        run.records.push(record);
    }
    if let Some(w) = writer {
        run.mcap = Some(w.finish_staged()?);
    }
    Ok(run)
}

/// Writes the `--mcap-out` scene of the `k`-th input, a LAS/LAZ file `f`.
pub fn write_las_scene(
    w: &mut LandmarkMcapWriter,
    f: &Path,
    k: usize,
    scan: &Scan,
    ex: &Extraction,
) -> Result<()> {
    // LAS scans go out in the sensor frame, the cloud as an unorganised PointCloud2
    // with `ring` = row; scans without a time are spaced 0.1 s apart.
    let stamp_s = scan.timestamp_s.unwrap_or(k as f64 * 0.1);
    let cloud = pointcloud2_from_scan(
        scan,
        &CloudEncoding {
            organised: false,
            stamp_s,
            ..CloudEncoding::default()
        },
    );
    let data = encode_pointcloud2(&cloud, false);
    let source = f.display().to_string();
    let topic = format!("/trunkline/input/{k}");
    w.write_scan(&SceneScan {
        stamp_ns: seconds_to_ns(stamp_s),
        log_time_ns: seconds_to_ns(stamp_s),
        frame_id: "lidar",
        source: &source,
        scan: 0,
        origin_m: [0.0; 3],
        trunks: &ex.trunks,
        cloud: Some(PassThrough {
            topic: &topic,
            schema: pointcloud2_schema(),
            message_encoding: "cdr",
            data: &data,
        }),
    })?;
    Ok(())
}

/// Receives each scan of an MCAP file with its extraction, in file order.
pub type OnScan<'a> = dyn FnMut(&McapScan, &Extraction) -> Result<()> + 'a;

/// Where the scans of an MCAP file go besides the records.
#[derive(Default)]
pub struct McapSinks<'a> {
    /// `--mcap-out`.
    pub writer: Option<&'a mut LandmarkMcapWriter>,
    /// `--labelled-out`: sees every scan extracted.
    pub on_scan: Option<&'a mut OnScan<'a>>,
}

/// Streams one MCAP file.
pub fn extract_mcap(
    path: &Path,
    input: &ScanInput,
    topics: &[String],
    max_chunk_bytes: u64,
    params: &Params,
    sinks: McapSinks<'_>,
    run: &mut ExtractRun,
) -> Result<()> {
    let McapSinks {
        mut writer,
        mut on_scan,
    } = sinks;
    let opts = OpenOptions {
        max_chunk_bytes,
        ..OpenOptions::new(input.read_options()?, topics)
    };
    let mut reader = open_scans(path, &opts)?;
    let batch_len = 2 * rayon::current_num_threads().max(1);
    let mut by_topic: Vec<SourceRecord> = Vec::new();
    let mut noted: Vec<String> = Vec::new();
    let mut errors = 0u64;
    loop {
        let mut batch: Vec<McapScan> = Vec::with_capacity(batch_len);
        let mut exhausted = false;
        while batch.len() < batch_len {
            match reader.next() {
                None => {
                    exhausted = true;
                    break;
                }
                Some(Ok(FileScan::Mcap(s))) => batch.push(*s),
                Some(Ok(FileScan::Las(_))) => anyhow::bail!("{}: not an MCAP file", path.display()),
                Some(Err(e)) => {
                    super::output::warning!("trunkline: error: {e}");
                    errors += 1;
                }
            }
        }
        let done: Vec<(McapScan, Result<Extraction>, f64)> = batch
            .into_par_iter()
            .map(|s| {
                let t0 = Instant::now();
                let ex = trunkline::trunk::extract(&s.cloud.scan, params).map_err(Into::into);
                (s, ex, t0.elapsed().as_secs_f64())
            })
            .collect();
        for (s, ex, elapsed) in done {
            let source = format!("{}:{}", path.display(), s.topic);
            let ex = match ex {
                Ok(ex) => ex,
                Err(e) => {
                    super::output::warning!(
                        "trunkline: error: {}: topic {}, message {}: {e:#}",
                        path.display(),
                        s.topic,
                        s.index
                    );
                    errors += 1;
                    continue;
                }
            };
            if !noted.contains(&s.topic) {
                noted.push(s.topic.clone());
                let what = format!("{} topic {}", path.display(), s.topic);
                note_rows(&what, &s.cloud.rows);
            }
            let scan = &s.cloud.scan;
            let mut record =
                ScanRecord::new(s.index, scan.timestamp_s, scan.origin_m, &ex, elapsed);
            record.virtual_rows = s.cloud.rows.virtual_choice().map(VirtualRowsRecord::new);
            if let Some(f) = on_scan.as_deref_mut() {
                f(&s, &ex)?;
            }
            match by_topic.iter_mut().find(|r| r.source == source) {
                Some(r) => r.scans.push(record),
                None => by_topic.push(SourceRecord {
                    schema_version: trunkline::io::landmarks::SCHEMA_VERSION,
                    source: source.clone(),
                    scans: vec![record],
                }),
            }
            if let Some(w) = writer.as_deref_mut() {
                w.write_scan(&SceneScan {
                    stamp_ns: seconds_to_ns(scan.timestamp_s.unwrap_or(0.0)),
                    log_time_ns: s.log_time_ns,
                    frame_id: &s.cloud.frame_id,
                    source: &source,
                    scan: s.index,
                    origin_m: scan.origin_m,
                    trunks: &ex.trunks,
                    cloud: Some(s.pass_through()),
                })?;
            }
        }
        if exhausted {
            break;
        }
    }
    let st = reader.mcap_stats().cloned().unwrap_or_default();
    if errors > 0 {
        super::output::warning!(
            "trunkline: {}: {} of {} selected messages read; skipped {} messages, {} chunks ({} messages in them){}",
            path.display(),
            st.scans,
            st.messages_selected,
            st.messages_skipped,
            st.chunks_skipped,
            st.messages_in_skipped_chunks,
            if st.stopped_early {
                "; reading stopped at a file error"
            } else {
                ""
            }
        );
    }
    run.problems += errors;
    run.records.extend(by_topic);
    Ok(())
}

/// Stages every trunk of `records` as a 12-sided frustum mesh (PLY, or OBJ by extension),
/// coloured by label like the Foxglove cylinders.
pub fn stage_ply(path: &Path, records: &[SourceRecord]) -> Result<trunkline::io::atomic::Staged> {
    let mut mesh = TriMesh::default();
    let mut colors = Vec::new();
    let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
    for t in records
        .iter()
        .flat_map(|r| &r.scans)
        .flat_map(|s| &s.trunks)
    {
        let Some(m) = frustum(v(t.bottom_m), t.radius_m, v(t.top_m), t.radius_m) else {
            continue;
        };
        let c = match t.label.as_str() {
            "WHOLE" => [51, 204, 77],
            "BRANCHED" => [242, 140, 26],
            _ => [51, 128, 242],
        };
        colors.extend(std::iter::repeat_n(c, m.vertices.len()));
        mesh.append(&m);
    }
    Ok(trunkline::io::mesh::stage_mesh(path, &mesh, Some(&colors))?)
}
