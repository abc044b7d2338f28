//! Planes, cylinders and cones through the binary (issue 19): faces whose boundary nodes alone
//! meet the tolerance are meshed from them, with only the nodes shape needs; the straight
//! direction of a ruled face is bounded by the face, not by the tolerance or the model; large
//! radii are sized by their curvature alone.

mod common;

use common::*;

fn mesh_report(input: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!("bubblemesh-flat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tag: String = args
        .concat()
        .chars()
        .filter(|c| c.is_alphanumeric())
        .collect();
    let stem = input.file_stem().unwrap().to_string_lossy();
    let out = dir.join(format!("{stem}{tag}.glb"));
    let report = dir.join(format!("{stem}{tag}.json"));
    let mut all: Vec<std::ffi::OsString> = vec!["mesh".into(), input.into()];
    all.extend([
        "-o".into(),
        out.clone().into(),
        "--report".into(),
        report.clone().into(),
    ]);
    all.extend(["-q".into()]);
    all.extend(args.iter().map(|a| a.into()));
    let o = common::bubblemesh(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let _ = std::fs::remove_file(out);
    let _ = std::fs::remove_file(report);
    r[0].clone()
}

fn faces<'a>(r: &'a serde_json::Value, kind: &str) -> Vec<&'a serde_json::Value> {
    r["face_reports"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["surface"] == kind)
        .collect()
}

fn planar_min_angle(r: &serde_json::Value) -> f64 {
    faces(r, "plane")
        .iter()
        .map(|f| f["min_angle_metric_deg"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min)
}

/// The plate with two holes: its planes are meshed from their boundary nodes with at most one
/// shape node per 16 of them, which raises the planes' smallest angle over the boundary's
/// own Delaunay triangulation (`--min-angle 0`); its hole cylinders are strips (no interior
/// node: a loop of B nodes makes B - 2 triangles). With `--max-size` every face is packed.
/// The inch plate (25.4 times larger) too: its 152 mm hole's circles take the fewest chords
/// within 0.01 mm, 0.9801 of it, over the 0.98 the samples were held to, and every quad of
/// that strip got a node (2,598 triangles, BRepMesh 2,068) before the samples were held to
/// no less than the boundary's own deviation (`refine::sample_target`).
#[test]
fn planes_from_their_boundary_cylinders_as_strips() {
    for name in ["holed_plate.step", "holed_plate_inch.step"] {
        let r = mesh_report(&fixture(name), &["-t", "0.01"]);
        assert_eq!(r["status"], "ok");
        assert_eq!(r["watertight"], true);
        assert!(r["chord_ratio"].as_f64().unwrap() <= 1.0);
        for f in faces(&r, "plane") {
            assert_eq!(f["from_boundary"], true, "{name}: {f}");
            let nodes = f["nodes"].as_u64().unwrap();
            let shape = f["shape_nodes"].as_u64().unwrap();
            assert!(shape <= (nodes - shape) / 16, "{name}: {f}");
        }
        for f in faces(&r, "cylinder") {
            assert_eq!(f["from_boundary"], true, "{name}: {f}");
            assert_eq!(f["shape_nodes"], 0, "{name}: {f}");
            assert_eq!(
                f["triangles"].as_u64().unwrap() + 2,
                f["nodes"].as_u64().unwrap(),
                "{name}: a strip: {f}"
            );
        }
    }
    let plate = fixture("holed_plate.step");
    let r = mesh_report(&plate, &["-t", "0.01"]);
    let bare = mesh_report(&plate, &["-t", "0.01", "--min-angle", "0"]);
    assert!(faces(&bare, "plane").iter().all(|f| f["shape_nodes"] == 0));
    assert!(
        planar_min_angle(&r) > planar_min_angle(&bare),
        "{} vs {}",
        planar_min_angle(&r),
        planar_min_angle(&bare)
    );
    assert!(r["triangles"].as_u64() > bare["triangles"].as_u64());
    let bounded = mesh_report(&plate, &["-t", "0.01", "--max-size", "4"]);
    assert_eq!(bounded["status"], "ok");
    assert!(
        bounded["face_reports"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["from_boundary"] == false)
    );
    assert!(bounded["triangles"].as_u64().unwrap() > 2 * r["triangles"].as_u64().unwrap());
}

/// The pins' end caps in the assembly fixture (discs of 39 nodes): the boundary's own
/// triangulation is a fan of 4.6-degree slivers; one shape node, at the centre, makes it a
/// fan of 9.2 degrees (360 / 39), and a second node would leave that angle where it is, so
/// the face keeps one (it kept two, for a rounding difference, before).
#[test]
fn a_disc_gets_one_shape_node_at_its_centre() {
    let r = mesh_report(&fixture("assembly.step"), &["-t", "0.01"]);
    assert_eq!(r["status"], "ok");
    let caps: Vec<_> = faces(&r, "plane")
        .into_iter()
        .filter(|f| f["nodes"].as_u64().unwrap() > 4)
        .collect();
    assert_eq!(caps.len(), 2);
    for f in caps {
        assert_eq!(f["shape_nodes"], 1, "{f}");
        let boundary = f["nodes"].as_u64().unwrap() - 1;
        assert_eq!(f["triangles"].as_u64().unwrap(), boundary, "a fan: {f}");
        let angle = f["min_angle_metric_deg"].as_f64().unwrap();
        assert!((angle - 360.0 / boundary as f64).abs() < 0.05, "{f}");
    }
}

/// as1_motor_occ at one tolerance for the whole model (-t 136.76, 1e-3 of its largest part):
/// its cylinders of 9-36 m radius once got 177-450 mm along their rulings (a floor taken in
/// raw (u, v), where a radian of u is R mm) and the model 308,492 triangles; BRepMesh makes
/// 15,196 at that deflection. Now ok, watertight, within the tolerance and under BRepMesh's.
#[test]
fn large_radius_cylinders_are_sized_by_their_curvature() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let r = mesh_report(&dir.join("as1_motor_occ.step"), &["-t", "136.76"]);
    assert_eq!(r["status"], "ok", "{}", r["error"]);
    assert_eq!(r["watertight"], true);
    assert!(r["chord_ratio"].as_f64().unwrap() <= 1.0);
    let triangles = r["triangles"].as_u64().unwrap();
    assert!(triangles <= 15_196, "{triangles} triangles");
}

