//! Free-form deformation: the article's mathematics, exactly, with no Vulkan in sight.
//!
//! - [`lattice`]: the lattice of any l×m×n (2..=16 per Bézier axis, 1..=64 per local one), its
//!   box, CV order and basis per axis (the article's Bézier, or Blender's B-spline,
//!   Catmull-Rom, cardinal and linear);
//! - [`basis`]: Bernstein polynomials and Blender's local bases, with their derivatives;
//! - [`weights`]: per-vertex weights Bᵢ(u)Bⱼ(v)Bₖ(w) and their gradients;
//! - [`palette`]: one affine transform per CV, M = T(p)·R·S·T(−p₀);
//! - [`prune`]: top-K selection (renormalised and continuous) and compact packing;
//! - [`blend`]: the blend modes and every fact about them, and the deformation settings;
//!   [`normal_mode`]: how deformed normals are obtained;
//! - [`deform`]: the f64 reference and the pruned CPU deformers, normals;
//! - [`fast`]: the fast f32 multi-threaded deformer, on `kernel` (Bézier) and `support` (every
//!   other lattice: each vertex's window of CVs); [`precise`]: the same windowed kernel in f64,
//!   for points that need double precision;
//! - [`mod@file`]: the lattice JSON format; [`prm`]: PyGeM's parameter files read into it;
//!   `load`: `LatticeFile::load`, which reads either from a path.

pub mod basis;
pub mod blend;
pub mod deform;
pub mod fast;
pub mod file;
pub(crate) mod kernel;
pub mod lattice;
mod load;
pub mod normal_mode;
pub mod palette;
pub mod precise;
pub mod prm;
pub mod prune;
pub(crate) mod support;
pub mod weights;

pub use blend::{BlendMode, DeformSettings, FullPath};
pub use deform::{FastDeformer, FastPalette, deform_pruned, deform_reference};
pub use lattice::{BoxFit, Lattice, LatticeBox, OutsidePolicy};
pub use normal_mode::NormalMode;
pub use palette::{CvTransform, Palette};
pub use precise::PreciseDeformer;
pub use prune::{PruneMode, PrunedWeights};
