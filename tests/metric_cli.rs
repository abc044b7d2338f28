//! `bubblemesh metric` through the real binary: closed-form sizes on the fixtures, user fields
//! from patch files and from --metric FILE, and clear errors for bad fields.

mod common;

use common::*;

fn metric_json(args: &[&str]) -> (i32, Vec<serde_json::Value>, String) {
    let mut a = vec!["metric", "--json"];
    a.extend_from_slice(args);
    let out = bubblemesh(&a);
    let stdout = String::from_utf8(out.stdout).unwrap();
    let v = serde_json::from_str(&stdout).unwrap_or_default();
    (
        out.status.code().unwrap_or(-1),
        v,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn face_range(r: &serde_json::Value, key: &str) -> (f64, f64) {
    let faces = r["faces"].as_array().unwrap();
    let lo = faces
        .iter()
        .map(|f| f[key][0].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    let hi = faces
        .iter()
        .map(|f| f[key][1].as_f64().unwrap())
        .fold(0.0, f64::max);
    (lo, hi)
}

/// Sphere R = 12 at e = 0.05: every bubble has d = sqrt(3)/2 * 2 sqrt(2 e R - e^2); the
/// paper's edge rule (eq. 11 as printed) gives 2 / sqrt(3) times more.
#[test]
fn sphere_fixture_has_the_closed_form_size() {
    let sphere = fixture("sphere.step");
    let (code, r, err) = metric_json(&["-t", "0.05", sphere.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let want = 0.75f64.sqrt() * 2.0 * (2.0 * 0.05 * 12.0 - 0.0025f64).sqrt();
    let (lo, hi) = face_range(&r[0], "d2");
    assert!(
        (lo - want).abs() < 0.03 * want && (hi - want).abs() < 0.03 * want,
        "{lo}..{hi} vs {want}"
    );
    let (code, r, _) = metric_json(&[
        "-t",
        "0.05",
        "--chord-rule",
        "edge",
        sphere.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let (lo, _) = face_range(&r[0], "d2");
    assert!((lo - want / 0.75f64.sqrt()).abs() < 0.03 * want);
    // Isotropic: d1 = d2 everywhere.
    let (_, r, _) = metric_json(&[
        "-t",
        "0.05",
        "--metric",
        "isotropic",
        fixture("fillet_box.step").to_str().unwrap(),
    ]);
    assert!(
        r[0]["faces"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["anisotropy"].as_f64().unwrap() < 1.05)
    );
}

/// Plate with holes: planes at D_max, hole walls long along their axis (the anisotropy the
/// method exists for), max size respected.
#[test]
fn plate_planes_take_max_size_and_walls_are_anisotropic() {
    let (code, r, _) = metric_json(&[
        "-t",
        "0.02",
        "--max-size",
        "5",
        fixture("holed_plate.step").to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    for f in r[0]["faces"].as_array().unwrap() {
        match f["surface"].as_str().unwrap() {
            "plane" => assert!(
                (f["d1"][0].as_f64().unwrap() - 5.0).abs() < 1e-6
                    && (f["d2"][1].as_f64().unwrap() - 5.0).abs() < 1e-6
            ),
            "cylinder" => assert!(f["anisotropy"].as_f64().unwrap() > 3.0, "{f}"),
            k => panic!("unexpected {k}"),
        }
    }
}

/// Patch files carry their own fields: a constant tensor (Mesh 3) and expressions with point
/// sources (Mesh 5); a --metric FILE applies one field to every face.
#[test]
fn user_fields_from_patches_and_files() {
    let (code, r, err) = metric_json(&[
        fixture("mesh5_domain.json").to_str().unwrap(),
        fixture("mesh3_trimmed.json").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // Mesh 5: d1 = 2.48 + 0.062 * (distance to the nearest source), within the domain's
    // reach.
    let (lo, hi) = face_range(&r[0], "d1");
    assert!(
        (2.3..2.9).contains(&lo) && (3.7..6.2).contains(&hi),
        "{lo}..{hi}"
    );
    assert!(r[0]["faces"][0]["anisotropy"].as_f64().unwrap() > 2.0);
    // Mesh 3: a constant (u, v) tensor is anisotropic on the patch.
    assert!(r[1]["faces"][0]["anisotropy"].as_f64().unwrap() > 1.2);

    let dir = std::env::temp_dir().join(format!("bubblemesh-metric-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let field = dir.join("field.json");
    std::fs::write(
        &field,
        r#"{"type": "constant", "tensor": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}"#,
    )
    .unwrap();
    let (code, r, _) = metric_json(&[
        "--metric",
        field.to_str().unwrap(),
        fixture("holed_plate.step").to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    // M = I: the unit ball has radius 1, so every diameter is 2 mm.
    let (lo, hi) = face_range(&r[0], "d1");
    assert!(
        (lo - 2.0).abs() < 0.05 && (hi - 2.0).abs() < 0.05,
        "{lo}..{hi}"
    );

    std::fs::write(
        &field,
        r#"{"type": "constant", "tensor": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}"#,
    )
    .unwrap();
    let out = bubblemesh!("metric", "--metric", field, fixture("sphere.step"));
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("field.json") && err.contains("positive-definite"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Every corpus face gets a finite metric (poles, apexes and degenerate patches included).
#[test]
fn corpus_metric_is_finite_everywhere() {
    let Some(dir) = corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    let (code, r, err) = metric_json(&["-t", "0.1", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for file in &r {
        assert_eq!(
            file["status"], "ok",
            "{}: {:?}",
            file["input"], file["errors"]
        );
        for f in file["faces"].as_array().unwrap() {
            for k in ["d1", "d2"] {
                let v = f[k][1].as_f64().unwrap();
                assert!(
                    v.is_finite() && v >= 0.0,
                    "{} face {}: {k} {v}",
                    file["input"],
                    f["face"]
                );
            }
        }
    }
}

/// --min-size floors every diameter; --gradation must exceed 1; the thread count changes
/// nothing in the output.
#[test]
fn min_size_gradation_and_threads() {
    let boxf = fixture("fillet_box.step");
    let (code, r, _) = metric_json(&["-t", "0.01", "--min-size", "2", boxf.to_str().unwrap()]);
    assert_eq!(code, 0);
    let (lo, _) = face_range(&r[0], "d2");
    assert!(lo >= 2.0 - 1e-6, "{lo}");
    let out = bubblemesh!("metric", "--gradation", "1.0", boxf);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("gradation"));
    let a = bubblemesh!("metric", "--json", "--threads", "1", fixture(""));
    let b = bubblemesh!("metric", "--json", "--threads", "2", fixture(""));
    assert_eq!(a.stdout, b.stdout);
}
