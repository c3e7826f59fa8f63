//! Built-in assets, embedded in the binary so that crusher runs from anywhere.

use std::path::{Path, PathBuf};

use crate::Result;
use crate::mesh::{self, LoadedMesh};

/// The project's cartoon taxicab (see `tests/taxi_asset.rs`, which generates it).
pub const TAXI_OBJ: &str = include_str!("../assets/taxi/taxi.obj");
pub const TAXI_MTL: &str = include_str!("../assets/taxi/taxi.mtl");

/// The name built-in models are addressed by (`--model builtin:taxi`).
pub const TAXI_NAME: &str = "builtin:taxi";

/// The generated cartoon arm of the `arm` scene (`--model builtin:arm`).
pub const ARM_NAME: &str = "builtin:arm";

/// The arm's upper-arm and forearm lengths (shoulder at the origin, along +x).
pub const ARM_LENGTHS: [f32; 2] = [3.0, 2.8];

/// A built-in model's OBJ text, its MTL's name and the MTL text; `None` for other names. The
/// arm is generated, then goes through OBJ text like every other model, so it has the same
/// vertex order and file-order view as a loaded one.
fn builtin_source(spec: &Path) -> Option<(String, &'static str, String)> {
    if spec == Path::new(TAXI_NAME) {
        Some((TAXI_OBJ.to_string(), "taxi.mtl", TAXI_MTL.to_string()))
    } else if spec == Path::new(ARM_NAME) {
        let mesh = mesh::generate::arm(ARM_LENGTHS[0], ARM_LENGTHS[1]);
        let (obj, mtl) = mesh::obj_text::write_obj(&mesh, "arm.mtl");
        Some((obj, "arm.mtl", mtl))
    } else {
        None
    }
}

/// Loads a built-in model and returns its OBJ text with it (`deform` rewrites that text);
/// `None` when `spec` is not a built-in name.
pub fn load_builtin(spec: &Path) -> Option<Result<(String, LoadedMesh)>> {
    let (obj, mtl_name, mtl) = builtin_source(spec)?;
    let mtl_path = PathBuf::from(format!("builtin:{mtl_name}"));
    let loaded = mesh::load_obj_text(spec, &obj, |name| {
        Ok((name == mtl_name).then(|| (mtl_path.clone(), mtl.clone())))
    });
    Some(loaded.map(|loaded| (obj, loaded)))
}

/// Loads the built-in taxicab.
pub fn taxi() -> Result<LoadedMesh> {
    load_model(Path::new(TAXI_NAME))
}

/// Generates the built-in arm.
pub fn arm() -> Result<LoadedMesh> {
    load_model(Path::new(ARM_NAME))
}

/// Loads `spec`: a built-in name such as `builtin:taxi`, or an OBJ path.
pub fn load_model(spec: &Path) -> Result<LoadedMesh> {
    if let Some(loaded) = load_builtin(spec) {
        loaded.map(|(_, loaded)| loaded)
    } else if spec.to_str().is_some_and(|s| s.starts_with("builtin:")) {
        Err(crate::Error::Invalid(format!(
            "unknown built-in model `{}`: use {TAXI_NAME} or {ARM_NAME}",
            spec.display()
        )))
    } else {
        mesh::load_obj(spec)
    }
}
