//! Triangle meshes for the simulator: PLY (faces) and Wavefront OBJ.

use crate::bail_format;
use crate::error::{Error, FormatError, Result};
use std::path::Path;

/// Vertex positions and triangles (polygons split into fans).
pub type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Reads a `.ply` or `.obj` mesh.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mesh = match ext.as_str() {
        "ply" => super::ply::parse_mesh(&bytes),
        "obj" => parse_obj(&bytes),
        _ => Err(FormatError::new("a mesh must be .ply or .obj")),
    }
    .map_err(|e| Error::bad_input(path, e.0))?;
    if mesh.1.is_empty() {
        return Err(Error::bad_input(path, "the mesh has no faces"));
    }
    Ok(mesh)
}

/// Wavefront OBJ: `v x y z` and `f a b c ...` (1-based, negative = relative,
/// `a/t/n` forms); everything else is ignored.
pub fn parse_obj(bytes: &[u8]) -> std::result::Result<Mesh, FormatError> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        bail_format!("not a text file");
    };
    let (mut vertices, mut triangles) = (Vec::new(), Vec::new());
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            Some("v") => {
                let v: Vec<f64> = words.take(3).filter_map(|w| w.parse().ok()).collect();
                if v.len() != 3 {
                    bail_format!("line {}: a vertex needs x y z", n + 1);
                }
                vertices.push([v[0], v[1], v[2]]);
            }
            Some("f") => {
                let mut idx = Vec::new();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let Ok(i) = first.parse::<i64>() else {
                        bail_format!("line {}: bad face index '{w}'", n + 1);
                    };
                    let i = if i < 0 {
                        vertices.len() as i64 + i
                    } else {
                        i - 1
                    };
                    if i < 0 || i >= vertices.len() as i64 {
                        bail_format!("line {}: face index {w} out of range", n + 1);
                    }
                    idx.push(i as u32);
                }
                for k in 1..idx.len().saturating_sub(1) {
                    triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok((vertices, triangles))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_quads_become_two_triangles() {
        let (v, t) = parse_obj(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 3/3 -1\n").unwrap();
        assert_eq!(v.len(), 4);
        assert_eq!(t, vec![[0, 1, 2], [0, 2, 3]]);
        assert!(parse_obj(b"v 0 0 0\nf 1 2 3\n").is_err());
    }

    #[test]
    fn ply_faces_are_read() {
        let bytes = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
        let (v, t) = super::super::ply::parse_mesh(bytes).unwrap();
        assert_eq!((v.len(), t), (4, vec![[0, 1, 2], [0, 2, 3]]));
    }
}
