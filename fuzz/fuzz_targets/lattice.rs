//! Lattice files: parse a lattice JSON file, resolve it around a fixed point cloud, and deform
//! with the fast, reference and pruned deformers. Errors are fine; panics and non-finite output
//! from an accepted lattice are not.
#![no_main]

use crusher::ffd::file::LatticeFile;
use crusher::ffd::{FastDeformer, NormalMode, PruneMode, PrunedWeights, deform_reference};
use crusher::mesh::SurfaceVertex;
use glam::DVec3;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(file) = LatticeFile::parse("fuzz.json", text) else {
        return;
    };
    // A small car-sized cloud, some points outside any fitted box's padding.
    let points: Vec<DVec3> = (0..24)
        .map(|i| {
            let t = i as f64;
            DVec3::new(3.0 * (t * 0.7).sin(), 2.0 + 2.0 * (t * 0.3).cos(), 6.0 * (t * 1.1).sin())
        })
        .collect();
    let Ok((lattice, palette)) = file.resolve("fuzz.json", &points) else {
        return;
    };
    let normals = vec![DVec3::Y; points.len()];
    let Ok((reference, _)) =
        deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian)
    else {
        return;
    };
    assert_eq!(reference.len(), points.len());
    assert!(
        reference.iter().all(|p| p.is_finite()),
        "an accepted lattice deformed a point to a non-finite position"
    );
    let Ok(fast) = FastDeformer::new(&lattice, &palette) else {
        return;
    };
    let rest: Vec<SurfaceVertex> = points
        .iter()
        .map(|p| SurfaceVertex {
            position: p.as_vec3().to_array(),
            normal: [0.0, 1.0, 0.0],
        })
        .collect();
    let mut out = vec![SurfaceVertex::default(); rest.len()];
    if fast.deform_into(&rest, NormalMode::Blended, &mut out).is_ok() {
        for v in &out {
            assert!(v.normal.iter().all(|c| c.is_finite()), "non-finite normal");
            assert!(v.position.iter().all(|c| c.is_finite()), "non-finite position");
        }
    }
    let k = 4.min(lattice.cv_count());
    let _ = PrunedWeights::new(&lattice, &points, k, PruneMode::Renormalized);
});
