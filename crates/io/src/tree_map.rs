//! Tree maps for relocalisation: a forest inventory (CSV) or the landmark map that
//! `trunkline odometry --map` writes (JSON).
//!
//! CSV: a header row naming at least `x` and `y` (case and spaces ignored; `easting` /
//! `northing` also accepted), optionally `z` (ground elevation at the stem) and `dbh_m`
//! or `dbh_cm`; other columns are ignored. The delimiter is `,`, or `;` / tab when the
//! header holds that and no comma. Coordinates are read as `f64`, so UTM-sized values
//! keep millimetres. A row whose `x` or `y` is empty, not a number or not finite is
//! skipped and counted ([`LoadedMap::skipped_rows`]; the caller says so), as is a row
//! whose optional value is text; an empty or NaN optional value means "unknown". A file
//! with no valid row is an error.
//!
//! JSON: the document `odometry --map` writes (`{"landmarks": [...]}`) or a bare array of
//! its records.

use crate::{Error, Result};
use std::path::Path;
use trunkline_core::localize::map::MapRecord;
use trunkline_core::localize::relocate::MapTree;

/// A map read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedMap {
    /// The trees, in file order.
    pub trees: Vec<MapTree>,
    /// Rows left out (missing or non-finite coordinates, text in a number column).
    pub skipped_rows: usize,
    /// File line of the first skipped row (1-based, header = 1).
    pub first_skipped_line: Option<usize>,
}

#[derive(serde::Deserialize)]
struct MapDocument {
    landmarks: Vec<MapRecord>,
}

/// Reads a tree map (module docs), by content: JSON when it starts with `{` or `[`.
pub fn read_tree_map(path: &Path) -> Result<LoadedMap> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8(bytes).map_err(|_| Error::format(path, "not UTF-8 text"))?;
    let start = text.trim_start();
    if start.is_empty() {
        return Err(Error::format(path, "the map file is empty"));
    }
    let map = if start.starts_with('{') || start.starts_with('[') {
        parse_json(&text).map_err(|m| Error::format(path, m))?
    } else {
        parse_csv(&text).map_err(|m| Error::format(path, m))?
    };
    if map.trees.is_empty() {
        return Err(Error::format(path, "the map holds no trees"));
    }
    Ok(map)
}

fn parse_json(text: &str) -> std::result::Result<LoadedMap, String> {
    let records: Vec<MapRecord> = if text.trim_start().starts_with('[') {
        serde_json::from_str(text).map_err(|e| format!("not a list of map trunks: {e}"))?
    } else {
        serde_json::from_str::<MapDocument>(text)
            .map_err(|e| format!("not an odometry map (needs \"landmarks\"): {e}"))?
            .landmarks
    };
    let mut out = LoadedMap {
        trees: Vec::with_capacity(records.len()),
        skipped_rows: 0,
        first_skipped_line: None,
    };
    for (i, r) in records.iter().enumerate() {
        let t = MapTree::from_record(r);
        let finite =
            r.bottom_m.iter().chain(&r.top_m).all(|v| v.is_finite()) && r.radius_m.is_finite();
        if finite {
            out.trees.push(t);
        } else {
            out.skipped_rows += 1;
            out.first_skipped_line.get_or_insert(i + 1);
        }
    }
    Ok(out)
}

fn column(header: &[String], names: &[&str]) -> Option<usize> {
    header.iter().position(|h| names.contains(&h.as_str()))
}

fn parse_csv(text: &str) -> std::result::Result<LoadedMap, String> {
    let first = text.lines().next().unwrap_or("");
    let delimiter = if first.contains(',') {
        b','
    } else if first.contains(';') {
        b';'
    } else if first.contains('\t') {
        b'\t'
    } else {
        b','
    };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| format!("cannot read the header: {e}"))?
        .iter()
        .map(|h| h.trim().to_ascii_lowercase().replace(' ', "_"))
        .collect();
    let (Some(ix), Some(iy)) = (
        column(&header, &["x", "x_m", "easting"]),
        column(&header, &["y", "y_m", "northing"]),
    ) else {
        return Err(format!(
            "the header needs columns `x` and `y` (found: {})",
            header.join(", ")
        ));
    };
    let iz = column(&header, &["z", "z_m", "elevation"]);
    let dbh = column(&header, &["dbh_m"])
        .map(|i| (i, 1.0))
        .or_else(|| column(&header, &["dbh_cm"]).map(|i| (i, 0.01)));
    let mut out = LoadedMap {
        trees: Vec::new(),
        skipped_rows: 0,
        first_skipped_line: None,
    };
    for (k, rec) in reader.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| format!("line {line}: {e}"))?;
        let num = |i: usize| rec.get(i).map(str::trim).unwrap_or("");
        let required = |i: usize| num(i).parse::<f64>().ok().filter(|v| v.is_finite());
        // Empty or NaN: unknown; other text: a bad row.
        let optional = |i: Option<usize>| -> std::result::Result<Option<f64>, ()> {
            let Some(i) = i else { return Ok(None) };
            let s = num(i);
            if s.is_empty() {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                Ok(v) if v.is_nan() => Ok(None),
                _ => Err(()),
            }
        };
        let row = (|| {
            let (x, y) = (required(ix)?, required(iy)?);
            let z = optional(iz).ok()?;
            let d = optional(dbh.map(|d| d.0)).ok()?;
            Some(MapTree {
                x_m: x,
                y_m: y,
                z_m: z,
                dbh_m: d.map(|v| v * dbh.map_or(1.0, |d| d.1)).filter(|v| *v > 0.0),
                axis_m: None,
            })
        })();
        match row {
            Some(t) => out.trees.push(t),
            None => {
                out.skipped_rows += 1;
                out.first_skipped_line.get_or_insert(line);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_columns_units_and_bad_rows() {
        let m = parse_csv(
            "id; X ;Y;z;dbh_cm;species\n1;512345.125;5234567.5;301.2;24;spruce\n2;NaN;5234568;;;pine\n3;512350;5234570;nan;30;\n4;512351;5234571;abc;30;\n",
        )
        .unwrap();
        assert_eq!(m.trees.len(), 2);
        assert_eq!((m.skipped_rows, m.first_skipped_line), (2, Some(3)));
        assert_eq!(m.trees[0].x_m, 512345.125);
        assert_eq!(m.trees[0].z_m, Some(301.2));
        assert!((m.trees[0].dbh_m.unwrap() - 0.24).abs() < 1e-12);
        assert_eq!(m.trees[1].z_m, None);
        let e = parse_csv("a,b\n1,2\n").unwrap_err();
        assert!(e.contains("`x` and `y`") && e.contains("a, b"), "{e}");
        let m = parse_csv("x,y,dbh_m\n1,2,0.3\n").unwrap();
        assert_eq!(m.trees[0].dbh_m, Some(0.3));
    }

    #[test]
    fn odometry_map_document() {
        let doc = r#"{"frame":"first scan","scans":3,"landmarks":[{"id":0,"bottom":[1,2,-1],"top":[1,2,4],"direction":[0,0,1],"radius":0.2,"observations":3,"last_seen":2}]}"#;
        let m = parse_json(doc).unwrap();
        assert_eq!(m.trees.len(), 1);
        assert_eq!(m.trees[0].axis_m.unwrap()[1], [1.0, 2.0, 4.0]);
        assert!(parse_json(r#"{"trees":[]}"#).is_err());
    }
}
