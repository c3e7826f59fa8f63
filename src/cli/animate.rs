//! `crusher animate`: a scene's animation as numbered PNG frames and an animated GIF, and
//! `crusher scenes`, the list of built-in scenes.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::args::{BlendArgs, Size};
use super::render::{DebugView, show_debug_view};
use super::session::Session;
use crate::ffd::DeformSettings;
use crate::player::Player;
use crate::render::Readback;
use crate::scene::{self, Scene};
use crate::{Error, Result, output};

/// `crusher animate`.
#[derive(Debug, Clone, Args)]
pub struct AnimateArgs {
    /// A built-in scene (see `crusher scenes`) or a scene file.
    #[arg(long, default_value = scene::DEFAULT_SCENE)]
    pub scene: String,
    /// Frames to render (default: the scene's).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Frames per second of simulated time (default: the scene's).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Image size (default: the scene's).
    #[arg(long)]
    pub size: Option<Size>,
    /// Replace the scene's model with this OBJ (or built-in), scaled and moved into its place.
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// How --model goes into the scene's place: place (scaled and moved) or rotate (turned
    /// first, so its longest extent lies along the place's longest).
    #[arg(long, value_name = "HOW", requires = "model")]
    pub fit: Option<crate::assets::Fit>,
    /// Blend options (default: the scene's own).
    #[command(flatten)]
    pub blend: BlendArgs,
    /// What the frames show.
    #[arg(long, value_enum, default_value_t = DebugView::Toon)]
    pub view: DebugView,
    /// The CV whose influence `--view influence` shows (default: the most influential). In a
    /// scene of several objects CVs are numbered one object after another, in the scene's order.
    #[arg(long)]
    pub cv: Option<usize>,
    /// Also write each frame's lattice as JSON, in the format `deform --lattice` reads.
    #[arg(long)]
    pub dump_lattice: bool,
    /// Skip the animated GIF (PNG frames only).
    #[arg(long)]
    pub no_gif: bool,
    /// Also write the deformed model's animation as glTF (`.gltf` or `.glb`): one mesh, a morph
    /// target per frame played by a STEP weights animation, the toon colours as materials.
    #[arg(long, value_name = "FILE")]
    pub export: Option<PathBuf>,
    /// Directory for frame_NNNN.png, animation.gif and (with --dump-lattice) lattice_NNNN.json.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher animate`.
pub fn run(session: &Session, args: &AnimateArgs, quiet: bool) -> Result<()> {
    let started = Instant::now();
    let mut scene = Scene::load_with_model(
        &args.scene,
        args.model.as_deref(),
        args.fit.unwrap_or_default(),
    )?;
    if let Some(frames) = args.frames {
        if frames == 0 {
            return Err(Error::Invalid(
                "--frames 0: render at least one frame".into(),
            ));
        }
        scene.frames = frames;
    }
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(Error::Invalid(format!(
                "--fps {fps}: use a rate above 0 and at most 1000"
            )));
        }
        scene.fps = fps;
    }
    scene.check_frame_count("--frames", scene.frames)?;
    if let Some(export) = &args.export {
        if !crate::gltf_io::is_gltf_path(export) {
            return Err(Error::Invalid(format!(
                "--export `{}` must end in .gltf or .glb",
                export.display()
            )));
        }
        if scene.frames > crate::gltf_io::export::MAX_EXPORT_FRAMES {
            return Err(Error::Invalid(format!(
                "--export of {} frames: crusher exports at most {}",
                scene.frames,
                crate::gltf_io::export::MAX_EXPORT_FRAMES
            )));
        }
        output::ensure_parent(export)?;
    }
    let overrides = super::player_overrides(args.size, &args.blend)?;
    output::create_dir(&args.out)?;
    let ctx = session.context()?;
    let frames = scene.frames;
    let fps = scene.fps;
    let name = scene.name.clone();
    let mut player = Player::new(ctx, scene, overrides)?;
    show_debug_view(&mut player, args.view, args.cv)?;
    // The scene and device are good: an earlier run's frames go now, so the folder never holds
    // a sequence mixed from two runs (nor one that stops at this run's failure and goes on
    // with older frames).
    let removed = output::remove_earlier_outputs(&args.out, is_animate_output)?;
    if removed > 0 {
        log::info!(
            "removed {removed} file(s) of an earlier run from {}",
            args.out.display()
        );
    }
    let progress = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(frames as u64)
    };
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} frames, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    progress.set_message(name.clone());
    // The GIF is encoded frame by frame into its temporary file (holding every frame would
    // take gigabytes for a long animation) and put in place after the last frame.
    let mut gif = if args.no_gif {
        None
    } else {
        Some(output::AtomicFile::create(&args.out.join("animation.gif"))?)
    };
    let out = args.out.as_path();
    let mut exported: Vec<Vec<crate::mesh::SurfaceVertex>> = Vec::new();
    // Frames are written (PNG, and GIF in frame order) on a worker thread while the next one
    // renders; a bounded queue keeps at most a few frames in memory. The same encoders see
    // the same frames in the same order, so the files are the same bytes as written inline.
    std::thread::scope(|scope| -> Result<()> {
        let (frames_out, frames_in) =
            std::sync::mpsc::sync_channel::<(usize, image::RgbaImage)>(WRITE_QUEUE_FRAMES);
        let gif_file = gif.as_mut();
        let writer = scope.spawn(move || write_frames(out, frames_in, gif_file, fps));
        let rendered = (|| -> Result<()> {
            for k in 0..frames {
                player.advance(k)?;
                let image = if args.export.is_some() {
                    // The surface the GPU drew, captured from its vertex stage.
                    let settings = DeformSettings {
                        capture: true,
                        ..player.settings
                    };
                    let style = player.style;
                    let drawn = player.render_with(settings, &style, Readback::Image)?;
                    exported.push(drawn.captured.unwrap_or_default());
                    drawn.image
                } else {
                    player.render(Readback::Image)?.image
                };
                if args.dump_lattice {
                    let lattices = player.object_lattices_json();
                    let several = lattices.len() > 1;
                    for (object, json) in lattices {
                        // One object keeps the plain name; several are told apart by theirs.
                        let file = if several {
                            format!("lattice_{k:04}_{object}.json")
                        } else {
                            format!("lattice_{k:04}.json")
                        };
                        output::write_bytes(&out.join(file), json.as_bytes())?;
                    }
                }
                if frames_out.send((k, image)).is_err() {
                    // The writer stopped on an error, which its join reports.
                    break;
                }
                progress.inc(1);
            }
            Ok(())
        })();
        drop(frames_out);
        let written = writer
            .join()
            .unwrap_or_else(|_| Err(Error::Invalid("the frame writer panicked".into())));
        rendered.and(written)
    })?;
    progress.finish_and_clear();
    if let Some(file) = gif {
        file.commit()?;
    }
    if let Some(export) = &args.export {
        write_export(&player, &exported, fps, &name, export)?;
        log::info!(
            "{name}: {} frames of the deformed model -> {}",
            exported.len(),
            export.display()
        );
    }
    if player.object_count() > 1 {
        let figures = player.interpenetration()?;
        let worst = figures
            .iter()
            .filter(|f| f.inside > 0)
            .max_by(|a, b| a.share().total_cmp(&b.share()));
        log::info!(
            "{name}: at the last frame {:.2}% of the {} objects' vertices are inside another object{}",
            100.0 * crate::report::interpenetration::overall_share(&figures),
            figures.len(),
            worst.map_or_else(String::new, |w| format!(
                " (the most: {} {:.2}%)",
                w.name,
                100.0 * w.share()
            ))
        );
        if let Some(world) = player.world() {
            let asleep = (0..world.bodies.len()).filter(|&i| world.asleep(i)).count();
            log::info!(
                "{name}: at the last frame {asleep} of the {} objects are asleep (fell asleep {} times, woken {} times)",
                world.bodies.len(),
                world.stats.sleeps,
                world.stats.wakes
            );
        }
    }
    let stats = player.simulation().map(|s| s.stats).unwrap_or_default();
    log::info!(
        "{name}: {frames} frames at {fps} fps ({} simulation steps) in {:.1} s -> {}",
        stats.steps,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

/// Writes the captured `frames` (every object's surface, one after another) as glTF: the scene
/// of one object as its animated mesh named `name`, a scene of several as a node per object.
fn write_export(
    player: &Player,
    frames: &[Vec<crate::mesh::SurfaceVertex>],
    fps: f64,
    name: &str,
    out: &std::path::Path,
) -> Result<()> {
    use crate::gltf_io::export::{ExportObject, write_objects};
    let several = player.object_count() > 1;
    let mut per_object: Vec<Vec<Vec<crate::mesh::SurfaceVertex>>> =
        vec![Vec::new(); player.object_count()];
    for frame in frames {
        for (object, (_, _, part)) in per_object.iter_mut().zip(player.split_by_object(frame)?) {
            object.push(part.to_vec());
        }
    }
    let parts = player.split_by_object(frames.first().map_or(&[][..], Vec::as_slice));
    let objects: Vec<ExportObject> = parts?
        .into_iter()
        .zip(&per_object)
        .map(|((object_name, mesh, _), frames)| ExportObject {
            // One object keeps the scene's name, as its export always has.
            name: if several { object_name } else { name },
            mesh,
            frames,
        })
        .collect();
    write_objects(&objects, fps, name, out)
}

/// Whether `name` is one of the files `animate` writes into its folder: `frame_NNNN.png`,
/// `lattice_NNNN.json` or `lattice_NNNN_OBJECT.json` (four or more digits; an object name of
/// letters, digits, `-` and `_`) or `animation.gif`.
fn is_animate_output(name: &str) -> bool {
    let digits = |d: &str| d.len() >= 4 && d.bytes().all(|b| b.is_ascii_digit());
    let numbered = |prefix: &str, suffix: &str| {
        name.strip_prefix(prefix)
            .and_then(|rest| rest.strip_suffix(suffix))
            .is_some_and(digits)
    };
    let object_lattice = name
        .strip_prefix("lattice_")
        .and_then(|rest| rest.strip_suffix(".json"))
        .and_then(|rest| rest.split_once('_'))
        .is_some_and(|(frame, object)| digits(frame) && crate::scene::is_object_name(object));
    name == "animation.gif"
        || numbered("frame_", ".png")
        || numbered("lattice_", ".json")
        || object_lattice
}

/// Frames rendered but not yet written, at most: enough to overlap encoding with rendering.
const WRITE_QUEUE_FRAMES: usize = 2;

/// Writes each received frame as `frame_NNNN.png` in `out` and, with `gif`, appends it to the
/// animated GIF (frames arrive in order). The GIF encoder is dropped before returning, which
/// writes the trailer; the caller commits the file.
fn write_frames(
    out: &std::path::Path,
    frames: std::sync::mpsc::Receiver<(usize, image::RgbaImage)>,
    gif: Option<&mut output::AtomicFile>,
    fps: f64,
) -> Result<()> {
    let mut encoder = match gif {
        Some(file) => Some(gif_encoder(file)?),
        None => None,
    };
    for (k, image) in frames {
        output::write_png(&out.join(format!("frame_{k:04}.png")), &image)?;
        if let Some(encoder) = encoder.as_mut() {
            add_gif_frame(encoder, image, fps)?;
        }
    }
    Ok(())
}

/// A GIF encoder writing to `out` that loops forever.
fn gif_encoder<W: std::io::Write>(out: W) -> Result<image::codecs::gif::GifEncoder<W>> {
    // Speed 10 (of 1..30) is NeuQuant's quality/speed balance; frames are toon-flat.
    let mut encoder = image::codecs::gif::GifEncoder::new_with_speed(out, 10);
    encoder
        .set_repeat(image::codecs::gif::Repeat::Infinite)
        .map_err(|e| Error::Invalid(format!("GIF: {e}")))?;
    Ok(encoder)
}

/// Appends one frame, shown for 1/fps seconds.
fn add_gif_frame<W: std::io::Write>(
    encoder: &mut image::codecs::gif::GifEncoder<W>,
    frame: image::RgbaImage,
    fps: f64,
) -> Result<()> {
    let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
    encoder
        .encode_frame(image::Frame::from_parts(frame, 0, 0, delay))
        .map_err(|e| Error::Invalid(format!("GIF: {e}")))
}

/// Prints the built-in scenes, or the TOML of the one named `show`.
pub fn list_scenes(show: Option<&str>) -> Result<()> {
    let text = match show {
        Some(name) => scene::builtin_text(name)?.to_string(),
        None => scene::builtin_list()
            .iter()
            .map(|(name, description)| format!("{name:<14} {description}\n"))
            .collect(),
    };
    super::print_stdout(text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::is_animate_output;

    #[test]
    fn animate_outputs_are_known_by_name() {
        for name in [
            "frame_0000.png",
            "frame_12345.png",
            "lattice_0239.json",
            "lattice_0003_car-1.json",
            "animation.gif",
        ] {
            assert!(is_animate_output(name), "{name}");
        }
        for name in [
            "frame_01.png",
            "frame_abcd.png",
            "frame_0001.png.bak",
            "notes.txt",
            "lattice_0001.toml",
            "lattice_0001_.json",
            "lattice_01_car.json",
            "animation.gif.tmp",
        ] {
            assert!(!is_animate_output(name), "{name}");
        }
    }
}
