//! Labelled points: a copy of a scan's points with the trunk each was made of, for
//! CloudCompare, PDAL, lidR and other point-cloud tools.
//!
//! Every point keeps its record (XYZ, intensity, GPS time, colour, returns, its extra
//! bytes); two things are set:
//! - the extra-bytes dimension `trunk_id` (int32, LAS 1.4 R15 Extra Bytes descriptor
//!   with `no_data` = [`TRUNK_ID_NO_DATA`] for points of no trunk), the trunk's `id` in
//!   the landmark output;
//! - the classification (ASPRS): [`CLASS_TRUNK`] for trunk points, [`CLASS_GROUND`]
//!   where a ground model marks ground, else the class the input gave (when it gave one
//!   of 2 and above), else [`CLASS_UNCLASSIFIED`].
//!
//! A LAS/LAZ input keeps its version, point format, scale, offset and every VLR (the
//! CRS records among them), so the file overlays its input exactly; `.laz` by
//! extension compresses. Sources that are not LAS files (MCAP messages) are written as
//! LAS 1.4 point format 6 at 0.1 mm, with no CRS and an extra `scan` dimension.

use super::extra_bytes::ExtraBytes;
use crate::{Error, Result};
use std::io::{BufWriter, Seek};
use std::path::Path;

/// `trunk_id` of a point of no trunk (the descriptor's `no_data`).
pub const TRUNK_ID_NO_DATA: i32 = -1;
/// ASPRS class of trunk points: 5, high vegetation (LAS 1.4 has no stem class).
pub const CLASS_TRUNK: u8 = 5;
/// ASPRS class of ground points: 2.
pub const CLASS_GROUND: u8 = 2;
/// ASPRS class of the other points when the input gave none: 1, unclassified.
pub const CLASS_UNCLASSIFIED: u8 = 1;

/// Length of one Extra Bytes descriptor (LAS 1.4 R15, Table 24).
const DESCRIPTOR_LEN: usize = 192;

/// What is known of one point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointLabel {
    /// The trunk it was made of.
    pub trunk_id: Option<u32>,
    /// Whether a ground model marks it ground.
    pub ground: bool,
}

/// Points written, by what they were labelled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LabelCounts {
    /// Points written.
    pub points: u64,
    /// Points of some trunk.
    pub trunk: u64,
    /// Points classed ground.
    pub ground: u64,
}

/// The class written for a point of `label` whose input class was `input_class`.
pub fn classify(label: PointLabel, input_class: u8) -> u8 {
    if label.trunk_id.is_some() {
        CLASS_TRUNK
    } else if label.ground {
        CLASS_GROUND
    } else if input_class >= 2 {
        input_class
    } else {
        CLASS_UNCLASSIFIED
    }
}

/// One Extra Bytes descriptor: a scalar `data_type` (LAS codes: 5 uint32, 6 int32),
/// with `no_data` (options bit 0) when given, name and description.
pub fn descriptor(data_type: u8, name: &str, no_data: Option<i64>, description: &str) -> Vec<u8> {
    let mut d = vec![0u8; DESCRIPTOR_LEN];
    d[2] = data_type;
    if let Some(v) = no_data {
        d[3] |= 1;
        // no_data is an "anytype" union: signed integers as int64, unsigned as uint64.
        d[40..48].copy_from_slice(&v.to_le_bytes());
    }
    let n = name.len().min(32);
    d[4..4 + n].copy_from_slice(&name.as_bytes()[..n]);
    let n = description.len().min(32);
    d[160..160 + n].copy_from_slice(&description.as_bytes()[..n]);
    d
}

/// The `trunk_id` descriptor.
fn trunk_id_descriptor() -> Vec<u8> {
    descriptor(
        6,
        "trunk_id",
        Some(TRUNK_ID_NO_DATA as i64),
        "trunk of the point (-1: none)",
    )
}

fn is_compressed_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"))
}

/// A labelled LAS/LAZ file being written into a temporary file beside its path.
struct LabelledWriter {
    writer: las::Writer<BufWriter<std::fs::File>>,
    tmp: super::atomic::PendingFile,
    extended: bool,
    counts: LabelCounts,
}

