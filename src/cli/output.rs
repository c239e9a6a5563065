//! What the commands print and publish: standard output that a closed pipe ends quietly,
//! outputs checked before the work and published together after it, and the one-line
//! error message.

use anyhow::Result;
use std::path::Path;
use trunkline::io::atomic::{self, Staged};

/// A failed write to standard output. A closed pipe (`trunkline info … | head -1`) ends
/// the program quietly with code 0, as ripgrep does; any other failure (a full disk,
/// `> /dev/full`) is an error.
#[derive(Debug)]
pub struct StdoutError(pub std::io::Error);

impl std::fmt::Display for StdoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write to standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutError {}

/// Writes a line (or, with `out!`, text) to standard output; a failure returns a
/// [`StdoutError`] from the calling function.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*).map_err($crate::cli::output::StdoutError)?
    }};
}

macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let mut lock = std::io::stdout().lock();
        write!(lock, $($t)*)
            .and_then(|_| lock.flush())
            .map_err($crate::cli::output::StdoutError)?
    }};
}

pub(crate) use {out, outln};

/// How much goes to standard error besides errors and warnings: `-q` nothing, `-v` the
/// stage timings and counts as well (set once, by `main`).
static VERBOSITY: std::sync::atomic::AtomicI8 = std::sync::atomic::AtomicI8::new(0);

/// Sets the verbosity: −1 quiet (`-q`), 0 normal, 1 verbose (`-v`).
pub fn set_verbosity(level: i8) {
    VERBOSITY.store(level, std::sync::atomic::Ordering::Relaxed);
}

fn verbosity() -> i8 {
    VERBOSITY.load(std::sync::atomic::Ordering::Relaxed)
}

/// True unless `-q`: informational lines (choices, summaries) are printed.
pub fn informs() -> bool {
    verbosity() >= 0
}

/// True with `-v`: per-stage timings and counts are printed.
pub fn is_verbose() -> bool {
    verbosity() > 0
}

/// The temporary copy of standard input (`-`), named "standard input" on stderr.
static STDIN_COPY: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Says that `path` is the copy of standard input: stderr lines name it so.
pub fn name_stdin_copy(path: &Path) {
    *STDIN_COPY.lock().unwrap_or_else(|e| e.into_inner()) = Some(path.display().to_string());
}

/// Prints one line on standard error. Every stderr line of the commands goes through
/// here (by the macros below), so `-q` and `-v` decide in one place.
pub fn stderr_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    let mut text = args.to_string();
    if let Some(copy) = STDIN_COPY
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .as_deref()
    {
        text = text.replace(copy, "standard input");
    }
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// An informational line (choices, summaries): not printed with `-q`.
macro_rules! note {
    ($($t:tt)*) => {{
        if $crate::cli::output::informs() {
            $crate::cli::output::stderr_line(format_args!($($t)*))
        }
    }};
}

/// A warning or an error line: always printed, `-q` too.
macro_rules! warning {
    ($($t:tt)*) => {
        $crate::cli::output::stderr_line(format_args!($($t)*))
    };
}

/// A per-stage timing or count: printed with `-v` only.
macro_rules! detail {
    ($($t:tt)*) => {{
        if $crate::cli::output::is_verbose() {
            $crate::cli::output::stderr_line(format_args!($($t)*))
        }
    }};
}

pub(crate) use {detail, note, warning};

/// `trunkline: {msg}`, informational: choices, summaries (not with `-q`).
pub fn info(msg: &str) {
    note!("trunkline: {msg}");
}

/// Some inputs (files, messages, chunks) failed while the others were processed and the
/// outputs hold them: the command exits with code 1, not 2.
#[derive(Debug)]
pub struct PartialFailure(pub String);

impl std::fmt::Display for PartialFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PartialFailure {}

/// True when `e` is a [`PartialFailure`].
pub fn is_partial(e: &anyhow::Error) -> bool {
    e.chain()
        .any(|c| c.downcast_ref::<PartialFailure>().is_some())
}

/// `-o -` means standard output.
pub fn is_stdout(path: Option<&Path>) -> bool {
    path.is_some_and(|p| p.as_os_str() == "-")
}

