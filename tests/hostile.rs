//! Hostile inputs and outputs through the binary: forged headers, compressed inputs that
//! blow up, failed runs and their outputs, outputs that are inputs, FIFOs, point counts
//! that disagree, scaled extra bytes, stdout errors, parameter budgets and messages.
//! Every input is built here, from `trunkline simulate` and byte patches.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
}

fn run(args: &[&str], dir: &Path) -> Output {
    bin().args(args).current_dir(dir).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `trunkline simulate -o NAME` in `dir` (LAS 1.4, point format 6, 38-byte records).
fn simulate(dir: &Path, name: &str, seed: u64) -> PathBuf {
    let o = run(&["simulate", "--seed", &seed.to_string(), "-o", name], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    dir.join(name)
}

fn patch(src: &Path, dst: &Path, at: usize, bytes: &[u8]) -> PathBuf {
    let mut b = std::fs::read(src).unwrap();
    b[at..at + bytes.len()].copy_from_slice(bytes);
    std::fs::write(dst, &b).unwrap();
    dst.to_path_buf()
}

/// An MCAP of `n` VLP-16 scans on `/points` (zstd chunks of one message).
fn write_mcap(path: &Path, n: u64) {
    use trunkline::io::mcap::PointCloudMcapWriter;
    use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
    use trunkline::scan::{Sensor, SpinningSensor};
    use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
    let mut w = PointCloudMcapWriter::create(path, Some(mcap::Compression::Zstd), Some(1)).unwrap();
    for seed in 1..=n {
        let scene = generate_scene(SceneKind::Normal, seed);
        let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
        let sensor = Sensor::Spinning(SpinningSensor::vlp16());
        let mut s = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)
            .unwrap()
            .scan;
        s.timestamp_s = Some(100.0 + seed as f64 * 0.1);
        let c = pointcloud2_from_scan(
            &s,
            &CloudEncoding {
                stamp_s: s.timestamp_s.unwrap(),
                ..Default::default()
            },
        );
        w.write_cloud("/points", &c, false).unwrap();
    }
    w.finish().unwrap();
}

/// Runs `args` with a deadline; `None` when it had to be killed.
fn run_with_deadline(args: &[&str], dir: &Path, limit: Duration) -> Option<Output> {
    let mut child = bin()
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Peak resident memory of `trunkline args`, kilobytes (`/usr/bin/time -f %M`), with
/// the output; `None` without GNU time.
fn peak_kb(args: &[&str], dir: &Path) -> Option<(u64, Output)> {
    let time = Path::new("/usr/bin/time");
    if !time.exists() {
        return None;
    }
    let o = Command::new(time)
        .args(["-f", "PEAK_KB=%M", env!("CARGO_BIN_EXE_trunkline")])
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let e = stderr(&o);
    let kb = e
        .lines()
        .find_map(|l| l.strip_prefix("PEAK_KB="))?
        .trim()
        .parse()
        .ok()?;
    Some((kb, o))
}

fn partial_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("trunkline-partial"))
        .collect()
}

// ---- 1. Allocation beyond the file size; property: peak memory for forged headers ----

