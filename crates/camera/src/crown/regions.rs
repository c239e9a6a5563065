//! Stage 2 — feature regions (Xu et al. §3.1.1 (i)–(iii) and eq. 8; Sun et al. §2, eqs.
//! 2–3 and Table 1).
//!
//! 1. Sobel gradient magnitude of image 1's luma (eq. 2);
//! 2. opening then closing with the structuring element (eq. 3);
//! 3. gradient floor `max(grad, g_θ)` (eq. 4);
//! 4. Vincent–Soille watershed (over-segmentation wanted);
//! 5. each basin is a feature region, its centroid (eq. 8) the feature point; the sizes are
//!    summarised as in Sun et al. Table 1.

use super::params::RegionParams;
use super::watershed::{watershed, Watershed, OUTSIDE_MASK, WATERSHED_LINE};
use crate::imaging::gradient::{sobel_magnitude, Gray16Image};
use crate::imaging::morphology::open_close;
use crate::Result;
use image::{GrayImage, RgbImage};

/// Inclusive pixel bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    /// Leftmost column.
    pub u_min: u32,
    /// Topmost row.
    pub v_min: u32,
    /// Rightmost column.
    pub u_max: u32,
    /// Bottom row.
    pub v_max: u32,
}

impl PixelBox {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.u_max - self.u_min + 1
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.v_max - self.v_min + 1
    }
}

/// One watershed basin of image 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureRegion {
    /// Watershed label (1-based).
    pub id: u32,
    /// Centroid `(ū, v̄)` of eq. 8, pixels (u = column, v = row).
    pub centroid_px: [f64; 2],
    /// Number of pixels.
    pub pixel_count: u32,
    /// Bounding box (the "rectangle circumscribed" used as correlation window).
    pub bbox: PixelBox,
}

/// One size class of Sun et al. Table 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeBin {
    /// Smallest size in the class, pixels.
    pub min_px: u32,
    /// Largest size in the class, pixels (`u32::MAX` for the open last class).
    pub max_px: u32,
    /// Regions in the class.
    pub count: usize,
    /// `count / region_count`.
    pub ratio: f64,
}

/// Region size statistics, as Sun et al. Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionSizeStats {
    /// Number of regions.
    pub region_count: usize,
    /// Largest region, pixels (0 when there is none).
    pub max_px: u32,
    /// Smallest region, pixels (0 when there is none).
    pub min_px: u32,
    /// Mean size, pixels.
    pub mean_px: f64,
    /// The Table 1 classes [1, 39], [40, 99], [100, 149], [150, ∞).
    pub bins: Vec<SizeBin>,
}

/// Lower edges of the size classes of Sun et al. Table 1.
pub const TABLE1_CLASS_EDGES_PX: [u32; 4] = [1, 40, 100, 150];

impl RegionSizeStats {
    /// Statistics of `regions`' pixel counts.
    pub fn of(regions: &[FeatureRegion]) -> Self {
        let n = regions.len();
        let sizes = regions.iter().map(|r| r.pixel_count);
        let bins = TABLE1_CLASS_EDGES_PX
            .iter()
            .enumerate()
            .map(|(i, &lo)| {
                let hi = TABLE1_CLASS_EDGES_PX
                    .get(i + 1)
                    .map_or(u32::MAX, |&e| e - 1);
                let count = regions
                    .iter()
                    .filter(|r| (lo..=hi).contains(&r.pixel_count))
                    .count();
                SizeBin {
                    min_px: lo,
                    max_px: hi,
                    count,
                    ratio: if n > 0 { count as f64 / n as f64 } else { 0.0 },
                }
            })
            .collect();
        RegionSizeStats {
            region_count: n,
            max_px: sizes.clone().max().unwrap_or(0),
            min_px: sizes.clone().min().unwrap_or(0),
            mean_px: if n > 0 {
                sizes.map(f64::from).sum::<f64>() / n as f64
            } else {
                0.0
            },
            bins,
        }
    }
}

/// Output of [`extract_regions`].
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureRegions {
    /// Regions in label order (`regions[i].id == i + 1`).
    pub regions: Vec<FeatureRegion>,
    /// Size statistics (Table 1).
    pub stats: RegionSizeStats,
    /// The label image.
    pub watershed: Watershed,
}

/// The watershed relief of steps 1–3: Sobel magnitude of the luma, opened then closed,
/// floored at `g_θ`.
pub fn relief(image: &RgbImage, params: &RegionParams) -> Gray16Image {
    relief_of_gray(&image::imageops::grayscale(image), params)
}

