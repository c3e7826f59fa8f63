//! OBJ + MTL loading through tobj. The text is scanned first for line-accurate errors (see
//! [`super::obj_text`]), MTL colour lines are checked before tobj sees them (tobj 4.0.5 panics
//! on `Ka 1 0`), and tobj itself runs under `catch_unwind` as a backstop, so loading never
//! panics. The result is validated into a [`Mesh`]: finite values, indices in range, unit
//! normals (smooth ones computed where the file has none).

use std::cell::RefCell;
use std::collections::HashMap;
use std::io::{BufRead, Cursor};
use std::path::{Path, PathBuf};

use glam::Vec3;

use super::{DEFAULT_COLOR, Material, Mesh, obj_text, smooth_normals};
use crate::{Error, Result};

/// A loaded mesh with the warnings its loading raised (also logged).
#[derive(Debug, Clone)]
pub struct LoadedMesh {
    /// The validated mesh.
    pub mesh: Mesh,
    /// The pre-scan of the OBJ text: `v` and `vn` lines in file order.
    pub scan: obj_text::ObjScan,
    /// Every warning raised, for the caller to report (`assets` logs them).
    pub warnings: Vec<String>,
}

/// Loads an OBJ file and the MTL files it names (looked up beside it).
pub fn load_obj(path: &Path) -> Result<LoadedMesh> {
    let text = read_text(path)?;
    load_obj_from_text(path, &text)
}

/// Loads OBJ `text` already read from `path`, with MTL files looked up beside `path`.
pub fn load_obj_from_text(path: &Path, text: &str) -> Result<LoadedMesh> {
    let directory = path.parent().map(Path::to_path_buf).unwrap_or_default();
    load_obj_text(path, text, |name| {
        let mtl_path = directory.join(name);
        match std::fs::read_to_string(&mtl_path) {
            Ok(text) => Ok(Some((mtl_path, text))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(Error::io(mtl_path, e)),
        }
    })
}

/// Reads a whole text file, naming it in any error.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        Error::parse(
            path,
            0,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Loads OBJ `text` named `path`. `find_mtl` returns an MTL file's path and contents for a
/// `mtllib` name, or `None` when it does not exist.
pub fn load_obj_text(
    path: &Path,
    text: &str,
    find_mtl: impl Fn(&str) -> Result<Option<(PathBuf, String)>>,
) -> Result<LoadedMesh> {
    let scan = obj_text::scan(path, text)?;
    let mut warnings = Vec::new();
    if !scan.short_faces.is_empty() {
        warnings.push(format!(
            "{}: ignored {} face(s) with fewer than 3 corners (first at line {})",
            path.display(),
            scan.short_faces.len(),
            scan.short_faces[0]
        ));
    }

    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj's material callback is `Fn`: collect its outcomes through cells.
    let mtl_error: RefCell<Option<Error>> = RefCell::new(None);
    let mtl_warnings: RefCell<Vec<String>> = RefCell::new(Vec::new());
    let mut reader = LineCountingReader::new(Cursor::new(text.as_bytes()));
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut reader, &options, |mtl_name| {
            let name = mtl_name.to_string_lossy();
            match find_mtl(&name) {
                Ok(Some((mtl_path, mtl_text))) => match load_mtl_text(&mtl_path, &mtl_text) {
                    Ok(loaded) => Ok(loaded),
                    Err(e) => {
                        *mtl_error.borrow_mut() = Some(e);
                        Err(tobj::LoadError::MaterialParseError)
                    }
                },
                Ok(None) => {
                    mtl_warnings.borrow_mut().push(format!(
                        "{}: material library `{name}` not found; using the default colour",
                        path.display()
                    ));
                    Err(tobj::LoadError::OpenFileFailed)
                }
                Err(e) => {
                    *mtl_error.borrow_mut() = Some(e);
                    Err(tobj::LoadError::OpenFileFailed)
                }
            }
        })
    }));
    if let Some(error) = mtl_error.into_inner() {
        return Err(error);
    }
    warnings.extend(mtl_warnings.into_inner());
    let (models, materials) = match loaded {
        Ok(Ok(result)) => result,
        Ok(Err(e)) => {
            return Err(Error::parse(path, reader.lines_read, format!("OBJ: {e}")));
        }
        Err(_) => {
            return Err(Error::parse(
                path,
                0,
                "OBJ: the tobj parser panicked on this file",
            ));
        }
    };
    let materials = materials.unwrap_or_default();

    let mesh = assemble(path, &models, &materials, &mut warnings)?;
    Ok(LoadedMesh {
        mesh,
        scan,
        warnings,
    })
}

/// What tobj's MTL loader yields on success: materials and their index by name.
/// (tobj is built without its `ahash` feature, so this is std's map.)
type MaterialsAndIndex = (Vec<tobj::Material>, HashMap<String, usize>);

