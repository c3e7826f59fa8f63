//! The scene file format (TOML), as written. See `assets/scenes/example.toml` for a commented
//! example of every field; [`super::Scene::load`] turns a file into a runnable scene.
//!
//! Unknown fields are errors, and every error names the file, its line and the field
//! (`meteor-storm.toml:12: `simulation.integrator`: unknown variant ...`).

use serde::{Deserialize, Serialize};

use super::cv_selector::CvSelector;
use super::field_lines::{line_at, line_of};
use crate::ffd::OutsidePolicy;
use crate::ffd::file::{Alignment, BoxSpec, Preset};
use crate::sim::{CollisionMode, Friction, Integrator, Plasticity, Sleep, Topology};
use crate::{Error, Result};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: Option<String>,
    pub description: Option<String>,
    /// OBJ path (relative to the scene file, then on `CRUSHER_MODEL_PATH`) or a built-in model
    /// (`builtin:lander-car`); see [`crate::assets::find_model`]. Required unless the scene
    /// lists `[[object]]`s, each with its own (then it must be absent).
    #[serde(default)]
    pub model: Option<String>,
    /// The objects of a scene of many (`[[object]]`); empty: the scene is one object, `model`.
    #[serde(default, rename = "object")]
    pub objects: Vec<ObjectSection>,
    #[serde(default)]
    pub lattice: LatticeSection,
    #[serde(default)]
    pub simulation: SimulationSection,
    #[serde(default)]
    pub world: WorldSection,
    #[serde(default, rename = "plane")]
    pub planes: Vec<PlaneSection>,
    #[serde(default, rename = "event")]
    pub events: Vec<Event>,
    #[serde(default, rename = "muscle")]
    pub muscles: Vec<MuscleSection>,
    /// A skeleton whose bone the lattice rides (see `crate::skeleton::layer`).
    pub skeleton: Option<SkeletonSection>,
    #[serde(default)]
    pub camera: CameraSection,
    #[serde(default)]
    pub light: LightSection,
    #[serde(default)]
    pub render: RenderSection,
    #[serde(default)]
    pub animation: AnimationSection,
}

/// One `[[object]]` of a scene of many: its model, where it is placed, and what of the scene's
/// `[lattice]` and `[simulation]` it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSection {
    /// Shown in reports, exports and the viewer (default `objectN`, N its index).
    pub name: Option<String>,
    /// Like the scene's `model`.
    pub model: String,
    /// Where the centre of the model's rest box goes (default: where the model has it).
    pub position: Option<[f64; 3]>,
    /// Degrees about x, then y, then z, about the rest box's centre.
    #[serde(default)]
    pub rotation: [f64; 3],
    /// Uniform scale about the rest box's centre.
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// A move after the placement, not read from files: where `crusher profile --objects`
    /// puts a copy in its grid cell.
    #[serde(skip)]
    pub offset: [f64; 3],
    /// Fields of the scene's `[lattice]` this object sets otherwise (the box is the model's,
    /// before placing: the lattice is placed with it).
    #[serde(default)]
    pub lattice: LatticeSection,
    /// Fields of the scene's `[simulation]` this object sets otherwise (mass, ks, kd, ...).
    #[serde(default)]
    pub simulation: toml::Table,
}

fn default_scale() -> f64 {
    1.0
}