impl LabelledWriter {
    fn create(path: &Path, builder: las::Builder) -> Result<Self> {
        let extended = builder.point_format.is_extended;
        let header = builder
            .into_header()
            .map_err(|e| Error::format(path, format!("LAS header: {e}")))?;
        let tmp = super::atomic::temp_beside(path)?;
        let file = tmp.as_file().try_clone().map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::new(file);
        w.rewind().map_err(|e| Error::io(path, e))?;
        let writer = las::Writer::new(w, header)
            .map_err(|e| Error::format(path, format!("cannot write LAS: {e}")))?;
        Ok(LabelledWriter {
            writer,
            tmp,
            extended,
            counts: LabelCounts::default(),
        })
    }

    /// Writes `p` with its label: `extra` bytes already hold the input's own, the
    /// trunk id is appended.
    fn write(&mut self, path: &Path, mut p: las::Point, label: PointLabel) -> Result<()> {
        let id = label
            .trunk_id
            .and_then(|t| i32::try_from(t).ok())
            .unwrap_or(TRUNK_ID_NO_DATA);
        p.extra_bytes.extend_from_slice(&id.to_le_bytes());
        let class = classify(label, u8::from(p.classification));
        p.classification = las::point::Classification::new(class)
            .map_err(|e| Error::format(path, format!("classification {class}: {e}")))?;
        self.counts.points += 1;
        self.counts.trunk += u64::from(label.trunk_id.is_some());
        self.counts.ground += u64::from(class == CLASS_GROUND);
        self.writer
            .write_point(p)
            .map_err(|e| Error::format(path, format!("cannot write LAS: {e}")))
    }

    fn finish(self, path: &Path) -> Result<(super::atomic::Staged, LabelCounts)> {
        let werr = |e: las::Error| Error::format(path, format!("cannot write LAS: {e}"));
        let w = self.writer.into_inner().map_err(werr)?;
        let mut file = w
            .into_inner()
            .map_err(|e| Error::io(path, e.into_error()))?;
        if self.extended {
            super::las::zero_legacy_counts(&mut file).map_err(|e| Error::io(path, e))?;
        }
        Ok((super::atomic::Staged::new(self.tmp, path), self.counts))
    }
}

/// Stages at `output` a copy of the LAS/LAZ file `input`, every point labelled by
/// `label` (given the point's index in the file and its coordinates, metres, in the
/// file's frame). Keeps the input's version, point format, scale, offset and VLRs
/// (CRS included); replaces its Extra Bytes VLR by one describing its own dimensions
/// and `trunk_id` after them.
///
/// Errors (naming the file): the input cannot be read, or the output written.
pub fn stage_labelled_las(
    input: &Path,
    output: &Path,
    label: &mut (dyn FnMut(u64, [f64; 3]) -> PointLabel + Send),
) -> Result<(super::atomic::Staged, LabelCounts)> {
    super::las::on_decoder_stack(input, || copy_labelled(input, output, label))
}

