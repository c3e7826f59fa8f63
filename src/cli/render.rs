//! `crusher render`: one toon-shaded, outlined image of a model.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::{CameraArgs, Session, Size, StyleArgs, check_png_path};
use crate::render::{GpuMesh, Renderer, TargetDesc};
use crate::{Result, assets, output};

/// `crusher render`.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    /// OBJ model to render (its MTL is read from beside it); `builtin:taxi` is the taxicab.
    #[arg(long, default_value = assets::TAXI_NAME)]
    pub model: PathBuf,
    /// Image size.
    #[arg(long, default_value = "1024x768")]
    pub size: Size,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// PNG file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher render`.
pub fn run(session: &Session, args: &RenderArgs) -> Result<()> {
    let started = Instant::now();
    check_png_path(&args.out)?;
    let style = args.style.style()?;
    let loaded = assets::load_model(&args.model)?;
    let mesh = &loaded.mesh;
    let aspect = args.size.width as f32 / args.size.height.max(1) as f32;
    let view = args.camera.view(&mesh.bounds(), aspect)?;
    let ctx = session.context()?;
    let mut renderer = Renderer::new(
        ctx,
        TargetDesc {
            width: args.size.width,
            height: args.size.height,
            samples: args.style.samples,
        },
    )?;
    let gpu_mesh = GpuMesh::upload(ctx, mesh)?;
    let image = renderer.render(&[&gpu_mesh], &view, &style)?;
    output::write_png(&args.out, &image)?;
    log::info!(
        "rendered {} ({} triangles) at {}x{} on {} in {:.0} ms -> {}",
        mesh.name,
        mesh.triangle_count(),
        args.size.width,
        args.size.height,
        ctx.info.name,
        started.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}
