//! Scenes: what is simulated, drawn and seen. A scene file (TOML, see [`mod@file`]) names a mesh, a
//! lattice, the simulation and its events, the camera, light and look, and the animation length;
//! [`Scene::load`] resolves it into the domain objects the player runs. The built-in scenes are
//! files in `assets/scenes/`, embedded in the binary.

pub mod file;

use std::path::{Path, PathBuf};

use glam::{DVec3, Vec3};

use crate::ffd::file::LatticeFile;
use crate::ffd::{BlendMode, DeformSettings, FullPath, Lattice, NormalMode};
use crate::mesh::Mesh;
use crate::overlay::Overlay;
use crate::shade::ShadeTable;
use crate::sim::{
    self, Anvil, Drag, Impulse, Meteor, Muscle, MuscleDrive, Pin, Plane, Proxies, SimConfig, World,
};
use crate::skeleton::layer::{self, LayeredRig};
use crate::skeleton::{Bone, BoneKey, Skeleton, SkinWeights, euler_degrees};
use crate::view::{Camera, Light, Style, ViewMode};
use crate::{Error, Result, assets};
use file::{Event, SceneFile};

/// The built-in scenes: (name, description, TOML).
pub const BUILTIN: [(&str, &str, &str); 4] = [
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
        "arm",
        "a cartoon arm curls; a lattice on its upper arm bulges the biceps",
        include_str!("../../assets/scenes/arm.toml"),
    ),
];

/// The scene `crusher animate` plays when none is named.
pub const DEFAULT_SCENE: &str = "meteor-storm";

/// The longest a scene may run, in simulated seconds: scenes last seconds, and a frame number
/// past this (a typo, or `--frame 100000000`) would otherwise simulate for hours.
pub const MAX_SCENE_SECONDS: f64 = 3600.0;

/// How the scene's camera is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraSpec {
    Demo,
    Fit,
    ThreeQuarter,
    Auto,
    LookAt {
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fov: f32,
    },
}

/// A drawn floor quad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    pub y: f32,
    pub half: f32,
    pub color: [f32; 3],
}

/// A resolved, runnable scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub description: String,
    pub mesh: Mesh,
    /// The model file's positions, which the lattice box is fitted around.
    pub points: Vec<DVec3>,
    pub lattice: Lattice,
    /// The lattice's initial palette (from the scene or its lattice file).
    pub palette: crate::ffd::Palette,
    pub simulation: Option<(SimConfig, World)>,
    pub camera: CameraSpec,
    pub light: Light,
    pub style: Style,
    pub settings: DeformSettings,
    pub size: [u32; 2],
    pub samples: u32,
    pub draw_lattice: bool,
    pub floor: Option<Floor>,
    /// The world box's half size and colour, drawn as white lines in the demo.
    pub world_box: Option<(f32, [f32; 3])>,
    pub frames: usize,
    pub fps: f64,
    /// The skeleton whose bone the lattice rides, if any.
    pub skeleton: Option<SkeletonSpec>,
}

/// A scene's skeleton and how its lattice rides it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonSpec {
    pub skeleton: Skeleton,
    pub lattice_bone: usize,
    /// The skin's blend distance across joints (model units).
    pub blend: f64,
    /// Inner joints for the `joints` blend mode.
    pub joints: usize,
    pub draw: bool,
}

impl SkeletonSpec {
    /// The rig of `mesh` (skin weights fitted to its vertices, in its vertex order).
    pub fn rig_for(&self, mesh: &Mesh) -> Result<LayeredRig> {
        let points: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let skin = SkinWeights::from_segments(&self.skeleton, &points, self.blend)?;
        LayeredRig::new(self.skeleton.clone(), skin, self.lattice_bone, self.joints)
    }
}

