//! `trunkline odometry FILE...`: a trajectory from trunk landmarks, scan to scan and scan
//! to map, in TUM format.

use super::common::ScanInput;
use super::extract::PipelineArgs;
use super::output;
use super::register::{load_register_params, origin_shift, scan_landmarks, ScanSequence};
use anyhow::{Context, Result};
use nalgebra::Isometry3;
use std::io::Write;
use std::path::PathBuf;
use trunkline::localize::odometry::PoseSource;
use trunkline::localize::relocate::Relocator;
use trunkline::localize::{Odometry, OdometryParams};

/// Track the sensor through a sequence of scans from their trunk landmarks.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Each scan is registered onto the previous one without a guess and refined against the\nmap of trunks seen so far. The trajectory is the pose of each scan in the first scan's\nframe (file coordinates), one TUM line per scan: `timestamp tx ty tz qx qy qz qw`.\nA trajectory follows one sensor: an MCAP file with PointCloud2 messages on several topics\nneeds --topic, and scans whose time goes backwards are an error.\n\nExamples:\n  trunkline odometry drive.mcap -o trajectory.tum --map map.json\n  trunkline odometry scans/seq_*.laz -o trajectory.tum"
)]
pub struct OdometryArgs {
    /// MCAP files (one scan per PointCloud2 message) or LAS/LAZ files (one scan each),
    /// in time order.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Trajectory output (TUM, written atomically) [default: standard output].
    #[arg(short = 'o', long, value_name = "FILE.tum")]
    pub output: Option<PathBuf>,
    /// Also write the landmark map (JSON, first scan's frame).
    #[arg(long, value_name = "FILE.json")]
    pub map: Option<PathBuf>,
    /// Start on a known tree map (inventory CSV or an earlier `--map` JSON): the first scans
    /// are located in it (`trunkline locate`) until one is confident, and the whole
    /// trajectory is reported in the map's coordinates.
    #[arg(long, value_name = "MAP")]
    pub relocate_map: Option<PathBuf>,
    /// Relocalisation parameters for `--relocate-map` (TOML, as for `locate`).
    #[arg(long, value_name = "FILE", requires = "relocate_map")]
    pub relocate_params: Option<PathBuf>,
    /// Scan to scan only (no scan-to-map refinement).
    #[arg(long)]
    pub no_map: bool,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Registration parameters (TOML, as for `register`).
    #[arg(long, value_name = "FILE")]
    pub register_params: Option<PathBuf>,
    /// MCAP topic to read (repeatable) [default: every PointCloud2 topic].
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    #[command(flatten)]
    pub input: ScanInput,
}

#[derive(serde::Serialize)]
struct MapDocument {
    frame: &'static str,
    scans: usize,
    landmarks: Vec<trunkline::localize::map::MapRecord>,
}

pub fn run(args: OdometryArgs) -> Result<()> {
    let params = args.pipeline.load()?;
    let mut inputs: Vec<&std::path::Path> = args.files.iter().map(PathBuf::as_path).collect();
    // `odometry -o m.csv --relocate-map m.csv` must not replace the map it reads.
    inputs.extend(args.relocate_map.as_deref());
    output::check(
        &[
            ("-o", args.output.as_deref()),
            ("--map", args.map.as_deref()),
        ],
        &inputs,
    )?;
    let mut op = OdometryParams {
        register: load_register_params(args.register_params.as_deref())?,
        ..OdometryParams::default()
    };
    op.use_map = !args.no_map;
    let mut odo = Odometry::new(op)?;
    let reloc = match &args.relocate_map {
        Some(path) => {
            let rp = super::locate::load_relocate_params(args.relocate_params.as_deref())?;
            let map = super::locate::load_map(path)?;
            Some(Relocator::new(&map.trees, rp).with_context(|| format!("{}", path.display()))?)
        }
        None => None,
    };
    // map_from_file: from the first scan's file coordinates into the map's, once placed.
    let mut map_from_first: Option<Isometry3<f64>> = None;
    let mut file_from_first = None;
    let mut steps = Vec::new();
    let mut counts = [0usize; 4];
    for item in ScanSequence::new(&args.files, &args.input, &args.topics) {
        let (t, scan) = item?;
        let index = odo.trajectory().len();
        let landmarks = scan_landmarks(&scan, &params).with_context(|| format!("scan {index}"))?;
        let step = odo.push(t, landmarks.clone())?;
        let first = *file_from_first.get_or_insert_with(|| origin_shift(&scan));
        if let (Some(r), None) = (&reloc, map_from_first) {
            let found = r.locate(&landmarks)?;
            if found.is_confident() {
                // map_from_sensor · (first_file_from_sensor)⁻¹
                let first_from_sensor = first * step.world_from_scan;
                map_from_first = Some(found.map_from_scan * first_from_sensor.inverse());
                super::output::note!(
                    "trunkline: scan {index} placed in the map ({} trunks agree)",
                    found.inliers()
                );
            } else {
                super::locate::warn_doubtful(&found);
            }
        }
        counts[match step.source {
            PoseSource::First => 0,
            PoseSource::ScanToMap => 1,
            PoseSource::ScanToScan => 2,
            PoseSource::ConstantVelocity => 3,
        }] += 1;
        // Report poses in the first scan's file coordinates (the map's, once placed).
        let mut shown = step.clone();
        shown.world_from_scan = first * step.world_from_scan * origin_shift(&scan).inverse();
        steps.push(shown);
    }
    if let Some(m) = map_from_first {
        for s in &mut steps {
            s.world_from_scan = m * s.world_from_scan;
        }
    } else if let Some(path) = &args.relocate_map {
        super::output::warning!(
            "trunkline: warning: no scan could be placed in {}; poses are in the first scan's frame",
            path.display()
        );
    }
    let lines: Vec<String> = steps.iter().map(|s| s.tum_line()).collect();
    super::output::note!(
        "trunkline: {} scans: {} scan-to-map, {} scan-to-scan only, {} constant velocity (not enough structure)",
        steps.len(),
        counts[1],
        counts[2],
        counts[3]
    );
    let render = |w: &mut dyn Write| -> std::io::Result<()> {
        writeln!(w, "# timestamp tx ty tz qx qy qz qw")?;
        for l in &lines {
            writeln!(w, "{l}")?;
        }
        Ok(())
    };
    // All outputs or none: the map is staged before the trajectory is published.
    let mut staged = Vec::new();
    if let Some(out) = &args.output {
        staged.push(output::stage(out, render)?);
    }
    if let Some(path) = &args.map {
        let doc = MapDocument {
            frame: "first scan (sensor frame, file coordinates less its origin)",
            scans: lines.len(),
            landmarks: odo.map().records(),
        };
        staged.push(output::stage(path, |w| {
            serde_json::to_writer_pretty(&mut *w, &doc)?;
            writeln!(w)
        })?);
    }
    output::publish(staged)?;
    if args.output.is_none() {
        output::to_stdout(render)?;
    }
    Ok(())
}
