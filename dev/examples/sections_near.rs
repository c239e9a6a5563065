//! The fitted sections near a point of a LAS/LAZ scan and the trunks built from them:
//! `cargo run --release -p trunkline-dev --example sections_near -- SCAN.laz X Y [RADIUS_M]`
//! (parameters from the TOML file in `PARAMS`, if set).
mod common;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::Path::new(&args[1]);
    let (x, y): (f64, f64) = (args[2].parse()?, args[3].parse()?);
    let near: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let read = trunkline::io::read_las(path, &trunkline::io::ReadOptions::default())?;
    let params = common::params_from_env()?;
    let ex = trunkline::trunk::extract(&read.scan, &params)?;
    let close = |p: &nalgebra::Vector3<f64>| ((p.x - x).powi(2) + (p.y - y).powi(2)).sqrt() < near;
    for f in ex
        .sections
        .iter()
        .filter(|f| close(&f.bottom_m) || close(&f.top_m))
    {
        println!(
            "section {:#x}: z {:.2}..{:.2} R={:.3} valid {}/{} dir [{:.3}, {:.3}, {:.3}] bottom [{:.2}, {:.2}]",
            f.id,
            f.lowest_z_m,
            f.highest_z_m,
            f.radius_m,
            f.valid_circles(),
            f.circles.len(),
            f.axis.direction.x,
            f.axis.direction.y,
            f.axis.direction.z,
            f.bottom_m.x,
            f.bottom_m.y
        );
    }
    for t in ex.trunks.iter().filter(|t| close(&t.bottom_m)) {
        println!(
            "trunk {} {:?} R={:.3} z {:.2}..{:.2} sections {:x?}",
            t.id, t.label, t.radius_m, t.bottom_m.z, t.top_m.z, t.section_ids
        );
    }
    Ok(())
}
