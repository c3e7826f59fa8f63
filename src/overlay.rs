//! Unlit coloured geometry drawn after the surfaces: triangles (floors), lines (lattice edges,
//! springs, world boxes) and points (control vertices), as the demo draws its scene furniture.
//! Domain code builds an [`Overlay`]; the renderer uploads it each frame.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use crate::view::rgba8;

/// One overlay vertex: position and RGBA8 colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ColoredVertex {
    /// World position.
    pub position: [f32; 3],
    /// RGBA8 colour.
    pub color: [u8; 4],
}
const _: () = assert!(std::mem::size_of::<ColoredVertex>() == 16);

/// Overlay geometry for one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overlay {
    /// Triangle list.
    pub triangles: Vec<ColoredVertex>,
    /// Line list (pairs).
    pub lines: Vec<ColoredVertex>,
    /// Point list.
    pub points: Vec<ColoredVertex>,
}

impl Overlay {
    /// Whether there is nothing to draw.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty() && self.lines.is_empty() && self.points.is_empty()
    }

    /// A line from `a` to `b`.
    pub fn line(&mut self, a: Vec3, b: Vec3, color: [f32; 3]) {
        let color = rgba8(color);
        self.lines.push(ColoredVertex {
            position: a.to_array(),
            color,
        });
        self.lines.push(ColoredVertex {
            position: b.to_array(),
            color,
        });
    }

    /// A point (drawn a few pixels wide).
    pub fn point(&mut self, p: Vec3, color: [f32; 3]) {
        self.points.push(ColoredVertex {
            position: p.to_array(),
            color: rgba8(color),
        });
    }

    /// A quad a-b-c-d, counter-clockwise seen from its front.
    pub fn quad(&mut self, corners: [Vec3; 4], color: [f32; 3]) {
        let color = rgba8(color);
        for i in [0, 1, 2, 0, 2, 3] {
            self.triangles.push(ColoredVertex {
                position: corners[i].to_array(),
                color,
            });
        }
    }

    /// The twelve edges of the box `min..max`.
    pub fn box_edges(&mut self, min: Vec3, max: Vec3, color: [f32; 3]) {
        let corner = |i: usize| {
            Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        };
        for a in 0..8 {
            for bit in [1, 2, 4] {
                if a & bit == 0 {
                    self.line(corner(a), corner(a | bit), color);
                }
            }
        }
    }

    /// The demo's lattice drawing: `edges` between CVs in cyan, CVs as magenta points.
    pub fn lattice(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) {
        for &(a, b) in edges {
            self.line(positions[a], positions[b], LATTICE_LINE_COLOR);
        }
        for &p in positions {
            self.point(p, LATTICE_POINT_COLOR);
        }
    }

    /// Appends `other`.
    pub fn extend(&mut self, other: &Overlay) {
        self.triangles.extend_from_slice(&other.triangles);
        self.lines.extend_from_slice(&other.lines);
        self.points.extend_from_slice(&other.points);
    }
}

/// The demo's spring colour (0, 0.8, 0.8).
pub const LATTICE_LINE_COLOR: [f32; 3] = [0.0, 0.8, 0.8];
/// The demo's CV colour (0.8, 0, 0.8).
pub const LATTICE_POINT_COLOR: [f32; 3] = [0.8, 0.0, 0.8];
