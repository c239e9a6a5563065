//! Times extraction of a LAS/LAZ scan held in memory: `cargo run --release -p trunkline-dev --example time_extract FILE [N]`.
mod common;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::Path::new(
        args.get(1)
            .map(String::as_str)
            .unwrap_or("scans/normal.laz"),
    );
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let read = trunkline::io::read_las(path, &trunkline::io::ReadOptions::default())?;
    let params = common::params_from_env()?;
    let t0 = std::time::Instant::now();
    let mut trunks = 0;
    for _ in 0..n {
        trunks = trunkline::trunk::extract(&read.scan, &params)?.trunks.len();
    }
    let dt = t0.elapsed().as_secs_f64() / n as f64;
    let pts = read.scan.point_count() as f64;
    println!(
        "{} points, {trunks} trunks: {:.3} ms per scan, {:.1} M points/s",
        pts,
        dt * 1e3,
        pts / dt / 1e6
    );
    Ok(())
}
