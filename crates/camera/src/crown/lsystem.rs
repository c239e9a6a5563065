//! Stage 6 — the skeleton as a bracketed L-system string, interpreted by a 3D turtle into
//! a mesh (Xu et al. §3.3 and Fig. 4; Sun et al. §3.1; P. Prusinkiewicz & A. Lindenmayer,
//! *The Algorithmic Beauty of Plants*, ch. 1.5).
//!
//! The turtle carries a position, a right-handed frame `H` (heading), `L` (left),
//! `U = H × L` (up) and a radius. Symbols (angles in degrees, lengths in metres):
//!
//! | symbol | action |
//! |---|---|
//! | `F(l,r)` | draw a frustum of length `l` along `H` from the current radius to `r`; the radius becomes `r` |
//! | `f(l)` | move `l` along `H` without drawing |
//! | `+(a)` / `-(a)` | turn about `U` by `+a` / `−a` (right-hand rule) |
//! | `&(a)` / `^(a)` | pitch about `L` by `+a` / `−a` |
//! | `/(a)` / `\(a)` | roll about `H` by `+a` / `−a` |
//! | `!(r)` | set the radius |
//! | `~(s)` | a leaf: an `s × s` quad in the `H`–`L` plane, from the position along `H` |
//! | `[` / `]` | push / pop the turtle state |
//!
//! A trunk becomes `F` pieces split where its children grow out; each child is a bracket
//! `[/(roll)&(pitch)!(r) …]` whose roll and pitch turn the parent's heading onto the
//! child's direction, so interpreting the string from the main trunk's base with
//! `H = +z, L = +x, U = +y` reproduces the skeleton's end points.

use super::params::CrownModelParams;
use super::skeleton::Skeleton;
use crate::geometry::{frustum, TriMesh, Vec3};
use crate::{Error, Result};
use std::fmt::Write as _;

/// Turtle state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turtle {
    /// Position, metres.
    pub position_m: Vec3,
    /// Heading (unit).
    pub h: Vec3,
    /// Left (unit).
    pub l: Vec3,
    /// Up (unit), `H × L`.
    pub u: Vec3,
    /// Current radius, metres.
    pub radius_m: f64,
}

/// Rotates `v` about the unit `axis` by `angle_rad` (right-hand rule, Rodrigues).
fn rotate(v: Vec3, axis: Vec3, angle_rad: f64) -> Vec3 {
    let (s, c) = angle_rad.sin_cos();
    v * c + axis.cross(&v) * s + axis * axis.dot(&v) * (1.0 - c)
}

impl Turtle {
    /// The start state: at `position_m`, heading up (`H = +z, L = +x, U = +y`).
    pub fn upright(position_m: Vec3, radius_m: f64) -> Self {
        Turtle {
            position_m,
            h: Vec3::z(),
            l: Vec3::x(),
            u: Vec3::y(),
            radius_m,
        }
    }
    /// `+(a)`: turn about `U`.
    pub fn turn(&mut self, a_rad: f64) {
        self.h = rotate(self.h, self.u, a_rad);
        self.l = rotate(self.l, self.u, a_rad);
    }
    /// `&(a)`: pitch about `L`.
    pub fn pitch(&mut self, a_rad: f64) {
        self.h = rotate(self.h, self.l, a_rad);
        self.u = rotate(self.u, self.l, a_rad);
    }
    /// `/(a)`: roll about `H`.
    pub fn roll(&mut self, a_rad: f64) {
        self.l = rotate(self.l, self.h, a_rad);
        self.u = rotate(self.u, self.h, a_rad);
    }
    /// Roll and pitch (degrees) that turn `H` onto the unit vector `dir`: after `/(roll)`
    /// and `&(pitch)`, `H = dir`.
    fn aim(&self, dir: Vec3) -> (f64, f64) {
        let (ch, cl, cu) = (dir.dot(&self.h), dir.dot(&self.l), dir.dot(&self.u));
        let pitch = ch.clamp(-1.0, 1.0).acos();
        // roll φ, then pitch θ about the new L: H' = cos θ H − sin θ (cos φ U − sin φ L).
        let roll = if cl.abs() + cu.abs() < 1e-15 {
            0.0
        } else {
            cl.atan2(-cu)
        };
        (roll.to_degrees(), pitch.to_degrees())
    }
}

