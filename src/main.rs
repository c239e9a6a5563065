//! The `trunkline` command line. The only place that prints.

mod cli;

fn main() {
    // The LAS readers decode on threads of their own and catch the panics of the `laz`
    // decoder on corrupt compressed data, reporting an error naming the file; keep the
    // default panic message of those threads off the terminal.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !trunkline::io::las::on_decoder_thread() {
            default_hook(info);
        }
    }));
    // Ctrl-C or SIGTERM: delete the temporary files of outputs not yet published, so an
    // interrupted run leaves nothing behind, and exit as a shell expects (128 + SIGINT).
    let _ = ctrlc::set_handler(|| {
        trunkline::io::atomic::remove_pending();
        std::process::exit(130);
    });
    std::process::exit(cli::main());
}
