//! `crusher deform --scene S --frame N --out F`: a frame of a scene's simulation taken into
//! other tools. The scene plays to frame N as `render` plays it (the same player, so the same
//! surfaces), and every object's deformed surface is written in world space: an OBJ with one
//! `o NAME` group per object (and its MTL), or a glTF file with a node per object.

use super::deform_args::{Backend, DeformArgs};
use super::session::Session;
use crate::ffd::DeformSettings;
use crate::mesh::{Mesh, SurfaceVertex};
use crate::player::{Player, PlayerOverrides};
use crate::render::Readback;
use crate::scene::Scene;
use crate::{Error, Result, output};

/// Runs `crusher deform --scene`.
pub fn run(session: &Session, args: &DeformArgs, scene_name: &str, quiet: bool) -> Result<()> {
    let started = std::time::Instant::now();
    if args.repeat != 1 {
        return Err(Error::Invalid(
            "--repeat times the deformation of a model; with --scene deform once".into(),
        ));
    }
    let kind = out_kind(&args.out)?;
    let scene = Scene::load(scene_name)?;
    let frame = args.frame.unwrap_or(0);
    scene.check_frame("--frame", frame)?;
    if frame >= scene.frames {
        log::warn!(
            "frame {frame} is past the scene's {} frames; the simulation runs on",
            scene.frames
        );
    }
    let settings = DeformSettings {
        blend: args.blend(),
        normals: args.normals,
        prepass: false,
        full_path: args.full64_path,
        capture: args.backend == Backend::Gpu,
    };
    if args.backend == Backend::Gpu && settings.blend.deforms_on_host() {
        return Err(Error::Invalid(
            "--blend cpu deforms on the CPU: use --backend cpu".into(),
        ));
    }
    // What the renderer would refuse, refused for the CPU too (a top-K the GPU cannot blend
    // is fine there).
    if settings.normals == crate::ffd::NormalMode::Jacobian
        && !settings.blend.has_weight_gradients()
        || args.backend == Backend::Gpu
    {
        settings.check()?;
    }
    let overrides = PlayerOverrides {
        size: Some([1, 1]),
        settings: Some(settings),
        samples: Some(1),
        keep_vertex_order: true,
        instancing: crate::player::Instancing::Auto,
    };
    let name = scene.name.clone();
    let mut player = Player::new(session.context()?, scene, overrides)?;
    let spinner = super::spinner(quiet, format!("{name}: playing to frame {frame}"));
    player.advance(frame)?;
    let surface = match args.backend {
        Backend::Cpu => player.cpu_surface(&settings)?,
        Backend::Gpu => {
            let style = player.style;
            player
                .render_with(settings, &style, Readback::Skip)?
                .captured
                .ok_or_else(|| Error::Invalid("the frame captured nothing".into()))?
        }
    };
    spinner.finish_and_clear();
    let objects = player.split_by_object(&surface)?;
    match kind {
        OutKind::Obj => write_obj(&args.out, &objects)?,
        OutKind::Gltf => {
            let frames: Vec<Vec<SurfaceVertex>> = objects.iter().map(|o| o.2.to_vec()).collect();
            let exported: Vec<crate::gltf_io::export::ExportObject> = objects
                .iter()
                .zip(&frames)
                .map(
                    |((object, mesh, _), frame)| crate::gltf_io::export::ExportObject {
                        name: object,
                        mesh,
                        frames: std::slice::from_ref(frame),
                    },
                )
                .collect();
            crate::gltf_io::export::write_objects(&exported, 1.0, &name, &args.out)?;
        }
    }
    log::info!(
        "{name} frame {frame}: {} object(s), {} vertices, {} blend on the {}, in {:.0} ms -> {}",
        objects.len(),
        surface.len(),
        settings.blend,
        match args.backend {
            Backend::Cpu => "CPU",
            Backend::Gpu => "GPU",
        },
        started.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}

/// Which file `--out` names.
enum OutKind {
    Obj,
    Gltf,
}

fn out_kind(path: &std::path::Path) -> Result<OutKind> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let kind = match ext.as_deref() {
        Some("obj") => OutKind::Obj,
        Some("gltf" | "glb") => OutKind::Gltf,
        _ => {
            return Err(Error::Invalid(format!(
                "--out `{}` must end in .obj, .gltf or .glb for a scene",
                path.display()
            )));
        }
    };
    output::ensure_parent(path)?;
    Ok(kind)
}

/// Writes the objects as one OBJ (an `o NAME` group each, positions and normals deformed) and
/// its MTL beside it (`NAME.mtl` for `NAME.obj`). A material name two models use with
/// different colours is told apart by its object's name.
fn write_obj(path: &std::path::Path, objects: &[(&str, &Mesh, &[SurfaceVertex])]) -> Result<()> {
    use std::fmt::Write as _;
    let mtl_path = path.with_extension("mtl");
    let mtl_name = mtl_path.file_name().map_or_else(
        || "scene.mtl".to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut obj = String::new();
    let _ = writeln!(
        obj,
        "# {} object(s) of a scene frame, world space, written by crusher\nmtllib {mtl_name}",
        objects.len()
    );
    let mut materials: Vec<(String, [f32; 3])> = Vec::new();
    let mut first_vertex = 1usize;
    for (name, mesh, surface) in objects {
        let _ = writeln!(obj, "o {name}");
        for v in surface.iter() {
            let [x, y, z] = v.position;
            let _ = writeln!(obj, "v {x} {y} {z}");
        }
        for v in surface.iter() {
            let [x, y, z] = v.normal;
            let _ = writeln!(obj, "vn {x} {y} {z}");
        }
        let by_material = crate::mesh::obj_text::triangles_by_material(mesh);
        for (material, triangles) in mesh.materials.iter().zip(&by_material) {
            if triangles.is_empty() {
                continue;
            }
            let same_name = materials.iter().find(|(n, _)| *n == material.name);
            let material_name = match same_name {
                Some((_, color)) if *color == material.color => material.name.clone(),
                Some(_) => format!("{name}-{}", material.name),
                None => material.name.clone(),
            };
            if !materials.iter().any(|(n, _)| *n == material_name) {
                materials.push((material_name.clone(), material.color));
            }
            let _ = writeln!(obj, "usemtl {material_name}");
            for &t in triangles {
                let [a, b, c] = [0, 1, 2].map(|k| mesh.indices[t * 3 + k] as usize + first_vertex);
                let _ = writeln!(obj, "f {a}//{a} {b}//{b} {c}//{c}");
            }
        }
        first_vertex += surface.len();
    }
    let mut mtl = String::new();
    for (name, [r, g, b]) in &materials {
        let _ = writeln!(mtl, "newmtl {name}\nKd {r} {g} {b}\n");
    }
    // The MTL first: an OBJ in place always finds what it refers to.
    output::write_bytes(&mtl_path, mtl.as_bytes())?;
    output::write_bytes(path, obj.as_bytes())
}