/// A drawn `F` piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limb {
    /// Start, metres.
    pub start_m: Vec3,
    /// End, metres.
    pub end_m: Vec3,
    /// Radius at the start, metres.
    pub r_start_m: f64,
    /// Radius at the end, metres.
    pub r_end_m: f64,
}

/// A leaf quad: corners in order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leaf {
    /// The four corners, metres.
    pub corners_m: [Vec3; 4],
}

/// What the turtle drew.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TurtleDrawing {
    /// Frustum pieces.
    pub limbs: Vec<Limb>,
    /// Leaf quads.
    pub leaves: Vec<Leaf>,
}

/// The mesh model of the crown.
#[derive(Debug, Clone, PartialEq)]
pub struct CrownModel {
    /// The bracketed L-system string.
    pub lsystem: String,
    /// Where the string starts (the main trunk's base), metres, tree frame.
    pub origin_m: Vec3,
    /// The turtle's drawing.
    pub drawing: TurtleDrawing,
    /// Frustum limbs and leaf quads in one mesh.
    pub mesh: TriMesh,
    /// Per-vertex colour (bark brown, leaf green).
    pub colors: Vec<[u8; 3]>,
}

/// Writes the skeleton as a bracketed L-system string (see the module docs).
pub fn skeleton_to_lsystem(skeleton: &Skeleton, params: &CrownModelParams) -> String {
    let n = skeleton.trunks.len();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in &skeleton.trunks {
        if let Some(p) = t.parent {
            children[p].push(t.id);
        }
    }
    let base_r = params.trunk_radius_fraction * skeleton.height_m.max(1e-9);
    let leaf = params.leaf_size_fraction * skeleton.height_m.max(1e-9);
    let mut out = String::new();
    if let Some(main) = skeleton.trunks.first() {
        let turtle = Turtle::upright(main.start_m, base_r);
        let _ = write!(out, "!({base_r})");
        write_trunk(
            skeleton, &children, 0, turtle, params, base_r, leaf, &mut out,
        );
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn write_trunk(
    s: &Skeleton,
    children: &[Vec<usize>],
    id: usize,
    mut turtle: Turtle,
    p: &CrownModelParams,
    r0: f64,
    leaf: f64,
    out: &mut String,
) {
    let t = s.trunks[id];
    let len = t.length_m();
    let r_at = |along: f64| {
        r0 * (1.0 - (1.0 - p.tip_radius_ratio) * (along / len.max(1e-300)).clamp(0.0, 1.0))
    };
    let mut kids: Vec<(f64, usize)> = children[id]
        .iter()
        .map(|&c| ((s.trunks[c].start_m - t.start_m).norm().min(len), c))
        .collect();
    kids.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut done = 0.0;
    for (along, c) in kids {
        if along > done {
            let _ = write!(out, "F({},{})", along - done, r_at(along));
            turtle.position_m += turtle.h * (along - done);
            done = along;
        }
        let child = s.trunks[c];
        let dir = (child.end_m - child.start_m).normalize();
        let (roll, pitch) = turtle.aim(dir);
        let mut ct = turtle;
        ct.roll(roll.to_radians());
        ct.pitch(pitch.to_radians());
        let rc = r_at(along).min(r0 * p.child_radius_ratio);
        ct.radius_m = rc;
        // Start the child exactly at its own start point (it lies on this trunk).
        ct.position_m = turtle.position_m;
        let _ = write!(out, "[/({roll})&({pitch})!({rc})");
        write_trunk(s, children, c, ct, p, rc, leaf, out);
        out.push(']');
    }
    if len > done {
        let _ = write!(out, "F({},{})", len - done, r_at(len));
    }
    if children[id].is_empty() && p.leaves_per_tip > 0 {
        let step = 360.0 / f64::from(p.leaves_per_tip);
        for k in 0..p.leaves_per_tip {
            let _ = write!(out, "[/({})&(45)~({leaf})]", step * f64::from(k));
        }
    }
}

/// Reads `(a)` or `(a,b)` after a symbol.
fn args<'a>(
    chars: &mut std::iter::Peekable<std::str::CharIndices<'a>>,
    s: &'a str,
    sym: char,
) -> Result<Vec<f64>> {
    let bad = || {
        Error::Input(format!(
            "L-system: symbol `{sym}` needs a parenthesised argument"
        ))
    };
    let open = match chars.next() {
        Some((i, '(')) => i,
        _ => return Err(bad()),
    };
    let close = loop {
        match chars.next() {
            Some((i, ')')) => break i,
            Some(_) => {}
            None => return Err(bad()),
        }
    };
    s[open + 1..close]
        .split(',')
        .map(|a| {
            a.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::Input(format!("L-system: bad number `{a}` after `{sym}`")))
        })
        .collect()
}