fn copy_labelled(
    input: &Path,
    output: &Path,
    label: &mut (dyn FnMut(u64, [f64; 3]) -> PointLabel + Send),
) -> Result<(super::atomic::Staged, LabelCounts)> {
    let corrupt = || Error::format(input, "corrupt compressed LAZ data (the decoder failed)");
    let mut reader = super::las::open(input)?;
    let header = reader.header().clone();
    let own = ExtraBytes::from_header(&header).map_err(|m| Error::format(input, m))?;
    let own_len = header.point_format().extra_bytes as usize;
    let mut data: Vec<u8> = header
        .all_vlrs()
        .find(|v| v.user_id.trim_end_matches('\0') == "LASF_Spec" && v.record_id == 4)
        .map(|v| v.data.clone())
        .unwrap_or_default();
    if own.record_len() < own_len {
        // Bytes no descriptor covers: one undocumented field (data type 0, options =
        // its length), so `trunk_id` lands where its descriptor says.
        let mut d = vec![0u8; DESCRIPTOR_LEN];
        d[3] = (own_len - own.record_len()).min(255) as u8;
        let name = b"undocumented";
        d[4..4 + name.len()].copy_from_slice(name);
        data.extend_from_slice(&d);
    }
    data.extend_from_slice(&trunk_id_descriptor());
    let mut builder = las::Builder::from(header.clone());
    let keep = |v: &las::Vlr| {
        let user = v.user_id.trim_end_matches('\0');
        !(las::laz::is_laszip_vlr(v)
            || user.eq_ignore_ascii_case("copc")
            || (user == "LASF_Spec" && v.record_id == 4))
    };
    builder.vlrs.retain(keep);
    builder.evlrs.retain(keep);
    builder.vlrs.push(las::Vlr {
        user_id: "LASF_Spec".into(),
        record_id: 4,
        description: "Extra Bytes Record".into(),
        data,
    });
    builder.point_format.extra_bytes = (own_len + 4) as u16;
    builder.point_format.is_compressed = is_compressed_path(output);
    builder.generating_software = format!("trunkline {}", env!("CARGO_PKG_VERSION"));
    let mut out = LabelledWriter::create(output, builder)?;
    let out_format = *out.writer.header().point_format();
    let transforms = *header.transforms();
    let extended = header.point_format().is_extended;
    let record_len = header.point_format().len() as usize;
    let mut pd = las::PointDataBuilder::new().for_header(&header).build();
    let batch = super::las::batch_points(record_len);
    let mut index = 0u64;
    let mut bytes: Vec<u8> = Vec::new();
    let out_len = out_format.len() as usize;
    loop {
        let n = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            reader.fill_points(batch, &mut pd)
        }))
        .map_err(|_| corrupt())?
        .map_err(|e| match e {
            las::Error::LasZipError(_) => corrupt(),
            e => Error::format(input, format!("cannot decode points: {e}")),
        })?;
        if n == 0 {
            break;
        }
        // The records as read, each with its class set and its trunk id appended: no
        // attribute is decoded and re-encoded.
        bytes.reserve(n as usize * out_len);
        let raw = pd.raw_bytes();
        for (k, ((x, y), z)) in pd.x().zip(pd.y()).zip(pd.z()).enumerate() {
            let rec = &raw[k * record_len..(k + 1) * record_len];
            let start = bytes.len();
            bytes.extend_from_slice(rec);
            let l = label(index, [x, y, z]);
            let class = set_class(&mut bytes[start..], extended, l);
            let id = l
                .trunk_id
                .and_then(|t| i32::try_from(t).ok())
                .unwrap_or(TRUNK_ID_NO_DATA);
            bytes.extend_from_slice(&id.to_le_bytes());
            out.counts.points += 1;
            out.counts.trunk += u64::from(l.trunk_id.is_some());
            out.counts.ground += u64::from(class == CLASS_GROUND);
            index += 1;
        }
        let slab = las::PointDataBuilder::new()
            .with_format(out_format)
            .with_transforms(transforms)
            .build_from_bytes(std::mem::take(&mut bytes))
            .map_err(|e| Error::format(output, format!("cannot write LAS: {e}")))?;
        out.writer
            .write_points(&slab)
            .map_err(|e| Error::format(output, format!("cannot write LAS: {e}")))?;
    }
    if index < header.number_of_points() {
        return Err(Error::format(
            input,
            format!(
                "header promises {} points, file holds {index}",
                header.number_of_points()
            ),
        ));
    }
    out.finish(output)
}

/// Sets the classification of one raw point record (LAS 1.4 R15: point formats 0–5 keep
/// it in the low 5 bits of byte 15, the flags above them; formats 6–10 in byte 16) and
/// returns it.
fn set_class(rec: &mut [u8], extended: bool, label: PointLabel) -> u8 {
    if extended {
        let class = classify(label, rec[16]);
        rec[16] = class;
        class
    } else {
        let class = classify(label, rec[15] & 0x1f);
        rec[15] = (rec[15] & 0xe0) | class;
        class
    }
}

/// One point of a source that is not a LAS file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourcePoint {
    /// Coordinates, metres.
    pub xyz_m: [f64; 3],
    /// Intensity, if recorded.
    pub intensity: Option<f32>,
    /// Time, seconds, if recorded.
    pub time_s: Option<f64>,
    /// Index of the scan (message) it came from.
    pub scan: u32,
}

/// A labelled LAS/LAZ file of points that do not come from a LAS file (MCAP messages):
/// LAS 1.4, point format 6, scale 0.1 mm around `offset_m`, no CRS, extra dimensions
/// `scan` (uint32) and `trunk_id`.
pub struct LabelledPoints {
    out: LabelledWriter,
    path: std::path::PathBuf,
}

