//! Plumbing a user expects: one JSON document for several inputs (JSON Lines on request),
//! the format of `-o FILE` from its extension, `-o -` for standard output, and exit code 1 when some inputs failed while the others
//! were processed (2 when nothing could be done).

use std::process::{Command, Output};

fn trunkline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .output()
        .unwrap()
}

/// A source object without its timings: source and trunks.
fn trunks(v: &serde_json::Value) -> (serde_json::Value, serde_json::Value) {
    (v["source"].clone(), v["scans"][0]["trunks"].clone())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn several_inputs_make_one_json_document_and_jsonl_streams_them() {
    let files = ["scans/normal.laz", "scans/cluttered.laz"];
    let mut args = vec!["extract", "--format", "json"];
    args.extend(files);
    let o = trunkline(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sources: Vec<&str> = doc
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["source"].as_str().unwrap())
        .collect();
    assert_eq!(sources, files);
    // One input: the source's object itself, as before.
    let o = trunkline(&["extract", "--format", "json", files[0]]);
    let one: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(one["source"], files[0]);
    assert_eq!(trunks(&one), trunks(&doc[0]));
    // JSON Lines: the same objects, one per line.
    args[2] = "jsonl";
    let o = trunkline(&args);
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(trunks(&lines[0]), trunks(&doc[0]));
    assert_eq!(trunks(&lines[1]), trunks(&doc[1]));
}

/// Without `--format`, `-o FILE` writes the format its extension names.
#[test]
fn the_output_extension_chooses_the_format() {
    let dir = tempfile::tempdir().unwrap();
    let files = ["scans/normal.laz", "scans/cluttered.laz"];
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    for (name, first) in [
        ("t.csv", "source,scan,"),
        ("t.CSV", "source,scan,"),
        ("t.jsonl", "{\"schema_version\""),
        ("t.json", "["),
        ("t.out", "["),
    ] {
        let out = path(name);
        let o = trunkline(&["extract", "-q", files[0], files[1], "-o", &out]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(
            text.starts_with(first),
            "{name}: {}",
            &text[..40.min(text.len())]
        );
        if name == "t.jsonl" {
            assert_eq!(text.lines().count(), 2);
        }
    }
    let out = path("t.ply");
    let o = trunkline(&["extract", "-q", files[0], "-o", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&out).unwrap().starts_with(b"ply"));
    // `--format` wins over the extension.
    let out = path("u.csv");
    let o = trunkline(&["extract", "-q", files[0], "--format", "json", "-o", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with('{'));
}

#[test]
fn dash_output_is_standard_output_and_creates_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .current_dir(dir.path())
        .args(["extract", "--format", "csv", "-o", "-"])
        .arg(std::env::current_dir().unwrap().join("scans/normal.laz"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("source,scan,"));
    assert!(!dir.path().join("-").exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn some_inputs_failing_exit_1_and_all_failing_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.las");
    std::fs::write(&bad, b"LASF but nothing a reader can use").unwrap();
    let bad = bad.to_str().unwrap();
    let out = dir.path().join("r.html");
    let out = out.to_str().unwrap();
    // report goes on past a bad file: the good one is reported, the exit code says 1.
    let o = trunkline(&["report", "scans/normal.laz", bad, "-o", out]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 input(s) or scan(s) failed"),
        "{}",
        stderr(&o)
    );
    assert!(std::path::Path::new(out).exists());
    // extract does the same: the good file's trunks are written, the bad one is named.
    let csv = dir.path().join("t.csv");
    let o = trunkline(&[
        "extract",
        "scans/normal.laz",
        bad,
        "-o",
        csv.to_str().unwrap(),
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.las"), "{}", stderr(&o));
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        rows.lines()
            .filter(|l| l.starts_with("scans/normal.laz,"))
            .count(),
        14,
        "{rows}"
    );
    // Nothing succeeded: 2, and no output.
    let o = trunkline(&[
        "extract",
        bad,
        bad,
        "-o",
        dir.path().join("none.csv").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!dir.path().join("none.csv").exists());
    std::fs::remove_file(out).unwrap();
    let o = trunkline(&["report", bad, "-o", out]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // A usage error: 2.
    let o = trunkline(&["extract", "--format", "yaml", "scans/normal.laz"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("expected json, jsonl, csv, trees, table or ply"));
}
