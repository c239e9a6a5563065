//! Plot primitives for the report's SVG figures: data → pixel axes with "nice" ticks,
//! the |e_k| colour scale, escaping, and dot clouds drawn as one `<path>`.

use std::fmt::Write;
/// Upper end of the |e_k| colour scale, metres.
pub const COLOR_MAX_M: f64 = 0.010;

/// Colour of |e_k|: dark green (0) → orange (5 mm) → dark red (≥ 10 mm).
pub fn ek_color(e_m: f64) -> String {
    let t = (e_m.abs() / COLOR_MAX_M).clamp(0.0, 1.0);
    let stops = [
        (0.0, [27, 120, 55]),
        (0.5, [230, 145, 20]),
        (1.0, [165, 15, 21]),
    ];
    let (a, b) = if t <= 0.5 {
        (stops[0], stops[1])
    } else {
        (stops[1], stops[2])
    };
    let u = (t - a.0) / (b.0 - a.0);
    let c: Vec<u8> = (0..3)
        .map(|i| (a.1[i] as f64 + u * (b.1[i] as f64 - a.1[i] as f64)).round() as u8)
        .collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Escapes text for XML content and attributes.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A "nice" tick step (1, 2 or 5 × 10^k) giving about `n` ticks over `span`.
pub(super) fn tick_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// Data → pixel mapping of one plot area.
pub(super) struct Axes {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub left: f64,
    pub top: f64,
    pub w: f64,
    pub h: f64,
}

impl Axes {
    pub(crate) fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.0) / (self.x.1 - self.x.0) * self.w
    }
    pub(crate) fn py(&self, y: f64) -> f64 {
        self.top + self.h - (y - self.y.0) / (self.y.1 - self.y.0) * self.h
    }
    /// Frame, grid, ticks and axis labels.
    pub(crate) fn frame(&self, out: &mut String, xlabel: &str, ylabel: &str) {
        let (l, t, w, h) = (self.left, self.top, self.w, self.h);
        let _ = write!(
            out,
            r##"<rect x="{l}" y="{t}" width="{w}" height="{h}" fill="#fff" stroke="#333"/>"##
        );
        let sx = tick_step(self.x.1 - self.x.0, 6.0);
        let mut v = (self.x.0 / sx).ceil() * sx;
        while v <= self.x.1 + 1e-9 {
            let x = self.px(v);
            let _ = write!(
                out,
                r##"<line x1="{x:.1}" y1="{t}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
                t + h,
                t + h + 14.0,
                fmt_tick(v, sx)
            );
            v += sx;
        }
        let sy = tick_step(self.y.1 - self.y.0, 5.0);
        let mut v = (self.y.0 / sy).ceil() * sy;
        while v <= self.y.1 + 1e-9 {
            let y = self.py(v);
            let _ = write!(
                out,
                r##"<line x1="{l}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                l + w,
                l - 4.0,
                y + 4.0,
                fmt_tick(v, sy)
            );
            v += sy;
        }
        let _ = write!(
            out,
            r##"<rect x="{l}" y="{t}" width="{w}" height="{h}" fill="none" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text><text transform="translate({:.1} {:.1}) rotate(-90)" text-anchor="middle">{}</text>"##,
            l + w / 2.0,
            t + h + 30.0,
            esc(xlabel),
            l - 38.0,
            t + h / 2.0,
            esc(ylabel)
        );
    }
}

pub(super) fn fmt_tick(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    if step >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.*}", (-step.log10().floor()) as usize)
    }
}

pub(super) fn open(out: &mut String, kind: &str, w: f64, h: f64, title: &str) {
    let _ = write!(
        out,
        r#"<svg class="figure" data-figure="{kind}" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" height="{h}" font-size="11" font-family="sans-serif" role="img"><title>{}</title>"#,
        esc(title)
    );
}

/// Range [lo, hi] of `v` padded, or `default` when empty.
pub(super) fn extent(v: impl Iterator<Item = f64>, default: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo > hi {
        return default;
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// Zero-length round-capped subpaths: one `<path>` draws thousands of dots.
pub(super) fn dots(s: &mut String, pts: impl Iterator<Item = (f64, f64)>, color: &str, width: f64) {
    let _ = write!(
        s,
        r#"<path fill="none" stroke="{color}" stroke-width="{width}" stroke-linecap="round" d=""#
    );
    for (x, y) in pts {
        let _ = write!(s, "M{x:.1} {y:.1}h0");
    }
    s.push_str(r#""/>"#);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colors_and_ticks() {
        assert_eq!(ek_color(0.0), "#1b7837");
        assert_eq!(ek_color(-0.005), "#e69114");
        assert_eq!(ek_color(0.5), "#a50f15");
        assert_eq!(tick_step(10.0, 5.0), 2.0);
        assert_eq!(tick_step(0.3, 6.0), 0.05);
        assert_eq!(fmt_tick(0.15, 0.05), "0.15");
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
