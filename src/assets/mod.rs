//! Built-in assets, embedded in the binary so that crusher runs from anywhere, and the one model
//! lookup every command and scene uses.
//!
//! Invariants: a model spec is resolved in one place ([`find_model`]) by one rule, so `render
//! --model`, `deform`, `analyze`, `generate --like`, a scene's `model` and `--model` on the scene
//! commands all find the same file for the same spec; nothing here reads from outside the
//! binary except the paths the user gave (and `CRUSHER_MODEL_PATH`).

use std::path::{Path, PathBuf};

use crate::mesh::obj_text::ObjScan;
use crate::{Error, Result, gltf_io, mesh};

mod fit;
mod loaded;

pub use fit::{Fit, Placement, axis_rotation, fit_into_place, point_bounds};
pub use loaded::LoadedModel;

/// The project's cartoon taxicab (see `tests/taxi_asset.rs`, which generates it).
pub const TAXI_OBJ: &str = include_str!("../../assets/taxi/taxi.obj");
/// The taxicab's materials.
pub const TAXI_MTL: &str = include_str!("../../assets/taxi/taxi.mtl");

/// The article's car, converted from the ToonTown demo (see `assets/models/README.md`).
pub const LANDER_CAR_OBJ: &str = include_str!("../../assets/models/lander-car.obj");
/// The car's three materials (the demo's `matColor` entries).
pub const LANDER_CAR_MTL: &str = include_str!("../../assets/models/lander-car.mtl");

/// The name built-in models are addressed by (`--model builtin:taxi`).
pub const TAXI_NAME: &str = "builtin:taxi";

/// Lander's car from the article's demo (`--model builtin:lander-car`).
pub const LANDER_CAR_NAME: &str = "builtin:lander-car";

/// The generated cartoon arm of the `arm` scene (`--model builtin:arm`).
pub const ARM_NAME: &str = "builtin:arm";

/// Cesium's walking man, a rigged, animated glTF sample (`--model builtin:cesium-man`; see
/// `assets/models/gltf/README.md` for its source and licence).
pub const CESIUM_MAN_NAME: &str = "builtin:cesium-man";

/// The file the built-in Cesium man is (a plain `CesiumMan.gltf` names it too).
pub const CESIUM_MAN_FILE: &str = "CesiumMan.gltf";

/// The Cesium man's glTF file, compiled in.
pub const CESIUM_MAN_GLTF: &[u8] = include_bytes!("../../assets/models/gltf/CesiumMan.gltf");

/// Every built-in model name.
pub const BUILTIN_MODELS: [&str; 4] = [TAXI_NAME, LANDER_CAR_NAME, ARM_NAME, CESIUM_MAN_NAME];

/// The environment variable of extra model folders (`:`-separated, like `PATH`).
pub const MODEL_PATH_VARIABLE: &str = "CRUSHER_MODEL_PATH";

/// The arm's upper-arm and forearm lengths (shoulder at the origin, along +x).
pub const ARM_LENGTHS: [f32; 2] = [3.0, 2.8];

/// Where a model spec leads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModelSource {
    /// One of [`BUILTIN_MODELS`].
    Builtin(&'static str),
    /// An OBJ file that exists.
    File(PathBuf),
}

