//! `bubblemesh mesh` end to end: the real binary on the project's fixtures (and the corpus
//! when present): watertight, consistently oriented, 2-manifold closed solids, chord error
//! within the tolerance on dense samples, nodes on every trimming and inside curve, reports
//! consistent with the files, byte-identical output whatever the thread count, and a batch
//! that survives a broken file.

mod common;

use bubblemesh::mesh::tessellate::{FaceStatus, MeshOptions, tessellate};
use bubblemesh::metric::MetricOptions;
use common::*;
use glam::DVec3;
use std::path::PathBuf;

const CLOSED: [&str; 9] = [
    "holed_plate.step",
    "sliver_step.step",
    "holed_plate_inch.step",
    "sphere.step",
    "torus.step",
    "cone.step",
    "fillet_box.step",
    "lofted.step",
    "assembly.step",
];

/// Every closed fixture meshes through the binary to a closed, oriented, 2-manifold OBJ with no
/// degenerate triangle, outward normals (positive enclosed volume), and a report whose counts
/// equal the file's and whose sampled chord error is within the tolerance.
#[test]
fn closed_fixtures_mesh_watertight() {
    for name in CLOSED {
        let out = tmp(&format!("{name}.obj"));
        let report = tmp(&format!("{name}.json"));
        let o = bubblemesh!(
            "mesh",
            fixture(name),
            "-o",
            out,
            "-t",
            "0.05",
            "--report",
            report,
            "-q"
        );
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let obj = read_obj(&out);
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        let r = &r[0];
        assert_eq!(r["status"], "ok", "{name}: {}", r["error"]);
        assert_eq!(
            r["vertices"].as_u64().unwrap() as usize,
            obj.positions.len(),
            "{name}"
        );
        let tris: usize = obj.objects.iter().map(|o| o.len()).sum();
        assert_eq!(r["triangles"].as_u64().unwrap() as usize, tris, "{name}");
        assert_eq!(
            r["bodies"].as_u64().unwrap() as usize,
            obj.objects.len(),
            "{name}"
        );
        assert!(r["watertight"].as_bool().unwrap(), "{name}");
        assert!(
            r["max_chord_error"].as_f64().unwrap() <= 0.05 * (1.0 + 1e-9),
            "{name}"
        );
        for (k, t) in obj.objects.iter().enumerate() {
            assert_eq!(
                check_closed(&obj.positions, t),
                (0, 0, 0),
                "{name} body {k}"
            );
            // Outward orientation: the enclosed volume is positive.
            let vol = volume(&obj.positions, t);
            assert!(vol > 0.0, "{name} body {k}: volume {vol}");
        }
    }
}

/// Dense samples on the fixtures: within the tolerance. The mesher checks centroids and edge
/// midpoints; elsewhere in a triangle the deviation is at most that of its worst sample for a
/// smooth surface (within 5%).
#[test]
fn chord_error_within_tolerance_on_dense_samples() {
    for name in [
        "torus.step",
        "sphere.step",
        "fillet_box.step",
        "lofted.step",
        "cone.step",
    ] {
        let model = bubblemesh::io::read_model(&fixture(name)).unwrap();
        let opts = MeshOptions {
            metric: MetricOptions {
                tolerance: 0.05,
                ..MetricOptions::DEFAULT
            },
            ..MeshOptions::DEFAULT
        };
        let worst = dense_chord_ratio(name, &model, &opts);
        eprintln!("{name}: dense-sample chord error {worst:.3} of the tolerance");
        assert!(worst <= 1.05, "{name}: {worst} of the tolerance");
    }
}

/// Dense samples on corpus files of every kind of surface (analytic, NURBS-heavy from Rhino,
/// Alias, Onshape and Fusion), each body at 1e-3 of its size: within the tolerance as above.
#[test]
fn corpus_chord_error_on_dense_samples() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    for name in [
        "torus_freecad",
        "sphere_fusion",
        "cone_fusion",
        "periodic_fusion",
        "screw_fusion",
        "fusee_rhino",
        "key_alias",
        "wing_fuselage_onshape",
        "abc0035_onshape",
    ] {
        let model = bubblemesh::io::read_model(&dir.join(format!("{name}.step"))).unwrap();
        let opts = MeshOptions {
            relative: Some(1e-3),
            ..MeshOptions::DEFAULT
        };
        let worst = dense_chord_ratio(name, &model, &opts);
        eprintln!("{name}: dense-sample chord error {worst:.3} of the tolerance");
        assert!(worst <= 1.05, "{name}: {worst} of the tolerance");
    }
}

