//! The resolved parts of a scene that more than one section needs: the camera's placement, the
//! drawn floor, the skeleton with how its lattice rides it, and the scene's time limit. Below
//! `scene::sections` and `scene::world`, which make them, and `Scene`, which holds them.

use glam::{DVec3, Vec3};

use crate::mesh::Mesh;
use crate::skeleton::layer::LayeredRig;
use crate::skeleton::{Skeleton, SkinWeights};
use crate::{Error, Result};

/// The longest a scene may run, in simulated seconds: scenes last seconds, and a frame number
/// past this (a typo, or `--frame 100000000`) would otherwise simulate for hours.
pub const MAX_SCENE_SECONDS: f64 = 3600.0;

/// How the scene's camera is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraSpec {
    /// Lander's camera exactly.
    Demo,
    /// The demo's view direction, fitted to the model.
    Fit,
    /// A three-quarter view from above, fitted to the model.
    ThreeQuarter,
    /// The demo's camera where it frames the model, else three-quarter.
    Auto,
    /// A look-at camera.
    LookAt {
        /// Where the eye is.
        eye: Vec3,
        /// What it looks at.
        target: Vec3,
        /// Which way is up.
        up: Vec3,
        /// Vertical field of view in degrees.
        fov: f32,
    },
}

/// A drawn floor quad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    /// Its height.
    pub y: f32,
    /// Half its width (a square).
    pub half: f32,
    /// Its colour in 0..1.
    pub color: [f32; 3],
}

/// A scene's skeleton and how its lattice rides it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonSpec {
    /// The bones and their keys.
    pub skeleton: Skeleton,
    /// The bone the lattice rides.
    pub lattice_bone: usize,
    /// The skin's blend distance across joints (model units).
    pub blend: f64,
    /// Inner joints for the `joints` blend mode.
    pub joints: usize,
    /// Draw the bones.
    pub draw: bool,
    /// The model's own skin weights (a glTF skin), in the scene mesh's vertex order; `None`:
    /// fitted to the bone segments (a scene file's skeleton).
    pub skin: Option<SkinWeights>,
}

impl SkeletonSpec {
    /// The skin of `points` (the model's vertices in the scene mesh's order): the model's own,
    /// or fitted to the bones.
    pub fn skin_of(&self, points: &[DVec3]) -> Result<SkinWeights> {
        match &self.skin {
            Some(skin) if skin.vertices.len() == points.len() => Ok(skin.clone()),
            Some(skin) => Err(Error::Invalid(format!(
                "a skin of {} vertices for a mesh of {}",
                skin.vertices.len(),
                points.len()
            ))),
            None => SkinWeights::from_segments(&self.skeleton, points, self.blend),
        }
    }

    /// The rig of `mesh` (skin weights in its vertex order).
    pub fn rig_for(&self, mesh: &Mesh) -> Result<LayeredRig> {
        let points: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let skin = self.skin_of(&points)?;
        LayeredRig::new(self.skeleton.clone(), skin, self.lattice_bone, self.joints)
    }
}

/// That `frame` (`shown` as the user wrote it, with `option`) lies within
/// [`MAX_SCENE_SECONDS`] at `fps`; see [`super::Scene::check_frame`].
pub(crate) fn check_frame_time(option: &str, shown: usize, frame: usize, fps: f64) -> Result<()> {
    let seconds = frame as f64 / fps;
    if seconds > MAX_SCENE_SECONDS {
        return Err(Error::Invalid(format!(
            "{option} {shown}: at {fps} fps that runs {seconds:.0} s into the scene; crusher \
             simulates at most {MAX_SCENE_SECONDS} s"
        )));
    }
    Ok(())
}
