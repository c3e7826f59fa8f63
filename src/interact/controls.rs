//! The viewer's state machine: what each input does to the camera, the CV grabs and the
//! toggles, with no window and no GPU. The live session feeds it events in order and reads
//! its state and [`Command`]s each frame.
//!
//! Lander's mouse drag (`lander-scene.md`): a left press picks the nearest projected CV if its
//! squared distance is under 50 pixels²; while the button is held the CV is pulled toward a
//! target that starts at the CV and moves 0.03 world units per pixel of drag along the view's
//! x and y, through a zero-rest spring of Ks 8.8. Shift+press picks a second CV and keeps the
//! first; a release with Shift held keeps both, a plain release lets go of all. Right-drag
//! orbits about the model, middle-drag pans, the wheel zooms.

use glam::{DVec3, Mat4, Vec2, Vec3};

use super::input::{Button, Input, Key};
use crate::view::Camera;

/// Squared pixel distance within which a press picks a CV (the demo's 50).
pub const PICK_RADIUS_SQUARED: f32 = 50.0;
/// World units a grab's target moves per pixel of drag (the demo's 0.03).
pub const DRAG_UNITS_PER_PIXEL: f64 = 0.03;
/// Stiffness of the spring that pulls a grabbed CV (the demo's 8.8).
pub const GRAB_KS: f64 = 8.8;
/// CVs held at once (the demo's two).
pub const MAX_GRABS: usize = 2;
/// Degrees of orbit per pixel of right-drag.
const ORBIT_DEGREES_PER_PIXEL: f32 = 0.4;
/// Distance factor per wheel line.
const ZOOM_PER_LINE: f32 = 0.9;

/// A CV held by the mouse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandGrab {
    /// The CV.
    pub cv: usize,
    /// Where the pointer was when it was picked.
    pub pressed_at: Vec2,
    /// Where the CV was when it was picked.
    pub origin: DVec3,
    /// The view's x and y axes in world space when it was picked.
    pub axes: [DVec3; 2],
    /// Where it is pulled to now.
    pub target: DVec3,
}

impl HandGrab {
    /// How far the target has moved from where the CV was picked.
    #[must_use]
    pub fn pull(&self) -> f64 {
        (self.target - self.origin).length()
    }
}

/// What the frame needs to know about the scene to pick and drag.
#[derive(Debug, Clone, Default)]
pub struct PickContext {
    /// Each CV in window pixels (`None` behind the camera).
    pub projected: Vec<Option<Vec2>>,
    /// Each CV in world space.
    pub world: Vec<DVec3>,
    /// The current view's x and y axes in world space.
    pub view_axes: [DVec3; 2],
    /// World units per pixel at the orbit pivot (for panning).
    pub units_per_pixel: f32,
}

/// One-off requests the live session carries out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Advance the simulation by one frame interval (while paused).
    Step,
    /// Restart the simulation from rest.
    Reset,
    /// Move through the blend modes by this many places.
    CycleBlend(i32),
    /// Next debug view.
    CycleView,
    /// Write a screenshot PNG.
    Screenshot,
    /// Write the current lattice as JSON.
    WriteLattice,
    /// Frame the model as it is now (the orbit is reset too).
    Frame,
    /// Draw at a new size.
    Resize(u32, u32),
    /// End the session.
    Quit,
}

/// How far `[` and `]` scale the grab's stiffness: 2^±6 (0.14 to 563 from the demo's 8.8).
pub const GRAB_STIFFNESS_STEPS: i32 = 6;

/// How the user has moved the camera away from the scene's own.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Orbit {
    /// Degrees about the world's y axis through the pivot.
    pub yaw: f32,
    /// Degrees about the view's x axis through the pivot.
    pub pitch: f32,
    /// View-space offset in world units.
    pub pan: Vec2,
    /// Wheel lines turned (positive: closer).
    pub zoom_lines: f32,
}