/// Resolves a model spec: a built-in name (`builtin:taxi`), or a path. A relative path is taken
/// from `base` (a scene file's folder; `None` means the working directory), then from each
/// folder of `CRUSHER_MODEL_PATH` in order; a plain file name that none of them holds may
/// name a built-in by its file name (`lander-car.obj` is `builtin:lander-car`). The error lists
/// every place it tried. Files must be Wavefront OBJ (`.obj`) or glTF (`.gltf`, `.glb`).
pub fn find_model(spec: &Path, base: Option<&Path>) -> Result<ModelSource> {
    if let Some(name) = spec.to_str().filter(|s| s.starts_with("builtin:")) {
        return BUILTIN_MODELS
            .iter()
            .find(|b| **b == name)
            .map(|b| ModelSource::Builtin(b))
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown built-in model `{name}`: use {}",
                    BUILTIN_MODELS.join(", ")
                ))
            });
    }
    let mut tried: Vec<PathBuf> = Vec::new();
    if spec.is_absolute() {
        tried.push(spec.to_path_buf());
    } else {
        tried.push(base.map_or_else(|| spec.to_path_buf(), |dir| dir.join(spec)));
        if let Some(paths) = std::env::var_os(MODEL_PATH_VARIABLE) {
            tried.extend(
                std::env::split_paths(&paths)
                    .filter(|dir| !dir.as_os_str().is_empty())
                    .map(|dir| dir.join(spec)),
            );
        }
    }
    if let Some(directory) = tried.first().filter(|p| p.is_dir()) {
        return Err(Error::Invalid(format!(
            "model `{}` is a directory, not a model file",
            directory.display()
        )));
    }
    if let Some(found) = tried.iter().find(|p| p.is_file()) {
        check_obj_extension(found)?;
        return Ok(ModelSource::File(found.clone()));
    }
    let plain_name = spec.components().count() == 1;
    if let Some(builtin) = plain_name.then(|| builtin_named_by_file(spec)).flatten() {
        return Ok(ModelSource::Builtin(builtin));
    }
    let places: Vec<String> = tried.iter().map(|p| p.display().to_string()).collect();
    Err(Error::Invalid(format!(
        "model `{}` not found: tried {} and the built-in models ({}); set {MODEL_PATH_VARIABLE} \
         to the folder that holds it",
        spec.display(),
        places.join(", "),
        BUILTIN_MODELS.join(", ")
    )))
}

/// The built-in a plain file name stands for (`taxi.obj`, `lander-car.obj`, `arm.obj`).
fn builtin_named_by_file(spec: &Path) -> Option<&'static str> {
    if spec.as_os_str() == CESIUM_MAN_FILE {
        return Some(CESIUM_MAN_NAME);
    }
    let is_obj = spec
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
    let stem = spec.file_stem()?.to_str()?;
    BUILTIN_MODELS
        .iter()
        .find(|b| is_obj && b.strip_prefix("builtin:") == Some(stem))
        .copied()
}

/// Refuses a model file that is neither OBJ nor glTF, by its name, before it is parsed.
fn check_obj_extension(path: &Path) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
        || gltf_io::is_gltf_path(path)
    {
        Ok(())
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        Err(Error::Invalid(format!(
            "`{}` is a scene, not a model: use --scene {}",
            path.display(),
            path.display()
        )))
    } else {
        Err(Error::Invalid(format!(
            "model `{}` is neither Wavefront OBJ nor glTF: crusher reads .obj (with their .mtl), .gltf and .glb models",
            path.display()
        )))
    }
}

/// The glTF file `spec` names (see [`find_model`]), if it names one (`None`: an OBJ model).
fn gltf_source(spec: &Path) -> Result<Option<gltf_io::GltfFile>> {
    match find_model(spec, None)? {
        ModelSource::Builtin(CESIUM_MAN_NAME) => {
            gltf_io::GltfFile::from_bytes(Path::new(CESIUM_MAN_NAME), CESIUM_MAN_GLTF).map(Some)
        }
        ModelSource::File(path) if gltf_io::is_gltf_path(&path) => {
            gltf_io::GltfFile::read(&path).map(Some)
        }
        _ => Ok(None),
    }
}

/// The glTF file `spec` names and its model, read once (`deform` writes a changed copy of the
/// file), or `None` when `spec` names an OBJ model.
pub fn load_gltf_model(spec: &Path) -> Result<Option<(gltf_io::GltfFile, LoadedModel)>> {
    let Some(file) = gltf_source(spec)? else {
        return Ok(None);
    };
    let loaded = gltf_loaded(&file)?;
    check_extent(&loaded)?;
    Ok(Some((file, loaded)))
}

/// Loads a glTF model as a [`LoadedModel`]: its rest positions in glTF order stand in for an
/// OBJ's `v` lines, and the model itself rides along.
pub fn load_gltf(path: &Path) -> Result<LoadedModel> {
    gltf_loaded(&gltf_io::GltfFile::read(path)?)
}

fn gltf_loaded(file: &gltf_io::GltfFile) -> Result<LoadedModel> {
    // A backstop, as for tobj: the gltf crate's accessors unwrap indices its validation is
    // trusted to have checked.
    let (mesh, model, warnings) =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| gltf_io::model::load(file)))
            .map_err(|_| Error::Parse {
                path: file.path.clone(),
                line: 0,
                reason: "glTF: the reader panicked on this file".into(),
            })??;
    report_warnings(&file.path, &warnings);
    Ok(LoadedModel {
        mesh,
        scan: ObjScan {
            positions: model.points.iter().map(|p| p.to_array()).collect(),
            ..Default::default()
        },
        warnings,
        gltf: Some(Box::new(model)),
    })
}

