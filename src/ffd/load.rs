//! A lattice from a path: crusher's JSON, PyGeM's `.prm` parameters, or the name `lander` for
//! the demo's preset. The one place that knows both formats, so that `ffd::file` and
//! `ffd::prm` (which produces a `LatticeFile`) need not know each other.

use std::path::Path;

use glam::DVec3;

use super::file::{LatticeFile, Preset};
use super::lattice::Lattice;
use super::palette::Palette;
use crate::Result;

impl LatticeFile {
    /// Reads and parses `path` (or the name `lander` for the demo's preset at rest); a `.prm`
    /// file is read as PyGeM's parameters (see [`super::prm`]).
    pub fn load(path: &Path) -> Result<Self> {
        if path == Path::new("lander") && !path.exists() {
            return Ok(Self {
                preset: Some(Preset::Lander),
                ..Self::default()
            });
        }
        let text = crate::mesh::read_text(path)?;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("prm"))
        {
            // PyGeM's parameter file.
            return super::prm::parse(&path.display().to_string(), &text);
        }
        Self::parse(&path.display().to_string(), &text)
    }

    /// The lattice `path` names (a file or `lander`), or without one the default: 4×4×4, fitted
    /// to `points`, at rest (what an empty file gives).
    pub fn load_or_fitted(path: Option<&Path>, points: &[DVec3]) -> Result<(Lattice, Palette)> {
        match path {
            Some(path) => Self::load(path)?.resolve(&path.display().to_string(), points),
            None => Self::default().resolve("the default lattice", points),
        }
    }
}