impl Orbit {
    /// `base` moved by this orbit about `pivot` (world space).
    #[must_use]
    pub fn apply(&self, base: &Camera, pivot: Vec3) -> Camera {
        let view = base.view;
        let pivot_eye = view.transform_point3(pivot);
        let distance = -pivot_eye.z;
        let closer = distance * (1.0 - ZOOM_PER_LINE.powf(self.zoom_lines));
        let yaw = Mat4::from_translation(pivot)
            * Mat4::from_rotation_y(self.yaw.to_radians())
            * Mat4::from_translation(-pivot);
        let pitch = Mat4::from_translation(pivot_eye)
            * Mat4::from_rotation_x(self.pitch.to_radians())
            * Mat4::from_translation(-pivot_eye);
        let shift = Mat4::from_translation(Vec3::new(self.pan.x, self.pan.y, closer));
        Camera {
            view: shift * pitch * view * yaw,
            ..*base
        }
    }

    /// Whether this is the scene's own camera.
    #[must_use]
    pub fn is_identity(&self) -> bool {
        *self == Orbit::default()
    }
}

/// The viewer's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Controls {
    /// The pointer in window pixels.
    pub pointer: Vec2,
    /// CVs held by the mouse, oldest first.
    pub grabs: Vec<HandGrab>,
    /// The camera's offset from the scene's.
    pub orbit: Orbit,
    /// The simulation is paused.
    pub paused: bool,
    /// Draw the lattice (springs and CVs).
    pub show_lattice: bool,
    /// Draw outlines.
    pub outlines: bool,
    /// Gravity on.
    pub gravity: bool,
    /// Friction on.
    pub friction: bool,
    /// Show the vertex-error line.
    pub show_error: bool,
    /// Show the key table.
    pub show_help: bool,
    /// Powers of two the grab's stiffness is scaled by (`[` and `]`).
    pub grab_stiffness_steps: i32,
    left_down: bool,
    orbiting: bool,
    panning: bool,
    last_pointer: Vec2,
}

impl Controls {
    /// The state at start: running, with the scene's lattice drawing.
    #[must_use]
    pub fn new(show_lattice: bool) -> Self {
        Self {
            pointer: Vec2::ZERO,
            grabs: Vec::new(),
            orbit: Orbit::default(),
            paused: false,
            show_lattice,
            outlines: true,
            gravity: true,
            friction: true,
            show_error: false,
            show_help: false,
            grab_stiffness_steps: 0,
            left_down: false,
            orbiting: false,
            panning: false,
            last_pointer: Vec2::ZERO,
        }
    }

    /// The grab springs' stiffness: `base` (the demo's 8.8) scaled by `[` and `]`.
    #[must_use]
    pub fn grab_ks(&self, base: f64) -> f64 {
        base * 2f64.powi(self.grab_stiffness_steps)
    }

