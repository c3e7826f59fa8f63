//! Scene files: parse and resolve a TOML scene (its model, lattice, simulation, world, events
//! and look), then run its simulation for a few frames. Every outcome must be a scene or an
//! error, never a panic, a hang or a non-finite palette.
#![no_main]

use crusher::scene::Scene;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::from_text("fuzz.toml", None, text) else {
        return;
    };
    assert!(scene.fps.is_finite() && scene.fps > 0.0);
    assert!(scene.size[0] > 0 && scene.size[1] > 0);
    let _ = scene.furniture();
    let Ok(Some(mut simulation)) = scene.new_simulation() else {
        return;
    };
    for frame in 1..=3 {
        if simulation.advance_to(frame as f64 / scene.fps).is_err() {
            return;
        }
        let Ok(palette) = simulation.palette() else {
            return;
        };
        for cv in &palette.transforms {
            assert!(cv.translate.is_finite() && cv.scale.is_finite() && cv.rotate.is_finite());
        }
    }
});
