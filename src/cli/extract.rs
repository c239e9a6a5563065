//! `trunkline extract FILE...`: trunk landmarks from scans.

use super::common::ScanInput;
use super::output::{self, out};
use anyhow::{bail, Result};
use std::io::Write;
use std::path::PathBuf;
use trunkline::io::landmarks::{csv_row, SourceRecord, CSV_HEADER};
use trunkline::params::Params;

/// Extract tree-trunk landmarks (axis + radius + fitting error) from scans.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  trunkline extract scans/normal.laz\n  trunkline extract drive.mcap --topic /ouster/points --mcap-out trunks.mcap\n  trunkline extract scans/normal.laz --format ply -o trunks.ply\n  trunkline extract scans/*.laz --format csv -o trunks.csv\n  trunkline extract plot.laz --origin 5,5,1.3 --params my.toml --format json\n  trunkline extract scans/normal.laz --cross-lines\n  trunkline extract plot.laz --labelled-out plot_trunks.laz\n  cat scans/normal.laz | trunkline extract - --format json"
)]
pub struct ExtractArgs {
    /// LAS/LAZ scans (several run in parallel) or MCAP files of ROS 2 PointCloud2
    /// messages (one scan per message, streamed); `-` is standard input.
    #[arg(required_unless_present = "print_params")]
    pub files: Vec<PathBuf>,
    /// Output format: `json` (one document: an object for one input, an array of them for
    /// several inputs or MCAP topics), `jsonl` (JSON Lines: one object per input or topic),
    /// `csv` (one row per trunk), `trees` (the tree list: position at breast height, DBH,
    /// length, tilt, arc coverage, e_k, label; columns in docs/outputs.md), `table`
    /// (readable) or `ply` (trunks as 12-sided frustum
    /// meshes, needs -o; `.obj` writes OBJ) [default: table; with -o, from its extension:
    /// `.csv` csv, `.jsonl` jsonl, `.ply`/`.obj` ply, otherwise json].
    #[arg(long, value_name = "FORMAT")]
    pub format: Option<String>,
    /// Output file (written atomically) instead of standard output; `-` is standard
    /// output.
    #[arg(short = 'o', long, value_name = "OUT")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Print the parameters as TOML and exit: the defaults, or those of `--params`
    /// merged over them (and `--cross-lines`, `--paper`).
    #[arg(long)]
    pub print_params: bool,
    /// MCAP topic to read (repeatable) [default: every PointCloud2 topic].
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// Also write an MCAP file for Foxglove: per scan a foxglove.SceneUpdate (a cylinder
    /// per trunk), a trunkline.TrunkArray (JSON landmarks) and the input cloud (of a
    /// multi-view cloud, the points the stem pipeline kept: those up to about 6 m above
    /// the ground; of a plot beyond `[stems] read_memory_mib`, those 0.3–4 m above it).
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap_out: Option<PathBuf>,
    /// Also write the scan's points as LAS/LAZ (`.laz` compresses) with the trunk each
    /// was made of: the extra-bytes dimension `trunk_id` (the trunk's id, -1 for none)
    /// and the classification (5 trunk, 2 ground from the stem pipeline's ground model,
    /// else the input's class or 1). A LAS/LAZ input keeps its points, scale, offset and
    /// CRS. One input only.
    #[arg(long, value_name = "FILE.laz")]
    pub labelled_out: Option<PathBuf>,
    /// Memory budget of one decompressed MCAP chunk, MiB: a chunk announcing more is
    /// skipped (reported). Reading takes about 6.5 times the chunk at the peak.
    #[arg(long, value_name = "MB", default_value_t = 128)]
    pub max_chunk_mb: u64,
    #[command(flatten)]
    pub input: ScanInput,
}