impl LabelledPoints {
    /// Starts the file (staged beside `path`); coordinates are stored around `offset_m`.
    pub fn create(path: &Path, offset_m: [f64; 3]) -> Result<Self> {
        let mut format = las::point::Format::new(6).map_err(|e| Error::Input(e.to_string()))?;
        format.extra_bytes = 8;
        format.is_compressed = is_compressed_path(path);
        let tr = |o: f64| las::Transform {
            scale: 1e-4,
            offset: (o / 1000.0).round() * 1000.0,
        };
        let mut builder = las::Builder::from((1, 4));
        builder.point_format = format;
        builder.transforms = las::Vector {
            x: tr(offset_m[0]),
            y: tr(offset_m[1]),
            z: tr(offset_m[2]),
        };
        builder.generating_software = format!("trunkline {}", env!("CARGO_PKG_VERSION"));
        let mut data = descriptor(5, "scan", None, "scan (message) index");
        data.extend_from_slice(&trunk_id_descriptor());
        builder.vlrs.push(las::Vlr {
            user_id: "LASF_Spec".into(),
            record_id: 4,
            description: "Extra Bytes Record".into(),
            data,
        });
        Ok(LabelledPoints {
            out: LabelledWriter::create(path, builder)?,
            path: path.to_path_buf(),
        })
    }

    /// Writes one point.
    pub fn write(&mut self, p: &SourcePoint, label: PointLabel) -> Result<()> {
        let point = las::Point {
            x: p.xyz_m[0],
            y: p.xyz_m[1],
            z: p.xyz_m[2],
            intensity: p
                .intensity
                .map(|v| v.clamp(0.0, 65535.0) as u16)
                .unwrap_or(0),
            gps_time: Some(p.time_s.unwrap_or(0.0)),
            extra_bytes: p.scan.to_le_bytes().to_vec(),
            return_number: 1,
            number_of_returns: 1,
            ..Default::default()
        };
        self.out.write(&self.path, point, label)
    }

    /// Finishes the file, staged to publish with the other outputs.
    pub fn finish(self) -> Result<(super::atomic::Staged, LabelCounts)> {
        self.out.finish(&self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_follow_trunk_then_ground_then_input() {
        let trunk = PointLabel {
            trunk_id: Some(3),
            ground: true,
        };
        assert_eq!(classify(trunk, 2), CLASS_TRUNK);
        let ground = PointLabel {
            trunk_id: None,
            ground: true,
        };
        assert_eq!(classify(ground, 6), CLASS_GROUND);
        let other = PointLabel::default();
        assert_eq!(classify(other, 0), CLASS_UNCLASSIFIED);
        assert_eq!(classify(other, 1), CLASS_UNCLASSIFIED);
        assert_eq!(classify(other, 6), 6);
    }

    #[test]
    fn the_class_lands_where_las_reads_it_and_the_flags_stay() {
        for (code, flags) in [(1u8, true), (6, true), (0, false), (7, false)] {
            let format = las::point::Format::new(code).unwrap();
            let transforms = las::Vector {
                x: las::Transform::default(),
                y: las::Transform::default(),
                z: las::Transform::default(),
            };
            let point = las::Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
                classification: las::point::Classification::new(6).unwrap(),
                is_synthetic: flags,
                is_withheld: flags,
                gps_time: format.has_gps_time.then_some(1.5),
                color: format.has_color.then(las::Color::default),
                ..Default::default()
            };
            let build = || {
                las::PointDataBuilder::new()
                    .with_format(format)
                    .with_transforms(transforms)
            };
            let pd = build().build_from_points([point.clone()]).unwrap();
            let mut raw = pd.raw_bytes().to_vec();
            let label = PointLabel {
                trunk_id: Some(0),
                ground: false,
            };
            assert_eq!(set_class(&mut raw, format.is_extended, label), CLASS_TRUNK);
            let back = build().build_from_bytes(raw).unwrap();
            let p = back.points().next().unwrap().unwrap();
            assert_eq!(u8::from(p.classification), CLASS_TRUNK, "format {code}");
            assert_eq!((p.is_synthetic, p.is_withheld), (flags, flags));
            assert_eq!((p.x, p.y, p.z, p.gps_time), (1.0, 2.0, 3.0, point.gps_time));
            // A point of no trunk keeps the input's class 6.
            let mut raw = pd.raw_bytes().to_vec();
            assert_eq!(
                set_class(&mut raw, format.is_extended, PointLabel::default()),
                6
            );
        }
    }

    #[test]
    fn the_trunk_id_descriptor_parses_with_its_no_data() {
        let d = trunk_id_descriptor();
        let e = ExtraBytes::parse(&d).unwrap();
        assert_eq!(e.fields[0].name, "trunk_id");
        assert_eq!(e.fields[0].kind, super::super::extra_bytes::ExtraType::I32);
        assert_eq!(d[3] & 1, 1);
        assert_eq!(i64::from_le_bytes(d[40..48].try_into().unwrap()), -1);
        assert!(String::from_utf8_lossy(&d[160..192]).starts_with("trunk of the point"));
    }
}
