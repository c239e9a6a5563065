//! Middlebury stereo calibration files (`calib.txt` of the 2014 and 2021 datasets):
//! `cam0=[f 0 cx; 0 f cy; 0 0 1]`, `cam1=…`, `doffs`, `baseline` (millimetres),
//! `width`, `height`, `ndisp`, `vmin`, `vmax`. Depth is `Z = baseline · f / (d + doffs)`
//! (Scharstein et al., *High-Resolution Stereo Datasets with Subpixel-Accurate Ground
//! Truth*).

use crate::{Error, Result};
use std::path::Path;

/// What a `calib.txt` says about the left camera and the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MiddleburyCalib {
    /// Focal length of camera 0, pixels.
    pub focal_px: f64,
    /// Principal point column of camera 0, pixels.
    pub cx_px: f64,
    /// Principal point row of camera 0, pixels.
    pub cy_px: f64,
    /// x-difference of the principal points, `cx1 − cx0`, pixels.
    pub doffs_px: f64,
    /// Baseline, metres (the file gives millimetres).
    pub baseline_m: f64,
    /// Image width and height, pixels, when given.
    pub size_px: Option<(u32, u32)>,
    /// Disparity search bound `ndisp`, pixels, when given.
    pub ndisp_px: Option<u32>,
    /// Smallest and largest disparity in the scene, pixels, when given.
    pub disparity_range_px: Option<(f64, f64)>,
}

/// Reads a Middlebury `calib.txt`.
pub fn read_calib(path: &Path) -> Result<MiddleburyCalib> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.into(),
        source,
    })?;
    parse_calib(&text).map_err(|message| Error::Format {
        path: path.into(),
        message,
    })
}

/// Parses the text of a `calib.txt`; the error says which key is missing or malformed.
pub fn parse_calib(text: &str) -> std::result::Result<MiddleburyCalib, String> {
    let value = |key: &str| -> Option<&str> {
        text.lines().find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == key).then(|| v.trim())
        })
    };
    let number = |key: &str| -> std::result::Result<Option<f64>, String> {
        value(key)
            .map(|v| {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| format!("`{key}` is not a number: {v:?}"))
            })
            .transpose()
    };
    let matrix = |key: &str| -> std::result::Result<[f64; 9], String> {
        let v =
            value(key).ok_or_else(|| format!("no `{key}=` line: not a Middlebury calib.txt"))?;
        let inner = v.trim_start_matches('[').trim_end_matches(']');
        let nums: Vec<f64> = inner
            .split(|c: char| c.is_whitespace() || c == ';')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().map_err(|_| format!("`{key}` holds {s:?}")))
            .collect::<std::result::Result<_, _>>()?;
        <[f64; 9]>::try_from(nums)
            .ok()
            .filter(|m| m.iter().all(|x| x.is_finite()))
            .ok_or_else(|| format!("`{key}` must be a 3 × 3 matrix of numbers"))
    };
    let cam0 = matrix("cam0")?;
    let cam1 = matrix("cam1")?;
    let baseline_mm = number("baseline")?.ok_or("no `baseline=` line")?;
    let doffs_px = match number("doffs")? {
        Some(d) => d,
        None => cam1[2] - cam0[2],
    };
    if !(cam0[0] > 0.0 && baseline_mm > 0.0) {
        return Err("the focal length and the baseline must be positive".into());
    }
    let int = |key: &str| -> std::result::Result<Option<u32>, String> {
        number(key)?
            .map(|x| {
                (x >= 0.0 && x <= u32::MAX as f64 && x.fract() == 0.0)
                    .then_some(x as u32)
                    .ok_or_else(|| format!("`{key}` must be a whole number ≥ 0"))
            })
            .transpose()
    };
    let size_px = match (int("width")?, int("height")?) {
        (Some(w), Some(h)) => Some((w, h)),
        _ => None,
    };
    let disparity_range_px = match (number("vmin")?, number("vmax")?) {
        (Some(lo), Some(hi)) if lo <= hi => Some((lo, hi)),
        _ => None,
    };
    Ok(MiddleburyCalib {
        focal_px: cam0[0],
        cx_px: cam0[2],
        cy_px: cam0[5],
        doffs_px,
        baseline_m: baseline_mm / 1000.0,
        size_px,
        ndisp_px: int("ndisp")?,
        disparity_range_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const JADEPLANT_Q: &str = "cam0=[ 1823.297 0 226.653 ; 0 1823.297 244.689 ; 0 0 1 ] \n\
        cam1=[ 1823.297 0 427.697 ; 0 1823.297 244.689 ; 0 0 1 ]\n doffs= 201.044 \n\
        baseline= 380.135 \nwidth= 659\n height= 497\n ndisp= 160\n isint= 0 \nvmin= 5\n vmax= 149 \n";

    #[test]
    fn reads_the_2014_layout() {
        let c = parse_calib(JADEPLANT_Q).unwrap();
        assert_eq!((c.focal_px, c.cx_px, c.cy_px), (1823.297, 226.653, 244.689));
        assert_eq!(c.doffs_px, 201.044);
        assert!((c.baseline_m - 0.380135).abs() < 1e-12);
        assert_eq!(c.size_px, Some((659, 497)));
        assert_eq!(c.ndisp_px, Some(160));
        assert_eq!(c.disparity_range_px, Some((5.0, 149.0)));
        // Without doffs: cx1 − cx0.
        let no_doffs = JADEPLANT_Q.replace(" doffs= 201.044 \n", "");
        assert!((parse_calib(&no_doffs).unwrap().doffs_px - 201.044).abs() < 1e-9);
    }

    #[test]
    fn malformed_files_name_the_key() {
        assert!(parse_calib("hello").unwrap_err().contains("cam0"));
        let bad = JADEPLANT_Q.replace("baseline= 380.135", "baseline= x");
        assert!(parse_calib(&bad).unwrap_err().contains("baseline"));
        let bad = JADEPLANT_Q.replace("0 0 1 ]\n", "0 0 ]\n");
        assert!(parse_calib(&bad).unwrap_err().contains("cam1"));
        let bad = JADEPLANT_Q.replace("ndisp= 160", "ndisp= -3");
        assert!(parse_calib(&bad).unwrap_err().contains("ndisp"));
    }
}