/// Parses MTL text, rejecting what tobj would panic on.
fn load_mtl_text(path: &Path, text: &str) -> Result<MaterialsAndIndex> {
    for (index, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        if let Some(keyword @ ("Ka" | "Kd" | "Ks" | "Ke" | "Tf" | "Kt")) = words.next() {
            let numbers: Vec<&str> = words.collect();
            if numbers.first() == Some(&"spectral") || numbers.first() == Some(&"xyz") {
                continue;
            }
            if numbers.len() < 3 {
                return Err(Error::parse(
                    path,
                    index + 1,
                    format!("MTL `{keyword}` needs 3 numbers, found {}", numbers.len()),
                ));
            }
            for word in &numbers[..3] {
                match word.parse::<f32>() {
                    Ok(v) if v.is_finite() => {}
                    _ => {
                        return Err(Error::parse(
                            path,
                            index + 1,
                            format!("MTL `{keyword}`: `{word}` is not a finite number"),
                        ));
                    }
                }
            }
        }
    }
    let mut reader = LineCountingReader::new(Cursor::new(text.as_bytes()));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_mtl_buf(&mut reader)
    }));
    match result {
        Ok(Ok(loaded)) => Ok(loaded),
        Ok(Err(e)) => Err(Error::parse(path, reader.lines_read, format!("MTL: {e}"))),
        Err(_) => Err(Error::parse(
            path,
            0,
            "MTL: the tobj parser panicked on this file",
        )),
    }
}

/// Joins tobj's per-material models into one mesh of unique (position, normal, material) corners.
fn assemble(
    path: &Path,
    models: &[tobj::Model],
    tobj_materials: &[tobj::Material],
    warnings: &mut Vec<String>,
) -> Result<Mesh> {
    let mut materials: Vec<Material> = tobj_materials
        .iter()
        .map(|m| Material {
            name: m.name.clone(),
            color: m.diffuse.unwrap_or(DEFAULT_COLOR),
        })
        .collect();
    let default_material = materials.len() as u32;
    let mut used_default = false;

    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut has_file_normal = Vec::new();
    let mut vertex_materials = Vec::new();
    let mut indices = Vec::new();
    for model in models {
        let m = &model.mesh;
        let material = match m.material_id {
            Some(id) if id < materials.len() => id as u32,
            _ => {
                used_default = true;
                default_material
            }
        };
        let with_normals = !m.normal_indices.is_empty() && !m.normals.is_empty();
        let mut corner_vertex: HashMap<(u32, u32), u32> = HashMap::new();
        for (corner, &position_index) in m.indices.iter().enumerate() {
            let normal_index = if with_normals {
                m.normal_indices[corner]
            } else {
                u32::MAX
            };
            let vertex = *corner_vertex
                .entry((position_index, normal_index))
                .or_insert_with(|| {
                    let p = position_index as usize * 3;
                    positions.push(Vec3::new(
                        m.positions[p],
                        m.positions[p + 1],
                        m.positions[p + 2],
                    ));
                    if normal_index == u32::MAX {
                        normals.push(Vec3::ZERO);
                        has_file_normal.push(false);
                    } else {
                        let n = normal_index as usize * 3;
                        normals.push(Vec3::new(m.normals[n], m.normals[n + 1], m.normals[n + 2]));
                        has_file_normal.push(true);
                    }
                    vertex_materials.push(material);
                    (positions.len() - 1) as u32
                });
            indices.push(vertex);
        }
    }
    if indices.is_empty() {
        return Err(Error::parse(path, 0, "the mesh has no triangles"));
    }
    if used_default {
        materials.push(Material {
            name: "default".to_string(),
            color: DEFAULT_COLOR,
        });
    }

    let smooth = smooth_normals(&positions, &indices);
    let mut replaced = 0usize;
    for (i, normal) in normals.iter_mut().enumerate() {
        let length = normal.length();
        if has_file_normal[i] && length > 1e-12 {
            *normal /= length;
        } else {
            if has_file_normal[i] {
                replaced += 1;
            }
            *normal = smooth[i];
        }
    }
    if replaced > 0 {
        warnings.push(format!(
            "{}: {replaced} zero-length file normal(s) replaced by computed smooth normals",
            path.display()
        ));
    }
    Ok(Mesh {
        texture: None,
        name: path.display().to_string(),
        positions,
        normals,
        vertex_materials,
        indices,
        materials,
    })
}

/// A `BufRead` adaptor that counts the lines its reader has consumed, so that tobj's errors
/// (which carry no position) can be given a line number.
struct LineCountingReader<R> {
    inner: R,
    lines_read: usize,
}

