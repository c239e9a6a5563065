//! Register two scans from their trunk landmarks: the 6D pose of scan B in scan A's frame.
//!
//! `cargo run --release --example register_scans -- A.laz B.laz`
//!
//! Without arguments it simulates one forest scanned from two poses and compares the
//! estimate with the true relative pose.

use trunkline::io::{read_las, ReadOptions};
use trunkline::localize::{landmarks_from_scan, register, RegisterParams};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Scan, Sensor};
use trunkline::trunk::extract;

fn landmarks(scan: &Scan, params: &Params) -> anyhow::Result<Vec<trunkline::localize::Landmark>> {
    let trunks = extract(scan, params)?.trunks;
    // Trunks plus the ground at their feet: the ground fixes roll, pitch and height.
    Ok(landmarks_from_scan(scan, &trunks))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (a, b, truth) = match args.as_slice() {
        [a, b] => {
            let read = |p: &str| read_las(p.as_ref(), &ReadOptions::default()).map(|r| r.scan);
            (read(a)?, read(b)?, None)
        }
        _ => {
            use trunkline::sim::{generate_scene, pose_on_ground, SceneKind, SimOptions};
            let scene = generate_scene(SceneKind::Normal, 7);
            let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
            // B stands 1.5 m ahead and 0.5 m left of A, turned by 20°.
            let pose_a = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let pose_b = pose_on_ground(&scene, 1.5, 0.5, 20f64.to_radians(), 0.0, 0.0);
            let pair = trunkline::localize::simulate::simulate_pair(
                &scene,
                &sensor,
                &pose_a,
                &pose_b,
                &SimOptions::default(),
                7,
            )?;
            (pair.a.scan, pair.b.scan, Some(pair.a_from_b))
        }
    };
    let params = Params::default();
    let r = register(
        &landmarks(&a, &params)?,
        &landmarks(&b, &params)?,
        &RegisterParams::default(),
    )?;
    if r.is_degenerate() {
        let why = r.degeneracy.map(|d| d.to_string()).unwrap_or_default();
        anyhow::bail!("not enough structure to register: {why}");
    }
    let t = r.a_from_b.translation.vector;
    let (roll, pitch, yaw) = r.a_from_b.rotation.euler_angles();
    println!(
        "a_from_b: translation ({:.3}, {:.3}, {:.3}) m, roll {:.2}°, pitch {:.2}°, yaw {:.2}°, {} trunks matched",
        t.x,
        t.y,
        t.z,
        roll.to_degrees(),
        pitch.to_degrees(),
        yaw.to_degrees(),
        r.inliers()
    );
    if let Some(truth) = truth {
        let err = truth.inverse() * r.a_from_b;
        println!(
            "against the simulated truth: {:.1} mm, {:.3}°",
            err.translation.vector.norm() * 1e3,
            err.rotation.angle().to_degrees()
        );
    }
    Ok(())
}
