//! One tree of one simulated scan: its pieces, its hits row by row (with `rows`), the
//! sections and trunks near it: `cargo run --release -p trunkline-dev --example inspect_tree -- SCENE SEED TREE [rows]`.
mod common;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SimOptions};

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let kind = a[1].parse()?;
    let seed: u64 = a[2].parse()?;
    let id: u32 = a[3].parse()?;
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)?;
    let tree = sim.truth.tree(id).unwrap();
    for p in &tree.pieces {
        println!(
            "piece {:?} {:?} -> {:?} R={:.3}",
            p.role, p.bottom_m, p.top_m, p.radius_m
        );
    }
    let mut k = 0;
    for row in &sim.scan.rows {
        let ids: Vec<u32> = (0..row.points.len())
            .map(|i| sim.truth.hit_ids[k + i])
            .collect();
        let mine: Vec<usize> = (0..row.points.len()).filter(|&i| ids[i] == id).collect();
        if !mine.is_empty() && a.get(4).is_some() {
            let (f, l) = (mine[0], *mine.last().unwrap());
            let p = &row.points[f];
            let r = ((p.x * p.x + p.y * p.y) as f64).sqrt();
            println!(
                "row {} n={} cols {}..{} z={:.2} r={:.2} before={:?} after={:?}",
                row.index,
                mine.len(),
                row.points[f].column,
                row.points[l].column,
                p.z,
                r,
                (f > 0).then(|| (row.points[f - 1].column, ids[f - 1])),
                row.points.get(l + 1).map(|q| (q.column, ids[l + 1]))
            );
        }
        k += row.points.len();
    }
    let params = common::params_from_env()?;
    let ex = trunkline::trunk::extract(&sim.scan, &params)?;
    let b = tree.pieces[0].bottom_m;
    for s in &ex.sections {
        let c = s.axis.point_m;
        let dxy = ((c.x - b[0]).powi(2) + (c.y - b[1]).powi(2)).sqrt();
        if dxy < 1.5 {
            let used = ex.trunks.iter().position(|t| t.section_ids.contains(&s.id));
            println!(
                "section {} z {:.2}..{:.2} R={:.3} valid {}/{} dir {:.3},{:.3},{:.3} trunk {:?}",
                s.id,
                s.lowest_z_m,
                s.highest_z_m,
                s.radius_m,
                s.valid_circles(),
                s.circles.len(),
                s.axis.direction.x,
                s.axis.direction.y,
                s.axis.direction.z,
                used
            );
        }
    }
    for t in &ex.trunks {
        let dxy = ((t.bottom_m.x - b[0]).powi(2) + (t.bottom_m.y - b[1]).powi(2)).sqrt();
        if dxy < 2.0 {
            trunkline_dev::print_trunk(t);
        }
    }
    Ok(())
}
