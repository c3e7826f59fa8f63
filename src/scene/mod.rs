//! Scenes: what is simulated, drawn and seen. A scene file (TOML: `assets/scenes/example.toml`
//! documents every field) names a mesh, a lattice, the simulation and its events, the camera,
//! light and look, and the animation length;
//! [`Scene::load`] resolves it into the domain objects the player runs. The built-in scenes are
//! files in `assets/scenes/`, embedded in the binary.

mod cv_selector;
#[cfg(test)]
mod example_file;
mod field_lines;
pub(crate) mod file;
pub mod objects;
pub mod sections;
mod spec;
pub mod world;

use std::path::Path;

use glam::{DVec3, Vec3};

use crate::ffd::{DeformSettings, Lattice};
use crate::mesh::Mesh;
use crate::overlay::Overlay;
use crate::sim::{self, SimConfig, World};

use crate::view::{Camera, Light, Style};
use crate::{Error, Result, assets};
use file::SceneFile;
pub use objects::{Placement, SceneObject, is_object_name};
use spec::check_frame_time;
pub use spec::{CameraSpec, Floor, MAX_SCENE_SECONDS, SkeletonSpec};

/// The built-in scenes: (name, description, TOML).
pub const BUILTIN: [(&str, &str, &str); 7] = [
    (
        "meteor-storm",
        "the taxicab in a meteor storm, the article's Figure 4",
        include_str!("../../assets/scenes/meteor-storm.toml"),
    ),
    (
        "taxi-anvil",
        "an anvil falls on the taxicab and crushes its roof flat",
        include_str!("../../assets/scenes/taxi-anvil.toml"),
    ),
    (
        "lander",
        "Lander's ToonTown demo reproduced: his car drops in his lattice and bounces",
        include_str!("../../assets/scenes/lander.toml"),
    ),
    (
        "lander-bspline",
        "Lander's car drops in a 10x6x16 B-spline lattice (960 CVs), Blender's basis",
        include_str!("../../assets/scenes/lander-bspline.toml"),
    ),
    (
        "arm",
        "a cartoon arm curls; a lattice on its upper arm bulges the biceps",
        include_str!("../../assets/scenes/arm.toml"),
    ),
    (
        "junkyard",
        "a dozen cars dropped into a pile, then an anvil flattens it",
        include_str!("../../assets/scenes/junkyard.toml"),
    ),
    (
        "cesium-walk",
        "Cesium's glTF man walks; a lattice on his head squashes with his stride",
        include_str!("../../assets/scenes/cesium-walk.toml"),
    ),
];

/// The scene `crusher animate` plays when none is named.
pub const DEFAULT_SCENE: &str = "meteor-storm";

/// A resolved, runnable scene. Its `mesh`, `points`, `lattice`, `palette` and `simulation`
/// are its first object's (named `first_object`); a scene of several `[[object]]`s has the
/// rest in `others`, placed in the world, in file order.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Shown in progress and reports.
    pub name: String,
    /// One line about it.
    pub description: String,
    /// The first object's name (`object0` unless its `[[object]]` names it).
    pub first_object: String,
    /// The objects after the first (empty for a scene of one object).
    pub others: Vec<SceneObject>,
    /// The model (possibly replaced by `--model`).
    pub mesh: Mesh,
    /// The model file's positions, which the lattice box is fitted around.
    pub points: Vec<DVec3>,
    /// The lattice around the model.
    pub lattice: Lattice,
    /// The lattice's initial palette (from the scene or its lattice file).
    pub palette: crate::ffd::Palette,
    /// The simulation's constants and world, when it is enabled.
    pub simulation: Option<(SimConfig, World)>,
    /// How the camera is placed.
    pub camera: CameraSpec,
    /// The light.
    pub light: Light,
    /// How frames look.
    pub style: Style,
    /// How the mesh is blended.
    pub settings: DeformSettings,
    /// Image size.
    pub size: [u32; 2],
    /// Samples per pixel.
    pub samples: u32,
    /// Draw the lattice's springs and CVs.
    pub draw_lattice: bool,
    /// The floor quad drawn under everything.
    pub floor: Option<Floor>,
    /// The world box's half size and colour, drawn as white lines in the demo.
    pub world_box: Option<(f32, [f32; 3])>,
    /// Frames in the animation.
    pub frames: usize,
    /// Frames per simulated second.
    pub fps: f64,
    /// The skeleton whose bone the lattice rides, if any.
    pub skeleton: Option<SkeletonSpec>,
    /// The model's morph targets (applied before the skin and the lattice) and the animation
    /// that weighs them, if it has any.
    pub morph: Option<SceneMorph>,
}

