//! `bubblemesh mesh` to glTF and GLB, end to end through the real binary: the GLB read back
//! with a reader of our own (no glTF library), compared with the OBJ of the same run, checked
//! by the Khronos glTF-Validator and loaded by trimesh (both installed by `.ci/run`).

mod common;

use common::*;
use glam::DVec3;
use std::collections::BTreeSet;

/// CAD millimetres, +Z up, as glTF metres, +Y up.
fn to_gltf(p: DVec3) -> DVec3 {
    DVec3::new(p.x, p.z, -p.y) * 1e-3
}

/// The B-rep faces of a primitive: its `extras.face` (`--primitives face`), or the faces of
/// its triangle ranges through the mesh's feature table (the default, one per material).
fn primitive_faces(mesh: &serde_json::Value, p: &serde_json::Value) -> Vec<u64> {
    if let Some(f) = p["extras"]["face"].as_u64() {
        return vec![f];
    }
    p["extras"]["faces"]
        .as_array()
        .expect("a primitive names its faces")
        .iter()
        .map(|r| {
            let feature = r[0].as_u64().unwrap() as usize;
            mesh["extras"]["features"][feature]["face"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

/// Per node of a GLB: (name, positions, triangles, face ids of its primitives), with each
/// primitive's own vertices appended to the node's positions.
type GlbBody = (String, Vec<DVec3>, Vec<[usize; 3]>, Vec<u64>);

/// Every placement of a mesh, in the scene's depth-first order (the bodies' order): the
/// node's name, the mesh and the world transform (column-major, as glTF writes it); a node
/// with EXT_mesh_gpu_instancing gives one placement per instance (its TRS under the node).
fn scene_meshes(doc: &serde_json::Value, bin: &[u8]) -> Vec<(String, usize, glam::DMat4)> {
    fn visit(
        doc: &serde_json::Value,
        bin: &[u8],
        n: usize,
        parent: glam::DMat4,
        out: &mut Vec<(String, usize, glam::DMat4)>,
    ) {
        let node = &doc["nodes"][n];
        let local = match node["matrix"].as_array() {
            Some(m) => {
                let v: Vec<f64> = m.iter().map(|x| x.as_f64().unwrap()).collect();
                glam::DMat4::from_cols_slice(&v)
            }
            None => glam::DMat4::IDENTITY,
        };
        let world = parent * local;
        if let Some(mesh) = node["mesh"].as_u64() {
            let name = node["name"].as_str().unwrap().to_string();
            let ext = &node["extensions"]["EXT_mesh_gpu_instancing"]["attributes"];
            if ext.is_object() {
                let a =
                    |k: &str, w| accessor_floats(doc, bin, ext[k].as_u64().unwrap() as usize, w);
                let (t, r, s) = (a("TRANSLATION", 3), a("ROTATION", 4), a("SCALE", 3));
                for i in 0..t.len() {
                    let m = glam::DMat4::from_scale_rotation_translation(
                        glam::DVec3::from_slice(&s[i]),
                        glam::DQuat::from_slice(&r[i]),
                        glam::DVec3::from_slice(&t[i]),
                    );
                    out.push((name.clone(), mesh as usize, world * m));
                }
            } else {
                out.push((name, mesh as usize, world));
            }
        }
        for c in node["children"].as_array().into_iter().flatten() {
            visit(doc, bin, c.as_u64().unwrap() as usize, world, out);
        }
    }
    let mut out = vec![];
    let scene = &doc["scenes"][doc["scene"].as_u64().unwrap_or(0) as usize];
    for n in scene["nodes"].as_array().unwrap() {
        let root = n.as_u64().unwrap() as usize;
        visit(doc, bin, root, glam::DMat4::IDENTITY, &mut out);
    }
    out
}

/// Triangles of one primitive (its index count over three).
fn primitive_triangles(doc: &serde_json::Value, p: &serde_json::Value) -> usize {
    doc["accessors"][p["indices"].as_u64().unwrap() as usize]["count"]
        .as_u64()
        .unwrap() as usize
        / 3
}

/// Triangles a mesh stores (its TRIANGLES primitives; `--edges` lines are not counted).
fn mesh_triangles(doc: &serde_json::Value, m: usize) -> usize {
    doc["meshes"][m]["primitives"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["mode"].as_u64().unwrap_or(4) == 4)
        .map(|p| primitive_triangles(doc, p))
        .sum()
}

fn glb_bodies(doc: &serde_json::Value, bin: &[u8], normals: bool) -> Vec<GlbBody> {
    let mut out = vec![];
    for (name, mesh_index, world) in scene_meshes(doc, bin) {
        let mut positions: Vec<DVec3> = vec![];
        let mut tris = vec![];
        let mut faces = vec![];
        let mesh = &doc["meshes"][mesh_index];
        let mut shared = None;
        for p in mesh["primitives"].as_array().unwrap() {
            let pa = p["attributes"]["POSITION"].as_u64().unwrap() as usize;
            assert_eq!(
                p["attributes"].get("NORMAL").is_some(),
                normals,
                "NORMAL attribute"
            );
            let base = if normals {
                let base = positions.len();
                let pos = accessor_vec3(doc, bin, pa);
                let nrm = accessor_vec3(
                    doc,
                    bin,
                    p["attributes"]["NORMAL"].as_u64().unwrap() as usize,
                );
                assert_eq!(pos.len(), nrm.len());
                let idx = accessor_u32(doc, bin, p["indices"].as_u64().unwrap() as usize);
                for t in idx.chunks(3) {
                    // Vertex normals agree with the triangle's winding (outward).
                    let [a, b, c] = [t[0], t[1], t[2]].map(|i| pos[i]);
                    let n = (b - a).cross(c - a);
                    let mean = nrm[t[0]] + nrm[t[1]] + nrm[t[2]];
                    assert!(n.dot(mean) > 0.0, "{name}: normals against the winding");
                }
                for n in &nrm {
                    assert!((n.length() - 1.0).abs() < 1e-5, "{name}: normal {n}");
                }
                positions.extend(pos);
                base
            } else {
                // One shared position accessor per body.
                assert!(
                    shared.is_none_or(|s| s == pa),
                    "{name}: positions not shared"
                );
                if shared.is_none() {
                    positions = accessor_vec3(doc, bin, pa);
                    shared = Some(pa);
                }
                0
            };
            // POSITION bounds are exact (compared as f32: serde_json's default parser may be
            // one f64 ulp off, far below an f32 ulp).
            let acc = &doc["accessors"][pa];
            let pos = accessor_vec3(doc, bin, pa);
            for k in 0..3 {
                let lo = pos.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
                let hi = pos.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(acc["min"][k].as_f64().unwrap() as f32, lo as f32);
                assert_eq!(acc["max"][k].as_f64().unwrap() as f32, hi as f32);
            }
            let idx = accessor_u32(doc, bin, p["indices"].as_u64().unwrap() as usize);
            tris.extend(
                idx.chunks(3)
                    .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
            );
            faces.extend(primitive_faces(mesh, p));
        }
        // The node's placement (instances of one product share one mesh).
        let positions = positions
            .into_iter()
            .map(|p| world.transform_point3(p))
            .collect();
        out.push((name, positions, tris, faces));
    }
    out
}

/// The GLB, glTF and OBJ of one run agree: the same bodies, triangle counts and positions
/// (metres, +Y up in glTF), every face a primitive once, the report's counts; with
/// `--normals none` each body's GLB is closed and oriented by its indices alone; with normals
/// they are unit and agree with the winding; .gltf carries the GLB's document and buffer.
#[test]
fn glb_gltf_and_obj_agree() {
    for name in [
        "fillet_box.step",
        "assembly.step",
        "sphere.step",
        "lofted.step",
    ] {
        let input = fixture(name);
        let obj_path = tmp(&format!("{name}.obj"));
        let glb_path = tmp(&format!("{name}.glb"));
        let flat_path = tmp(&format!("{name}.flat.glb"));
        let gltf_path = tmp(&format!("{name}.gltf"));
        let r_obj = mesh_report(&input, &obj_path, &[]);
        let r_glb = mesh_report(&input, &glb_path, &[]);
        let r_flat = mesh_report(&input, &flat_path, &["--normals", "none"]);
        mesh_report(&input, &gltf_path, &[]);
        for r in [&r_glb, &r_flat] {
            assert_eq!(r["triangles"], r_obj["triangles"], "{name}");
            assert_eq!(r["vertices"], r_obj["vertices"], "{name}");
        }
        let obj = read_obj(&obj_path);
        let (doc, bin) = read_glb(&glb_path);
        assert_eq!(doc["asset"]["version"], "2.0");
        let (flat_doc, flat_bin) = read_glb(&flat_path);
        let faces = r_obj["faces"].as_u64().unwrap();
        for (normals, bodies) in [
            (true, glb_bodies(&doc, &bin, true)),
            (false, glb_bodies(&flat_doc, &flat_bin, false)),
        ] {
            assert_eq!(bodies.len(), obj.objects.len(), "{name}: one node per body");
            let names: Vec<String> = r_obj["body_reports"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| match b["instance"].as_str() {
                    Some(i) if i != b["name"] => format!("{}:{i}", b["name"].as_str().unwrap()),
                    _ => b["name"].as_str().unwrap().to_string(),
                })
                .collect();
            let mut all_faces = vec![];
            let mut offset = 0;
            for (k, (node, positions, tris, face_ids)) in bodies.iter().enumerate() {
                assert_eq!(*node, names[k], "{name}: node named after its body");
                assert_eq!(tris.len(), obj.objects[k].len(), "{name} body {k}");
                // Each face once per body (instances of one part share its faces).
                let mine: BTreeSet<u64> = face_ids.iter().copied().collect();
                assert_eq!(mine.len(), face_ids.len(), "{name} body {k}: a face twice");
                all_faces.extend(mine);
                if !normals {
                    // Same vertices as the OBJ's, converted.
                    for (i, p) in positions.iter().enumerate() {
                        let q = to_gltf(obj.positions[offset + i]);
                        assert!((*p - q).length() <= 1e-6 * (1.0 + q.length()), "{p} {q}");
                    }
                    assert_eq!(
                        check_closed(positions, tris),
                        (0, 0, 0),
                        "{name} body {k}: GLB indices closed and oriented"
                    );
                    offset += positions.len();
                }
            }
            let distinct: BTreeSet<u64> = all_faces.into_iter().collect();
            assert_eq!(distinct, (0..faces).collect(), "{name}: every face meshed");
        }
        // .gltf: the same document with the buffer as a base64 data URI.
        let mut text: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&gltf_path).unwrap()).unwrap();
        let uri = text["buffers"][0]["uri"].take();
        let uri = uri.as_str().unwrap();
        let data = uri
            .strip_prefix("data:application/octet-stream;base64,")
            .unwrap();
        assert_eq!(base64_decode(data), bin, "{name}: .gltf buffer");
        text["buffers"][0].as_object_mut().unwrap().remove("uri");
        assert_eq!(text, doc, "{name}: .gltf and .glb documents");
    }
}

/// The default layout: one primitive per body and material; every vertex's `_FEATURE_ID_0`
/// names its B-rep face through the mesh's feature table, constant over each face's triangle
/// range, with the report's triangles per face; `--primitives face` has a primitive per face
/// and the same triangles. The validator takes both (EXT_mesh_features is named in
/// `extensionsUsed`, and only an info says it cannot check the extension itself).
#[test]
fn material_primitives_carry_face_ids() {
    for name in ["fillet_box.step", "assembly.step"] {
        let input = fixture(name);
        let glb = tmp(&format!("features-{name}.glb"));
        let per_face = tmp(&format!("features-{name}.face.glb"));
        let r = mesh_report(&input, &glb, &[]);
        mesh_report(&input, &per_face, &["--primitives", "face"]);
        let (doc, bin) = read_glb(&glb);
        assert_eq!(doc["extensionsUsed"][0], "EXT_mesh_features");
        let materials = doc["materials"].as_array().unwrap().len();
        let mut per_face_triangles = std::collections::BTreeMap::<u64, usize>::new();
        for mesh in doc["meshes"].as_array().unwrap() {
            let prims = mesh["primitives"].as_array().unwrap();
            assert!(
                prims.len() <= materials,
                "{name}: a primitive per material at most"
            );
            for p in prims {
                let ids = accessor_f32(
                    &doc,
                    &bin,
                    p["attributes"]["_FEATURE_ID_0"].as_u64().unwrap() as usize,
                );
                let idx = accessor_u32(&doc, &bin, p["indices"].as_u64().unwrap() as usize);
                let fid = &p["extensions"]["EXT_mesh_features"]["featureIds"][0];
                assert_eq!(fid["attribute"], 0);
                let count = fid["featureCount"].as_u64().unwrap();
                assert_eq!(
                    count as usize,
                    mesh["extras"]["features"].as_array().unwrap().len()
                );
                for range in p["extras"]["faces"].as_array().unwrap() {
                    let (feature, first, n) = (
                        range[0].as_u64().unwrap(),
                        range[1].as_u64().unwrap() as usize,
                        range[2].as_u64().unwrap() as usize,
                    );
                    assert!(feature < count);
                    for t in idx[3 * first..3 * (first + n)].chunks(3) {
                        for &v in t {
                            assert_eq!(ids[v], feature as f32, "{name}: a vertex off its face");
                        }
                    }
                    let face = mesh["extras"]["features"][feature as usize]["face"]
                        .as_u64()
                        .unwrap();
                    *per_face_triangles.entry(face).or_default() += n;
                }
            }
        }
        // The same triangles per face as the per-face layout's primitives.
        let (face_doc, _) = read_glb(&per_face);
        let mut want = std::collections::BTreeMap::<u64, usize>::new();
        let mut face_prims = 0;
        for mesh in face_doc["meshes"].as_array().unwrap() {
            for p in mesh["primitives"].as_array().unwrap() {
                face_prims += 1;
                let n = primitive_triangles(&face_doc, p);
                *want
                    .entry(p["extras"]["face"].as_u64().unwrap())
                    .or_default() += n;
            }
        }
        assert_eq!(per_face_triangles, want, "{name}");
        assert!(face_prims > r["body_reports"].as_array().unwrap().len());
        // Every placed body draws its product's mesh: the report's triangles over the nodes.
        let drawn: usize = scene_meshes(&doc, &bin)
            .iter()
            .map(|(_, m, _)| mesh_triangles(&doc, *m))
            .sum();
        assert_eq!(r["triangles"].as_u64().unwrap() as usize, drawn, "{name}");
        assert_gltf_valid(&[&glb, &per_face]);
    }
}

/// `--edges`: a LINES primitive per body whose segments are edges of the body's very
/// triangulation (with `--normals none` they index the faces' shared vertices), covering every
/// mesh edge where two B-rep faces meet; with normals, each line vertex carries its model
/// edge as a feature id into the mesh's `extras.edge_features`. The validator takes both.
#[test]
fn edges_are_the_faces_shared_nodes() {
    for name in ["holed_plate.step", "assembly.step", "fillet_box.step"] {
        let input = fixture(name);
        let flat = tmp(&format!("edges-{name}.flat.glb"));
        let smooth = tmp(&format!("edges-{name}.glb"));
        mesh_report(&input, &flat, &["--edges", "--normals", "none"]);
        mesh_report(&input, &smooth, &["--edges"]);
        let (doc, bin) = read_glb(&flat);
        for mesh in doc["meshes"].as_array().unwrap() {
            let mut face_of_edge = std::collections::HashMap::<(usize, usize), Vec<u64>>::new();
            let mut lines = BTreeSet::new();
            let features = mesh["extras"]["features"].as_array().unwrap();
            for p in mesh["primitives"].as_array().unwrap() {
                let idx = accessor_u32(&doc, &bin, p["indices"].as_u64().unwrap() as usize);
                if p["mode"] == 1 {
                    for s in idx.chunks(2) {
                        lines.insert((s[0].min(s[1]), s[0].max(s[1])));
                    }
                    continue;
                }
                for r in p["extras"]["faces"].as_array().unwrap() {
                    let face = features[r[0].as_u64().unwrap() as usize]["face"]
                        .as_u64()
                        .unwrap();
                    let (first, n) = (
                        r[1].as_u64().unwrap() as usize,
                        r[2].as_u64().unwrap() as usize,
                    );
                    for t in idx[3 * first..3 * (first + n)].chunks(3) {
                        for k in 0..3 {
                            let (a, b) = (t[k], t[(k + 1) % 3]);
                            face_of_edge
                                .entry((a.min(b), a.max(b)))
                                .or_default()
                                .push(face);
                        }
                    }
                }
            }
            assert!(!lines.is_empty(), "{name}: no edges");
            for seg in &lines {
                assert!(
                    face_of_edge.contains_key(seg),
                    "{name}: segment {seg:?} is no mesh edge"
                );
            }
            for (e, faces) in &face_of_edge {
                if faces.len() == 2 && faces[0] != faces[1] {
                    assert!(
                        lines.contains(e),
                        "{name}: faces {faces:?} meet at {e:?}, no line"
                    );
                }
            }
        }
        let (doc, bin) = read_glb(&smooth);
        for mesh in doc["meshes"].as_array().unwrap() {
            let table = mesh["extras"]["edge_features"].as_array().unwrap();
            let p = mesh["primitives"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["mode"] == 1)
                .unwrap();
            let ids = accessor_f32(
                &doc,
                &bin,
                p["attributes"]["_FEATURE_ID_0"].as_u64().unwrap() as usize,
            );
            let idx = accessor_u32(&doc, &bin, p["indices"].as_u64().unwrap() as usize);
            for r in p["extras"]["edges"].as_array().unwrap() {
                let (k, first, n) = (
                    r[0].as_u64().unwrap(),
                    r[1].as_u64().unwrap() as usize,
                    r[2].as_u64().unwrap() as usize,
                );
                assert!((k as usize) < table.len());
                for &v in &idx[2 * first..2 * (first + n)] {
                    assert_eq!(ids[v], k as f32);
                }
            }
            assert_eq!(
                p["extensions"]["EXT_mesh_features"]["featureIds"][0]["label"],
                "brep_edge"
            );
            assert!(table.iter().all(|e| e["edge"].is_u64()));
        }
        assert_gltf_valid(&[&flat, &smooth]);
    }
}

/// The node tree is the STEP assembly tree and each product's mesh is written once: the
/// fixture assembly (a base and one pin product used twice, nested under the assembly
/// product) has one root, a mesh per product, a mesh node per placed body, the pin's mesh
/// referenced twice with two placements; a corpus assembly with many occurrences of few
/// products writes its triangles once per product.
#[test]
fn assembly_tree_with_one_mesh_per_product() {
    let out = tmp("tree-assembly.glb");
    let r = mesh_report(&fixture("assembly.step"), &out, &[]);
    let (doc, bin) = read_glb(&out);
    let roots = doc["scenes"][0]["nodes"].as_array().unwrap();
    assert_eq!(roots.len(), 1, "one root product");
    let root = &doc["nodes"][roots[0].as_u64().unwrap() as usize];
    assert_eq!(root["children"].as_array().unwrap().len(), 3, "{root}");
    let placed = scene_meshes(&doc, &bin);
    assert_eq!(placed.len(), r["bodies"].as_u64().unwrap() as usize);
    let meshes: BTreeSet<usize> = placed.iter().map(|p| p.1).collect();
    assert_eq!(meshes.len(), 2, "base and pin: one mesh each");
    assert_eq!(doc["meshes"].as_array().unwrap().len(), 2);
    let pins: Vec<_> = placed.iter().filter(|p| p.0.starts_with("pin")).collect();
    assert_eq!(pins.len(), 2);
    assert_eq!(pins[0].1, pins[1].1, "the pin's mesh is shared");
    assert_ne!(pins[0].2, pins[1].2, "at two placements");
    let Some(dir) = common::corpus2() else {
        eprintln!("skipped: corpus-2 not present");
        return;
    };
    // as1_asm_ug_theorem: 18 placed bodies of 5 products.
    let out = tmp("tree-as1.glb");
    let r = mesh_report(
        &dir.join("as1_asm_ug_theorem.step"),
        &out,
        &["--relative", "1e-3"],
    );
    let (doc, bin) = read_glb(&out);
    let placed = scene_meshes(&doc, &bin);
    let drawn: usize = placed.iter().map(|p| mesh_triangles(&doc, p.1)).sum();
    let stored: usize = (0..doc["meshes"].as_array().unwrap().len())
        .map(|m| mesh_triangles(&doc, m))
        .sum();
    assert_eq!(drawn as u64, r["triangles"].as_u64().unwrap());
    assert_eq!(placed.len() as u64, r["bodies"].as_u64().unwrap());
    let products = doc["meshes"].as_array().unwrap().len();
    assert!(
        products < placed.len(),
        "{products} products, {} bodies",
        placed.len()
    );
    assert!(3 * stored < drawn, "stored {stored} of {drawn} drawn");
}

/// `--instancing gpu`: sibling occurrences of one product become one node with
/// EXT_mesh_gpu_instancing whose TRANSLATION, ROTATION and SCALE give, under the parent's
/// transform, the very placements the node layout has (same meshes, same world matrices); the
/// validator finds no error or warning.
#[test]
fn gpu_instancing_keeps_every_placement() {
    let mut cases = vec![(fixture("assembly.step"), "0.05")];
    if let Some(dir) = common::corpus2() {
        cases.push((dir.join("as1_asm_ug_theorem.step"), "2"));
    }
    for (input, tol) in cases {
        let stem = input.file_stem().unwrap().to_string_lossy().into_owned();
        let nodes = tmp(&format!("inst-{stem}.nodes.glb"));
        let gpu = tmp(&format!("inst-{stem}.gpu.glb"));
        mesh_report(&input, &nodes, &["-t", tol]);
        mesh_report(&input, &gpu, &["-t", tol, "--instancing", "gpu"]);
        let (doc, bin) = read_glb(&nodes);
        let mut want: Vec<(usize, glam::DMat4)> = scene_meshes(&doc, &bin)
            .into_iter()
            .map(|(_, m, w)| (m, w))
            .collect();
        let (doc, bin) = read_glb(&gpu);
        assert!(
            doc["extensionsUsed"]
                .as_array()
                .unwrap()
                .iter()
                .any(|e| e == "EXT_mesh_gpu_instancing")
        );
        let got: Vec<(usize, glam::DMat4)> = scene_meshes(&doc, &bin)
            .into_iter()
            .map(|(_, m, w)| (m, w))
            .collect();
        // Instances: the TRANSLATION counts of the instancing nodes.
        let instanced: u64 = doc["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|n| {
                let t = &n["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["TRANSLATION"];
                t.as_u64()
                    .map(|a| doc["accessors"][a as usize]["count"].as_u64().unwrap())
            })
            .sum();
        assert!(instanced >= 2, "{stem}: no instances");
        assert_eq!(got.len(), want.len(), "{stem}: every placement once");
        // Match each placement with one of the node layout's (same mesh, same matrix).
        for (mesh, m) in &got {
            let scale = m.col(3).truncate().length().max(1.0);
            let at = want
                .iter()
                .position(|(w, x)| {
                    w == mesh
                        && (0..4).all(|c| (x.col(c) - m.col(c)).abs().max_element() < 1e-5 * scale)
                })
                .unwrap_or_else(|| {
                    panic!("{stem}: a placement of mesh {mesh} not in the node layout")
                });
            want.remove(at);
        }
        assert_gltf_valid(&[&gpu]);
    }
}

/// A real web viewer: three.js's GLTFLoader in headless Chromium loads every glTF variant
/// (default, `--normals none`, `--primitives face`, `--edges`, `--instancing gpu`, `.gltf`,
/// `--compress meshopt` alone and with the others),
/// draws the report's triangles (instances counted) and covers a good part of the picture.
/// `BUBBLEMESH_BLESS=1` rewrites the README's picture (docs/pictures/as1_asm.threejs.png,
/// from corpus-2's as1_asm_ug_theorem); renderers differ in their last bits, so it is not
/// compared byte for byte.
#[test]
fn threejs_loads_every_variant() {
    let Some(_) = threejs_renderer() else {
        return;
    };
    let mut cases: Vec<(std::path::PathBuf, &str, Vec<&str>)> = vec![];
    for (suffix, extra) in [
        ("glb", vec![]),
        ("flat.glb", vec!["--normals", "none"]),
        ("face.glb", vec!["--primitives", "face"]),
        ("edges.glb", vec!["--edges"]),
        ("gpu.glb", vec!["--instancing", "gpu"]),
        ("gpu-edges.glb", vec!["--instancing", "gpu", "--edges"]),
        ("gltf", vec![]),
        ("meshopt.glb", vec!["--compress", "meshopt"]),
        (
            "meshopt-gpu-edges.glb",
            vec!["--compress", "meshopt", "--instancing", "gpu", "--edges"],
        ),
        (
            "meshopt.gltf",
            vec!["--compress", "meshopt", "--normals", "none"],
        ),
    ] {
        cases.push((fixture("assembly.step"), suffix, extra));
    }
    let picture = common::corpus2().map(|d| d.join("as1_asm_ug_theorem.step"));
    if let Some(p) = &picture {
        cases.push((p.clone(), "glb", vec!["--relative", "1e-3"]));
        let compressed = vec!["--relative", "1e-3", "--compress", "meshopt"];
        cases.push((p.clone(), "meshopt.glb", compressed));
    }
    for (input, suffix, extra) in cases {
        let stem = input.file_stem().unwrap().to_string_lossy().into_owned();
        let out = tmp(&format!("three-{stem}.{suffix}"));
        let r = mesh_report(&input, &out, &extra);
        let png = out.with_extension("png");
        let o = threejs_renderer()
            .unwrap()
            .arg(&out)
            .arg(&png)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{stem}.{suffix}: {stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(
            v["triangles"], r["triangles"],
            "{stem}.{suffix}: three.js drew {v}"
        );
        let coverage = v["coverage"].as_f64().unwrap();
        assert!(
            coverage > 0.05,
            "{stem}.{suffix}: the model covers {coverage} of the picture"
        );
        if suffix == "glb"
            && Some(&input) == picture.as_ref()
            && std::env::var_os("BUBBLEMESH_BLESS").is_some()
        {
            std::fs::copy(&png, root().join("docs/pictures/as1_asm.threejs.png")).unwrap();
        }
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    } as u32;
    let mut out = vec![];
    for chunk in s.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let n = chunk
            .iter()
            .map(|&c| if c == b'=' { 0 } else { value(c) })
            .fold(0u32, |n, v| n << 6 | v);
        out.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
    }
    out
}

/// The Khronos glTF-Validator finds no error and no warning (degenerate triangles counted as
/// errors) in the GLB and glTF of every STEP fixture, with and without normals.
#[test]
fn gltf_validator_accepts_fixture_outputs() {
    let Some(mut validator) = gltf_validator() else {
        return;
    };
    let mut files = vec![];
    for entry in std::fs::read_dir(root().join("fixtures")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "step") {
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            for (suffix, extra) in [
                ("glb", &[][..]),
                ("gltf", &[][..]),
                ("flat.glb", &["--normals", "none"][..]),
            ] {
                let out = tmp(&format!("val-{stem}.{suffix}"));
                mesh_report(&path, &out, extra);
                files.push(out);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 27, "{} outputs", files.len());
    let o = validator.args(&files).output().expect("node runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        stdout.matches(": 0 errors, 0 warnings").count(),
        files.len(),
        "{stdout}"
    );
}

/// trimesh, an independent reader, loads the GLB with the triangle count of the report.
#[test]
fn trimesh_loads_the_glb() {
    let out = tmp("trimesh-assembly.glb");
    let r = mesh_report(&fixture("assembly.step"), &out, &[]);
    let Some(counts) = trimesh_triangle_counts(std::slice::from_ref(&out)) else {
        return;
    };
    assert_eq!(counts, [r["triangles"].as_u64().unwrap()]);
}

/// `--angle` bounds the turn of the normal along elements: on the sphere fixture with a loose
/// tolerance, the mean angle between the normals at the two ends of an edge stays under the
/// limit and the largest within half again (the bubbles are sized to it; packing spreads edge
/// lengths around the diameter), and a smaller limit gives more triangles.
#[test]
fn angle_limit_bounds_normal_turn() {
    let mut triangles = vec![];
    for angle in [0.3f64, 0.15] {
        let out = tmp(&format!("angle-{angle}.glb"));
        let arg = angle.to_string();
        let r = mesh_report(&fixture("sphere.step"), &out, &["-t", "1", "--angle", &arg]);
        let (doc, bin) = read_glb(&out);
        let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0f64);
        for p in doc["meshes"][0]["primitives"].as_array().unwrap() {
            let n = accessor_vec3(
                &doc,
                &bin,
                p["attributes"]["NORMAL"].as_u64().unwrap() as usize,
            );
            let idx = accessor_u32(&doc, &bin, p["indices"].as_u64().unwrap() as usize);
            for t in idx.chunks(3) {
                for k in 0..3 {
                    let a = n[t[k]].angle_between(n[t[(k + 1) % 3]]);
                    sum += a;
                    count += 1;
                    max = max.max(a);
                }
            }
        }
        let mean = sum / count as f64;
        assert!(mean <= angle, "angle {angle}: mean {mean}");
        assert!(max <= 1.5 * angle, "angle {angle}: max {max}");
        triangles.push(r["triangles"].as_u64().unwrap());
    }
    assert!(triangles[1] > 3 * triangles[0], "{triangles:?}");
}

/// STEP face colours become materials: dm1_asm_ideas9 (I-DEAS) colours its bodies red, orange
/// and amber; each is a material named after the file's sRGB values, whose base colour is
/// the linear value glTF asks for, and every primitive names one.
#[test]
fn step_colours_become_materials() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let out = tmp("colours.glb");
    mesh_report(&dir.join("dm1_asm_ideas9.step"), &out, &["-t", "0.5"]);
    let (doc, _) = read_glb(&out);
    let materials = doc["materials"].as_array().unwrap();
    let srgb_to_linear = |c: f64| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    for (name, srgb) in [
        ("rgba(1.000, 0.000, 0.000, 1.000)", [1.0, 0.0, 0.0]),
        ("rgba(1.000, 0.660, 0.000, 1.000)", [1.0, 0.66, 0.0]),
        ("rgba(1.000, 0.330, 0.000, 1.000)", [1.0, 0.33, 0.0]),
    ] {
        let m = materials
            .iter()
            .find(|m| m["name"] == name)
            .unwrap_or_else(|| panic!("no material {name}: {materials:?}"));
        let f = &m["pbrMetallicRoughness"]["baseColorFactor"];
        for k in 0..3 {
            let want = srgb_to_linear(srgb[k]);
            assert!((f[k].as_f64().unwrap() - want).abs() < 2e-3, "{name}: {f}");
        }
    }
    for mesh in doc["meshes"].as_array().unwrap() {
        for p in mesh["primitives"].as_array().unwrap() {
            assert!(p["material"].as_u64().unwrap() < materials.len() as u64);
        }
    }
}

/// `-f` overrides the output's extension: `-f obj` writes OBJ text and `-f glb` a GLB to files
/// named `.mesh`.
#[test]
fn format_flag_overrides_the_extension() {
    for (format, starts) in [("obj", &b"# bubblemesh"[..]), ("glb", &b"glTF"[..])] {
        let out = tmp(&format!("flag-{format}.mesh"));
        mesh_report(&fixture("cone.step"), &out, &["-f", format]);
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.starts_with(starts), "-f {format}");
    }
}

