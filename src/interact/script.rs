//! The viewer's script: frame-numbered input events, one per line, that `--record` writes and
//! `--script` replays.
//!
//! ```text
//! # comment
//! 12 move 320 240          pointer at window pixel (320, 240)
//! 13 press left [shift]    left | right | middle
//! 20 release left [shift]
//! 21 wheel 1               lines; positive zooms in
//! 22 key b                 a key of the table; `key shift+b` with Shift
//! 30 resize 800 600
//! 30 time 0.4875           frame 30's simulated time in seconds
//! ```
//!
//! A recording starts with the options it was made with, one per line, so that it replays
//! alone: `option --scene lander`, `option --size 640x480`, `option --model PATH` (the rest of
//! the line), `option --blend top8`, `option --paused` (see `crusher view`). What they mean is
//! the command line's business; the script only carries them.
//!
//! Events of frame k apply, in file order, before frame k is simulated and drawn. `time`
//! gives a frame's simulated time exactly (a recording has one per frame, since a window
//! follows the wall clock); frames without one advance by the scene's frame interval unless
//! paused. Frames count from 0. Numbers are written in Rust's shortest round-trip form, so a
//! recording replays bit for bit.

use std::fmt::Write as _;
use std::path::Path;

use super::input::{Button, Input, Key};
use crate::{Error, Result};

/// One scripted event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScriptEvent {
    /// What a window would have sent.
    Input(Input),
    /// The frame's simulated time in seconds.
    Time(f64),
}

/// Events by frame, in the order they apply.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Script {
    /// The options the recording was made with: (option, value, line), in file order; the
    /// value is empty for a flag, and the line is 0 for options not read from a file.
    pub options: Vec<RecordedOption>,
    /// (frame, event), sorted by frame, file order kept within a frame.
    pub events: Vec<(u64, ScriptEvent)>,
}

/// An option a recording was made with (`option --size 640x480`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedOption {
    /// The option, with its dashes: `--size`.
    pub name: String,
    /// Its value (`640x480`), empty for a flag.
    pub value: String,
    /// The 1-based line it was read from (0 when made in memory).
    pub line: usize,
}

impl Script {
    /// Reads a script file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses script text; errors name `path` and the line.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let mut events = Vec::new();
        let mut options = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let fail = |reason: String| Error::Parse {
                path: path.to_path_buf(),
                line: n + 1,
                reason,
            };
            if let Some(rest) = line.strip_prefix("option ") {
                let rest = rest.trim();
                let (name, value) = rest.split_once(' ').unwrap_or((rest, ""));
                if !name.starts_with("--") {
                    return Err(fail(format!("`{name}` is not an option (`--NAME`)")));
                }
                options.push(RecordedOption {
                    name: name.to_string(),
                    value: value.trim().to_string(),
                    line: n + 1,
                });
                continue;
            }
            let words: Vec<&str> = line.split_whitespace().collect();
            let frame: u64 = words[0]
                .parse()
                .map_err(|_| fail(format!("`{}` is not a frame number", words[0])))?;
            let event = parse_event(&words[1..]).map_err(fail)?;
            events.push((frame, event));
        }
        // Stable: events of one frame keep their order.
        events.sort_by_key(|(frame, _)| *frame);
        Ok(Self { options, events })
    }

    /// The last frame any event names (0 for an empty script).
    #[must_use]
    pub fn last_frame(&self) -> u64 {
        self.events.last().map_or(0, |(frame, _)| *frame)
    }

    /// The events of `frame`.
    pub fn at(&self, frame: u64) -> impl Iterator<Item = &ScriptEvent> {
        let start = self.events.partition_point(|(f, _)| *f < frame);
        self.events[start..]
            .iter()
            .take_while(move |(f, _)| *f == frame)
            .map(|(_, e)| e)
    }

    /// Appends an event (frames must not decrease).
    pub fn push(&mut self, frame: u64, event: ScriptEvent) {
        self.events.push((frame, event));
    }

    /// The script text.
    #[must_use]
    pub fn to_text(&self) -> String {
        let mut out = String::from("# crusher view recording: <frame> <event>\n");
        for option in &self.options {
            let _ = if option.value.is_empty() {
                writeln!(out, "option {}", option.name)
            } else {
                writeln!(out, "option {} {}", option.name, option.value)
            };
        }
        for (frame, event) in &self.events {
            let _ = match event {
                ScriptEvent::Input(input) => writeln!(out, "{frame} {input}"),
                ScriptEvent::Time(t) => writeln!(out, "{frame} time {t:?}"),
            };
        }
        out
    }
}

