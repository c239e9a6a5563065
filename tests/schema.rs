//! The trunk record's documentation against the binary's output: every JSON field and CSV
//! column that `extract` and `report` write is in the table of `docs/outputs.md`, and
//! every name there is written by one of them.

mod support;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
}

/// The names in backticks of the first two columns of the trunk-record table.
fn documented() -> (BTreeSet<String>, BTreeSet<String>) {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/outputs.md"))
            .unwrap();
    let table = doc
        .split("## The trunk record")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    let ticked = |cell: &str| -> Vec<String> {
        cell.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect()
    };
    let (mut csv, mut json) = (BTreeSet::new(), BTreeSet::new());
    for line in table
        .lines()
        .filter(|l| l.starts_with("| `") || l.starts_with("| —"))
    {
        let cells: Vec<&str> = line.split('|').collect();
        csv.extend(ticked(cells[1]));
        json.extend(ticked(cells[2]));
    }
    (csv, json)
}

#[test]
fn the_documented_trunk_record_is_what_the_binary_writes() {
    let (doc_csv, doc_json) = documented();
    let dir = tempfile::tempdir().unwrap();
    // A row-pipeline scan and a merged multi-view plot (ground and DBH fields).
    let plot = dir.path().join("plot.laz");
    support::write_merged_plot(&plot);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut json_fields = BTreeSet::new();
    let mut csv_columns = BTreeSet::new();
    for scan in [root.join("scans/normal.laz"), plot.clone()] {
        let out = bin()
            .arg("extract")
            .arg(&scan)
            .args(["--format", "json"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(doc["schema_version"], 2);
        json_fields.extend(["source".to_string()]);
        for s in doc["scans"].as_array().unwrap() {
            json_fields.extend(["index", "timestamp_s"].map(str::to_string));
            for t in s["trunks"].as_array().unwrap() {
                json_fields.extend(t.as_object().unwrap().keys().cloned());
            }
        }
        let out = bin()
            .arg("extract")
            .arg(&scan)
            .args(["--format", "csv"])
            .output()
            .unwrap();
        let text = String::from_utf8(out.stdout).unwrap();
        csv_columns.extend(text.lines().next().unwrap().split(',').map(str::to_string));
    }
    assert!(json_fields.contains("dbh_m") && json_fields.contains("dbh_position_m"));
    let missing_json: Vec<_> = json_fields.difference(&doc_json).collect();
    assert!(
        missing_json.is_empty(),
        "JSON fields not documented: {missing_json:?}"
    );
    let missing_csv: Vec<_> = csv_columns.difference(&doc_csv).collect();
    assert!(
        missing_csv.is_empty(),
        "CSV columns not documented: {missing_csv:?}"
    );
    let unwritten_json: Vec<_> = doc_json.difference(&json_fields).collect();
    assert!(
        unwritten_json.is_empty(),
        "documented, never written: {unwritten_json:?}"
    );
    let unwritten_csv: Vec<_> = doc_csv.difference(&csv_columns).collect();
    assert!(
        unwritten_csv.is_empty(),
        "documented, never written: {unwritten_csv:?}"
    );

    // The report: the same trunk record, then the truth columns.
    let (html, json, csv) = (
        dir.path().join("r.html"),
        dir.path().join("r.json"),
        dir.path().join("r.csv"),
    );
    let out = bin()
        .arg("report")
        .arg(root.join("scans/normal.laz"))
        .arg("-o")
        .arg(&html)
        .arg("--json")
        .arg(&json)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let header: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let n = trunkline::io::landmarks::CSV_HEADER.len();
    assert_eq!(
        header[..n],
        trunkline::io::landmarks::CSV_HEADER.map(String::from)
    );
    assert_eq!(
        header[n..],
        [
            "scene",
            "radius_error_m",
            "position_error_m",
            "axis_error_deg"
        ]
        .map(String::from)
    );
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(r["schema_version"], 2);
    let t = &r["scans"][0]["trunks"][0];
    for k in t.as_object().unwrap().keys().filter(|k| *k != "truth") {
        assert!(
            doc_json.contains(k),
            "report trunk field {k} not documented"
        );
    }
    assert!(t["truth"]["radius_error_m"].is_number());
}
