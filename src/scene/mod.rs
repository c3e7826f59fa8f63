//! What is looked at and how: cameras and lights (scene files come with the simulation).

pub mod camera;

pub use camera::{Camera, Light};
