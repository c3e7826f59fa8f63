//! OBJ + MTL loading. The input is OBJ text, then optionally a NUL byte and the MTL text that
//! every `mtllib` name resolves to. Loading must return a mesh or an error, never panic, and a
//! loaded mesh must be one the rest of crusher can use.
#![no_main]

use std::path::{Path, PathBuf};

use crusher::ffd::{BoxFit, Lattice, OutsidePolicy};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (obj, mtl) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], Some(&data[i + 1..])),
        None => (data, None),
    };
    let Ok(obj) = std::str::from_utf8(obj) else {
        return;
    };
    let mtl = mtl.map(|m| String::from_utf8_lossy(m).into_owned());
    let loaded = crusher::mesh::load_obj_text(Path::new("fuzz.obj"), obj, |name| {
        Ok(mtl.as_ref().map(|text| (PathBuf::from(name), text.clone())))
    });
    let Ok(mut loaded) = loaded else {
        return;
    };
    let mesh = &loaded.mesh;
    let count = mesh.vertex_count();
    assert!(count > 0 && mesh.triangle_count() > 0, "an empty mesh loaded");
    assert_eq!(mesh.normals.len(), count);
    assert_eq!(mesh.vertex_materials.len(), count);
    assert!(mesh.positions.iter().all(|p| p.is_finite()), "non-finite position");
    assert!(
        mesh.normals.iter().all(|n| n.is_finite()),
        "non-finite normal"
    );
    assert!(mesh.indices.iter().all(|&i| (i as usize) < count), "index out of range");
    assert!(
        mesh.vertex_materials
            .iter()
            .all(|&m| (m as usize) < mesh.materials.len()),
        "material out of range"
    );
    for material in &mesh.materials {
        assert!(material.color.iter().all(|c| c.is_finite()), "non-finite colour");
    }
    loaded.mesh.optimize_vertex_order();
    let points = loaded.lattice_points();
    if let Ok(lattice) = Lattice::around(&points, [4, 4, 4], BoxFit::default(), OutsidePolicy::Clamp) {
        assert!(lattice.extent.is_finite() && lattice.extent.min_element() > 0.0);
    }
});