/// The extraction parameters of every command that runs the pipeline.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct PipelineArgs {
    /// Pipeline parameters (TOML; unknown keys are an error). Print defaults with
    /// `trunkline extract --print-params`.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Also run the cross lines: for nodding scanners, stages 1–4 along the columns where
    /// rows cross trunks steeply, beside the nod axis (our addition; about 1.5 times the
    /// time). Same as `[cross] enabled = true` in `--params`.
    #[arg(long)]
    pub cross_lines: bool,
    /// Run the method of Song, Sun & Iagnemma, "Natural Landmark Extraction in Cluttered
    /// Forested Environments", exactly as published: every addition of ours is off
    /// (docs/additions.md lists them), the cross lines too. Same as `[mode] paper = true`.
    #[arg(long)]
    pub paper: bool,
}

impl PipelineArgs {
    /// `--params` (or the defaults) with `--cross-lines` and `--paper` applied.
    pub fn load(&self) -> Result<Params> {
        let mut params: Params = super::common::load_toml(self.params.as_deref())?;
        params.cross.enabled |= self.cross_lines;
        params.mode.paper |= self.paper;
        Ok(params)
    }
}

/// The format `-o FILE` implies when `--format` is not given: by the file's extension
/// (case-insensitive), JSON otherwise (standard output included).
fn format_of_extension(out: &std::path::Path) -> &'static str {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("csv") => "csv",
        Some("jsonl" | "ndjson") => "jsonl",
        Some("ply" | "obj") => "ply",
        _ => "json",
    }
}

pub fn run(args: ExtractArgs) -> Result<()> {
    let params = args.pipeline.load()?;
    if args.print_params {
        out!("{}", params.to_toml_string()?);
        return Ok(());
    }
    let format = match (args.format.as_deref(), &args.output) {
        (Some(f @ ("json" | "jsonl" | "csv" | "trees" | "table" | "ply")), _) => f,
        (Some(other), _) => {
            bail!("--format: expected json, jsonl, csv, trees, table or ply, got `{other}`")
        }
        (None, Some(o)) => format_of_extension(o),
        (None, None) => "table",
    };
    // `-o -` is standard output.
    let out_file = args
        .output
        .as_deref()
        .filter(|o| !output::is_stdout(Some(o)));
    if format == "ply" && out_file.is_none() {
        bail!("--format ply needs -o FILE.ply");
    }
    if let Some(l) = &args.labelled_out {
        if output::is_stdout(Some(l)) {
            bail!("--labelled-out: give a file (.las or .laz); a LAS file cannot go to standard output");
        }
        if args.files.len() != 1 {
            bail!(
                "--labelled-out takes one input (got {}): the file holds one scan file's points",
                args.files.len()
            );
        }
    }
    // `-`: standard input, copied to a temporary file kept until the end.
    let (files, stdin) = stdin_inputs(&args.files)?;
    let inputs: Vec<&std::path::Path> = files.iter().map(PathBuf::as_path).collect();
    output::check(
        &[
            ("-o", out_file),
            ("--mcap-out", args.mcap_out.as_deref()),
            ("--labelled-out", args.labelled_out.as_deref()),
        ],
        &inputs,
    )?;
    let max_chunk_bytes = args.max_chunk_mb.saturating_mul(1 << 20);
    let (mut run, labelled) = match &args.labelled_out {
        Some(l) => {
            let (run, staged) = super::labelled::extract_labelled(
                &files[0],
                &args.input,
                &args.topics,
                args.mcap_out.as_deref(),
                max_chunk_bytes,
                &params,
                l,
            )?;
            (run, Some(staged))
        }
        None => (
            super::robot::extract_inputs(
                &files,
                &args.input,
                &args.topics,
                args.mcap_out.as_deref(),
                max_chunk_bytes,
                &params,
            )?,
            None,
        ),
    };
    if let Some(s) = &stdin {
        rename_source(&mut run.records, s.path(), "-");
    }
    let records = run.records;
    for r in &records {
        for s in &r.scans {
            detail_scan(&r.source, s);
            for w in &s.warnings {
                output::warning!("trunkline: warning: {} (scan {}): {w}", r.source, s.index);
            }
        }
    }
    // Nothing read at all (an unknown topic, a file cut before its first message): the
    // outputs keep what they held.
    if run.problems > 0 && records.iter().all(|r| r.scans.is_empty()) {
        bail!(
            "{} input messages, chunks or files could not be read (reported above) and no scan was read; no output was written",
            run.problems
        );
    }
    let render = |w: &mut dyn Write| -> std::io::Result<()> {
        match format {
            "json" => write_json(w, &records),
            "jsonl" => write_jsonl(w, &records),
            "csv" => write_csv(w, &records),
            "trees" => write_trees(w, &records),
            _ => write_table(w, &records),
        }
    };
    let mut staged: Vec<_> = run.mcap.into_iter().chain(labelled).collect();
    match out_file {
        Some(out) if format == "ply" => staged.push(super::robot::stage_ply(out, &records)?),
        Some(out) => staged.push(output::stage(out, render)?),
        None => output::to_stdout(render)?,
    }
    output::publish(staged)?;
    if run.problems > 0 {
        return Err(output::PartialFailure(format!(
            "{} input messages, chunks or files could not be read (reported above); the outputs hold the rest",
            run.problems
        ))
        .into());
    }
    Ok(())
}