/// The paper-like patch fixtures: every node of every trimming curve, inside curve and inside
/// vertex is a mesh vertex lying on its curve (distance < 1e-9 of the model size).
#[test]
fn nodes_lie_on_trimming_and_inside_curves() {
    for name in [
        "bicubic.json",
        "mesh3_trimmed.json",
        "mesh5_domain.json",
        "two_patches.json",
    ] {
        let model = bubblemesh::io::read_model(&fixture(name)).unwrap();
        let size = model.extent();
        let tess = tessellate(&model, &MeshOptions::DEFAULT, None);
        let mut used = std::collections::HashSet::new();
        for fm in &tess.faces {
            assert_eq!(fm.status, FaceStatus::Ok, "{name}");
            for t in &fm.triangles {
                for &i in t {
                    if (i as usize) < fm.fixed() {
                        used.insert(fm.global[i as usize]);
                    }
                }
            }
        }
        for fm in &tess.faces {
            for (i, g) in fm.global.iter().enumerate() {
                assert_eq!(fm.points[i], tess.nodes.points[*g as usize], "{name}");
            }
        }
        for (e, en) in tess.edges.iter().enumerate() {
            let edge = &model.edges[e];
            let curve = &model.curves[edge.curve.index()];
            for k in 0..en.t.len() {
                let id = tess
                    .nodes
                    .edge_node(&model, bubblemesh::model::EdgeId(e as u32), k);
                assert!(
                    used.contains(&id),
                    "{name}: edge {e} node {k} not in the mesh"
                );
                // The node is the curve's point at its packed parameter (a shifted id would
                // name another edge's node), and the faces' meshes carry that very position.
                let p = tess.nodes.points[id as usize];
                assert!(
                    p.distance(curve.point(en.t[k])) < 1e-9 * size,
                    "{name}: edge {e} node {k} off its curve"
                );
            }
        }
        for f in &model.faces {
            for (v, _) in &f.inside_vertices {
                assert!(used.contains(&v.0), "{name}: inside vertex not in the mesh");
            }
        }
        let inside = model
            .faces
            .iter()
            .map(|f| f.inside_curves.len())
            .sum::<usize>()
            + model
                .faces
                .iter()
                .map(|f| f.inside_vertices.len())
                .sum::<usize>();
        if name == "mesh3_trimmed.json" || name == "mesh5_domain.json" {
            assert!(inside > 0, "{name} has inside curves or vertices");
        }
    }
}

/// The same input and options give byte-identical output with one thread and with two, in
/// every format.
#[test]
fn output_is_identical_across_thread_counts() {
    for ext in ["obj", "glb", "gltf"] {
        output_is_identical_across_thread_counts_in(ext);
    }
}

fn output_is_identical_across_thread_counts_in(ext: &str) {
    let mut outs = vec![];
    for threads in ["1", "2"] {
        let out = tmp(&format!("det{threads}.{ext}"));
        let o = bubblemesh!(
            "mesh",
            fixture("fillet_box.step"),
            "-o",
            out,
            "--threads",
            threads,
            "-q"
        );
        assert!(o.status.success());
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(
        outs[0] == outs[1],
        "{ext} outputs differ between 1 and 2 threads"
    );
}

/// A batch over a directory with one broken file: exit code 1, the good file's mesh written,
/// no output (not even a partial one) for the broken file, whose name is in the error.
#[test]
fn batch_survives_a_broken_file() {
    let dir = tmp("batch-in");
    let out = tmp("batch-out");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(fixture("cone.step"), dir.join("good.step")).unwrap();
    let mut bad = std::fs::read(fixture("cone.step")).unwrap();
    bad.truncate(bad.len() / 2);
    std::fs::write(dir.join("broken.step"), bad).unwrap();
    let o = bubblemesh!("mesh", dir, "-o", out, "-q");
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("broken.step"), "{stderr}");
    // A directory batch defaults to GLB.
    assert!(out.join("good.glb").exists());
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(
        names,
        vec!["good.glb".to_string()],
        "no partial or temporary file"
    );
}