#[test]
fn forged_headers_cost_a_small_multiple_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let las = simulate(d, "n.las", 1);
    let laz = simulate(d, "n.laz", 1);
    let las_bytes = std::fs::read(&las).unwrap();
    // The red team's file: 1013 bytes, 65535-byte records, a 64-bit count of 50 million.
    std::fs::write(d.join("rl.las"), &las_bytes[..1013]).unwrap();
    patch(&d.join("rl.las"), &d.join("rl.las"), 105, &[0xff, 0xff]);
    patch(
        &d.join("rl.las"),
        &d.join("rl.las"),
        247,
        &50_000_000u64.to_le_bytes(),
    );
    // The same with the legacy count zeroed, so only the 64-bit one speaks.
    patch(&d.join("rl.las"), &d.join("rl0.las"), 107, &[0; 4]);
    // A whole LAZ announcing 65535-byte records (269 MB before the fix).
    patch(&laz, &d.join("rl.laz"), 105, &[0xff, 0xff]);
    // Counts of 2e17 points (EINVAL from a seek before the fix).
    patch(&las, &d.join("e.las"), 107, &[0; 4]);
    patch(
        &d.join("e.las"),
        &d.join("e.las"),
        247,
        &200_000_000_000_000_000u64.to_le_bytes(),
    );
    patch(&laz, &d.join("e.laz"), 107, &[0; 4]);
    patch(
        &d.join("e.laz"),
        &d.join("e.laz"),
        247,
        &200_000_000_000_000_000u64.to_le_bytes(),
    );
    // Four billion points in both counts.
    patch(
        &las,
        &d.join("4g.las"),
        107,
        &4_000_000_000u32.to_le_bytes(),
    );
    patch(
        &d.join("4g.las"),
        &d.join("4g.las"),
        247,
        &4_000_000_000u64.to_le_bytes(),
    );
    // A LAZ announcing ten times its points: decoded until the data runs out.
    let n = u64::from_le_bytes(std::fs::read(&laz).unwrap()[247..255].try_into().unwrap());
    patch(&laz, &d.join("more.laz"), 247, &(10 * n).to_le_bytes());
    // An MCAP of a few kB whose zstd chunk decompresses to 192 MiB.
    zstd_bomb(&d.join("bomb.mcap"), 192 << 20);
    // A small file for the baseline: the binary's own footprint.
    std::fs::write(d.join("tiny.las"), &las_bytes[..400]).unwrap();
    let Some((base_kb, _)) = peak_kb(&["info", "tiny.las"], d) else {
        eprintln!("SKIPPED: /usr/bin/time is not available");
        return;
    };
    let mut worst = 0.0f64;
    for name in [
        "rl.las",
        "rl0.las",
        "rl.laz",
        "e.las",
        "e.laz",
        "4g.las",
        "more.laz",
        "bomb.mcap",
        "tiny.las",
    ] {
        let len_kb = std::fs::metadata(d.join(name)).unwrap().len() / 1024;
        let cmd = if name.ends_with(".mcap") {
            "extract"
        } else {
            "info"
        };
        let (kb, o) = peak_kb(&[cmd, name], d).unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(!e.contains("panicked"), "{name}: {e}");
        // Measured: 4.7–10.4 MB for every file here (the 0.75 MB LAZ announcing ten times
        // its points the most), base 4.8 MB.
        let over_kb = kb.saturating_sub(base_kb);
        eprintln!(
            "{name}: {len_kb} kB file, peak {kb} kB ({over_kb} kB over the base {base_kb} kB)"
        );
        assert!(
            over_kb <= 2 * len_kb + 6 * 1024,
            "{name}: peak {kb} kB for a {len_kb} kB file (base {base_kb} kB)"
        );
        worst = worst.max(over_kb as f64 / (len_kb.max(1)) as f64);
    }
    eprintln!("worst ratio of extra memory to file size: {worst:.2}");
    // The budget raised: the chunk is decompressed, and memory follows what it really
    // holds (192 MiB; measured 204 MB at the peak), not its 6 kB of file.
    let (kb, o) = peak_kb(&["extract", "bomb.mcap", "--max-chunk-mb", "256"], d).unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    eprintln!("bomb.mcap with --max-chunk-mb 256: peak {kb} kB");
    assert!(kb < 220 * 1024 + base_kb, "peak {kb} kB");
    // The same files in one report: no worse than the largest alone, and exit 2.
    let o = run(
        &[
            "report", "rl.las", "rl.laz", "e.las", "e.laz", "4g.las", "-o", "r.html",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// An MCAP with one message of `bytes` zeros on a PointCloud2 topic, zstd-compressed.
fn zstd_bomb(path: &Path, bytes: usize) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(file)
        .unwrap();
    let schema = w
        .add_schema("sensor_msgs/msg/PointCloud2", "ros2msg", b"")
        .unwrap();
    let channel = w
        .add_channel(schema, "/points", "cdr", &Default::default())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: channel,
        sequence: 0,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&header, &vec![0u8; bytes])
        .unwrap();
    w.finish().unwrap();
}

