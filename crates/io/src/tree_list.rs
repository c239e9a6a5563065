//! The tree list (`trunkline extract --format trees`): one row per trunk with the columns
//! foresters keep, in SI units, from the same [`TrunkRecord`] as every other output.
//! `docs/outputs.md` documents the columns.

use super::landmarks::{ScanRecord, SourceRecord, TrunkRecord};

/// Column names of [`tree_row`], in order.
pub const TREE_LIST_HEADER: [&str; 16] = [
    "source",
    "scan",
    "id",
    "x",
    "y",
    "z",
    "position_at",
    "dbh_m",
    "diameter_m",
    "length_m",
    "tilt_deg",
    "arc_coverage_deg",
    "fitting_error_m",
    "label",
    "ground_z_m",
    "ground_seen",
];

/// One tree-list row: position at breast height where the ground and DBH are known
/// (`position_at` = `breast_height`), else the axis bottom (`bottom`); `dbh_m` empty where
/// no DBH was measured, `diameter_m` always the trunk fit's 2R; tilt from vertical.
pub fn tree_row(source: &str, scan: &ScanRecord, t: &TrunkRecord) -> Vec<String> {
    let f = |v: f64| format!("{v:.6}");
    let opt = |v: Option<f64>| v.map(f).unwrap_or_default();
    let (p, at) = match t.dbh_position_m {
        Some(p) => (p, "breast_height"),
        None => (t.bottom_m, "bottom"),
    };
    vec![
        source.to_string(),
        scan.index.to_string(),
        t.id.to_string(),
        f(p[0]),
        f(p[1]),
        f(p[2]),
        at.to_string(),
        opt(t.dbh_m),
        f(2.0 * t.radius_m),
        f(t.length_m),
        format!("{:.3}", t.tilt_deg),
        t.dbh_arc_coverage_deg
            .map(|a| format!("{a:.1}"))
            .unwrap_or_default(),
        f(t.fitting_error_m),
        t.label.clone(),
        opt(t.ground_z_m),
        t.ground_seen
            .map(|g| u8::from(g).to_string())
            .unwrap_or_default(),
    ]
}

/// Every row of `records`, in order.
pub fn tree_rows(records: &[SourceRecord]) -> impl Iterator<Item = Vec<String>> + '_ {
    records.iter().flat_map(|r| {
        r.scans
            .iter()
            .flat_map(move |s| s.trunks.iter().map(move |t| tree_row(&r.source, s, t)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(dbh: bool) -> TrunkRecord {
        use crate::geometry::Vec3;
        // A 3-4-5 axis from (1, 2, 0) to (1, 5, 4), in a scan whose origin is (0, 0, 0).
        let t = crate::trunk::Trunk {
            id: 4,
            bottom_m: Vec3::new(1.0, 2.0, 0.0),
            top_m: Vec3::new(1.0, 5.0, 4.0),
            direction: Vec3::new(0.0, 0.6, 0.8),
            radius_m: 0.15,
            fitting_error_m: 0.002,
            label: crate::trunk::Label::Whole,
            sections: 1,
            circles: 10,
            points: 300,
            section_ids: Vec::new(),
            dbh: None,
        };
        let mut r = TrunkRecord::new(&t, [0.0; 3]);
        if dbh {
            r.dbh_m = Some(0.31);
            r.dbh_position_m = Some([1.0, 2.9, 1.2]);
            r.breast_height_m = Some(1.3);
            r.ground_z_m = Some(-0.1);
            r.ground_seen = Some(true);
            r.dbh_arc_coverage_deg = Some(270.0);
        }
        r
    }

    #[test]
    fn rows_match_the_header_and_the_geometry() {
        let scan = ScanRecord {
            index: 2,
            timestamp_s: None,
            points: 0,
            rows: 0,
            elapsed_s: 0.0,
            trunks: Vec::new(),
            stats: Default::default(),
            virtual_rows: None,
            warnings: Vec::new(),
        };
        let with = tree_row("a.laz", &scan, &record(true));
        assert_eq!(with.len(), TREE_LIST_HEADER.len());
        let col = |r: &[String], name: &str| {
            r[TREE_LIST_HEADER.iter().position(|h| *h == name).unwrap()].clone()
        };
        assert_eq!(col(&with, "y"), "2.900000");
        assert_eq!(col(&with, "position_at"), "breast_height");
        assert_eq!(col(&with, "dbh_m"), "0.310000");
        assert_eq!(col(&with, "diameter_m"), "0.300000");
        // 3-4-5 axis: length 5 m, tilt acos(0.8) = 36.870°.
        assert_eq!(col(&with, "length_m"), "5.000000");
        assert_eq!(col(&with, "tilt_deg"), "36.870");
        assert_eq!(col(&with, "ground_seen"), "1");
        let without = tree_row("a.laz", &scan, &record(false));
        assert_eq!(col(&without, "position_at"), "bottom");
        assert_eq!(col(&without, "x"), "1.000000");
        assert_eq!(col(&without, "dbh_m"), "");
        assert_eq!(col(&without, "ground_seen"), "");
    }
}
