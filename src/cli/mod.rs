//! Flag parsing and dispatch; one file per subcommand.

mod branch;
mod common;
mod crown;
mod extract;
mod info;
mod labelled;
mod las_input;
mod locate;
mod odometry;
pub(crate) mod output;
mod register;
mod report;
mod robot;
mod simulate;
mod stems;

use clap::{Parser, Subcommand};

/// Tree-trunk landmarks from forest LiDAR scans.
#[derive(Parser, Debug)]
#[command(
    name = "trunkline",
    version,
    about,
    long_about = None,
    after_help = "Exit status: 0 success; 1 some inputs (files, MCAP messages or chunks) failed and the\noutputs hold the others; 2 a usage error, or nothing could be read or written."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Print only warnings and errors on standard error (no choices, no summaries).
    #[arg(short = 'q', long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Also print the time and counts of each stage on standard error.
    #[arg(short = 'v', long, global = true)]
    verbose: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tree-crown model from two UAV images (Xu et al., "3D Reconstruction of Tree-Crown
    /// Based on the UAV Aerial Images").
    Crown(crown::CrownArgs),
    /// Extract tree-trunk landmarks from scans.
    Extract(extract::ExtractArgs),
    /// Show what a scan file holds: format, points, rows, columns, bounds.
    Info(info::InfoArgs),
    /// Fitting-error report (HTML, JSON, CSV) over many scans, in parallel.
    Report(report::ReportArgs),
    /// Simulate a forest scan with ground truth (the scene kinds of Song, Sun & Iagnemma).
    Simulate(simulate::SimulateArgs),
    /// Branch model (12-sided frustums) from a rectified stereo pair ("Rapid tree model
    /// reconstruction for fruit harvesting robot system based on binocular stereo vision").
    Branch(branch::BranchArgs),
    /// 6D transform between two scans from their trunk landmarks (no initial guess).
    Register(register::RegisterArgs),
    /// Trajectory (TUM) from trunk landmarks over a sequence of scans.
    Odometry(odometry::OdometryArgs),
    /// Where a scan stands in a tree map (inventory or odometry map), no prior pose.
    Locate(locate::LocateArgs),
}

/// Runs the command line; returns the process exit code: 0 success, 1 some inputs failed
/// (the outputs hold the others), 2 usage error or nothing could be done.
pub fn main() -> i32 {
    let cli = Cli::parse();
    output::set_verbosity(match (cli.quiet, cli.verbose) {
        (true, _) => -1,
        (_, true) => 1,
        _ => 0,
    });
    let t0 = std::time::Instant::now();
    let result = match cli.command {
        Command::Crown(args) => crown::run(args),
        Command::Extract(a) => extract::run(a),
        Command::Info(a) => info::run(a),
        Command::Report(a) => report::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Branch(args) => branch::run(args),
        Command::Register(a) => register::run(a),
        Command::Odometry(a) => odometry::run(a),
        Command::Locate(a) => locate::run(a),
    };
    let result = result.and_then(|()| output::to_stdout(|_| Ok(())));
    output::detail!("trunkline: done in {:.3} s", t0.elapsed().as_secs_f64());
    match result {
        Ok(()) => 0,
        Err(e) if output::is_broken_pipe(&e) => 0,
        Err(e) if output::is_partial(&e) => {
            output::warning!("trunkline: error: {}", output::message(&e));
            1
        }
        Err(e) => {
            output::warning!("trunkline: error: {}", output::message(&e));
            if e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<trunkline::Error>(),
                    Some(trunkline::Error::FarFromOrigin { .. })
                )
            }) {
                output::warning!(
                    "trunkline: hint: give the sensor position in the file's coordinates with \
                     --origin X,Y,Z (a geo-referenced plot: a point near its centre, about 1.5 m \
                     above the ground)"
                );
            }
            2
        }
    }
}
