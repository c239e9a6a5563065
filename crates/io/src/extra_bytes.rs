//! The LAS "Extra Bytes" VLR (user `LASF_Spec`, record 4): 192-byte descriptors of the
//! dimensions appended to each point record (LAS 1.4 R15 §2.5.2).

/// Storage type of one extra dimension (descriptor `data_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtraType {
    /// 0: undocumented bytes, `options` gives the length.
    Raw(usize),
    /// 1
    U8,
    /// 2
    I8,
    /// 3
    U16,
    /// 4
    I16,
    /// 5
    U32,
    /// 6
    I32,
    /// 7
    U64,
    /// 8
    I64,
    /// 9
    F32,
    /// 10
    F64,
    /// 11–30 (deprecated 2- and 3-element arrays): size in bytes.
    Array(usize),
}

impl ExtraType {
    fn from_code(code: u8, options: u8) -> Option<Self> {
        use ExtraType::*;
        Some(match code {
            0 => Raw(options as usize),
            1 => U8,
            2 => I8,
            3 => U16,
            4 => I16,
            5 => U32,
            6 => I32,
            7 => U64,
            8 => I64,
            9 => F32,
            10 => F64,
            11..=30 => {
                let base = [1, 1, 2, 2, 4, 4, 8, 8, 4, 8][((code - 11) % 10) as usize];
                Array(base * if code <= 20 { 2 } else { 3 })
            }
            _ => return None,
        })
    }

    /// Bytes per point.
    pub fn size(self) -> usize {
        use ExtraType::*;
        match self {
            Raw(n) | Array(n) => n,
            U8 | I8 => 1,
            U16 | I16 => 2,
            U32 | I32 | F32 => 4,
            U64 | I64 | F64 => 8,
        }
    }

    /// True for scalar numeric types (integers and floats).
    pub fn is_scalar(self) -> bool {
        !matches!(self, ExtraType::Raw(_) | ExtraType::Array(_))
    }

    /// Reads a scalar of this type as f64 (floats as stored, integers converted).
    pub fn read_f64(self, b: &[u8]) -> f64 {
        match self {
            ExtraType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            ExtraType::F64 => f64::from_le_bytes(b[..8].try_into().unwrap_or([0; 8])),
            t => t.read_int(b) as f64,
        }
    }

    /// Reads an index: integers as stored; floats only when they hold a whole number.
    pub fn read_index(self, b: &[u8]) -> Option<i64> {
        if self.is_integer() {
            return Some(self.read_int(b));
        }
        let v = self.read_f64(b);
        (v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15).then_some(v as i64)
    }

    /// True for the integer scalar types.
    pub fn is_integer(self) -> bool {
        use ExtraType::*;
        matches!(self, U8 | I8 | U16 | I16 | U32 | I32 | U64 | I64)
    }

    /// Reads an integer of this type (little-endian) from the start of `b`.
    ///
    /// Only meaningful for [`is_integer`](Self::is_integer) types; others give 0. A
    /// `u64` above `i64::MAX` saturates.
    pub fn read_int(self, b: &[u8]) -> i64 {
        use ExtraType::*;
        let get = |n: usize| -> [u8; 8] {
            let mut a = [0u8; 8];
            a[..n].copy_from_slice(&b[..n]);
            a
        };
        match self {
            U8 => b[0] as i64,
            I8 => b[0] as i8 as i64,
            U16 => u16::from_le_bytes([b[0], b[1]]) as i64,
            I16 => i16::from_le_bytes([b[0], b[1]]) as i64,
            U32 => u32::from_le_bytes(get(4)[..4].try_into().unwrap_or([0; 4])) as i64,
            I32 => i32::from_le_bytes(get(4)[..4].try_into().unwrap_or([0; 4])) as i64,
            U64 => i64::try_from(u64::from_le_bytes(get(8))).unwrap_or(i64::MAX),
            I64 => i64::from_le_bytes(get(8)),
            _ => 0,
        }
    }
}

