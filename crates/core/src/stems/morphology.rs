//! Stage 1, ground model: the two grid operations of the progressive morphological filter
//! (Zhang et al., "A progressive morphological filter for removing nonground measurements
//! from airborne LIDAR data", 2003) — filling empty cells from their neighbours, and the
//! minimum or maximum over square windows that make its openings. The windows use the
//! running extremes of van Herk and of Gil & Werman: three comparisons a cell whatever the
//! window's width, over whole grid rows at a time.

/// Fills NaN cells with the mean of their filled neighbours, ring by ring (each ring
/// from the cells filled before it; only the cells still missing are visited). The grid
/// is padded with a border of NaN, so a neighbour needs no bounds check.
pub(super) fn fill_gaps(z: &mut [f64], nx: usize, ny: usize) {
    let w = nx + 2;
    let mut grid = vec![f64::NAN; w * (ny + 2)];
    for (src, dst) in z.chunks_exact(nx).zip(grid[w..].chunks_exact_mut(w)) {
        dst[1..=nx].copy_from_slice(src);
    }
    let mut missing: Vec<usize> = (0..z.len())
        .filter(|&i| z[i].is_nan())
        .map(|i| (i / nx + 1) * w + i % nx + 1)
        .collect();
    if missing.len() == z.len() {
        return;
    }
    // The neighbours in the order their values are summed: W, E, S, N, SW, NE, NW, SE.
    let wi = w as isize;
    let offsets = [-1, 1, -wi, wi, -wi - 1, wi + 1, wi - 1, 1 - wi];
    let mut filled: Vec<(usize, f64)> = Vec::with_capacity(missing.len());
    while !missing.is_empty() {
        filled.clear();
        // Keep the cells no neighbour fills yet, in order, at the front.
        let mut kept = 0;
        for m in 0..missing.len() {
            let i = missing[m];
            let (mut s, mut n) = (0.0, 0);
            for d in offsets {
                let v = grid[i.wrapping_add_signed(d)];
                if !v.is_nan() {
                    s += v;
                    n += 1;
                }
            }
            if n > 0 {
                filled.push((i, s / n as f64));
            } else {
                missing[kept] = i;
                kept += 1;
            }
        }
        missing.truncate(kept);
        if filled.is_empty() {
            break;
        }
        for &(i, v) in &filled {
            grid[i] = v;
        }
    }
    for (src, dst) in grid[w..].chunks_exact(w).zip(z.chunks_exact_mut(nx)) {
        dst.copy_from_slice(&src[1..=nx]);
    }
}

/// Square-window minimum (`max = false`) or maximum of half-width `k` cells, the window
/// clipped at the grid's edges, into `out`: separable, each pass by van Herk's and Gil &
/// Werman's running extremes over blocks of the window's width (three comparisons a cell,
/// whatever the window). NaN cells count only where a window holds nothing else. `s`
/// holds the working buffers, so a sequence of windows allocates once.
pub(super) fn window_extreme(
    z: &[f64],
    nx: usize,
    k: usize,
    max: bool,
    s: &mut Scratch,
    out: &mut Vec<f64>,
) {
    if max {
        window_extreme_by(z, nx, k, f64::max, s, out)
    } else {
        window_extreme_by(z, nx, k, f64::min, s, out)
    }
}

/// Half-widths up to which the window is scanned directly (the running extremes cost
/// three comparisons a cell plus two transposes; a direct window 2k).
const SMALL_K: usize = 2;

