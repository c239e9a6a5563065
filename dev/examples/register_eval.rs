//! Trunk registration on simulated scan pairs:
//! `cargo run --release -p trunkline-dev --example register_eval -- [PAIRS] [--dump DIR]`.
//!
//! PAIRS (default 200) pairs cycle over the normal, cluttered and sloped scenes (a new
//! scene per pair). Pose A is at the scene origin with any heading and roll/pitch within
//! ±5°; B is displaced 0–3 m horizontally, yawed ±45° and rolled/pitched within ±10°
//! ([`PairRanges::default`]). Both are scanned by the nodding UTM-30LX with noise,
//! extracted with the default parameters, given ground feet from their scans
//! ([`landmarks_from_scan`]; `NO_GROUND=1` uses the bottom ends only) and registered
//! without a guess. The time column is the registration alone.
//!
//! Success: a confident result with rotation error < 1° and translation error < 10 cm.
//! A *wrong* result is a confident one that fails; a degenerate one ("not enough
//! structure") is counted apart. Tables by displacement bin and by scene.
//!
//! `--dump DIR` also writes each pair's clouds (`DIR/pair_NNN_a.npy`, `_b.npy`: float32
//! N×3, sensor frames) and `DIR/pairs.csv` (truth and the trunk result) for the ICP peer
//! (`scripts/icp_peer.sh`).
use rand::SeedableRng;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trunkline::localize::simulate::{random_pair_poses, simulate_pair, PairRanges};
use trunkline::localize::{landmarks_from_scan, pose_error, register, Landmark, RegisterParams};
use trunkline::scan::{NoddingSensor, Scan, Sensor};
use trunkline::sim::{generate_scene, SceneKind, SimOptions};

const KINDS: [SceneKind; 3] = [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped];

struct Outcome {
    kind: SceneKind,
    displacement_m: f64,
    yaw_deg: f64,
    rot_err_deg: f64,
    trans_err_m: f64,
    degenerate: Option<String>,
    inliers: usize,
    trunks: (usize, usize),
    register_s: f64,
    truth: [f64; 16],
}

impl Outcome {
    fn success(&self) -> bool {
        self.degenerate.is_none() && self.rot_err_deg < 1.0 && self.trans_err_m < 0.10
    }
    fn wrong(&self) -> bool {
        self.degenerate.is_none() && !self.success()
    }
}

fn write_npy(path: &Path, scan: &Scan) -> std::io::Result<()> {
    let n = scan.point_count();
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n}, 3), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    w.write_all(b"\x93NUMPY\x01\x00")?;
    w.write_all(&(header.len() as u16).to_le_bytes())?;
    w.write_all(header.as_bytes())?;
    for p in scan.points() {
        for v in [p.x, p.y, p.z] {
            w.write_all(&v.to_le_bytes())?;
        }
    }
    w.flush()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    0.5 * (v[n / 2] + v[(n - 1) / 2])
}

