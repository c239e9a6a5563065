//! `trunkline info FILE`: what a scan file holds.

use super::common::ScanInput;
use super::output::outln;
use anyhow::Result;
use std::path::PathBuf;

/// Show format, points, rows, columns and bounds of scan files.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  trunkline info scans/normal.laz\n  trunkline info plot.laz --origin 10,5,1.3"
)]
pub struct InfoArgs {
    /// LAS/LAZ files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub input: ScanInput,
}

pub fn run(args: InfoArgs) -> Result<()> {
    for path in &args.files {
        let read = trunkline::io::read_las(path, &args.input.read_options()?)?;
        let info = &read.info;
        let scan = &read.scan;
        let columns = scan.points().map(|p| p.column).max().map_or(0, |c| c + 1);
        let b = info.bounds_m;
        outln!("{}", path.display());
        outln!(
            "  format      LAS {} point format {}{}",
            info.version,
            info.point_format,
            if info.compressed { " (LAZ)" } else { "" }
        );
        outln!(
            "  points      {} in header, {} kept in rows",
            info.points,
            scan.point_count()
        );
        outln!(
            "  rows        {} ({}), columns {}",
            scan.rows.len(),
            match scan.row_source {
                trunkline::scan::RowSource::Real => "real: from the file's row/column dimensions",
                trunkline::scan::RowSource::Virtual => "virtual: binned from the origin",
            },
            columns
        );
        if let Some(g) = read.grid {
            outln!(
                "  grid        origin {:?} m, row step {:.4} deg, column step {:.4} deg",
                g.origin_m,
                g.row_step_rad.to_degrees(),
                g.col_step_rad.to_degrees()
            );
        }
        if let Some(ch) = &read.virtual_choice {
            for (tag, c) in
                std::iter::once(("chosen", &ch.chosen)).chain(ch.other.iter().map(|o| ("other", o)))
            {
                outln!(
                    "  {tag:<11} {} projection: row step {:.4} deg, column step {:.4} deg, {:.1}% of points kept, {:.1}% continuing into the next column, {:.1}% of rows occupied, coherence {:.3}",
                    super::robot::projection_name(c.grid.projection),
                    c.grid.row_step_rad.to_degrees(),
                    c.grid.col_step_rad.to_degrees(),
                    c.coherence.kept_share * 100.0,
                    c.coherence.continuous_share * 100.0,
                    c.coherence.row_share * 100.0,
                    c.coherence.score
                );
            }
        }
        outln!(
            "  bounds      x {:.3}..{:.3}  y {:.3}..{:.3}  z {:.3}..{:.3} m",
            b[0],
            b[3],
            b[1],
            b[4],
            b[2],
            b[5]
        );
        if !info.extra_dimensions.is_empty() {
            outln!("  extra dims  {}", info.extra_dimensions.join(", "));
        }
    }
    Ok(())
}