impl LatticeSection {
    /// This section with the fields `over` sets taken from it.
    #[must_use]
    pub fn overridden_by(&self, over: &LatticeSection) -> LatticeSection {
        LatticeSection {
            preset: over.preset.or(self.preset),
            dims: over.dims.or(self.dims),
            bounds: over.bounds.clone().or_else(|| self.bounds.clone()),
            padding: over.padding.or(self.padding),
            align: over.align.or(self.align),
            outside: over.outside.or(self.outside),
            basis: over.basis.or(self.basis),
            strength: over.strength.or(self.strength),
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeSection {
    pub preset: Option<Preset>,
    pub dims: Option<[usize; 3]>,
    #[serde(rename = "box")]
    pub bounds: Option<BoxSpec>,
    pub padding: Option<f64>,
    pub align: Option<Alignment>,
    pub outside: Option<OutsidePolicy>,
    pub basis: Option<crate::ffd::file::BasisSpec>,
    pub strength: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSection {
    pub enabled: bool,
    pub integrator: Integrator,
    pub springs: Topology,
    pub ks: f64,
    pub kd: f64,
    pub mass: f64,
    pub gravity: [f64; 3],
    pub damping: f64,
    pub friction: Friction,
    pub collision: CollisionMode,
    pub shape_matching: f64,
    pub plasticity: Option<Plasticity>,
    pub max_step: f64,
    pub substeps: Option<usize>,
    /// Mesh points that collide and push back onto the CVs (0 = off).
    pub proxies: usize,
    /// In a scene of several `[[object]]`s: spheres spread over the mesh that the other
    /// objects' spheres collide with (0: the others pass through this one).
    pub contact_points: usize,
    /// In a scene of several `[[object]]`s: when an object falls asleep (refused in a scene of
    /// one, whose object never sleeps).
    pub sleep: Option<Sleep>,
}

impl Default for SimulationSection {
    fn default() -> Self {
        let d = crate::sim::SimConfig::default();
        Self {
            enabled: true,
            integrator: d.integrator,
            springs: d.topology,
            ks: d.ks,
            kd: d.kd,
            mass: d.mass,
            gravity: d.gravity.to_array(),
            damping: d.damping,
            friction: d.friction,
            collision: d.collision,
            shape_matching: d.shape_matching,
            plasticity: d.plasticity,
            max_step: d.max_step,
            substeps: d.substeps,
            proxies: 0,
            contact_points: 160,
            sleep: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSection {
    /// The demo's world: a floor and four walls this far apart, centred at the origin.
    pub size: Option<f64>,
    /// Or just a floor at this height.
    pub floor: Option<f64>,
    pub restitution: f64,
    pub friction: f64,
    /// Restitution of CV contacts with meteors and the anvil.
    pub object_restitution: f64,
    pub draw_floor: bool,
    pub draw_box: bool,
    pub floor_color: [f32; 3],
    pub box_color: [f32; 3],
}

impl Default for WorldSection {
    fn default() -> Self {
        Self {
            size: None,
            floor: None,
            restitution: 0.6,
            friction: 0.3,
            object_restitution: 0.2,
            draw_floor: true,
            draw_box: false,
            floor_color: [0.0, 0.0, 0.5],
            box_color: [1.0, 1.0, 1.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSection {
    pub normal: [f64; 3],
    pub offset: f64,
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    #[serde(default)]
    pub friction: f64,
}

fn default_restitution() -> f64 {
    0.6
}

/// A timed or scripted happening.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Event {
    /// Pull CVs with zero-length springs towards targets moving along `keys`
    /// ([time, dx, dy, dz] offsets from where each CV is when the drag starts).
    Drag(DragEvent),
    /// Add `velocity` to CVs at `time`.
    Impulse(ImpulseEvent),
    /// Hold CVs still from `from` until `until`.
    Pin(PinEvent),
    /// A sphere thrown at `time` from `position` with `velocity`.
    Meteor(MeteorEvent),
    /// `count` meteors at random (seeded) times, places and angles, aimed around `target`.
    Storm(StormEvent),
    /// A box (drawn as an anvil) dropped at `time` from `position` (its centre) until its bottom
    /// reaches `stop`.
    Anvil(AnvilEvent),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragEvent {
    #[serde(default)]
    pub cvs: CvSelector,
    /// The demo's drag spring: Ks 8.8, zero rest length, no damping.
    #[serde(default = "default_drag_ks")]
    pub ks: f64,
    pub keys: Vec<[f64; 4]>,
}

fn default_drag_ks() -> f64 {
    8.8
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpulseEvent {
    pub time: f64,
    #[serde(default)]
    pub cvs: CvSelector,
    pub velocity: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinEvent {
    pub cvs: CvSelector,
    #[serde(default)]
    pub from: f64,
    pub until: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeteorEvent {
    pub time: f64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub radius: f64,
    /// Default: a rock of density 1 (4/3 π r³).
    pub mass: Option<f64>,
    #[serde(default = "default_object_restitution")]
    pub restitution: f64,
}

fn default_object_restitution() -> f64 {
    0.3
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StormEvent {
    pub count: usize,
    #[serde(default)]
    pub seed: u64,
    pub start: f64,
    pub end: f64,
    /// Smallest and largest radius.
    pub radius: [f64; 2],
    /// Where the meteors are aimed (a random point within `spread` of it on x and z).
    pub target: [f64; 3],
    pub spread: [f64; 2],
    /// Height above the target they start from, and their speed.
    pub height: f64,
    pub speed: f64,
    /// Mass per unit volume of the rocks.
    #[serde(default = "default_density")]
    pub density: f64,
    #[serde(default = "default_object_restitution")]
    pub restitution: f64,
}

fn default_density() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnvilEvent {
    pub time: f64,
    pub position: [f64; 3],
    pub size: [f64; 3],
    pub stop: f64,
    #[serde(default)]
    pub restitution: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleSection {
    /// CV pairs, each a new active spring; or `cvs` (with `along`) instead.
    #[serde(default)]
    pub pairs: Vec<[usize; 2]>,
    /// Every pair of neighbouring selected CVs along the lattice axis `along`.
    pub cvs: Option<CvSelector>,
    pub along: Option<Axis>,
    pub amplitude: f64,
    /// A sine of this many cycles per second, or else `follow`.
    pub frequency: Option<f64>,
    #[serde(default)]
    pub phase: f64,
    /// A skeleton bone: the activation is (1 − cos θ)/2 of its bend θ from rest, so the muscle
    /// works as the joint bends.
    pub follow: Option<String>,
    #[serde(default = "default_muscle_ks")]
    pub ks: f64,
    #[serde(default = "default_muscle_kd")]
    pub kd: f64,
}

fn default_muscle_ks() -> f64 {
    200.0
}

fn default_muscle_kd() -> f64 {
    1.0
}

/// A lattice axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkeletonSection {
    /// The bone the lattice rides; its box is fitted around that bone's vertices unless
    /// `[lattice] box` gives one. Required with `bone`s; for a glTF model's own skeleton, a
    /// joint's name (`nodeN` for an unnamed one), by default the joint that owns most vertices.
    pub lattice_bone: Option<String>,
    /// For a glTF model: the animation that plays, by name or index (default the first).
    pub animation: Option<AnimationChoice>,
    /// The skin's blend distance across joints, in model units (default: a tenth of the
    /// longest bone).
    pub blend: Option<f64>,
    /// Inner joints of the lattice bone for the `joints` blend mode.
    #[serde(default = "default_joints")]
    pub joints: usize,
    /// Draw the bones as lines.
    #[serde(default = "default_true")]
    pub draw: bool,
    /// The bones (none for a glTF model, whose skeleton is its own).
    #[serde(default, rename = "bone")]
    pub bones: Vec<BoneSection>,
    #[serde(default, rename = "key")]
    pub keys: Vec<KeySection>,
}

/// An animation named or numbered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AnimationChoice {
    /// By its index in the file.
    Index(usize),
    /// By its name.
    Name(String),
}

impl AnimationChoice {
    /// As the glTF loader takes it.
    pub fn as_text(&self) -> String {
        match self {
            Self::Index(i) => i.to_string(),
            Self::Name(n) => n.clone(),
        }
    }
}

fn default_joints() -> usize {
    8
}

fn default_true() -> bool {
    true
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoneSection {
    pub name: String,
    /// A bone listed before this one.
    pub parent: Option<String>,
    /// The joint it turns about, at rest, in model space.
    pub head: [f64; 3],
    pub tail: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeySection {
    pub bone: String,
    pub time: f64,
    /// Euler angles in degrees about x, then y, then z, relative to the parent.
    pub rotate: [f64; 3],
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// `demo` (Lander's camera), `fit` (the demo's direction, framing the model) or `auto`.
    pub preset: Option<String>,
    pub eye: Option<[f32; 3]>,
    pub target: Option<[f32; 3]>,
    pub up: Option<[f32; 3]>,
    pub fov: Option<f32>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSection {
    /// Towards the light, in eye space (the demo's is [0, 0.8, 0.3]).
    pub direction: Option<[f32; 3]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSection {
    pub shade: String,
    pub outline: f32,
    pub outline_color: [f32; 3],
    pub background: [f32; 3],
    pub blend: String,
    pub normals: String,
    pub prepass: bool,
    pub size: [u32; 2],
    pub samples: u32,
    /// Draw the lattice's springs (cyan) and CVs (magenta) as the demo does.
    pub lattice: bool,
}

impl Default for RenderSection {
    fn default() -> Self {
        Self {
            shade: "twoshad".into(),
            outline: 2.0,
            outline_color: [0.0, 0.0, 0.0],
            background: crate::view::DEFAULT_BACKGROUND,
            blend: "top4".into(),
            normals: "rest".into(),
            prepass: false,
            size: [640, 480],
            samples: 4,
            lattice: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnimationSection {
    pub frames: usize,
    pub fps: f64,
}

impl Default for AnimationSection {
    fn default() -> Self {
        Self {
            frames: 120,
            fps: 30.0,
        }
    }
}

impl SceneFile {
    /// Parses TOML `text`; `source` names it in errors.
    pub fn parse(source: &str, text: &str) -> Result<Self> {
        let deserializer =
            toml::Deserializer::parse(text).map_err(|e| toml_error(source, text, &e, None))?;
        let file: Self = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let path = e.path().to_string();
            toml_error(source, text, e.inner(), Some(path))
        })?;
        let at = |field: &str| match line_of(text, field) {
            Some(line) => format!("{source}:{line}"),
            None => source.to_string(),
        };
        match (&file.model, file.objects.is_empty()) {
            (None, true) => Err(Error::field(
                at("model"),
                "model",
                "missing: name the scene's model, or list its objects as [[object]]s",
            )),
            (Some(_), false) => Err(Error::field(
                at("model"),
                "model",
                "a scene of [[object]]s names each object's model: remove this one",
            )),
            _ => Ok(file),
        }
    }

    /// The scene's simulation section with the fields of `overrides` (an object's
    /// `[object.simulation]`) set otherwise; `field` names the table in errors.
    pub fn simulation_with(
        &self,
        overrides: &toml::Table,
        field: &str,
    ) -> Result<SimulationSection> {
        if overrides.is_empty() {
            return Ok(self.simulation.clone());
        }
        let mut table = toml::Table::try_from(&self.simulation)
            .map_err(|e| Error::field("scene", field, e.to_string()))?;
        table.extend(overrides.iter().map(|(k, v)| (k.clone(), v.clone())));
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let path = e.path().to_string();
            let field = if path == "." {
                field.to_string()
            } else {
                format!("{field}.{path}")
            };
            Error::field("scene", field, e.inner().to_string().replace('\n', " "))
        })
    }
}

/// One line: `source:line: `field`: message`. The line is that of the key or table the field
/// path names where it is in the text (serde's own span points elsewhere for a field missing
/// from the second `[[event]]`: at the first), else the parser's.
fn toml_error(source: &str, text: &str, error: &toml::de::Error, path: Option<String>) -> Error {
    let line = path
        .as_deref()
        .and_then(|p| line_of(text, p))
        .or_else(|| error.span().map(|span| line_at(text, span.start)))
        .unwrap_or(0);
    let location = if line > 0 {
        format!("{source}:{line}")
    } else {
        source.to_string()
    };
    let message = error.message().replace('\n', " ");
    match path.filter(|p| p != ".") {
        Some(path) => Error::field(location, path, message),
        None => Error::Invalid(format!("{location}: {message}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_scene_takes_defaults() {
        let scene = SceneFile::parse("s.toml", "model = \"builtin:taxi\"\n").unwrap();
        assert_eq!(scene.model.as_deref(), Some("builtin:taxi"));
        assert!(scene.simulation.enabled);
        assert_eq!(scene.animation.frames, 120);
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let cases = [
            (
                "model = \"x\"\n[simulation]\nintegrator = \"rk5\"\n",
                "s.toml:3",
                "simulation.integrator",
            ),
            ("model = \"x\"\nspeed = 3\n", "s.toml", "speed"),
            (
                "model = \"x\"\n[render]\nsize = [1, \"a\"]\n",
                "s.toml:3",
                "render.size",
            ),
            (
                "model = \"x\"\n[[event]]\nkind = \"teleport\"\n",
                "s.toml",
                "event",
            ),
            ("model = [\n", "s.toml", ""),
            ("[simulation]\nks = 1.0\n", "s.toml", "model"),
        ];
        for (text, location, field) in cases {
            let error = SceneFile::parse("s.toml", text).unwrap_err().to_string();
            assert!(
                error.contains(location) && error.contains(field),
                "{text:?}: {error}"
            );
            assert!(!error.contains('\n'), "one line: {error}");
        }
    }

    #[test]
    fn a_field_missing_from_a_later_table_is_reported_at_that_table() {
        let event =
            "[[event]]\nkind = \"meteor\"\ntime = 1.0\nvelocity = [0.0, 0.0, 0.0]\nradius = 1.0\n";
        let text = format!("model = \"x\"\n\n{event}position = [0.0, 0.0, 0.0]\n\n{event}");
        let error = SceneFile::parse("s.toml", &text).unwrap_err().to_string();
        assert!(
            error.starts_with("s.toml:10: `event[1]`: missing field `position`"),
            "{error}"
        );
    }
}
