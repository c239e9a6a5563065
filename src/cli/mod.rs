//! Flag parsing and dispatch; one file per subcommand.

mod common;
mod extract;
mod info;
mod robot;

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
    /// Extract tree-trunk landmarks from scans.
    Extract(extract::ExtractArgs),
    /// Show what a scan file holds: format, points, rows, columns, bounds.
    Info(info::InfoArgs),
}

/// Runs the command line; returns the process exit code (0 ok, 2 error).
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Extract(a) => extract::run(a),
        Command::Info(a) => info::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("trunkline: error: {e:#}");
            2
        }
    }
}