/// One extra dimension: name, type, byte offset within the extra bytes, and the scale
/// and offset of its values (LAS 1.4 R15: value = stored × scale + offset, when the
/// descriptor's options say so).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraField {
    /// Name as stored (trailing NULs removed).
    pub name: String,
    /// Storage type.
    pub kind: ExtraType,
    /// Offset from the start of the point's extra bytes.
    pub offset: usize,
    /// Scale of the stored values (1 when the descriptor gives none).
    pub scale: f64,
    /// Offset added to the scaled values (0 when the descriptor gives none).
    pub value_offset: f64,
}

impl ExtraField {
    /// A field without scale or offset.
    pub fn new(name: impl Into<String>, kind: ExtraType, offset: usize) -> Self {
        ExtraField {
            name: name.into(),
            kind,
            offset,
            scale: 1.0,
            value_offset: 0.0,
        }
    }

    /// True when values are stored as they are (scale 1, offset 0).
    pub fn is_plain(&self) -> bool {
        self.scale == 1.0 && self.value_offset == 0.0
    }

    /// The value at the start of `b`: stored × scale + offset.
    pub fn read_f64(&self, b: &[u8]) -> f64 {
        let v = self.kind.read_f64(b);
        if self.is_plain() {
            v
        } else {
            v * self.scale + self.value_offset
        }
    }

    /// The value as an index: stored integers as they are; scaled values and floats only
    /// when they are whole numbers.
    pub fn read_index(&self, b: &[u8]) -> Option<i64> {
        if self.is_plain() {
            return self.kind.read_index(b);
        }
        let v = self.read_f64(b);
        (v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15).then_some(v as i64)
    }
}

/// All extra dimensions of a file, in record order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtraBytes {
    /// The dimensions.
    pub fields: Vec<ExtraField>,
}

const DESCRIPTOR_LEN: usize = 192;

impl ExtraBytes {
    /// Parses the Extra Bytes VLR of `header`, if any, and checks it against the record
    /// size. Errors are messages for the caller to attach to the file name.
    pub fn from_header(header: &las::Header) -> std::result::Result<Self, String> {
        let available = header.point_format().extra_bytes as usize;
        let Some(vlr) = header
            .all_vlrs()
            .find(|v| v.user_id.trim_end_matches('\0') == "LASF_Spec" && v.record_id == 4)
        else {
            return Ok(ExtraBytes::default());
        };
        let parsed = Self::parse(&vlr.data)?;
        if parsed.record_len() > available {
            return Err(format!(
                "extra-bytes VLR describes {} bytes per point but records carry {available}",
                parsed.record_len()
            ));
        }
        Ok(parsed)
    }

    /// Parses descriptor bytes.
    pub fn parse(data: &[u8]) -> std::result::Result<Self, String> {
        if data.len() % DESCRIPTOR_LEN != 0 {
            return Err(format!(
                "extra-bytes VLR is {} bytes, not a multiple of {DESCRIPTOR_LEN}",
                data.len()
            ));
        }
        let mut fields = Vec::new();
        let mut offset = 0usize;
        for d in data.chunks_exact(DESCRIPTOR_LEN) {
            let kind = ExtraType::from_code(d[2], d[3])
                .ok_or_else(|| format!("extra-bytes descriptor has unknown data type {}", d[2]))?;
            let name_bytes = &d[4..36];
            let end = name_bytes.iter().position(|&c| c == 0).unwrap_or(32);
            let name = String::from_utf8_lossy(&name_bytes[..end])
                .trim()
                .to_string();
            // Options: bit 3 = scale given, bit 4 = offset given (first of three f64s
            // at 112 and 136), for the scalar types.
            let options = if kind.is_scalar() { d[3] } else { 0 };
            let f64_at = |at: usize| f64::from_le_bytes(d[at..at + 8].try_into().expect("8 bytes"));
            let scale = if options & 8 != 0 { f64_at(112) } else { 1.0 };
            let value_offset = if options & 16 != 0 { f64_at(136) } else { 0.0 };
            if !(scale.is_finite() && scale != 0.0 && value_offset.is_finite()) {
                return Err(format!(
                    "extra-bytes dimension `{name}` has scale {scale} and offset {value_offset}: \
                     they must be finite and the scale non-zero"
                ));
            }
            fields.push(ExtraField {
                name,
                kind,
                offset,
                scale,
                value_offset,
            });
            offset += kind.size();
        }
        Ok(ExtraBytes { fields })
    }

