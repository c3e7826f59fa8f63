//! `crusher render`: one toon-shaded, outlined image of a model, optionally deformed by a
//! lattice through any blend mode, or one of the debug views.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use glam::Vec3;

use super::args::{BlendArgs, CameraArgs, Size, StyleArgs, check_png_path};
use super::session::Session;
use crate::ffd::file::LatticeFile;
use crate::overlay::Overlay;
use crate::player::Player;
use crate::render::{DeformDraw, DeformableMesh, Frame, GpuMesh, Readback, Renderer, TargetDesc};
use crate::report::influence;
use crate::scene::Scene;
use crate::view::ViewMode;
use crate::{Error, Result, assets, output};

/// What the image shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DebugView {
    /// Toon shading with outlines.
    Toon,
    /// Eye-space normals as colours: shows the normal errors that toon bands hide.
    Normals,
    /// Each vertex coloured by its weight for one CV (`--cv`), from 0 (dark blue) to the CV's
    /// largest weight (dark red).
    Influence,
    /// The lattice's CVs (magenta) and grid lines (cyan) over the toon-shaded model.
    Lattice,
}

/// `crusher render`.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    /// OBJ model to render (its MTL is read from beside it), or a built-in (`builtin:taxi`, the
    /// default, `builtin:lander-car`, `builtin:arm`). With --scene it replaces the scene's model,
    /// scaled and moved into its place.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// How --model goes into the scene's place: place (scaled and moved) or rotate (turned
    /// first, so its longest extent lies along the place's longest).
    #[arg(long, value_name = "HOW", requires = "model")]
    pub fit: Option<crate::assets::Fit>,
    /// Render a frame of this scene instead (built-in name or file; see `crusher scenes`).
    #[arg(long, conflicts_with = "lattice")]
    pub scene: Option<String>,
    /// The scene frame to render (with --scene, or an animated glTF --model: its own scene at
    /// 30 frames a second).
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Deform the model with this lattice file (or `lander`, the demo's lattice at rest).
    #[arg(long)]
    pub lattice: Option<PathBuf>,
    /// Blend options (deforming the model, or overriding the scene's).
    #[command(flatten)]
    pub blend: BlendArgs,
    /// What to show.
    #[arg(long, value_enum, default_value_t = DebugView::Toon)]
    pub view: DebugView,
    /// The CV whose influence `--view influence` shows (default: the most influential). In a
    /// scene of several objects CVs are numbered one object after another, in the scene's order.
    #[arg(long)]
    pub cv: Option<usize>,
    /// Image size (default 1024x768, or the scene's).
    #[arg(long)]
    pub size: Option<Size>,
    /// Camera and light.
    #[command(flatten)]
    pub camera: CameraArgs,
    /// Look: shade table, outlines, background, samples.
    #[command(flatten)]
    pub style: StyleArgs,
    /// PNG file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher render`.
pub fn run(session: &Session, args: &RenderArgs, quiet: bool) -> Result<()> {
    let started = Instant::now();
    check_png_path(&args.out)?;
    if let Some(scene) = &args.scene {
        return render_scene(session, args, scene, started, quiet);
    }
    let size = args.size.unwrap_or(Size {
        width: 1024,
        height: 768,
    });
    let mut style = args.style.style()?;
    let model = args
        .model
        .clone()
        .unwrap_or_else(|| PathBuf::from(assets::TAXI_NAME));
    let loaded = assets::load_model(&model)?;
    let animated = loaded.gltf.as_ref().is_some_and(|g| g.skeleton.is_some());
    match (animated, args.lattice.is_some()) {
        (true, false) => {
            let scene = Scene::for_model(&model, loaded)?;
            return render_player(session, args, scene, started, quiet);
        }
        _ if args.frame > 0 => {
            return Err(Error::Invalid(format!(
                "--frame {}: a frame needs --scene, or an animated glTF model without --lattice",
                args.frame
            )));
        }
        _ => {}
    }
    let mesh = &loaded.mesh;
    let aspect = size.width as f32 / size.height as f32;
    let view = args.camera.view(&mesh.positions, aspect)?;
    let settings = args.blend.settings()?;
    let deforming = args.lattice.is_some()
        || matches!(args.view, DebugView::Influence | DebugView::Lattice)
        || args.blend.given();
    let points = loaded.lattice_points();
    let (lattice, palette) = LatticeFile::load_or_fitted(args.lattice.as_deref(), &points)?;
    if let Some(cv) = args.cv
        && cv >= lattice.cv_count()
    {
        return Err(Error::Invalid(format!(
            "--cv {cv}: the lattice has CVs 0 to {}",
            lattice.cv_count() - 1
        )));
    }
    match args.view {
        DebugView::Normals => style.view_mode = ViewMode::Normals,
        DebugView::Influence => style.view_mode = ViewMode::Color,
        DebugView::Toon | DebugView::Lattice => {}
    }

    let ctx = session.context()?;
    let mut renderer = Renderer::new(
        ctx,
        TargetDesc {
            width: size.width,
            height: size.height,
            samples: args.style.samples.unwrap_or(super::DEFAULT_SAMPLES),
        },
    )?;
    if let Some(texture) = &mesh.texture {
        renderer.set_base_texture(texture.width, texture.height, &texture.rgba)?;
    }
    let image = if deforming {
        let mut deformable = DeformableMesh::new(ctx, mesh, &lattice)?;
        if args.view == DebugView::Influence {
            let points = deformable.source.rest_points();
            let cv = args
                .cv
                .unwrap_or_else(|| influence::most_influential_cv(&lattice, &points));
            let colors = influence::influence_colors(&lattice, &points, cv);
            deformable.set_colors(0, &crate::render::color_stream(mesh, Some(&colors)))?;
            log::info!("influence of CV {cv} {:?}", lattice.ijk(cv));
        }
        let mut overlay = Overlay::default();
        if args.view == DebugView::Lattice {
            let positions: Vec<Vec3> = palette
                .positions(&lattice)
                .iter()
                .map(|p| p.as_vec3())
                .collect();
            overlay.lattice(&positions, &lattice.edges());
        }
        let frame = Frame {
            deforms: vec![DeformDraw {
                mesh: &mut deformable,
                palettes: vec![&palette],
                skinning: &[],
                settings,
                undeformed: false,
            }],
            statics: &[],
            overlay: Some(&overlay),
            readback: Readback::Image,
        };
        renderer.render_frame(frame, &view, &style)?.image
    } else {
        let gpu_mesh = GpuMesh::upload(ctx, mesh)?;
        renderer.render(&[&gpu_mesh], &view, &style)?
    };
    output::write_png(&args.out, &image)?;
    log::info!(
        "rendered {} ({} triangles{}) at {}x{} on {} in {:.0} ms -> {}",
        mesh.name,
        mesh.triangle_count(),
        if deforming {
            format!(
                ", {} blend, {} normals",
                settings.blend,
                settings.normals.name()
            )
        } else {
            String::new()
        },
        size.width,
        size.height,
        ctx.info.name,
        started.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}

/// `crusher render --scene`: one frame of a scene, with the scene's own look unless blend
/// options are given.
fn render_scene(
    session: &Session,
    args: &RenderArgs,
    spec: &str,
    started: Instant,
    quiet: bool,
) -> Result<()> {
    let scene = Scene::load_with_model(spec, args.model.as_deref(), args.fit.unwrap_or_default())?;
    render_player(session, args, scene, started, quiet)
}

/// Renders `args.frame` of `scene`.
fn render_player(
    session: &Session,
    args: &RenderArgs,
    scene: Scene,
    started: Instant,
    quiet: bool,
) -> Result<()> {
    scene.check_frame("--frame", args.frame)?;
    if args.frame >= scene.frames {
        log::warn!(
            "frame {} is past the scene's {} frames; the simulation runs on",
            args.frame,
            scene.frames
        );
    }
    let mut scene = scene;
    // The camera, light and look given on the command line win over the scene's own.
    args.camera.apply_to(&mut scene)?;
    scene.style = args.style.style_over(scene.style)?;
    let mut overrides = super::player_overrides(args.size, &args.blend)?;
    overrides.samples = args.style.samples.or(overrides.samples);
    let name = scene.name.clone();
    let ctx = session.context()?;
    // Simulating to a late frame takes a while: say what is going on.
    let progress = super::spinner(quiet, format!("{name}: simulating to frame {}", args.frame));
    let mut player = Player::new(ctx, scene, overrides)?;
    show_debug_view(&mut player, args.view, args.cv)?;
    player.advance(args.frame)?;
    let image = player.render(Readback::Image)?.image;
    progress.finish_and_clear();
    output::write_png(&args.out, &image)?;
    log::info!(
        "rendered {name} frame {} (t = {:.3} s) in {:.0} ms -> {}",
        args.frame,
        player.frame_time(args.frame),
        started.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}

/// Sets up `view` on a scene's player (`render --scene` and `animate`); `cv` picks the CV of
/// the influence view.
pub(super) fn show_debug_view(
    player: &mut Player,
    view: DebugView,
    cv: Option<usize>,
) -> Result<()> {
    if cv.is_some() && view != DebugView::Influence {
        return Err(Error::Invalid("--cv needs --view influence".into()));
    }
    match view {
        DebugView::Toon => {}
        DebugView::Normals => player.style.view_mode = ViewMode::Normals,
        DebugView::Influence => {
            let cv = player.show_influence(cv)?;
            log::info!("influence of {}", player.describe_cv(cv));
        }
        DebugView::Lattice => player.scene.draw_lattice = true,
    }
    Ok(())
}