/// The README's two pictures of the plate's top face, one per kind of mesh: the default (the
/// face from its boundary nodes, a few shape nodes) and `--max-size 4` (bounded, graded
/// elements, packed). Regenerated here and compared byte for byte with docs/pictures/
/// (`BUBBLEMESH_BLESS=1` rewrites them), so the README shows what the binary makes.
#[test]
fn readme_pictures_are_current() {
    let plate = fixture("holed_plate.step");
    let pictures = root().join("docs/pictures");
    for (name, extra) in [
        ("default", &[][..]),
        ("max-size-4", &["--max-size", "4"][..]),
    ] {
        let dir =
            std::env::temp_dir().join(format!("bubblemesh-pictures-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut args: Vec<std::ffi::OsString> = vec!["mesh".into(), plate.clone().into()];
        args.extend(["-t".into(), "0.05".into(), "-q".into()]);
        args.extend(["-o".into(), dir.join("plate.glb").into()]);
        args.extend(["--svg".into(), dir.clone().into()]);
        args.extend(extra.iter().map(|a| a.into()));
        let o = common::bubblemesh(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let made = std::fs::read(dir.join("holed_plate.face2.svg")).unwrap();
        let kept = pictures.join(format!("holed_plate.{name}.svg"));
        if std::env::var_os("BUBBLEMESH_BLESS").is_some() {
            std::fs::create_dir_all(&pictures).unwrap();
            std::fs::write(&kept, &made).unwrap();
        }
        assert!(
            std::fs::read(&kept).ok() == Some(made),
            "{} is not what the binary makes (BUBBLEMESH_BLESS=1 rewrites it)",
            kept.display()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
