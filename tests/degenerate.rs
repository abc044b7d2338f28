//! Issue 9's degenerate geometry, one named test each: every case either meshes (watertight,
//! within the tolerance) or reports a clear reason for that face alone, the other faces ok.
//! `fixtures/degenerate.json` holds one patch per case beside a plain reference plate
//! (scripts/make_patch_fixtures.py); `fixtures/sliver_step.step` is a real B-rep with sliver
//! faces and edges shorter than the tolerance; the corpus cases skip without the corpus.

mod common;
use bubblemesh::mesh::tessellate::{FaceStatus, MeshOptions};
use common::*;
use serde_json::Value;
use std::sync::OnceLock;

const TOLERANCE: f64 = 0.05;

/// Patch indices of fixtures/degenerate.json.
const REFERENCE: usize = 0;
const SHORT_EDGE: usize = 1;
const SLIVER: usize = 2;
const ZERO_AREA: usize = 3;
const NEAR_TANGENT: usize = 4;
const SELF_TOUCHING: usize = 5;
const CREASE: usize = 6;
const POLE: usize = 7;

/// The report of degenerate.json meshed once through the binary, and its OBJ.
fn degenerate() -> &'static (Value, Obj) {
    static RUN: OnceLock<(Value, Obj)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = tmp("degenerate.obj");
        let r = mesh_report(
            &fixture("degenerate.json"),
            &out,
            &["-t", &TOLERANCE.to_string()],
        );
        (r, read_obj(&out))
    })
}

/// Dense-sample chord ratio per face of degenerate.json, through the library.
fn dense() -> &'static Vec<(FaceStatus, f64)> {
    static RUN: OnceLock<Vec<(FaceStatus, f64)>> = OnceLock::new();
    RUN.get_or_init(|| {
        let model = bubblemesh::io::read_model(&fixture("degenerate.json")).unwrap();
        dense_face_ratios(&model, &MeshOptions::with_tolerance(TOLERANCE))
    })
}

fn face(i: usize) -> &'static Value {
    &degenerate().0["face_reports"][i]
}

/// A face that meshed: ok, with triangles, within the tolerance on dense samples.
fn assert_meshed(i: usize) {
    let f = face(i);
    assert_eq!(f["status"], "ok", "face {i}: {f}");
    assert!(f["triangles"].as_u64().unwrap() > 0, "face {i}");
    let (status, ratio) = &dense()[i];
    assert_eq!(*status, FaceStatus::Ok);
    assert!(*ratio <= 1.02, "face {i}: dense chord ratio {ratio}");
}

/// The file as a whole: only the zero-area face failed, the shell is manifold (an open
/// shell: every edge used once or twice, consistently), and no triangle is degenerate. The
/// failed face has no triangles, so the body is not watertight (issue 17: a face without
/// triangles is a hole, whatever the other edges say).
#[test]
fn only_the_zero_area_face_fails_and_the_rest_is_manifold() {
    let (r, obj) = degenerate();
    assert_eq!(r["faces"], 8);
    assert_eq!(r["faces_failed"], 1);
    assert_eq!(r["faces_degraded"], 0);
    assert_eq!(r["empty_faces"], 1);
    assert_eq!(r["watertight"], false, "a face without triangles");
    assert_eq!(r["nonmanifold_edges"], 0);
    assert_eq!(r["degenerate_triangles"], 0);
    let (_, nonmanifold, degenerate) = check_closed(&obj.positions, &obj.objects[0]);
    assert_eq!((nonmanifold, degenerate), (0, 0));
    assert_meshed(REFERENCE);
}

/// An edge of 0.014 mm (a corner cut), shorter than the 0.05 mm tolerance: it keeps its two
/// end nodes and nothing else.
#[test]
fn edge_shorter_than_the_tolerance() {
    assert_meshed(SHORT_EDGE);
}

/// A 20 x 0.01 mm sliver: triangles, none of them degenerate.
#[test]
fn sliver_face() {
    assert_meshed(SLIVER);
}

/// A loop out and back along a line encloses nothing: that face fails with a reason that
/// says so, named by its patch.
#[test]
fn zero_area_face() {
    let f = face(ZERO_AREA);
    assert_eq!(f["status"], "failed");
    let why = f["reason"].as_str().unwrap();
    assert!(
        why.contains("patch 3 'zero area'") && why.contains("zero-area face"),
        "{why}"
    );
}

/// A hole 0.002 mm from the outer loop: the two loops' chords must not cross.
#[test]
fn near_tangent_trimming_curves() {
    assert_meshed(NEAR_TANGENT);
}

/// One loop through the same vertex twice (two squares corner to corner).
#[test]
fn loop_touching_itself() {
    assert_meshed(SELF_TOUCHING);
}

/// A C0 crease (a triple interior knot at u = 0.5) across a curved patch: no model edge runs
/// along it, so the mesher lays a chain of nodes on it (mesh::creases) joined by mesh edges,
/// and the triangles on either side are within the tolerance.
#[test]
fn c0_crease_in_a_bspline_patch() {
    assert_meshed(CREASE);
    let model = bubblemesh::io::read_model(&fixture("degenerate.json")).unwrap();
    let tess = bubblemesh::mesh::tessellate::tessellate(
        &model,
        &MeshOptions::with_tolerance(TOLERANCE),
        None,
    );
    let fm = &tess.faces[CREASE];
    let mut on: Vec<(f64, u32)> = (0..fm.uv().len())
        .filter(|&i| fm.uv()[i].x == 0.5)
        .map(|i| (fm.uv()[i].y, i as u32))
        .collect();
    on.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(on.len() >= 5, "{} nodes on the crease", on.len());
    let edges: std::collections::HashSet<(u32, u32)> = fm
        .triangles
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    for w in on.windows(2) {
        let (a, b) = (w[0].1, w[1].1);
        assert!(
            edges.contains(&(a.min(b), a.max(b))),
            "crease nodes {a} and {b} not joined"
        );
    }
}