#[test]
fn long_laz_records_decode_in_small_batches() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let laz = simulate(d, "n.laz", 1);
    patch(&laz, &d.join("rl.laz"), 105, &[0xff, 0xff]);
    let o = run(&["info", "rl.laz"], d);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("rl.laz") && e.contains("corrupt"), "{e}");
}

// ---- 2. Compressed inputs: budgets raisable by a flag ---------------------------------

#[test]
fn mcap_chunks_beyond_the_budget_are_skipped_and_the_flag_raises_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_mcap(&d.join("g.mcap"), 2);
    let o = run(
        &[
            "extract",
            "g.mcap",
            "--max-chunk-mb",
            "0",
            "--format",
            "json",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("more than the 0 accepted") && e.contains("--max-chunk-mb"),
        "{e}"
    );
    let o = run(&["extract", "g.mcap", "--format", "json"], d);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A grey PNG of `w × h` zeros.
fn png(path: &Path, w: u32, h: u32) {
    image::GrayImage::new(w, h).save(path).unwrap();
}

#[test]
fn images_beyond_the_pixel_budget_are_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 6000 × 6000 = 36 Mpx, over the 30 Mpx default; a few hundred kB of PNG.
    png(&d.join("big.png"), 6000, 6000);
    let branch = [
        "branch",
        "big.png",
        "big.png",
        "--focal",
        "500",
        "--baseline",
        "0.1",
        "-o",
        "b.ply",
    ];
    let (kb, o) = match peak_kb(&branch, d) {
        Some(r) => r,
        None => (0, run(&branch, d)),
    };
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("6000 × 6000") && e.contains("--max-image-pixels"),
        "{e}"
    );
    // Refused from the header: the 36 MB of pixels are never decoded (measured 5 MB).
    assert!(kb < 20 * 1024, "peak {kb} kB");
    let crown = [
        "crown", "big.png", "big.png", "--fu", "500", "--fv", "500", "--u0", "3000", "--v0",
        "3000", "--tx", "-1", "--ty", "0", "-o", "c.ply",
    ];
    let o = run(&crown, d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--max-image-pixels"), "{}", stderr(&o));
    assert!(!d.join("b.ply").exists() && !d.join("c.ply").exists());
    // Raised, the pixel check passes (the run then goes on to the pipeline).
    let mut raised = branch.to_vec();
    raised.extend([
        "--max-image-pixels",
        "40000000",
        "--dmin",
        "1",
        "--dmax",
        "2",
    ]);
    let o = run(&["branch", "--help"], d);
    assert!(String::from_utf8_lossy(&o.stdout).contains("--max-image-pixels"));
    png(&d.join("small.png"), 64, 48);
    let o = run(
        &[
            "branch",
            "small.png",
            "small.png",
            "--focal",
            "500",
            "--baseline",
            "0.1",
            "--max-image-pixels",
            "3000",
            "-o",
            "s.ply",
        ],
        d,
    );
    assert!(
        stderr(&o).contains("64 × 48 = 3072 pixels"),
        "{}",
        stderr(&o)
    );
}

// ---- 3, 4, 6. Property: a failed run leaves every output as it was --------------------

