//! Flag parsing and dispatch; one file per subcommand.

use clap::{Parser, Subcommand};

mod crown;

/// Tree-trunk landmarks from forest LiDAR scans.
#[derive(Parser, Debug)]
#[command(name = "trunkline", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tree-crown model from two UAV images (papers 000 / 001).
    Crown(crown::CrownArgs),
}

/// Runs the command line; returns the process exit code (0 ok, 2 error).
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result: anyhow::Result<()> = match cli.command {
        Command::Crown(args) => crown::run(args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("trunkline: error: {e:#}");
            2
        }
    }
}
