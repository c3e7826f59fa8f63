//! Blend modes: how a vertex's CV influences are stored and combined. One set of names for the
//! CLI, scene files and reports.
//!
//! - `topK` / `topK-cont`: the K largest weights, renormalised or continuous (see [`super::prune`]);
//!   `top4` is the DX7/DX8 fixed-function equivalent. The GPU path supports K = 4 and 8; the CPU
//!   deformer any K from 1 to 64.
//! - `full64`: every weight stored per vertex (all CVs, whatever the lattice size).
//! - `exact`: only (u, v, w) stored; the Bernstein basis and its gradient are evaluated per vertex.
//! - `cpu`: the article's own path: the CPU deforms every frame and the GPU draws the result.
//! - `joints`: for a lattice riding a bone of a skeleton, the article's second abstraction: the
//!   lattice deforms a chain of joints inside the bone, and the GPU blends at most four joint
//!   and bone matrices per vertex (see [`crate::skeleton::layer`]).

use std::fmt;

use super::normal_mode::NormalMode;
use super::prune::PruneMode;
use crate::{Error, Result};

/// Where a mode's weights come from when a vertex is blended: the one answer every other
/// module matches on instead of the modes themselves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Weights {
    /// The K largest weights per vertex, packed (top-K; `joints`, whose K is 4).
    Pruned {
        /// Weights kept per vertex.
        k: usize,
        /// How the kept weights are made to sum.
        mode: PruneMode,
    },
    /// Every weight per vertex (`full64`).
    All,
    /// None stored: the basis is evaluated per vertex from (u, v, w) (`exact`).
    Evaluated,
    /// None on the GPU: the host deforms every frame and the GPU draws the result (`cpu`).
    Host,
}

/// A blend mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlendMode {
    /// The K largest weights, renormalised or continuous.
    Top {
        /// Weights kept per vertex.
        k: usize,
        /// How the kept weights are made to sum.
        mode: PruneMode,
    },
    /// Every weight per vertex.
    Full64,
    /// Only (u, v, w) per vertex: the basis is evaluated per vertex.
    Exact,
    /// The article's path: the CPU deforms, the GPU draws.
    Cpu,
    /// A skinned mesh's joints carry the lattice (see [`crate::skeleton::layer`]).
    Joints,
}

impl BlendMode {
    /// `top4`.
    pub const TOP4: BlendMode = BlendMode::Top {
        k: 4,
        mode: PruneMode::Renormalized,
    };

    /// Parses `top4`, `top8-cont`, `full64`, `exact` or `cpu`.
    pub fn parse(name: &str) -> Result<Self> {
        let unknown = || {
            Error::Invalid(format!(
                "unknown blend mode `{name}`: use topK or topK-cont (K = 1..64), full64, exact, cpu or joints"
            ))
        };
        match name {
            "full64" => return Ok(BlendMode::Full64),
            "exact" => return Ok(BlendMode::Exact),
            "cpu" => return Ok(BlendMode::Cpu),
            "joints" => return Ok(BlendMode::Joints),
            _ => {}
        }
        let rest = name.strip_prefix("top").ok_or_else(unknown)?;
        let (digits, mode) = match rest.strip_suffix("-cont") {
            Some(digits) => (digits, PruneMode::Continuous),
            None => (rest, PruneMode::Renormalized),
        };
        let k: usize = digits.parse().map_err(|_| unknown())?;
        if !(1..=64).contains(&k) {
            return Err(Error::Invalid(format!(
                "blend mode `{name}`: K must be 1 to 64"
            )));
        }
        Ok(BlendMode::Top { k, mode })
    }

    /// Whether this mode stores pruned weights.
    #[must_use]
    pub fn is_pruned(self) -> bool {
        matches!(self, BlendMode::Top { .. })
    }

    /// Where its weights come from (see [`Weights`]). `joints` keeps the four largest joint
    /// and bone weights, as the fixed-function palette did.
    #[must_use]
    pub fn weights(self) -> Weights {
        match self {
            BlendMode::Top { k, mode } => Weights::Pruned { k, mode },
            BlendMode::Joints => Weights::Pruned {
                k: 4,
                mode: PruneMode::Renormalized,
            },
            BlendMode::Full64 => Weights::All,
            BlendMode::Exact => Weights::Evaluated,
            BlendMode::Cpu => Weights::Host,
        }
    }

    /// The weights kept per vertex and how they sum, for the modes that prune.
    #[must_use]
    pub fn pruning(self) -> Option<(usize, PruneMode)> {
        match self.weights() {
            Weights::Pruned { k, mode } => Some((k, mode)),
            _ => None,
        }
    }

    /// Deformed on the host every frame (`cpu`, the article's path) rather than on the GPU.
    #[must_use]
    pub fn deforms_on_host(self) -> bool {
        self.weights() == Weights::Host
    }

