//! IGES end to end: `info` and `mesh` on ../shared/iges-corpus (skipped when absent) against
//! what OpenCASCADE reads and sews (MANIFEST.tsv's faces; the free edges and closed shells of
//! its BRepBuilderAPI_Sewing at bubblemesh's distance, measured by scripts/crosscheck_iges.py,
//! docs/benchmarks/iges.md), and on the project's own IGES fixtures.

mod common;

use common::*;

/// Per corpus file: the free edges OpenCASCADE's sewing leaves and the shells it closes
/// (scripts/crosscheck_iges.py). bubblemesh must leave no more and close at least as many,
/// except where `EXPLAINED` says why not.
const OCC_SEWN: [(&str, u64, u64); 13] = [
    ("bracket_spatial_interop", 0, 1),
    ("buc50025_strim100", 16, 0),
    ("impeller_sw2010", 0, 1),
    ("l1_catia4", 47, 0),
    ("m4insert_freecad_occ68", 0, 1),
    ("part131_ansa9", 9, 0),
    ("part33327_c3d", 0, 4),
    ("sheltchannel_catia5r20", 0, 2713),
    ("spring_inventor2011", 0, 1),
    ("surf114_unknown", 12, 0),
    ("torus_harmonyware", 4, 0),
    ("uki60998_ideas6", 0, 1),
    ("vz387_rhino2001", 7, 0),
];

/// Where bubblemesh does not match OpenCASCADE's sewing, and why (none since C3D's one-face
/// solids in subfigures placed together are sewn across their placements).
const EXPLAINED: [(&str, &str); 0] = [];

/// Files whose mesh is degraded, and why (the file's, as far as we know): none since the
/// curves on a face's own surface give their (u, v) unprojected (part131_ansa9's outer curve
/// runs back and forth along one side within the file's resolution, and the projections'
/// rounding crossed it).
const DEGRADED: [(&str, &str); 0] = [];

#[test]
fn iges_corpus_reads_the_faces_opencascade_transfers_and_sews_as_tight() {
    let Some(dir) = iges_corpus() else {
        eprintln!("skipped: ../shared/iges-corpus not found");
        return;
    };
    let manifest = read_tsv(&dir.join("MANIFEST.tsv"));
    let (_, reports, stderr) = info_json(&[&dir]);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(reports.len(), manifest.len(), "one report per corpus file");
    for r in &reports {
        let name = input_stem(r);
        assert_eq!(r["format"], "iges", "{name}");
        assert!(
            r["errors"].as_array().unwrap().is_empty(),
            "{name}: {}",
            r["errors"]
        );
        let want: u64 = manifest[&name]["occ_faces"].parse().unwrap();
        assert_eq!(r["faces"].as_u64().unwrap(), want, "{name}: faces");
        assert_eq!(
            r["faces_unique"], r["faces_in_file"],
            "{name}: a face dropped"
        );
        let &(_, occ_free, occ_closed) = OCC_SEWN.iter().find(|o| o.0 == name).unwrap();
        let closed = r["shells"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| s["closed"] == true)
            .count() as u64;
        let free = r["sewing"]["free_edges"].as_u64().unwrap_or(0);
        let explained = EXPLAINED.iter().any(|e| e.0 == name);
        assert!(
            explained || (free <= occ_free && closed >= occ_closed),
            "{name}: {free} free edges and {closed} closed shells; OpenCASCADE's sewing \
             {occ_free} and {occ_closed}"
        );
        if explained {
            assert!(free > occ_free, "{name}: the explanation no longer applies");
        }
    }
}

