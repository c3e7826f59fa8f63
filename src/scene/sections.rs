//! The sections of a scene file that are not the simulation, each resolved by its own
//! function: the lattice (fitted to the model, or to a bone's part of it), the skeleton, the
//! look (`[render]`), the camera and light, the drawn floor and box, and the animation. Every
//! error names the file and the field.

use std::path::{Path, PathBuf};

use glam::{DVec3, Vec3};

use super::file::{self, SceneFile};
use super::spec::{CameraSpec, Floor, SkeletonSpec, check_frame_time};
use crate::ffd::file::{BoxSpec, LatticeFile};
use crate::ffd::{BlendMode, DeformSettings, FullPath, Lattice, NormalMode, Palette};
use crate::gltf_io::model::GltfModel;
use crate::shade::ShadeTable;
use crate::skeleton::layer;
use crate::skeleton::{Bone, BoneKey, Skeleton, SkinWeights, euler_degrees};
use crate::view::{Light, Style, ViewMode};
use crate::{Error, Result};

/// An error from a check, named for this scene file (`source`): a section's own field
/// (`event[3].mass`), or a field of the simulation's config or the skeleton, which those
/// modules name neutrally (`ks`, `bone.upper`) and the file calls `simulation.ks` and
/// `skeleton.bone.upper`.
pub(super) fn named(source: &str) -> impl Fn(Error) -> Error + '_ {
    move |e| match e {
        Error::Field {
            source_name,
            field,
            reason,
        } if source_name == "simulation" || source_name == "skeleton" => {
            Error::field(source, format!("{source_name}.{field}"), reason)
        }
        Error::Field { field, reason, .. } => Error::field(source, field, reason),
        other => other,
    }
}

/// `[lattice]`: the lattice and its initial palette around the model's file positions
/// `points`. A lattice on a bone fits that bone's part of the mesh unless the scene boxes it.
pub(super) fn lattice_of(
    file: &SceneFile,
    source: &str,
    points: &[DVec3],
    skeleton: Option<&SkeletonSpec>,
) -> Result<(Lattice, Palette)> {
    let named = named(source);
    // A lattice on a bone fits that bone's part of the mesh (padded here) unless the scene
    // boxes it.
    let fitted_to_bone =
        skeleton.is_some() && file.lattice.bounds.is_none() && file.lattice.preset.is_none();
    let bounds = match (skeleton, &file.lattice.bounds, file.lattice.preset) {
        (Some(spec), None, None) => {
            let skin = spec.skin_of(points).map_err(&named)?;
            let b = layer::bone_box(
                &skin,
                spec.lattice_bone,
                points,
                file.lattice.padding.unwrap_or(0.04),
            )
            .map_err(&named)?;
            Some(BoxSpec {
                min: b.min.to_array(),
                max: b.max.to_array(),
                rotate: None,
            })
        }
        _ => file.lattice.bounds.clone(),
    };
    let lattice_file = LatticeFile {
        preset: file.lattice.preset,
        dims: file.lattice.dims,
        bounds,
        padding: if fitted_to_bone {
            None
        } else {
            file.lattice.padding
        },
        align: file.lattice.align,
        outside: file.lattice.outside,
        basis: file.lattice.basis,
        strength: file.lattice.strength,
        outside_rule: false,
        cvs: Vec::new(),
    };
    // The lattice file's fields are the scene's `[lattice]` fields.
    lattice_file.resolve(source, points).map_err(|e| match e {
        Error::Field { field, reason, .. } if !field.starts_with("lattice") => {
            Error::field(source, format!("lattice.{field}"), reason)
        }
        other => named(other),
    })
}

/// `[render]`: the blend settings, the style, and the image size.
pub(super) fn look_of(
    file: &SceneFile,
    source: &str,
    directory: Option<&Path>,
) -> Result<(DeformSettings, Style)> {
    let r = &file.render;
    let blend = BlendMode::parse(&r.blend)
        .map_err(|e| Error::field(source, "render.blend", e.to_string()))?;
    let normals = NormalMode::parse(&r.normals)
        .map_err(|e| Error::field(source, "render.normals", e.to_string()))?;
    let settings = DeformSettings {
        blend,
        normals,
        prepass: r.prepass,
        full_path: FullPath::Auto,
        capture: false,
    };
    settings
        .check()
        .map_err(|e| Error::field(source, "render", e.to_string()))?;
    let unit = |field: &str, c: [f32; 3]| -> Result<[f32; 3]> {
        if c.iter().all(|v| (0.0..=1.0).contains(v)) {
            Ok(c)
        } else {
            Err(Error::field(
                source,
                field,
                "colour components must be within 0..1",
            ))
        }
    };
    if !(0.0..=64.0).contains(&r.outline) {
        return Err(Error::field(
            source,
            "render.outline",
            "outline width must be 0 to 64 pixels",
        ));
    }
    let shade = match ShadeTable::builtin(&r.shade) {
        Some(table) => table,
        None => {
            let path = directory
                .map(|d| d.join(&r.shade))
                .unwrap_or_else(|| PathBuf::from(&r.shade));
            ShadeTable::load(&path)
                .map_err(|e| Error::field(source, "render.shade", e.to_string()))?
        }
    };
    let style = Style {
        shade,
        background: unit("render.background", r.background)?,
        outline_width_px: r.outline,
        outline_color: unit("render.outline_color", r.outline_color)?,
        view_mode: ViewMode::Toon,
    };
    if r.size[0] == 0 || r.size[1] == 0 {
        return Err(Error::field(
            source,
            "render.size",
            "both sides must be at least 1",
        ));
    }
    Ok((settings, style))
}

