//! `crusher deform` on a glTF model: pose its rig (`--time`), deform the posed vertices
//! through the lattice, and write the same file back (`.gltf`, `.glb`) with only positions (and
//! normals, when asked) changed, or the posed, deformed vertices as OBJ in glTF order.
//!
//! Back into the file: a vertex v of a node with matrix M sits at x = M·v at rest, morphed to
//! x + Σ wₖ·Δₖ; posed by the skin it is p = B·(x + Σ wₖ·Δₖ) with B = Σ wᵦ·Sᵦ its blended
//! skinning matrix at `--time`. The deformed p′ goes back as v′ = M⁻¹·(B⁻¹·p′ − Σ wₖ·Δₖ)
//! (normals by the transposes), so the written file, played at `--time`, shows exactly the
//! deformed pose, and at other times the deformation carried by the skin.

use std::path::Path;
use std::time::Instant;

use glam::{DMat3, DMat4, DVec3};

use super::deform_args::{DeformArgs, check_no_deform_options, deform_points, deforming_message};
use super::session::Session;
use crate::assets::LoadedModel;
use crate::ffd::NormalMode;
use crate::ffd::file::LatticeFile;
use crate::gltf_io::GltfFile;
use crate::gltf_io::model::GltfModel;
use crate::mesh::obj_text;
use crate::skeleton::Skeleton;
use crate::{Error, Result, output};

/// What `--out` asks for.
enum OutKind {
    Gltf,
    Obj,
}

fn out_kind(path: &Path) -> Result<OutKind> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let kind = match ext.as_deref() {
        Some("gltf" | "glb") => OutKind::Gltf,
        Some("obj") => OutKind::Obj,
        _ => {
            return Err(Error::Invalid(format!(
                "output `{}` must end in .gltf, .glb or .obj for a glTF model",
                path.display()
            )));
        }
    };
    output::ensure_parent(path)?;
    Ok(kind)
}

/// Each vertex's blended skinning matrix at `time` (identity without `--time`).
fn posing(
    args: &DeformArgs,
    model: &GltfModel,
    skeleton: Option<&Skeleton>,
) -> Result<Option<Vec<DMat4>>> {
    let Some(time) = args.time else {
        return Ok(None);
    };
    if !(time.is_finite() && time >= 0.0) {
        return Err(Error::Invalid(format!(
            "--time {time}: give a time in seconds, 0 or more"
        )));
    }
    let (Some(skeleton), Some(skin)) = (skeleton, model.skin.as_ref()) else {
        return Err(Error::Invalid(format!(
            "--time poses a rig; {} has no skin and no animation",
            model.name
        )));
    };
    let skinning = skeleton.skinning_matrices(time);
    Ok(Some(
        skin.vertices
            .iter()
            .map(|inf| {
                inf.bones
                    .iter()
                    .zip(&inf.weights)
                    .filter(|(_, w)| **w > 0.0)
                    .fold(DMat4::ZERO, |sum, (&b, &w)| sum + skinning[b as usize] * w)
            })
            .collect(),
    ))
}