/// A scene model's morph targets and the animation (index in the file) that drives them.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMorph {
    /// The targets, in the scene mesh's vertex order.
    pub targets: crate::mesh::morph::MorphTargets,
    /// The animation whose `weights` channels play (`None`: the default weights).
    pub clip: Option<usize>,
}

/// A scene `spec`'s source name, the directory its relative paths are taken from, and its
/// TOML text: a built-in's, or a file's.
fn scene_text(
    spec: &str,
) -> Result<(
    String,
    Option<std::path::PathBuf>,
    std::borrow::Cow<'static, str>,
)> {
    if let Some((name, _, text)) = BUILTIN.iter().find(|(n, _, _)| *n == spec) {
        return Ok((format!("builtin:{name}"), None, (*text).into()));
    }
    let path = scene_path(spec)?;
    let text = crate::mesh::read_text(&path)?;
    Ok((
        path.display().to_string(),
        path.parent().map(Path::to_path_buf),
        text.into(),
    ))
}

/// The file a scene `spec` that is not a built-in name means: the path itself, or `SPEC.toml`
/// where only that exists. Refuses a model file (use `--model`) and an unknown
/// bare name, suggesting the nearest built-in.
fn scene_path(spec: &str) -> Result<std::path::PathBuf> {
    let path = Path::new(spec);
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if matches!(extension.as_deref(), Some("obj" | "gltf" | "glb")) {
        return Err(Error::Invalid(format!(
            "`{spec}` is a model, not a scene: use --model {spec} (with --scene NAME to put it \
             in that scene's lattice)"
        )));
    }
    if path.exists() {
        return Ok(path.to_path_buf());
    }
    let with_extension = path.with_extension("toml");
    if extension.is_none() && with_extension.is_file() {
        log::info!("scene `{spec}` is {}", with_extension.display());
        return Ok(with_extension);
    }
    if spec.contains(['/', '.']) {
        // A path: reading it names the file and what the system said.
        return Ok(path.to_path_buf());
    }
    Err(Error::Invalid(format!(
        "unknown scene `{spec}`{}: use one of {} or a .toml file",
        nearest_builtin(spec),
        builtin_names().join(", ")
    )))
}

fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _, _)| *n).collect()
}

/// ` (did you mean `NAME`?)` for the built-in scene nearest a mistyped `spec`, or nothing.
fn nearest_builtin(spec: &str) -> String {
    builtin_names()
        .into_iter()
        .map(|name| (strsim::levenshtein(spec, name), name))
        .filter(|(distance, name)| *distance <= name.len() / 3 + 1)
        .min()
        .map(|(_, name)| format!(" (did you mean `{name}`?)"))
        .unwrap_or_default()
}

/// A built-in scene's TOML text (what `crusher scenes --show NAME` prints).
pub fn builtin_text(name: &str) -> Result<&'static str> {
    BUILTIN
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, text)| *text)
        .ok_or_else(|| {
            Error::Invalid(format!(
                "unknown built-in scene `{name}`{}: use one of {}",
                nearest_builtin(name),
                builtin_names().join(", ")
            ))
        })
}

/// The built-in scene names and descriptions.
#[must_use]
pub fn builtin_list() -> Vec<(&'static str, &'static str)> {
    BUILTIN.iter().map(|(n, d, _)| (*n, *d)).collect()
}

impl Scene {
    /// Refuses a frame more than [`MAX_SCENE_SECONDS`] into the scene; `option` names the
    /// option or field that asked for it.
    pub fn check_frame(&self, option: &str, frame: usize) -> Result<()> {
        check_frame_time(option, frame, frame, self.fps)
    }

