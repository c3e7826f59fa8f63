//! The HUD's text: lines rasterised with ab_glyph in DejaVu Sans Mono (compiled in, see
//! `assets/fonts/README.md`) into an opaque box of 4-byte pixels, which the window copies over
//! its top-left corner. Never drawn into screenshots or headless frames: those stay equal to
//! `render`'s.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};

use crate::{Error, Result};

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");
const TEXT_PX: f32 = 15.0;
const PADDING: u32 = 6;
const BACKGROUND: [u8; 3] = [24, 24, 28];
const TEXT: [u8; 3] = [240, 240, 240];

/// The HUD's font and size.
pub struct Hud {
    font: FontRef<'static>,
}

/// A rasterised HUD box.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HudImage {
    /// Tightly packed 4-byte pixels, top row first.
    pub pixels: Vec<u8>,
    /// Pixels across.
    pub width: u32,
    /// Pixels down.
    pub height: u32,
}

impl Hud {
    /// Loads the compiled-in font.
    pub fn new() -> Result<Self> {
        let font = FontRef::try_from_slice(FONT)
            .map_err(|e| Error::Invalid(format!("the HUD font does not load: {e}")))?;
        Ok(Self { font })
    }

    /// `lines` as an opaque box, light text on dark, at most `max_width` pixels wide;
    /// `bgra` orders each pixel's bytes blue first.
    #[must_use]
    pub fn draw(&self, lines: &[String], max_width: u32, bgra: bool) -> HudImage {
        let scaled = self.font.as_scaled(PxScale::from(TEXT_PX));
        let line_height = (scaled.height() + scaled.line_gap()).ceil();
        let text_room = max_width.saturating_sub(2 * PADDING).max(1) as f32;
        let advance = |c: char| scaled.h_advance(scaled.glyph_id(c));
        let wrapped: Vec<String> = lines
            .iter()
            .flat_map(|line| wrap(line, text_room, advance))
            .collect();
        let lines = wrapped.as_slice();
        let text_width = lines
            .iter()
            .map(|line| {
                line.chars()
                    .map(|c| scaled.h_advance(scaled.glyph_id(c)))
                    .sum::<f32>()
            })
            .fold(0.0f32, f32::max);
        let width = (text_width.ceil() as u32 + 2 * PADDING).min(max_width.max(1));
        let height = line_height as u32 * lines.len() as u32 + 2 * PADDING;
        let mut coverage = vec![0.0f32; (width * height) as usize];
        for (row, line) in lines.iter().enumerate() {
            let baseline = PADDING as f32 + scaled.ascent() + row as f32 * line_height;
            let mut x = PADDING as f32;
            for c in line.chars() {
                let id = scaled.glyph_id(c);
                let glyph = id.with_scale_and_position(TEXT_PX, point(x, baseline));
                x += scaled.h_advance(id);
                let Some(outline) = self.font.outline_glyph(glyph) else {
                    continue;
                };
                let bounds = outline.px_bounds();
                outline.draw(|gx, gy, c| {
                    let px = bounds.min.x as i64 + gx as i64;
                    let py = bounds.min.y as i64 + gy as i64;
                    if px >= 0 && py >= 0 && (px as u32) < width && (py as u32) < height {
                        let i = (py as u32 * width + px as u32) as usize;
                        coverage[i] = (coverage[i] + c).min(1.0);
                    }
                });
            }
        }
        let mut pixels = Vec::with_capacity(coverage.len() * 4);
        for c in coverage {
            let mix = |bg: u8, fg: u8| (bg as f32 + (fg as f32 - bg as f32) * c).round() as u8;
            let [r, g, b] = [0, 1, 2].map(|i| mix(BACKGROUND[i], TEXT[i]));
            if bgra {
                pixels.extend_from_slice(&[b, g, r, 255]);
            } else {
                pixels.extend_from_slice(&[r, g, b, 255]);
            }
        }
        HudImage {
            pixels,
            width,
            height,
        }
    }
}

/// `line` broken into lines at most `room` wide (`advance` gives a character's width): at
/// spaces where it can, inside a word only where one word is wider than the room. Never an
/// empty list.
fn wrap(line: &str, room: f32, advance: impl Fn(char) -> f32) -> Vec<String> {
    let width = |text: &str| text.chars().map(&advance).sum::<f32>();
    let mut lines = Vec::new();
    let mut current = String::new();
    for word in line.split(' ') {
        let candidate = if current.is_empty() {
            word.to_string()
        } else {
            format!("{current} {word}")
        };
        if width(&candidate) <= room || current.is_empty() && word.is_empty() {
            current = candidate;
            continue;
        }
        if !current.is_empty() {
            lines.push(std::mem::take(&mut current));
        }
        // A word wider than the room is cut where it must be.
        for c in word.chars() {
            if !current.is_empty() && width(&current) + advance(c) > room {
                lines.push(std::mem::take(&mut current));
            }
            current.push(c);
        }
    }
    lines.push(current);
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lands_inside_a_box_sized_to_it() {
        let hud = Hud::new().unwrap();
        let one = hud.draw(&["lander top4 1.50 ms".into()], 4096, false);
        let two = hud.draw(&["lander".into(), "second line, longer".into()], 4096, true);
        assert!(one.width > 100 && one.height > 15);
        assert!(two.height > one.height);
        assert_eq!(one.pixels.len(), (one.width * one.height * 4) as usize);
        // Some pixels are text, most are background.
        let lit = one.pixels.chunks(4).filter(|p| p[0] > 200).count();
        assert!(lit > 50 && lit < one.pixels.len() / 8, "{lit}");
        let narrow = hud.draw(&["a long line of text".into()], 40, false);
        assert!(narrow.width <= 40, "{}", narrow.width);
        // Too long for the window: wrapped onto more lines, not cut.
        assert!(narrow.height > 3 * one.height, "{}", narrow.height);
    }

    #[test]
    fn lines_wrap_at_spaces_and_inside_a_word_only_when_it_must() {
        let advance = |_| 1.0;
        assert_eq!(
            wrap("reload failed: no such file", 12.0, advance),
            ["reload", "failed: no", "such file"]
        );
        assert_eq!(wrap("abcdefghij", 4.0, advance), ["abcd", "efgh", "ij"]);
        assert_eq!(wrap("short", 40.0, advance), ["short"]);
        assert_eq!(wrap("", 4.0, advance), [""]);
        assert_eq!(wrap("a  b", 10.0, advance), ["a  b"]);
    }
}
