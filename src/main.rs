//! The `trunkline` command line. The only place that prints.

mod cli;

/// glibc hands the free memory at the top of a heap back to the system once 128 KiB of
/// it are free, and serves large blocks from fresh mappings it unmaps when they are
/// freed. A plot's per-cell point lists grow, are filtered and shrink by the thousand,
/// and a tile's buffers come and go: each block given back is faulted in again at the
/// next growth (on a 20 M-point plot, a quarter of a million page faults, a tenth of the
/// run in the kernel). Keeping up to 64 MiB free, and mapping only blocks of 32 MiB and
/// more, halves those faults for a few tens of MB more peak memory.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets two allocator thresholds; it is called before any
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

fn main() {
    keep_freed_memory();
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
