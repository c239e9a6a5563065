//! The coordinate reference system a LAS/LAZ header declares, in words: the name and
//! EPSG code of an OGC WKT record (user `LASF_Projection`, record 2112 or 2111), or the
//! EPSG codes and citation of GeoTIFF keys (records 34735–34737).

/// GeoTIFF key: projected CRS (ProjectedCSTypeGeoKey).
const PROJECTED_KEY: u16 = 3072;
/// GeoTIFF key: geographic CRS (GeographicTypeGeoKey).
const GEOGRAPHIC_KEY: u16 = 2048;
/// GeoTIFF key: vertical CRS (VerticalCSTypeGeoKey).
const VERTICAL_KEY: u16 = 4096;
/// GeoTIFF citation keys, most specific first: PCSCitation, GTCitation, GeogCitation.
const CITATION_KEYS: [u16; 3] = [3073, 1026, 2049];
/// GeoTIFF "user-defined" code.
const USER_DEFINED: u16 = 32767;

/// True for a VLR that carries the CRS (user `LASF_Projection`, any record).
pub fn is_crs_vlr(v: &las::Vlr) -> bool {
    v.user_id.trim_end_matches('\0') == "LASF_Projection"
}

/// The header's CRS in words, `None` when it declares none.
pub fn describe_crs(header: &las::Header) -> Option<String> {
    let wkt = header
        .all_vlrs()
        .find(|v| is_crs_vlr(v) && matches!(v.record_id, 2112 | 2111));
    if let Some(v) = wkt {
        return Some(describe_wkt(&String::from_utf8_lossy(&v.data)));
    }
    match header.get_geotiff_crs() {
        Ok(Some(g)) => Some(describe_geotiff(&g.entries)),
        Ok(None) => header
            .all_vlrs()
            .any(is_crs_vlr)
            .then(|| "unreadable projection records".to_string()),
        Err(e) => Some(format!("GeoTIFF keys (unreadable: {e})")),
    }
}

/// `WKT "NAME" (EPSG:CODE)`: the first quoted string is the CRS name; the authority
/// of the outermost CRS is the last `AUTHORITY["EPSG","…"]` (WKT 1) or `ID["EPSG",…]`
/// (WKT 2) at nesting depth 1.
pub fn describe_wkt(wkt: &str) -> String {
    let wkt = wkt.trim_end_matches('\0').trim();
    let name = wkt
        .split('"')
        .nth(1)
        .filter(|n| !n.is_empty())
        .unwrap_or("unnamed");
    match top_level_epsg(wkt) {
        Some(code) => format!("WKT \"{name}\" (EPSG:{code})"),
        None => format!("WKT \"{name}\""),
    }
}

/// The EPSG code of the outermost CRS of a WKT string, if it gives one.
fn top_level_epsg(wkt: &str) -> Option<String> {
    let b = wkt.as_bytes();
    let mut depth = 0i32;
    let mut in_quote = false;
    let mut found = None;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' => in_quote = !in_quote,
            b'[' | b'(' if !in_quote => {
                depth += 1;
                if depth == 2 {
                    // The keyword before this bracket.
                    let start = wkt[..i].rfind([',', '[', '(']).map_or(0, |k| k + 1);
                    let keyword = wkt[start..i].trim();
                    if keyword.eq_ignore_ascii_case("AUTHORITY")
                        || keyword.eq_ignore_ascii_case("ID")
                    {
                        let end = wkt[i..].find([']', ')']).map_or(wkt.len(), |k| i + k);
                        let args: Vec<&str> = wkt[i + 1..end]
                            .split(',')
                            .map(|s| s.trim().trim_matches('"'))
                            .collect();
                        if args.len() >= 2 && args[0].eq_ignore_ascii_case("EPSG") {
                            found = Some(args[1].to_string());
                        }
                    }
                }
            }
            b']' | b')' if !in_quote => depth -= 1,
            _ => {}
        }
        i += 1;
    }
    found
}

/// `GeoTIFF keys: EPSG:32633 + EPSG:5703 (vertical) "citation"`.
fn describe_geotiff(entries: &[las::crs::GeoTiffKeyEntry]) -> String {
    use las::crs::GeoTiffData;
    let code = |id: u16| {
        entries.iter().find_map(|e| match (e.id == id, &e.data) {
            (true, GeoTiffData::U16(v)) => Some(*v),
            _ => None,
        })
    };
    let mut parts = Vec::new();
    match code(PROJECTED_KEY).or(code(GEOGRAPHIC_KEY)) {
        Some(USER_DEFINED) => parts.push("user-defined".to_string()),
        Some(c) => parts.push(format!("EPSG:{c}")),
        None => {}
    }
    if let Some(v) = code(VERTICAL_KEY).filter(|&v| v != USER_DEFINED) {
        parts.push(format!("+ EPSG:{v} (vertical)"));
    }
    let citation = CITATION_KEYS.iter().find_map(|&id| {
        entries.iter().find_map(|e| match (e.id == id, &e.data) {
            (true, GeoTiffData::String(s)) => {
                Some(s.trim_end_matches(['|', '\0']).trim().to_string())
            }
            _ => None,
        })
    });
    if let Some(c) = citation.filter(|c| !c.is_empty()) {
        parts.push(format!("\"{c}\""));
    }
    if parts.is_empty() {
        parts.push("no EPSG code".to_string());
    }
    format!("GeoTIFF keys: {}", parts.join(" "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wkt1_and_wkt2_give_the_outer_name_and_code() {
        let wkt1 = r#"PROJCS["WGS 84 / UTM zone 33N",GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],AUTHORITY["EPSG","4326"]],PROJECTION["Transverse_Mercator"],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AUTHORITY["EPSG","32633"]]"#;
        assert_eq!(
            describe_wkt(wkt1),
            "WKT \"WGS 84 / UTM zone 33N\" (EPSG:32633)"
        );
        let wkt2 = r#"PROJCRS["ETRS89 / UTM zone 32N",BASEGEOGCRS["ETRS89",ID["EPSG",4258]],CONVERSION["UTM zone 32N",ID["EPSG",16032]],ID["EPSG",25832]]"#;
        assert_eq!(
            describe_wkt(wkt2),
            "WKT \"ETRS89 / UTM zone 32N\" (EPSG:25832)"
        );
        // No authority at the top: the name alone (the inner codes are not the CRS's).
        assert_eq!(
            describe_wkt(r#"LOCAL_CS["site grid",UNIT["metre",1,AUTHORITY["EPSG","9001"]]]"#),
            "WKT \"site grid\""
        );
        assert_eq!(describe_wkt("\0"), "WKT \"unnamed\"");
    }

    #[test]
    fn geotiff_keys_give_codes_and_citation() {
        use las::crs::{GeoTiffData, GeoTiffKeyEntry};
        let e = |id, data| GeoTiffKeyEntry { id, data };
        let keys = vec![
            e(1024, GeoTiffData::U16(1)),
            e(3072, GeoTiffData::U16(32633)),
            e(4096, GeoTiffData::U16(5703)),
            e(1026, GeoTiffData::String("WGS 84 / UTM zone 33N|".into())),
        ];
        assert_eq!(
            describe_geotiff(&keys),
            "GeoTIFF keys: EPSG:32633 + EPSG:5703 (vertical) \"WGS 84 / UTM zone 33N\""
        );
        assert_eq!(
            describe_geotiff(&[e(2048, GeoTiffData::U16(32767))]),
            "GeoTIFF keys: user-defined"
        );
    }
}
