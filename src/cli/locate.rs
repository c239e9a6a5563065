//! `trunkline locate SCAN --map MAP`: where a scan stands in a tree map, no prior pose.

use super::common::ScanInput;
use super::extract::PipelineArgs;
use super::output::{self, out};
use super::register::{origin_shift, read_one, scan_landmarks};
use anyhow::{bail, Context, Result};
use nalgebra::Point3;
use std::io::Write;
use std::path::{Path, PathBuf};
use trunkline::io::tree_map::{read_tree_map, LoadedMap};
use trunkline::localize::relocate::{RelocateParams, Relocation, Relocator, RunnerUp};

/// Locate a scan in a tree map (forest inventory CSV or `odometry --map` JSON) from its
/// trunks, without an initial pose.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "The map is a CSV with a header naming `x` and `y` (optional `z` = ground elevation, `dbh_m`\nor `dbh_cm`; other columns ignored), or the JSON map `trunkline odometry --map` writes.\nRows without finite x and y are skipped (counted on standard error). The result maps the\nscan's points (file coordinates) into map coordinates; `x`, `y`, `heading_deg` are the\nsensor's. When two different poses fit about equally (a regular plantation) the result says\n\"ambiguous\": true; with too few trunks, \"degenerate\": true. Neither is a pose to act on.\n\nExamples:\n  trunkline locate scan.laz --map inventory.csv\n  trunkline locate drive.mcap --index 40 --map map.json --format json -o pose.json"
)]
pub struct LocateArgs {
    /// The scan (LAS/LAZ, or MCAP: message `--index`); `-` is standard input.
    pub scan: PathBuf,
    /// The tree map (CSV inventory or odometry JSON map).
    #[arg(long, value_name = "MAP")]
    pub map: Option<PathBuf>,
    /// Output format: `json` or `table` (readable).
    #[arg(long, value_name = "FORMAT", default_value = "table")]
    pub format: String,
    /// Output file (written atomically) instead of standard output.
    #[arg(short = 'o', long, value_name = "OUT")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Relocalisation parameters (TOML; unknown keys are an error). Print defaults with
    /// `--print-relocate-params`.
    #[arg(long, value_name = "FILE")]
    pub relocate_params: Option<PathBuf>,
    /// Print the default relocalisation parameters as TOML and exit.
    #[arg(long)]
    pub print_relocate_params: bool,
    /// Message index when the scan is an MCAP file (0-based).
    #[arg(long, default_value_t = 0)]
    pub index: usize,
    /// MCAP topic to read (repeatable) [default: every PointCloud2 topic].
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    #[command(flatten)]
    pub input: ScanInput,
}

/// The JSON record of one query.
#[derive(Debug, serde::Serialize)]
pub struct LocateRecord {
    /// 4 × 4 row-major, maps the scan's points (file coordinates) into map coordinates.
    pub map_from_scan: [f64; 16],
    /// Sensor position, map coordinates, metres.
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// See `x`.
    pub z: f64,
    /// Sensor heading (its +X in the map's XY plane), degrees from +X counter-clockwise.
    pub heading_deg: f64,
    /// Roll and pitch (R = Rz·Ry·Rx), degrees.
    pub roll_deg: f64,
    /// See `roll_deg`.
    pub pitch_deg: f64,
    /// Inlier pairs: map tree index (valid rows in file order), scan trunk index
    /// (`extract` order), residual (metres).
    pub matches: Vec<trunkline::localize::relocate::RelocateMatch>,
    /// Inlier count (the confidence).
    pub inliers: usize,
    /// RMS residual of the inliers, metres.
    pub rms_m: f64,
    /// Heading standard deviation from the refinement, degrees (null when unknown).
    pub heading_std_deg: Option<f64>,
    /// Horizontal position standard deviation from the refinement, metres.
    pub position_std_m: Option<f64>,
    /// Votes for the winning pose.
    pub votes: u32,
    /// The best different pose, if any was verified.
    pub runner_up: Option<RunnerUp>,
    /// Two different poses fit about equally: not a pose to act on.
    pub ambiguous: bool,
    /// No pose (too few trunks, empty map, nothing matched).
    pub degenerate: bool,
    /// Why degenerate, in words.
    pub reason: Option<String>,
    /// Neither ambiguous nor degenerate.
    pub confident: bool,
    /// Trees in the map.
    pub map_trees: usize,
    /// Map rows skipped (no finite x/y).
    pub map_rows_skipped: usize,
    /// Trunks extracted from the scan.
    pub scan_trunks: usize,
}

/// Reads `path` as a tree map, saying on standard error how many rows were skipped.
pub fn load_map(path: &Path) -> Result<LoadedMap> {
    let m = read_tree_map(path)?;
    if m.skipped_rows > 0 {
        super::output::warning!(
            "trunkline: warning: {}: skipped {} row(s) without finite x and y (first at line {})",
            path.display(),
            m.skipped_rows,
            m.first_skipped_line.unwrap_or(0)
        );
    }
    Ok(m)
}