    /// Has the weights' gradients, which Jacobian normals need (`exact` and `cpu`).
    #[must_use]
    pub fn has_weight_gradients(self) -> bool {
        matches!(self.weights(), Weights::Evaluated | Weights::Host)
    }

    /// The lattice deforms a skeleton's joints rather than the vertices (`joints`): only for a
    /// mesh with a skeleton.
    #[must_use]
    pub fn deforms_joints(self) -> bool {
        self == BlendMode::Joints
    }

    /// The modes the viewer's `B` key steps through, in order (`joints` where the scene has a
    /// skeleton).
    #[must_use]
    pub fn viewer_cycle(with_joints: bool) -> Vec<BlendMode> {
        let mut modes = vec![
            BlendMode::TOP4,
            BlendMode::Top {
                k: 8,
                mode: PruneMode::Renormalized,
            },
            BlendMode::Top {
                k: 4,
                mode: PruneMode::Continuous,
            },
            BlendMode::Full64,
            BlendMode::Exact,
            BlendMode::Cpu,
        ];
        if with_joints {
            modes.push(BlendMode::Joints);
        }
        modes
    }
}

impl fmt::Display for BlendMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BlendMode::Top {
                k,
                mode: PruneMode::Renormalized,
            } => write!(f, "top{k}"),
            BlendMode::Top {
                k,
                mode: PruneMode::Continuous,
            } => write!(f, "top{k}-cont"),
            BlendMode::Full64 => f.write_str("full64"),
            BlendMode::Exact => f.write_str("exact"),
            BlendMode::Cpu => f.write_str("cpu"),
            BlendMode::Joints => f.write_str("joints"),
        }
    }
}

impl std::str::FromStr for BlendMode {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Self::parse(s)
    }
}

/// How the deformable mesh of a frame is deformed and drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeformSettings {
    /// How weights are stored and combined.
    pub blend: BlendMode,
    /// How normals follow the deformation.
    pub normals: NormalMode,
    /// Deform once in a compute pre-pass and draw the result in both passes.
    pub prepass: bool,
    /// Where `full64` keeps its weights.
    pub full_path: FullPath,
    /// Read back the deformed surface the GPU actually drew.
    pub capture: bool,
}

impl Default for DeformSettings {
    fn default() -> Self {
        Self {
            blend: BlendMode::TOP4,
            normals: NormalMode::Rest,
            prepass: false,
            full_path: FullPath::Auto,
            capture: false,
        }
    }
}

impl DeformSettings {
    /// Refuses combinations that mean nothing (before any GPU work). Run once where settings
    /// enter (a scene file, the command line); everything after trusts them.
    pub fn check(&self) -> Result<()> {
        if self.normals == NormalMode::Jacobian && !self.blend.has_weight_gradients() {
            return Err(Error::Invalid(format!(
                "jacobian normals need the weight gradients: use --blend exact or cpu, not {}",
                self.blend
            )));
        }
        if let BlendMode::Top { k, .. } = self.blend {
            check_gpu_top_k(k)?;
        }
        Ok(())
    }

    /// Whether the vertex shader draws an already-deformed buffer.
    #[must_use]
    pub fn draws_deformed_buffer(&self) -> bool {
        self.blend.deforms_on_host() || self.prepass || self.normals == NormalMode::Recompute
    }
}

/// The K the GPU's top-K blends take: one or two sets of four attributes.
pub const GPU_TOP_K: [usize; 2] = [4, 8];

/// Refuses a top-K the GPU cannot blend (see [`GPU_TOP_K`]).
pub fn check_gpu_top_k(k: usize) -> Result<()> {
    if GPU_TOP_K.contains(&k) {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "the GPU blends top4 or top8 (two attribute sets), not top{k}; `crusher deform --backend cpu` takes any K"
        )))
    }
}

/// Where all-weights modes keep their 64 weights on the GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FullPath {
    /// 16 vec4 vertex attributes when the device has enough, else a storage buffer.
    #[default]
    Auto,
    /// 16 vec4 vertex attributes (lattices of up to 64 CVs).
    Attributes,
    /// A storage buffer (any lattice).
    Storage,
}

impl FullPath {
    /// Every path, in the order `--help` lists them.
    pub const ALL: [FullPath; 3] = [FullPath::Auto, FullPath::Attributes, FullPath::Storage];

    /// The name the CLI uses.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            FullPath::Auto => "auto",
            FullPath::Attributes => "attributes",
            FullPath::Storage => "storage",
        }
    }
}

impl fmt::Display for FullPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FullPath {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown full64 path `{s}`: use auto, attributes or storage"
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for name in [
            "top1",
            "top4",
            "top8-cont",
            "top64",
            "full64",
            "exact",
            "cpu",
            "joints",
        ] {
            assert_eq!(BlendMode::parse(name).unwrap().to_string(), name);
        }
        for bad in [
            "top0",
            "top65",
            "top",
            "topx",
            "full",
            "Top4",
            "top4-continuous",
        ] {
            assert!(BlendMode::parse(bad).is_err(), "{bad}");
        }
    }
}