fn number<T: std::str::FromStr>(word: Option<&&str>, what: &str) -> Result<T, String> {
    let word = word.ok_or_else(|| format!("missing {what}"))?;
    word.parse()
        .map_err(|_| format!("`{word}` is not a valid {what}"))
}

fn finite(value: f32, what: &str) -> Result<f32, String> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("{what} must be finite"))
    }
}

fn parse_event(words: &[&str]) -> Result<ScriptEvent, String> {
    let verb = *words
        .first()
        .ok_or("missing event after the frame number")?;
    let args = &words[1..];
    let button = |args: &[&str]| -> Result<(Button, bool), String> {
        let name = args
            .first()
            .ok_or("missing button (left, right or middle)")?;
        let button = Button::parse(name)
            .ok_or_else(|| format!("unknown button `{name}`: use left, right or middle"))?;
        let shift = match args.get(1) {
            None => false,
            Some(&"shift") => true,
            Some(other) => return Err(format!("unexpected `{other}` after the button")),
        };
        Ok((button, shift))
    };
    let expect = |count: usize| -> Result<(), String> {
        if args.len() > count {
            Err(format!("unexpected `{}` after `{verb}`", args[count]))
        } else {
            Ok(())
        }
    };
    let input = match verb {
        "move" => {
            expect(2)?;
            Input::Move {
                x: finite(number(args.first(), "x pixel")?, "x")?,
                y: finite(number(args.get(1), "y pixel")?, "y")?,
            }
        }
        "press" => {
            let (button, shift) = button(args)?;
            Input::Press { button, shift }
        }
        "release" => {
            let (button, shift) = button(args)?;
            Input::Release { button, shift }
        }
        "wheel" => {
            expect(1)?;
            Input::Wheel {
                lines: finite(number(args.first(), "wheel lines")?, "wheel lines")?,
            }
        }
        "key" => {
            expect(1)?;
            let name = args.first().ok_or("missing key name")?;
            let (shift, bare) = match name.strip_prefix("shift+") {
                Some(bare) => (true, bare),
                None => (false, *name),
            };
            let key = Key::parse(bare).ok_or_else(|| {
                format!(
                    "unknown key `{bare}`: use one of {}",
                    super::input::ALL_KEYS.map(Key::name).join(", ")
                )
            })?;
            Input::Key { key, shift }
        }
        "resize" => {
            expect(2)?;
            let width: u32 = number(args.first(), "width")?;
            let height: u32 = number(args.get(1), "height")?;
            Input::Resize { width, height }
        }
        "time" => {
            expect(1)?;
            let t: f64 = number(args.first(), "time in seconds")?;
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("time {t} must be finite and not negative"));
            }
            return Ok(ScriptEvent::Time(t));
        }
        other => {
            return Err(format!(
                "unknown event `{other}`: use move, press, release, wheel, key, resize or time"
            ));
        }
    };
    Ok(ScriptEvent::Input(input))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_script_round_trips_through_its_text() {
        let mut script = Script::default();
        script.push(0, ScriptEvent::Time(0.0));
        script.push(3, ScriptEvent::Input(Input::Move { x: 320.5, y: 240.0 }));
        script.push(
            3,
            ScriptEvent::Input(Input::Press {
                button: Button::Left,
                shift: true,
            }),
        );
        script.push(
            4,
            ScriptEvent::Input(Input::Key {
                key: Key::B,
                shift: true,
            }),
        );
        script.push(5, ScriptEvent::Input(Input::Wheel { lines: -1.0 }));
        script.push(
            6,
            ScriptEvent::Input(Input::Resize {
                width: 800,
                height: 600,
            }),
        );
        script.push(6, ScriptEvent::Time(0.123_456_789_012_345_68));
        let parsed = Script::parse(&script.to_text(), Path::new("s")).unwrap();
        assert_eq!(parsed, script);
        assert_eq!(parsed.at(3).count(), 2);
        assert_eq!(parsed.at(2).count(), 0);
        assert_eq!(parsed.last_frame(), 6);
    }

    #[test]
    fn bad_lines_name_the_line_and_the_reason() {
        let cases = [
            ("1 key z", "unknown key `z`"),
            ("x move 1 2", "not a frame number"),
            ("1 press thumb", "unknown button"),
            ("1 move 1", "missing y pixel"),
            ("1 time -1", "not negative"),
            ("1 jump", "unknown event"),
            ("1 resize 1 2 3", "unexpected `3`"),
        ];
        for (text, expected) in cases {
            let error = Script::parse(&format!("# ok\n{text}\n"), Path::new("s.txt"))
                .unwrap_err()
                .to_string();
            assert!(error.starts_with("s.txt:2: "), "{error}");
            assert!(error.contains(expected), "{text}: {error}");
        }
    }
}