/// `[light]`: the direction towards the light in eye space (the demo's by default).
pub(super) fn light_of(file: &SceneFile, source: &str) -> Result<Light> {
    match file.light.direction {
        Some(d) => Light::new(Vec3::from(d))
            .ok_or_else(|| Error::field(source, "light.direction", "must not be zero")),
        None => Ok(Light::demo()),
    }
}

/// `[world]`'s drawn floor quad and world box (half size and colour).
pub(super) fn furniture_of(
    file: &SceneFile,
    lattice: &Lattice,
) -> (Option<Floor>, Option<(f32, [f32; 3])>) {
    let w = &file.world;
    let floor_y = w.size.map(|s| -s / 2.0).or(w.floor);
    let floor = (w.draw_floor && floor_y.is_some()).then(|| Floor {
        y: floor_y.unwrap_or(0.0) as f32,
        half: w
            .size
            .map_or(lattice.diagonal() as f32 * 2.5, |s| (s / 2.0) as f32),
        color: w.floor_color,
    });
    let world_box = match (w.draw_box, w.size) {
        (true, Some(size)) => Some(((size / 2.0) as f32, w.box_color)),
        _ => None,
    };
    (floor, world_box)
}

/// `[animation]`: the frame count and rate, checked against the longest scene.
pub(super) fn animation_of(file: &SceneFile, source: &str) -> Result<(usize, f64)> {
    let a = file.animation;
    if a.frames == 0 {
        return Err(Error::field(
            source,
            "animation.frames",
            "must be at least 1",
        ));
    }
    if !(a.fps.is_finite() && a.fps > 0.0) {
        return Err(Error::field(
            source,
            "animation.fps",
            "must be a positive number",
        ));
    }
    check_frame_time("frames", a.frames, a.frames - 1, a.fps)
        .map_err(|e| Error::field(source, "animation.frames", e.to_string()))?;
    Ok((a.frames, a.fps))
}

pub(super) fn camera_of(source: &str, c: &file::CameraSection) -> Result<CameraSpec> {
    if let Some(eye) = c.eye {
        let target = c.target.unwrap_or([0.0, 0.0, 0.0]);
        let up = c.up.unwrap_or([0.0, 1.0, 0.0]);
        let fov = c.fov.unwrap_or(60.0);
        if !(1.0..=179.0).contains(&fov) {
            return Err(Error::field(
                source,
                "camera.fov",
                "must be 1 to 179 degrees",
            ));
        }
        let (eye, target, up) = (Vec3::from(eye), Vec3::from(target), Vec3::from(up));
        if (target - eye).length() < 1e-6 || (target - eye).cross(up).length() < 1e-9 {
            return Err(Error::field(
                source,
                "camera",
                "eye, target and up must not be degenerate",
            ));
        }
        return Ok(CameraSpec::LookAt {
            eye,
            target,
            up,
            fov,
        });
    }
    match c.preset.as_deref() {
        None | Some("auto") => Ok(CameraSpec::Auto),
        Some("demo") => Ok(CameraSpec::Demo),
        Some("fit") => Ok(CameraSpec::Fit),
        Some("three-quarter") => Ok(CameraSpec::ThreeQuarter),
        Some(other) => Err(Error::field(
            source,
            "camera.preset",
            format!("unknown preset `{other}`: use demo, fit, three-quarter or auto"),
        )),
    }
}

