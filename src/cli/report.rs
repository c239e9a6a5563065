//! `trunkline report INPUT... -o report.html`: fitting-error report over many scans.

use super::common::ScanInput;
use super::extract::PipelineArgs;
use super::output;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use trunkline::report::{html, trunks_csv, Progress, Report};

/// Fitting-error report (the evaluation of Song, Sun & Iagnemma) over files and folders
/// of scans: one self-contained HTML page, optionally JSON and CSV.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Scans run in parallel (RAYON_NUM_THREADS sets the threads); a failing scan is listed in the report and the run exits with 1 (2 when nothing could be read). LAS/LAZ clouds without rows that the occlusion test finds multi-view (registered plots, merged submaps) go through the stem pipeline, as with extract: their maps are slices around breast height above the ground, and a DBH histogram is added.\n\nExamples:\n  trunkline report scans/ -o report.html\n  scripts/make_dataset.sh set 100 && trunkline report set -o report.html --json report.json --csv trunks.csv"
)]
pub struct ReportArgs {
    /// LAS/LAZ/MCAP files, or folders of them (searched one level deep).
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<PathBuf>,
    /// HTML report to write (atomically).
    #[arg(short = 'o', long, value_name = "HTML")]
    pub output: PathBuf,
    /// Also write the numbers as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also write one CSV row per trunk.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    #[command(flatten)]
    pub input: ScanInput,
}

fn progress_bar() -> ProgressBar {
    if !std::io::stderr().is_terminal() || !super::output::informs() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(0);
    if let Ok(style) = ProgressStyle::with_template(
        "{bar:40.cyan/blue} {pos}/{len} files  {msg}  [{elapsed_precise} < {eta}]",
    ) {
        pb.set_style(style);
    }
    pb
}

fn summary_line(report: &Report, out: &Path) -> String {
    let s = &report.set;
    let mut line = format!("{}: {} scans, {} trunks", out.display(), s.scans, s.trunks);
    if let (Some(m), Some(b)) = (s.mean_fitting_error_m, s.share_below_5mm) {
        line += &format!(
            ", mean e_k {:.2} mm, |e_k| < 5 mm {:.1} %",
            m * 1e3,
            b * 100.0
        );
    }
    if let Some(t) = &s.truth {
        if let (Some(r), Some(p)) = (t.recall, t.precision) {
            line += &format!(", recall {:.1} %, precision {:.1} %", r * 100.0, p * 100.0);
        }
    }
    if let Some(w) = s.timings.wall_s {
        line += &format!(", {w:.1} s");
    }
    if s.failed > 0 {
        line += &format!("; {} FAILED", s.failed);
    }
    line
}

pub fn run(args: ReportArgs) -> Result<()> {
    let mut params = args.pipeline.load()?;
    params.stems.view = args.input.view_mode(params.stems.view);
    let read = args.input.read_options()?;
    let inputs: Vec<&Path> = args.inputs.iter().map(PathBuf::as_path).collect();
    output::check(
        &[
            ("-o", Some(&args.output)),
            ("--json", args.json.as_deref()),
            ("--csv", args.csv.as_deref()),
        ],
        &inputs,
    )?;
    let pb = progress_bar();
    let (trunks, failed) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let on_progress = |p: Progress<'_>| match p {
        Progress::Files(n) => pb.set_length(n as u64),
        Progress::Scan(s) => {
            let t = trunks.fetch_add(s.trunks.len(), Ordering::Relaxed) + s.trunks.len();
            pb.set_message(format!(
                "{t} trunks, {} failed",
                failed.load(Ordering::Relaxed)
            ));
        }
        Progress::Failed(f) => {
            failed.fetch_add(1, Ordering::Relaxed);
            let at = f.index.map(|i| format!(" (scan {i})")).unwrap_or_default();
            pb.suspend(|| super::output::warning!("trunkline: {}{at}: {}", f.source, f.error));
        }
        Progress::FileDone => pb.inc(1),
    };
    let report = trunkline::report::run(&args.inputs, &read, &params, &on_progress);
    pb.finish_and_clear();

    // All outputs or none: each is staged, then they are published together.
    let mut staged = vec![output::stage(&args.output, |w| {
        html::write_html(w, &report)
    })?];
    if let Some(p) = &args.json {
        staged.push(output::stage(p, |w| {
            serde_json::to_writer_pretty(&mut *w, &report)?;
            writeln!(w)
        })?);
    }
    if let Some(p) = &args.csv {
        staged.push(output::stage(p, |w| trunks_csv::write(w, &report))?);
    }
    output::publish(staged)?;
    super::output::note!("{}", summary_line(&report, &args.output));
    match report.failures.len() {
        0 => Ok(()),
        n if report.set.scans == 0 => bail!("all {n} input(s) or scan(s) failed"),
        n => Err(super::output::PartialFailure(format!(
            "{n} input(s) or scan(s) failed; the report covers the {} that succeeded",
            report.set.scans
        ))
        .into()),
    }
}
