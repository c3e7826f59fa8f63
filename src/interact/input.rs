//! Input events in the viewer's own terms: pointer moves and buttons in window pixels, wheel
//! lines, the keys of the viewer's table, resizes. A window maps its events to these; a script
//! names them (`Key::name`, `Key::parse`).

use std::fmt;

/// A mouse button.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Button {
    /// Picks and drags CVs.
    Left,
    /// Orbits the camera.
    Right,
    /// Pans the camera.
    Middle,
}

impl Button {
    /// The script name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Button::Left => "left",
            Button::Right => "right",
            Button::Middle => "middle",
        }
    }

    /// Parses a script name.
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        [Button::Left, Button::Right, Button::Middle]
            .into_iter()
            .find(|b| b.name() == name)
    }
}

/// A key of the viewer's table (README lists what each does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Key {
    /// Pause or resume.
    Space,
    /// One simulation step while paused.
    N,
    /// Reset the simulation.
    R,
    /// Next (with Shift: previous) blend mode.
    B,
    /// Next debug view.
    V,
    /// Lattice on or off.
    L,
    /// Gravity on or off.
    G,
    /// Friction on or off.
    F,
    /// Outlines on or off.
    O,
    /// Screenshot PNG.
    P,
    /// Write the lattice as JSON.
    J,
    /// Frame the model.
    Home,
    /// Grab springs twice as stiff.
    StiffenGrab,
    /// Grab springs half as stiff.
    SoftenGrab,
    /// The vertex-error line on or off.
    E,
    /// The help overlay on or off.
    H,
    /// Quit.
    Q,
    /// Quit.
    Escape,
}

/// Every key, in the help's order.
pub const ALL_KEYS: [Key; 18] = [
    Key::Space,
    Key::N,
    Key::R,
    Key::B,
    Key::V,
    Key::L,
    Key::G,
    Key::F,
    Key::O,
    Key::P,
    Key::J,
    Key::Home,
    Key::StiffenGrab,
    Key::SoftenGrab,
    Key::E,
    Key::H,
    Key::Q,
    Key::Escape,
];

impl Key {
    /// The script name (lower case: `space`, `b`, `home`, `escape`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Key::Space => "space",
            Key::N => "n",
            Key::R => "r",
            Key::B => "b",
            Key::V => "v",
            Key::L => "l",
            Key::G => "g",
            Key::F => "f",
            Key::O => "o",
            Key::P => "p",
            Key::J => "j",
            Key::Home => "home",
            Key::StiffenGrab => "]",
            Key::SoftenGrab => "[",
            Key::E => "e",
            Key::H => "h",
            Key::Q => "q",
            Key::Escape => "escape",
        }
    }

    /// Parses a script name.
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        ALL_KEYS.into_iter().find(|k| k.name() == name)
    }

    /// What the key does, for the help overlay.
    #[must_use]
    pub fn help(self) -> &'static str {
        match self {
            Key::Space => "pause / resume",
            Key::N => "single step",
            Key::R => "reset",
            Key::B => "next blend mode (Shift: previous)",
            Key::V => "next view: shaded, normals, influence",
            Key::L => "lattice on/off",
            Key::G => "gravity on/off",
            Key::F => "friction on/off",
            Key::O => "outlines on/off",
            Key::P => "screenshot PNG",
            Key::J => "write the lattice as JSON",
            Key::Home => "frame the model",
            Key::StiffenGrab => "grab springs twice as stiff",
            Key::SoftenGrab => "grab springs half as stiff",
            Key::E => "vertex-error line on/off",
            Key::H => "this help",
            Key::Q | Key::Escape => "quit",
        }
    }
}

/// One input event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// The pointer is at (x, y) window pixels, origin top left.
    Move {
        /// Pixels from the left.
        x: f32,
        /// Pixels from the top.
        y: f32,
    },
    /// A button went down (with Shift held or not).
    Press {
        /// Which.
        button: Button,
        /// Shift was held.
        shift: bool,
    },
    /// A button went up.
    Release {
        /// Which.
        button: Button,
        /// Shift was held.
        shift: bool,
    },
    /// The wheel turned by `lines` (positive: away from the user, zoom in).
    Wheel {
        /// Lines turned.
        lines: f32,
    },
    /// A key was pressed.
    Key {
        /// Which.
        key: Key,
        /// Shift was held.
        shift: bool,
    },
    /// The window's drawable area is now `width` x `height` pixels.
    Resize {
        /// Pixels across.
        width: u32,
        /// Pixels down.
        height: u32,
    },
}

impl fmt::Display for Input {
    /// The script form, without the frame number.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shift = |s: bool| if s { " shift" } else { "" };
        match *self {
            Input::Move { x, y } => write!(f, "move {x:?} {y:?}"),
            Input::Press { button, shift: s } => write!(f, "press {}{}", button.name(), shift(s)),
            Input::Release { button, shift: s } => {
                write!(f, "release {}{}", button.name(), shift(s))
            }
            Input::Wheel { lines } => write!(f, "wheel {lines:?}"),
            Input::Key { key, shift: true } => write!(f, "key shift+{}", key.name()),
            Input::Key { key, shift: false } => write!(f, "key {}", key.name()),
            Input::Resize { width, height } => write!(f, "resize {width} {height}"),
        }
    }
}