    /// Applies one input; returns what the session must do about it.
    pub fn handle(&mut self, input: &Input, scene: &PickContext) -> Option<Command> {
        match *input {
            Input::Move { x, y } => {
                let pointer = Vec2::new(x, y);
                let delta = pointer - self.last_pointer;
                self.pointer = pointer;
                self.last_pointer = pointer;
                if self.left_down
                    && let Some(grab) = self.grabs.last_mut()
                {
                    let drag = pointer - grab.pressed_at;
                    // Screen y grows downward, the view's y upward.
                    grab.target = grab.origin
                        + (grab.axes[0] * drag.x as f64 - grab.axes[1] * drag.y as f64)
                            * DRAG_UNITS_PER_PIXEL;
                }
                if self.orbiting {
                    self.orbit.yaw += delta.x * ORBIT_DEGREES_PER_PIXEL;
                    self.orbit.pitch =
                        (self.orbit.pitch + delta.y * ORBIT_DEGREES_PER_PIXEL).clamp(-89.0, 89.0);
                }
                if self.panning {
                    self.orbit.pan += Vec2::new(delta.x, -delta.y) * scene.units_per_pixel;
                }
                None
            }
            Input::Press { button, shift } => {
                match button {
                    Button::Left => {
                        self.left_down = true;
                        if let Some(cv) = pick(&scene.projected, self.pointer) {
                            let grab = HandGrab {
                                cv,
                                pressed_at: self.pointer,
                                origin: scene.world[cv],
                                axes: scene.view_axes,
                                target: scene.world[cv],
                            };
                            if !shift {
                                self.grabs.clear();
                            }
                            self.grabs.retain(|g| g.cv != cv);
                            if self.grabs.len() == MAX_GRABS {
                                self.grabs.remove(0);
                            }
                            self.grabs.push(grab);
                        } else if !shift {
                            self.grabs.clear();
                        }
                    }
                    Button::Right => self.orbiting = true,
                    Button::Middle => self.panning = true,
                }
                None
            }
            Input::Release { button, shift } => {
                match button {
                    Button::Left => {
                        self.left_down = false;
                        // While paused a released grab stays, so a pull set up at rest acts
                        // on `Space`; the next click elsewhere lets it go.
                        if !shift && !self.paused {
                            self.grabs.clear();
                        }
                    }
                    Button::Right => self.orbiting = false,
                    Button::Middle => self.panning = false,
                }
                None
            }
            Input::Wheel { lines } => {
                self.orbit.zoom_lines = (self.orbit.zoom_lines + lines).clamp(-40.0, 40.0);
                None
            }
            Input::Resize { width, height } => Some(Command::Resize(width, height)),
            Input::Key { key, shift } => self.key(key, shift),
        }
    }

    fn key(&mut self, key: Key, shift: bool) -> Option<Command> {
        let toggle = |flag: &mut bool| {
            *flag = !*flag;
            None
        };
        match key {
            Key::Space => toggle(&mut self.paused),
            Key::N => {
                self.paused = true;
                Some(Command::Step)
            }
            Key::R => {
                self.grabs.clear();
                Some(Command::Reset)
            }
            Key::B => Some(Command::CycleBlend(if shift { -1 } else { 1 })),
            Key::V => Some(Command::CycleView),
            Key::L => toggle(&mut self.show_lattice),
            Key::G => toggle(&mut self.gravity),
            Key::F => toggle(&mut self.friction),
            Key::O => toggle(&mut self.outlines),
            Key::P => Some(Command::Screenshot),
            Key::J => Some(Command::WriteLattice),
            Key::Home => {
                self.orbit = Orbit::default();
                Some(Command::Frame)
            }
            Key::StiffenGrab | Key::SoftenGrab => {
                let by = if key == Key::StiffenGrab { 1 } else { -1 };
                self.grab_stiffness_steps = (self.grab_stiffness_steps + by)
                    .clamp(-GRAB_STIFFNESS_STEPS, GRAB_STIFFNESS_STEPS);
                None
            }
            Key::E => toggle(&mut self.show_error),
            Key::H => toggle(&mut self.show_help),
            Key::Q | Key::Escape => Some(Command::Quit),
        }
    }
}

/// The CV nearest `pointer` among `projected`, if within [`PICK_RADIUS_SQUARED`] (the first
/// of equally near ones).
#[must_use]
pub fn pick(projected: &[Option<Vec2>], pointer: Vec2) -> Option<usize> {
    projected
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p.distance_squared(pointer))))
        .filter(|(_, d)| *d < PICK_RADIUS_SQUARED)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// `point` in window pixels (origin top left) seen by `camera` in a `width` x `height` window,
/// or `None` behind the camera.
#[must_use]
pub fn project(camera: &Camera, point: Vec3, width: u32, height: u32) -> Option<Vec2> {
    let aspect = width as f32 / height as f32;
    let clip = camera.projection(aspect) * camera.view * point.extend(1.0);
    if clip.w <= 1e-6 {
        return None;
    }
    let ndc = clip.truncate() / clip.w;
    // Vulkan's NDC has y down, as window pixels do.
    Some(Vec2::new(
        (ndc.x + 1.0) * 0.5 * width as f32,
        (ndc.y + 1.0) * 0.5 * height as f32,
    ))
}

