//! What a played frame draws over the surfaces: the scene's furniture, every object's lattice
//! (springs or grid edges, and CVs), the grabbed CVs with lines to their targets, and the
//! skeleton's bones.

use glam::Vec3;

use super::Player;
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
            self.cv_world_positions()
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
            // The other objects' lattices first, so the first object's CVs keep their place
            // at the end of the points for its highlights.
            for (index, (other, object)) in self.others.iter().zip(&self.scene.others).enumerate() {
                let at: Vec<Vec3> = other
                    .palette
                    .positions(&object.lattice)
                    .iter()
                    .map(|p| p.as_vec3())
                    .collect();
                overlay.lattice(&at, &edges_of(index + 1, &object.lattice));
            }
            let edges = edges_of(0, &self.scene.lattice);
            let first_cv_point = overlay.points.len();
            overlay.lattice(&positions, &edges);
            for &(cv, color, _) in &self.highlights {
                if let Some(point) = overlay.points.get_mut(first_cv_point + cv) {
                    point.color = crate::view::rgba8(color);
                }
            }
        }
        // The pull's line is drawn with or without the lattice: it is what the user is doing.
        if !self.highlights.is_empty() {
            let carrier = self.lattice_carrier();
            for &(cv, color, target) in &self.highlights {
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