fn table_row(label: &str, rows: &[&Outcome]) -> String {
    let n = rows.len();
    let ok: Vec<&&Outcome> = rows.iter().filter(|o| o.success()).collect();
    let wrong = rows.iter().filter(|o| o.wrong()).count();
    let degen = rows.iter().filter(|o| o.degenerate.is_some()).count();
    format!(
        "| {label} | {n} | {:.1} % | {wrong} | {degen} | {:.3} | {:.1} | {:.1} | {:.0} |",
        100.0 * ok.len() as f64 / n.max(1) as f64,
        median(ok.iter().map(|o| o.rot_err_deg).collect()),
        1e3 * median(ok.iter().map(|o| o.trans_err_m).collect()),
        median(rows.iter().map(|o| o.inliers as f64).collect()),
        1e6 * median(rows.iter().map(|o| o.register_s).collect()),
    )
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pairs: usize = args
        .iter()
        .find(|a| !a.starts_with("--") && a.parse::<usize>().is_ok())
        .map(|a| a.parse().unwrap())
        .unwrap_or(200);
    let dump: Option<PathBuf> = args
        .iter()
        .position(|a| a == "--dump")
        .and_then(|i| args.get(i + 1))
        .map(PathBuf::from);
    if let Some(d) = &dump {
        std::fs::create_dir_all(d)?;
    }
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = trunkline::params::Params::default();
    let rp: RegisterParams = match std::env::var("REGISTER_PARAMS") {
        Ok(t) => toml::from_str(&t)?,
        Err(_) => RegisterParams::default(),
    };
    let ranges = PairRanges::default();
    let t0 = Instant::now();
    let outcomes: Vec<Outcome> = (0..pairs)
        .into_par_iter()
        .map(|i| -> anyhow::Result<Outcome> {
            let kind = KINDS[i % 3];
            let scene = generate_scene(kind, 1000 + i as u64);
            let mut rng = rand_pcg::Pcg64::seed_from_u64(77 + i as u64);
            let (pa, pb, d) = random_pair_poses(&scene, &mut rng, &ranges);
            let pair = simulate_pair(
                &scene,
                &sensor,
                &pa,
                &pb,
                &SimOptions::default(),
                2 * i as u64,
            )?;
            let ea = trunkline::trunk::extract(&pair.a.scan, &params)?;
            let eb = trunkline::trunk::extract(&pair.b.scan, &params)?;
            let (la, lb) = if std::env::var("NO_GROUND").is_ok() {
                let f = |t: &[trunkline::trunk::Trunk]| {
                    t.iter().map(Landmark::from_trunk).collect::<Vec<_>>()
                };
                (f(&ea.trunks), f(&eb.trunks))
            } else {
                (
                    landmarks_from_scan(&pair.a.scan, &ea.trunks),
                    landmarks_from_scan(&pair.b.scan, &eb.trunks),
                )
            };
            let t = Instant::now();
            let reg = register(&la, &lb, &rp)?;
            let register_s = t.elapsed().as_secs_f64();
            let (rot, tr) = pose_error(&reg.a_from_b, &pair.a_from_b);
            if std::env::var("DEBUG").is_ok() {
                let e = reg.a_from_b.translation.vector - pair.a_from_b.translation.vector;
                let sd = reg.std_devs().map(|(_, t)| t).unwrap_or([f64::NAN; 3]);
                eprintln!(
                    "DBG {i} {} err {:+.3} {:+.3} {:+.3} sd {:.3} {:.3} {:.3} inl {}",
                    kind.name(),
                    e.x,
                    e.y,
                    e.z,
                    sd[0],
                    sd[1],
                    sd[2],
                    reg.inliers()
                );
            }
            let m = pair.a_from_b.to_homogeneous();
            let mut truth = [0.0; 16];
            for (k, v) in truth.iter_mut().enumerate() {
                *v = m[(k / 4, k % 4)];
            }
            if let Some(dir) = &dump {
                write_npy(&dir.join(format!("pair_{i:03}_a.npy")), &pair.a.scan)?;
                write_npy(&dir.join(format!("pair_{i:03}_b.npy")), &pair.b.scan)?;
            }
            Ok(Outcome {
                kind,
                displacement_m: d,
                yaw_deg: pair.a_from_b.rotation.euler_angles().2.to_degrees(),
                rot_err_deg: rot.to_degrees(),
                trans_err_m: tr,
                degenerate: reg.degeneracy.map(|d| d.to_string()),
                inliers: reg.inliers(),
                trunks: (ea.trunks.len(), eb.trunks.len()),
                register_s,
                truth,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    eprintln!(
        "{pairs} pairs simulated, extracted and registered in {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    let header = "| {} | pairs | success | wrong (confident) | not enough structure | median rot err ° | median trans err mm | median inliers | median time µs |\n|---|---|---|---|---|---|---|---|---|";
    println!("{}", header.replace("{}", "displacement"));
    for (lo, hi) in [(0.0, 1.0), (1.0, 2.0), (2.0, 3.01)] {
        let rows: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.displacement_m >= lo && o.displacement_m < hi)
            .collect();
        println!(
            "{}",
            table_row(&format!("{lo:.0}–{:.0} m", hi.floor()), &rows)
        );
    }
    println!("{}", table_row("all", &outcomes.iter().collect::<Vec<_>>()));
    println!();
    println!("{}", header.replace("{}", "scene"));
    for kind in KINDS {
        let rows: Vec<&Outcome> = outcomes.iter().filter(|o| o.kind == kind).collect();
        println!("{}", table_row(kind.name(), &rows));
    }
    println!();
    println!("{}", header.replace("{}", "|yaw|"));
    for (lo, hi) in [(0.0, 15.0), (15.0, 30.0), (30.0, 45.1)] {
        let rows: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.yaw_deg.abs() >= lo && o.yaw_deg.abs() < hi)
            .collect();
        println!(
            "{}",
            table_row(&format!("{lo:.0}–{:.0}°", hi.floor()), &rows)
        );
    }
    for (i, o) in outcomes.iter().enumerate() {
        if !o.success() {
            eprintln!(
                "pair {i:3} {:9} d {:.2} m yaw {:+5.1}° trunks {:?} inliers {:2}: rot {:.3}° trans {:.3} m {}",
                o.kind.name(),
                o.displacement_m,
                o.yaw_deg,
                o.trunks,
                o.inliers,
                o.rot_err_deg,
                o.trans_err_m,
                o.degenerate.as_deref().unwrap_or("CONFIDENT")
            );
        }
    }
    if let Some(dir) = &dump {
        let mut w = std::fs::File::create(dir.join("pairs.csv"))?;
        write!(w, "pair,scene,displacement_m,yaw_deg,trunk_success,trunk_rot_err_deg,trunk_trans_err_m,trunk_time_s")?;
        for k in 0..16 {
            write!(w, ",t{k}")?;
        }
        writeln!(w)?;
        for (i, o) in outcomes.iter().enumerate() {
            write!(
                w,
                "{i},{},{:.4},{:.3},{},{:.5},{:.5},{:.7}",
                o.kind.name(),
                o.displacement_m,
                o.yaw_deg,
                o.success() as u8,
                o.rot_err_deg,
                o.trans_err_m,
                o.register_s
            )?;
            for v in o.truth {
                write!(w, ",{v:.9}")?;
            }
            writeln!(w)?;
        }
    }
    Ok(())
}
