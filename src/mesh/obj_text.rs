//! A light line scanner over OBJ text, run before tobj.
//!
//! tobj reports errors without line numbers, accepts `nan`/`inf` coordinates and silently drops
//! faces with fewer than three corners. This scanner finds those problems first, with the file's
//! 1-based line numbers, and records where each `v` and `vn` line is, so that `deform` can write
//! the file back with only those values replaced.

use crate::{Error, Result};
use std::path::Path;

/// What one pass over an OBJ file found.
#[derive(Debug, Default, Clone)]
pub struct ObjScan {
    /// Positions from `v` lines, in file order.
    pub positions: Vec<[f64; 3]>,
    /// Normals from `vn` lines, in file order.
    pub normals: Vec<[f64; 3]>,
    /// For each `vn` line, the first `v` index (0-based) a face corner pairs it with, if any.
    pub normal_first_position: Vec<Option<usize>>,
    /// For each `vn` line, whether corners pair it with more than one distinct position.
    pub normal_shared: Vec<bool>,
    /// 1-based line numbers of faces with fewer than three corners (tobj drops them).
    pub short_faces: Vec<usize>,
    /// Number of `vt` lines.
    pub texcoord_count: usize,
    /// Number of faces with three or more corners.
    pub face_count: usize,
}

/// One corner reference of an `f` line, with indices already resolved to 0-based.
#[derive(Debug, Clone, Copy)]
struct Corner {
    position: usize,
    normal: Option<usize>,
}

/// Scans `text` (the contents of `path`) and validates numbers and face indices.
pub fn scan(path: &Path, text: &str) -> Result<ObjScan> {
    let mut scan = ObjScan::default();
    // Faces may in principle reference vertices defined later, so index ranges are checked once
    // every count is known; keep the corners with their line numbers until then.
    let mut faces: Vec<(usize, Vec<Corner>)> = Vec::new();
    for (line_index, raw_line) in text.lines().enumerate() {
        let line_number = line_index + 1;
        let line = raw_line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let value = parse_triple(path, line_number, "v", &mut words)?;
                scan.positions.push(value);
            }
            Some("vn") => {
                let value = parse_triple(path, line_number, "vn", &mut words)?;
                scan.normals.push(value);
            }
            Some("vt") => scan.texcoord_count += 1,
            Some("f") => {
                let mut corners = Vec::new();
                for word in words {
                    corners.push(parse_corner(path, line_number, word, &scan)?);
                }
                if corners.len() < 3 {
                    scan.short_faces.push(line_number);
                } else {
                    scan.face_count += 1;
                    faces.push((line_number, corners));
                }
            }
            _ => {}
        }
    }
    scan.normal_first_position = vec![None; scan.normals.len()];
    scan.normal_shared = vec![false; scan.normals.len()];
    for (line_number, corners) in &faces {
        for corner in corners {
            if corner.position >= scan.positions.len() {
                return Err(Error::parse(
                    path,
                    *line_number,
                    format!(
                        "face refers to position {} but the file has {} `v` lines",
                        corner.position + 1,
                        scan.positions.len()
                    ),
                ));
            }
            if let Some(normal) = corner.normal {
                if normal >= scan.normals.len() {
                    return Err(Error::parse(
                        path,
                        *line_number,
                        format!(
                            "face refers to normal {} but the file has {} `vn` lines",
                            normal + 1,
                            scan.normals.len()
                        ),
                    ));
                }
                match scan.normal_first_position[normal] {
                    None => scan.normal_first_position[normal] = Some(corner.position),
                    Some(first) if first != corner.position => scan.normal_shared[normal] = true,
                    Some(_) => {}
                }
            }
        }
    }
    Ok(scan)
}

/// The largest coordinate magnitude accepted: squares and sums of squares of f32 values up to
/// this stay finite, so lengths, bounds and lattice fits never overflow.
pub const MAX_COORDINATE: f64 = 1e18;