/// Loads `--relocate-params` or the defaults.
pub fn load_relocate_params(path: Option<&Path>) -> Result<RelocateParams> {
    let Some(p) = path else {
        return Ok(RelocateParams::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
    RelocateParams::from_toml_str(&text).with_context(|| format!("{}", p.display()))
}

/// Says on standard error why `r` is not a pose to act on.
pub fn warn_doubtful(r: &Relocation) {
    if let Some(d) = &r.degeneracy {
        super::output::warning!("trunkline: no pose: {d}");
    } else if r.ambiguous {
        let u = r.runner_up.expect("ambiguous results have a runner-up");
        super::output::warning!(
            "trunkline: ambiguous: {} trunks fit this pose and {} fit another at ({:.2}, {:.2}), heading {:.1}°",
            r.inliers(),
            u.inliers,
            u.x_m,
            u.y_m,
            u.heading_deg
        );
    }
}

pub fn run(args: LocateArgs) -> Result<()> {
    if args.print_relocate_params {
        out!("{}", RelocateParams::default().to_toml_string()?);
        return Ok(());
    }
    let Some(map_path) = &args.map else {
        bail!("--map MAP is required (a tree map: CSV inventory or odometry JSON)");
    };
    if !matches!(args.format.as_str(), "json" | "table") {
        bail!("--format: expected json or table, got `{}`", args.format);
    }
    // `-`: standard input, copied to a temporary file kept until the end.
    let (scans, _stdin) = super::extract::stdin_inputs(std::slice::from_ref(&args.scan))?;
    let scan_path = &scans[0];
    // The output must not be an input (the scan, the map, a parameter file).
    let mut inputs = vec![scan_path.as_path(), map_path.as_path()];
    inputs.extend(args.relocate_params.as_deref());
    inputs.extend(args.pipeline.params.as_deref());
    output::check(&[("-o", args.output.as_deref())], &inputs)?;
    let params = args.pipeline.load()?;
    let rp = load_relocate_params(args.relocate_params.as_deref())?;
    let map = load_map(map_path)?;
    let reloc =
        Relocator::new(&map.trees, rp).with_context(|| format!("{}", map_path.display()))?;
    let scan = read_one(scan_path, args.index, &args.input, &args.topics)?;
    let landmarks =
        scan_landmarks(&scan, &params).with_context(|| format!("{}", args.scan.display()))?;
    let mut r = reloc.locate(&landmarks)?;
    // Points of the file are sensor-frame points plus the scan's origin.
    let sensor = r.map_from_scan;
    r.map_from_scan = sensor * origin_shift(&scan).inverse();
    warn_doubtful(&r);
    let p = sensor.transform_point(&Point3::origin());
    let (roll, pitch) = r.roll_pitch_deg();
    let rec = LocateRecord {
        map_from_scan: r.matrix_row_major(),
        x: p.x,
        y: p.y,
        z: p.z,
        heading_deg: r.heading_deg(),
        roll_deg: roll,
        pitch_deg: pitch,
        matches: r.matches.clone(),
        inliers: r.inliers(),
        rms_m: r.rms_m,
        heading_std_deg: Some(r.heading_std_deg).filter(|v| v.is_finite()),
        position_std_m: Some(r.position_std_m).filter(|v| v.is_finite()),
        votes: r.votes,
        runner_up: r.runner_up,
        ambiguous: r.ambiguous,
        degenerate: r.degeneracy.is_some(),
        reason: r.degeneracy.map(|d| d.to_string()),
        confident: r.is_confident(),
        map_trees: map.trees.len(),
        map_rows_skipped: map.skipped_rows,
        scan_trunks: landmarks.len(),
    };
    let render = |w: &mut dyn Write| -> std::io::Result<()> {
        if args.format == "json" {
            serde_json::to_writer_pretty(&mut *w, &rec)?;
            writeln!(w)
        } else {
            write_table(w, &rec)
        }
    };
    match &args.output {
        Some(path) => output::publish(vec![output::stage(path, render)?])?,
        None => output::to_stdout(render)?,
    }
    Ok(())
}

fn write_table(w: &mut dyn Write, r: &LocateRecord) -> std::io::Result<()> {
    let status = if r.degenerate {
        format!("no pose: {}", r.reason.as_deref().unwrap_or(""))
    } else if r.ambiguous {
        "AMBIGUOUS (not a pose to act on)".to_string()
    } else {
        "confident".to_string()
    };
    writeln!(
        w,
        "{status} ({} scan trunks, {} map trees)",
        r.scan_trunks, r.map_trees
    )?;
    if r.degenerate {
        return Ok(());
    }
    writeln!(w, "position m: {:.3} {:.3} {:.3}", r.x, r.y, r.z)?;
    writeln!(
        w,
        "heading {:.2}°, roll {:.2}°, pitch {:.2}°",
        r.heading_deg, r.roll_deg, r.pitch_deg
    )?;
    writeln!(
        w,
        "inliers: {}, rms {:.1} mm, votes {}",
        r.inliers,
        r.rms_m * 1e3,
        r.votes
    )?;
    if let Some(u) = &r.runner_up {
        writeln!(
            w,
            "runner-up: {} inliers at {:.3} {:.3}, heading {:.2}°",
            u.inliers, u.x_m, u.y_m, u.heading_deg
        )?;
    }
    writeln!(w, "map_from_scan:")?;
    for row in r.map_from_scan.chunks(4) {
        writeln!(
            w,
            "  {:>14.6} {:>14.6} {:>14.6} {:>14.6}",
            row[0], row[1], row[2], row[3]
        )?;
    }
    Ok(())
}