/// The inputs with `-` (at most one) replaced by a temporary copy of standard input.
pub fn stdin_inputs(
    files: &[PathBuf],
) -> Result<(Vec<PathBuf>, Option<trunkline::io::stdin::StdinInput>)> {
    let dashes = files.iter().filter(|f| f.as_os_str() == "-").count();
    if dashes == 0 {
        return Ok((files.to_vec(), None));
    }
    if dashes > 1 {
        bail!("`-` (standard input) can be given once");
    }
    let copy = trunkline::io::stdin::StdinInput::read_from(&mut std::io::stdin().lock())?;
    super::output::detail!(
        "trunkline: standard input: {} bytes read into {}",
        copy.bytes(),
        copy.path().display()
    );
    super::output::name_stdin_copy(copy.path());
    let files = files
        .iter()
        .map(|f| {
            if f.as_os_str() == "-" {
                copy.path().to_path_buf()
            } else {
                f.clone()
            }
        })
        .collect();
    Ok((files, Some(copy)))
}

/// Names the sources read from `tmp` (standard input) `name`, MCAP topics after it.
fn rename_source(records: &mut [SourceRecord], tmp: &std::path::Path, name: &str) {
    let tmp = tmp.display().to_string();
    for r in records {
        if let Some(rest) = r.source.strip_prefix(&tmp) {
            r.source = format!("{name}{rest}");
        }
    }
}

/// `-v`: the stage counts and timings of one scan.
fn detail_scan(source: &str, s: &trunkline::io::landmarks::ScanRecord) {
    let st = &s.stats;
    let t = &st.timings;
    if st.rows == 0 && st.points > 0 {
        // The stem pipeline (no rows): its three stages are timed in the first, second
        // and last of the row pipeline's slots.
        output::detail!(
            "trunkline: {source}: stem pipeline on {} points: {} slice clusters, {} circles, {} stems; ground model {:.1} ms, slices and circles {:.1} ms, stacking and DBH {:.1} ms, total {:.1} ms",
            s.points,
            st.clusters,
            st.circles_valid,
            s.trunks.len(),
            t.segment_assemble_s * 1e3,
            t.circle_axis_s * 1e3,
            t.cluster_integrate_s * 1e3,
            s.elapsed_s * 1e3
        );
        return;
    }
    output::detail!(
        "trunkline: {source} (scan {}): {} points, {} rows; {} segments ({} kept), {} sections ({} kept), circles {} valid / {} invalid, {} clusters, {} trunks; segment+assemble {:.1} ms, circle+axis {:.1} ms, cross lines {:.1} ms, cluster+integrate {:.1} ms, ground+DBH {:.1} ms, total {:.1} ms",
        s.index,
        s.points,
        s.rows,
        st.segments,
        st.segments_kept,
        st.sections,
        st.sections_kept,
        st.circles_valid,
        st.circles_invalid,
        st.clusters,
        s.trunks.len(),
        t.segment_assemble_s * 1e3,
        t.circle_axis_s * 1e3,
        t.cross_s * 1e3,
        t.cluster_integrate_s * 1e3,
        t.dbh_s * 1e3,
        s.elapsed_s * 1e3
    );
}

