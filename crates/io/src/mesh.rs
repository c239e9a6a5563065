//! Mesh output: PLY (binary little-endian) and Wavefront OBJ.

use super::atomic::write_err;
use crate::geometry::TriMesh;
use crate::Result;
use std::io::Write;
use std::path::Path;

/// Mesh file format, chosen from the extension by [`MeshFormat::from_path`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary little-endian PLY (CloudCompare, MeshLab).
    Ply,
    /// Wavefront OBJ (text).
    Obj,
}

impl MeshFormat {
    /// `.obj` → OBJ, anything else → PLY.
    pub fn from_path(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("obj") => MeshFormat::Obj,
            _ => MeshFormat::Ply,
        }
    }
}

/// Writes `mesh` to `w` as binary PLY, vertices as float32, optional per-vertex colour.
pub fn write_ply(
    w: &mut dyn Write,
    mesh: &TriMesh,
    colors: Option<&[[u8; 3]]>,
) -> std::io::Result<()> {
    writeln!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment made by trunkline"
    )?;
    writeln!(w, "element vertex {}", mesh.vertices.len())?;
    writeln!(w, "property float x\nproperty float y\nproperty float z")?;
    if colors.is_some() {
        writeln!(
            w,
            "property uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
    }
    writeln!(w, "element face {}", mesh.faces.len())?;
    writeln!(w, "property list uchar uint vertex_indices\nend_header")?;
    for (i, v) in mesh.vertices.iter().enumerate() {
        for c in v.iter() {
            w.write_all(&(*c as f32).to_le_bytes())?;
        }
        if let Some(cs) = colors {
            w.write_all(&cs.get(i).copied().unwrap_or([200, 200, 200]))?;
        }
    }
    for f in &mesh.faces {
        w.write_all(&[3u8])?;
        for i in f {
            w.write_all(&i.to_le_bytes())?;
        }
    }
    Ok(())
}

/// Writes `mesh` to `w` as OBJ (1-based indices).
pub fn write_obj(w: &mut dyn Write, mesh: &TriMesh) -> std::io::Result<()> {
    writeln!(w, "# made by trunkline")?;
    for v in &mesh.vertices {
        writeln!(w, "v {:.6} {:.6} {:.6}", v.x, v.y, v.z)?;
    }
    for f in &mesh.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
    }
    Ok(())
}

/// Writes `mesh` to `path` atomically, in the format its extension names.
pub fn save_mesh(path: &Path, mesh: &TriMesh, colors: Option<&[[u8; 3]]>) -> Result<()> {
    stage_mesh(path, mesh, colors)?.publish()
}

/// Writes `mesh` for `path` as [`save_mesh`] does and keeps it staged, to publish with
/// the other outputs of a command. A vertex that is not finite in float32 is an error:
/// a mesh viewer cannot show it.
pub fn stage_mesh(
    path: &Path,
    mesh: &TriMesh,
    colors: Option<&[[u8; 3]]>,
) -> Result<super::atomic::Staged> {
    if let Some(i) = mesh
        .vertices
        .iter()
        .position(|v| v.iter().any(|c| !(*c as f32).is_finite()))
    {
        return Err(crate::Error::format(
            path,
            format!(
                "mesh vertex {i} is not finite ({:?}): the inputs give points out of range",
                mesh.vertices[i].as_slice()
            ),
        ));
    }
    super::atomic::stage(path, |w| {
        match MeshFormat::from_path(path) {
            MeshFormat::Ply => write_ply(w, mesh, colors),
            MeshFormat::Obj => write_obj(w, mesh),
        }
        .map_err(write_err(path))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{frustum, Vec3};

    #[test]
    fn ply_header_and_size_match_the_mesh() {
        let m = frustum(Vec3::zeros(), 0.2, Vec3::z(), 0.1).unwrap();
        let mut buf = Vec::new();
        write_ply(&mut buf, &m, None).unwrap();
        let text = String::from_utf8_lossy(&buf);
        assert!(text.contains("element vertex 24") && text.contains("element face 44"));
        let header_len = text.find("end_header\n").unwrap() + "end_header\n".len();
        assert_eq!(buf.len() - header_len, 24 * 12 + 44 * 13);
        let mut obj = Vec::new();
        write_obj(&mut obj, &m).unwrap();
        let obj = String::from_utf8(obj).unwrap();
        assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 24);
        assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 44);
    }
}