/// Runs `crusher deform` for glTF `file`, loaded as `loaded`.
pub(super) fn run(
    session: &Session,
    args: &DeformArgs,
    file: &GltfFile,
    loaded: &LoadedModel,
    started: Instant,
    quiet: bool,
) -> Result<()> {
    let model = loaded
        .gltf
        .as_deref()
        .ok_or_else(|| Error::Invalid(format!("{} holds no glTF model", file.path.display())))?;
    let kind = out_kind(&args.out)?;
    if args.lattice.is_none() {
        if args.time.is_none() {
            return Err(Error::Invalid(format!(
                "nothing to do to {}: give --lattice to deform it, --time to pose its rig, or both",
                args.model_path().display()
            )));
        }
        check_no_deform_options(args)?;
    }
    let skeleton = model.skeleton_playing(args.animation.as_deref())?;
    let blends = posing(args, model, skeleton.as_ref())?;
    let file_normals: Vec<DVec3> = loaded.mesh.normals.iter().map(|n| n.as_dvec3()).collect();
    // Morph targets first (the weights at --time, or the defaults), then the skin.
    let morph_weights = match &model.morph {
        Some(morph) => {
            let clip = match args.time {
                Some(_) => model.pick_animation(args.animation.as_deref())?,
                None => None,
            };
            let t = match (args.time, &skeleton) {
                (Some(t), Some(skeleton)) => skeleton.animation_time(t),
                (t, _) => t.unwrap_or(0.0),
            };
            Some(morph.weights(clip, t))
        }
        None => None,
    };
    let (morphed, rest_normals) = match (&model.morph, &morph_weights) {
        (Some(morph), Some(w)) => morph.apply(w, &model.points, &file_normals),
        _ => (model.points.clone(), file_normals),
    };
    let (points, normals): (Vec<DVec3>, Vec<DVec3>) = match &blends {
        Some(blends) => morphed
            .iter()
            .zip(&rest_normals)
            .zip(blends)
            .map(|((x, n), b)| {
                let linear = DMat3::from_mat4(*b);
                let normal = (linear.inverse().transpose() * *n).normalize_or(*n);
                (b.transform_point3(*x), normal)
            })
            .unzip(),
        None => (morphed, rest_normals),
    };
    let deformed = match &args.lattice {
        Some(path) => {
            let source = path.display().to_string();
            let (lattice, palette) = LatticeFile::load(path)?.resolve(&source, &points)?;
            let progress = super::spinner(quiet, deforming_message(args, points.len()));
            let deformed = deform_points(session, args, &lattice, &palette, &points, &normals)?;
            progress.finish_and_clear();
            Some(deformed)
        }
        None => None,
    };
    // Without a lattice the pose alone is written: the posed points are the deformed ones.
    let (positions, new_normals) = match &deformed {
        Some(d) => (d.positions.as_slice(), d.normals.as_slice()),
        None => (points.as_slice(), normals.as_slice()),
    };
    if let Some(k) = positions
        .iter()
        .zip(new_normals)
        .position(|(p, n)| !(p.is_finite() && n.is_finite()))
    {
        return Err(Error::Invalid(format!(
            "the lattice moves vertex {k} of {} to a non-finite position or normal; nothing was written",
            args.model_path().display()
        )));
    }
    let rewrite_normals = args.normals != NormalMode::Rest;
    match kind {
        OutKind::Obj => {
            let mut mesh = loaded.mesh.clone();
            mesh.positions = positions.iter().map(|p| p.as_vec3()).collect();
            let shown = if rewrite_normals {
                new_normals
            } else {
                &normals[..]
            };
            mesh.normals = shown.iter().map(|n| n.as_vec3()).collect();
            let mtl_path = args.out.with_extension("mtl");
            let mtl_name = mtl_path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("deformed.mtl");
            let (obj, mtl) = obj_text::write_obj(&mesh, mtl_name);
            output::write_bytes(&mtl_path, mtl.as_bytes())?;
            output::write_bytes(&args.out, obj.as_bytes())?;
        }
        OutKind::Gltf => {
            let (file_positions, file_normals) = crate::gltf_io::unpose::unpose(
                model,
                positions,
                new_normals,
                blends.as_deref(),
                morph_weights.as_deref(),
            )?;
            crate::gltf_io::write::write_deformed(
                file,
                model,
                &file_positions,
                rewrite_normals.then_some(file_normals.as_slice()),
                &args.out,
            )?;
        }
    }
    let posed = args
        .time
        .map(|t| format!(", posed at {t} s"))
        .unwrap_or_default();
    match &deformed {
        Some(deformed) => log::info!(
            "deformed {} glTF vertices ({} with {} normals{posed}){}; total {:.0} ms -> {}",
            points.len(),
            args.blend(),
            args.normals.name(),
            deformed.timing(),
            started.elapsed().as_secs_f64() * 1e3,
            args.out.display()
        ),
        None => log::info!(
            "{} glTF vertices{posed}, no lattice; total {:.0} ms -> {}",
            points.len(),
            started.elapsed().as_secs_f64() * 1e3,
            args.out.display()
        ),
    }
    Ok(())
}