/// [`window_extreme`] with `pick` the extreme of two values. Both passes of the running
/// extremes run over whole rows of the grid as lanes: along Y directly, along X on the
/// transposed grid. (The extreme of a set does not depend on the order it is taken in,
/// so each shortcut gives the same values.)
fn window_extreme_by(
    z: &[f64],
    nx: usize,
    k: usize,
    pick: impl Fn(f64, f64) -> f64 + Copy,
    s: &mut Scratch,
    out: &mut Vec<f64>,
) {
    let ny = z.len() / nx;
    out.clear();
    if k + 1 >= nx && k + 1 >= ny {
        // Every window holds the whole grid.
        let e = z.iter().copied().fold(f64::NAN, pick);
        out.resize(z.len(), e);
        return;
    }
    if k <= SMALL_K {
        // A narrow window directly: 2k comparisons a cell and pass, no transposes.
        let mut along_x = std::mem::take(&mut s.along_x);
        along_x.clear();
        along_x.resize(z.len(), 0.0);
        for (src, dst) in z.chunks_exact(nx).zip(along_x.chunks_exact_mut(nx)) {
            for (ix, d) in dst.iter_mut().enumerate() {
                let window = &src[ix.saturating_sub(k)..=(ix + k).min(nx - 1)];
                *d = window.iter().copied().fold(f64::NAN, pick);
            }
        }
        out.resize(z.len(), f64::NAN);
        for (iy, dst) in out.chunks_exact_mut(nx).enumerate() {
            for jy in iy.saturating_sub(k)..=(iy + k).min(ny - 1) {
                for (d, &v) in dst.iter_mut().zip(&along_x[jy * nx..(jy + 1) * nx]) {
                    *d = pick(*d, v);
                }
            }
        }
        s.along_x = along_x;
        return;
    }
    let transposed = |src: &[f64], cols: usize, dst: &mut [f64]| {
        let rows = src.len() / cols;
        for (r, line) in src.chunks_exact(cols).enumerate() {
            for (c, &v) in line.iter().enumerate() {
                dst[c * rows + r] = v;
            }
        }
    };
    let sized = |mut v: Vec<f64>| {
        v.clear();
        v.resize(z.len(), 0.0);
        v
    };
    let mut t = sized(std::mem::take(&mut s.transposed));
    let mut along_x = sized(std::mem::take(&mut s.along_x));
    // Along X: step ix, lane iy of the transposed grid.
    transposed(z, nx, &mut t);
    running_extreme(&t, &mut along_x, ny, k, pick, s);
    transposed(&along_x, ny, &mut t);
    // Along Y, each row of the grid a lane.
    out.resize(z.len(), 0.0);
    running_extreme(&t, out, nx, k, pick, s);
    (s.transposed, s.along_x) = (t, along_x);
}

/// Working buffers of [`window_extreme`], kept between its calls.
#[derive(Default)]
pub(super) struct Scratch {
    forward: Vec<f64>,
    backward: Vec<f64>,
    transposed: Vec<f64>,
    along_x: Vec<f64>,
}