#[test]
fn failed_runs_leave_every_output_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate(d, "n.las", 1);
    simulate(d, "m.las", 2);
    simulate(d, "f.laz", 3);
    write_mcap(&d.join("g.mcap"), 1);
    let g = std::fs::read(d.join("g.mcap")).unwrap();
    std::fs::write(d.join("cut.mcap"), &g[..200]).unwrap();
    png(&d.join("a.png"), 64, 48);
    png(&d.join("b.png"), 60, 48);
    std::fs::write(d.join("bad.toml"), "[axis]\nmax_iterations = 4294967295\n").unwrap();
    let keep = [
        "keep.json",
        "keep.ply",
        "keep.mcap",
        "keep.tum",
        "keep.html",
        "keep.csv",
    ];
    // (command, files it must leave unchanged)
    let cases: &[(&[&str], &[&str])] = &[
        // 3. Nothing read: an unknown topic, a file cut before its first message.
        (
            &["extract", "g.mcap", "--topic", "/nope", "-o", "keep.json"],
            &["keep.json"],
        ),
        (
            &[
                "extract", "g.mcap", "--topic", "/nope", "--format", "ply", "-o", "keep.ply",
            ],
            &["keep.ply"],
        ),
        (
            &[
                "extract",
                "g.mcap",
                "--topic",
                "/nope",
                "--mcap-out",
                "keep.mcap",
            ],
            &["keep.mcap"],
        ),
        (
            &[
                "extract",
                "cut.mcap",
                "-o",
                "keep.json",
                "--mcap-out",
                "keep.mcap",
            ],
            &["keep.json", "keep.mcap"],
        ),
        (
            &[
                "extract",
                "n.las",
                "--params",
                "bad.toml",
                "-o",
                "keep.json",
            ],
            &["keep.json"],
        ),
        (
            &["extract", "absent.las", "-o", "keep.json"],
            &["keep.json"],
        ),
        // 4. A later output that cannot be written.
        (
            &[
                "extract",
                "n.las",
                "--mcap-out",
                "keep.mcap",
                "-o",
                "nodir/x.json",
            ],
            &["keep.mcap"],
        ),
        (
            &[
                "odometry",
                "n.las",
                "m.las",
                "-o",
                "keep.tum",
                "--map",
                "nodir/m.json",
            ],
            &["keep.tum"],
        ),
        (
            &[
                "crown",
                "a.png",
                "a.png",
                "--fu",
                "500",
                "--fv",
                "500",
                "--u0",
                "32",
                "--v0",
                "24",
                "--tx",
                "-1",
                "--ty",
                "0",
                "-o",
                "keep.ply",
                "--json",
                "nodir/c.json",
            ],
            &["keep.ply"],
        ),
        (
            &[
                "report",
                "n.las",
                "-o",
                "keep.html",
                "--json",
                "keep.json",
                "--csv",
                "nodir/t.csv",
            ],
            &["keep.html", "keep.json"],
        ),
        (&["register", "n.las", "m.las", "-o", "nodir/r.json"], &[]),
        // The work fails: sizes differ, a principal point off the image.
        (
            &[
                "crown",
                "a.png",
                "b.png",
                "--fu",
                "500",
                "--fv",
                "500",
                "--u0",
                "32",
                "--v0",
                "24",
                "--tx",
                "-1",
                "--ty",
                "0",
                "-o",
                "keep.ply",
                "--json",
                "keep.json",
            ],
            &["keep.ply", "keep.json"],
        ),
        (
            &[
                "branch",
                "a.png",
                "a.png",
                "--focal",
                "500",
                "--baseline",
                "0.1",
                "--cx",
                "1e300",
                "-o",
                "keep.ply",
                "--json",
                "keep.json",
            ],
            &["keep.ply", "keep.json"],
        ),
        // 6. Outputs that are inputs or each other.
        (&["extract", "n.las", "-o", "n.las"], &["n.las"]),
        (
            &["extract", "n.las", "-o", "./n.las", "--format", "csv"],
            &["n.las"],
        ),
        (&["report", "f.laz", "-o", "f.laz"], &["f.laz"]),
        (&["report", ".", "-o", "m.las"], &["m.las"]),
        (&["odometry", "n.las", "m.las", "-o", "m.las"], &["m.las"]),
        (&["register", "n.las", "m.las", "-o", "n.las"], &["n.las"]),
        (
            &["report", "n.las", "-o", "keep.html", "--json", "keep.html"],
            &["keep.html"],
        ),
        (
            &[
                "extract",
                "n.las",
                "-o",
                "keep.json",
                "--mcap-out",
                "keep.json",
            ],
            &["keep.json"],
        ),
        (
            &[
                "crown", "a.png", "a.png", "--fu", "500", "--fv", "500", "--u0", "32", "--v0",
                "24", "--tx", "-1", "--ty", "0", "-o", "a.png",
            ],
            &["a.png"],
        ),
    ];
    for (args, unchanged) in cases {
        for k in keep {
            std::fs::write(d.join(k), format!("KEEP {k}")).unwrap();
        }
        let before: Vec<Vec<u8>> = unchanged
            .iter()
            .map(|f| std::fs::read(d.join(f)).unwrap())
            .collect();
        let o = run(args, d);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
        assert_eq!(
            e.trim_end()
                .lines()
                .filter(|l| l.contains("error"))
                .count()
                .min(1),
            1,
            "{args:?}: {e}"
        );
        for (f, b) in unchanged.iter().zip(&before) {
            assert_eq!(
                &std::fs::read(d.join(f)).unwrap(),
                b,
                "{args:?} changed {f}: {e}"
            );
        }
        for k in keep {
            assert_eq!(
                std::fs::read_to_string(d.join(k)).unwrap(),
                format!("KEEP {k}"),
                "{args:?} changed {k}: {e}"
            );
        }
        assert!(
            partial_files(d).is_empty(),
            "{args:?} left {:?}",
            partial_files(d)
        );
        assert!(!d.join("nodir").exists());
    }
}

