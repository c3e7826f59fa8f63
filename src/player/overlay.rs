//! What a played frame draws over the surfaces: the scene's furniture, every object's lattice
//! (springs or grid edges, and CVs), the grabbed CVs with lines to their targets, and the
//! skeleton's bones.

use super::{ObjectCv, Player};
use crate::overlay::Overlay;

/// The colour the skeleton's bones are drawn in.
const BONE_COLOR: [f32; 3] = [0.1, 0.75, 0.2];

impl Player {
    /// The scene furniture plus, when the scene draws it, the current lattice: its springs
    /// (or its grid edges without a simulation) and CVs.
    pub(super) fn frame_overlay(&self) -> Overlay {
        let mut overlay = self.furniture.clone();
        // A lattice on a bone is drawn where the bone carries it.
        let positions = if self.scene.draw_lattice || !self.highlights.is_empty() {
            self.every_cv_world_position()
        } else {
            Vec::new()
        };
        if self.scene.draw_lattice {
            let bodies = self.simulation.as_ref().map(|w| w.bodies.as_slice());
            let edges_of = |index: usize, lattice: &crate::ffd::Lattice| -> Vec<(usize, usize)> {
                match bodies.and_then(|b| b.get(index)) {
                    // Doubled springs (the demo's 36) are drawn once.
                    Some(sim) => {
                        let mut pairs: Vec<(usize, usize)> = sim
                            .springs()
                            .iter()
                            .map(|s| (s.a.min(s.b), s.a.max(s.b)))
                            .collect();
                        pairs.sort_unstable();
                        pairs.dedup();
                        pairs
                    }
                    None => lattice.edges(),
                }
            };
            // Each object's CVs start at its first number across every object; its overlay
            // points start where it was drawn.
            let lattices: Vec<&crate::ffd::Lattice> = std::iter::once(&self.scene.lattice)
                .chain(self.scene.others.iter().map(|o| &o.lattice))
                .collect();
            let starts: Vec<usize> = lattices
                .iter()
                .scan(0, |next, lattice| {
                    let start = *next;
                    *next += lattice.cv_count();
                    Some(start)
                })
                .collect();
            let mut first_point = Vec::with_capacity(lattices.len());
            for (index, (lattice, start)) in lattices.iter().zip(&starts).enumerate() {
                first_point.push(overlay.points.len());
                let at = &positions[*start..start + lattice.cv_count()];
                overlay.lattice(at, &edges_of(index, lattice));
            }
            for &(cv, color, _) in &self.highlights {
                let Some(owner) = self.cv_object(cv) else {
                    continue;
                };
                if let Some(point) = overlay.points.get_mut(first_point[owner.object] + owner.cv) {
                    point.color = crate::view::rgba8(color);
                }
            }
        }
        // The pull's line is drawn with or without the lattice: it is what the user is doing.
        if !self.highlights.is_empty() {
            for &(cv, color, target) in &self.highlights {
                let carrier = match self.cv_object(cv) {
                    Some(ObjectCv { object: 0, .. }) => self.lattice_carrier(),
                    _ => glam::DMat4::IDENTITY,
                };
                if let Some(&at) = positions.get(cv) {
                    let target = carrier.transform_point3(target).as_vec3();
                    overlay.line(at, target, color);
                    overlay.point(target, color);
                }
            }
        }
        if let Some(spec) = self.scene.skeleton.as_ref().filter(|s| s.draw) {
            let t = self.time;
            for (head, tail) in spec.skeleton.posed_segments(t) {
                overlay.line(head.as_vec3(), tail.as_vec3(), BONE_COLOR);
                overlay.point(head.as_vec3(), BONE_COLOR);
            }
        }
        overlay
    }
}
