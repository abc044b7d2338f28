//! `bubblemesh info` on the real-world corpus in ../shared/step-corpus (skipped when absent):
//! every file loads, no face is dropped or fails, and the face counts match what OpenCASCADE
//! reads (MANIFEST.tsv), except where OpenCASCADE's shape healing changes the count (below).

mod common;

use common::*;

/// Files where OpenCASCADE reports more faces than the file holds, and why. bubblemesh reads
/// the file as written; each difference is OpenCASCADE's healing, which we do not imitate.
const HEALED_BY_OCC: [(&str, u64, &str); 2] = [
    // 414 ADVANCED_FACE entities; OCC: "Wire was split on several wires" makes one face two.
    (
        "b1_euclid",
        414,
        "OpenCASCADE splits one face whose wire it splits",
    ),
    // 90 ADVANCED_FACE + 2 CURVE_BOUNDED_SURFACE = 92; invalid B-rep (brep_valid False), OCC
    // splits faces while fixing "Adjacent edges are not connected".
    (
        "spaceship_alias",
        92,
        "OpenCASCADE splits faces of this invalid B-rep",
    ),
];

#[test]
fn corpus_face_counts_match_opencascade() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let (manifest, reports) = info_with_manifest(&dir);
    let mut mismatches = Vec::new();
    for r in &reports {
        let input = r["input"].as_str().unwrap();
        let name = std::path::Path::new(input)
            .file_stem()
            .unwrap()
            .to_str()
            .unwrap();
        let occ = &manifest[name];
        assert_ne!(r["status"], "failed", "{name}: {:?}", r["errors"]);
        assert_eq!(r["faces_failed"], 0, "{name}: {:?}", r["errors"]);
        let faces = r["faces"].as_u64().unwrap();
        let want: u64 = occ["faces"].parse().unwrap();
        // Never a silent drop: every face entity of the file is in the model.
        assert_eq!(r["faces_unique"], r["faces_in_file"], "{name}");
        match HEALED_BY_OCC.iter().find(|h| h.0 == name) {
            Some(&(_, ours, _)) => {
                assert_eq!(faces, ours, "{name}");
                assert!(
                    faces < want,
                    "{name}: the healing exception no longer applies"
                );
            }
            None => {
                if faces != want {
                    mismatches.push(format!("{name}: {faces} faces, OpenCASCADE {want}"));
                }
                for k in SURFACE_KINDS {
                    let n: u64 = occ[&format!("f_{k}")].parse().unwrap();
                    if r["faces_by_type"][k].as_u64().unwrap() != n {
                        mismatches.push(format!(
                            "{name}: {} {k} faces, OpenCASCADE {n}",
                            r["faces_by_type"][k]
                        ));
                    }
                }
            }
        }
    }
    assert!(mismatches.is_empty(), "{mismatches:#?}");
}

/// Topology is sound wherever OpenCASCADE finds the B-rep valid: every loop closes in 3D and
/// in (u, v), and closed shells use every edge once in each direction. (Edges that sit off
/// their surfaces by more than 1e-4 of the model size are data, reported as warnings, and
/// allowed here.)
#[test]
fn corpus_topology_is_sound_where_the_brep_is_valid() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let manifest = read_tsv(&dir.join("MANIFEST.tsv"));
    let (_, reports, _) = info_json(&[&dir]);
    let mut bad = Vec::new();
    for r in &reports {
        let name = common::input_stem(r);
        if manifest[&name]["brep_valid"] != "True" {
            continue;
        }
        for w in r["warnings"].as_array().unwrap() {
            let w = w.as_str().unwrap();
            if w.contains("open in")
                || w.contains("does not close")
                || w.contains("closed shell")
                || w.contains("misses its vertex")
                || w.contains("winds")
            {
                bad.push(format!("{name}: {w}"));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// step-corpus-3 files whose face count differs from OpenCASCADE's, and why.
const CORPUS3_COUNTS_DIFFER: [(&str, u64, &str); 3] = [
    (
        "b2_cascade4",
        250,
        "OpenCASCADE splits one face whose wire it splits",
    ),
    (
        "part281390_nx9",
        20,
        "OpenCASCADE splits one face whose wire it splits",
    ),
    // Two closed shells in representations no product uses: placed at the origin, with a
    // warning, never dropped; OpenCASCADE does not transfer them.
    ("f1_catia4_debis", 20, "two solids no product places"),
];

/// `info` on step-corpus-3 (skipped when absent): every file loads with no face failed, every
/// face entity of the file is in the model (bare B-spline surfaces of a geometric set too),
/// and the face counts match OpenCASCADE's except where listed above.
#[test]
fn corpus3_face_counts_match_opencascade() {
    let Some(dir) = corpus3() else {
        eprintln!("skipped: ../shared/step-corpus-3 not found");
        return;
    };
    let (manifest, reports) = info_with_manifest(&dir);
    let mut bad = Vec::new();
    for r in &reports {
        let name = input_stem(r);
        if r["status"] == "failed" || r["faces_failed"] != 0 {
            bad.push(format!("{name}: {} {:?}", r["status"], r["errors"]));
        }
        if r["faces_unique"] != r["faces_in_file"] {
            bad.push(format!(
                "{name}: {} faces of {} in the file",
                r["faces_unique"], r["faces_in_file"]
            ));
        }
        let faces = r["faces"].as_u64().unwrap();
        let occ: u64 = manifest[&name]["occ_faces"].parse().unwrap();
        let listed = CORPUS3_COUNTS_DIFFER.iter().find(|d| d.0 == name);
        match listed {
            Some(&(_, ours, why)) if faces != ours || faces == occ => {
                bad.push(format!("{name}: {faces} faces, listed as {ours} ({why})"));
            }
            None if faces != occ => bad.push(format!("{name}: {faces} faces, OpenCASCADE {occ}")),
            _ => {}
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// `info --json` on a corpus folder (no panic, a report per file) and its MANIFEST.tsv.
fn info_with_manifest(
    dir: &std::path::Path,
) -> (
    std::collections::HashMap<String, std::collections::HashMap<String, String>>,
    Vec<serde_json::Value>,
) {
    let manifest = read_tsv(&dir.join("MANIFEST.tsv"));
    let (_, reports, stderr) = info_json(&[dir]);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(reports.len(), manifest.len(), "one report per corpus file");
    (manifest, reports)
}