/// Runs `render` on standard output (flushed).
pub fn to_stdout(
    render: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<()> {
    use std::io::Write as _;
    let mut lock = std::io::stdout().lock();
    render(&mut lock)
        .and_then(|_| lock.flush())
        .map_err(StdoutError)?;
    Ok(())
}

/// True when `e` is a write to a closed pipe on standard output.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<StdoutError>()
            .is_some_and(|s| s.0.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Checks every output of a command before any work: each can be written, none is an
/// input, no two are one file ([`atomic::check_outputs`]). `None` outputs (standard
/// output) are left out.
pub fn check(outputs: &[(&str, Option<&Path>)], inputs: &[&Path]) -> Result<()> {
    let given: Vec<(&str, &Path)> = outputs
        .iter()
        .filter_map(|(f, p)| p.map(|p| (*f, p)))
        .collect();
    atomic::check_outputs(&given, inputs)?;
    Ok(())
}

/// Checks a principal-point coordinate given on the command line against the image
/// size: a camera whose principal point lies farther than one image size outside the
/// image does not exist, and its points would not be finite.
pub fn check_principal(flag: &str, v: f64, size_px: u32) -> Result<()> {
    let size = f64::from(size_px);
    anyhow::ensure!(
        v.is_finite() && v >= -size && v <= 2.0 * size,
        "{flag} {v}: the principal point must lie within one image size of the {size_px}-pixel image, [{}, {}]",
        -size,
        2.0 * size
    );
    Ok(())
}

/// Stages `render` into a temporary file for `path`.
pub fn stage(
    path: &Path,
    render: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<Staged> {
    Ok(atomic::stage(path, |w| {
        render(w).map_err(atomic::write_err(path))
    })?)
}

/// Publishes the staged outputs together.
pub fn publish(staged: Vec<Staged>) -> Result<()> {
    Ok(atomic::publish_all(staged)?)
}

/// The error as one line: each cause of the chain once (a cause already said, or one
/// that repeats the message before it, is not repeated), numbers of more than 24 digits
/// in scientific notation.
pub fn message(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if parts.iter().any(|p| p.contains(&s)) {
            continue;
        }
        match parts.last_mut() {
            Some(last) if s.starts_with(last.as_str()) => *last = s,
            _ => parts.push(s),
        }
    }
    compact_numbers(&parts.join(": "))
}

/// Rewrites every decimal number of more than 24 digits (an f64 such as 1e300 printed
/// in full) as `1.000e300`.
pub fn compact_numbers(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if !b[i].is_ascii_digit() || (i > 0 && (b[i - 1].is_ascii_alphanumeric())) {
            let ch = text[i..].chars().next().expect("in bounds");
            out.push(ch);
            i += ch.len_utf8();
            continue;
        }
        let start = i;
        let mut digits = 0;
        let mut dot = false;
        while i < b.len() && (b[i].is_ascii_digit() || (b[i] == b'.' && !dot)) {
            if b[i] == b'.' {
                // A dot not followed by a digit ends the number.
                if !b.get(i + 1).is_some_and(u8::is_ascii_digit) {
                    break;
                }
                dot = true;
            } else {
                digits += 1;
            }
            i += 1;
        }
        let number = &text[start..i];
        match number.parse::<f64>() {
            Ok(v) if digits > 24 && !b.get(i).is_some_and(u8::is_ascii_alphabetic) => {
                out += &format!("{v:.3e}")
            }
            _ => out += number,
        }
    }
    out
}

/// Warnings as JSON: each one's fields (tagged by `kind`) and its `message`.
pub fn warnings_json<W: serde::Serialize + std::fmt::Display>(warnings: &[W]) -> serde_json::Value {
    warnings
        .iter()
        .map(|w| {
            let mut v = serde_json::to_value(w).unwrap_or(serde_json::Value::Null);
            if let Some(o) = v.as_object_mut() {
                o.insert("message".into(), serde_json::Value::String(w.to_string()));
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_numbers_are_compacted_short_ones_kept() {
        let big = format!("{}", 1e300_f64);
        assert_eq!(big.len(), 301);
        assert_eq!(
            compact_numbers(&format!(
                "got {big}, at scan_12.las, 0.25 and 9223372036854775807"
            )),
            "got 1.000e300, at scan_12.las, 0.25 and 9223372036854775807"
        );
        let tiny = format!("{}", 1e-30_f64);
        assert_eq!(compact_numbers(&format!("x {tiny}.")), "x 1.000e-30.");
        assert_eq!(compact_numbers("ünïcode 3 ok"), "ünïcode 3 ok");
    }

    #[test]
    fn a_cause_is_said_once() {
        let io = std::io::Error::from_raw_os_error(2);
        let e = anyhow::Error::new(trunkline::Error::io("a.las", io)).context("a.las");
        assert_eq!(message(&e), "a.las: No such file or directory (os error 2)");
        let e = anyhow::Error::new(trunkline::Error::io(
            "a.las",
            std::io::Error::from_raw_os_error(2),
        ))
        .context("scan 3");
        assert_eq!(
            message(&e),
            "scan 3: a.las: No such file or directory (os error 2)"
        );
    }
}
