//! Wavefront OBJ text ⇄ [`TriMesh`]: the geometry of `v` and `f` lines only.
//!
//! Parsing reads `v x y z` (a 4th `w` or trailing vertex colours are ignored) and
//! `f` with 3 or more corners, each `v`, `v/vt`, `v/vt/vn` or `v//vn`; only the position index
//! is used. Indices are 1-based, negative ones count back from the last vertex defined so far,
//! polygons are fan-triangulated (`0 1 2`, `0 2 3`, …: right for the convex faces that OBJ
//! exporters write). Every other statement (`vt`, `vn`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`,
//! …) and `#` comments are skipped. Errors name the 1-based line number. Files are read by the
//! callers in [`crate::io`] / [`crate::dataset`]; this module works on strings.
//!
//! Writing emits `v` lines with Rust's shortest round-trip float formatting, so
//! `parse_obj(&write_obj(m)) == m` exactly.

use std::fmt::Write as _;

use nalgebra::Point3;

use super::{GeometryError, TriMesh};

/// Parses OBJ text into a mesh (see the module docs for what is read).
pub fn parse_obj(text: &str) -> Result<TriMesh, GeometryError> {
    let mut positions: Vec<Point3<f64>> = Vec::new();
    // Positive indices may refer to vertices defined later in the file, so they are checked
    // against the final count, with the line they came from.
    let mut faces: Vec<(usize, [i64; 3])> = Vec::new();
    for (number, raw) in text.lines().enumerate() {
        let line_number = number + 1;
        let error = |message: String| GeometryError::ObjParse { line: line_number, message };
        let line = raw.split('#').next().unwrap_or("");
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let values: Vec<&str> = tokens.collect();
                if values.len() < 3 {
                    return Err(error(format!("a vertex needs 3 coordinates, got {}", values.len())));
                }
                let mut xyz = [0.0; 3];
                for (k, value) in values[..3].iter().enumerate() {
                    xyz[k] = value
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| error(format!("vertex coordinate {value:?} is not a finite number")))?;
                }
                positions.push(Point3::from(xyz));
            }
            Some("f") => {
                let corners = tokens
                    .map(|corner| resolve_corner(corner, positions.len()).map_err(&error))
                    .collect::<Result<Vec<i64>, _>>()?;
                if corners.len() < 3 {
                    return Err(error(format!("a face needs at least 3 corners, got {}", corners.len())));
                }
                for k in 1..corners.len() - 1 {
                    faces.push((line_number, [corners[0], corners[k], corners[k + 1]]));
                }
            }
            _ => {}
        }
    }
    let vertex_count = positions.len();
    let mut triangles = Vec::with_capacity(faces.len());
    for (line, corners) in faces {
        let mut triangle = [0u32; 3];
        for (slot, &index) in triangle.iter_mut().zip(&corners) {
            *slot = u32::try_from(index).ok().filter(|&i| (i as usize) < vertex_count).ok_or_else(|| {
                GeometryError::ObjParse {
                    line,
                    message: format!("vertex {} does not exist ({vertex_count} vertices)", index + 1),
                }
            })?;
        }
        triangles.push(triangle);
    }
    TriMesh::new(positions, triangles)
}

/// 0-based position index of one face corner (`v`, `v/vt`, `v/vt/vn`, `v//vn`); `defined` is the
/// number of vertices read so far, the base of negative indices. Positive results may still be
/// out of range (checked once the whole file is read).
fn resolve_corner(corner: &str, defined: usize) -> Result<i64, String> {
    let position = corner.split('/').next().unwrap_or("");
    let index: i64 =
        position.parse().map_err(|_| format!("face corner {corner:?} does not start with a vertex index"))?;
    match index {
        0 => Err(format!("face corner {corner:?}: OBJ indices start at 1")),
        i if i > 0 => Ok(i - 1),
        i => {
            let resolved = defined as i64 + i;
            if resolved < 0 {
                Err(format!("face corner {corner:?} reaches before the first vertex ({defined} defined so far)"))
            } else {
                Ok(resolved)
            }
        }
    }
}

/// OBJ text of a mesh: a comment line, one `v` line per vertex, one `f` line per triangle.
pub fn write_obj(mesh: &TriMesh) -> String {
    let mut text = String::with_capacity(32 * (mesh.positions().len() + mesh.triangles().len()) + 64);
    // Writing into a String cannot fail.
    let _ = writeln!(text, "# msos: {} vertices, {} triangles", mesh.positions().len(), mesh.triangles().len());
    for p in mesh.positions() {
        let _ = writeln!(text, "v {} {} {}", p.x, p.y, p.z);
    }
    for [a, b, c] in mesh.triangles() {
        let _ = writeln!(text, "f {} {} {}", a + 1, b + 1, c + 1);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::fixtures::uv_sphere;

    #[test]
    fn write_then_parse_is_exact() {
        let sphere = uv_sphere(0.123_456_789, 7, 11);
        let text = write_obj(&sphere);
        assert_eq!(parse_obj(&text).unwrap(), sphere);
        let empty = TriMesh::new(vec![], vec![]).unwrap();
        assert_eq!(parse_obj(&write_obj(&empty)).unwrap(), empty);
    }

    #[test]
    fn parses_corner_forms_polygons_and_negative_indices() {
        let text = "\
# a unit square as a quad, then a triangle using relative indices
mtllib square.mtl
o square
v 0 0 0
v 1 0 0   # trailing comment
v 1 1 0 1.0
v 0 1 0 0.5 0.5 0.5
vt 0 0
vn 0 0 1
usemtl red
s off
f 1/1/1 2/1/1 3//1 4/1
v 2 0 0
f -4 -1 -3
l 1 2
";
        let mesh = parse_obj(text).unwrap();
        assert_eq!(mesh.positions().len(), 5);
        assert_eq!(mesh.positions()[3], Point3::new(0.0, 1.0, 0.0));
        // The quad 1 2 3 4 fans into (1 2 3), (1 3 4); -4 -1 -3 after 5 vertices is 2 5 3.
        assert_eq!(mesh.triangles(), &[[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
        assert!((mesh.surface_area() - 1.5).abs() < 1e-15);
    }

    #[test]
    fn forward_references_are_allowed() {
        let mesh = parse_obj("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(mesh.triangles(), &[[0, 1, 2]]);
    }

    #[test]
    fn malformed_lines_name_their_line_number() {
        let cases = [
            ("v 0 0 0\nv 1 0\n", 2, "3 coordinates"),
            ("v 0 0 0\nv 1 zero 0\n", 2, "not a finite number"),
            ("v 0 0 nan\n", 1, "not a finite number"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2\n", 5, "at least 3 corners"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x/1\n", 4, "vertex index"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", 4, "start at 1"),
            ("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", 3, "before the first vertex"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# ok\nf 1 2 4\n", 6, "vertex 4 does not exist"),
        ];
        for (text, line, needle) in cases {
            match parse_obj(text) {
                Err(GeometryError::ObjParse { line: got, message }) => {
                    assert_eq!(got, line, "{text:?}: {message}");
                    assert!(message.contains(needle), "{text:?}: {message}");
                }
                other => panic!("{text:?}: expected an OBJ error, got {other:?}"),
            }
        }
        let shown = parse_obj("v 1\n").unwrap_err().to_string();
        assert!(shown.starts_with("OBJ line 1:"), "{shown}");
    }
}
