//! `trunkline info FILE`: what a scan file holds.

use super::common::ScanInput;
use super::output::outln;
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use trunkline::io::{open_scans, FileScan, OpenOptions, RowProvenance, ScanFile, ScanFormat};

/// Show format, points, rows, columns and bounds of scan files.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "For MCAP files: the topics with their schemas, and for each PointCloud2 topic its\nscans, frame ids, time range and points per scan.\n\nExamples:\n  trunkline info scans/normal.laz\n  trunkline info drive.mcap\n  trunkline info plot.laz --origin 10,5,1.3"
)]
pub struct InfoArgs {
    /// LAS/LAZ or MCAP files (recognised by their first bytes); `-` is standard input.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub input: ScanInput,
}

pub fn run(args: InfoArgs) -> Result<()> {
    let (files, stdin) = super::extract::stdin_inputs(&args.files)?;
    for (path, given) in files.iter().zip(&args.files) {
        let shown = given.display();
        let opts = OpenOptions::new(args.input.read_options()?, &[]);
        let mut file = open_scans(path, &opts)?;
        let read = match file.format() {
            ScanFormat::Mcap => {
                mcap_info(path, &shown.to_string(), file)?;
                continue;
            }
            ScanFormat::Las => match file.next() {
                Some(Ok(FileScan::Las(read))) => *read,
                Some(Err(e)) => return Err(e.into()),
                _ => anyhow::bail!("{}: holds no scan", path.display()),
            },
        };
        let info = &read.info;
        let scan = &read.scan;
        let columns = scan.points().map(|p| p.column).max().map_or(0, |c| c + 1);
        let b = info.bounds_m;
        outln!("{shown}");
        outln!(
            "  format      LAS {} point format {}{}",
            info.version,
            info.point_format,
            if info.compressed { " (LAZ)" } else { "" }
        );
        outln!(
            "  points      {} in header, {} kept in rows",
            info.points,
            scan.point_count()
        );
        outln!(
            "  rows        {} ({}), columns {}",
            scan.rows.len(),
            match scan.row_source {
                trunkline::scan::RowSource::Real => "real: from the file's row/column dimensions",
                trunkline::scan::RowSource::Virtual => "virtual: binned from the origin",
            },
            columns
        );
        if let Some(g) = read.rows.grid(scan.origin_m) {
            outln!(
                "  grid        origin {:?} m, row step {:.4} deg, column step {:.4} deg",
                g.origin_m,
                g.row_step_rad.to_degrees(),
                g.col_step_rad.to_degrees()
            );
        }
        if let Some(ch) = read.rows.virtual_choice() {
            for (tag, c) in
                std::iter::once(("chosen", &ch.chosen)).chain(ch.other.iter().map(|o| ("other", o)))
            {
                outln!(
                    "  {tag:<11} {} projection: row step {:.4} deg, column step {:.4} deg, {:.1}% of points kept, {:.1}% continuing into the next column, {:.1}% of rows occupied, coherence {:.3}",
                    super::las_input::projection_name(c.grid.projection),
                    c.grid.row_step_rad.to_degrees(),
                    c.grid.col_step_rad.to_degrees(),
                    c.coherence.kept_share * 100.0,
                    c.coherence.continuous_share * 100.0,
                    c.coherence.row_share * 100.0,
                    c.coherence.score
                );
            }
        }
        outln!(
            "  bounds      x {:.3}..{:.3}  y {:.3}..{:.3}  z {:.3}..{:.3} m",
            b[0],
            b[3],
            b[1],
            b[4],
            b[2],
            b[5]
        );
        if !info.extra_dimensions.is_empty() {
            outln!("  extra dims  {}", info.extra_dimensions.join(", "));
        }
        outln!(
            "  crs         {}",
            info.crs.as_deref().unwrap_or("none declared")
        );
    }
    drop(stdin);
    Ok(())
}

/// What one PointCloud2 topic of an MCAP file holds.
#[derive(Default)]
struct TopicSummary {
    scans: u64,
    frames: Vec<String>,
    first_s: Option<f64>,
    last_s: Option<f64>,
    backwards: u64,
    points_min: usize,
    points_max: usize,
    rows: Option<&'static str>,
}

fn rows_name(rows: &RowProvenance) -> &'static str {
    match rows {
        RowProvenance::Recorded => "organised (rows recorded)",
        RowProvenance::Rings { .. } => "from the ring field",
        RowProvenance::Virtual(_) => "virtual (binned from the origin)",
    }
}

/// Prints the topics of an MCAP file and, per PointCloud2 topic, what its scans hold.
fn mcap_info(path: &Path, shown: &str, mut file: ScanFile) -> Result<()> {
    let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
    let mut errors = 0u64;
    for item in file.by_ref() {
        let s = match item {
            Ok(FileScan::Mcap(s)) => s,
            Ok(FileScan::Las(_)) => anyhow::bail!("{}: not an MCAP file", path.display()),
            Err(e) => {
                super::output::warning!("trunkline: warning: {e}");
                errors += 1;
                continue;
            }
        };
        let t = topics.entry(s.topic.clone()).or_default();
        let points = s.cloud.scan.point_count();
        if t.scans == 0 {
            t.points_min = points;
        }
        t.scans += 1;
        t.points_min = t.points_min.min(points);
        t.points_max = t.points_max.max(points);
        if !t.frames.contains(&s.cloud.frame_id) {
            t.frames.push(s.cloud.frame_id.clone());
        }
        t.rows.get_or_insert(rows_name(&s.cloud.rows));
        if let Some(stamp) = s.cloud.scan.timestamp_s {
            if t.last_s.is_some_and(|last| stamp < last) {
                t.backwards += 1;
            }
            t.first_s = Some(t.first_s.map_or(stamp, |f| f.min(stamp)));
            t.last_s = Some(stamp);
        }
    }
    let stats = file.mcap_stats().cloned().unwrap_or_default();
    outln!("{shown}");
    outln!(
        "  format      MCAP, {} messages on {} topics, {} PointCloud2 scans read",
        stats.messages_total,
        stats.topics.len(),
        stats.scans
    );
    for (topic, schema) in &stats.topics {
        match topics.get(topic) {
            Some(t) => {
                let time = match (t.first_s, t.last_s) {
                    (Some(a), Some(b)) => format!(", time {a:.3}..{b:.3} s"),
                    _ => String::new(),
                };
                outln!(
                    "  topic       {topic}  {schema}: {} scans, frame {}{time}, {}..{} points per scan, rows {}",
                    t.scans,
                    t.frames.join(", "),
                    t.points_min,
                    t.points_max,
                    t.rows.unwrap_or("-")
                );
                if t.backwards > 0 {
                    outln!(
                        "  warning     {topic}: header time goes backwards {} times",
                        t.backwards
                    );
                }
            }
            None => outln!(
                "  topic       {topic}  {schema}: not read (not a PointCloud2, or no scan decoded)"
            ),
        }
    }
    outln!("  crs         none (PointCloud2 messages carry no CRS; frames are named above)");
    if errors > 0 || stats.chunks_skipped > 0 {
        outln!(
            "  problems    {errors} messages could not be read, {} chunks skipped",
            stats.chunks_skipped
        );
    }
    Ok(())
}