/// One JSON document: the source's object for one source, an array of them for several
/// (inputs, or topics of an MCAP file).
fn write_json(w: &mut dyn Write, records: &[SourceRecord]) -> std::io::Result<()> {
    if records.len() == 1 {
        serde_json::to_writer_pretty(&mut *w, &records[0])?;
    } else {
        serde_json::to_writer_pretty(&mut *w, records)?;
    }
    writeln!(w)
}

/// JSON Lines: one compact source object per line, the streaming form.
fn write_jsonl(w: &mut dyn Write, records: &[SourceRecord]) -> std::io::Result<()> {
    for r in records {
        serde_json::to_writer(&mut *w, r)?;
        writeln!(w)?;
    }
    Ok(())
}

fn write_csv(w: &mut dyn Write, records: &[SourceRecord]) -> std::io::Result<()> {
    let mut c = csv::Writer::from_writer(w);
    c.write_record(CSV_HEADER)?;
    for r in records {
        for s in &r.scans {
            for t in &s.trunks {
                c.write_record(csv_row(&r.source, s.index, s.timestamp_s, t))?;
            }
        }
    }
    c.flush()
}

fn write_trees(w: &mut dyn Write, records: &[SourceRecord]) -> std::io::Result<()> {
    use trunkline::io::tree_list::{tree_rows, TREE_LIST_HEADER};
    let mut c = csv::Writer::from_writer(w);
    c.write_record(TREE_LIST_HEADER)?;
    for row in tree_rows(records) {
        c.write_record(row)?;
    }
    c.flush()
}

fn write_table(w: &mut dyn Write, records: &[SourceRecord]) -> std::io::Result<()> {
    for r in records {
        for s in &r.scans {
            writeln!(
                w,
                "{} (scan {}): {} points, {} rows, {} trunks in {:.1} ms",
                r.source,
                s.index,
                s.points,
                s.rows,
                s.trunks.len(),
                s.elapsed_s * 1e3
            )?;
            writeln!(
                w,
                "  id      x_m      y_m     z_m radius_m   len_m  tilt°   e_k_mm  label"
            )?;
            for t in &s.trunks {
                writeln!(
                    w,
                    "{:>4} {:>8.3} {:>8.3} {:>7.3} {:>8.3} {:>7.2} {:>6.1} {:>8.2}  {}",
                    t.id,
                    t.bottom_m[0],
                    t.bottom_m[1],
                    t.bottom_m[2],
                    t.radius_m,
                    t.length_m,
                    t.tilt_deg,
                    t.fitting_error_m * 1e3,
                    t.label
                )?;
            }
            let st = &s.stats;
            writeln!(
                w,
                "stages: {} segments ({} kept), {} sections ({} kept, {} too short, {} too few circles), circles {} valid / {} invalid, {} clusters, {} trunks thinner than the minimum and {} with |e_k| above their radius left out",
                st.segments,
                st.segments_kept,
                st.sections,
                st.sections_kept,
                st.sections_dropped_height,
                st.sections_dropped_circles,
                st.circles_valid,
                st.circles_invalid,
                st.clusters,
                st.trunks_dropped_thin,
                st.trunks_dropped_misfit
            )?;
            if st.cross.points > 0 {
                writeln!(
                    w,
                    "cross lines: {} points, {} sections fitted ({} of trees the rows found)",
                    st.cross.points, st.cross.sections_fitted, st.cross.sections_duplicate
                )?;
            }
        }
    }
    Ok(())
}
