//! The interactive viewer's domain, window-free and GPU-free: the input events a window or a
//! script produces ([`input`]), the frame-numbered script format that records and replays
//! them ([`script`]), the state machine that turns them into camera moves, CV grabs and
//! toggles ([`controls`]), and the HUD's text rasteriser ([`hud`]).
//!
//! Invariant: the same events at the same frames with the same simulated times give the same
//! state, whether they came from a window or a script; nothing here reads a clock.

pub mod controls;
pub mod hud;
pub mod input;
pub mod script;

pub use controls::{Command, Controls, HandGrab, Orbit, PickContext};
pub use input::{Button, Input, Key};
pub use script::{RecordedOption, Script, ScriptEvent};
