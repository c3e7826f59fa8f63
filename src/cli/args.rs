//! The argument types several subcommands share: image sizes and triples, the camera, light and
//! style options, the blend options and the player overrides they make, and the PNG path check.
//! Below every subcommand, which need only it (and `cli::session`).

use std::path::Path;
use std::str::FromStr;

use clap::{Args, ValueEnum};
use glam::Vec3;

use crate::shade::ShadeTable;
use crate::view::{Camera, Light, Style, View};
use crate::{Error, Result, output};

/// An image size, `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Pixels across.
    pub width: u32,
    /// Pixels down.
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| format!("`{v}` in `{s}` is not a whole number"))
        };
        let size = Size {
            width: parse(w)?,
            height: parse(h)?,
        };
        if size.width == 0 || size.height == 0 {
            return Err(format!("`{s}` is empty: both sides must be at least 1"));
        }
        Ok(size)
    }
}

/// Three comma-separated numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triple(pub Vec3);

impl FromStr for Triple {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let parts: Vec<&str> = s.split(',').collect();
        if parts.len() != 3 {
            return Err(format!("`{s}` is not three comma-separated numbers X,Y,Z"));
        }
        let mut v = [0.0f32; 3];
        for (slot, part) in v.iter_mut().zip(&parts) {
            *slot = part
                .trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{part}` in `{s}` is not a finite number"))?;
        }
        Ok(Triple(Vec3::from(v)))
    }
}

/// Which camera frames the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraChoice {
    /// The demo's camera if it frames the model well, else `three-quarter`.
    Auto,
    /// Lander's demo camera exactly (right for the demo car and the taxicab).
    Demo,
    /// The demo's view direction, moved to fit the model's bounds.
    Fit,
    /// A three-quarter view from above, as close as frames the model.
    ThreeQuarter,
}

/// Camera and light options. Each is `None` unless given: a scene keeps its own camera and
/// light except where one is given.
#[derive(Debug, Clone, Args)]
pub struct CameraArgs {
    /// Camera placement (default auto); --eye/--target override it with a look-at camera.
    #[arg(long, value_enum)]
    pub camera: Option<CameraChoice>,
    /// Eye position X,Y,Z for a look-at camera.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub eye: Option<Triple>,
    /// Point looked at (default: the model's centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub target: Option<Triple>,
    /// Up direction for a look-at camera (default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub up: Option<Triple>,
    /// Vertical field of view in degrees for a look-at camera (default 60).
    #[arg(long, allow_hyphen_values = true)]
    pub fov: Option<f32>,
    /// Direction towards the light in eye space (default the demo's, 0,0.8,0.3).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub light: Option<Triple>,
}

impl CameraArgs {
    /// The look-at camera `--eye` asks for, checked, looking at `centre` unless `--target`
    /// says; `None` without `--eye`. `--target`, `--up` and `--fov` without `--eye` are refused
    /// (they would mean nothing), as is `--camera` with it.
    fn look_at(&self, centre: Vec3) -> Result<Option<(Vec3, Vec3, Vec3, f32)>> {
        let Some(eye) = self.eye else {
            let lonely = [
                (self.target.is_some(), "--target"),
                (self.up.is_some(), "--up"),
                (self.fov.is_some(), "--fov"),
            ];
            if let Some((_, option)) = lonely.iter().find(|(given, _)| *given) {
                return Err(Error::Invalid(format!(
                    "{option} places a look-at camera: give --eye too"
                )));
            }
            return Ok(None);
        };
        if self.camera.is_some() {
            return Err(Error::Invalid(
                "--camera and --eye both place the camera: give one".into(),
            ));
        }
        let fov = self.fov.unwrap_or(60.0);
        if !(1.0..=179.0).contains(&fov) {
            return Err(Error::Invalid(format!(
                "--fov {fov} is outside 1..=179 degrees"
            )));
        }
        let target = self.target.map_or(centre, |t| t.0);
        let up = self.up.map_or(Vec3::Y, |u| u.0);
        if (target - eye.0).length() < 1e-6 {
            return Err(Error::Invalid(
                "--eye and --target are the same point".into(),
            ));
        }
        if up.length() < 1e-9 {
            return Err(Error::Invalid("--up must not be the zero vector".into()));
        }
        if (target - eye.0).cross(up).length() < 1e-9 {
            return Err(Error::Invalid(
                "--up is parallel to the view direction".into(),
            ));
        }
        Ok(Some((eye.0, target, up, fov)))
    }

    /// The light `--light` asks for, if given.
    fn given_light(&self) -> Result<Option<Light>> {
        self.light
            .map(|l| {
                Light::new(l.0)
                    .ok_or_else(|| Error::Invalid("--light must not be the zero vector".into()))
            })
            .transpose()
    }

    /// The view for a model with vertices `points` in an image of `aspect`.
    pub fn view(&self, points: &[Vec3], aspect: f32) -> Result<View> {
        let bounds =
            &crate::mesh::Bounds::of(points.iter().copied()).unwrap_or(crate::mesh::Bounds {
                min: Vec3::ZERO,
                max: Vec3::ZERO,
            });
        let light = self.given_light()?.unwrap_or_else(Light::demo);
        let camera = match self.look_at(bounds.center())? {
            Some((eye, target, up, fov)) => Camera::look_at(eye, target, up, fov),
            None => match self.camera.unwrap_or(CameraChoice::Auto) {
                CameraChoice::Demo => Camera::demo(),
                CameraChoice::Fit => {
                    let camera = Camera::fit(bounds, aspect);
                    if let Some(axis) = camera.sees_edge_on(bounds) {
                        log::warn!(
                            "--camera fit looks along the model's flat plane (it has no extent \
                             along {}) and sees it edge-on: nothing to draw; --camera \
                             three-quarter or auto sees it",
                            ["x", "y", "z"][axis]
                        );
                    }
                    camera
                }
                CameraChoice::ThreeQuarter => Camera::three_quarter(points, aspect),
                CameraChoice::Auto => {
                    let (camera, is_demo) = Camera::auto(points, aspect);
                    log::debug!(
                        "camera: {}",
                        if is_demo {
                            "the demo's"
                        } else {
                            "fitted to the model"
                        }
                    );
                    camera
                }
            },
        };
        Ok(View { camera, light })
    }

    /// `scene` with the camera and light that were given in place of its own.
    pub fn apply_to(&self, scene: &mut crate::scene::Scene) -> Result<()> {
        use crate::scene::CameraSpec;
        let centre = crate::mesh::Bounds::of(scene.mesh.positions.iter().copied())
            .map_or(Vec3::ZERO, |b| b.center());
        if let Some((eye, target, up, fov)) = self.look_at(centre)? {
            scene.camera = CameraSpec::LookAt {
                eye,
                target,
                up,
                fov,
            };
        } else if let Some(choice) = self.camera {
            scene.camera = match choice {
                CameraChoice::Auto => CameraSpec::Auto,
                CameraChoice::Demo => CameraSpec::Demo,
                CameraChoice::Fit => CameraSpec::Fit,
                CameraChoice::ThreeQuarter => CameraSpec::ThreeQuarter,
            };
        }
        if let Some(light) = self.given_light()? {
            scene.light = light;
        }
        Ok(())
    }
}

/// How the image looks. Each is `None` unless given: a scene keeps its own look except where
/// one is given.
#[derive(Debug, Clone, Args)]
pub struct StyleArgs {
    /// Shade table: twoshad (default), default, oneshad, flat, gradient, builtin, or a .shd file.
    #[arg(long, value_parser = ShadeTable::from_name_or_file)]
    pub shade: Option<ShadeTable>,
    /// Outline width in pixels (default 2; 0 turns outlines off).
    #[arg(long, allow_hyphen_values = true)]
    pub outline_width: Option<f32>,
    /// Outline colour R,G,B in 0..1 (default 0,0,0).
    #[arg(long, value_name = "R,G,B")]
    pub outline_color: Option<Triple>,
    /// Background colour R,G,B in 0..1 (default 0.62,0.76,0.88).
    #[arg(long, value_name = "R,G,B")]
    pub background: Option<Triple>,
    /// Samples per pixel (1, 2, 4 or 8; default 4) for antialiasing.
    #[arg(long)]
    pub samples: Option<u32>,
}

/// Samples per pixel where neither the command line nor a scene says.
pub const DEFAULT_SAMPLES: u32 = 4;

impl StyleArgs {
    /// The default style with the options given, checked.
    pub fn style(&self) -> Result<Style> {
        self.style_over(Style::default())
    }

    /// `base` with the options given in place of its own, checked.
    pub fn style_over(&self, base: Style) -> Result<Style> {
        let mut style = base;
        if let Some(width) = self.outline_width {
            if !(0.0..=64.0).contains(&width) {
                return Err(Error::Invalid(format!(
                    "--outline-width {width} is outside 0..=64 pixels"
                )));
            }
            style.outline_width_px = width;
        }
        let unit = |name: &str, c: Triple| -> Result<[f32; 3]> {
            if c.0.cmplt(Vec3::ZERO).any() || c.0.cmpgt(Vec3::ONE).any() {
                return Err(Error::Invalid(format!(
                    "{name} components must be within 0..1"
                )));
            }
            Ok(c.0.to_array())
        };
        if let Some(shade) = &self.shade {
            style.shade = *shade;
        }
        if let Some(color) = self.background {
            style.background = unit("--background", color)?;
        }
        if let Some(color) = self.outline_color {
            style.outline_color = unit("--outline-color", color)?;
        }
        Ok(style)
    }
}

/// How the deformable mesh is blended on the GPU.
#[derive(Debug, Clone, Args)]
pub struct BlendArgs {
    /// Blend mode: top4, top8, top4-cont, top8-cont, full64, exact, cpu, or joints (scenes with a
    /// skeleton: the lattice deforms the joints).
    #[arg(long, value_name = "MODE")]
    pub blend: Option<crate::ffd::BlendMode>,
    /// Normals: rest (the article), blended (skinning), recompute (face normals after
    /// deformation) or jacobian (exact; exact and cpu modes).
    #[arg(long, value_name = "MODE", value_parser = parse_normal_mode)]
    pub normals: Option<crate::ffd::NormalMode>,
    /// Deform once in a compute pre-pass shared by the toon and outline passes.
    #[arg(long)]
    pub prepass: bool,
    /// Where full64 keeps its 64 weights: auto, attributes (16 vertex attributes) or storage
    /// (a storage buffer).
    #[arg(long, value_name = "PATH", default_value_t = crate::ffd::FullPath::Auto)]
    pub full64_path: crate::ffd::FullPath,
    /// Draw a scene's objects that share a model as instances of one mesh (on), each as a mesh
    /// of its own (off), or as the device is best at (auto: instanced on a GPU, not on a CPU
    /// device).
    #[arg(long, value_enum, default_value_t = crate::player::Instancing::Auto)]
    pub instancing: crate::player::Instancing,
}

pub(crate) fn parse_normal_mode(name: &str) -> std::result::Result<crate::ffd::NormalMode, String> {
    crate::ffd::NormalMode::parse(name).map_err(|e| e.to_string())
}

/// The player overrides a command's `--size` and blend options ask for (the scene's own
/// settings where no blend option was given).
pub(crate) fn player_overrides(
    size: Option<Size>,
    blend: &BlendArgs,
) -> Result<crate::player::PlayerOverrides> {
    Ok(crate::player::PlayerOverrides {
        size: size.map(|s| [s.width, s.height]),
        settings: if blend.given() {
            Some(blend.settings()?)
        } else {
            None
        },
        instancing: blend.instancing,
        ..crate::player::PlayerOverrides::default()
    })
}

impl BlendArgs {
    /// Whether any blend option was given.
    #[must_use]
    pub fn given(&self) -> bool {
        self.blend.is_some()
            || self.normals.is_some()
            || self.prepass
            || self.full64_path != crate::ffd::FullPath::Auto
    }

    /// The settings, checked.
    pub fn settings(&self) -> Result<crate::ffd::DeformSettings> {
        let settings = crate::ffd::DeformSettings {
            blend: self.blend.unwrap_or(crate::ffd::BlendMode::TOP4),
            normals: self.normals.unwrap_or_default(),
            prepass: self.prepass,
            full_path: self.full64_path,
            capture: false,
        };
        settings.check()?;
        Ok(settings)
    }
}

/// Rejects an output path that cannot be a PNG before any work is done.
pub fn check_png_path(path: &Path) -> Result<()> {
    check_output_extension(path, "png")
}

/// Rejects an output path that does not end in `.{extension}` (any case), and makes its folder.
pub(super) fn check_output_extension(path: &Path, extension: &str) -> Result<()> {
    let matches = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(extension));
    if !matches {
        return Err(Error::Invalid(format!(
            "output `{}` must end in .{extension}",
            path.display()
        )));
    }
    output::ensure_parent(path)
}
