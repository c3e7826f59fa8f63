//! Built-in assets, embedded in the binary so that crusher runs from anywhere.

use std::path::{Path, PathBuf};

use crate::Result;
use crate::mesh::{self, LoadedMesh};

/// The project's cartoon taxicab (see `tests/taxi_asset.rs`, which generates it).
pub const TAXI_OBJ: &str = include_str!("../assets/taxi/taxi.obj");
pub const TAXI_MTL: &str = include_str!("../assets/taxi/taxi.mtl");

/// The name built-in models are addressed by (`--model builtin:taxi`).
pub const TAXI_NAME: &str = "builtin:taxi";

/// Loads the built-in taxicab.
pub fn taxi() -> Result<LoadedMesh> {
    mesh::load_obj_text(Path::new(TAXI_NAME), TAXI_OBJ, |name| {
        Ok((name == "taxi.mtl").then(|| (PathBuf::from("builtin:taxi.mtl"), TAXI_MTL.to_string())))
    })
}

/// The generated cartoon arm of the `arm` scene (`--model builtin:arm`).
pub const ARM_NAME: &str = "builtin:arm";

/// The arm's upper-arm and forearm lengths (shoulder at the origin, along +x).
pub const ARM_LENGTHS: [f32; 2] = [3.0, 2.8];

/// Generates the built-in arm, through OBJ text like every other model, so it has the same
/// vertex order and file-order view as a loaded one.
pub fn arm() -> Result<LoadedMesh> {
    let mesh = mesh::generate::arm(ARM_LENGTHS[0], ARM_LENGTHS[1]);
    let (obj, mtl) = mesh::obj_text::write_obj(&mesh, "arm.mtl");
    mesh::load_obj_text(Path::new(ARM_NAME), &obj, |name| {
        Ok((name == "arm.mtl").then(|| (PathBuf::from("builtin:arm.mtl"), mtl.clone())))
    })
}

/// The OBJ text of a built-in model, for commands that rewrite the file itself (`deform`);
/// `None` when `spec` is not a built-in name.
pub fn builtin_obj_text(spec: &Path) -> Option<String> {
    if spec == Path::new(TAXI_NAME) {
        Some(TAXI_OBJ.to_string())
    } else if spec == Path::new(ARM_NAME) {
        let mesh = mesh::generate::arm(ARM_LENGTHS[0], ARM_LENGTHS[1]);
        Some(mesh::obj_text::write_obj(&mesh, "arm.mtl").0)
    } else {
        None
    }
}

/// Loads `spec`: a built-in name such as `builtin:taxi`, or an OBJ path.
pub fn load_model(spec: &Path) -> Result<LoadedMesh> {
    if spec == Path::new(TAXI_NAME) {
        taxi()
    } else if spec == Path::new(ARM_NAME) {
        arm()
    } else if spec.to_str().is_some_and(|s| s.starts_with("builtin:")) {
        Err(crate::Error::Invalid(format!(
            "unknown built-in model `{}`: use {TAXI_NAME} or {ARM_NAME}",
            spec.display()
        )))
    } else {
        mesh::load_obj(spec)
    }
}