/// A bicubic patch with one side collapsed to a point: the triangles collapsed there are
/// dropped, the rest is within the tolerance.
#[test]
fn pole_of_a_bspline_patch() {
    assert_meshed(POLE);
}

/// The STEP solid with 0.004 mm high sliver faces and 0.004 mm edges: closed, oriented,
/// manifold at a tolerance 250 times those sizes, and at one 4 times smaller than them.
#[test]
fn sliver_faces_and_short_edges_in_a_solid() {
    for t in ["0.05", "0.001"] {
        let out = tmp(&format!("sliver-{t}.obj"));
        let r = mesh_report(&fixture("sliver_step.step"), &out, &["-t", t]);
        assert_eq!(r["status"], "ok", "{r}");
        assert_eq!(r["watertight"], true);
        let obj = read_obj(&out);
        assert_eq!(check_closed(&obj.positions, &obj.objects[0]), (0, 0, 0));
    }
}

/// Poles (sphere), seams (sphere, torus, the fillet box's cylinders): closed and manifold
/// at a tolerance ten times finer than the other fixture tests use.
#[test]
fn poles_and_seams() {
    for name in ["sphere.step", "torus.step", "fillet_box.step"] {
        let out = tmp(&format!("seam-{name}.obj"));
        let r = mesh_report(&fixture(name), &out, &["-t", "0.005"]);
        assert_eq!(r["status"], "ok", "{name}");
        let obj = read_obj(&out);
        for o in &obj.objects {
            assert_eq!(check_closed(&obj.positions, o), (0, 0, 0), "{name}");
        }
    }
}

/// A corpus file meshed at 1e-3 of each part's size: its report.
fn corpus_report(name: &str) -> Option<Value> {
    let input = corpus()?.join(name);
    let out = tmp(&format!("{name}.glb"));
    Some(mesh_report(&input, &out, &["--relative", "1e-3"]))
}

/// key_alias: pcurves up to 2 mm off their 3D edges (OpenCASCADE's BRepMesh is 5 E off
/// there). Nodes come from the 3D edges, so every face meshes and the solid is watertight.
#[test]
fn pcurves_disagreeing_with_their_edges() {
    let Some(r) = corpus_report("key_alias.step") else {
        return skip("the corpus");
    };
    assert_eq!(r["status"], "ok", "{}", r["error"]);
    assert_eq!(r["watertight"], true);
    assert!(r["chord_ratio"].as_f64().unwrap() <= 1.0);
}

/// ujoint_acis: a non-conforming B-rep (faces meeting along edges they do not share).
#[test]
fn non_conforming_brep() {
    let Some(r) = corpus_report("ujoint_acis.step") else {
        return skip("the corpus");
    };
    assert_eq!(r["status"], "ok", "{}", r["error"]);
    assert_eq!(r["watertight"], true);
}

/// spaceship_alias: an invalid B-rep (OpenCASCADE's checker rejects it): loops cross in
/// (u, v) or pass through each other's nodes, and some faces' boundaries lie up to 0.9 mm off
/// their surfaces. No face is dropped: those whose boundary cannot bound a triangulation are
/// meshed leniently from their boundary nodes, those off the tolerance say by how much, each
/// degraded with its reason and STEP id; the others are ok.
#[test]
fn invalid_brep() {
    let Some(r) = corpus_report("spaceship_alias.step") else {
        return skip("the corpus");
    };
    assert_eq!(r["faces_failed"], 0);
    let faces = r["face_reports"].as_array().unwrap();
    let bad: Vec<&Value> = faces.iter().filter(|f| f["status"] != "ok").collect();
    // Faces whose own meshing was fine but whose neighbours' meshes do not meet them (the
    // body is not closed, the file's edges do not meet) are degraded by the conformity check
    // (issue 17); the others are degraded by their own meshing, at most 27 as before.
    let conformity = |f: &&Value| {
        f["reason"]
            .as_str()
            .unwrap_or("")
            .starts_with("conformity: ")
    };
    let own = bad.iter().filter(|f| !conformity(f)).count();
    assert!(own <= 27, "{own} degraded faces");
    assert_eq!(r["watertight"], false);
    for f in &bad {
        assert_eq!(f["status"], "degraded");
        assert!(f["triangles"].as_u64().unwrap() > 0, "{f}");
        let why = f["reason"].as_str().unwrap_or("");
        assert!(
            (why.starts_with("boundary: ")
                && why.ends_with("meshed leniently from its boundary nodes"))
                || why.starts_with("chord error ")
                || why.starts_with("conformity: "),
            "{why}"
        );
        assert!(f["step_id"].is_u64(), "{f}");
    }
    let error = r["error"].as_str().unwrap();
    assert_eq!(error.matches("; face ").count() + 1, bad.len(), "{error}");
    // Face #52's seam is one edge the file splits at the surface's pole into pieces, none
    // used twice: its two sides are found as pieces along one iso-line run opposite ways.
    // Chained by continuity instead, the piece after the pole took whichever copy of the
    // seam its projection gave, and the face came out as a sliver 14.6 mm off.
    let f52 = faces.iter().find(|f| f["step_id"] == 52).expect("face #52");
    assert_eq!(f52["status"], "ok", "{f52}");
}

fn skip(what: &str) {
    eprintln!("skipped: {what} not present");
}
