//! crusher squashes and stretches cartoon models with a free-form deformation (FFD) lattice
//! evaluated by hardware vertex blending on Vulkan, after Jeff Lander's "In This Corner... The
//! Crusher!" (Game Developer, 2000).
//!
//! The domain modules ([`ffd`], [`sim`], [`skeleton`], [`mesh`], [`shade`], [`scene`], [`view`],
//! [`overlay`], [`report`], [`assets`]) know nothing of Vulkan and are tested on the CPU; none
//! of them imports [`render`] or [`gpu`]. The [`gpu`] layer owns every Vulkan object; [`render`]
//! records the passes with them from a frame described in domain terms; [`player`] plays a
//! scene through a renderer and [`cli`] is the command line. [`interact`] is the viewer's
//! window-free domain (input, scripts, controls, HUD text); [`live`] plays a scene
//! interactively through a player, and [`window`] (feature `view`) is its winit shell.
//! Every fallible function returns [`Result`] with the crate's one [`Error`] type.

pub mod assets;
pub mod channel;
pub mod cli;
pub mod deformable;
pub mod error;
pub mod ffd;
pub mod gltf_io;
pub mod gpu;
pub mod interact;
pub mod live;
pub mod mesh;
pub mod output;
pub mod overlay;
pub mod player;
pub mod render;
pub mod report;
pub mod scene;
pub mod shade;
pub mod sim;
pub mod skeleton;
pub mod view;
#[cfg(feature = "view")]
pub mod window;

pub use error::{Error, Result};