    /// Refuses `count` frames that would run past [`MAX_SCENE_SECONDS`].
    pub fn check_frame_count(&self, option: &str, count: usize) -> Result<()> {
        check_frame_time(option, count, count.saturating_sub(1), self.fps)
    }

    /// A built-in scene by name, or a scene file.
    pub fn load(spec: &str) -> Result<Self> {
        Self::load_with_model(spec, None, assets::Fit::Place)
    }

    /// [`Scene::load`], with the scene's model replaced by `model` (a `--model` spec, looked up
    /// like any model from the working directory) fitted into its place: see
    /// [`assets::fit_into_place`].
    pub fn load_with_model(spec: &str, model: Option<&Path>, fit: assets::Fit) -> Result<Self> {
        let (source, directory, text) = scene_text(spec)?;
        Self::from_text_with_model(
            &source,
            directory.as_deref(),
            &text,
            model.map(|m| (m, fit)),
        )
    }

    /// [`Scene::load_with_model`] with the scene's objects repeated to `count` objects on a
    /// grid, each in its own cell (see [`objects::replicated`]): what `crusher profile
    /// --objects` measures. The camera frames every object; the drawn floor covers the grid.
    pub fn load_replicated(
        spec: &str,
        model: Option<&Path>,
        fit: assets::Fit,
        count: usize,
    ) -> Result<Self> {
        let (source, directory, text) = scene_text(spec)?;
        let model = model.map(|m| (m, fit));
        let original = Self::from_text_with_model(&source, directory.as_deref(), &text, model)?;
        let file = SceneFile::parse(&source, &text)?;
        let replicas = objects::replicated(&file, &original.object_boxes(), count)?;
        let mut scene = Self::from_objects(&source, directory.as_deref(), &replicas.file, model)
            .map_err(|e| Error::Invalid(format!("--objects {count}: {e}")))?;
        if replicas.walls_removed {
            log::info!(
                "--objects {count}: the grid is {:.1} units wide, wider than {}'s walls: they are taken down, the floor stays",
                2.0 * replicas.half_extent,
                original.name
            );
        }
        if let Some(floor) = scene.floor.as_mut() {
            floor.half = floor.half.max(replicas.half_extent as f32 * 1.2);
        }
        Ok(scene)
    }

