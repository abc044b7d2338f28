//! `bubblemesh info` on the project's own fixtures, compared with what OpenCASCADE reads from
//! the same files (fixtures/MANIFEST.tsv, written by scripts/make_fixtures.py), and on bad
//! input. Runs the real binary.

mod common;

use bubblemesh::model::{CoedgeKind, FaceId, Model};
use common::*;
use std::path::Path;

fn model(name: &str) -> Model {
    let m = bubblemesh::io::read_model(&fixture(name)).unwrap_or_else(|e| panic!("{e}"));
    let bad = m.check();
    assert!(bad.is_empty(), "{name}: model check failed: {bad:#?}");
    m
}

/// Area of all placed faces by quadrature over their (u, v) loops.
fn placed_area(m: &Model) -> f64 {
    m.bodies
        .iter()
        .flat_map(|b| m.part_faces(b.part))
        .map(|f| m.approximate_area(f, 400))
        .sum()
}

/// Bounding box of every vertex and loop sample, placed.
fn placed_bbox(m: &Model) -> [f64; 6] {
    let mut bb = [
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for b in &m.bodies {
        for f in m.part_faces(b.part) {
            let face = &m.faces[f.index()];
            let s = m.surface(face);
            for l in &face.loops {
                for q in l.polygon() {
                    let p = b.placement.transform_point3(s.point(q.x, q.y));
                    for k in 0..3 {
                        bb[k] = bb[k].min(p[k]);
                        bb[k + 3] = bb[k + 3].max(p[k]);
                    }
                }
            }
        }
    }
    bb
}

#[test]
fn step_fixtures_read_as_opencascade_reads_them() {
    let manifest = read_tsv(&fixture("MANIFEST.tsv"));
    let mut names: Vec<&String> = manifest.keys().collect();
    names.sort();
    let paths: Vec<_> = names
        .iter()
        .map(|n| fixture(&format!("{n}.step")))
        .collect();
    let refs: Vec<&Path> = paths.iter().map(|p| p.as_path()).collect();
    let (code, reports, stderr) = info_json(&refs);
    assert_eq!(code, 0, "{stderr}");
    for (name, r) in names.iter().zip(&reports) {
        let occ = &manifest[*name];
        let n = |k: &str| occ[k].parse::<u64>().unwrap();
        // seam_vertex_twins says that two of its vertices are one (its test);
        // seam_crossing_shell that its cylinder's loops do not close in (u, v) (the face the
        // mesher splits at its seam, its test).
        let status = if ["seam_vertex_twins", "seam_crossing_shell"].contains(&name.as_str()) {
            "warnings"
        } else {
            "ok"
        };
        assert_eq!(r["status"], status, "{name}: {r:#}");
        // Every face of the file, once, and placed as OpenCASCADE places them. Its reader
        // can split a face on reading (seam_vertex_twins: one sphere face into two, 8 faces
        // from the file's 7); where it did, its counts are not the file's, and the file's
        // face entities are the measure.
        assert_eq!(
            r["faces_in_file"].as_u64().unwrap(),
            n("step_faces"),
            "{name}: the file's faces"
        );
        let split = n("faces") > r["faces"].as_u64().unwrap()
            && r["faces_in_file"] == r["faces_unique"]
            && n("step_faces") == r["faces"].as_u64().unwrap();
        if !split {
            assert_eq!(r["faces"].as_u64().unwrap(), n("faces"), "{name}: faces");
            for k in SURFACE_KINDS {
                assert_eq!(
                    r["faces_by_type"][k].as_u64().unwrap(),
                    n(&format!("f_{k}")),
                    "{name}: {k} faces"
                );
            }
        }
        assert_eq!(
            r["shells"].as_array().unwrap().len() as u64,
            n("shells"),
            "{name}: shells"
        );
        let closed = r["shells"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["closed"] == true)
            .count() as u64;
        assert_eq!(
            closed,
            n("solids"),
            "{name}: closed shells vs OpenCASCADE solids"
        );
        // The (u, v) loops bound exactly the faces' area (1% is the quadrature's own error).
        let m = model(&format!("{name}.step"));
        let area = placed_area(&m);
        let occ_area: f64 = occ["area_mm2"].parse().unwrap();
        assert!(
            (area - occ_area).abs() < 0.01 * occ_area,
            "{name}: area {area} vs OpenCASCADE {occ_area}"
        );
    }
}

/// Units: the inch file is the millimetre file's numbers in inches, 25.4 times larger.
#[test]
fn inch_file_is_converted_to_millimetres() {
    let mm = model("holed_plate.step");
    let inch = model("holed_plate_inch.step");
    let (a, b) = (placed_bbox(&mm), placed_bbox(&inch));
    for k in 0..6 {
        assert!(
            (b[k] - 25.4 * a[k]).abs() < 1e-6 * 25.4 * 60.0,
            "bbox {k}: {} vs {}",
            b[k],
            25.4 * a[k]
        );
    }
    let (_, r, _) = info_json(&[&fixture("holed_plate_inch.step")]);
    assert_eq!(r[0]["units"], "inch");
    assert_eq!(r[0]["unit_mm"], 25.4);
}

/// Assembly: one body per placed instance, named after its product, placed where
/// OpenCASCADE places it (bounding box), the pin rotated 30 degrees.
#[test]
fn assembly_instances_are_placed() {
    let m = model("assembly.step");
    assert_eq!(m.bodies.len(), 3);
    let names: Vec<_> = m
        .bodies
        .iter()
        .map(|b| (b.name.as_str(), b.instance.as_deref()))
        .collect();
    assert_eq!(
        names,
        vec![
            ("base", Some("base")),
            ("pin_right", Some("pin_left")),
            ("pin_right", Some("pin_right"))
        ]
    );
    // The two pins share one part (instanced), placed differently.
    assert_eq!(m.bodies[1].part, m.bodies[2].part);
    assert!(
        (m.bodies[1].placement.translation - glam::DVec3::new(-10.0, 0.0, 10.0)).length() < 1e-9
    );
    let rot = m.bodies[2].placement.matrix3.x_axis;
    assert!(
        (rot.y.atan2(rot.x).to_degrees() - 30.0).abs() < 1e-6,
        "{rot}"
    );
    let occ = read_tsv(&fixture("MANIFEST.tsv"));
    let want: Vec<f64> = occ["assembly"]["bbox_mm"]
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let got = placed_bbox(&m);
    for k in 0..6 {
        assert!(
            (got[k] - want[k]).abs() < 1e-6,
            "bbox {k}: {} vs {}",
            got[k],
            want[k]
        );
    }
}

/// A seam: each cylinder wall of the plate uses its seam edge twice, once on each side of
/// the (u, v) domain.
#[test]
fn cylinder_seam_is_used_twice_one_period_apart() {
    let m = model("holed_plate.step");
    let mut seen = 0;
    for f in &m.faces {
        if m.surface(f).kind() != bubblemesh::geom::SurfaceKind::Cylinder {
            continue;
        }
        let l = &f.loops[0];
        let mut uses: std::collections::HashMap<u32, Vec<f64>> = Default::default();
        for c in &l.coedges {
            if let CoedgeKind::Edge { edge, .. } = c.kind {
                uses.entry(edge.0).or_default().push(c.uv[0].x);
            }
        }
        let seam: Vec<_> = uses.values().filter(|u| u.len() == 2).collect();
        assert_eq!(seam.len(), 1, "one seam edge per wall");
        assert!(((seam[0][0] - seam[0][1]).abs() - std::f64::consts::TAU).abs() < 1e-9);
        seen += 1;
    }
    assert_eq!(seen, 2);
}

/// Poles: the sphere's loop has both poles as (u, v) segments, the cone its apex.
#[test]
fn poles_are_boundary_segments() {
    let count = |m: &Model| {
        m.faces
            .iter()
            .flat_map(|f| &f.loops)
            .flat_map(|l| &l.coedges)
            .filter(|c| matches!(c.kind, CoedgeKind::Pole { .. }))
            .count()
    };
    assert_eq!(count(&model("sphere.step")), 2);
    assert_eq!(count(&model("cone.step")), 1);
    assert_eq!(
        count(&model("fillet_box.step")),
        8,
        "one pole per corner sphere"
    );
}

/// A face with holes: the plate's top and bottom faces have one outer loop and two holes,
/// the holes running the other way.
#[test]
fn faces_with_holes_have_outer_loop_first() {
    let m = model("holed_plate.step");
    let holed: Vec<_> = m.faces.iter().filter(|f| f.loops.len() == 3).collect();
    assert_eq!(holed.len(), 2);
    for f in holed {
        let s = if f.same_sense { 1.0 } else { -1.0 };
        assert!(f.loops[0].uv_area * s > 0.0);
        assert!(
            f.loops[1..]
                .iter()
                .all(|l| l.uv_area * s < 0.0 && l.uv_area.abs() < f.loops[0].uv_area.abs())
        );
    }
}

#[test]
fn open_shell_is_reported_open() {
    let (_, r, _) = info_json(&[&fixture("open_shell.step")]);
    assert_eq!(r[0]["shells"][0]["closed"], false);
    assert_eq!(r[0]["faces"], 1);
}

/// The torus is bounded by a seam in each direction: its (u, v) loop is the full period
/// square, and the area is 4 pi^2 R r.
#[test]
fn torus_covers_its_whole_domain() {
    let m = model("torus.step");
    let area = m.approximate_area(FaceId(0), 400);
    let exact = 4.0 * std::f64::consts::PI.powi(2) * 20.0 * 5.0;
    assert!((area - exact).abs() < 1e-3 * exact, "{area} vs {exact}");
}

#[test]
fn patch_fixtures_keep_trims_inside_curves_and_vertices() {
    let m = model("mesh3_trimmed.json");
    let f = &m.faces[0];
    assert_eq!(f.loops.len(), 2, "outer loop and one hole");
    assert_eq!(
        f.loops[0].coedges.len(),
        4,
        "four trimming curves in the outer loop"
    );
    assert_eq!(
        f.loops[1].coedges.len(),
        1,
        "one circular hole: five trimming curves in all"
    );
    assert!(f.loops[0].uv_area > 0.0 && f.loops[1].uv_area < 0.0);
    assert_eq!(f.inside_curves.len(), 1);
    assert_eq!(f.inside_vertices.len(), 1);
    assert!(f.metric.is_some());
    // Inside curve samples lie on the surface and inside the outer loop.
    let s = m.surface(f);
    let outer = f.loops[0].polygon();
    for q in &f.inside_curves[0].uv {
        assert!(bubblemesh::model::loops::point_in_polygon(*q, &outer));
        assert!(s.point(q.x, q.y).is_finite());
    }

    let two = model("two_patches.json");
    let edges = |f: &bubblemesh::model::Face| -> Vec<u32> {
        f.loops[0]
            .coedges
            .iter()
            .filter_map(|c| match c.kind {
                CoedgeKind::Edge { edge, .. } => Some(edge.0),
                _ => None,
            })
            .collect()
    };
    let (a, b) = (edges(&two.faces[0]), edges(&two.faces[1]));
    let shared: Vec<_> = a.iter().filter(|e| b.contains(e)).collect();
    assert_eq!(
        shared.len(),
        1,
        "the two patches share their common boundary edge"
    );
    let dom = model("mesh5_domain.json");
    assert_eq!(dom.faces[0].inside_vertices.len(), 3);
    let untrimmed = model("bicubic.json");
    assert_eq!(
        untrimmed.faces[0].loops[0].coedges.len(),
        4,
        "natural bounds: four sides"
    );
}

#[test]
fn garbage_empty_and_truncated_files_fail_with_one_line_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("bubblemesh-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read(fixture("holed_plate.step")).unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "garbage.step",
            (0..4000u32)
                .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                .collect(),
        ),
        ("empty.step", vec![]),
        ("truncated.step", good[..good.len() / 2].to_vec()),
        ("notjson.json", b"{\"patches\": [".to_vec()),
    ];
    for (name, bytes) in &cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let out = bubblemesh!("info", p);
        assert_eq!(out.status.code(), Some(1), "{name}");
        let text = String::from_utf8_lossy(&out.stdout);
        let errors: Vec<_> = text.lines().filter(|l| l.contains("error:")).collect();
        assert_eq!(errors.len(), 1, "{name}: {text}");
        assert!(
            errors[0].contains(name),
            "{name}: the error names the file: {}",
            errors[0]
        );
        assert!(
            String::from_utf8_lossy(&out.stderr).is_empty()
                || !String::from_utf8_lossy(&out.stderr).contains("panicked")
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// An unsupported surface type fails that face only, naming the entity; the rest is read.
#[test]
fn unsupported_entity_fails_its_face_only_and_names_it() {
    let dir = std::env::temp_dir().join(format!("bubblemesh-unsup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(fixture("cone.step")).unwrap();
    let changed = text.replace("CONICAL_SURFACE(", "FANCY_SURFACE(");
    assert_ne!(changed, text);
    let p = dir.join("fancy.step");
    std::fs::write(&p, changed).unwrap();
    let (code, r, _) = info_json(&[&p]);
    assert_eq!(code, 1, "a file with a failed face is a failure");
    assert_eq!(
        r[0]["faces"], 2,
        "the failed face is still counted, not dropped"
    );
    assert_eq!(r[0]["faces_failed"], 1);
    let err = r[0]["errors"][0].as_str().unwrap();
    assert!(
        err.contains("ADVANCED_FACE") && err.contains("FANCY_SURFACE") && err.contains('#'),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A batch goes on past a bad file, reports in input order, and exits 1.
#[test]
fn batch_continues_past_a_bad_file() {
    let dir = std::env::temp_dir().join(format!("bubblemesh-batch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(fixture("sphere.step"), dir.join("a_sphere.step")).unwrap();
    std::fs::write(dir.join("b_broken.step"), b"ISO-10303-21;\nHEADER;\n").unwrap();
    std::fs::copy(fixture("torus.step"), dir.join("c_torus.step")).unwrap();
    let (code, r, _) = info_json(&[&dir]);
    assert_eq!(code, 1);
    let status: Vec<_> = r
        .iter()
        .map(|x| x["status"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(status, vec!["ok", "failed", "ok"]);
    for key in [
        "input",
        "schema",
        "bodies",
        "shells",
        "faces",
        "faces_by_type",
        "edges",
        "vertices",
        "warnings",
        "errors",
    ] {
        assert!(r[0].get(key).is_some(), "key {key}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(bubblemesh!("info").status.code(), Some(2));
    assert_eq!(bubblemesh!("frobnicate").status.code(), Some(2));
}

/// Same output whatever the thread count.
#[test]
fn output_does_not_depend_on_thread_count() {
    let dir = fixture("");
    let a = bubblemesh!("info", "--json", "--threads", "1", dir);
    let b = bubblemesh!("info", "--json", "--threads", "2", dir);
    assert_eq!(a.stdout, b.stdout);
}