/// Reads exactly one argument.
fn one<'a>(
    chars: &mut std::iter::Peekable<std::str::CharIndices<'a>>,
    s: &'a str,
    sym: char,
) -> Result<f64> {
    let a = args(chars, s, sym)?;
    match a[..] {
        [v] => Ok(v),
        _ => Err(Error::Input(format!(
            "L-system: `{sym}` takes one argument"
        ))),
    }
}

/// Interprets an L-system string with the turtle starting at `start`.
///
/// Errors on an unknown symbol, a malformed argument or unbalanced brackets.
pub fn interpret(lsystem: &str, start: Turtle) -> Result<TurtleDrawing> {
    let mut t = start;
    let mut stack: Vec<Turtle> = Vec::new();
    let mut out = TurtleDrawing::default();
    let mut chars = lsystem.char_indices().peekable();
    while let Some((_, c)) = chars.next() {
        match c {
            'F' => {
                let a = args(&mut chars, lsystem, c)?;
                let (l, r) = match a[..] {
                    [l, r] => (l, r),
                    [l] => (l, t.radius_m),
                    _ => {
                        return Err(Error::Input(
                            "L-system: `F` takes one or two arguments".into(),
                        ))
                    }
                };
                let end = t.position_m + t.h * l;
                out.limbs.push(Limb {
                    start_m: t.position_m,
                    end_m: end,
                    r_start_m: t.radius_m,
                    r_end_m: r,
                });
                t.position_m = end;
                t.radius_m = r;
            }
            'f' => {
                let l = one(&mut chars, lsystem, c)?;
                t.position_m += t.h * l;
            }
            '+' => t.turn(one(&mut chars, lsystem, c)?.to_radians()),
            '-' => t.turn(-one(&mut chars, lsystem, c)?.to_radians()),
            '&' => t.pitch(one(&mut chars, lsystem, c)?.to_radians()),
            '^' => t.pitch(-one(&mut chars, lsystem, c)?.to_radians()),
            '/' => t.roll(one(&mut chars, lsystem, c)?.to_radians()),
            '\\' => t.roll(-one(&mut chars, lsystem, c)?.to_radians()),
            '!' => t.radius_m = one(&mut chars, lsystem, c)?,
            '~' => {
                let s = one(&mut chars, lsystem, c)?;
                let (p, h, l) = (t.position_m, t.h * s, t.l * (0.5 * s));
                out.leaves.push(Leaf {
                    corners_m: [p - l, p + l, p + l + h, p - l + h],
                });
            }
            '[' => stack.push(t),
            ']' => {
                t = stack
                    .pop()
                    .ok_or_else(|| Error::Input("L-system: `]` without `[`".into()))?
            }
            c if c.is_whitespace() => {}
            other => return Err(Error::Input(format!("L-system: unknown symbol `{other}`"))),
        }
    }
    if !stack.is_empty() {
        return Err(Error::Input("L-system: unclosed `[`".into()));
    }
    Ok(out)
}

/// Bark and leaf colours of the mesh.
pub const BARK_RGB: [u8; 3] = [110, 78, 48];
/// Leaf colour.
pub const LEAF_RGB: [u8; 3] = [58, 140, 52];