    /// Every object's rest lattice box in the world, in the scene's order.
    #[must_use]
    pub fn object_boxes(&self) -> Vec<objects::ObjectBox> {
        std::iter::once(&self.lattice)
            .chain(self.others.iter().map(|o| &o.lattice))
            .map(|lattice| {
                let corners = lattice.rest_positions();
                let (min, max) = corners.iter().fold(
                    (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                    |(lo, hi), p| (lo.min(*p), hi.max(*p)),
                );
                objects::ObjectBox { min, max }
            })
            .collect()
    }

    /// The number of objects.
    #[must_use]
    pub fn object_count(&self) -> usize {
        1 + self.others.len()
    }

    /// Every object's mesh, in the scene's order.
    pub fn meshes(&self) -> impl Iterator<Item = &Mesh> {
        std::iter::once(&self.mesh).chain(self.others.iter().map(|o| &o.mesh))
    }

    /// The own scene of `model`, already `loaded`: an animated glTF model (`render --model
    /// Figure.gltf --frame 30`) plays its first animation, looping, with a 4×4×4 lattice at rest
    /// on the joint that owns most vertices, no simulation, and a camera fitted to it; 30 frames
    /// a second, as many as one pass of the animation takes.
    pub fn for_model(model: &Path, loaded: crate::assets::LoadedModel) -> Result<Self> {
        let duration = loaded
            .gltf
            .as_ref()
            .and_then(|g| g.skeleton_playing(None).ok().flatten())
            .map_or(0.0, |s| s.duration());
        let frames = ((duration * 30.0).ceil() as usize).clamp(1, 100_000);
        let name = model.file_name().map_or_else(
            || model.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let quoted = |t: &str| t.replace('\\', "\\\\").replace('"', "\\\"");
        let text = format!(
            "name = \"{}\"\nmodel = \"{}\"\n[lattice]\ndims = [4, 4, 4]\n[simulation]\nenabled = false\n[animation]\nframes = {frames}\nfps = 30.0\n",
            quoted(&name),
            quoted(&model.display().to_string())
        );
        let source = format!("model {}", model.display());
        Self::from_file(&source, None, SceneFile::parse(&source, &text)?, loaded)
    }

    /// Resolves scene `text` named `source`; relative paths are taken from `directory`.
    pub fn from_text(source: &str, directory: Option<&Path>, text: &str) -> Result<Self> {
        Self::from_text_with_model(source, directory, text, None)
    }

    /// [`Scene::from_text`] with the model replaced (see [`Scene::load_with_model`]). Each
    /// section is resolved by its own function (see [`sections`] and [`world`]).
    pub fn from_text_with_model(
        source: &str,
        directory: Option<&Path>,
        text: &str,
        model: Option<(&Path, assets::Fit)>,
    ) -> Result<Self> {
        let file = SceneFile::parse(source, text)?;
        let lines = |e| field_lines::with_field_line(e, source, text);
        if !file.objects.is_empty() {
            return Self::from_objects(source, directory, &file, model).map_err(lines);
        }
        objects::refuse_sleep(&file, source).map_err(lines)?;
        let scene = Self::one_object(source, directory, file, model, "model").map_err(lines)?;
        if let Some((replacement, fit)) = model {
            scene.warn_outside_box(replacement, fit);
        }
        Ok(scene)
    }

    /// Resolves a scene `file` of one object: loads its model (`model_field` names it in
    /// errors), replaced by `model` where given, and resolves every section around it.
    fn one_object(
        source: &str,
        directory: Option<&Path>,
        file: SceneFile,
        model: Option<(&Path, assets::Fit)>,
        model_field: &str,
    ) -> Result<Self> {
        let spec = file.model.clone().unwrap_or_default();
        let mut loaded = assets::load_model_from(Path::new(&spec), directory)
            .map_err(|e| Error::field(source, model_field, e.to_string()))?;
        if let Some((replacement, fit)) = model {
            loaded = replace_model(&loaded, replacement, fit)?;
        }
        Self::from_file(source, directory, file, loaded)
    }

    /// Resolves a scene of `[[object]]`s: each object's own scene file (see
    /// [`objects::object_file`]) resolved like a scene of one and placed; the first object's
    /// scene is the scene, with its look, camera and animation, and the others join it.
    /// `model` replaces every object's model, fitted into its place.
    fn from_objects(
        source: &str,
        directory: Option<&Path>,
        file: &SceneFile,
        model: Option<(&Path, assets::Fit)>,
    ) -> Result<Self> {
        let named = sections::named(source);
        objects::check_many(file).map_err(&named)?;
        let mut resolved: Vec<(String, Self)> = Vec::with_capacity(file.objects.len());
        for index in 0..file.objects.len() {
            let field = format!("object[{index}]");
            let own = objects::object_file(file, index).map_err(&named)?;
            let (contact_points, restitution, friction) = (
                own.simulation.contact_points,
                own.world.object_restitution,
                own.world.friction,
            );
            let mut scene =
                Self::one_object(source, directory, own, model, &format!("{field}.model"))
                    .map_err(|e| objects::object_error(file, index, e))?;
            if let Some((_, world)) = scene.simulation.as_mut()
                && file.objects.len() > 1
            {
                world.shell = world::shell(
                    &scene.lattice,
                    &scene.mesh,
                    contact_points,
                    restitution,
                    friction,
                );
            }
            if scene.skeleton.is_some() || scene.morph.is_some() {
                return Err(Error::field(
                    source,
                    format!("{field}.model"),
                    "a rigged or morphing glTF model in a scene of several [[object]]s is not supported yet",
                ));
            }
            let placement = objects::Placement::of(&file.objects[index], &scene.points, &field)
                .map_err(&named)?;
            if !placement.is_identity() {
                scene.mesh = placement.mesh(&scene.mesh);
                scene.points = scene.points.iter().map(|&p| placement.apply(p)).collect();
                scene.lattice = placement.lattice(&scene.lattice);
                scene.palette = placement.palette(&scene.palette);
                if let Some((_, world)) = scene.simulation.as_mut() {
                    placement.world(world);
                }
            }
            resolved.push((objects::name_of(file, index), scene));
        }
        let mut rest = resolved.into_iter();
        let Some((first_name, mut scene)) = rest.next() else {
            return Err(Error::field(source, "object", "lists no object"));
        };
        scene.first_object = first_name;
        scene.others = rest
            .map(|(name, s)| SceneObject {
                name,
                mesh: s.mesh,
                points: s.points,
                lattice: s.lattice,
                palette: s.palette,
                simulation: s.simulation,
            })
            .collect();
        Ok(scene)
    }

    /// Warns when a `--model` put in this scene's place has vertices outside the scene's
    /// lattice box (a preset or explicit box keeps its size: a long model laid across it sticks
    /// out), suggesting `--fit rotate` where it was not used.
    fn warn_outside_box(&self, model: &Path, fit: assets::Fit) {
        let outside = self
            .points
            .iter()
            .filter(|&&p| {
                let uvw = self.lattice.local(p);
                uvw.cmplt(DVec3::splat(-1e-6)).any() || uvw.cmpgt(DVec3::splat(1.0 + 1e-6)).any()
            })
            .count();
        if outside == 0 {
            return;
        }
        let hint = match fit {
            assets::Fit::Place => "; --fit rotate turns it to the box's longest axis first",
            assets::Fit::Rotate => "",
        };
        log::warn!(
            "--model {}: {outside} of its {} vertices ({:.1}%) lie outside {}'s lattice box, \
             where the lattice's outside rule moves them{hint}",
            model.display(),
            self.points.len(),
            100.0 * outside as f64 / self.points.len().max(1) as f64,
            self.name
        );
    }

    /// Resolves the parsed scene `file` with its model `loaded`.
    fn from_file(
        source: &str,
        directory: Option<&Path>,
        file: SceneFile,
        loaded: crate::assets::LoadedModel,
    ) -> Result<Self> {
        let named = sections::named(source);
        let points = loaded.lattice_points();
        let skeleton = match (&file.skeleton, loaded.gltf.as_deref()) {
            (section, Some(model)) if model.skeleton.is_some() => {
                sections::gltf_skeleton_of(section.as_ref(), model).map_err(&named)?
            }
            (Some(section), _) if section.bones.is_empty() => {
                return Err(Error::field(
                    source,
                    "skeleton.bone",
                    format!(
                        "none: this scene's skeleton is its model's own, and `{}` is not a rigged or animated glTF model",
                        loaded.mesh.name
                    ),
                ));
            }
            (Some(section), _) => Some(sections::skeleton_of(section).map_err(&named)?),
            (None, _) => None,
        };
        let morph = match loaded.gltf.as_deref() {
            Some(model) => match &model.morph {
                Some(targets) => {
                    let choice = file
                        .skeleton
                        .as_ref()
                        .and_then(|s| s.animation.as_ref())
                        .map(file::AnimationChoice::as_text);
                    Some(SceneMorph {
                        targets: targets.clone(),
                        clip: model.pick_animation(choice.as_deref()).map_err(&named)?,
                    })
                }
                None => None,
            },
            None => None,
        };
        let (lattice, palette) = sections::lattice_of(&file, source, &points, skeleton.as_ref())?;
        let simulation = if file.simulation.enabled {
            let duration = a_duration(&file);
            Some(
                world::simulation_of(&file, &lattice, &loaded.mesh, skeleton.as_ref(), duration)
                    .map_err(&named)?,
            )
        } else {
            None
        };
        let (settings, style) = sections::look_of(&file, source, directory)?;
        let (floor, world_box) = sections::furniture_of(&file, &lattice);
        let (frames, fps) = sections::animation_of(&file, source)?;
        let r = &file.render;
        Ok(Self {
            name: file.name.clone().unwrap_or_else(|| source.to_string()),
            description: file.description.clone().unwrap_or_default(),
            first_object: "object0".to_string(),
            others: Vec::new(),
            mesh: loaded.mesh,
            points,
            lattice,
            palette,
            simulation,
            camera: sections::camera_of(source, &file.camera)?,
            light: sections::light_of(&file, source)?,
            style,
            settings,
            size: r.size,
            samples: r.samples,
            draw_lattice: r.lattice,
            floor,
            world_box,
            frames,
            fps,
            skeleton,
            morph,
        })
    }

    /// The camera for an image of width/height `aspect`.
    #[must_use]
    /// Fitted cameras frame every object.
    pub fn camera(&self, aspect: f32) -> Camera {
        let every_object: Vec<Vec3>;
        let positions: &[Vec3] = if self.others.is_empty() {
            &self.mesh.positions
        } else {
            every_object = self
                .meshes()
                .flat_map(|m| m.positions.iter().copied())
                .collect();
            &every_object
        };
        match self.camera {
            CameraSpec::Demo => Camera::demo(),
            CameraSpec::Fit => Camera::fit(
                &crate::mesh::Bounds::of(positions.iter().copied()).unwrap_or(self.mesh.bounds()),
                aspect,
            ),
            CameraSpec::ThreeQuarter => Camera::three_quarter(positions, aspect),
            CameraSpec::Auto => Camera::auto(positions, aspect).0,
            CameraSpec::LookAt {
                eye,
                target,
                up,
                fov,
            } => Camera::look_at(eye, target, up, fov),
        }
    }

    /// Every object's fresh simulation in one world, if the scene simulates.
    pub fn new_world(&self) -> Result<Option<sim::Bodies>> {
        let Some(first) = self.new_simulation()? else {
            return Ok(None);
        };
        let mut bodies = vec![first];
        for object in &self.others {
            if let Some((config, world)) = &object.simulation {
                bodies.push(sim::Simulation::new(
                    &object.lattice,
                    config.clone(),
                    world.clone(),
                )?);
            }
        }
        sim::Bodies::new(bodies).map(Some)
    }

    /// A fresh simulation of this scene's first object, if it has one.
    pub fn new_simulation(&self) -> Result<Option<sim::Simulation>> {
        self.simulation
            .as_ref()
            .map(|(config, world)| {
                sim::Simulation::new(&self.lattice, config.clone(), world.clone())
            })
            .transpose()
    }

    /// The floor and world box, drawn every frame.
    #[must_use]
    pub fn furniture(&self) -> Overlay {
        let mut overlay = Overlay::default();
        if let Some(floor) = self.floor {
            let (h, y) = (floor.half, floor.y);
            overlay.quad(
                [
                    Vec3::new(-h, y, -h),
                    Vec3::new(-h, y, h),
                    Vec3::new(h, y, h),
                    Vec3::new(h, y, -h),
                ],
                floor.color,
            );
        }
        if let Some((half, color)) = self.world_box {
            overlay.box_edges(Vec3::splat(-half), Vec3::splat(half), color);
        }
        overlay
    }
}

/// `replacement` loaded and fitted into the place of the scene's own model `original`.
fn replace_model(
    original: &crate::assets::LoadedModel,
    replacement: &Path,
    fit: assets::Fit,
) -> Result<crate::assets::LoadedModel> {
    let mut model = assets::load_model(replacement)?;
    let placement = assets::fit_into_place(&mut model, &original.lattice_points(), fit)?;
    let o = placement.offset;
    log::info!(
        "model {} fitted into the place of {}: scale {:.6}, then moved by ({:.4}, {:.4}, {:.4})",
        model.mesh.name,
        original.mesh.name,
        placement.scale,
        o.x,
        o.y,
        o.z
    );
    Ok(model)
}

/// The scene's length in seconds.
fn a_duration(file: &SceneFile) -> f64 {
    file.animation.frames as f64 / file.animation.fps.max(1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_scene_resolves() {
        for (name, _, _) in BUILTIN {
            let scene = Scene::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(scene.frames > 0 && scene.simulation.is_some(), "{name}");
            assert!(scene.new_simulation().unwrap().is_some());
        }
    }

    #[test]
    fn unknown_scene_is_a_clear_error() {
        let error = Scene::load("nosuchscene").unwrap_err().to_string();
        assert!(error.contains("meteor-storm"), "{error}");
        let error = Scene::from_text("x.toml", None, "model = \"nosuch.obj\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("nosuch.obj") && error.contains("CRUSHER_MODEL_PATH"),
            "{error}"
        );
    }
}
