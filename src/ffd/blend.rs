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

use super::prune::PruneMode;
use crate::{Error, Result};

/// A blend mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlendMode {
    Top { k: usize, mode: PruneMode },
    Full64,
    Exact,
    Cpu,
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

    /// Parses a comma-separated list.
    pub fn parse_list(list: &str) -> Result<Vec<Self>> {
        let modes = list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(Self::parse)
            .collect::<Result<Vec<_>>>()?;
        if modes.is_empty() {
            return Err(Error::Invalid("the mode list is empty".into()));
        }
        Ok(modes)
    }

    /// Whether this mode stores pruned weights.
    pub fn is_pruned(self) -> bool {
        matches!(self, BlendMode::Top { .. })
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
        assert_eq!(BlendMode::parse_list("top4, full64").unwrap().len(), 2);
        assert!(BlendMode::parse_list(" , ").is_err());
    }
}
