//! Capture: deform a mesh on the GPU and read back the surface it drew (from the compute
//! pre-pass's output or the capturing vertex shader), for checks against the CPU and for
//! `deform --backend gpu`.

use std::sync::Arc;

use super::{DeformDraw, DeformableMesh, Frame, Readback, Renderer, TargetDesc};
use crate::ffd::{DeformSettings, Palette};
use crate::gpu::Context;
use crate::mesh::{Mesh, SurfaceVertex};
use crate::view::{Camera, Light, Style, View};
use crate::{Error, Result};

/// Deforms `mesh` on the GPU as `settings` say (capture forced on) and returns the deformed
/// surface the GPU drew, read back from the compute output or the capturing vertex shader.
pub fn capture_deformed(
    ctx: &Arc<Context>,
    mesh: &Mesh,
    lattice: &crate::ffd::Lattice,
    palette: &Palette,
    settings: DeformSettings,
) -> Result<Vec<SurfaceVertex>> {
    let mut renderer = Renderer::new(
        ctx,
        TargetDesc {
            width: 1,
            height: 1,
            samples: 1,
        },
    )?;
    let mut deformable = DeformableMesh::new(ctx, mesh, lattice)?;
    capture_with(&mut renderer, &mut deformable, palette, &[], settings)
}

/// [`capture_deformed`] with an existing renderer and mesh (so blend data is built once);
/// `skinning` as in [`DeformDraw`].
pub fn capture_with(
    renderer: &mut Renderer,
    mesh: &mut DeformableMesh,
    palette: &Palette,
    skinning: &[glam::DMat4],
    settings: DeformSettings,
) -> Result<Vec<SurfaceVertex>> {
    let settings = DeformSettings {
        capture: true,
        ..settings
    };
    let camera = Camera::look_at(glam::Vec3::Z, glam::Vec3::ZERO, glam::Vec3::Y, 60.0);
    let view = View {
        camera,
        light: Light::demo(),
    };
    let style = Style {
        outline_width_px: 0.0,
        ..Style::default()
    };
    let output = renderer.render_frame(
        Frame {
            deforms: vec![DeformDraw {
                mesh,
                palettes: vec![palette],
                skinning,
                settings,
                undeformed: false,
            }],
            statics: &[],
            overlay: None,
            readback: Readback::Skip,
        },
        &view,
        &style,
    )?;
    output
        .captured
        .ok_or_else(|| Error::Invalid("the frame captured nothing".into()))
}
