//! Flag parsing and dispatch; one file per subcommand.

mod branch;
mod common;
mod crown;
mod extract;
mod info;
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
    /// Simulate a forest scan with ground truth (scenes of the paper's Fig. 13).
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
    match result {
        Ok(()) => 0,
        Err(e) if output::is_broken_pipe(&e) => 0,
        Err(e) if output::is_partial(&e) => {
            eprintln!("trunkline: error: {}", output::message(&e));
            1
        }
        Err(e) => {
            eprintln!("trunkline: error: {}", output::message(&e));
            if e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<trunkline::Error>(),
                    Some(trunkline::Error::FarFromOrigin { .. })
                )
            }) {
                eprintln!(
                    "trunkline: hint: give the sensor position in the file's coordinates with \
                     --origin X,Y,Z (a geo-referenced plot: a point near its centre, about 1.5 m \
                     above the ground)"
                );
            }
            2
        }
    }
}
