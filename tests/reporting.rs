//! Issue 17's honest reporting, through the binary: the exit code says whether every file is
//! ok (0), some failed (1) or some are degraded and none failed (3, or 0 with
//! `--allow-degraded`); a degraded file's line says so first; `watertight` needs every face
//! of a body to have triangles; a file none of whose faces meshed is failed, with nothing
//! written. And the named regressions of the failure classes the project's fixtures show.

mod common;

use common::fixture;
use glam::DVec3;
use std::path::{Path, PathBuf};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "bubblemesh-reporting-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Meshes `inputs` into `dir` with a report; (exit code, stdout, report).
fn mesh(dir: &Path, inputs: &[PathBuf], extra: &[&str]) -> (i32, String, Vec<serde_json::Value>) {
    let report = dir.join("report.json");
    // One input: -o names the file; several: the directory.
    let out = if inputs.len() == 1 {
        dir.join("out.glb")
    } else {
        dir.join("out")
    };
    let mut args: Vec<std::ffi::OsString> = vec!["mesh".into(), "-t".into(), "0.05".into()];
    args.extend(["-o".into(), out.into_os_string()]);
    args.extend(["--report".into(), report.clone().into_os_string()]);
    args.extend(extra.iter().map(|a| a.into()));
    args.extend(inputs.iter().map(|p| p.clone().into_os_string()));
    let o = common::bubblemesh(&args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let text = std::fs::read_to_string(&report).unwrap();
    let reports: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    (o.status.code().unwrap_or(-1), stdout, reports)
}

/// A copy of the holed plate whose surface entities are all misspelt: no face can be built.
fn every_face_fails(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(fixture("holed_plate.step")).unwrap();
    let broken = text
        .replace("PLANE(", "PLANEX(")
        .replace("CYLINDRICAL_SURFACE(", "CYLINDRICAL_SURFACEX(");
    let path = dir.join("every_face_fails.step");
    std::fs::write(&path, broken).unwrap();
    path
}

/// An ok file exits 0; a degraded one (a zero-area patch fails) exits 3 and its line starts
/// with DEGRADED and the counts; --allow-degraded restores 0 for scripts that want it.
#[test]
fn degraded_file_exits_3_and_says_so_first() {
    let dir = temp("degraded");
    let (code, stdout, r) = mesh(&dir, &[fixture("holed_plate.step")], &[]);
    assert_eq!(code, 0, "{stdout}");
    assert_eq!(r[0]["status"], "ok");
    assert!(!stdout.contains("DEGRADED"), "{stdout}");

    let (code, stdout, r) = mesh(&dir, &[fixture("degenerate.json")], &[]);
    assert_eq!(code, 3, "{stdout}");
    assert_eq!(r[0]["status"], "degraded");
    let line = stdout.lines().next().unwrap();
    let after_arrow = line.split(": ").nth(1).unwrap();
    assert!(
        after_arrow.starts_with("DEGRADED (1 failed and 0 degraded of 8 faces)"),
        "{line}"
    );
    let (code, _, _) = mesh(&dir, &[fixture("degenerate.json")], &["--allow-degraded"]);
    assert_eq!(code, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A face with no triangles is a hole: the body is not watertight, whatever the edges of the
/// others say (here an open shell, whose free edges are allowed).
#[test]
fn a_face_without_triangles_makes_its_body_not_watertight() {
    let dir = temp("holes");
    let (_, stdout, r) = mesh(&dir, &[fixture("degenerate.json")], &[]);
    assert_eq!(r[0]["faces_failed"], 1);
    assert_eq!(r[0]["empty_faces"], 1);
    assert_eq!(r[0]["watertight"], false, "{stdout}");
    assert_eq!(r[0]["body_reports"][0]["watertight"], false);
    assert!(stdout.contains("1 faces without triangles"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file none of whose faces could be meshed is failed: exit 1, nothing written, the reason
/// names the first face's error and the report lists every face's.
#[test]
fn a_file_whose_every_face_failed_is_failed() {
    let dir = temp("allfail");
    let input = every_face_fails(&dir);
    let (code, stdout, r) = mesh(&dir, std::slice::from_ref(&input), &[]);
    assert_eq!(code, 1, "{stdout}");
    assert_eq!(r[0]["status"], "failed");
    let error = r[0]["error"].as_str().unwrap();
    assert!(
        error.contains("no face could be meshed (8 faces"),
        "{error}"
    );
    assert!(error.contains("PLANEX"), "{error}");
    // Every face's reason is in the report, not only the first's.
    let faces = r[0]["face_reports"].as_array().unwrap();
    assert_eq!((faces.len(), r[0]["faces"].as_u64()), (8, Some(8)));
    assert!(
        faces
            .iter()
            .all(|f| f["status"] != "ok" && f["reason"].is_string())
    );
    assert_eq!(
        r[0]["faces_failed"].as_u64().unwrap() + r[0]["faces_degraded"].as_u64().unwrap(),
        8
    );
    assert!(stdout.contains("FAILED"), "{stdout}");
    assert!(!dir.join("out.glb").exists(), "nothing is written");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// In a batch the exit code is the worst outcome: failed over degraded over ok.
#[test]
fn a_batch_exits_with_its_worst_outcome() {
    let dir = temp("batch");
    let broken = every_face_fails(&dir);
    let ok = fixture("holed_plate.step");
    let degraded = fixture("degenerate.json");
    let (code, _, r) = mesh(&dir, &[ok.clone(), degraded.clone()], &[]);
    assert_eq!(code, 3);
    assert_eq!(
        (r[0]["status"].as_str(), r[1]["status"].as_str()),
        (Some("ok"), Some("degraded"))
    );
    let (code, _, r) = mesh(&dir, &[ok, degraded, broken], &[]);
    assert_eq!(code, 1);
    assert_eq!(r[2]["status"], "failed");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Class 6, holes with no face to blame: fixtures/split_edge_cube.step is closed in 3D, but two
/// neighbouring faces each have their own EDGE_CURVE along their common edge, so their meshes
/// share no node there. Both faces are degraded with the conformity reason and the counts,
/// the body is not watertight, the file is degraded (exit 3). (With bounded elements: by
/// default a straight edge between planes is one segment, its two vertices, which the two
/// copies share, and the mesh closes.)
#[test]
fn class6_faces_that_do_not_meet_their_neighbours_are_degraded() {
    let dir = temp("conformity");
    let (code, stdout, r) = mesh(
        &dir,
        &[fixture("split_edge_cube.step")],
        &["--max-size", "2"],
    );
    assert_eq!(code, 3, "{stdout}");
    assert_eq!(r[0]["status"], "degraded");
    assert_eq!(r[0]["watertight"], false);
    assert!(r[0]["boundary_edges"].as_u64().unwrap() > 0);
    let degraded: Vec<&serde_json::Value> = r[0]["face_reports"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["status"] == "degraded")
        .collect();
    assert_eq!(degraded.len(), 2, "the two faces along the split edge");
    for f in degraded {
        let reason = f["reason"].as_str().unwrap();
        assert!(reason.starts_with("conformity: "), "{reason}");
        assert!(
            reason.contains(
                "boundary and 0 non-manifold mesh edges in the closed body 'split_edge_cube'"
            ),
            "{reason}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Class 5, trimmed curves: fixtures/trims_prism.step's eight sides sweep TRIMMED_CURVEs
/// trimmed by bare numbers, by points only, by both agreeing, by both disagreeing under
/// each master representation, by neither, and with a reversed sense. Every face meshes ok,
/// the solid is watertight and on its planes exactly, and each disagreement or missing trim
/// is a warning naming the entity and what was used.
#[test]
fn class5_trimmed_curves_by_parameter_point_both_or_neither() {
    let dir = temp("trims");
    let (code, stdout, r) = mesh(&dir, &[fixture("trims_prism.step")], &[]);
    assert_eq!(code, 0, "{stdout}");
    assert_eq!(r[0]["status"], "ok");
    assert_eq!(r[0]["watertight"], true);
    assert!(r[0]["max_chord_error"].as_f64().unwrap() < 1e-6);
    let (_, infos, _) = common::info_json(&[&fixture("trims_prism.step")]);
    let warnings: Vec<&str> = infos[0]["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let has = |what: &str| {
        warnings
            .iter()
            .any(|w| w.contains("TRIMMED_CURVE") && w.contains(what))
    };
    assert!(
        has("the point is used (master representation CARTESIAN)"),
        "{warnings:?}"
    );
    assert!(
        has("the parameter is used (master representation PARAMETER)"),
        "{warnings:?}"
    );
    assert!(
        has("neither a parameter nor a point: the edge's vertices bound the curve"),
        "{warnings:?}"
    );
    assert!(
        !warnings.iter().any(|w| w.contains("sense disagrees")),
        "{warnings:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Class 1, loops on periodic surfaces: fixtures/swept_closed_profiles.step holds three
/// cylinders written as extrusions of a closed rational B-spline circle, bounded by two closed
/// loops with no seam edge, by one loop through a seam edge, and by two loops of a clockwise
/// profile that starts elsewhere. An extrusion of a closed curve is periodic along it: every
/// face meshes ok, every body is watertight, within the tolerance.
#[test]
fn class1_extrusions_of_closed_profiles_with_and_without_seams() {
    let dir = temp("swept");
    let (code, stdout, r) = mesh(&dir, &[fixture("swept_closed_profiles.step")], &[]);
    assert_eq!(code, 0, "{stdout}");
    assert_eq!(r[0]["status"], "ok", "{}", r[0]["error"]);
    assert_eq!(r[0]["bodies"], 3);
    for b in r[0]["body_reports"].as_array().unwrap() {
        assert_eq!(b["watertight"], true, "{b}");
    }
    assert!(r[0]["chord_ratio"].as_f64().unwrap() <= 1.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Class 2, poles and apexes on loops: fixtures/cone_sectors.step holds nine half cones whose
/// two straight edges meet at the apex half a period apart, in both halves of the cone and
/// with the cone face's loop started at each of its edges. At the apex the loop turns, and
/// the two ways round are equally near in (u, v): the face must not come out winding around
/// the axis (it did, "boundary segments cross", from one start). Every face ok, watertight.
#[test]
fn class2_loops_that_turn_at_an_apex() {
    let dir = temp("sectors");
    let (code, stdout, r) = mesh(&dir, &[fixture("cone_sectors.step")], &[]);
    assert_eq!(code, 0, "{stdout}");
    assert_eq!(r[0]["status"], "ok", "{}", r[0]["error"]);
    assert_eq!(r[0]["bodies"], 9);
    assert_eq!(r[0]["watertight"], true);
    assert!(r[0]["chord_ratio"].as_f64().unwrap() <= 1.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 1:49), kept as fixtures/sphere_pole_inside.step:
/// a sphere face that is the sphere less a lens, written as one hole loop and a vertex loop at
/// the pole inside the face. Read as a loop whose sense the writer got wrong, the face came
/// out as the lens, `ok` and watertight but 100 mm^2 short. The mesh's area must be the
/// B-rep's (OpenCASCADE's, in fixtures/MANIFEST.tsv) within the chord error's 1%.
#[test]
fn stress_sphere_face_that_holds_its_pole() {
    // mesh_report checks the exit code: 0 for an ok file.
    let (dir, r, obj) = mesh_obj("sphere_pole_inside.step", "0.05");
    assert_eq!(r["status"], "ok");
    let (p, tris) = (&obj.positions, obj.objects.concat());
    let area = common::area(p, &tris);
    let manifest = common::read_tsv(&fixture("MANIFEST.tsv"));
    let exact: f64 = manifest["sphere_pole_inside"]["area_mm2"].parse().unwrap();
    assert!(
        (area - exact).abs() < 0.01 * exact,
        "area {area} against {exact}"
    );
    let (boundary, nonmanifold, _) = common::check_closed(p, &tris);
    assert_eq!((boundary, nonmanifold), (0, 0));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 1:184), kept as fixtures/coinciding_chords.step:
/// a cone face touches the line where two planes meet, and its own triangulation joined the
/// two nodes there by a chord, the very segment of the planes' common edge: a mesh edge of
/// four triangles. Each face is meshed alone, so the chord is split after all faces are
/// (mesh::pinches): every face ok, the body watertight, exit 0.
#[test]
fn stress_chords_two_faces_share_are_split() {
    let dir = temp("chords");
    let (code, stdout, r) = mesh(&dir, &[fixture("coinciding_chords.step")], &[]);
    assert_eq!(code, 0, "{stdout}");
    assert_eq!(r[0]["status"], "ok");
    assert_eq!(r[0]["watertight"], true);
    assert_eq!(r[0]["nonmanifold_edges"], 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 2:396), kept as fixtures/pole_chords.step: a box
/// face y = 7.0419 cuts a sphere 0.05 mm from its pole, and the (u, v) chords of that edge
/// swung around the pole, taking the face's region with them: at the model's 0.014 mm (1e-3
/// of its diagonal) nodes landed at y = 7.265, outside the box, with every face `ok`. Near
/// the pole (x < 4, away from the other sphere) no vertex may pass the box face.
#[test]
fn stress_chords_near_a_pole_follow_their_edge() {
    let dir = temp("pole_chords");
    let out = dir.join("out.obj");
    let r = common::mesh_report(&fixture("pole_chords.step"), &out, &["-t", "0.014"]);
    assert_eq!(r["status"], "ok");
    let obj = common::read_obj(&out);
    let box_face = 14.083756843889716 / 2.0;
    let worst = obj
        .positions
        .iter()
        .filter(|p| p.x < 4.0)
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        worst <= box_face + 0.014,
        "a vertex at y = {worst}, past the box face y = {box_face}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 2:602), kept as fixtures/revolved_arc_poles.step:
/// an arc from the axis to the axis revolved by 266 degrees. At its tolerance (1e-3 of
/// OpenCASCADE's diagonal) refinement asked again and again for nodes in triangles a few
/// micrometres wide at a pole (their (u, v) samples, interpolated between corners a period
/// apart, land far from them), piled 300 nodes within 0.02 mm of the pole and folded two
/// triangles onto one another: one non-manifold edge, the face degraded. A triangle that
/// small is within the tolerance by its size and the curvature alone.
#[test]
fn stress_no_node_pile_at_a_pole() {
    let r = ok_and_watertight("revolved_arc_poles.step", "0.024768807969982595");
    assert_eq!(r["nonmanifold_edges"], 0);
}

/// Found by scripts/stress_models.py (model 2:603), kept as fixtures/hyperbola_edges.step:
/// planes parallel to two cones' axes cut them in hyperbolas, and one hyperbola edge ended at
/// its own vertex (t = 0) instead of its end vertex (t = 0.605): a search over uniform
/// samples of the unbounded range started there, where Newton's step overshoots. The cone
/// face's loop had a gap, the face was degraded at 9.7 times the tolerance.
#[test]
fn stress_hyperbola_edges_reach_their_vertices() {
    let r = ok_and_watertight("hyperbola_edges.step", "0.01344874127037971");
    assert!(
        r["chord_ratio"].as_f64().unwrap() <= 1.0,
        "{}",
        r["chord_ratio"]
    );
}

/// Found by scripts/stress_models.py (models 2:321, 2:769), kept as
/// fixtures/whole_revolution.step: an arc from the axis to the axis revolved by 360 degrees,
/// which OpenCASCADE writes as the revolution of its whole circle bounded by a vertex loop
/// alone. The face is then the whole surface (OpenCASCADE reads it so too), which passes
/// through the axis inside its range; there the nodes met from every u and two triangles
/// folded (a non-manifold edge, degraded). Now that line is a pole line of the face, all
/// its nodes the one axis point: ok, closed, and the area is the whole circle's revolution
/// (Pappus, with the distance to the axis), just under it by the chords.
#[test]
fn stress_whole_revolution_meets_the_axis_at_one_point() {
    let (dir, r, obj) = mesh_obj("whole_revolution.step", "0.023191275883736547");
    assert_eq!(r["status"], "ok");
    assert_eq!(r["watertight"], true);
    assert_eq!(r["nonmanifold_edges"], 0);
    let area = common::area(&obj.positions, &obj.objects[0]);
    // The circle through the recipe's three points (radius along x, the axis along z).
    let pts = [
        (0.0, -6.695222785793464),
        (6.472588036951215, -0.4569102902496147),
        (0.0, 7.375542615648351),
    ];
    let (a, b, c) = (pts[0], pts[1], pts[2]);
    let d = 2.0 * (a.0 * (b.1 - c.1) + b.0 * (c.1 - a.1) + c.0 * (a.1 - b.1));
    let sq = |q: (f64, f64)| q.0 * q.0 + q.1 * q.1;
    let cx = (sq(a) * (b.1 - c.1) + sq(b) * (c.1 - a.1) + sq(c) * (a.1 - b.1)) / d;
    let cz = (sq(a) * (c.0 - b.0) + sq(b) * (a.0 - c.0) + sq(c) * (b.0 - a.0)) / d;
    let radius = (a.0 - cx).hypot(a.1 - cz);
    let n = 100_000;
    let tau = std::f64::consts::TAU;
    let pappus: f64 = (0..n)
        .map(|k| (cx + radius * (tau * (k as f64 + 0.5) / n as f64).cos()).abs())
        .sum::<f64>()
        * tau
        * radius
        * tau
        / n as f64;
    assert!(
        area < pappus && pappus - area < 1e-2 * pappus,
        "area {area} against {pappus}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 3:701), kept as fixtures/revolved_arc_sheets.step:
/// an arc from the axis to a point off it, revolved by 222 degrees. The face passes 0.04 mm
/// from its own generatrix circle's other arc; the chord error, measured to the nearest
/// point of the whole surface, read 0.95 of the tolerance where the mesh was 1.06 of it from
/// the face (OpenCASCADE's cross-check). Measured on the face's own sheet, refined until
/// within, and dense samples (also on its own sheet) agree.
#[test]
fn stress_revolved_arc_chord_error_is_measured_on_its_own_sheet() {
    let model = bubblemesh::io::read_model(&fixture("revolved_arc_sheets.step")).unwrap();
    let mut opts = bubblemesh::mesh::tessellate::MeshOptions::DEFAULT;
    opts.relative = Some(1e-3);
    let ratio = common::dense_chord_ratio("revolved_arc_sheets", &model, &opts);
    assert!(ratio <= 1.0, "dense chord ratio {ratio:.4}");
}

/// Found by scripts/stress_models.py (model 3:902), kept as fixtures/seam_vertex_twins.step: a
/// cylinder fused with a sphere centred on its wall. OpenCASCADE wrote the cylinder's seam
/// ending at one vertex (#227) and the intersection curves meeting it at another (#76), both
/// at one point: meshed as two nodes, the cylinder's and the sphere's meshes did not meet
/// (4 boundary edges in a closed body, 2 faces degraded). They are one vertex, said so.
#[test]
fn stress_coincident_vertices_at_a_loop_joint_are_one_node() {
    let (dir, r) = mesh_ok_and_closed("seam_vertex_twins.step", "0.0478");
    assert_eq!(r["boundary_edges"], 0);
    let (_, reports, _) = common::info_json(&[&fixture("seam_vertex_twins.step")]);
    let warnings = reports[0]["warnings"].to_string();
    assert!(
        warnings.contains("#76 and #227 are one point where a loop's edges meet: merged"),
        "{warnings}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 3:962), kept as fixtures/pinched_loft.step: a loft
/// whose B-spline narrows to about 0.1 mm between its last two sections. At 0.139 mm the chord
/// test needs no node around the pinch, and the Delaunay joined nodes there to both sides of
/// the seam: triangles shared an edge four times (non-manifold, degraded). No interior edge
/// from a copy of a seam node may span over a third of the period, so the pinch gets nodes
/// around it.
#[test]
fn stress_pinched_loft_stays_manifold_across_its_seam() {
    let (dir, r) = mesh_ok_and_closed("pinched_loft.step", "0.13899147543642834");
    assert_eq!(r["nonmanifold_edges"], 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 4:218), kept as fixtures/pole_seam_fin.step: a cone
/// fused with two spheres and cut by a third, meshed at 0.124 mm. On the small sphere the
/// seam's last two nodes lie 0.1 mm from the pole, and each side of the seam made the
/// triangle of those two nodes and the pole, one facing each way: a fin of no thickness
/// whose edges were used four times (non-manifold, degraded). Such a pair is dropped.
#[test]
fn stress_no_fin_where_a_seam_meets_a_pole() {
    let (dir, r) = mesh_ok_and_closed("pole_seam_fin.step", "0.12434730035273638");
    assert_eq!(r["nonmanifold_edges"], 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by scripts/stress_models.py (model 3:234), kept as fixtures/fillet_vertex_gaps.step: a
/// box fused with a sphere and filleted. At eight corners the four edges end 0.55 mm from
/// their vertex, which stands 0.2 mm off the plane the edges lie in (OpenCASCADE's vertex
/// tolerance there: 1.1 mm). Measured as it was, the vertex kept 13 faces degraded after 12
/// rounds of refinement with 20,686 triangles. The gap is the file's: reported as such, the
/// faces measured on their own surfaces, ok.
#[test]
fn stress_vertices_off_their_edges_report_the_gap() {
    let dir = temp("fillet_vertex_gaps.step");
    let out = dir.join("out.obj");
    let o = common::bubblemesh(&[
        "mesh".as_ref(),
        fixture("fillet_vertex_gaps.step").as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--relative".as_ref(),
        "1e-3".as_ref(),
        "--report".as_ref(),
        dir.join("r.json").as_os_str(),
    ] as &[&std::ffi::OsStr]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    let r = &r[0];
    assert_eq!(r["status"], "ok");
    assert_eq!(r["watertight"], true);
    let gap = r["max_boundary_gap"].as_f64().unwrap();
    assert!((0.5..0.6).contains(&gap), "gap {gap}");
    // Refinement no longer chases the gap (20,686 triangles when it did).
    assert!(
        r["triangles"].as_u64().unwrap() < 3000,
        "{}",
        r["triangles"]
    );
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("edges or vertices up to 5.542e-1 mm off their faces"),
        "{line}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// [`mesh_obj`] for a fixture of one closed body that must come out ok and watertight, by the
/// report and by the OBJ's own edges (none boundary or non-manifold): the folder and report.
fn mesh_ok_and_closed(name: &str, tolerance: &str) -> (PathBuf, serde_json::Value) {
    let (dir, r, obj) = mesh_obj(name, tolerance);
    assert_eq!(r["status"], "ok", "{name}");
    assert_eq!(r["watertight"], true, "{name}");
    let (boundary, nonmanifold, _) = common::check_closed(&obj.positions, &obj.objects[0]);
    assert_eq!((boundary, nonmanifold), (0, 0), "{name}");
    (dir, r)
}

/// Meshes a fixture at `tolerance` into an OBJ in a fresh folder (the exit code checked by
/// `mesh_report`): the folder (for the test to remove), the file's report and the mesh.
fn mesh_obj(name: &str, tolerance: &str) -> (PathBuf, serde_json::Value, common::Obj) {
    let dir = temp(name);
    let out = dir.join("out.obj");
    let r = common::mesh_report(&fixture(name), &out, &["-t", tolerance]);
    let obj = common::read_obj(&out);
    (dir, r, obj)
}

/// Meshes a fixture at `tolerance` (exit 0, checked by `mesh_report`) and checks that the
/// file is ok and watertight; returns its report.
fn ok_and_watertight(name: &str, tolerance: &str) -> serde_json::Value {
    ok_and_watertight_with(name, &["-t", tolerance])
}

/// [`ok_and_watertight`] with the tolerance given as these arguments (`--relative 1e-3`).
fn ok_and_watertight_with(name: &str, args: &[&str]) -> serde_json::Value {
    let dir = temp(name);
    let r = common::mesh_report(&fixture(name), &dir.join("out.glb"), args);
    assert_eq!(r["status"], "ok", "{name}");
    assert_eq!(r["watertight"], true, "{name}");
    std::fs::remove_dir_all(&dir).unwrap();
    r
}

/// Class 7, face and body counts: s1_alibre (corpus-2) has 11 assembly occurrences of 8
/// products (three used twice), each link written with the assembly as rep_1 and the
/// component as rep_2, the reverse of the recommended practice; OpenCASCADE reads 8 solids,
/// none placed. bubblemesh places all 11 (139 faces, 104 of them distinct, as the file has
/// 104 ADVANCED_FACEs) and says why its count differs, once, naming the first link.
#[test]
fn class7_assembly_links_written_the_other_way_round() {
    let Some(dir) = common::corpus2() else {
        eprintln!("skipped: ../shared/step-corpus-2 not found");
        return;
    };
    let (code, r, stderr) = common::info_json(&[&dir.join("s1_alibre.step")]);
    assert_eq!(code, 0, "{stderr}");
    let r = &r[0];
    assert_eq!(r["bodies"].as_array().unwrap().len(), 11);
    assert_eq!(
        (r["faces"].as_u64(), r["faces_unique"].as_u64()),
        (Some(139), Some(104))
    );
    assert_eq!(r["faces_in_file"].as_u64(), Some(104));
    let said: Vec<&str> = r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str())
        .filter(|w| w.contains("assembly links give the assembly's representation as rep_1"))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", r["warnings"]);
    assert!(
        said[0].starts_with("#10 CONTEXT_DEPENDENT_SHAPE_REPRESENTATION: 11 "),
        "{}",
        said[0]
    );
}

/// The files of `../shared/step-corpus-2` that are still degraded, each with the kinds of
/// reason its faces give: the open part of issue 17. A file leaving this list (fixed) or
/// joining it (a regression) fails the test, so the list stays the truth.
const CORPUS2_DEGRADED: [(&str, &[&str]); 0] = [];

/// Every file of the second corpus (skipped when absent) meshes at 1e-3 of its size; every
/// file OpenCASCADE finds valid is ok, watertight and within its tolerance, except the ones
/// listed above (none now), which are degraded with those reasons and make the exit code 3.
#[test]
fn corpus2_meshes_ok_or_says_why_not() {
    let Some(dir) = common::corpus2() else {
        eprintln!("skipped: ../shared/step-corpus-2 not found");
        return;
    };
    let (reports, mut problems) =
        corpus_meshes_ok_or_says_why("corpus2", &dir, "brep_valid", &CORPUS2_DEGRADED);
    // t106blade_ansa's blade side has an edge 0.73 mm off its surface: ok, and the gap said
    // (the mesh follows the edge).
    for r in reports
        .iter()
        .filter(|r| common::input_stem(r) == "t106blade_ansa")
    {
        if r["max_boundary_gap"].as_f64().unwrap() <= 0.5 {
            problems.push(format!(
                "t106blade_ansa: gap {} not reported",
                r["max_boundary_gap"]
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The files of `../shared/step-corpus-3` that are still degraded, each with the kinds of
/// reason its faces give: the open part of issue 33 (a file leaving or joining the list
/// fails the test; none since 2026-12-24).
const CORPUS3_DEGRADED: [(&str, &[&str]); 0] = [];

/// Issue 33: every file of the third corpus (skipped when absent) meshes at 1e-3 of its size;
/// every file OpenCASCADE finds valid is ok, watertight and within its tolerance (none is
/// listed above now), and the exit code is 0.
#[test]
fn corpus3_meshes_ok_or_says_why_not() {
    let Some(dir) = common::corpus3() else {
        eprintln!("skipped: ../shared/step-corpus-3 not found");
        return;
    };
    let (_, problems) =
        corpus_meshes_ok_or_says_why("corpus3", &dir, "occ_valid", &CORPUS3_DEGRADED);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Meshes a corpus at `--relative 1e-3` and checks each file its manifest's `valid` column
/// calls valid: clean, or degraded with the listed kinds of reason; the exit code 3 while any
/// is listed. Returns the reports and the problems found.
fn corpus_meshes_ok_or_says_why(
    tag: &str,
    dir: &std::path::Path,
    valid: &str,
    known_degraded: &[(&str, &[&str])],
) -> (Vec<serde_json::Value>, Vec<String>) {
    let out = temp(tag);
    let report = out.join("report.json");
    let o = common::bubblemesh(&[
        std::ffi::OsStr::new("mesh"),
        dir.as_os_str(),
        "-o".as_ref(),
        out.join("meshes").as_os_str(),
        "--relative".as_ref(),
        "1e-3".as_ref(),
        "--report".as_ref(),
        report.as_os_str(),
        "-q".as_ref(),
    ]);
    // Exit 3 while a file is degraded, 0 once every one is ok.
    let expected = if known_degraded.is_empty() { 0 } else { 3 };
    assert_eq!(
        o.status.code(),
        Some(expected),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let reports: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let manifest = common::read_tsv(&dir.join("MANIFEST.tsv"));
    assert_eq!(reports.len(), manifest.len());
    let mut problems = vec![];
    for r in &reports {
        let name = common::input_stem(r);
        if manifest[&name][valid] != "True" {
            continue;
        }
        match known_degraded.iter().find(|(n, _)| *n == name) {
            None => {
                let clean = r["status"] == "ok"
                    && r["watertight"] == true
                    && r["chord_ratio"].as_f64().unwrap() <= 1.0;
                if !clean {
                    problems.push(format!(
                        "{name}: {} watertight {} chord {} {}",
                        r["status"], r["watertight"], r["chord_ratio"], r["error"]
                    ));
                }
            }
            Some((_, kinds)) => {
                if r["status"] != "degraded" {
                    problems.push(format!("{name}: now {} (update the list)", r["status"]));
                    continue;
                }
                let mut seen: Vec<&str> = r["face_reports"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|f| f["status"] != "ok")
                    .map(|f| {
                        let why = f["reason"].as_str().unwrap();
                        kinds
                            .iter()
                            .find(|k| why.starts_with(*k))
                            .copied()
                            .unwrap_or(why)
                    })
                    .collect();
                seen.sort_unstable();
                seen.dedup();
                if seen != *kinds {
                    problems.push(format!("{name}: reasons {seen:?}, listed {kinds:?}"));
                }
            }
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
    (reports, problems)
}

/// Issue 33, class 1 (loops around a cylinder): fixtures/window_tube.step is a tube whose two
/// circles close at one vertex each, at angle 0, with a window through the wall across angle
/// 0. The cut between the circles' vertices would run through the window (an Inventor engine
/// block's bores had holes across it): the vertices, which nothing else uses, are re-seated
/// where the cut crosses nothing, and the face is ok.
#[test]
fn class33_cuts_between_winding_loops_cross_no_hole() {
    let r = ok_and_watertight("window_tube.step", "0.05");
    assert_eq!(r["faces_degraded"], 0);
}

/// Issue 33, class 2 (a turn at a pole inside an edge): fixtures/meridian_hemisphere.step has
/// four closed hemispheres whose quarter spheres meet along a meridian arc over the pole, the
/// sphere's u starting at +x, +y, -x and -y. The half turn at the pole went either way (a
/// tie), and one of the four crossed its own boundary; every one is now closed and ok.
#[test]
fn class33_edges_through_a_pole_keep_the_face_left() {
    let r = ok_and_watertight("meridian_hemisphere.step", "0.05");
    assert_eq!(r["bodies"], 4);
}

/// Issue 33's writer styles (a file in metres): fixtures/apex_cone_metres.step is a closed
/// cone to its apex with a seam, its unit the metre. One (u, v) tolerance from both extents
/// (u an angle, v a length) was a hundredth of a radian per metre of height, and the turn at
/// the apex between the seam's two uses, a whole period, was snapped shut as a gap: 446 mm of
/// chord error at a 1.7 mm tolerance. Gaps are now measured per direction.
#[test]
fn class33_a_cone_apex_in_metres_is_a_turn_not_a_gap() {
    let r = ok_and_watertight_with("apex_cone_metres.step", &["--relative", "1e-3"]);
    assert!(
        r["chord_ratio"].as_f64().unwrap() <= 1.0,
        "{}",
        r["chord_ratio"]
    );
}

/// Issue 33, class 3 (a segment from a node to itself): fixtures/pole_degenerate_edges.step
/// has two B-spline patches collapsed to a pole along a row, each bounded by a closed
/// B-spline edge of no length there, as I-DEAS 8 writes them (k1_ideas8). That edge's one
/// vertex was its only node: a boundary segment from it to itself, and the face was meshed
/// leniently; now it is no segment, and both faces are ok.
#[test]
fn class33_closed_edges_of_no_length_at_a_pole() {
    let r = ok_and_watertight("pole_degenerate_edges.step", "0.05");
    assert_eq!(r["faces_degraded"], 0);
}

/// Issue 33's `poles` writer style (stress 20261224:23): fixtures/pole_line_wedges.step has
/// closed sphere wedges whose sphere faces run along each pole on an edge of no length, a
/// B-spline of coincident control points placed by its PCURVE alone. Projected, all its
/// samples fell on one (u, v) and the loop ran back along the pole: the face was meshed
/// leniently, 72 times the tolerance off. Its PCURVE says where it runs, and it is meshed as
/// the pole segment it is (as an edge of its own, one segment across a cone's apex line left
/// the triangles there over the tolerance: stress 20261224:8); every face is ok.
#[test]
fn class33_edges_along_a_pole_follow_their_pcurves() {
    let r = ok_and_watertight("pole_line_wedges.step", "0.05");
    assert_eq!(r["faces_degraded"], 0);
    assert!(
        r["chord_ratio"].as_f64().unwrap() <= 1.0,
        "{}",
        r["chord_ratio"]
    );
}

/// Issue 33, k1_ideas8's face F17 (found by the cross-check, `ok` by bubblemesh's own
/// measure): fixtures/pole_lunes_sphere.step is a rational B-spline sphere of radius 10 mm in
/// four lunes, each bounded by two meridians and a closed edge of no length at each pole,
/// no PCURVEs. Projected, those edges landed at any u on their pole line, the loop seemed to
/// turn four times at the poles, and lunes were closed the other way round: their
/// complements meshed, 1.49 times the sphere's area. The turns are counted between the edges
/// that have a length; the four lunes make the sphere.
#[test]
fn class33_lunes_between_poles_with_edges_of_no_length() {
    let dir = temp("pole_lunes_sphere");
    let out = dir.join("out.obj");
    let r = common::mesh_report(&fixture("pole_lunes_sphere.step"), &out, &["-t", "0.05"]);
    assert_eq!(
        (&r["status"], &r["watertight"]),
        (&"ok".into(), &true.into())
    );
    let obj = common::read_obj(&out);
    let triangles: Vec<[usize; 3]> = obj.objects.concat();
    let area = common::area(&obj.positions, &triangles);
    let sphere = 4.0 * std::f64::consts::PI * 100.0;
    assert!(
        (area / sphere - 1.0).abs() < 0.01,
        "area {area} against {sphere}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 33, no hole by construction (class 2, boundary segments crossing at the seam):
/// fixtures/seam_crossing_shell.step (stress 20261224:459) has a cylinder face (#17) whose
/// loops, intersection curves ending on its seam, do not close in (u, v); its segments
/// crossed there, and it was meshed leniently from its boundary nodes, 12 mm off the
/// tolerance. Split at its seam into two halves (`model::split`), each is meshed as usual and
/// within the tolerance, its nodes the very ones its neighbours have. (The cone face #1624, a
/// sliver 0.06 mm from the apex, is still meshed leniently: there the edges' projections jump
/// round the axis, and the split is refused rather than guessed.)
#[test]
fn class33_a_face_whose_loops_cross_at_its_seam_is_split_there() {
    let dir = temp("seam_crossing_shell");
    let out = dir.join("out.obj");
    let r = common::mesh_report(&fixture("seam_crossing_shell.step"), &out, &["-t", "0.05"]);
    let faces = r["face_reports"].as_array().unwrap();
    let cylinder: Vec<&serde_json::Value> = faces.iter().filter(|f| f["step_id"] == 17).collect();
    assert_eq!(cylinder.len(), 2, "{faces:?}");
    assert_eq!(cylinder[1]["piece_of"], cylinder[0]["face"]);
    for piece in &cylinder {
        assert_eq!(piece["status"], "ok", "{piece}");
        assert!(
            piece["max_chord_error"].as_f64().unwrap() <= 0.05,
            "{piece}"
        );
    }
    // Five faces in the file, six in the report; only the cone's sliver is degraded.
    assert_eq!(r["faces"], 6);
    let degraded: Vec<&serde_json::Value> = faces
        .iter()
        .filter(|f| f["status"] != "ok")
        .map(|f| &f["step_id"])
        .collect();
    assert_eq!(degraded, [&serde_json::Value::from(1624)]);
    // The halves meet along their cuts and their neighbours along the edges: no mesh edge is
    // used more than twice where the cylinder is.
    let obj = common::read_obj(&out);
    let (_, nonmanifold, _) = common::check_closed(&obj.positions, &obj.objects.concat());
    assert!(
        nonmanifold <= 3,
        "{nonmanifold} non-manifold edges (the cone's, 4 before)"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 33: a degraded face is one whose own mesh misses the tolerance, not one whose
/// neighbour failed. The holed plate with one bore's surface renamed to an unknown entity: that
/// face fails (no triangles, named), the body has its hole, and the plate's faces around it,
/// meshed to the tolerance on their own edges, stay ok (they were degraded "by conformity").
#[test]
fn the_neighbours_of_a_failed_face_are_not_degraded_by_its_hole() {
    let dir = temp("failed_bore");
    let text = std::fs::read_to_string(fixture("holed_plate.step")).unwrap();
    let at = text.find("CYLINDRICAL_SURFACE(").unwrap();
    let changed = format!("{}FANCY_SURFACE({}", &text[..at], &text[at + 20..]);
    let input = dir.join("failed_bore.step");
    std::fs::write(&input, changed).unwrap();
    let r = common::mesh_report(&input, &dir.join("out.glb"), &["-t", "0.05"]);
    assert_eq!(
        (&r["status"], &r["watertight"]),
        (&"degraded".into(), &false.into())
    );
    let faces = r["face_reports"].as_array().unwrap();
    let not_ok: Vec<(&serde_json::Value, &serde_json::Value)> = faces
        .iter()
        .filter(|f| f["status"] != "ok")
        .map(|f| (&f["status"], &f["reason"]))
        .collect();
    assert_eq!(not_ok.len(), 1, "{not_ok:?}");
    assert_eq!(not_ok[0].0, "failed");
    assert!(
        not_ok[0].1.as_str().unwrap().contains("FANCY_SURFACE"),
        "{not_ok:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--split-closed` cuts every face on a surface closed in one direction at two iso-lines
/// half a period apart (what OpenCASCADE's ShapeUpgrade_ShapeDivideClosed does): the holed
/// plate's two bores and the cone become two faces each, and the meshes keep their area
/// and stay closed and within the tolerance.
#[test]
fn split_closed_cuts_each_closed_face_in_two() {
    for (name, faces, split) in [("holed_plate.step", 8, 10), ("cone.step", 2, 3)] {
        let dir = temp(&format!("split_closed_{name}"));
        let whole = common::mesh_report(&fixture(name), &dir.join("whole.obj"), &["-t", "0.05"]);
        let cut = common::mesh_report(
            &fixture(name),
            &dir.join("cut.obj"),
            &["-t", "0.05", "--split-closed"],
        );
        assert_eq!(
            (whole["faces"].as_u64(), cut["faces"].as_u64()),
            (Some(faces), Some(split))
        );
        for r in [&whole, &cut] {
            assert_eq!(
                (&r["status"], &r["watertight"]),
                (&"ok".into(), &true.into()),
                "{name}"
            );
        }
        let area = |file: &str| {
            let obj = common::read_obj(&dir.join(file));
            common::area(&obj.positions, &obj.objects.concat())
        };
        let (a, b) = (area("whole.obj"), area("cut.obj"));
        assert!(
            (b / a - 1.0).abs() < 2e-3,
            "{name}: area {a} whole, {b} cut"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Issue 33, class 5 (an edge 12 mm off its face): fixtures/far_nappe_frustum.step is a closed
/// frustum on the nappe of a cone beyond its apex (as Euclid wrote a screw's cone). Its
/// circles projected to the apex, the near nappe's foot point; the nearer of the two nappes
/// is taken, and the solid is watertight and within the tolerance.
#[test]
fn class33_faces_beyond_a_cone_apex() {
    let r = ok_and_watertight("far_nappe_frustum.step", "0.05");
    assert!(
        r["chord_ratio"].as_f64().unwrap() <= 1.0,
        "{}",
        r["chord_ratio"]
    );
}

/// Class 4, tori as some writers define them: fixtures/torus_patches.step holds a quarter
/// patch of a ring torus, of the outer and of the inner part of a spindle torus (minor radius
/// larger than the major, as thread run-outs are written) and of a horn torus (equal radii).
/// The inner spindle part lies beyond the axis and was projected onto the outer part (its
/// loops millimetres off their edges, and meshing it ran for minutes); every face is now ok
/// within the tolerance.
#[test]
fn class4_spindle_and_horn_tori() {
    let warnings = faces_ok_within("torus_patches.step", 0.01, 4);
    assert!(warnings.is_empty(), "{warnings:?}");
}

/// Class 4, cones over every range: fixtures/cone_patches.step holds quarter patches of a cone
/// above and below v = 0, on the far nappe beyond the apex, on a cone of radius 0 below its
/// apex, and on one written with a negative semi-angle (outside the standard, but written:
/// it failed as "semi-angle not in (0, pi/2)"; now read as the cone about the reversed axis,
/// with a warning). Every face ok within the tolerance.
#[test]
fn class4_cones_on_both_nappes_and_negative_angles() {
    let warnings = faces_ok_within("cone_patches.step", 0.01, 5);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("negative semi-angle"), "{warnings:?}");
}

/// Class 2, whole spheres bounded by a vertex loop alone (as OpenCASCADE writes them):
/// fixtures/whole_spheres.step has the vertex at the frame's +z pole, at its -z pole, and at
/// the +z pole of a tilted frame; whole_spheres_coarse.step is the same with the 2 mm
/// uncertainty of stress model 2:868. The vertex was put on the first corner of the natural
/// bounds whichever pole it was (the tilted sphere's south pole took the north pole's place:
/// triangles from pole to pole, 3.3 mm off), and the 2 mm uncertainty merged the two poles
/// and a pole with a seam node 1.7 mm away. Every face is now ok within the tolerance.
#[test]
fn class2_whole_spheres_bounded_by_a_vertex() {
    for name in ["whole_spheres.step", "whole_spheres_coarse.step"] {
        let warnings = faces_ok_within(name, 0.01, 3);
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
    }
}

/// Zero-width slits (k1_soliddesigner's planes hold one as a hole loop): two edges of a face
/// on one curve, there and back. fixtures/slit_plate.step cuts such a slit along a circle
/// into a square plate. Each edge puts its nodes on the same places of the same curve and the
/// face failed as "nodes coincide" (meshed leniently, degraded); now the later node of each
/// pair is parted by a hair in (u, v), and the plate is ok with its whole area (the slit has
/// none), every triangle facing the same way.
#[test]
fn slit_between_two_edges_on_one_curve() {
    let warnings = faces_ok_within("slit_plate.step", 0.01, 1);
    assert!(warnings.is_empty(), "{warnings:?}");
    let (dir, _, obj) = mesh_obj("slit_plate.step", "0.01");
    let area = common::area_along(&obj.positions, &obj.objects.concat(), DVec3::Z);
    assert!((area - 400.0).abs() < 1e-6, "area {area}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Edges ending where a closed, clamped B-spline closes (class 5; stress 1:15 and six more
/// models, first taken for slits): fixtures/closed_spline_edges.step has three discs of
/// radius 5 bounded by a B-spline circle split at its closure, with the curve, against it and
/// as TRIMMED_CURVEs trimmed by point. Read by projection, each disc's second edge was its
/// first again and every face failed ("zero-area face"); now each disc is ok with its area,
/// short of pi r^2 by less than its perimeter times the tolerance.
#[test]
fn class5_edges_ending_where_a_closed_bspline_closes() {
    let warnings = faces_ok_within("closed_spline_edges.step", 0.01, 3);
    assert!(warnings.is_empty(), "{warnings:?}");
    let (dir, _, obj) = mesh_obj("closed_spline_edges.step", "0.01");
    assert_eq!(obj.objects.len(), 3);
    let disc = std::f64::consts::PI * 25.0;
    for tris in &obj.objects {
        let area = common::area_along(&obj.positions, tris, DVec3::Z);
        assert!(
            area < disc && disc - area < 2.0 * std::f64::consts::PI * 5.0 * 0.01,
            "area {area} against {disc}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Edges beyond a B-spline face's parameter range (class 3's neighbour: a tolerant B-rep;
/// crankshaft_acis's face #1605 has edges 0.17 mm outside it): fixtures/beyond_bspline_edges.step
/// is a thin face on a B-spline arch whose two long edges meet just outside the patch at
/// 0.07 degrees. Projected onto the patch both landed on its boundary line, one over the
/// other, and the face was degraded ("a node lies on the boundary segment"); projected past
/// the end of the range they keep their order, and the face is ok with the area its edges
/// bound: the integral of the gap between them along the arch (OpenCASCADE's 1.596 mm^2
/// clips the face at the patch's end).
#[test]
fn class3_edges_beyond_a_bspline_range_keep_their_order() {
    // The gap is the file's, and said: each edge is off the patch by up to 0.03 mm.
    let warnings = faces_ok_within("beyond_bspline_edges.step", 0.05, 1);
    assert!(
        warnings.len() == 3 && warnings.iter().all(|w| w.contains("off its curve")),
        "{warnings:?}"
    );
    let (dir, _, obj) = mesh_obj("beyond_bspline_edges.step", "0.05");
    let area = common::area(&obj.positions, &obj.objects[0]);
    // The face between the edges, x_down(y) to x_back(y) for y in [1, 9], on the arch
    // z = 16 t (1 - t), y = 10 t (make_step_fixtures.py: beyond_bspline_edges).
    let n = 10_000;
    let exact: f64 = (0..n)
        .map(|i| {
            let s = (i as f64 + 0.5) / n as f64;
            let (y, t) = (1.0 + 8.0 * s, 0.1 + 0.8 * s);
            let back = 0.5 * (1.0 - s).powi(2) - 0.03 * s * (1.0 - s) - 0.03 * s * s;
            let down = -0.03 + 0.02 * (9.0 - y) / 8.0;
            let slope = 16.0 * (1.0 - 2.0 * t) / 10.0;
            (back - down) * (1.0 + slope * slope).sqrt() * 8.0 / n as f64
        })
        .sum();
    assert!(
        (area - exact).abs() < 1e-2 * exact,
        "area {area} against {exact}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Lines written off their vertices (class 3, header_pcblib: 0.56 to 3 mm off, parallel to
/// the segment between them): fixtures/shifted_lines_cube.step moves every edge line of the
/// 10 mm cube 0.5 mm off. Meshed on the lines, all six faces were degraded (chord 37 E: edge
/// nodes off their planes); now each edge is the line through its vertices, said once per
/// edge, and the cube is ok and closed with its exact volume.
#[test]
fn class3_lines_off_their_vertices_run_through_them() {
    let warnings = faces_ok_within("shifted_lines_cube.step", 0.01, 6);
    assert!(
        warnings.len() == 12
            && warnings
                .iter()
                .all(|w| w.contains("line misses its vertices by 5.000e-1 mm")),
        "{warnings:?}"
    );
    let (dir, _, obj) = mesh_obj("shifted_lines_cube.step", "0.01");
    assert_eq!(
        common::check_closed(&obj.positions, &obj.objects[0]),
        (0, 0, 0)
    );
    let volume = common::volume(&obj.positions, &obj.objects[0]);
    assert!((volume - 1000.0).abs() < 1e-9, "volume {volume}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Edges that stand off their face in the file (class 3, "report the gap as data";
/// t106blade_ansa's lie 0.73 mm off at 0.22 mm): fixtures/lifted_edges_cylinder.step has a
/// quarter cylinder of radius 10 whose four edges lie at radius 10.05. The mesh follows the
/// edges; refinement chased the gap at every boundary node for 12 rounds (40,514 triangles)
/// and the face was degraded at 0.05 mm. Now the chord error measures the face's own
/// triangles (boundary nodes at their (u, v) on the surface), the face is ok at 0.01 mm, and
/// the gap is the report's `boundary_gap` and the summary's last word on the chord.
#[test]
fn class3_edges_off_their_face_report_the_gap() {
    let dir = temp("lifted_edges_cylinder");
    let out = dir.join("out.obj");
    let report = dir.join("r.json");
    let o = common::bubblemesh(&[
        "mesh",
        fixture("lifted_edges_cylinder.step").to_str().unwrap(),
        "-t",
        "0.01",
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("edges or vertices up to 5.000e-2 mm off their faces (the file's)"),
        "{line}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let face = &r[0]["face_reports"][0];
    assert_eq!(face["status"], "ok");
    let gap = face["boundary_gap"].as_f64().unwrap();
    assert!((gap - 0.05).abs() < 1e-6, "gap {gap}");
    assert!((r[0]["max_boundary_gap"].as_f64().unwrap() - gap).abs() < 1e-12);
    assert!(face["max_chord_error"].as_f64().unwrap() <= 0.01);
    // Refinement does not chase what it cannot reach.
    assert!(face["triangles"].as_u64().unwrap() < 1000, "{face}");
    // The mesh follows the edges: its outermost points are theirs, at radius 10.05.
    let obj = common::read_obj(&out);
    let outer = obj
        .positions
        .iter()
        .map(|p| p.truncate().length())
        .fold(0.0, f64::max);
    assert!((outer - 10.05).abs() < 1e-9, "outer radius {outer}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Meshes a fixture at `tolerance` (exit 0) and checks that it has `faces` faces, each ok
/// within the tolerance; returns the warnings `info` gives for it.
fn faces_ok_within(name: &str, tolerance: f64, faces: u64) -> Vec<String> {
    let dir = temp(name);
    let report = dir.join("r.json");
    let tol = tolerance.to_string();
    let o = common::bubblemesh(&[
        "mesh",
        fixture(name).to_str().unwrap(),
        "-t",
        &tol,
        "-o",
        dir.join("m.glb").to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let r: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r[0]["faces"], faces);
    for f in r[0]["face_reports"].as_array().unwrap() {
        assert_eq!(f["status"], "ok", "{f}");
        assert!(f["max_chord_error"].as_f64().unwrap() <= tolerance, "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let (_, infos, _) = common::info_json(&[&fixture(name)]);
    infos[0]["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}