impl<R> LineCountingReader<R> {
    fn new(inner: R) -> Self {
        Self {
            inner,
            lines_read: 0,
        }
    }
}

impl<R: BufRead> std::io::Read for LineCountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let available = self.fill_buf()?;
        let n = available.len().min(buf.len());
        buf[..n].copy_from_slice(&available[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl<R: BufRead> BufRead for LineCountingReader<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }

    fn consume(&mut self, amount: usize) {
        if let Ok(buffer) = self.inner.fill_buf() {
            let end = amount.min(buffer.len());
            self.lines_read += buffer[..end].iter().filter(|&&b| b == b'\n').count();
        }
        self.inner.consume(amount);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Bounds, generate};

    fn load(obj: &str, mtl: Option<&str>) -> Result<LoadedMesh> {
        load_obj_text(Path::new("test.obj"), obj, |name| {
            Ok(mtl.map(|t| (PathBuf::from(name), t.to_string())))
        })
    }

    const QUAD: &str = "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4\n";

    #[test]
    fn quad_is_triangulated_with_material_and_computed_normals() {
        let loaded = load(QUAD, Some("newmtl red\nKd 1 0 0\n")).unwrap();
        let mesh = loaded.mesh;
        assert_eq!(mesh.triangle_count(), 2);
        assert_eq!(mesh.vertex_count(), 4);
        assert_eq!(mesh.materials[0].color, [1.0, 0.0, 0.0]);
        for n in &mesh.normals {
            assert!((*n - Vec3::Z).length() < 1e-6, "{n}");
        }
        assert!(loaded.warnings.is_empty());
    }

    #[test]
    fn closed_surfaces_are_told_from_open_ones() {
        // A sheet is open; the anvil and a UV sphere (whose seam vertices differ by rounding)
        // are closed (the built-in models: `assets`' tests).
        assert!(!load(QUAD, None).unwrap().mesh.is_closed());
        let unit = Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        assert!(generate::ellipsoid(&unit, 260, [1.0; 3]).is_closed());
        assert!(generate::anvil(Vec3::ZERO, Vec3::ONE).is_closed());
        // A closed box with one triangle turned inside out is not consistently wound.
        let mut anvil = generate::anvil(Vec3::ZERO, Vec3::ONE);
        anvil.indices.swap(0, 1);
        assert!(!anvil.is_closed());
    }

    #[test]
    fn missing_mtl_warns_and_uses_default_colour() {
        let loaded = load(QUAD, None).unwrap();
        assert_eq!(loaded.mesh.materials.last().unwrap().color, DEFAULT_COLOR);
        assert!(
            loaded.warnings.iter().any(|w| w.contains("q.mtl")),
            "{:?}",
            loaded.warnings
        );
    }

    #[test]
    fn short_mtl_colour_line_is_an_error_not_a_panic() {
        let err = load(QUAD, Some("newmtl red\nKa 1 0\n"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("q.mtl:2") && err.contains("`Ka` needs 3 numbers"),
            "{err}"
        );
    }

    #[test]
    fn empty_file_is_an_error() {
        let err = load("", None).unwrap_err().to_string();
        assert!(err.contains("no triangles"), "{err}");
        let err = load("v 0 0 0\nv 1 0 0\nf 1 2\n", None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("no triangles"), "{err}");
    }

    #[test]
    fn vertex_order_optimisation_keeps_the_surface() {
        let bounds = Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        let mesh = generate::ellipsoid(&bounds, 2000, [1.0, 0.0, 0.0]);
        let mut optimized = mesh.clone();
        optimized.optimize_vertex_order();
        let triangles = |m: &Mesh| {
            let mut t: Vec<[[u32; 3]; 3]> = m
                .indices
                .chunks_exact(3)
                .map(|c| {
                    let mut corners =
                        [0, 1, 2].map(|k| m.positions[c[k] as usize].to_array().map(f32::to_bits));
                    // Same triangle, same winding: rotate so the smallest corner leads.
                    let lead = (0..3).min_by_key(|&k| corners[k]).unwrap_or(0);
                    corners.rotate_left(lead);
                    corners
                })
                .collect();
            t.sort();
            t
        };
        assert_eq!(triangles(&mesh), triangles(&optimized));
        assert_ne!(mesh.indices, optimized.indices);
    }

    #[test]
    fn file_normals_are_kept_and_normalised() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nf 1//1 2//1 3//1\n";
        let mesh = load(obj, None).unwrap().mesh;
        assert_eq!(mesh.normals, vec![Vec3::Z; 3]);
    }

    #[test]
    fn malformed_lines_name_the_line() {
        let err = load("v 0 0 0\nv 1 x 0\n", None).unwrap_err().to_string();
        assert!(err.contains("test.obj:2"), "{err}");
    }
}