fn parse_triple<'a>(
    path: &Path,
    line: usize,
    keyword: &str,
    words: &mut impl Iterator<Item = &'a str>,
) -> Result<[f64; 3]> {
    let mut value = [0.0; 3];
    for (axis, slot) in value.iter_mut().enumerate() {
        let word = words.next().ok_or_else(|| {
            Error::parse(
                path,
                line,
                format!("`{keyword}` needs 3 numbers, found {axis}"),
            )
        })?;
        let number: f64 = word.parse().map_err(|_| {
            Error::parse(path, line, format!("`{keyword}`: `{word}` is not a number"))
        })?;
        if !number.is_finite() {
            return Err(Error::parse(
                path,
                line,
                format!("`{keyword}`: `{word}` is not a finite number"),
            ));
        }
        if number.abs() > MAX_COORDINATE {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "`{keyword}`: `{word}` is beyond ±{MAX_COORDINATE:e} (crusher deforms and draws in f32)"
                ),
            ));
        }
        *slot = number;
    }
    Ok(value)
}

fn parse_corner(path: &Path, line: usize, word: &str, scan: &ObjScan) -> Result<Corner> {
    let mut parts = word.split('/');
    let position = resolve_index(path, line, parts.next(), scan.positions.len(), "position")?
        .ok_or_else(|| Error::parse(path, line, format!("face corner `{word}` has no position")))?;
    let _texcoord = resolve_index(path, line, parts.next(), scan.texcoord_count, "texcoord")?;
    let normal = resolve_index(path, line, parts.next(), scan.normals.len(), "normal")?;
    Ok(Corner { position, normal })
}

/// Resolves a 1-based (or negative, relative) OBJ index to 0-based. Empty means absent.
fn resolve_index(
    path: &Path,
    line: usize,
    word: Option<&str>,
    defined_so_far: usize,
    what: &str,
) -> Result<Option<usize>> {
    let Some(word) = word.filter(|w| !w.is_empty()) else {
        return Ok(None);
    };
    let index: i64 = word.parse().map_err(|_| {
        Error::parse(
            path,
            line,
            format!("face {what} index `{word}` is not an integer"),
        )
    })?;
    match index {
        0 => Err(Error::parse(
            path,
            line,
            format!("face {what} index 0 is invalid (OBJ indices start at 1)"),
        )),
        i if i > 0 => Ok(Some((i - 1) as usize)),
        i => {
            let back = i.unsigned_abs() as usize;
            if back > defined_so_far {
                Err(Error::parse(
                    path,
                    line,
                    format!("relative face {what} index {i} reaches before the first one"),
                ))
            } else {
                Ok(Some(defined_so_far - back))
            }
        }
    }
}

/// Rewrites OBJ `text`, replacing the values of the `v` lines (and of the `vn` lines when
/// `normals` is given) and keeping every other byte, line ending and comment as it was.
#[must_use]
pub fn rewrite_vertices(
    text: &str,
    positions: &[[f64; 3]],
    normals: Option<&[[f64; 3]]>,
) -> String {
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    let mut next_position = 0;
    let mut next_normal = 0;
    for piece in text.split_inclusive('\n') {
        let body = piece.trim_end_matches(['\n', '\r']);
        let ending = &piece[body.len()..];
        let trimmed = body.trim_start();
        let keyword = trimmed.split_whitespace().next();
        match (keyword, normals) {
            (Some("v"), _) if next_position < positions.len() => {
                out.push_str(&replace_triple(body, "v", positions[next_position]));
                next_position += 1;
            }
            (Some("vn"), Some(normals)) if next_normal < normals.len() => {
                out.push_str(&replace_triple(body, "vn", normals[next_normal]));
                next_normal += 1;
            }
            _ => out.push_str(body),
        }
        out.push_str(ending);
    }
    out
}

/// Replaces the first three numbers after `keyword`, keeping any trailing values (w or colours)
/// and comments.
fn replace_triple(body: &str, keyword: &str, value: [f64; 3]) -> String {
    let indent_len = body.len() - body.trim_start().len();
    let rest = &body[indent_len + keyword.len()..];
    let mut words = rest.split_whitespace();
    for _ in 0..3 {
        words.next();
    }
    let mut line = format!(
        "{}{keyword} {} {} {}",
        &body[..indent_len],
        format_coordinate(value[0]),
        format_coordinate(value[1]),
        format_coordinate(value[2])
    );
    for word in words {
        line.push(' ');
        line.push_str(word);
    }
    line
}

/// Shortest decimal that round-trips the value as f32 (the precision every consumer reads).
fn format_coordinate(value: f64) -> String {
    let single = value as f32;
    if single == 0.0 {
        return "0".to_string();
    }
    format!("{single}")
}

