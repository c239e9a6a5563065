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
    let mut stages = [0.0f64; 3];
    for _ in 0..n {
        let ex = trunkline::trunk::extract(&read.scan, &params)?;
        trunks = ex.trunks.len();
        let t = &ex.stats.timings;
        for (s, v) in stages
            .iter_mut()
            .zip([t.segment_assemble_s, t.circle_axis_s, t.dbh_s])
        {
            *s += v / n as f64;
        }
    }
    let dt = t0.elapsed().as_secs_f64() / n as f64;
    let pts = read.scan.point_count() as f64;
    println!(
        "{} points, {trunks} trunks: {:.3} ms per scan, {:.1} M points/s",
        pts,
        dt * 1e3,
        pts / dt / 1e6
    );
    println!(
        "stages: segments and sections {:.3} ms, circles and axes {:.3} ms, DBH {:.3} ms",
        stages[0] * 1e3,
        stages[1] * 1e3,
        stages[2] * 1e3
    );
    Ok(())
}
