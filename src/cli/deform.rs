//! `crusher deform`: an OBJ through a lattice, written back with only its `v` (and, when asked,
//! `vn`) values replaced, in the input's order, beside the MTL files it refers to. A glTF model
//! goes through [`super::deform_gltf`].

use std::path::Path;
use std::time::Instant;

use glam::DVec3;

use super::deform_args::{Backend, DeformArgs, deform_points, deforming_message};
use super::session::Session;
use crate::ffd::NormalMode;
use crate::ffd::file::LatticeFile;
use crate::mesh::obj_text;
use crate::{Error, Result, output};

/// Runs `crusher deform`.
pub fn run(session: &Session, args: &DeformArgs, quiet: bool) -> Result<()> {
    let started = Instant::now();
    // Start rayon's workers now, while the file is read, not inside the timed deformation.
    rayon::spawn(|| {});
    if args.repeat == 0 {
        return Err(Error::Invalid("--repeat 0: deform at least once".into()));
    }
    if let Some(scene) = &args.scene {
        return super::deform_scene::run(session, args, scene, quiet);
    }
    if let Some((file, loaded)) = crate::assets::load_gltf_model(args.model_path())? {
        return super::deform_gltf::run(session, args, &file, &loaded, started, quiet);
    }
    let (text, loaded) = crate::assets::load_model_text(args.model_path(), None)?;
    if args.time.is_some() {
        return Err(Error::Invalid(format!(
            "--time poses a glTF model's rig; {} is an OBJ model",
            args.model_path().display()
        )));
    }
    let Some(lattice_path) = &args.lattice else {
        return Err(Error::Invalid(format!(
            "--lattice: give a lattice file (or `lander`) to deform {}; only a rigged glTF model \
             posed at --time goes without one",
            args.model_path().display()
        )));
    };
    check_obj_path(&args.out)?;
    let scan = &loaded.scan;
    let source = lattice_path.display().to_string();
    let (lattice, palette) =
        LatticeFile::load(lattice_path)?.resolve(&source, &loaded.lattice_points())?;

    // One point per `v` line, then one per paired `vn` line (at the position it is paired with).
    let mut points: Vec<DVec3> = scan.positions.iter().map(|&p| DVec3::from(p)).collect();
    let mut rest_normals = vec![DVec3::Z; points.len()];
    let rewrite_normals = args.normals != NormalMode::Rest;
    let mut paired_normals = Vec::new();
    if rewrite_normals {
        let shared = scan.normal_shared.iter().filter(|&&s| s).count();
        if shared > 0 {
            log::warn!(
                "{}: {shared} `vn` line(s) pair with several positions; each is deformed at its first",
                args.model_path().display()
            );
        }
        for (k, first) in scan.normal_first_position.iter().enumerate() {
            if let Some(p) = first {
                paired_normals.push(k);
                points.push(DVec3::from(scan.positions[*p]));
                rest_normals.push(DVec3::from(scan.normals[k]).normalize_or(DVec3::Z));
            }
        }
    }
    let progress = super::spinner(quiet, deforming_message(args, points.len()));
    let deformed = deform_points(session, args, &lattice, &palette, &points, &rest_normals)?;
    progress.finish_and_clear();
    let (positions, normals) = (deformed.positions.as_slice(), deformed.normals.as_slice());

    // The inputs are bounded so this cannot happen; if it ever does, say so rather than write
    // `inf` or `NaN` into a file other tools will read.
    if let Some(k) = positions
        .iter()
        .zip(normals)
        .position(|(p, n)| !(p.is_finite() && n.is_finite()))
    {
        return Err(Error::Invalid(format!(
            "the lattice moves vertex {k} of {} to a non-finite position or normal; nothing was written",
            args.model_path().display()
        )));
    }
    let v_count = scan.positions.len();
    let new_positions: Vec<[f64; 3]> = positions[..v_count].iter().map(|p| p.to_array()).collect();
    let new_normals: Option<Vec<[f64; 3]>> = rewrite_normals.then(|| {
        let mut all: Vec<[f64; 3]> = scan.normals.clone();
        for (slot, &k) in paired_normals.iter().enumerate() {
            all[k] = normals[v_count + slot].to_array();
        }
        all
    });
    let rewritten = obj_text::rewrite_vertices(&text, &new_positions, new_normals.as_deref());
    // What the OBJ refers to goes first: a failure then leaves no OBJ that looks complete.
    write_companions(
        &crate::assets::obj_companions(args.model_path(), &text)?,
        &args.out,
    )?;
    output::write_bytes(&args.out, rewritten.as_bytes())?;
    log::info!(
        "deformed {v_count} positions{} ({} with {} normals, {} backend{}){}; total {:.0} ms -> {}",
        // A rewritten `vn` is deformed as a point at the position it pairs with.
        if rewrite_normals {
            format!(" and {} normals", paired_normals.len())
        } else {
            String::new()
        },
        args.blend(),
        args.normals.name(),
        match args.backend {
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        },
        if args.reference {
            ", f64 reference"
        } else {
            ""
        },
        deformed.timing(),
        started.elapsed().as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}

/// Writes the files the deformed OBJ `out` refers to (its MTL libraries and their texture
/// maps) beside it, so it renders as the model does: unless a name points outside `out`'s
/// folder (absolute, or through `..`: it resolves as it did), the file is already there (the
/// model's own folder), or a different file of that name is there, which is left as it is
/// with a warning.
fn write_companions(companions: &[crate::assets::Companion], out: &Path) -> Result<()> {
    let folder = out.parent().unwrap_or(Path::new(""));
    for companion in companions {
        let name = Path::new(&companion.name);
        let inside = name
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)));
        if !inside {
            log::debug!(
                "`{}` is outside the output's folder: not written",
                name.display()
            );
            continue;
        }
        let destination = folder.join(name);
        let same_file = companion.source.as_ref().is_some_and(|source| {
            matches!(
                (source.canonicalize(), destination.canonicalize()),
                (Ok(a), Ok(b)) if a == b
            )
        });
        if same_file {
            continue;
        }
        match std::fs::read(&destination) {
            Ok(existing) if existing == companion.bytes => continue,
            Ok(_) => {
                log::warn!(
                    "left {} as it is: the model's `{}` differs from it",
                    destination.display(),
                    companion.name
                );
                continue;
            }
            Err(_) => {}
        }
        if let Some(parent) = destination.parent() {
            output::create_dir(parent)?;
        }
        output::write_bytes(&destination, &companion.bytes)?;
        log::info!("wrote {} (the model refers to it)", destination.display());
    }
    Ok(())
}

pub(super) fn check_obj_path(path: &Path) -> Result<()> {
    super::args::check_output_extension(path, "obj")
}
