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

/// Loads `spec`: a built-in name such as `builtin:taxi`, or an OBJ path.
pub fn load_model(spec: &Path) -> Result<LoadedMesh> {
    if spec == Path::new(TAXI_NAME) {
        taxi()
    } else {
        mesh::load_obj(spec)
    }
}
