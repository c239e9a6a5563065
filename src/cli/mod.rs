//! Flag parsing and dispatch; one file per subcommand.

mod branch;
mod common;
mod crown;
mod extract;
mod info;
mod locate;
mod odometry;
mod register;
mod report;
mod robot;
mod simulate;
mod stems;

use clap::{Parser, Subcommand};

/// Tree-trunk landmarks from forest LiDAR scans.
#[derive(Parser, Debug)]
#[command(name = "trunkline", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tree-crown model from two UAV images (Xu et al. / 001).
    Crown(crown::CrownArgs),
    /// Extract tree-trunk landmarks from scans.
    Extract(extract::ExtractArgs),
    /// Show what a scan file holds: format, points, rows, columns, bounds.
    Info(info::InfoArgs),
    /// Fitting-error report (HTML, JSON, CSV) over many scans, in parallel.
    Report(report::ReportArgs),
    /// Simulate a forest scan with ground truth (scenes of the paper's Fig. 13).
    Simulate(simulate::SimulateArgs),
    /// Branch model (12-sided frustums) from a rectified stereo pair (the stereo fruit-tree paper).
    Branch(branch::BranchArgs),
    /// 6D transform between two scans from their trunk landmarks (no initial guess).
    Register(register::RegisterArgs),
    /// Trajectory (TUM) from trunk landmarks over a sequence of scans.
    Odometry(odometry::OdometryArgs),
    /// Where a scan stands in a tree map (inventory or odometry map), no prior pose.
    Locate(locate::LocateArgs),
}

/// Runs the command line; returns the process exit code (0 ok, 2 error).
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
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("trunkline: error: {e:#}");
            2
        }
    }
}