/// Resolves the `[skeleton]` section: bones by name, keys, the lattice bone.
pub(super) fn skeleton_of(section: &file::SkeletonSection) -> Result<SkeletonSpec> {
    let mut bones: Vec<Bone> = Vec::with_capacity(section.bones.len());
    for (index, b) in section.bones.iter().enumerate() {
        let parent = match &b.parent {
            Some(name) => Some(bones.iter().position(|p| &p.name == name).ok_or_else(|| {
                Error::field(
                    "scene",
                    format!("skeleton.bone[{index}].parent"),
                    format!("no bone `{name}` before it"),
                )
            })?),
            None => None,
        };
        bones.push(Bone {
            name: b.name.clone(),
            parent,
            head: DVec3::from(b.head),
            tail: DVec3::from(b.tail),
        });
    }
    let mut skeleton = Skeleton::new(bones)?;
    for (index, key) in section.keys.iter().enumerate() {
        let bone = skeleton.find(&key.bone).ok_or_else(|| {
            Error::field(
                "scene",
                format!("skeleton.key[{index}].bone"),
                format!("no bone `{}`", key.bone),
            )
        })?;
        if !key.rotate.iter().all(|a| a.is_finite()) {
            return Err(Error::field(
                "scene",
                format!("skeleton.key[{index}].rotate"),
                "angles must be finite",
            ));
        }
        skeleton
            .add_key(
                bone,
                BoneKey {
                    time: key.time,
                    rotation: euler_degrees(key.rotate),
                },
            )
            // The skeleton names a key by its bone (`key.upper.time`); the file, by its place.
            .map_err(|e| match e {
                Error::Field { field, reason, .. } => {
                    let leaf = field.rsplit('.').next().unwrap_or("time");
                    Error::field("scene", format!("skeleton.key[{index}].{leaf}"), reason)
                }
                other => other,
            })?;
    }
    if section.animation.is_some() {
        return Err(Error::field(
            "scene",
            "skeleton.animation",
            "picks a glTF model's animation; this skeleton is the scene's own (its `key`s)",
        ));
    }
    let name = section.lattice_bone.as_deref().ok_or_else(|| {
        Error::field(
            "scene",
            "skeleton.lattice_bone",
            "a skeleton of `bone`s needs the bone its lattice rides",
        )
    })?;
    let lattice_bone = skeleton.find(name).ok_or_else(|| {
        Error::field(
            "scene",
            "skeleton.lattice_bone",
            format!("no bone `{name}`"),
        )
    })?;
    if !(2..=layer::MAX_JOINTS).contains(&section.joints) {
        return Err(Error::field(
            "scene",
            "skeleton.joints",
            format!("{}: use 2 to {} joints", section.joints, layer::MAX_JOINTS),
        ));
    }
    let longest = skeleton
        .bones
        .iter()
        .map(|b| (b.tail - b.head).length())
        .fold(0.0, f64::max);
    let blend = section.blend.unwrap_or(0.1 * longest);
    if !(blend.is_finite() && blend > 0.0) {
        return Err(Error::field(
            "scene",
            "skeleton.blend",
            format!("{blend} must be a positive distance"),
        ));
    }
    Ok(SkeletonSpec {
        skeleton,
        lattice_bone,
        blend,
        joints: section.joints,
        draw: section.draw,
        skin: None,
    })
}

/// A glTF model's own skeleton, skin and animation, with the `[skeleton]` section's choices
/// (it may give `lattice_bone`, `animation`, `joints` and `draw`, but no bones or keys).
pub(super) fn gltf_skeleton_of(
    section: Option<&file::SkeletonSection>,
    model: &GltfModel,
) -> Result<Option<SkeletonSpec>> {
    if let Some(s) = section
        && !(s.bones.is_empty() && s.keys.is_empty())
    {
        return Err(Error::field(
            "scene",
            "skeleton.bone",
            "the model is a rigged glTF file, whose skeleton is its own: give no `bone` or `key`",
        ));
    }
    let choice = section
        .and_then(|s| s.animation.as_ref())
        .map(file::AnimationChoice::as_text);
    let (Some(skeleton), Some(skin)) = (model.skeleton_playing(choice.as_deref())?, &model.skin)
    else {
        return Ok(None);
    };
    let lattice_bone = match section.and_then(|s| s.lattice_bone.as_deref()) {
        Some(name) => skeleton.find(name).ok_or_else(|| {
            let names: Vec<&str> = skeleton.bones.iter().map(|b| b.name.as_str()).collect();
            Error::field(
                "scene",
                "skeleton.lattice_bone",
                format!("no joint `{name}`: the model's are {}", names.join(", ")),
            )
        })?,
        None => busiest_bone(skin, skeleton.bones.len()),
    };
    let joints = section.map_or(8, |s| s.joints);
    if !(2..=layer::MAX_JOINTS).contains(&joints) {
        return Err(Error::field(
            "scene",
            "skeleton.joints",
            format!("{joints}: use 2 to {} joints", layer::MAX_JOINTS),
        ));
    }
    Ok(Some(SkeletonSpec {
        skeleton,
        lattice_bone,
        blend: 1.0,
        joints,
        draw: section.is_some_and(|s| s.draw),
        skin: Some(skin.clone()),
    }))
}

/// The bone that owns (weight above one half) the most vertices.
fn busiest_bone(skin: &SkinWeights, bones: usize) -> usize {
    let mut owned = vec![0usize; bones];
    for v in &skin.vertices {
        for (&b, &w) in v.bones.iter().zip(&v.weights) {
            if w > 0.5 && (b as usize) < bones {
                owned[b as usize] += 1;
            }
        }
    }
    (0..bones)
        .max_by_key(|&b| (owned[b], std::cmp::Reverse(b)))
        .unwrap_or(0)
}
