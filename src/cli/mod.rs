//! Flag parsing and dispatch; one file per subcommand.

mod branch;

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
    /// Branch model (12-sided frustums) from a rectified stereo pair (paper 002).
    Branch(branch::BranchArgs),
}

/// Runs the command line; returns the process exit code (0 ok, 2 error).
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result: anyhow::Result<()> = match cli.command {
        Command::Branch(args) => branch::run(args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("trunkline: error: {e:#}");
            2
        }
    }
}
