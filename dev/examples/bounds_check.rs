//! How often the true radius lies inside [R_sub, R_sup] for the circles of matched trunks.
use trunkline::eval::{evaluate, DETECTABLE_MIN_ROWS};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn main() -> anyhow::Result<()> {
    let noise = std::env::var("NOISE").as_deref() != Ok("0");
    let (mut below, mut inside, mut above, mut n) = (0, 0, 0, 0);
    let mut rel = Vec::new();
    for seed in 1..=10u64 {
        let kind = match std::env::var("SCENE").as_deref() {
            Ok("cluttered") => SceneKind::Cluttered,
            Ok("sloped") => SceneKind::Sloped,
            _ => SceneKind::Normal,
        };
        let scene = generate_scene(kind, seed);
        let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
        let opts = if noise {
            SimOptions::default()
        } else {
            SimOptions::noiseless()
        };
        let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
        let sim = simulate(&scene, &sensor, &pose, &opts, seed)?;
        let ex = trunkline::trunk::extract(&sim.scan, &trunkline::params::Params::default())?;
        let ev = evaluate(&ex.trunks, &sim.truth, DETECTABLE_MIN_ROWS);
        if std::env::var("LIST").is_ok() {
            for (i, t) in ex.trunks.iter().enumerate() {
                if !ev.matches.iter().any(|m| m.trunk == i) {
                    println!(
                        "ek {:+6.1} UNMATCHED seed {seed} circles {} points {} len {:.2}",
                        t.fitting_error_m * 1e3,
                        t.circles,
                        t.points,
                        t.length_m()
                    );
                }
            }
        }
        for m in &ev.matches {
            let t = &ex.trunks[m.trunk];
            let tr = &sim.truth.trees[m.tree as usize];
            if std::env::var("LIST").is_ok() {
                println!("ek {:+6.1} dr {:+6.1} mm seed {seed} tree {} R {:.3} dist {:5.1} circles {:3} sections {} {:?} {:?} axis {:.2}°", t.fitting_error_m * 1e3, m.radius_error_m * 1e3, m.tree, tr.radius_m, tr.distance_m, t.circles, t.sections, tr.form, t.label, m.axis_error_rad.to_degrees());
            }
            let r_true = ex.trunks[m.trunk].radius_m - m.radius_error_m;
            for id in &ex.trunks[m.trunk].section_ids {
                let f = ex.sections.iter().find(|f| f.id == *id).unwrap();
                for c in f.circles.iter().filter(|c| c.valid) {
                    n += 1;
                    if r_true < c.r_sub_m {
                        below += 1
                    } else if r_true > c.r_sup_m {
                        above += 1
                    } else {
                        inside += 1
                    }
                    rel.push(((r_true - c.r_sub_m) / (c.r_sup_m - c.r_sub_m)).clamp(-2.0, 3.0));
                }
            }
        }
    }
    rel.sort_by(f64::total_cmp);
    println!(
        "{n} circles: true R below R_sub {:.1} %, inside {:.1} %, above R_sup {:.1} %",
        100.0 * below as f64 / n as f64,
        100.0 * inside as f64 / n as f64,
        100.0 * above as f64 / n as f64
    );
    println!(
        "position of true R in [sub, sup]: quartiles {:.2} {:.2} {:.2}",
        rel[n / 4],
        rel[n / 2],
        rel[3 * n / 4]
    );
    Ok(())
}