/// A meshopt-compressed GLB decoded with meshoptimizer's own decoder into the plain layout:
/// every view of EXT_meshopt_compression decoded from buffer 0 (the BIN chunk), every view
/// then in one new buffer; accessors keep their (quantized) types.
fn decode_meshopt(doc: &serde_json::Value, bin: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let mut doc = doc.clone();
    let mut out = Vec::new();
    for v in doc["bufferViews"].as_array_mut().unwrap() {
        let len = v["byteLength"].as_u64().unwrap() as usize;
        let decoded = match v
            .get("extensions")
            .map(|e| e["EXT_meshopt_compression"].clone())
        {
            Some(e) => {
                assert_eq!(e["buffer"], 0, "compressed data in the BIN chunk");
                let at = e["byteOffset"].as_u64().unwrap_or(0) as usize;
                let data = &bin[at..at + e["byteLength"].as_u64().unwrap() as usize];
                let (count, stride) = (
                    e["count"].as_u64().unwrap() as usize,
                    e["byteStride"].as_u64().unwrap() as usize,
                );
                assert_eq!(count * stride, len, "count x stride is the view's length");
                use bubblemesh::export::meshopt::Mode;
                let mode = match e["mode"].as_str().unwrap() {
                    "ATTRIBUTES" => {
                        assert_eq!(data[0], 0xa0, "vertex codec version 0");
                        Mode::Attributes { stride }
                    }
                    "TRIANGLES" => Mode::Triangles,
                    "INDICES" => Mode::Indices,
                    m => panic!("mode {m}"),
                };
                assert_eq!(
                    mode.stride(),
                    stride,
                    "the extension's stride is the mode's"
                );
                bubblemesh::export::meshopt::decode(data, mode, len).expect("the view decodes")
            }
            None => {
                let at = v["byteOffset"].as_u64().unwrap_or(0) as usize;
                assert_eq!(v["buffer"], 0);
                bin[at..at + len].to_vec()
            }
        };
        v["buffer"] = 0.into();
        v["byteOffset"] = out.len().into();
        v.as_object_mut().unwrap().remove("extensions");
        out.extend_from_slice(&decoded);
    }
    doc["buffers"] = serde_json::json!([{"byteLength": out.len()}]);
    (doc, out)
}