/// The built-in scene names and descriptions.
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
        Self::load_with_model(spec, None)
    }

    /// [`Scene::load`], with the scene's model replaced by `model` (a `--model` spec, looked up
    /// like any model from the working directory) fitted into its place: see
    /// [`assets::fit_into_place`].
    pub fn load_with_model(spec: &str, model: Option<&Path>) -> Result<Self> {
        if let Some((name, _, text)) = BUILTIN.iter().find(|(n, _, _)| *n == spec) {
            return Self::from_text_with_model(&format!("builtin:{name}"), None, text, model);
        }
        let path = Path::new(spec);
        if !path.exists() && !spec.contains(['/', '.']) {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _, _)| *n).collect();
            return Err(Error::Invalid(format!(
                "unknown scene `{spec}`: use one of {} or a .toml file",
                names.join(", ")
            )));
        }
        let text = crate::mesh::read_text(path)?;
        Self::from_text_with_model(&path.display().to_string(), path.parent(), &text, model)
    }

    /// Resolves scene `text` named `source`; relative paths are taken from `directory`.
    pub fn from_text(source: &str, directory: Option<&Path>, text: &str) -> Result<Self> {
        Self::from_text_with_model(source, directory, text, None)
    }

    /// [`Scene::from_text`] with the model replaced (see [`Scene::load_with_model`]).
    pub fn from_text_with_model(
        source: &str,
        directory: Option<&Path>,
        text: &str,
        model: Option<&Path>,
    ) -> Result<Self> {
        let file = SceneFile::parse(source, text)?;
        let named = |e: Error| match e {
            Error::Field { field, reason, .. } => Error::field(source, field, reason),
            other => other,
        };
        let mut loaded = assets::load_model_from(Path::new(&file.model), directory)
            .map_err(|e| Error::field(source, "model", e.to_string()))?;
        if let Some(replacement) = model {
            loaded = replace_model(&loaded, replacement)?;
        }
        let points = loaded.lattice_points();
        let skeleton = match &file.skeleton {
            Some(section) => Some(skeleton_of(section).map_err(named)?),
            None => None,
        };
        // A lattice on a bone fits that bone's part of the mesh (padded here) unless the scene
        // boxes it.
        let fitted_to_bone =
            skeleton.is_some() && file.lattice.bounds.is_none() && file.lattice.preset.is_none();
        let bounds = match (&skeleton, &file.lattice.bounds, file.lattice.preset) {
            (Some(spec), None, None) => {
                let skin = SkinWeights::from_segments(&spec.skeleton, &points, spec.blend)
                    .map_err(named)?;
                let b = layer::bone_box(
                    &skin,
                    spec.lattice_bone,
                    &points,
                    file.lattice.padding.unwrap_or(0.04),
                )
                .map_err(named)?;
                Some(crate::ffd::file::BoxSpec {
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
            cvs: Vec::new(),
        };
        let (lattice, palette) = lattice_file.resolve(source, &points).map_err(named)?;

        let simulation = if file.simulation.enabled {
            Some(
                Self::simulation_of(
                    &file,
                    &lattice,
                    &loaded.mesh,
                    skeleton.as_ref(),
                    a_duration(&file),
                )
                .map_err(named)?,
            )
        } else {
            None
        };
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
        let camera = camera_of(source, &file.camera)?;
        let light = match file.light.direction {
            Some(d) => Light::new(Vec3::from(d))
                .ok_or_else(|| Error::field(source, "light.direction", "must not be zero"))?,
            None => Light::demo(),
        };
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
        Ok(Self {
            name: file.name.clone().unwrap_or_else(|| source.to_string()),
            description: file.description.clone().unwrap_or_default(),
            mesh: loaded.mesh,
            points,
            lattice,
            palette,
            simulation,
            camera,
            light,
            style,
            settings,
            size: r.size,
            samples: r.samples,
            draw_lattice: r.lattice,
            floor,
            world_box,
            frames: a.frames,
            fps: a.fps,
            skeleton,
        })
    }

    fn simulation_of(
        file: &SceneFile,
        lattice: &Lattice,
        mesh: &Mesh,
        skeleton: Option<&SkeletonSpec>,
        duration: f64,
    ) -> Result<(SimConfig, World)> {
        let s = &file.simulation;
        let config = SimConfig {
            integrator: s.integrator,
            topology: s.springs,
            ks: s.ks,
            kd: s.kd,
            mass: s.mass,
            gravity: DVec3::from(s.gravity),
            damping: s.damping,
            friction: s.friction,
            collision: s.collision,
            shape_matching: s.shape_matching,
            plasticity: s.plasticity,
            max_step: s.max_step,
            substeps: s.substeps,
        };
        config.validate()?;
        let w = &file.world;
        let mut planes: Vec<Plane> = match (w.size, w.floor) {
            (Some(size), _) => sim::collide::world_planes(size, w.restitution, w.friction),
            (None, Some(y)) => vec![Plane {
                normal: DVec3::Y,
                offset: -y,
                restitution: w.restitution,
                friction: w.friction,
            }],
            (None, None) => Vec::new(),
        };
        for (i, p) in file.planes.iter().enumerate() {
            let normal = DVec3::from(p.normal);
            if !normal.is_finite() || normal.length() < 1e-9 || !p.offset.is_finite() {
                return Err(Error::field(
                    "scene",
                    format!("plane[{i}]"),
                    "normal must be non-zero and finite",
                ));
            }
            let length = normal.length();
            planes.push(Plane {
                normal: normal / length,
                offset: p.offset / length,
                restitution: p.restitution,
                friction: p.friction,
            });
        }
        let dims = lattice.dims;
        let mut world = World {
            planes,
            object_restitution: w.object_restitution,
            ..World::default()
        };
        for (i, event) in file.events.iter().enumerate() {
            let field = |name: &str| format!("event[{i}].{name}");
            match event {
                Event::Drag(d) => {
                    let keys = d
                        .keys
                        .iter()
                        .map(|k| (k[0], DVec3::new(k[1], k[2], k[3])))
                        .collect::<Vec<_>>();
                    if keys.windows(2).any(|w| w[1].0 < w[0].0) {
                        return Err(Error::field("scene", field("keys"), "times must increase"));
                    }
                    world
                        .drags
                        .push(Drag::new(d.cvs.resolve(&field("cvs"), dims)?, d.ks, keys));
                }
                Event::Impulse(e) => world.impulses.push(Impulse {
                    time: e.time,
                    cvs: e.cvs.resolve(&field("cvs"), dims)?,
                    velocity: DVec3::from(e.velocity),
                }),
                Event::Pin(p) => world.pins.push(Pin {
                    cvs: p.cvs.resolve(&field("cvs"), dims)?,
                    from: p.from,
                    until: p.until,
                }),
                Event::Meteor(m) => {
                    if !(m.radius.is_finite() && m.radius > 0.0) {
                        return Err(Error::field("scene", field("radius"), "must be positive"));
                    }
                    world.meteors.push(Meteor {
                        spawn_time: m.time,
                        start: DVec3::from(m.position),
                        velocity: DVec3::from(m.velocity),
                        radius: m.radius,
                        mass: m.mass.unwrap_or_else(|| rock_mass(m.radius, 1.0)),
                        restitution: m.restitution,
                    });
                }
                Event::Storm(storm) => {
                    if storm.radius[0] <= 0.0
                        || storm.radius[1] < storm.radius[0]
                        || storm.end < storm.start
                    {
                        return Err(Error::field(
                            "scene",
                            field("radius"),
                            "needs 0 < min <= max and start <= end",
                        ));
                    }
                    world.meteors.extend(storm_meteors(storm));
                }
                Event::Anvil(a) => {
                    let half = DVec3::from(a.size) * 0.5;
                    if half.min_element() <= 0.0 || !half.is_finite() {
                        return Err(Error::field("scene", field("size"), "must be positive"));
                    }
                    world.anvils.push(Anvil {
                        drop_time: a.time,
                        start: DVec3::from(a.position),
                        half_extent: half,
                        gravity: config.gravity.length(),
                        stop_bottom: a.stop,
                        restitution: a.restitution,
                    });
                }
            }
        }
        for (i, m) in file.muscles.iter().enumerate() {
            let field = |name: &str| format!("muscle[{i}].{name}");
            let pairs: Vec<(usize, usize)> = match (&m.cvs, m.pairs.is_empty()) {
                (Some(cvs), true) => {
                    let axis = m.along.ok_or_else(|| {
                        Error::field("scene", field("along"), "`cvs` needs `along` (x, y or z)")
                    })?;
                    let chosen = cvs.resolve(&field("cvs"), dims)?;
                    neighbour_pairs(lattice, &chosen, axis)
                }
                (None, false) => m.pairs.iter().map(|p| (p[0], p[1])).collect(),
                _ => {
                    return Err(Error::field(
                        "scene",
                        field("pairs"),
                        "give either `pairs` or `cvs` with `along`",
                    ));
                }
            };
            if pairs.is_empty() {
                return Err(Error::field(
                    "scene",
                    field("cvs"),
                    "selects no neighbouring CVs",
                ));
            }
            if pairs
                .iter()
                .any(|&(a, b)| a >= lattice.cv_count() || b >= lattice.cv_count() || a == b)
            {
                return Err(Error::field(
                    "scene",
                    field("pairs"),
                    "pairs must join two different existing CVs",
                ));
            }
            let drive = match (&m.follow, m.frequency) {
                (Some(bone), None) => {
                    let spec = skeleton.ok_or_else(|| {
                        Error::field("scene", field("follow"), "the scene has no [skeleton]")
                    })?;
                    let index = spec.skeleton.find(bone).ok_or_else(|| {
                        Error::field("scene", field("follow"), format!("no bone `{bone}`"))
                    })?;
                    MuscleDrive::Keys(bend_keys(&spec.skeleton, index, duration))
                }
                (None, Some(frequency)) => MuscleDrive::Sine {
                    frequency,
                    phase: m.phase,
                },
                _ => {
                    return Err(Error::field(
                        "scene",
                        field("frequency"),
                        "give either `frequency` (a sine) or `follow` (a bone)",
                    ));
                }
            };
            world.muscles.push(Muscle {
                pairs,
                amplitude: m.amplitude,
                drive,
                ks: m.ks,
                kd: m.kd,
            });
        }
        if s.proxies > 0 {
            world.proxies = Some(proxies(lattice, mesh, s.proxies));
        }
        Ok((config, world))
    }

    /// The camera for an image of width/height `aspect`.
    pub fn camera(&self, aspect: f32) -> Camera {
        let bounds = self.mesh.bounds();
        match self.camera {
            CameraSpec::Demo => Camera::demo(),
            CameraSpec::Fit => Camera::fit(&bounds, aspect),
            CameraSpec::ThreeQuarter => Camera::three_quarter(&self.mesh.positions, aspect),
            CameraSpec::Auto => Camera::auto(&self.mesh.positions, aspect).0,
            CameraSpec::LookAt {
                eye,
                target,
                up,
                fov,
            } => Camera::look_at(eye, target, up, fov),
        }
    }

    /// A fresh simulation of this scene, if it has one.
    pub fn new_simulation(&self) -> Result<Option<sim::Simulation>> {
        self.simulation
            .as_ref()
            .map(|(config, world)| {
                sim::Simulation::new(&self.lattice, config.clone(), world.clone())
            })
            .transpose()
    }

    /// The floor and world box, drawn every frame.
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

fn camera_of(source: &str, c: &file::CameraSection) -> Result<CameraSpec> {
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

/// `replacement` loaded and fitted into the place of the scene's own model `original`.
fn replace_model(
    original: &crate::mesh::LoadedMesh,
    replacement: &Path,
) -> Result<crate::mesh::LoadedMesh> {
    let mut model = assets::load_model(replacement)?;
    let placement = assets::fit_into_place(&mut model, &original.lattice_points())?;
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

/// Resolves the `[skeleton]` section: bones by name, keys, the lattice bone.
fn skeleton_of(section: &file::SkeletonSection) -> Result<SkeletonSpec> {
    let mut bones: Vec<Bone> = Vec::with_capacity(section.bones.len());
    for b in &section.bones {
        let parent = match &b.parent {
            Some(name) => Some(bones.iter().position(|p| &p.name == name).ok_or_else(|| {
                Error::field(
                    "scene",
                    format!("skeleton.bone.{}.parent", b.name),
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
    for key in &section.keys {
        let bone = skeleton.find(&key.bone).ok_or_else(|| {
            Error::field(
                "scene",
                "skeleton.key.bone",
                format!("no bone `{}`", key.bone),
            )
        })?;
        if !key.rotate.iter().all(|a| a.is_finite()) {
            return Err(Error::field(
                "scene",
                format!("skeleton.key.{}.rotate", key.bone),
                "angles must be finite",
            ));
        }
        skeleton.add_key(
            bone,
            BoneKey {
                time: key.time,
                rotation: euler_degrees(key.rotate),
            },
        )?;
    }
    let lattice_bone = skeleton.find(&section.lattice_bone).ok_or_else(|| {
        Error::field(
            "scene",
            "skeleton.lattice_bone",
            format!("no bone `{}`", section.lattice_bone),
        )
    })?;
    let longest = skeleton
        .bones
        .iter()
        .map(|b| (b.tail - b.head).length())
        .fold(0.0, f64::max);
    Ok(SkeletonSpec {
        skeleton,
        lattice_bone,
        blend: section.blend.unwrap_or(0.1 * longest),
        joints: section.joints,
        draw: section.draw,
    })
}

/// Pairs of selected CVs that are neighbours along `axis` (i, j or k one apart).
fn neighbour_pairs(lattice: &Lattice, chosen: &[usize], axis: file::Axis) -> Vec<(usize, usize)> {
    let step = match axis {
        file::Axis::X => [1, 0, 0],
        file::Axis::Y => [0, 1, 0],
        file::Axis::Z => [0, 0, 1],
    };
    let mut pairs = Vec::new();
    for &a in chosen {
        let [i, j, k] = lattice.ijk(a);
        let [ni, nj, nk] = [i + step[0], j + step[1], k + step[2]];
        if ni < lattice.dims[0] && nj < lattice.dims[1] && nk < lattice.dims[2] {
            let b = lattice.index(ni, nj, nk);
            if chosen.contains(&b) {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// A bone's bend as a muscle activation, (1 − cos θ)/2, sampled every 1/240 s over `duration`.
fn bend_keys(skeleton: &Skeleton, bone: usize, duration: f64) -> Vec<(f64, f64)> {
    let steps = ((duration * 240.0).ceil() as usize).clamp(1, 1_000_000);
    (0..=steps)
        .map(|s| {
            let t = duration * s as f64 / steps as f64;
            (t, 0.5 * (1.0 - skeleton.bend(bone, t).cos()))
        })
        .collect()
}

/// The mass of a rock of `radius` and `density`.
fn rock_mass(radius: f64, density: f64) -> f64 {
    density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
}

/// Deterministic meteors of a storm (a 64-bit LCG from the seed).
fn storm_meteors(storm: &file::StormEvent) -> Vec<Meteor> {
    let mut state = storm
        .seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(1);
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..storm.count)
        .map(|_| {
            let time = storm.start + (storm.end - storm.start) * next();
            let radius = storm.radius[0] + (storm.radius[1] - storm.radius[0]) * next();
            let aim = DVec3::from(storm.target)
                + DVec3::new(
                    (next() * 2.0 - 1.0) * storm.spread[0],
                    0.0,
                    (next() * 2.0 - 1.0) * storm.spread[1],
                );
            // Up to 40 degrees off vertical, any heading.
            let tilt = next() * 40f64.to_radians();
            let heading = next() * std::f64::consts::TAU;
            let direction = DVec3::new(
                tilt.sin() * heading.cos(),
                tilt.cos(),
                tilt.sin() * heading.sin(),
            );
            let start = aim + direction * storm.height;
            Meteor {
                spawn_time: time,
                start,
                velocity: -direction * storm.speed,
                radius,
                mass: rock_mass(radius, storm.density),
                restitution: storm.restitution,
            }
        })
        .collect()
}

/// `count` mesh vertices spread evenly through the vertex list, with their FFD weights.
fn proxies(lattice: &Lattice, mesh: &Mesh, count: usize) -> Proxies {
    let n = mesh.vertex_count();
    let step = (n / count.max(1)).max(1);
    let rest: Vec<DVec3> = (0..n)
        .step_by(step)
        .take(count)
        .map(|i| mesh.positions[i].as_dvec3())
        .collect();
    let mut weights = vec![0.0; rest.len() * lattice.cv_count()];
    for (p, w) in rest
        .iter()
        .zip(weights.chunks_exact_mut(lattice.cv_count()))
    {
        lattice.weights(*p, w);
    }
    Proxies { rest, weights }
}

/// See [`Scene::check_frame`].
fn check_frame_time(option: &str, shown: usize, frame: usize, fps: f64) -> Result<()> {
    let seconds = frame as f64 / fps;
    if seconds > MAX_SCENE_SECONDS {
        return Err(Error::Invalid(format!(
            "{option} {shown}: at {fps} fps that runs {seconds:.0} s into the scene; crusher \
             simulates at most {MAX_SCENE_SECONDS} s"
        )));
    }
    Ok(())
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

    #[test]
    fn storms_are_deterministic() {
        let storm = file::StormEvent {
            count: 5,
            seed: 3,
            start: 0.0,
            end: 2.0,
            radius: [0.5, 1.0],
            target: [0.0, 0.0, 0.0],
            spread: [2.0, 2.0],
            height: 10.0,
            speed: 5.0,
            density: 1.0,
            restitution: 0.3,
        };
        let a = storm_meteors(&storm);
        assert_eq!(a, storm_meteors(&storm));
        assert!(
            a.iter()
                .all(|m| (0.0..=2.0).contains(&m.spawn_time) && m.start.y > 7.0)
        );
    }
}