/// The camera's x and y axes in world space.
#[must_use]
pub fn view_axes(camera: &Camera) -> [DVec3; 2] {
    let inverse = camera.view.inverse();
    [
        inverse.transform_vector3(Vec3::X).normalize().as_dvec3(),
        inverse.transform_vector3(Vec3::Y).normalize().as_dvec3(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn context() -> PickContext {
        PickContext {
            projected: vec![
                Some(Vec2::new(100.0, 100.0)),
                Some(Vec2::new(105.0, 100.0)),
                None,
            ],
            world: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            view_axes: [DVec3::X, DVec3::Y],
            units_per_pixel: 0.01,
        }
    }

    fn at(x: f32, y: f32) -> Input {
        Input::Move { x, y }
    }

    const LEFT: Input = Input::Press {
        button: Button::Left,
        shift: false,
    };
    const UP: Input = Input::Release {
        button: Button::Left,
        shift: false,
    };

    #[test]
    fn picking_takes_the_nearest_cv_within_the_demo_radius() {
        let projected = context().projected;
        assert_eq!(pick(&projected, Vec2::new(101.0, 100.0)), Some(0));
        assert_eq!(pick(&projected, Vec2::new(104.0, 101.0)), Some(1));
        // 7 pixels: 49 < 50 picks, 7.1 pixels does not.
        assert_eq!(pick(&projected, Vec2::new(93.0, 100.0)), Some(0));
        assert_eq!(pick(&projected, Vec2::new(92.9, 100.0)), None);
    }

    #[test]
    fn dragging_moves_the_target_003_units_per_pixel_along_the_view() {
        let scene = context();
        let mut controls = Controls::new(true);
        controls.handle(&at(100.0, 100.0), &scene);
        controls.handle(&LEFT, &scene);
        controls.handle(&at(110.0, 80.0), &scene);
        let grab = controls.grabs[0];
        assert_eq!(grab.cv, 0);
        // 10 pixels right, 20 pixels up.
        assert!((grab.target - DVec3::new(0.3, 0.6, 0.0)).length() < 1e-9);
        controls.handle(&UP, &scene);
        assert!(controls.grabs.is_empty());
    }

    #[test]
    fn a_grab_released_while_paused_stays_until_a_click_elsewhere() {
        let scene = context();
        let mut controls = Controls::new(true);
        controls.paused = true;
        controls.handle(&at(100.0, 100.0), &scene);
        controls.handle(&LEFT, &scene);
        controls.handle(&at(120.0, 100.0), &scene);
        controls.handle(&UP, &scene);
        // Set up at rest, the pull waits for Space.
        assert_eq!(controls.grabs.len(), 1);
        assert!((controls.grabs[0].target - DVec3::new(0.6, 0.0, 0.0)).length() < 1e-9);
        controls.paused = false;
        controls.handle(&at(300.0, 300.0), &scene);
        assert_eq!(controls.grabs.len(), 1, "moving the pointer keeps it");
        controls.handle(&LEFT, &scene);
        assert!(controls.grabs.is_empty(), "a click on no CV lets it go");
    }

    #[test]
    fn brackets_scale_the_grab_stiffness_by_powers_of_two_within_bounds() {
        let scene = context();
        let mut controls = Controls::new(true);
        let key = |key| Input::Key { key, shift: false };
        assert_eq!(controls.grab_ks(8.8), 8.8);
        controls.handle(&key(Key::StiffenGrab), &scene);
        assert_eq!(controls.grab_ks(8.8), 17.6);
        for _ in 0..20 {
            controls.handle(&key(Key::SoftenGrab), &scene);
        }
        assert_eq!(controls.grab_ks(8.8), 8.8 / 64.0);
        assert_eq!(Key::parse("]"), Some(Key::StiffenGrab));
        assert_eq!(Key::parse("["), Some(Key::SoftenGrab));
    }

    #[test]
    fn shift_picks_a_second_cv_and_keeps_both() {
        let scene = context();
        let mut controls = Controls::new(true);
        let shift_press = Input::Press {
            button: Button::Left,
            shift: true,
        };
        let shift_release = Input::Release {
            button: Button::Left,
            shift: true,
        };
        controls.handle(&at(100.0, 100.0), &scene);
        controls.handle(&shift_press, &scene);
        controls.handle(&shift_release, &scene);
        controls.handle(&at(106.0, 100.0), &scene);
        controls.handle(&shift_press, &scene);
        assert_eq!(
            controls.grabs.iter().map(|g| g.cv).collect::<Vec<_>>(),
            [0, 1]
        );
        // A plain press elsewhere (a miss) lets go of both.
        controls.handle(&UP, &scene);
        controls.handle(&at(300.0, 300.0), &scene);
        controls.handle(&LEFT, &scene);
        assert!(controls.grabs.is_empty());
    }

    #[test]
    fn keys_toggle_and_command() {
        let scene = context();
        let mut controls = Controls::new(true);
        let key = |key, shift| Input::Key { key, shift };
        assert_eq!(controls.handle(&key(Key::Space, false), &scene), None);
        assert!(controls.paused);
        assert_eq!(
            controls.handle(&key(Key::B, true), &scene),
            Some(Command::CycleBlend(-1))
        );
        controls.handle(&key(Key::L, false), &scene);
        controls.handle(&key(Key::G, false), &scene);
        controls.handle(&key(Key::F, false), &scene);
        controls.handle(&key(Key::O, false), &scene);
        assert!(!(controls.show_lattice || controls.gravity || controls.friction));
        assert!(!controls.outlines);
        assert_eq!(
            controls.handle(&key(Key::Escape, false), &scene),
            Some(Command::Quit)
        );
    }

    #[test]
    fn orbiting_turns_about_the_pivot_and_home_undoes_it() {
        let scene = context();
        let mut controls = Controls::new(true);
        let base = Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::ZERO, Vec3::Y, 40.0);
        controls.handle(&at(0.0, 0.0), &scene);
        controls.handle(
            &Input::Press {
                button: Button::Right,
                shift: false,
            },
            &scene,
        );
        // 225 pixels of right-drag: 90 degrees of yaw.
        controls.handle(&at(225.0, 0.0), &scene);
        let turned = controls.orbit.apply(&base, Vec3::ZERO);
        // The pivot stays where it was in view space, and the eye keeps its distance.
        let pivot = turned.view.transform_point3(Vec3::ZERO);
        assert!((pivot - Vec3::new(0.0, 0.0, -10.0)).length() < 1e-4);
        let eye = turned.view.inverse().transform_point3(Vec3::ZERO);
        assert!(
            (eye.length() - 10.0).abs() < 1e-4 && eye.z.abs() < 1e-4,
            "{eye}"
        );
        controls.handle(&Input::Wheel { lines: 2.0 }, &scene);
        let closer = controls.orbit.apply(&base, Vec3::ZERO);
        let pivot = closer.view.transform_point3(Vec3::ZERO);
        assert!((pivot.z + 8.1).abs() < 1e-4, "{pivot}");
        controls.handle(
            &Input::Key {
                key: Key::Home,
                shift: false,
            },
            &scene,
        );
        assert!(controls.orbit.is_identity());
    }

    #[test]
    fn projection_puts_the_look_at_target_in_the_middle_and_up_is_up() {
        let camera = Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::ZERO, Vec3::Y, 40.0);
        let centre = project(&camera, Vec3::ZERO, 640, 480).unwrap();
        assert!((centre - Vec2::new(320.0, 240.0)).length() < 1e-3);
        let above = project(&camera, Vec3::Y, 640, 480).unwrap();
        assert!(above.y < 240.0);
        let right = project(&camera, Vec3::X, 640, 480).unwrap();
        assert!(right.x > 320.0);
        assert!(project(&camera, Vec3::new(0.0, 0.0, 20.0), 640, 480).is_none());
        let [x, y] = view_axes(&camera);
        assert!((x - DVec3::X).length() < 1e-6 && (y - DVec3::Y).length() < 1e-6);
    }
}