/// Logs what loading the model at `path` found and handled: a warning for a user's file, info
/// for a built-in's (a known quirk of a file in the binary, which its user cannot fix).
fn report_warnings(path: &Path, warnings: &[String]) {
    let builtin = path.to_str().is_some_and(|p| p.starts_with("builtin:"));
    for warning in warnings {
        if builtin {
            log::info!("{warning}");
        } else {
            log::warn!("{warning}");
        }
    }
}

/// A built-in model's OBJ text, its MTL's name and the MTL text. The arm is generated, then
/// goes through OBJ text like every other model, so it has the same vertex order and file-order
/// view as a loaded one.
fn builtin_source(name: &str) -> (String, &'static str, String) {
    match name {
        LANDER_CAR_NAME => (
            LANDER_CAR_OBJ.to_string(),
            "lander-car.mtl",
            LANDER_CAR_MTL.to_string(),
        ),
        ARM_NAME => {
            let mesh = mesh::generate::arm(ARM_LENGTHS[0], ARM_LENGTHS[1]);
            let (obj, mtl) = mesh::obj_text::write_obj(&mesh, "arm.mtl");
            (obj, "arm.mtl", mtl)
        }
        _ => (TAXI_OBJ.to_string(), "taxi.mtl", TAXI_MTL.to_string()),
    }
}

/// A file an OBJ model refers to: a `mtllib` library, or a texture map a library names.
#[derive(Debug, Clone)]
pub struct Companion {
    /// The name the OBJ (or MTL) refers to it by, relative to the file that names it.
    pub name: String,
    /// Where it was read from (`None` for a built-in's, which live in the binary).
    pub source: Option<PathBuf>,
    /// Its contents.
    pub bytes: Vec<u8>,
}

/// The files OBJ `obj_text` (the model `spec` names, see [`find_model`]) refers to: its `mtllib`
/// libraries and the texture maps they name, from the model's folder (a built-in's from the
/// binary). What is not there is skipped: loading the model already said so. `deform` writes
/// them beside a deformed copy, so that the copy renders as the model does.
pub fn obj_companions(spec: &Path, obj_text: &str) -> Result<Vec<Companion>> {
    let mut companions = Vec::new();
    let libraries = obj_text.lines().filter_map(|line| {
        // As tobj reads it: the rest of the line is one name, which may hold spaces.
        let rest = line.trim_start().strip_prefix("mtllib")?;
        rest.starts_with([' ', '\t'])
            .then(|| rest.trim().to_string())
            .filter(|name| !name.is_empty())
    });
    match find_model(spec, None)? {
        ModelSource::Builtin(builtin) => {
            let (_, mtl_name, mtl) = builtin_source(builtin);
            for name in libraries.filter(|name| name == mtl_name) {
                companions.push(Companion {
                    name,
                    source: None,
                    bytes: mtl.clone().into_bytes(),
                });
            }
        }
        ModelSource::File(path) => {
            let folder = path.parent().unwrap_or(Path::new(""));
            for name in libraries {
                let library = folder.join(&name);
                let Ok(bytes) = std::fs::read(&library) else {
                    continue;
                };
                // Texture maps are named relative to the library's own folder.
                let library_folder = library.parent().unwrap_or(folder).to_path_buf();
                let maps = texture_maps(&String::from_utf8_lossy(&bytes));
                companions.push(Companion {
                    name: name.clone(),
                    source: Some(library),
                    bytes,
                });
                let library_dir = Path::new(&name).parent().unwrap_or(Path::new(""));
                for map in maps {
                    let source = library_folder.join(&map);
                    if let Ok(bytes) = std::fs::read(&source) {
                        companions.push(Companion {
                            name: library_dir.join(&map).to_string_lossy().into_owned(),
                            source: Some(source),
                            bytes,
                        });
                    }
                }
            }
        }
    }
    Ok(companions)
}

/// The texture files MTL `text` names (`map_Kd`, `bump`, ...: the last word of the line, after
/// any options), each once.
fn texture_maps(text: &str) -> Vec<String> {
    let mut maps: Vec<String> = Vec::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        let is_map = keyword.starts_with("map_")
            || matches!(keyword, "bump" | "disp" | "decal" | "refl" | "norm");
        if let Some(file) = words.last().filter(|_| is_map)
            && !maps.iter().any(|m| m == file)
        {
            maps.push(file.to_string());
        }
    }
    maps
}