/// A VEC3 accessor's values as the glTF spec reads them: f32, unsigned short (not
/// normalized: grid coordinates) or signed byte (normalized: value / 127, at least -1).
fn accessor_points(doc: &serde_json::Value, bin: &[u8], index: usize) -> Vec<DVec3> {
    let a = &doc["accessors"][index];
    assert_eq!(a["type"], "VEC3");
    let normalized = a["normalized"].as_bool().unwrap_or(false);
    type Read<'a> = &'a dyn Fn(&[u8]) -> f64;
    let (size, read): (usize, Read) = match a["componentType"].as_u64() {
        Some(5126) => (4, &|b| f32::from_le_bytes(b.try_into().unwrap()) as f64),
        Some(5123) => {
            assert!(!normalized, "grid coordinates");
            (2, &|b| u16::from_le_bytes(b.try_into().unwrap()) as f64)
        }
        Some(5120) => {
            assert!(normalized, "normalized bytes");
            (1, &|b| (b[0] as i8 as f64 / 127.0).max(-1.0))
        }
        t => panic!("component type {t:?}"),
    };
    accessor_bytes(doc, bin, index, 3 * size)
        .into_iter()
        .map(|b| {
            let c = |i: usize| read(&b[i * size..(i + 1) * size]);
            DVec3::new(c(0), c(1), c(2))
        })
        .collect()
}