#[test]
fn iges_corpus_meshes_watertight_where_closed() {
    let Some(dir) = iges_corpus() else {
        eprintln!("skipped: ../shared/iges-corpus not found");
        return;
    };
    let out = tmp("iges_corpus");
    let report = out.join("report.json");
    std::fs::create_dir_all(&out).unwrap();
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
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"));
    let reports: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(reports.len(), 13);
    for r in &reports {
        let name = input_stem(r);
        assert_eq!(r["faces_failed"], 0, "{name}: {}", r["error"]);
        match DEGRADED.iter().find(|d| d.0 == name) {
            Some(_) => assert_eq!(
                r["status"], "degraded",
                "{name}: the reason no longer applies"
            ),
            None => {
                assert_eq!(r["status"], "ok", "{name}: {}", r["error"]);
                assert_eq!(r["watertight"], true, "{name}");
                assert!(r["chord_ratio"].as_f64().unwrap() <= 1.0, "{name}");
            }
        }
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn iges_is_read_by_extension_and_sewing_can_be_turned_off() {
    let Some(dir) = iges_corpus() else {
        eprintln!("skipped: ../shared/iges-corpus not found");
        return;
    };
    let file = dir.join("m4insert_freecad_occ68.igs");
    let (_, sewn, _) = info_json(&[&file]);
    assert_eq!(sewn[0]["shells"].as_array().unwrap().len(), 1);
    assert_eq!(sewn[0]["sewing"]["free_edges"], 0);
    let o = bubblemesh!("info", "--json", "--sew", "off", file);
    let off: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(off[0]["shells"].as_array().unwrap().len(), 195);
    assert!(off[0]["sewing"].is_null());
}

#[test]
fn iges_fixtures_mesh_watertight_in_both_of_opencascades_modes() {
    // OpenCASCADE's writer: loose trimmed surfaces (mode 0) and B-rep (mode 1) of one part
    // mesh alike, and the loose faces sew into one closed shell.
    let out = tmp("iges_fixtures");
    std::fs::create_dir_all(&out).unwrap();
    let report = out.join("report.json");
    let inputs = [
        "iges_bracket_faces.igs",
        "iges_bracket_brep.igs",
        "iges_knob_faces.igs",
        "iges_splines.igs",
        "iges_swept.igs",
        "iges_subfigures.igs",
        "iges_fitted_tips.igs",
    ];
    let mut args: Vec<std::ffi::OsString> = vec!["mesh".into()];
    args.extend(inputs.iter().map(|f| fixture(f).into_os_string()));
    args.extend(["-o".into(), out.clone().into_os_string()]);
    args.extend([
        "-t".into(),
        "0.02".into(),
        "--report".into(),
        report.clone().into_os_string(),
    ]);
    let o = bubblemesh(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reports: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for r in &reports {
        let name = input_stem(r);
        assert_eq!(r["status"], "ok", "{name}: {}", r["error"]);
        assert_eq!(r["watertight"], true, "{name}");
    }
    let by = |n: &str| reports.iter().find(|r| input_stem(r) == n).unwrap();
    for n in ["iges_bracket_faces", "iges_bracket_brep", "iges_knob_faces"] {
        assert_eq!(by(n)["open_bodies"], 0, "{n}: closed");
    }
    assert_eq!(
        by("iges_bracket_faces")["faces"],
        by("iges_bracket_brep")["faces"]
    );
    assert_eq!(by("iges_subfigures")["bodies"], 2);
    // A strip whose ends are lines along which S_u vanishes: the collapsed direction's floored
    // size, once graded in, piled 2,568 vertices onto its tips (2,602 triangles, eps_t 37);
    // meshed by the curvature alone it takes under a hundred (78).
    let tips = by("iges_fitted_tips");
    assert!(
        tips["vertices"].as_u64().unwrap() < 300,
        "{}",
        tips["vertices"]
    );
    assert!(tips["eps_t"].as_f64().unwrap() < 1.0, "{}", tips["eps_t"]);
    let (_, info, _) = info_json(&[&fixture("iges_knob_faces.igs")]);
    // The writer's surfaces of revolution are read as the cylinder and sphere they are.
    assert_eq!(info[0]["faces_by_type"]["cylinder"], 1);
    assert_eq!(info[0]["faces_by_type"]["sphere"], 1);
    let (_, info, _) = info_json(&[&fixture("iges_subfigures.igs")]);
    assert_eq!(info[0]["bodies"][0]["instance"], "L-part");
    // info lists the entities by type and the face colours (one 314, on the L).
    assert_eq!(info[0]["entities"]["408 singular subfigure instance"], 2);
    assert_eq!(info[0]["entities"]["143 bounded surface"], 1);
    assert_eq!(info[0]["colours"], 1);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn damaged_iges_is_an_error_naming_the_line_and_writes_nothing() {
    let out = tmp("bad_iges");
    std::fs::create_dir_all(&out).unwrap();
    for (file, says) in [
        ("bad_iges_short_line.igs", "line 21: a record of 60 columns"),
        ("bad_iges_section.igs", "line 7: section letter 'X'"),
        (
            "bad_iges_pointer.igs",
            "line 5, entity #1 (type 110): parameter lines 9999",
        ),
        (
            "bad_iges_truncated.igs",
            "entity #3 (type 110): parameter lines 2-2 beyond",
        ),
    ] {
        let o = bubblemesh!("mesh", fixture(file), "-o", out.join("x.glb"));
        assert_eq!(o.status.code(), Some(1), "{file}");
        let err =
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(file) && err.contains(says), "{file}: {err}");
        assert!(!out.join("x.glb").exists(), "{file}: no output");
    }
    std::fs::remove_dir_all(&out).ok();
}