/// The skeleton's model: L-system string, turtle drawing and mesh.
pub fn build_model(skeleton: &Skeleton, params: &CrownModelParams) -> Result<CrownModel> {
    let lsystem = skeleton_to_lsystem(skeleton, params);
    let origin_m = skeleton.trunks.first().map_or(Vec3::zeros(), |t| t.start_m);
    let drawing = interpret(&lsystem, Turtle::upright(origin_m, 0.0))?;
    let mut mesh = TriMesh::default();
    let mut colors = Vec::new();
    for l in &drawing.limbs {
        if let Some(m) = frustum(l.start_m, l.r_start_m, l.end_m, l.r_end_m) {
            mesh.append(&m);
        }
    }
    colors.resize(mesh.vertices.len(), BARK_RGB);
    for leaf in &drawing.leaves {
        let b = mesh.vertices.len() as u32;
        mesh.vertices.extend_from_slice(&leaf.corners_m);
        // Both sides, so that viewers with back-face culling show the leaf.
        mesh.faces.extend([
            [b, b + 1, b + 2],
            [b, b + 2, b + 3],
            [b, b + 2, b + 1],
            [b, b + 3, b + 2],
        ]);
    }
    colors.resize(mesh.vertices.len(), LEAF_RGB);
    Ok(CrownModel {
        lsystem,
        origin_m,
        drawing,
        mesh,
        colors,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crown::params::CrownSkeletonParams;
    use crate::crown::skeleton::build_skeleton;

    #[test]
    fn turtle_rotations_keep_a_right_handed_frame() {
        let mut t = Turtle::upright(Vec3::zeros(), 1.0);
        t.turn(0.3);
        t.pitch(-1.1);
        t.roll(2.0);
        assert!((t.h.cross(&t.l) - t.u).norm() < 1e-12);
        assert!((t.h.norm() - 1.0).abs() < 1e-12 && t.h.dot(&t.l).abs() < 1e-12);
        let d = interpret("F(2)+(90)F(1)", Turtle::upright(Vec3::zeros(), 0.1)).unwrap();
        // +90° about U = +y turns H = +z onto +x.
        assert!((d.limbs[1].end_m - Vec3::new(1.0, 0.0, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn string_reproduces_the_skeleton_end_points() {
        let pts: Vec<Vec3> = (0..40)
            .map(|i| {
                let a = i as f64 * 2.4;
                let r = 0.2 * i as f64;
                Vec3::new(
                    r * a.cos(),
                    r * a.sin(),
                    12.0 - 0.2 * i as f64 + (i % 3) as f64 * 0.4,
                )
            })
            .collect();
        let s = build_skeleton(&pts, &CrownSkeletonParams::default()).unwrap();
        assert_eq!(s.max_depth, 4);
        let m = build_model(&s, &CrownModelParams::default()).unwrap();
        let ends: Vec<Vec3> = m.drawing.limbs.iter().map(|l| l.end_m).collect();
        for t in &s.trunks {
            assert!(
                ends.iter().any(|e| (e - t.end_m).norm() < 1e-9),
                "trunk {} end {:?} not drawn",
                t.id,
                t.end_m
            );
        }
        let tips = (0..s.trunks.len())
            .filter(|&i| !s.trunks.iter().any(|t| t.parent == Some(i)))
            .count();
        assert_eq!(m.drawing.leaves.len(), tips * 6);
        assert_eq!(m.colors.len(), m.mesh.vertices.len());
        assert!(!m.mesh.is_empty());
    }

    #[test]
    fn malformed_strings_are_errors() {
        let t = Turtle::upright(Vec3::zeros(), 0.1);
        for bad in [
            "F", "F(", "F(x)", "[F(1)", "]", "Q(1)", "+(1,2)", "F(1,2,3)", "F(inf)",
        ] {
            assert!(interpret(bad, t).is_err(), "{bad}");
        }
        assert!(interpret("!(0.2)F(1,0.1)[&(30)~(0.5)]", t).is_ok());
    }
}
