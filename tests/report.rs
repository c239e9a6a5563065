//! `trunkline report` end to end: numbers against independent computations,
//! HTML well-formedness and figure count, bad input, atomic outputs.

mod support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_trunkline");

fn trunkline(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run trunkline")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Simulates one nodding scan per scene kind into `dir`.
fn simulate_set(dir: &Path) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    [("normal", 11), ("cluttered", 12), ("sloped", 13)]
        .iter()
        .map(|(kind, seed)| {
            let out = dir.join(format!("{seed}_{kind}.laz"));
            let o = trunkline(&[
                "simulate",
                "--scene",
                kind,
                "--seed",
                &seed.to_string(),
                "-o",
                s(&out),
            ]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            out
        })
        .collect()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

/// A tiny HTML checker: every non-void element closed in order; returns the tag names
/// of the opening tags (lower case) in document order.
fn check_html(html: &str) -> Vec<String> {
    const VOID: [&str; 6] = ["meta", "br", "hr", "img", "input", "link"];
    let mut stack: Vec<String> = Vec::new();
    let mut opened = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find('<') {
        let after = &rest[i + 1..];
        let j = after.find('>').expect("unterminated tag");
        let tag = &after[..j];
        rest = &after[j + 1..];
        if tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let top = stack.pop().unwrap_or_else(|| panic!("stray </{name}>"));
            assert_eq!(top, name.trim(), "</{name}> closes <{top}>");
            continue;
        }
        let name: String = tag
            .split(|c: char| c.is_whitespace() || c == '/')
            .next()
            .unwrap()
            .to_ascii_lowercase();
        assert!(!name.is_empty(), "empty tag");
        assert!(!tag.contains('<'), "`<` inside tag <{tag}>");
        opened.push(name.clone());
        if name == "style" {
            let end = rest.find("</style>").expect("unterminated style");
            assert!(!rest[..end].contains('<'));
            rest = &rest[end..];
        }
        if !(tag.ends_with('/') || VOID.contains(&name.as_str())) {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    opened
}

#[test]
fn json_numbers_match_an_independent_extraction() {
    let dir = tempfile::tempdir().unwrap();
    let files = simulate_set(&dir.path().join("set"));
    let (html, json, csv) = (
        dir.path().join("r.html"),
        dir.path().join("r.json"),
        dir.path().join("t.csv"),
    );
    let o = trunkline(&[
        "report",
        s(&dir.path().join("set")),
        "-o",
        s(&html),
        "--json",
        s(&json),
        "--csv",
        s(&csv),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("3 scans"), "{stderr}");
    let r = read_json(&json);

    // Independently: `trunkline extract --format json` on the same files.
    let mut args = vec!["extract", "--format", "jsonl"];
    args.extend(files.iter().map(|f| s(f)));
    let o = trunkline(&args);
    assert!(o.status.success());
    let mut ek = Vec::new();
    let mut labels = std::collections::HashMap::new();
    let mut per_scan = Vec::new();
    for line in String::from_utf8(o.stdout).unwrap().lines() {
        let doc: Value = serde_json::from_str(line).unwrap();
        let scan = &doc["scans"][0];
        let e: Vec<f64> = scan["trunks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["fitting_error_m"].as_f64().unwrap())
            .collect();
        for t in scan["trunks"].as_array().unwrap() {
            *labels
                .entry(t["label"].as_str().unwrap().to_string())
                .or_insert(0u64) += 1;
        }
        per_scan.push((
            doc["source"].as_str().unwrap().to_string(),
            scan.clone(),
            e.clone(),
        ));
        ek.extend(e);
    }
    let n = ek.len() as f64;
    assert!(n > 10.0, "too few trunks to test: {n}");
    let set = &r["set"];
    assert_eq!(set["scans"], 3);
    assert_eq!(set["failed"], 0);
    assert_eq!(set["trunks"].as_u64().unwrap(), ek.len() as u64);
    let mean = ek.iter().sum::<f64>() / n;
    let mean_abs = ek.iter().map(|e| e.abs()).sum::<f64>() / n;
    let below = ek.iter().filter(|e| e.abs() < 0.005).count() as f64 / n;
    assert!(close(set["mean_fitting_error_m"].as_f64().unwrap(), mean));
    assert!(close(
        set["mean_abs_fitting_error_m"].as_f64().unwrap(),
        mean_abs
    ));
    assert!(close(set["share_below_5mm"].as_f64().unwrap(), below));
    for (key, label) in [
        ("whole", "WHOLE"),
        ("non_branched", "NON_BRANCHED"),
        ("branched", "BRANCHED"),
    ] {
        assert_eq!(
            set["labels"][key].as_u64().unwrap(),
            labels.get(label).copied().unwrap_or(0)
        );
    }
    // Per scan, in input (file name) order: counts, points, per-trunk values.
    let scans = r["scans"].as_array().unwrap();
    assert_eq!(scans.len(), 3);
    for (rs, (source, es, e)) in scans.iter().zip(&per_scan) {
        assert_eq!(rs["source"].as_str().unwrap(), source);
        assert_eq!(rs["points"], es["points"]);
        let trunks = rs["trunks"].as_array().unwrap();
        assert_eq!(trunks.len(), e.len());
        for (t, et) in trunks.iter().zip(es["trunks"].as_array().unwrap()) {
            assert!(close(
                t["fitting_error_m"].as_f64().unwrap(),
                et["fitting_error_m"].as_f64().unwrap()
            ));
            assert!(close(
                t["radius_m"].as_f64().unwrap(),
                et["radius_m"].as_f64().unwrap()
            ));
            assert_eq!(t["label"], et["label"]);
            let (b, tp) = (&et["bottom_m"], &et["top_m"]);
            let len = (0..3)
                .map(|i| (tp[i].as_f64().unwrap() - b[i].as_f64().unwrap()).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(close(t["length_m"].as_f64().unwrap(), len));
        }
    }
    // Groups: one per scene kind, summing to the set.
    let groups = r["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 3);
    let g_trunks: u64 = groups.iter().map(|g| g["trunks"].as_u64().unwrap()).sum();
    assert_eq!(g_trunks, ek.len() as u64);

    // Truth: recall over "any point" trees, recomputed with the library.
    let (mut detectable, mut detected, mut matched) = (0usize, 0usize, 0usize);
    for f in &files {
        let scan = trunkline::io::read_las(f, &Default::default())
            .unwrap()
            .scan;
        let truth = trunkline::io::truth::find_truth(f).unwrap().unwrap();
        let ex = trunkline::trunk::extract(&scan, &Default::default()).unwrap();
        let ev = trunkline::eval::evaluate(&ex.trunks, &truth, 12);
        detectable += ev.detectable;
        detected += ev.detected;
        matched += ev.matched_trunks;
    }
    let t = &set["truth"];
    assert_eq!(t["scans"], 3);
    assert_eq!(t["detectable_any"].as_u64().unwrap(), detectable as u64);
    assert_eq!(t["detected_any"].as_u64().unwrap(), detected as u64);
    assert_eq!(t["matched_trunks"].as_u64().unwrap(), matched as u64);
    assert!(close(t["precision"].as_f64().unwrap(), matched as f64 / n));
    assert!(t["recall"].as_f64().unwrap() > 0.5);

    // CSV: one row per trunk plus the header.
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count();
    assert_eq!(rows, ek.len() + 1);

    // HTML: well formed, self-contained, one <svg> per figure: histogram, e_k vs range,
    // radius error (truth), side view, DBH histogram (single scans measure DBH where
    // they see the ground), one map per scan.
    let page = std::fs::read_to_string(&html).unwrap();
    let tags = check_html(&page);
    assert_eq!(tags.iter().filter(|t| *t == "svg").count(), 5 + 3);
    assert_eq!(page.matches("<svg").count(), 8);
    for kind in [
        "ek-histogram",
        "ek-range",
        "radius-error",
        "side-view",
        "dbh-histogram",
    ] {
        assert_eq!(
            page.matches(&format!("data-figure=\"{kind}\"")).count(),
            1,
            "{kind}"
        );
    }
    assert_eq!(page.matches("data-figure=\"scan-map\"").count(), 3);
    for banned in ["<script", "<link", "<img", "src=", "url(", "@import"] {
        assert!(!page.contains(banned), "{banned}");
    }
    assert_eq!(
        page.matches("http").count(),
        page.matches("http://www.w3.org/2000/svg").count()
    );
    assert!(page.contains("@media print"));
}

#[test]
fn bad_inputs_are_reported_and_the_rest_still_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = simulate_set(&d.join("good"));
    let empty = d.join("empty");
    let junk = d.join("junk");
    std::fs::create_dir(&empty).unwrap();
    std::fs::create_dir(&junk).unwrap();
    std::fs::write(junk.join("readme.txt"), "not a scan").unwrap();
    let broken = d.join("broken.laz");
    std::fs::write(&broken, b"this is not a LAZ file").unwrap();
    let missing = d.join("missing.las");
    let out = d.join("out");
    std::fs::create_dir(&out).unwrap();
    let (html, json) = (out.join("r.html"), out.join("r.json"));
    let o = trunkline(&[
        "report",
        s(&good[0]),
        s(&empty),
        s(&junk),
        s(&broken),
        s(&missing),
        "-o",
        s(&html),
        "--json",
        s(&json),
    ]);
    // Some inputs failed, the good one is reported: exit 1.
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("empty folder"), "{err}");
    assert!(err.contains("1 other files ignored"), "{err}");
    assert!(err.contains("broken.laz"), "{err}");
    assert!(err.contains("missing.las"), "{err}");
    assert!(err.contains("4 FAILED"), "{err}");
    assert!(err.contains("4 input(s) or scan(s) failed"), "{err}");
    // Both outputs written for what succeeded, nothing else left in the folder.
    let r = read_json(&json);
    assert_eq!(r["set"]["scans"], 1);
    assert_eq!(r["set"]["failed"], 4);
    let failures = r["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 4);
    assert!(failures
        .iter()
        .all(|f| !f["error"].as_str().unwrap().is_empty()));
    let page = std::fs::read_to_string(&html).unwrap();
    check_html(&page);
    assert!(page.contains("Failures (4)"));
    assert!(page.contains("broken.laz"));
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["r.html", "r.json"]);

    // Nothing readable at all: still a report (empty), still exit 2.
    let o = trunkline(&["report", s(&empty), "-o", s(&html)]);
    assert_eq!(o.status.code(), Some(2));
    let page = std::fs::read_to_string(&html).unwrap();
    check_html(&page);
    assert!(page.contains("0 scans processed, 1 failed"));
}

#[test]
fn output_in_a_missing_folder_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let good = simulate_set(&dir.path().join("good"));
    let html = dir.path().join("nope").join("r.html");
    let o = trunkline(&["report", s(&good[0]), "-o", s(&html)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("does not exist"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!dir.path().join("nope").exists());
    // A missing folder for --json fails before anything is written, too.
    let ok = dir.path().join("r.html");
    let o = trunkline(&[
        "report",
        s(&good[0]),
        "-o",
        s(&ok),
        "--json",
        s(&dir.path().join("nope/r.json")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!ok.exists());
}

#[test]
fn cross_lines_flag_runs_the_pass_in_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let scan = concat!(env!("CARGO_MANIFEST_DIR"), "/scans/normal.laz");
    let run = |extra: &[&str], name: &str| {
        let (html, json) = (
            dir.path().join(format!("{name}.html")),
            dir.path().join(format!("{name}.json")),
        );
        let mut args = vec!["report", scan, "-o", s(&html), "--json", s(&json)];
        args.extend_from_slice(extra);
        let o = trunkline(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (read_json(&json), std::fs::read_to_string(&html).unwrap())
    };
    let (rows, rows_html) = run(&[], "rows");
    let (cross, cross_html) = run(&["--cross-lines"], "cross");
    assert_eq!(rows["set"]["timings"]["cross_s"].as_f64(), Some(0.0));
    assert!(cross["set"]["timings"]["cross_s"].as_f64().unwrap() > 0.0);
    assert!(!rows_html.contains("cross lines") && cross_html.contains("cross lines"));
}

#[test]
fn maps_print_trunk_ids_and_say_when_there_is_nothing_to_draw() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = simulate_set(&d.join("good"));
    // A cloud high above the sensor: no trunk, no point in the map slice.
    let sky = d.join("sky.las");
    let pts: Vec<[f64; 3]> = (0..400)
        .map(|k| {
            let a = k as f64 * 0.05;
            [6.0 * a.cos(), 6.0 * a.sin(), 5.0 + 0.001 * k as f64]
        })
        .collect();
    support::write_plain_las(&sky, &pts);
    let html = d.join("r.html");
    let o = trunkline(&["report", s(&good[0]), s(&sky), "-o", s(&html)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(&html).unwrap();
    check_html(&page);
    assert!(
        page.contains("Nothing to draw: no trunk"),
        "no words for the empty map"
    );
    let r = read_json_of(&good[0]);
    let ids = page.matches(r#"class="trunk-id""#).count();
    assert_eq!(ids, r, "one printed id per trunk of the good scan");
}

/// Trunks `extract` finds in `scan`.
fn read_json_of(scan: &Path) -> usize {
    let o = trunkline(&["extract", s(scan), "--format", "json"]);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["scans"][0]["trunks"].as_array().unwrap().len()
}

/// A merged submap in a report goes through the stem pipeline, as `extract` sends it:
/// the same stems with their DBH, a stem map of the points around breast height above
/// the ground (not a sensor-frame slice, and no sensor), and a DBH histogram.
#[test]
fn a_multiview_plot_is_reported_with_its_stems_dbh_and_a_stem_map() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plot = d.join("plot.las");
    support::write_merged_plot(&plot);
    let single = simulate_set(&d.join("single"));
    let (html, json) = (d.join("r.html"), d.join("r.json"));
    let o = trunkline(&[
        "report",
        s(&plot),
        s(&single[0]),
        "-o",
        s(&html),
        "--json",
        s(&json),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_json(&json);
    let scans = r["scans"].as_array().unwrap();
    let by_source = |p: &Path| {
        scans
            .iter()
            .find(|x| x["source"] == s(p))
            .unwrap_or_else(|| panic!("no scan of {}", p.display()))
    };
    let (p, one) = (by_source(&plot), by_source(&single[0]));
    assert_eq!(p["view"], "multi-view");
    assert_eq!(one["view"], "single-view");
    // The same stems as extract finds, each with a DBH.
    let e = trunkline(&["extract", s(&plot), "--format", "json"]);
    assert!(e.status.success());
    let ex: Value = serde_json::from_slice(&e.stdout).unwrap();
    let want = ex["scans"][0]["trunks"].as_array().unwrap();
    let got = p["trunks"].as_array().unwrap();
    assert!(got.len() >= 10, "{} stems", got.len());
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g["dbh_m"], w["dbh_m"]);
        assert!(g["dbh_m"].as_f64().unwrap() > 0.0);
        assert_eq!(g["dbh_position_m"], w["dbh_position_m"]);
    }
    let page = std::fs::read_to_string(&html).unwrap();
    check_html(&page);
    assert!(page.contains(r#"data-figure="dbh-histogram""#));
    // Both maps, the plot's and the single scan's, are slices above the ground.
    assert_eq!(
        page.matches("between 0.8 m and 1.8 m above the ground")
            .count(),
        2,
        "{page}"
    );
    assert!(!page.contains("in height in the sensor frame"));
    assert_eq!(
        page.matches(r#"class="trunk-id""#).count(),
        got.len() + one["trunks"].as_array().unwrap().len()
    );
    // Sensor triangles: one on the single scan's map, none on the plot's, and one in
    // the side view when it shows the single scan.
    let side_is_plot = page.contains("a multi-view cloud, kept up to the stem band");
    assert_eq!(
        page.matches(r##"l5 9h-10z" fill="#000""##).count(),
        if side_is_plot { 1 } else { 2 }
    );
}