/// Loads the model `spec` names (see [`find_model`]) with its OBJ text (`deform` rewrites that
/// text).
pub fn load_model_text(spec: &Path, base: Option<&Path>) -> Result<(String, LoadedModel)> {
    let loaded = match find_model(spec, base)? {
        ModelSource::Builtin(CESIUM_MAN_NAME) => (
            String::new(),
            gltf_loaded(&gltf_io::GltfFile::from_bytes(
                Path::new(CESIUM_MAN_NAME),
                CESIUM_MAN_GLTF,
            )?)?,
        ),
        ModelSource::Builtin(name) => {
            let (obj, mtl_name, mtl) = builtin_source(name);
            let mtl_path = PathBuf::from(format!("builtin:{mtl_name}"));
            let loaded = mesh::load_obj_text(Path::new(name), &obj, |file| {
                Ok((file == mtl_name).then(|| (mtl_path.clone(), mtl.clone())))
            })?;
            report_warnings(Path::new(name), &loaded.warnings);
            (obj, LoadedModel::from(loaded))
        }
        ModelSource::File(path) if gltf_io::is_gltf_path(&path) => {
            (String::new(), load_gltf(&path)?)
        }
        ModelSource::File(path) => {
            let text = mesh::read_text(&path)?;
            let loaded = LoadedModel::from(mesh::load_obj_from_text(&path, &text)?);
            report_warnings(&path, &loaded.warnings);
            (text, loaded)
        }
    };
    check_extent(&loaded.1)?;
    Ok(loaded)
}

/// Loads the model `spec` names (see [`find_model`]).
pub fn load_model_from(spec: &Path, base: Option<&Path>) -> Result<LoadedModel> {
    load_model_text(spec, base).map(|(_, loaded)| loaded)
}

/// Loads `spec` from the working directory, `CRUSHER_MODEL_PATH` or the built-ins.
pub fn load_model(spec: &Path) -> Result<LoadedModel> {
    load_model_from(spec, None)
}

/// Loads the built-in taxicab.
pub fn taxi() -> Result<LoadedModel> {
    load_model(Path::new(TAXI_NAME))
}

/// Generates the built-in arm.
pub fn arm() -> Result<LoadedModel> {
    load_model(Path::new(ARM_NAME))
}