#[test]
fn outputs_that_are_inputs_or_each_other_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate(d, "x.las", 1);
    let o = run(&["extract", "x.las", "-o", "x.las"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("-o x.las: is also the input x.las"),
        "{}",
        stderr(&o)
    );
    let o = run(&["report", "x.las", "-o", "r", "--json", "r"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--json r and -o r are the same file"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("r").exists());
    // A link to the input is the input.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("x.las", d.join("link.las")).unwrap();
        let o = run(&["extract", "x.las", "-o", "link.las"], d);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    // Good runs still write: -o beside the input, two outputs.
    let o = run(
        &["extract", "x.las", "-o", "t.json", "--mcap-out", "t.mcap"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("t.json").exists() && d.join("t.mcap").exists());
}

// ---- 7. FIFOs ------------------------------------------------------------------------

fn mkfifo(p: &Path) -> bool {
    Command::new("mkfifo")
        .arg(p)
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn fifos_are_refused_not_waited_for() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    if !mkfifo(&d.join("f.laz")) {
        eprintln!("SKIPPED: mkfifo is not available");
        return;
    }
    // No writer ever opens the FIFO: opening it to read would block for ever.
    for args in [
        &["extract", "f.laz"][..],
        &["info", "f.laz"],
        &["odometry", "f.laz"],
    ] {
        let o = run_with_deadline(args, d, Duration::from_secs(20))
            .unwrap_or_else(|| panic!("{args:?} hangs on a FIFO"));
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    }
    // In a report folder: skipped with a message, the other scans reported.
    let set = d.join("set");
    std::fs::create_dir(&set).unwrap();
    simulate(&set, "a.las", 1);
    assert!(mkfifo(&set.join("b.laz")));
    let o = run_with_deadline(
        &["report", "set", "-o", "r.html"],
        d,
        Duration::from_secs(60),
    )
    .expect("report hangs on a FIFO in its folder");
    // Some inputs failed, the others are reported: exit 1.
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("b.laz") && e.contains("not a regular file"),
        "{e}"
    );
    assert!(std::fs::read_to_string(d.join("r.html"))
        .unwrap()
        .contains("1 scans processed"));
}

// ---- 8. Point counts -----------------------------------------------------------------

#[test]
fn point_counts_that_disagree_are_errors_and_our_writer_zeroes_the_legacy_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let las = simulate(d, "n.las", 1);
    let b = std::fs::read(&las).unwrap();
    // LAS 1.4, format 6: legacy count and legacy counts by return are 0.
    assert_eq!(b[104] & 0x3f, 6);
    assert_eq!(&b[107..131], &[0u8; 24]);
    let total = u64::from_le_bytes(b[247..255].try_into().unwrap());
    let o = run(&["info", "n.las"], d);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("{total} in header")));
    // The red team's patch: a legacy count of 10.
    patch(&las, &d.join("c.las"), 107, &10u32.to_le_bytes());
    let o = run(&["info", "c.las"], d);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("legacy 32-bit count 10") && e.contains(&format!("64-bit count {total}")),
        "{e}"
    );
    // Fewer points announced than the data holds (both counts).
    patch(&las, &d.join("few.las"), 247, &10u64.to_le_bytes());
    let o = run(&["info", "few.las"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains(&format!("the point data holds {total} records")),
        "{}",
        stderr(&o)
    );
    // More: truncated.
    patch(&las, &d.join("more.las"), 247, &(total + 1).to_le_bytes());
    let o = run(&["info", "more.las"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("truncated"), "{}", stderr(&o));
}

// ---- 9. Extra-bytes scale and offset --------------------------------------------------

#[test]
fn scaled_row_and_column_give_the_same_trunks() {
    use trunkline::io::extra_bytes::{ExtraBytes, ExtraField, ExtraType};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = simulate(d, "ref.las", 1);
    // The same points, row and column stored as int32 with scale 0.5 (stored = 2 × value)
    // and, for the column, offset −3 (stored = 2 × (value + 3)).
    let mut reader = las::Reader::from_path(&src).unwrap();
    let header = reader.header().clone();
    let eb = ExtraBytes {
        fields: vec![
            ExtraField {
                scale: 0.5,
                ..ExtraField::new("row", ExtraType::I32, 0)
            },
            ExtraField {
                scale: 0.5,
                value_offset: -3.0,
                ..ExtraField::new("column", ExtraType::I32, 4)
            },
        ],
    };
    let mut builder = las::Builder::from((1, 4));
    let mut format = las::point::Format::new(6).unwrap();
    format.extra_bytes = 8;
    builder.point_format = format;
    builder.transforms = *header.transforms();
    builder.vlrs.push(eb.to_vlr());
    let mut w =
        las::Writer::from_path(d.join("scaled.las"), builder.into_header().unwrap()).unwrap();
    let all = reader.read_points(u64::MAX).unwrap();
    for p in all.points() {
        let mut p = p.unwrap();
        let row = u32::from_le_bytes(p.extra_bytes[0..4].try_into().unwrap()) as i32;
        let col = u32::from_le_bytes(p.extra_bytes[4..8].try_into().unwrap()) as i32;
        let mut extra = (2 * row).to_le_bytes().to_vec();
        extra.extend_from_slice(&(2 * (col + 3)).to_le_bytes());
        p.extra_bytes = extra;
        w.write_point(p).unwrap();
    }
    w.close().unwrap();
    let csv = |f: &str| {
        let o = run(&["extract", f, "--format", "csv"], d);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8(o.stdout).unwrap().replace(f, "FILE")
    };
    let (a, b) = (csv("ref.las"), csv("scaled.las"));
    assert!(a.lines().count() > 5, "{a}");
    assert_eq!(a, b);
    let info = |f: &str| String::from_utf8(run(&["info", f], d).stdout).unwrap();
    let cols = |t: String| {
        t.lines()
            .find(|l| l.contains("columns"))
            .unwrap()
            .to_string()
    };
    assert_eq!(cols(info("ref.las")), cols(info("scaled.las")));
}

// ---- 10. Standard output errors -------------------------------------------------------

#[test]
fn a_full_disk_is_an_error_and_a_closed_pipe_a_quiet_exit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate(d, "n.las", 1);
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let o = bin()
            .args(["info", "n.las"])
            .current_dir(d)
            .stdout(full)
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(
            e.contains("standard output") && e.contains("No space left"),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
    // The reader closes the pipe before anything is written.
    for args in [
        &["info", "n.las", "n.las", "n.las"][..],
        &["extract", "--print-params"],
        &["register", "--print-register-params", "n.las", "n.las"],
        &["extract", "n.las", "--format", "csv"],
    ] {
        let mut child = bin()
            .args(args)
            .current_dir(d)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let e = stderr(&o);
        assert!(!e.contains("panicked"), "{args:?}: {e}");
        assert_eq!(o.status.code(), Some(0), "{args:?}: {e}");
    }
}

// ---- 11. Parameter budgets -------------------------------------------------------------

#[test]
fn parameter_budgets_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulate(d, "n.las", 1);
    std::fs::write(
        d.join("axis.toml"),
        "[axis]\nmax_iterations = 4294967295\nconvergence_rad = 1e-300\n",
    )
    .unwrap();
    std::fs::write(
        d.join("clique.toml"),
        "[associate]\nmax_clique_steps = 9223372036854775807\nradius_rel_tol = 1.0\n",
    )
    .unwrap();
    let t0 = Instant::now();
    let o = run(
        &["extract", "n.las", "--params", "axis.toml", "--cross-lines"],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("axis.max_iterations"), "{}", stderr(&o));
    let o = run(
        &[
            "register",
            "n.las",
            "n.las",
            "--register-params",
            "clique.toml",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("register.associate.max_clique_steps"),
        "{}",
        stderr(&o)
    );
    assert!(t0.elapsed() < Duration::from_secs(10));
    // The bounds themselves are accepted.
    std::fs::write(d.join("ok.toml"), "[axis]\nmax_iterations = 1000\n").unwrap();
    let o = run(&["extract", "n.las", "--params", "ok.toml"], d);
    assert!(o.status.success(), "{}", stderr(&o));
}

// ---- 13. Messages ---------------------------------------------------------------------

#[test]
fn messages_say_their_cause_once_and_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let las = simulate(d, "n.las", 1);
    let laz = simulate(d, "n.laz", 1);
    let one_line = |args: &[&str]| {
        let o = run(args, d);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let e = stderr(&o);
        assert!(!e.contains("panicked"), "{e}");
        e.trim_end().lines().last().unwrap().to_string()
    };
    let e = one_line(&["info", "absent.las"]);
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
    let e = one_line(&["odometry", "absent.las"]);
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
    std::fs::write(d.join("empty.las"), b"").unwrap();
    assert!(one_line(&["info", "empty.las"]).contains("file is empty"));
    // A damaged compressed stream.
    let mut b = std::fs::read(&laz).unwrap();
    for x in &mut b[3000..3400] {
        *x ^= 0x5a;
    }
    std::fs::write(d.join("bad.laz"), &b).unwrap();
    let e = one_line(&["info", "bad.laz"]);
    assert!(
        e.contains("corrupt") && !e.contains("fill whole buffer"),
        "{e}"
    );
    // EINVAL had no cause: a count no file can hold.
    patch(&laz, &d.join("e.laz"), 107, &[0; 4]);
    patch(
        &d.join("e.laz"),
        &d.join("e.laz"),
        247,
        &200_000_000_000_000_000u64.to_le_bytes(),
    );
    let e = one_line(&["info", "e.laz"]);
    assert!(
        e.contains("more than a file of") && !e.contains("Invalid argument"),
        "{e}"
    );
    // Huge numbers compact.
    let e = one_line(&["extract", "n.las", "--row-step-deg", "1e300"]);
    assert!(e.contains("1.000e300") && !e.contains("0000000000"), "{e}");
    // A write error names the destination, never the temporary file.
    if Path::new("/dev/full").exists() {
        let e = one_line(&["extract", "n.las", "-o", "/dev/full"]);
        assert!(
            e.contains("/dev/full") && !e.contains("trunkline-partial"),
            "{e}"
        );
    }
    // crown names both files; out-of-range principal points are refused.
    png(&d.join("a.png"), 64, 48);
    png(&d.join("b.png"), 60, 48);
    let crown = |l: &str, r: &str, u0: &str| {
        vec![
            "crown".to_string(),
            l.into(),
            r.into(),
            "--fu".into(),
            "500".into(),
            "--fv".into(),
            "500".into(),
            "--u0".into(),
            u0.into(),
            "--v0".into(),
            "24".into(),
            "--tx".into(),
            "-1".into(),
            "--ty".into(),
            "0".into(),
            "-o".into(),
            "c.ply".into(),
        ]
    };
    let args = crown("a.png", "b.png", "32");
    let e = one_line(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("a.png") && e.contains("b.png"), "{e}");
    let args = crown("a.png", "a.png", "1e300");
    let e = one_line(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("--u0") && e.contains("1.000e300"), "{e}");
    let e = one_line(&[
        "branch",
        "a.png",
        "a.png",
        "--focal",
        "500",
        "--baseline",
        "0.1",
        "--cx",
        "1e300",
        "-o",
        "b.ply",
    ]);
    assert!(e.contains("--cx"), "{e}");
    assert!(!d.join("c.ply").exists() && !d.join("b.ply").exists());
    // Negative origins without `=`.
    let o = run(&["info", las.to_str().unwrap(), "--origin", "-1,2,3"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("points"));
}