    /// Bytes per point covered by the descriptors.
    pub fn record_len(&self) -> usize {
        self.fields.iter().map(|f| f.kind.size()).sum()
    }

    /// The field named `name`, case-insensitively.
    pub fn find(&self, name: &str) -> Option<&ExtraField> {
        self.fields
            .iter()
            .find(|f| f.name.eq_ignore_ascii_case(name))
    }

    /// The row field: `row`, else `ring`.
    pub fn find_row(&self) -> Option<&ExtraField> {
        self.find("row").or_else(|| self.find("ring"))
    }

    /// The two uint32 dimensions trunkline writes: `row`, `column`.
    pub fn row_column_u32() -> Self {
        ExtraBytes {
            fields: vec![
                ExtraField::new("row", ExtraType::U32, 0),
                ExtraField::new("column", ExtraType::U32, 4),
            ],
        }
    }

    /// Encodes the descriptors as an Extra Bytes VLR, with the scale and offset of the
    /// scalar fields that have them.
    pub fn to_vlr(&self) -> las::Vlr {
        let mut data = Vec::with_capacity(self.fields.len() * DESCRIPTOR_LEN);
        for f in &self.fields {
            let mut d = [0u8; DESCRIPTOR_LEN];
            d[2] = match f.kind {
                ExtraType::U8 => 1,
                ExtraType::I8 => 2,
                ExtraType::U16 => 3,
                ExtraType::I16 => 4,
                ExtraType::U32 => 5,
                ExtraType::I32 => 6,
                ExtraType::U64 => 7,
                ExtraType::I64 => 8,
                ExtraType::F32 => 9,
                ExtraType::F64 => 10,
                ExtraType::Raw(n) | ExtraType::Array(n) => {
                    d[3] = n as u8;
                    0
                }
            };
            if f.kind.is_scalar() {
                if f.scale != 1.0 {
                    d[3] |= 8;
                    d[112..120].copy_from_slice(&f.scale.to_le_bytes());
                }
                if f.value_offset != 0.0 {
                    d[3] |= 16;
                    d[136..144].copy_from_slice(&f.value_offset.to_le_bytes());
                }
            }
            let name = f.name.as_bytes();
            d[4..4 + name.len().min(32)].copy_from_slice(&name[..name.len().min(32)]);
            let desc = b"trunkline scan index";
            d[160..160 + desc.len()].copy_from_slice(desc);
            data.extend_from_slice(&d);
        }
        las::Vlr {
            user_id: "LASF_Spec".into(),
            record_id: 4,
            description: "Extra Bytes Record".into(),
            data,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_descriptors_and_reads_ints() {
        let e = ExtraBytes {
            fields: vec![
                ExtraField::new("Ring", ExtraType::U16, 0),
                ExtraField {
                    scale: 0.25,
                    value_offset: -3.0,
                    ..ExtraField::new("range", ExtraType::F32, 2)
                },
                ExtraField {
                    scale: 0.5,
                    ..ExtraField::new("column", ExtraType::I32, 6)
                },
            ],
        };
        let back = ExtraBytes::parse(&e.to_vlr().data).unwrap();
        assert_eq!(back, e);
        assert_eq!(back.find_row().unwrap().name, "Ring");
        assert_eq!(back.record_len(), 10);
        assert_eq!(ExtraType::I32.read_int(&(-7i32).to_le_bytes()), -7);
        // Scaled: stored 14 × 0.5 = 7; stored 7 × 0.5 = 3.5 is no index.
        let col = back.find("column").unwrap();
        assert_eq!(col.read_index(&14i32.to_le_bytes()), Some(7));
        assert_eq!(col.read_index(&7i32.to_le_bytes()), None);
        let range = back.find("range").unwrap();
        assert_eq!(range.read_f64(&10f32.to_le_bytes()), 10.0 * 0.25 - 3.0);
        assert_eq!(ExtraType::U16.read_int(&[0x34, 0x12]), 0x1234);
        assert!(ExtraBytes::parse(&[0u8; 100]).is_err());
        let mut bad = [0u8; 192];
        bad[2] = 99;
        assert!(ExtraBytes::parse(&bad).is_err());
    }
}
