//! The HUD's text for a live session: what the window shows over the frame (scene, mode, frame
//! time, grabs, toggles, the last message for [`MESSAGE_SECONDS`], the help).

use super::{GRAB_KS, LiveSession, LiveView, MESSAGE_SECONDS};
use crate::report::metrics::VertexMetrics;

impl LiveSession {
    /// The message the HUD shows at `now`: the last one, for [`MESSAGE_SECONDS`] after it was
    /// said.
    #[must_use]
    pub fn message_at(&self, now: std::time::Instant) -> Option<&str> {
        self.outputs
            .message
            .as_ref()
            .filter(|(_, at)| now.saturating_duration_since(*at).as_secs_f64() < MESSAGE_SECONDS)
            .map(|(message, _)| message.as_str())
    }

    /// The HUD's lines: scene, mode, frame time, simulation, vertices, grabs, state, and
    /// (when on) the vertex error and the key table.
    #[must_use]
    pub fn hud_lines(
        &self,
        frame_ms: f64,
        sim_ms: f64,
        error: Option<&VertexMetrics>,
    ) -> Vec<String> {
        let player = &self.player;
        let fps = if frame_ms > 0.0 {
            1000.0 / frame_ms
        } else {
            0.0
        };
        let vertices: usize = player.scene.meshes().map(|m| m.positions.len()).sum();
        let objects = match player.object_count() {
            1 => String::new(),
            n => format!("{n} objects, "),
        };
        let mut lines = vec![format!(
            "{} | {} | {frame_ms:.2} ms {fps:.0} fps | sim {sim_ms:.2} ms | {objects}{vertices} GPU vertices | t {:.2} s",
            player.scene.name, player.settings.blend, self.playhead.time
        )];
        let mut state = Vec::new();
        if self.controls.paused {
            state.push("paused".to_string());
        }
        if !self.controls.gravity {
            state.push("gravity off".into());
        }
        if !self.controls.friction {
            state.push("friction off".into());
        }
        if self.view() != LiveView::Shaded {
            state.push(format!("view {:?}", self.view()).to_lowercase());
        }
        for (grab, name) in self.controls.grabs.iter().zip(["green", "red"]) {
            let cv = match player.cv_object(grab.cv) {
                Some(owner) if player.object_count() > 1 => {
                    format!("{} CV {}", player.object_name(owner.object), owner.cv)
                }
                _ => format!("CV {}", grab.cv),
            };
            state.push(format!("{cv} ({name}) pulled {:.2}", grab.pull()));
        }
        let ks = self.controls.grab_ks(GRAB_KS);
        if ks != GRAB_KS || !self.controls.grabs.is_empty() {
            state.push(format!("grab Ks {ks:.3} ([ and ] scale it)"));
        }
        if player.simulation().is_none() {
            state.push("no simulation: CVs stay put".into());
        }
        if !state.is_empty() {
            lines.push(state.join(" | "));
        }
        if let Some(error) = error.filter(|_| self.controls.show_error) {
            lines.push(format!(
                "vertex error vs exact FFD: max {:.2e}, mean {:.2e} of the lattice box diagonal",
                error.max, error.mean
            ));
        }
        if let Some(error) = &self.reload_error {
            lines.push(format!("reload failed: {error}"));
        } else if let Some(message) = self.message_at(std::time::Instant::now()) {
            lines.push(message.to_string());
        }
        if self.controls.show_help {
            lines.push("left-drag: pull a CV (with Shift: a second one)".into());
            lines.push("right-drag: orbit | middle-drag: pan | wheel: zoom".into());
            for key in crate::interact::input::ALL_KEYS {
                lines.push(format!("{:>7}  {}", key.name(), key.help()));
            }
        } else {
            lines.push("H help".into());
        }
        lines
    }
}
