//! How deformed normals are obtained: the choice, its names and what each means (the
//! mathematics lives with the deformers, `ffd::deform`).

use crate::{Error, Result};

/// How deformed normals are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NormalMode {
    /// Undeformed normals, as in the article.
    #[default]
    Rest,
    /// The blended linear part's cofactor, as skinning does.
    Blended,
    /// Face normals averaged after deformation (the article's suggested fix).
    Recompute,
    /// Exact, from the deformation's Jacobian.
    Jacobian,
}

impl NormalMode {
    /// Every mode, in the order `--help` lists them.
    pub const ALL: [NormalMode; 4] = [
        NormalMode::Rest,
        NormalMode::Blended,
        NormalMode::Recompute,
        NormalMode::Jacobian,
    ];

    /// The name used on the command line, in scene files and in reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            NormalMode::Rest => "rest",
            NormalMode::Blended => "blended",
            NormalMode::Recompute => "recompute",
            NormalMode::Jacobian => "jacobian",
        }
    }

    /// Parses `rest`, `blended`, `recompute` or `jacobian`.
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown normal mode `{name}`: use rest, blended, recompute or jacobian"
                ))
            })
    }
}
