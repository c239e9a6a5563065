//! `trunkline simulate`: a seeded forest scan with its ground truth.

use anyhow::{bail, Result};
use std::path::PathBuf;
use std::time::Instant;
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

/// Simulate a LiDAR scan of a forest scene, with a `*.truth.json` sidecar.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  trunkline simulate --scene normal --sensor nodding --seed 1 -o normal.laz\n  trunkline simulate --scene cluttered --sensor os64 --seed 7 -o clutter.las --noiseless"
)]
pub struct SimulateArgs {
    /// Scene type, as in Song, Sun & Iagnemma's evaluation: normal, cluttered or sloped.
    #[arg(long, default_value = "normal")]
    pub scene: String,
    /// Sensor: nodding (Hokuyo UTM-30LX), vlp16 or os64 (Ouster OS1-64).
    #[arg(long, default_value = "nodding")]
    pub sensor: String,
    /// Seed of the scene and of the scan noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output LAS/LAZ file; the truth goes beside it as `NAME.truth.json`.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// No range noise, dropouts or mixed pixels.
    #[arg(long)]
    pub noiseless: bool,
}

pub fn run(args: SimulateArgs) -> Result<()> {
    let kind: SceneKind = args.scene.parse()?;
    let sensor = match args.sensor.as_str() {
        "nodding" => Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()),
        "vlp16" => Sensor::Spinning(SpinningSensor::vlp16()),
        "os64" | "os1-64" => Sensor::Spinning(SpinningSensor::os1_64()),
        other => bail!("--sensor: expected nodding, vlp16 or os64, got `{other}`"),
    };
    let truth_path = trunkline::io::truth::truth_path(&args.output);
    super::output::check(
        &[("-o", Some(&args.output)), ("truth", Some(&truth_path))],
        &[],
    )?;
    let t0 = Instant::now();
    let scene = generate_scene(kind, args.seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let opts = if args.noiseless {
        SimOptions::noiseless()
    } else {
        SimOptions::default()
    };
    let sim = simulate(&scene, &sensor, &pose, &opts, args.seed)?;
    let sim_s = t0.elapsed().as_secs_f64();
    // Both files or neither.
    let scan = trunkline::io::stage_las(&args.output, &sim.scan)?;
    let truth = super::output::stage(&truth_path, |w| {
        serde_json::to_writer(&mut *w, &sim.truth)?;
        w.write_all(b"\n")
    })?;
    super::output::publish(vec![scan, truth])?;
    super::output::note!(
        "{}: {} {} scan, seed {}: {} points in {} rows, {} trees ({} hit on >= 12 rows); simulated in {:.0} ms; truth in {}",
        args.output.display(),
        kind,
        sensor.name(),
        args.seed,
        sim.scan.point_count(),
        sim.scan.rows.len(),
        sim.truth.trees.len(),
        sim.truth.trees_seen(12).count(),
        sim_s * 1e3,
        truth_path.display()
    );
    Ok(())
}