/// Each material's triangles (by index), in triangle order: a triangle is its first vertex's
/// material's.
#[must_use]
pub fn triangles_by_material(mesh: &super::Mesh) -> Vec<Vec<usize>> {
    let mut by_material: Vec<Vec<usize>> = vec![Vec::new(); mesh.materials.len()];
    for (t, triangle) in mesh.indices.chunks_exact(3).enumerate() {
        let material = mesh.vertex_materials[triangle[0] as usize] as usize;
        by_material[material.min(mesh.materials.len() - 1)].push(t);
    }
    by_material
}

/// A mesh as OBJ text (positions, normals, faces grouped by material) and its MTL text;
/// `mtl_name` is the file name the OBJ's `mtllib` line refers to.
#[must_use]
pub fn write_obj(mesh: &super::Mesh, mtl_name: &str) -> (String, String) {
    use std::fmt::Write as _;
    let mut obj = String::with_capacity(mesh.vertex_count() * 64 + mesh.indices.len() * 8);
    let _ = writeln!(
        obj,
        "# {} ({} vertices, {} triangles), written by crusher",
        mesh.name,
        mesh.vertex_count(),
        mesh.triangle_count()
    );
    let _ = writeln!(obj, "mtllib {mtl_name}");
    for p in &mesh.positions {
        let _ = writeln!(obj, "v {} {} {}", p.x, p.y, p.z);
    }
    for n in &mesh.normals {
        let _ = writeln!(obj, "vn {} {} {}", n.x, n.y, n.z);
    }
    for (material, triangles) in mesh.materials.iter().zip(&triangles_by_material(mesh)) {
        if triangles.is_empty() {
            continue;
        }
        let _ = writeln!(obj, "usemtl {}", material.name);
        for &t in triangles {
            let [a, b, c] = [0, 1, 2].map(|k| mesh.indices[t * 3 + k] + 1);
            let _ = writeln!(obj, "f {a}//{a} {b}//{b} {c}//{c}");
        }
    }
    let mut mtl = String::new();
    for material in &mesh.materials {
        let [r, g, b] = material.color;
        let _ = writeln!(mtl, "newmtl {}\nKd {r} {g} {b}\n", material.name);
    }
    (obj, mtl)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("t.obj")
    }

    #[test]
    fn scans_positions_normals_and_short_faces() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 1 2\n";
        let scan = scan(p(), text).unwrap();
        assert_eq!(scan.positions.len(), 3);
        assert_eq!(scan.normals.len(), 1);
        assert_eq!(scan.face_count, 1);
        assert_eq!(scan.short_faces, vec![6]);
        assert_eq!(scan.normal_first_position, vec![Some(0)]);
        assert!(scan.normal_shared[0]);
    }

    #[test]
    fn coordinates_beyond_f32_range_are_errors() {
        let err = scan(Path::new("t.obj"), "v 0 0 0\nv 1e39 0 0\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("t.obj:2") && err.contains("1e39"), "{err}");
        assert!(scan(Path::new("t.obj"), "vn 0 -2e18 0\n").is_err());
        assert!(scan(Path::new("t.obj"), "v 1e18 -1e18 0\n").is_ok());
    }

    #[test]
    fn non_finite_is_an_error_with_its_line() {
        let err = scan(p(), "v 0 0 0\nv nan 1 2\n").unwrap_err().to_string();
        assert!(err.contains("t.obj:2") && err.contains("finite"), "{err}");
    }

    #[test]
    fn out_of_range_index_is_an_error_with_its_line() {
        let err = scan(p(), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("t.obj:4") && err.contains("position 9"),
            "{err}"
        );
        let err = scan(p(), "v 0 0 0\nf -1 -2 -3\n").unwrap_err().to_string();
        assert!(err.contains("before the first"), "{err}");
    }

    #[test]
    fn rewrite_keeps_everything_but_values() {
        let text = "# head\r\nv 1 2 3 0.5 0.5 0.5\r\nvn 0 0 1\r\nf 1 1 1\r\n";
        let out = rewrite_vertices(text, &[[4.0, 5.5, -6.0]], Some(&[[0.0, 1.0, 0.0]]));
        assert_eq!(
            out,
            "# head\r\nv 4 5.5 -6 0.5 0.5 0.5\r\nvn 0 1 0\r\nf 1 1 1\r\n"
        );
        let out = rewrite_vertices(text, &[[4.0, 5.5, -6.0]], None);
        assert!(out.contains("vn 0 0 1\r\n"));
    }
}
