//! The `trunkline` command line. The only place that prints.

mod cli;

fn main() {
    std::process::exit(cli::main());
}