/// Refuses a model whose vertices all sit at one point: nothing can frame, fit or deform it.
fn check_extent(loaded: &LoadedModel) -> Result<()> {
    let extent =
        point_bounds(&loaded.lattice_points()).map_or(0.0, |(lo, hi)| (hi - lo).max_element());
    if extent > 0.0 {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "model `{}` has no extent: all its vertices are at one point",
            loaded.mesh.name
        )))
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    #[test]
    fn the_builtin_models_are_closed_surfaces() {
        // The article's car is closed although five of its edges are shared by three triangles.
        for name in [TAXI_NAME, ARM_NAME, LANDER_CAR_NAME] {
            let mesh = load_model(Path::new(name)).unwrap().mesh;
            assert!(mesh.is_closed(), "{name}");
        }
    }

    #[test]
    fn axis_rotation_lays_the_longest_extent_along_the_longest_and_is_proper() {
        let cases = [
            (DVec3::new(1.0, 2.0, 3.0), DVec3::new(5.0, 4.0, 10.0)),
            (DVec3::new(3.0, 1.0, 2.0), DVec3::new(1.0, 2.0, 3.0)),
            (DVec3::new(2.0, 3.0, 1.0), DVec3::new(2.0, 3.0, 1.0)),
        ];
        assert!(
            (axis_rotation(DVec3::ONE, DVec3::new(3.0, 2.0, 1.0)).determinant() - 1.0).abs()
                < 1e-12
        );
        for (from, to) in cases {
            let rotation = axis_rotation(from, to);
            assert!((rotation.determinant() - 1.0).abs() < 1e-12, "{rotation}");
            let turned = (rotation * from).abs();
            let longest = |v: DVec3| (0..3).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
            assert_eq!(longest(turned), longest(to), "{from} -> {turned} for {to}");
            let sum = turned.x + turned.y + turned.z;
            assert!((sum - (from.x + from.y + from.z)).abs() < 1e-12);
        }
        // Already along the place's axes: not turned.
        let same = axis_rotation(DVec3::new(1.0, 2.0, 3.0), DVec3::new(2.0, 3.0, 4.0));
        assert_eq!(same, glam::DMat3::IDENTITY);
    }

    #[test]
    fn fit_rotate_turns_a_long_model_into_a_long_place_and_keeps_it_inside() {
        // A model long along x into a place long along z.
        let mut model = load_model(Path::new(TAXI_NAME)).unwrap();
        let taxi: Vec<DVec3> = model.lattice_points();
        let (lo, hi) = point_bounds(&taxi).unwrap();
        let extent = hi - lo;
        let place: Vec<DVec3> = vec![DVec3::ZERO, DVec3::new(1.0, 1.5, 4.0)];
        fit_into_place(&mut model, &place, Fit::Rotate).unwrap();
        let (new_lo, new_hi) = point_bounds(&model.lattice_points()).unwrap();
        let new_extent = new_hi - new_lo;
        let longest = |v: DVec3| (0..3).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        assert_eq!(longest(new_extent), 2, "{extent} became {new_extent}");
        for axis in 0..3 {
            assert!(
                new_extent[axis] <= [1.0, 1.5, 4.0][axis] + 1e-9,
                "{new_extent}"
            );
        }
        // The mesh turned with the file positions, normals with it (still unit).
        let mesh_bounds = model.mesh.bounds();
        assert!((f64::from(mesh_bounds.max.z - mesh_bounds.min.z) - new_extent.z).abs() < 1e-4);
        assert!(
            model
                .mesh
                .normals
                .iter()
                .all(|n| (n.length() - 1.0).abs() < 1e-4)
        );
    }

    #[test]
    fn builtins_resolve_by_name_and_by_file_name() {
        for name in BUILTIN_MODELS {
            assert_eq!(
                find_model(Path::new(name), None).unwrap(),
                ModelSource::Builtin(name)
            );
        }
        let dir = std::env::temp_dir().join(format!("crusher-assets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Nothing called lander-car.obj in `dir`: the built-in stands in.
        assert_eq!(
            find_model(Path::new("lander-car.obj"), Some(&dir)).unwrap(),
            ModelSource::Builtin(LANDER_CAR_NAME)
        );
        // A file of that name beside the scene wins over the built-in.
        std::fs::write(dir.join("lander-car.obj"), "v 0 0 0\n").unwrap();
        assert_eq!(
            find_model(Path::new("lander-car.obj"), Some(&dir)).unwrap(),
            ModelSource::File(dir.join("lander-car.obj"))
        );
        let error = find_model(Path::new("builtin:nope"), None)
            .unwrap_err()
            .to_string();
        assert!(error.contains("builtin:lander-car"), "{error}");
        let error = find_model(Path::new("nosuch.obj"), Some(&dir))
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(&dir.join("nosuch.obj").display().to_string())
                && error.contains(MODEL_PATH_VARIABLE),
            "{error}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_car_is_built_in() {
        let car = load_model(Path::new(LANDER_CAR_NAME)).unwrap();
        assert_eq!(car.scan.positions.len(), 508);
        assert_eq!(car.mesh.triangle_count(), 1003);
        assert!(car.warnings.is_empty(), "{:?}", car.warnings);
    }

    #[test]
    fn a_fitted_model_takes_the_place_of_another() {
        let car = load_model(Path::new(LANDER_CAR_NAME)).unwrap();
        let mut taxi = taxi().unwrap();
        let place = car.lattice_points();
        let placement = fit_into_place(&mut taxi, &place, Fit::Place).unwrap();
        let (lo, hi) = point_bounds(&taxi.lattice_points()).unwrap();
        let (place_lo, place_hi) = point_bounds(&place).unwrap();
        assert!(placement.scale > 0.0);
        assert!(((hi - lo).max_element() - (place_hi - place_lo).max_element()).abs() < 1e-9);
        assert!((lo.y - place_lo.y).abs() < 1e-9);
        assert!(((lo.x + hi.x) - (place_lo.x + place_hi.x)).abs() < 1e-9);
        assert!(((lo.z + hi.z) - (place_lo.z + place_hi.z)).abs() < 1e-9);
        let mesh_bounds = taxi.mesh.bounds();
        assert!((mesh_bounds.min.y as f64 - place_lo.y).abs() < 1e-4);
    }
}