/// For `values` of n = len / `lanes` steps of `lanes` independent lanes (step i of lane l
/// at i·lanes + l): `out` at step i = `pick` over steps i−k ..= i+k (clipped to 0..n).
/// The steps are padded with NaN (which `f64::min`/`max` skip) to whole blocks of
/// w = 2k+1 steps; g is the running extreme of each block forwards, h backwards, and
/// out[i] = pick(h[i], g[i+w−1]) in padded steps.
fn running_extreme(
    values: &[f64],
    out: &mut [f64],
    lanes: usize,
    k: usize,
    pick: impl Fn(f64, f64) -> f64,
    s: &mut Scratch,
) {
    let n = values.len() / lanes;
    if n == 0 {
        return;
    }
    if k + 1 >= n {
        // Every window holds every step.
        for l in 0..lanes {
            let e = (0..n).map(|i| values[i * lanes + l]).fold(f64::NAN, &pick);
            for i in 0..n {
                out[i * lanes + l] = e;
            }
        }
        return;
    }
    let w = 2 * k + 1;
    let steps = (n + 2 * k).div_ceil(w) * w;
    let (f, b) = (&mut s.forward, &mut s.backward);
    f.clear();
    f.resize(steps * lanes, f64::NAN);
    f[k * lanes..(k + n) * lanes].copy_from_slice(values);
    b.clear();
    b.extend_from_slice(f);
    for block in (0..steps).step_by(w) {
        for i in block + 1..block + w {
            let (done, next) = f.split_at_mut(i * lanes);
            for (v, prev) in next[..lanes].iter_mut().zip(&done[(i - 1) * lanes..]) {
                *v = pick(*prev, *v);
            }
        }
        for i in (block..block + w - 1).rev() {
            let (this, after) = b.split_at_mut((i + 1) * lanes);
            for (v, next) in this[i * lanes..].iter_mut().zip(&after[..lanes]) {
                *v = pick(*next, *v);
            }
        }
    }
    for i in 0..n {
        let (h, g) = (
            &b[i * lanes..(i + 1) * lanes],
            &f[(i + w - 1) * lanes..(i + w) * lanes],
        );
        for ((o, &h), &g) in out[i * lanes..(i + 1) * lanes].iter_mut().zip(h).zip(g) {
            *o = pick(h, g);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_extremes_match_brute_force() {
        let brute = |z: &[f64], nx: usize, ny: usize, k: usize, max: bool| -> Vec<f64> {
            let mut out = vec![f64::NAN; nx * ny];
            for iy in 0..ny {
                for ix in 0..nx {
                    let mut best = f64::NAN;
                    for jy in iy.saturating_sub(k)..=(iy + k).min(ny - 1) {
                        for jx in ix.saturating_sub(k)..=(ix + k).min(nx - 1) {
                            let v = z[jy * nx + jx];
                            best = if max { best.max(v) } else { best.min(v) };
                        }
                    }
                    out[iy * nx + ix] = best;
                }
            }
            out
        };
        let mut rng = crate::test_rng::Lcg(7);
        // One set of buffers for every grid and window, as the ground model uses them.
        let mut scratch = Scratch::default();
        for (nx, ny) in [(1, 1), (1, 9), (7, 3), (17, 17), (40, 23)] {
            let z: Vec<f64> = (0..nx * ny)
                .map(|_| {
                    let v = (rng.next_u64() >> 33) as f64 / (1u64 << 31) as f64;
                    if v < 0.1 {
                        f64::NAN
                    } else {
                        v
                    }
                })
                .collect();
            for k in [0, 1, 2, 4, 8, 16, 40] {
                for max in [false, true] {
                    let mut got = Vec::new();
                    window_extreme(&z, nx, k, max, &mut scratch, &mut got);
                    let want = brute(&z, nx, ny, k, max);
                    for (a, b) in got.iter().zip(&want) {
                        assert!(
                            a == b || (a.is_nan() && b.is_nan()),
                            "{nx}×{ny} k {k}: {a} {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn gaps_fill_ring_by_ring_from_the_cells_filled_before() {
        let nan = f64::NAN;
        // One row: the second cell is the mean of both ends, then nothing is missing.
        let mut z = vec![1.0, nan, 3.0];
        fill_gaps(&mut z, 3, 1);
        assert_eq!(z, vec![1.0, 2.0, 3.0]);
        // A ring at a time: the middle cell of 1×5 takes its value from the cells the
        // first ring filled (1 and 3), not from the ends alone.
        let mut z = vec![1.0, nan, nan, nan, 5.0];
        fill_gaps(&mut z, 5, 1);
        assert_eq!(z, vec![1.0, 1.0, 3.0, 5.0, 5.0]);
        // 3×3 with one value in a corner: every cell ends up with it.
        let mut z = vec![nan; 9];
        z[0] = 2.5;
        fill_gaps(&mut z, 3, 3);
        assert!(z.iter().all(|&v| v == 2.5));
        // All missing stays missing (no division by zero, no endless loop).
        let mut z = vec![nan; 4];
        fill_gaps(&mut z, 2, 2);
        assert!(z.iter().all(|v| v.is_nan()));
    }
}
