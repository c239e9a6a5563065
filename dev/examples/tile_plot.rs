//! Replicates a LAS/LAZ plot into a larger one: `copies` copies of it side by side in a
//! grid of `columns`, each shifted by the plot's extent plus a 1 m gap, written as LAZ
//! (for timing the stem pipeline on large plots; write to /tmp, not the repository).
//!
//! `cargo run --release -p trunkline-dev --example tile_plot -- IN.laz OUT.laz COPIES COLUMNS`

use anyhow::Context;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 5, "usage: tile_plot IN OUT COPIES COLUMNS");
    let copies: usize = args[3].parse().context("COPIES")?;
    let columns: usize = args[4].parse().context("COLUMNS")?;
    let mut reader = las::Reader::from_path(&args[1])?;
    let header = reader.header().clone();
    let b = header.bounds();
    let (dx, dy) = (b.max.x - b.min.x + 1.0, b.max.y - b.min.y + 1.0);
    let points: Vec<las::Point> = reader.read_all()?.points().collect::<Result<_, _>>()?;
    let mut builder = las::Builder::from(header);
    builder.point_format.is_compressed = true;
    let mut w = las::Writer::from_path(&args[2], builder.into_header()?)?;
    for k in 0..copies {
        let (ox, oy) = ((k % columns) as f64 * dx, (k / columns) as f64 * dy);
        for p in &points {
            let mut q = p.clone();
            q.x += ox;
            q.y += oy;
            w.write_point(q)?;
        }
    }
    w.close()?;
    println!("{}: {} points", args[2], copies * points.len());
    Ok(())
}
