//! Stream a LAS/LAZ scan row by row through the extractor, as a robot's callback would,
//! without holding the whole scan in memory.
//!
//! `cargo run --release --example stream_laz -- scans/normal.laz`

use std::path::PathBuf;
use trunkline::io::{stream_las_rows, ReadOptions};
use trunkline::params::Params;
use trunkline::trunk::Extractor;

fn main() -> anyhow::Result<()> {
    let path = PathBuf::from(std::env::args().nth(1).unwrap_or("scans/normal.laz".into()));
    let mut extractor = Extractor::new(Params::default())?;
    // Each decoded row goes to the extractor as soon as it is complete: stages 1–2 run on
    // it at once, and closed tree sections are fitted in parallel while rows keep coming.
    let streamed = stream_las_rows(&path, &ReadOptions::default(), &mut |row| {
        extractor.push_row(row)
    })?;
    if streamed.is_none() {
        // Files whose points are not grouped row by row (or with no row structure at
        // all) cannot stream; read them whole with `trunkline::io::read_las`.
        anyhow::bail!("{}: rows are not in order; read it whole", path.display());
    }
    let extraction = extractor.finish();
    println!(
        "{}: {} trunks from {} points",
        path.display(),
        extraction.trunks.len(),
        extraction.stats.points
    );
    for t in &extraction.trunks {
        println!(
            "trunk {:>2}: radius {:.3} m, length {:.2} m, e_k {:+.2} mm, {}",
            t.id,
            t.radius_m,
            t.length_m(),
            t.fitting_error_m * 1e3,
            t.label.as_str()
        );
    }
    Ok(())
}