/// Every file of the corpus (when present) whose B-rep OpenCASCADE finds valid meshes at a
/// tolerance of 1e-3 of each body's size with every face ok, every body of closed shells
/// watertight (open shells manifold) and the sampled chord error within each face's
/// tolerance.
#[test]
fn corpus_closed_solids_mesh_watertight() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let out = tmp("corpus");
    let report = tmp("corpus.json");
    let o = bubblemesh!(
        "mesh",
        dir,
        "-o",
        out,
        "--relative",
        "1e-3",
        "--report",
        report,
        "-q"
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let reports: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let manifest = read_tsv(&dir.join("MANIFEST.tsv"));
    assert_eq!(reports.len(), manifest.len());
    let mut problems = vec![];
    for r in &reports {
        let name = common::input_stem(r);
        if manifest[&name]["brep_valid"] != "True" {
            continue;
        }
        if r["status"] != "ok" {
            problems.push(format!("{name}: {} {}", r["status"], r["error"]));
            continue;
        }
        if !r["watertight"].as_bool().unwrap() {
            problems.push(format!(
                "{name}: not watertight ({} boundary, {} non-manifold)",
                r["boundary_edges"], r["nonmanifold_edges"]
            ));
        }
        assert_eq!(r["relative"].as_f64(), Some(1e-3), "{name}");
        // Only turbine_euclid's file has faces whose senses disagree with their neighbours
        // (its cone faces #10986 and #11034, faces 34 and 35): they alone are turned over.
        let flipped: Vec<u64> = r["body_reports"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|b| b["flipped_faces"].as_array().unwrap().clone())
            .map(|f| f.as_u64().unwrap())
            .collect();
        let expected: Vec<u64> = if name == "turbine_euclid" {
            vec![34, 35]
        } else {
            vec![]
        };
        if flipped != expected {
            problems.push(format!("{name}: faces {flipped:?} turned over"));
        }
        // Each body's tolerance is 1e-3 of its own size: the ratio to it is what counts.
        if r["chord_ratio"].as_f64().unwrap() > 1.0 + 1e-6 {
            problems.push(format!(
                "{name}: chord {} of the tolerance",
                r["chord_ratio"]
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // Every GLB written (all 32 files, valid B-rep or not) passes the Khronos validator, and
    // trimesh reads each with the report's triangle count.
    let glbs: Vec<PathBuf> = reports
        .iter()
        .filter_map(|r| r["output"].as_str().map(PathBuf::from))
        .collect();
    assert_eq!(glbs.len(), reports.len(), "a file without output");
    assert_gltf_valid(&glbs);
    if let Some(counts) = trimesh_triangle_counts(&glbs) {
        let differ: Vec<String> = reports
            .iter()
            .zip(&counts)
            .filter(|(r, n)| r["triangles"].as_u64() != Some(**n))
            .map(|(r, n)| format!("{}: trimesh {n}, report {}", r["input"], r["triangles"]))
            .collect();
        assert!(differ.is_empty(), "trimesh triangle counts: {differ:?}");
    }
}

/// The paper's quality measures (eqs. 20-21) on its kinds of mesh, through the binary:
/// Mesh 1 (a bicubic patch, isotropic graded by eq. 22, about 2,500 nodes), Mesh 3 (a trimmed
/// patch with an inside curve and vertex under a constant anisotropic field, about 430 nodes),
/// where the paper reached eps_t 0.269 and 0.247, and Mesh 5 (a graded anisotropic 2D domain
/// with three sources, sized for the paper's 1,454 nodes): eps_t <= 0.25 and eps_g <= 0.02
/// on each, as the issue asks, with the default Euler steps and with the paper's RK4
/// (`--relaxation dynamics`).
#[test]
fn paper_quality_measures() {
    let cases: [(&str, &[&str], f64, f64); 3] = [
        (
            "bicubic.json",
            &["--metric", "isotropic", "-t", "0.01"],
            0.25,
            0.02,
        ),
        ("mesh3_trimmed.json", &["-t", "0.1"], 0.25, 0.02),
        ("mesh5_domain.json", &["-t", "0.1"], 0.25, 0.02),
    ];
    for ((name, extra, max_t, max_g), relaxation) in cases
        .into_iter()
        .flat_map(|c| ["euler", "dynamics"].map(|r| (c, r)))
    {
        let extra = [extra, &["--relaxation", relaxation]].concat();
        let out = tmp(&format!("q-{relaxation}-{name}.obj"));
        let r = mesh_report(&fixture(name), &out, &extra);
        let (et, eg) = (r["eps_t"].as_f64().unwrap(), r["eps_g"].as_f64().unwrap());
        assert!(
            et <= max_t && eg <= max_g,
            "{name}, {relaxation}: eps_t {et}, eps_g {eg}"
        );
        let nodes = r["vertices"].as_u64().unwrap();
        assert!(nodes > 300, "{name}: a mesh of the paper's size");
        if name == "mesh5_domain.json" {
            assert!(
                nodes.abs_diff(1454) < 145,
                "{name}: {nodes} nodes, the paper's 1,454"
            );
        }
    }
}

/// `--svg DIR` writes one picture per face with one ellipse per node; `--iterations N` caps
/// each face's relaxation; the report's per-body lines add up to the file's figures, and a
/// body of open shells is counted in `open_bodies` without making the file "not watertight".
#[test]
fn svg_iterations_and_body_reports() {
    let svg = tmp("svg-out");
    let out = tmp("svg.obj");
    let r = mesh_report(
        &fixture("mesh3_trimmed.json"),
        &out,
        &[
            "-t",
            "0.1",
            "--svg",
            svg.to_str().unwrap(),
            "--iterations",
            "5",
        ],
    );
    let face = &r["face_reports"][0];
    // Up to two re-packings, each capped at 5 iterations.
    assert!(face["iterations"].as_u64().unwrap() <= 15, "{face}");
    let picture = std::fs::read_to_string(svg.join("mesh3_trimmed.face0.svg")).unwrap();
    assert!(picture.starts_with("<svg"));
    assert_eq!(
        picture.matches("<ellipse").count() as u64,
        face["nodes"].as_u64().unwrap(),
        "one bubble per node"
    );
    for (name, open) in [("assembly.step", 0), ("open_shell.step", 1)] {
        let r = &mesh_report(
            &fixture(name),
            &tmp(&format!("bodies-{name}.obj")),
            &["-t", "0.1"],
        );
        let bodies = r["body_reports"].as_array().unwrap();
        assert_eq!(bodies.len() as u64, r["bodies"].as_u64().unwrap(), "{name}");
        let sum = |k: &str| bodies.iter().map(|b| b[k].as_u64().unwrap()).sum::<u64>();
        assert_eq!(sum("triangles"), r["triangles"].as_u64().unwrap(), "{name}");
        assert_eq!(sum("vertices"), r["vertices"].as_u64().unwrap(), "{name}");
        assert_eq!(r["open_bodies"].as_u64().unwrap(), open, "{name}");
        assert!(r["watertight"].as_bool().unwrap(), "{name}");
        if open == 1 {
            assert!(
                r["boundary_edges"].as_u64().unwrap() > 0,
                "an open shell has free edges"
            );
            assert!(!bodies[0]["closed"].as_bool().unwrap());
        }
    }
}

/// Loops that touch at a vertex lying in the middle of another loop's edge (a hole touching
/// the outer loop, a hole touching a hole: fixtures/touching_loops.json) mesh with the pinch
/// as one shared node: the face is ok, its mesh covers exactly the plate less the two holes
/// (1600 - 150 - 120 mm^2), and every mesh edge is used once (the loops) or twice, each way.
#[test]
fn touching_loops_pinch_at_one_node() {
    let out = tmp("touching.obj");
    let r = mesh_report(
        &fixture("touching_loops.json"),
        &out,
        &["-t", "0.05", "--max-size", "3"],
    );
    assert_eq!(r["status"], "ok", "{}", r["error"]);
    let obj = read_obj(&out);
    let tris = &obj.objects[0];
    let area = area_along(&obj.positions, tris, DVec3::Z);
    assert!((area - 1330.0).abs() < 1e-6, "area {area}");
    let (_, nonmanifold, degenerate) = check_closed(&obj.positions, tris);
    assert_eq!((nonmanifold, degenerate), (0, 0));
    // Each pinch is one vertex, used by triangles on both sides of it.
    for pinch in [DVec3::new(20.0, 0.0, 0.0), DVec3::new(20.0, 15.0, 0.0)] {
        let ids: Vec<usize> = (0..obj.positions.len())
            .filter(|&i| obj.positions[i].distance(pinch) < 1e-9)
            .collect();
        assert_eq!(ids.len(), 1, "pinch {pinch}: {ids:?}");
        let around = tris.iter().filter(|t| t.contains(&ids[0])).count();
        assert!(around >= 2, "pinch {pinch}: {around} triangles");
    }
}

/// Meshes fixture `name` with the default options and with `option` added (files tagged
/// `tag`), through the binary: the two GLBs differ (the option changes the mesh, `what`) and
/// both are watertight, every face ok and within the tolerance. Returns both reports.
fn default_and_with(
    name: &str,
    tag: &str,
    option: &[&str],
    what: &str,
) -> (serde_json::Value, serde_json::Value) {
    let input = fixture(name);
    let base_out = tmp(&format!("{tag}-default-{name}.glb"));
    let with_out = tmp(&format!("{tag}-option-{name}.glb"));
    let base = mesh_report(&input, &base_out, &[]);
    let with = mesh_report(&input, &with_out, option);
    assert_ne!(
        std::fs::read(&base_out).unwrap(),
        std::fs::read(&with_out).unwrap(),
        "{name}: {what}"
    );
    for r in [&base, &with] {
        assert_eq!(r["watertight"], true, "{name}");
        assert_eq!(r["faces_degraded"], 0, "{name}");
        assert_eq!(r["faces_failed"], 0, "{name}");
        assert!(
            r["chord_ratio"].as_f64().unwrap() <= 1.0 + 1e-6,
            "{name}: {r}"
        );
    }
    (base, with)
}

/// `--relaxation dynamics` (the paper's RK4) against the default Euler steps, through the
/// binary: on the torus and the bicubic patch both meshes are watertight with every face ok
/// and within the tolerance, they differ, and every packed face reports its force sums per
/// bubble, RK4's over twice Euler's (four sums a step for every bubble, against one for
/// those not frozen: 305 and 52 on the torus at 0.05 mm). An unknown value is a usage error.
#[test]
fn relaxation_dynamics_through_the_cli() {
    for name in ["torus.step", "bicubic.json"] {
        let (euler, rk4) = default_and_with(
            name,
            "relax",
            &["--relaxation", "dynamics"],
            "the integrator changes the mesh",
        );
        let per_bubble = |r: &serde_json::Value| -> Vec<f64> {
            r["face_reports"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|f| f["from_boundary"] == false)
                .map(|f| f["force_evaluations_per_bubble"].as_f64().unwrap())
                .collect()
        };
        let (e, d) = (per_bubble(&euler), per_bubble(&rk4));
        assert!(!e.is_empty() && e.len() == d.len(), "{name}: {e:?} {d:?}");
        for (e, d) in e.iter().zip(&d) {
            assert!(*e > 0.0 && *d > 2.0 * e, "{name}: Euler {e}, RK4 {d}");
        }
    }
    let o = bubblemesh!("mesh", "--relaxation", "verlet", "x.step");
    assert_eq!(
        o.status.code(),
        Some(2),
        "an unknown relaxation is a usage error"
    );
}

/// Footnote c's tensor through the CLI (`--flip-tensor average`): on the torus and the bicubic
/// patch the mesh differs from the default's and is still watertight with every face ok and
/// within the tolerance, by the report and on dense samples of the same options. (Which is
/// more regular depends on the field: at 0.05 mm the torus's eps_t 0.269 -> 0.251, eps_g
/// 0.0214 -> 0.0210; the bicubic's eps_t 0.562 -> 0.474 but eps_g 0.0429 -> 0.0464.)
#[test]
fn flip_tensor_average_through_the_cli() {
    for name in ["torus.step", "bicubic.json"] {
        let input = fixture(name);
        default_and_with(
            name,
            "flip",
            &["--flip-tensor", "average"],
            "the averaged tensor changes the mesh",
        );
        let model = bubblemesh::io::read_model(&input).unwrap();
        let mut opts = MeshOptions::with_tolerance(0.05);
        opts.faces.flip_tensor = bubblemesh::mesh::delaunay::FlipTensor::Average;
        let worst = dense_chord_ratio(name, &model, &opts);
        assert!(
            worst <= 1.05,
            "{name}: dense samples {worst} of the tolerance"
        );
    }
    let o = bubblemesh!("mesh", "--flip-tensor", "mean", "x.step");
    assert_eq!(
        o.status.code(),
        Some(2),
        "an unknown tensor is a usage error"
    );
}