/// [`relief`] of a grey image.
pub fn relief_of_gray(gray: &GrayImage, params: &RegionParams) -> Gray16Image {
    let mut g = open_close(&sobel_magnitude(gray), params.structuring_element);
    if params.gradient_floor > 0 {
        for v in g.iter_mut() {
            *v = (*v).max(params.gradient_floor);
        }
    }
    g
}

/// Regions and their centroids from a label image.
pub fn regions_of(ws: &Watershed) -> Vec<FeatureRegion> {
    #[derive(Clone, Copy)]
    struct Acc {
        n: u32,
        su: u64,
        sv: u64,
        b: PixelBox,
    }
    let empty = Acc {
        n: 0,
        su: 0,
        sv: 0,
        b: PixelBox {
            u_min: u32::MAX,
            v_min: u32::MAX,
            u_max: 0,
            v_max: 0,
        },
    };
    let mut acc = vec![empty; ws.region_count as usize];
    let w = ws.width as usize;
    for (i, &l) in ws.labels.iter().enumerate() {
        if l == WATERSHED_LINE || l == OUTSIDE_MASK {
            continue;
        }
        let (u, v) = ((i % w) as u32, (i / w) as u32);
        let a = &mut acc[l as usize - 1];
        a.n += 1;
        a.su += u64::from(u);
        a.sv += u64::from(v);
        a.b.u_min = a.b.u_min.min(u);
        a.b.v_min = a.b.v_min.min(v);
        a.b.u_max = a.b.u_max.max(u);
        a.b.v_max = a.b.v_max.max(v);
    }
    acc.iter()
        .enumerate()
        .filter(|(_, a)| a.n > 0)
        .map(|(i, a)| FeatureRegion {
            id: i as u32 + 1,
            centroid_px: [a.su as f64 / f64::from(a.n), a.sv as f64 / f64::from(a.n)],
            pixel_count: a.n,
            bbox: a.b,
        })
        .collect()
}

/// Steps 1–5 on image 1: the feature regions and their centroids.
///
/// Parameters: `image` — image 1; `mask` — crown pixels (non-zero), same size, or `None`;
/// `params` — structuring element, gradient floor, connectivity.
///
/// Errors when the mask size differs from the image's.
pub fn extract_regions(
    image: &RgbImage,
    mask: Option<&GrayImage>,
    params: &RegionParams,
) -> Result<FeatureRegions> {
    let ws = watershed(&relief(image, params), mask, params.connectivity)?;
    let regions = regions_of(&ws);
    let stats = RegionSizeStats::of(&regions);
    Ok(FeatureRegions {
        regions,
        stats,
        watershed: ws,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroids_boxes_and_table1_bins() {
        // Two flat halves of different brightness joined by a 6-pixel ramp (a sharp step's
        // 2-pixel gradient ridge would not survive the 3 × 3 opening): one basin each side.
        let img = RgbImage::from_fn(40, 20, |x, _| {
            let v = (30 + (x.saturating_sub(17)).min(6) * 28) as u8;
            image::Rgb([v, v, v])
        });
        let out = extract_regions(&img, None, &RegionParams::default()).unwrap();
        assert_eq!(out.regions.len(), 2, "{:?}", out.regions);
        let (a, b) = (out.regions[0], out.regions[1]);
        assert!((a.centroid_px[1] - 9.5).abs() < 1e-9 && (b.centroid_px[1] - 9.5).abs() < 1e-9);
        let left = if a.centroid_px[0] < b.centroid_px[0] {
            a
        } else {
            b
        };
        assert_eq!(left.bbox.u_min, 0);
        assert!(left.centroid_px[0] < 10.0);
        assert_eq!(out.stats.region_count, 2);
        let total: usize = out.stats.bins.iter().map(|b| b.count).sum();
        assert_eq!(total, 2);
        assert_eq!(out.stats.bins[3].count, 2, "both regions hold ≥ 150 pixels");
    }

    #[test]
    fn stats_of_hand_made_sizes() {
        let r = |n| FeatureRegion {
            id: 1,
            centroid_px: [0.0, 0.0],
            pixel_count: n,
            bbox: PixelBox {
                u_min: 0,
                v_min: 0,
                u_max: 0,
                v_max: 0,
            },
        };
        let s = RegionSizeStats::of(&[r(1), r(39), r(40), r(120), r(181)]);
        let counts: Vec<usize> = s.bins.iter().map(|b| b.count).collect();
        assert_eq!(counts, vec![2, 1, 1, 1]);
        assert_eq!((s.min_px, s.max_px), (1, 181));
        assert!((s.bins[0].ratio - 0.4).abs() < 1e-12);
        assert_eq!(RegionSizeStats::of(&[]).region_count, 0);
    }
}
