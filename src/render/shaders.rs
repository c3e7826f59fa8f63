//! SPIR-V of every shader, compiled from `shaders/` by build.rs (one constant per file and
//! variant: `toon.frag` is `TOON_FRAG`, `deform.comp` with `PALETTE_UBO` and `RIGID` is
//! `DEFORM_COMP__PALETTE_UBO__RIGID`).

include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
