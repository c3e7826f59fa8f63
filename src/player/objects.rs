//! The scene's objects as the player has them: their names, lattices, surfaces and CVs. CVs
//! are numbered across every object (object 0's first, then object 1's, in the scene's
//! order), so the viewer's picking, grabs and highlights hold one number for a CV of any
//! object, and [`Player::cv_object`] says whose it is.

use glam::{DVec3, Vec3};

use super::Player;
use crate::Result;
use crate::ffd::DeformSettings;
use crate::ffd::file::LatticeFile;
use crate::mesh::{Mesh, SurfaceVertex};
use crate::report::influence;
use crate::report::interpenetration::{self, Interpenetration, Surface};
use crate::sim::Bodies;
use crate::view::ViewMode;

/// A CV of one object: which object (in the scene's order) and which of its CVs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObjectCv {
    /// The object.
    pub object: usize,
    /// The CV in that object's lattice.
    pub cv: usize,
}

impl Player {
    /// The current frame's deformed surfaces computed on the CPU with the semantics of
    /// `settings` (for checks against the GPU): every object's, in the scene's order, one
    /// after another, as the GPU's capture returns them.
    pub fn cpu_surface(&self, settings: &DeformSettings) -> Result<Vec<SurfaceVertex>> {
        let mut surface = self
            .source(0)
            .surface(&self.palette, &self.skinning, settings)?;
        for (object, other) in self.others.iter().enumerate() {
            surface.extend(
                self.source(object + 1)
                    .surface(&other.palette, &[], settings)?,
            );
        }
        Ok(surface)
    }

    /// The current frame deformed exactly (all weights, f64, Jacobian normals) on the CPU: the
    /// lattice's deformation, on its bone and then skinned for a skinned mesh.
    pub fn exact_surface(&self) -> Result<Vec<SurfaceVertex>> {
        let jacobian = crate::ffd::NormalMode::Jacobian;
        let mut surface =
            self.source(0)
                .reference_surface(&self.palette, &self.skinning, jacobian)?;
        for (object, other) in self.others.iter().enumerate() {
            surface.extend(self.source(object + 1).reference_surface(
                &other.palette,
                &[],
                jacobian,
            )?);
        }
        Ok(surface)
    }

    /// How many objects the scene has.
    #[must_use]
    pub fn object_count(&self) -> usize {
        self.scene.object_count()
    }

    /// Object `object`'s name.
    #[must_use]
    pub fn object_name(&self, object: usize) -> &str {
        match object {
            0 => &self.scene.first_object,
            i => self.scene.others.get(i - 1).map_or("", |o| o.name.as_str()),
        }
    }

    /// Every object's simulation in one world, to change what acts on them (the viewer's
    /// grabs and toggles).
    pub fn world_mut(&mut self) -> Option<&mut Bodies> {
        self.simulation.as_mut()
    }