/// `--compress meshopt` keeps the mesh: decoded (meshoptimizer's decoder), each placed
/// mesh's faces have the plain file's triangles (the same corners, the same way round, each
/// corner moved by at most half a grid step per axis, normals within 8 bits, feature ids
/// unchanged), the quantized accessors' min and max are exact, the grid step is at most a
/// quarter of the tolerance, and vertices shared by faces stay shared (exactly equal). The
/// compressed file is smaller and the validator takes it. Checked on fixtures and a corpus
/// assembly, with and without normals, edges, GPU instancing and a primitive per face.
#[test]
fn meshopt_decodes_to_the_plain_mesh() {
    let mut cases: Vec<(std::path::PathBuf, Vec<&str>)> = vec![];
    for name in [
        "assembly.step",
        "fillet_box.step",
        "holed_plate.step",
        "torus.step",
    ] {
        cases.push((fixture(name), vec![]));
    }
    cases.push((
        fixture("assembly.step"),
        vec!["--normals", "none", "--edges"],
    ));
    cases.push((
        fixture("assembly.step"),
        vec!["--instancing", "gpu", "--edges"],
    ));
    cases.push((fixture("sphere.step"), vec!["--units", "mm", "--up", "z"]));
    cases.push((fixture("fillet_box.step"), vec!["--primitives", "face"]));
    // 50 mm across at 0.001 mm: 16 bits give steps of 0.76 um, over a quarter of it, so
    // positions stay f32.
    cases.push((fixture("holed_plate.step"), vec!["-t", "0.001"]));
    // Nodes a hundredth of the tolerance apart, closer than the grid's step: on the grid two
    // would fall on one point, so positions stay f32 (found by crosscheck_all --compressed:
    // 128 non-manifold edges where the grid was used).
    if let Some(d) = corpus() {
        cases.push((d.join("piattello_nx9.step"), vec!["-t", "0.204"]));
    }
    // The same class in a fixture our scripts make: a loft pinched to 0.1 mm, whose nodes
    // stand closer than a step (its chord ratio, 0.95, leaves slack). A fin at a pole was
    // one too until the edge field took the reader's samples (its nodes are now spaced
    // wider than a step): it is quantized, and must decode to its plain mesh.
    cases.push((fixture("pinched_loft.step"), vec![]));
    cases.push((fixture("pole_seam_fin.step"), vec![]));
    let collide = ["piattello_nx9", "pinched_loft"];
    if let Some(d) = corpus2() {
        cases.push((
            d.join("as1_asm_ug_theorem.step"),
            vec!["--relative", "1e-3"],
        ));
    }
    for (k, (input, extra)) in cases.iter().enumerate() {
        let stem = input.file_stem().unwrap().to_string_lossy().into_owned();
        let refused = extra.contains(&"0.001") || collide.contains(&stem.as_str());
        let plain = tmp(&format!("meshopt-{k}-{stem}.glb"));
        let packed = tmp(&format!("meshopt-{k}-{stem}.packed.glb"));
        let r = mesh_report(input, &plain, extra);
        let mut with = extra.clone();
        with.extend(["--compress", "meshopt"]);
        let rc = mesh_report(input, &packed, &with);
        assert_eq!(r["triangles"], rc["triangles"]);
        let what = format!("{stem} {extra:?}");
        let (pdoc, pbin) = read_glb(&plain);
        let (cdoc, cbin) = read_glb(&packed);
        // The binary chunk (small files are mostly JSON).
        let (size, packed_size) = (pbin.len(), cbin.len());
        let most = if refused { 7 } else { 5 };
        assert!(
            packed_size * 10 < size * most,
            "{what}: {packed_size} of {size} bytes"
        );
        assert_eq!(
            cdoc["extensionsRequired"],
            serde_json::json!(["KHR_mesh_quantization", "EXT_meshopt_compression"]),
            "{what}"
        );
        let (cdoc, cbin) = decode_meshopt(&cdoc, &cbin);
        let unit = if extra.contains(&"mm") { 1.0 } else { 1e-3 };
        // Each product's tolerance (bodies of one product are meshed once), by body label.
        let reports = r["body_reports"].as_array().unwrap();
        let tolerance_of = |label: &str| -> f64 {
            reports
                .iter()
                .filter(|b| label.starts_with(b["name"].as_str().unwrap()))
                .map(|b| b["tolerance"].as_f64().unwrap())
                .fold(f64::INFINITY, f64::min)
        };
        let placed = (scene_meshes(&pdoc, &pbin), scene_meshes(&cdoc, &cbin));
        assert_eq!(placed.0.len(), placed.1.len(), "{what}: placements");
        for (p, c) in placed.0.iter().zip(&placed.1) {
            assert_eq!(p.0, c.0, "{what}: the same bodies in the same order");
            let (pm, cm) = (&pdoc["meshes"][p.1], &cdoc["meshes"][c.1]);
            let first = cm["primitives"][0]["attributes"]["POSITION"]
                .as_u64()
                .unwrap();
            let quantized = cdoc["accessors"][first as usize]["componentType"] == 5123;
            assert_eq!(quantized, !refused, "{what}: positions on a grid");
            // The dequantization is a uniform scale: the grid step (placements are rigid).
            let step = c.2.x_axis.truncate().length() / p.2.x_axis.truncate().length();
            let tolerance = tolerance_of(&p.0);
            let reach = if quantized {
                assert!(step <= tolerance * unit / 4.0, "{what}: step {step}");
                step * 3f64.sqrt() / 2.0 + 1e-6 * unit
            } else {
                // f32 as they were: compressed without loss.
                0.0
            };
            assert_eq!(pm["extras"], cm["extras"], "{what}: feature tables");
            let prims = (
                pm["primitives"].as_array().unwrap(),
                cm["primitives"].as_array().unwrap(),
            );
            assert_eq!(prims.0.len(), prims.1.len());
            let mut shared = (BTreeSet::new(), BTreeSet::new());
            for (pp, cp) in prims.0.iter().zip(prims.1) {
                assert_eq!(pp["extras"], cp["extras"], "{what}: triangle ranges");
                assert_eq!(pp["mode"], cp["mode"]);
                let pos = |doc: &serde_json::Value, bin: &[u8], prim: &serde_json::Value, m| {
                    let a = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
                    let q = accessor_points(doc, bin, a);
                    // Exact min and max (the validator cannot see into compressed views).
                    for (key, pick) in [("min", f64::min as fn(f64, f64) -> f64), ("max", f64::max)]
                    {
                        // As f32 (JSON text of an f32 bound reads back within an f64 ulp).
                        let want: Vec<f32> = (0..3)
                            .map(|k| q.iter().map(|v| v[k]).reduce(pick).unwrap() as f32)
                            .collect();
                        let got: Vec<f32> = doc["accessors"][a][key]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|x| x.as_f64().unwrap() as f32)
                            .collect();
                        assert_eq!(got, want, "{key}");
                    }
                    q.iter()
                        .map(|&v| (m as &glam::DMat4).transform_point3(v))
                        .collect::<Vec<_>>()
                };
                let (ppos, cpos) = (pos(&pdoc, &pbin, pp, &p.2), pos(&cdoc, &cbin, cp, &c.2));
                let key = |v: DVec3| [v.x, v.y, v.z].map(f64::to_bits);
                shared.0.extend(ppos.iter().map(|&v| key(v)));
                shared.1.extend(cpos.iter().map(|&v| key(v)));
                let index = |doc: &serde_json::Value, bin: &[u8], prim: &serde_json::Value| {
                    accessor_u32(doc, bin, prim["indices"].as_u64().unwrap() as usize)
                };
                let (pidx, cidx) = (index(&pdoc, &pbin, pp), index(&cdoc, &cbin, cp));
                assert_eq!(pidx.len(), cidx.len());
                let width = if cp["mode"] == 1 { 2 } else { 3 };
                // Triangle ranges per face, segment ranges per model edge.
                let ranges_key = if width == 3 { "faces" } else { "edges" };
                let ranges: Vec<(usize, usize)> = match cp["extras"][ranges_key].as_array() {
                    Some(r) => r
                        .iter()
                        .map(|r| {
                            (
                                r[1].as_u64().unwrap() as usize,
                                r[2].as_u64().unwrap() as usize,
                            )
                        })
                        .collect(),
                    None => vec![(0, pidx.len() / width)],
                };
                // A triangle (or segment) as its plain corners' positions, from its lowest
                // (corners at one position are the same corner: a closed edge's ends).
                let canonical = |t: &[usize]| {
                    let mut t: Vec<[u64; 3]> = t.iter().map(|&i| key(ppos[i])).collect();
                    if width == 3 {
                        let k = (0..3).min_by_key(|&k| t[k]).unwrap();
                        t.rotate_left(k);
                    } else {
                        t.sort();
                    }
                    t
                };
                // Within each range, each compressed vertex is the plain vertex of that range
                // nearest to it (a bucket grid), within the reach; the range's triangles, as
                // plain vertices, are the plain file's.
                let cell = |v: DVec3| {
                    (v / (4.0 * reach).max(1e-6 * unit))
                        .floor()
                        .as_ivec3()
                        .to_array()
                };
                let mut to_plain = vec![usize::MAX; cpos.len()];
                for (first, count) in ranges {
                    let span = first * width..(first + count) * width;
                    let mut buckets = std::collections::HashMap::<[i32; 3], Vec<usize>>::new();
                    for &i in &pidx[span.clone()] {
                        buckets.entry(cell(ppos[i])).or_default().push(i);
                    }
                    for &i in &cidx[span.clone()] {
                        let (v, c) = (cpos[i], cell(cpos[i]));
                        let mut best = (f64::INFINITY, usize::MAX);
                        for dx in -1..=1 {
                            for dy in -1..=1 {
                                for dz in -1..=1 {
                                    let at = [c[0] + dx, c[1] + dy, c[2] + dz];
                                    for &j in buckets.get(&at).into_iter().flatten() {
                                        let d = ppos[j].distance(v);
                                        if d < best.0 {
                                            best = (d, j);
                                        }
                                    }
                                }
                            }
                        }
                        assert!(
                            best.0 <= reach,
                            "{what}: a vertex moved {} > {reach}",
                            best.0
                        );
                        to_plain[i] = best.1;
                    }
                    let mut a: Vec<Vec<[u64; 3]>> =
                        pidx[span.clone()].chunks(width).map(canonical).collect();
                    let mut b: Vec<Vec<[u64; 3]>> = cidx[span]
                        .chunks(width)
                        .map(|t| canonical(&t.iter().map(|&i| to_plain[i]).collect::<Vec<_>>()))
                        .collect();
                    a.sort();
                    b.sort();
                    assert_eq!(a, b, "{what}: a face's triangles");
                }
                if let Some(na) = cp["attributes"]["NORMAL"].as_u64() {
                    let pn = accessor_points(
                        &pdoc,
                        &pbin,
                        pp["attributes"]["NORMAL"].as_u64().unwrap() as usize,
                    );
                    let cn = accessor_points(&cdoc, &cbin, na as usize);
                    for (i, n) in cn.iter().enumerate() {
                        let m = pn[to_plain[i]];
                        assert!(n.normalize().dot(m) > 0.9999, "{what}: normal {n} for {m}");
                    }
                }
                if let Some(fa) = cp["attributes"]["_FEATURE_ID_0"].as_u64() {
                    let pf = accessor_f32(
                        &pdoc,
                        &pbin,
                        pp["attributes"]["_FEATURE_ID_0"].as_u64().unwrap() as usize,
                    );
                    let cf = accessor_f32(&cdoc, &cbin, fa as usize);
                    for (i, f) in cf.iter().enumerate() {
                        assert_eq!(*f, pf[to_plain[i]], "{what}: feature id");
                    }
                }
            }
            assert_eq!(shared.0.len(), shared.1.len(), "{what}: distinct positions");
        }
    }
    let packed: Vec<_> = (0..cases.len())
        .map(|k| {
            let stem = cases[k]
                .0
                .file_stem()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            tmp(&format!("meshopt-{k}-{stem}.packed.glb"))
        })
        .collect();
    assert_gltf_valid(&packed);
}

/// Issue 33 (b2_cascade4, found by the cross-check): fixtures/tiny_edge_cube.step is a cube
/// whose corner is two vertices 2e-7 mm apart, joined by an edge of that length. As two
/// nodes, the triangles on that edge were slivers that the GLB's 32-bit floats made
/// degenerate, and three mesh edges non-manifold, although the report (in f64) said
/// watertight. Vertices across an edge shorter than 1e-5 of the tolerance are one node: the
/// GLB, read as stored, is closed with no degenerate triangle.
#[test]
fn vertices_across_an_edge_of_no_measurable_length_are_one_node() {
    let glb = tmp("tiny_edge_cube.glb");
    let r = mesh_report(
        &fixture("tiny_edge_cube.step"),
        &glb,
        &["-t", "0.05", "--normals", "none"],
    );
    assert_eq!(
        (&r["status"], &r["watertight"]),
        (&"ok".into(), &true.into())
    );
    let (doc, bin) = read_glb(&glb);
    let bodies = glb_bodies(&doc, &bin, false);
    assert_eq!(bodies.len(), 1);
    let (_, positions, tris, _) = &bodies[0];
    assert_eq!(check_closed(positions, tris), (0, 0, 0));
}
