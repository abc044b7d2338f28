//! The whole pipeline on mutated models: read (STEP, or patch JSON when the bytes start with
//! `{`), mesh within a small budget, assemble and write GLB to memory. A panic anywhere, even
//! one the mesher would catch and report (the fuzzer's panic hook aborts first), is a crash.
#![no_main]
use bubblemesh::{Budget, GltfOptions, MeshOptions, assemble, tessellate_within, write_gltf};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let model = if data.first() == Some(&b'{') {
        bubblemesh::io::patch::read(data)
    } else {
        bubblemesh::io::step::read(data)
    };
    let Ok(model) = model else { return };
    // Coarse: a fuzzed model is about reaching odd geometry, not about fine meshes.
    let opts = MeshOptions {
        relative: Some(0.01),
        ..MeshOptions::DEFAULT
    };
    let budget = Budget::new(Some(std::time::Duration::from_secs(2)), Some(50_000));
    let Ok(tess) = tessellate_within(&model, &opts, None, &budget, &|| {}) else {
        return;
    };
    let bodies = assemble(&model, &tess);
    let mut out = Vec::new();
    // Half the inputs (by length, so each input always takes the same path) through the
    // meshopt writer with GPU instancing: quantization, the codecs and the split of
    // instanced meshes with lines.
    let packed = data.len() % 2 == 0;
    let gltf = GltfOptions {
        binary: true,
        normals: true,
        axes: Default::default(),
        primitives: Default::default(),
        edges: true,
        instancing: if packed {
            bubblemesh::export::gltf::Instancing::Gpu
        } else {
            Default::default()
        },
        compress: if packed {
            bubblemesh::export::gltf::Compress::Meshopt
        } else {
            Default::default()
        },
    };
    write_gltf(&model, &bodies, gltf, &mut out).expect("in memory");
});