    /// Each object's CV count, in the scene's order.
    fn cv_counts(&self) -> impl Iterator<Item = usize> + '_ {
        std::iter::once(self.scene.lattice.cv_count())
            .chain(self.scene.others.iter().map(|o| o.lattice.cv_count()))
    }

    /// Whose CV the CV numbered `cv` across every object is, if there is one.
    #[must_use]
    pub fn cv_object(&self, cv: usize) -> Option<ObjectCv> {
        let mut first = 0;
        for (object, count) in self.cv_counts().enumerate() {
            if cv < first + count {
                return Some(ObjectCv {
                    object,
                    cv: cv - first,
                });
            }
            first += count;
        }
        None
    }

    /// Every object's CVs where the simulation has them (the first object's in its lattice's
    /// space, which a bone may carry), numbered across every object.
    #[must_use]
    pub fn every_cv_position(&self) -> Vec<DVec3> {
        let mut positions = self.palette.positions(&self.scene.lattice);
        for (other, object) in self.others.iter().zip(&self.scene.others) {
            positions.extend(other.palette.positions(&object.lattice));
        }
        positions
    }

    /// Every object's CVs where the frame draws them, numbered across every object.
    #[must_use]
    pub fn every_cv_world_position(&self) -> Vec<Vec3> {
        let mut positions = self.cv_world_positions();
        for (other, object) in self.others.iter().zip(&self.scene.others) {
            positions.extend(
                other
                    .palette
                    .positions(&object.lattice)
                    .iter()
                    .map(|p| p.as_vec3()),
            );
        }
        positions
    }

    /// Colours every object by each vertex's weight for `cv` (numbered across every object):
    /// its own object's vertices as a heatmap, the others' as weight 0; the first object's most
    /// influential CV when `None`. The influence debug view; returns the CV shown.
    pub fn show_influence(&mut self, cv: Option<usize>) -> Result<ObjectCv> {
        let total: usize = self.cv_counts().sum();
        if let Some(cv) = cv.filter(|&cv| cv >= total) {
            let whose = match self.object_count() {
                1 => "the lattice has".to_string(),
                n => format!("the scene's {n} lattices have, numbered one after another,"),
            };
            return Err(crate::Error::Invalid(format!(
                "--cv {cv}: {whose} CVs 0 to {}",
                total - 1
            )));
        }
        let shown = match cv.and_then(|cv| self.cv_object(cv)) {
            Some(owner) => owner,
            None => ObjectCv {
                object: 0,
                cv: influence::most_influential_cv(
                    &self.scene.lattice,
                    &self.source(0).rest_points(),
                ),
            },
        };
        let sources = std::iter::once(&self.scene.lattice)
            .chain(self.scene.others.iter().map(|o| &o.lattice))
            .enumerate()
            .map(|(object, lattice)| (lattice, self.source(object)));
        let mut colors = Vec::new();
        for (object, (lattice, source)) in sources.enumerate() {
            if object == shown.object {
                colors.extend(influence::influence_colors(
                    lattice,
                    &source.rest_points(),
                    shown.cv,
                ));
            } else {
                colors.extend(std::iter::repeat_n(
                    influence::no_influence_color(),
                    source.vertex_count(),
                ));
            }
        }
        self.set_colors(Some(&colors))?;
        self.style.view_mode = ViewMode::Color;
        Ok(shown)
    }

    /// `cv` as messages name it: `CV 12 (0, 3, 0)`, with its object's name first in a scene of
    /// several (`car-1 CV 12 (0, 3, 0)`).
    #[must_use]
    pub fn describe_cv(&self, cv: ObjectCv) -> String {
        let lattice = match cv.object {
            0 => &self.scene.lattice,
            i => &self.scene.others[i - 1].lattice,
        };
        let ijk = lattice.ijk(cv.cv);
        match self.object_count() {
            1 => format!("CV {} {ijk:?}", cv.cv),
            _ => format!("{} CV {} {ijk:?}", self.object_name(cv.object), cv.cv),
        }
    }

    /// Each object's name and current lattice in the lattice-file format `deform` reads, in
    /// the scene's order.
    #[must_use]
    pub fn object_lattices_json(&self) -> Vec<(String, String)> {
        let mut out = vec![(self.scene.first_object.clone(), self.lattice_json())];
        for (other, object) in self.others.iter().zip(&self.scene.others) {
            out.push((
                object.name.clone(),
                LatticeFile::describe(&object.lattice, &other.palette).to_json(),
            ));
        }
        out
    }

    /// Each object's name, mesh and part of `surface` (every object's vertices one after
    /// another, as [`Player::cpu_surface`] and a capture list them), in the scene's order.
    pub fn split_by_object<'a>(
        &'a self,
        surface: &'a [SurfaceVertex],
    ) -> Result<Vec<(&'a str, &'a Mesh, &'a [SurfaceVertex])>> {
        let meshes = std::iter::once((self.scene.first_object.as_str(), &self.scene.mesh))
            .chain(self.scene.others.iter().map(|o| (o.name.as_str(), &o.mesh)));
        let mut at = 0;
        let mut out = Vec::new();
        for (name, mesh) in meshes {
            let count = mesh.vertex_count();
            let part = surface.get(at..at + count).ok_or_else(|| {
                crate::Error::Invalid("the surface is shorter than the scene's meshes".into())
            })?;
            out.push((name, mesh, part));
            at += count;
        }
        Ok(out)
    }

    /// How far the objects pass through each other now: each object's vertices inside
    /// another's surface, deformed exactly (see [`crate::report::interpenetration`]).
    pub fn interpenetration(&self) -> Result<Vec<Interpenetration>> {
        let surface = self.exact_surface()?;
        let surfaces: Vec<Surface> = self
            .split_by_object(&surface)?
            .into_iter()
            .map(|(name, mesh, part)| Surface {
                name,
                positions: part
                    .iter()
                    .map(|v| Vec3::from(v.position).as_dvec3())
                    .collect(),
                indices: &mesh.indices,
            })
            .collect();
        Ok(interpenetration::measure(&surfaces))
    }
}
