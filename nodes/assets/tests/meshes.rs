//! The installed meshes as the stages load them (needs `nerfpush assets` first, as tests/run
//! does): every vertex of a multi-mesh COLLADA file in a face of its own mesh.
use assets::mesh::TriMesh;
use std::path::PathBuf;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

/// link7.dae holds 8 meshes; merged by mesh-loader 0.1 the faces after the first mesh's
/// indexed the wrong vertices and 17,406 of 36,246 were in no face.
#[test]
fn every_vertex_of_link7_is_in_a_face() {
    let path = data().join("objects/link7/link7.dae");
    let m = TriMesh::load(&path).unwrap();
    let mut used = vec![false; m.vertices.len()];
    for i in m.indices.iter().flatten() {
        used[*i as usize] = true;
    }
    let unused = used.iter().filter(|u| !**u).count();
    assert_eq!(unused, 0, "{unused} of {} vertices in no face", used.len());
    // The whole link: 85 mm tall once rested (object.json), so its faces span about that.
    let (lo, hi) = m
        .vertices
        .iter()
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(mut lo, mut hi), v| {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
            (lo, hi)
        });
    let spans: Vec<f32> = (0..3).map(|k| hi[k] - lo[k]).collect();
    assert!(spans.iter().all(|s| *s > 0.05), "{spans:?}");
}
