//! glTF loading (JSON or GLB bytes, buffers as data URIs or the GLB chunk; `.bin` files are
//! looked up beside `fuzz/`, where there are none). Loading must return a model or an error,
//! never panic; a loaded model must be one the rest of crusher can use, and its rig must pose.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(file) = crusher::gltf_io::GltfFile::from_bytes(Path::new("fuzz/fuzz.gltf"), data) else {
        return;
    };
    let Ok((mesh, model, _)) = crusher::gltf_io::model::load(&file) else {
        return;
    };
    let count = mesh.vertex_count();
    assert!(count > 0 && mesh.triangle_count() > 0, "an empty mesh loaded");
    assert_eq!(mesh.normals.len(), count);
    assert_eq!(model.points.len(), count);
    assert!(mesh.indices.iter().all(|&i| (i as usize) < count), "index out of range");
    assert!(mesh.positions.iter().all(|p| p.is_finite()), "non-finite position");
    assert!(mesh.normals.iter().all(|n| n.is_finite()), "non-finite normal");
    if let (Ok(Some(skeleton)), Some(skin)) = (model.skeleton_playing(None), &model.skin) {
        assert_eq!(skin.vertices.len(), count);
        skin.validate(skeleton.bones.len()).expect("skin weights are a partition of one");
        let _ = skeleton.skinning_matrices(0.5 * skeleton.duration());
    }
});
