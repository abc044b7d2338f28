//! STL, PLY and 3MF through the binary, read back by real consumers (trimesh for all three,
//! lib3mf's strict reader for 3MF), and glTF's `--up`/`--units` checked by the validator.

mod common;

use common::{fixture, mesh_report, tmp, venv_python};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Models with one body, several bodies (an assembly) and colours (where the corpus is).
fn models() -> Vec<PathBuf> {
    let mut m = vec![
        fixture("holed_plate.step"),
        fixture("assembly.step"),
        fixture("torus.step"),
        fixture("open_shell.step"),
    ];
    if let Some(c) = common::corpus2() {
        m.push(c.join("boundarycolors_3dx.step"));
    }
    m
}

fn stem(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}

/// What trimesh makes of each file: triangles, watertight, winding consistent, volume (mm^3).
fn trimesh_facts(files: &[PathBuf]) -> Option<Vec<Value>> {
    let mut python = venv_python("trimesh")?;
    let o = python
        .arg("-c")
        .arg(
            "import sys, json, trimesh\n\
             for f in sys.argv[1:]:\n\
             \x20   m = trimesh.load(f, force='mesh', process=False)\n\
             \x20   n = len(m.faces)\n\
             \x20   m.merge_vertices()\n\
             \x20   print(json.dumps({'triangles': n, 'watertight': bool(m.is_watertight),\n\
             \x20       'winding': bool(m.is_winding_consistent), 'volume': float(m.volume)}))",
        )
        .args(files)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
    )
}

/// trimesh reads STL (binary and ASCII), PLY and 3MF with the report's triangle count; on
/// closed models each is watertight, consistently wound and of one positive volume (the
/// triangles face out of the material), the same in every format.
#[test]
fn trimesh_reads_every_format_with_the_report_counts() {
    let mut files = vec![];
    let mut expect = vec![];
    for m in models() {
        for (ext, extra) in [
            ("stl", &[][..]),
            ("ascii.stl", &["--stl-ascii"][..]),
            ("ply", &[][..]),
            ("3mf", &[][..]),
        ] {
            let out = tmp(&format!("fmt-{}.{ext}", stem(&m)));
            let r = mesh_report(&m, &out, extra);
            assert_eq!(r["status"], "ok", "{r}");
            let closed = r["open_bodies"] == 0;
            expect.push((out.clone(), r["triangles"].as_u64().unwrap(), closed));
            files.push(out);
        }
    }
    let Some(facts) = trimesh_facts(&files) else {
        return;
    };
    let mut volumes: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for ((file, triangles, closed), f) in expect.iter().zip(&facts) {
        assert_eq!(
            f["triangles"].as_u64(),
            Some(*triangles),
            "{}",
            file.display()
        );
        if *closed {
            assert_eq!(f["watertight"], true, "{}", file.display());
            assert_eq!(f["winding"], true, "{}", file.display());
            let v = f["volume"].as_f64().unwrap();
            assert!(
                v > 0.0,
                "{}: volume {v}: faces point inwards",
                file.display()
            );
            let model = stem(file).split('.').next().unwrap().to_string();
            volumes.entry(model).or_default().push(v);
        }
    }
    for (model, v) in volumes {
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(hi - lo <= 1e-4 * hi, "{model}: volumes {v:?}");
    }
}

/// Every PLY triangle names its B-rep face and body: the counts per face are the report's.
#[test]
fn ply_face_ids_are_the_reports_faces() {
    for m in models() {
        let out = tmp(&format!("ids-{}.ply", stem(&m)));
        let r = mesh_report(&m, &out, &[]);
        let bytes = std::fs::read(&out).unwrap();
        let end = b"end_header\n";
        let at = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
        let header = String::from_utf8_lossy(&bytes[..at]).into_owned();
        assert!(
            header.contains("format binary_little_endian 1.0"),
            "{header}"
        );
        assert!(header.contains("property int face_id"), "{header}");
        let count = |what: &str| -> usize {
            let line = header.lines().find(|l| l.starts_with(what)).unwrap();
            line.rsplit(' ').next().unwrap().parse().unwrap()
        };
        let (nv, nf) = (count("element vertex"), count("element face"));
        assert_eq!(nf as u64, r["triangles"].as_u64().unwrap());
        let faces = &bytes[at + 12 * nv..];
        assert_eq!(faces.len(), nf * 21, "a record per triangle, nothing after");
        let mut per_face = std::collections::BTreeMap::<i32, u64>::new();
        let int = |s: &[u8]| i32::from_le_bytes(s.try_into().unwrap());
        for rec in faces.chunks(21) {
            assert_eq!(rec[0], 3);
            for k in 0..3 {
                let v = int(&rec[1 + 4 * k..5 + 4 * k]);
                assert!((0..nv as i32).contains(&v));
            }
            *per_face.entry(int(&rec[13..17])).or_default() += 1;
            let body = int(&rec[17..21]);
            assert!((0..r["bodies"].as_i64().unwrap() as i32).contains(&body));
        }
        // A face placed in several bodies counts once per body in both.
        let mut want = std::collections::BTreeMap::<i32, u64>::new();
        for f in r["face_reports"].as_array().unwrap() {
            let n = f["triangles"].as_u64().unwrap();
            if n > 0 {
                want.insert(f["face"].as_i64().unwrap() as i32, n);
            }
        }
        for (face, n) in &per_face {
            assert_eq!(n % want[face], 0, "{}: face {face}", m.display());
        }
        assert_eq!(
            per_face.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>()
        );
    }
}

/// lib3mf's strict reader takes the 3MF without a warning: one manifold, oriented object per
/// body named after its product, one build item each, a base material per face colour.
#[test]
fn lib3mf_validates_the_3mf() {
    let mut cases = vec![];
    for m in models() {
        let out = tmp(&format!("lib3mf-{}.3mf", stem(&m)));
        let r = mesh_report(&m, &out, &[]);
        cases.push((out, r));
    }
    let Some(mut python) = venv_python("lib3mf") else {
        return;
    };
    let o = python
        .arg("-c")
        .arg(
            "import sys, json, lib3mf\n\
             w = lib3mf.get_wrapper()\n\
             for f in sys.argv[1:]:\n\
             \x20   m = w.CreateModel()\n\
             \x20   r = m.QueryReader('3mf')\n\
             \x20   r.SetStrictModeActive(True)\n\
             \x20   r.ReadFromFile(f)\n\
             \x20   objs = []\n\
             \x20   it = m.GetMeshObjects()\n\
             \x20   while it.MoveNext():\n\
             \x20       o = it.GetCurrentMeshObject()\n\
             \x20       objs.append([o.GetName(), o.GetTriangleCount(), o.IsManifoldAndOriented()])\n\
             \x20   items = 0\n\
             \x20   b = m.GetBuildItems()\n\
             \x20   while b.MoveNext(): items += 1\n\
             \x20   colours = 0\n\
             \x20   g = m.GetBaseMaterialGroups()\n\
             \x20   while g.MoveNext(): colours += g.GetCurrentBaseMaterialGroup().GetCount()\n\
             \x20   print(json.dumps({'warnings': r.GetWarningCount(), 'objects': objs,\n\
             \x20       'items': items, 'colours': colours, 'unit': str(m.GetUnit())}))",
        )
        .args(cases.iter().map(|c| &c.0))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), cases.len());
    for ((file, r), got) in cases.iter().zip(&lines) {
        let name = file.display();
        assert_eq!(got["warnings"], 0, "{name}: {got}");
        // lib3mf's eModelUnit: 1 is MilliMeter.
        assert_eq!(got["unit"], "1", "{name}: {got}");
        let bodies = r["body_reports"].as_array().unwrap();
        let objects = got["objects"].as_array().unwrap();
        assert_eq!(objects.len(), bodies.len(), "{name}");
        assert_eq!(got["items"].as_u64(), Some(bodies.len() as u64), "{name}");
        for (o, b) in objects.iter().zip(bodies) {
            assert!(
                o[0].as_str()
                    .unwrap()
                    .starts_with(b["name"].as_str().unwrap())
            );
            assert_eq!(o[1], b["triangles"], "{name}");
            if b["closed"] == true {
                assert_eq!(o[2], true, "{name}: {} not manifold and oriented", o[0]);
            }
        }
        assert!(got["colours"].as_u64().unwrap() >= 1);
    }
    // The colour file keeps its distinct colours (as many as the GLB's materials).
    for ((file, r), got) in cases.iter().zip(&lines) {
        if !file.to_string_lossy().contains("boundarycolors") {
            continue;
        }
        let glb = file.with_extension("glb");
        mesh_report(Path::new(r["input"].as_str().unwrap()), &glb, &[]);
        let (doc, _) = common::read_glb(&glb);
        let materials = doc["materials"].as_array().unwrap().len() as u64;
        assert!(materials > 1, "the file has several colours");
        assert_eq!(got["colours"].as_u64(), Some(materials));
    }
}

/// `--split bodies`: one STL per placed body, OUT.PRODUCT.stl (a repeated product numbered),
/// each closed body's file watertight on its own; the manifest lists every file.
#[test]
fn split_bodies_writes_one_stl_per_body() {
    let dir = tmp("split");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("asm.stl");
    let man = dir.join("m.jsonl");
    let o = bubblemesh!(
        "mesh",
        fixture("assembly.step"),
        "-o",
        out,
        "--split",
        "bodies",
        "-t",
        "0.05",
        "--manifest",
        man,
        "--report",
        dir.join("r.json")
    );
    assert!(o.status.success(), "{o:?}");
    let r: Value = serde_json::from_slice(&std::fs::read(dir.join("r.json")).unwrap()).unwrap();
    let r = &r[0];
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".stl"))
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["asm.base.stl", "asm.pin_right.stl", "asm.pin_right_2.stl"]
    );
    let outputs = r["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 3);
    let line: Value = serde_json::from_str(std::fs::read_to_string(&man).unwrap().trim()).unwrap();
    assert_eq!(line["outputs"].as_array().unwrap().len(), 3);
    let files: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    let Some(facts) = trimesh_facts(&files) else {
        return;
    };
    let total: u64 = facts.iter().map(|f| f["triangles"].as_u64().unwrap()).sum();
    assert_eq!(total, r["triangles"].as_u64().unwrap());
    assert!(
        facts
            .iter()
            .all(|f| f["watertight"] == true && f["volume"].as_f64().unwrap() > 0.0)
    );
    let bad = bubblemesh!(
        "mesh",
        fixture("assembly.step"),
        "-o",
        dir.join("x.glb"),
        "--split",
        "bodies"
    );
    assert_eq!(bad.status.code(), Some(2));
}

/// `--up z --units mm`: the GLB holds the CAD coordinates as they are (its bounds are the
/// OBJ's), says so in `asset.extras`, and still passes the validator.
#[test]
fn gltf_up_and_units_keep_the_cad_frame() {
    let m = fixture("holed_plate.step");
    let glb = tmp("axes.glb");
    let obj = tmp("axes.obj");
    mesh_report(
        &m,
        &glb,
        &["--up", "z", "--units", "mm", "--normals", "none"],
    );
    mesh_report(&m, &obj, &[]);
    let (doc, _) = common::read_glb(&glb);
    assert_eq!(doc["asset"]["extras"]["up"], "z");
    assert_eq!(doc["asset"]["extras"]["units"], "mm");
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for a in doc["accessors"].as_array().unwrap() {
        if let (Some(min), Some(max)) = (a["min"].as_array(), a["max"].as_array()) {
            if min.len() == 3 {
                for k in 0..3 {
                    lo[k] = lo[k].min(min[k].as_f64().unwrap());
                    hi[k] = hi[k].max(max[k].as_f64().unwrap());
                }
            }
        }
    }
    let o = common::read_obj(&obj);
    for k in 0..3 {
        let (a, b) = o
            .positions
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[k]), b.max(p[k])));
        assert!(
            (lo[k] - a).abs() < 1e-3 && (hi[k] - b).abs() < 1e-3,
            "axis {k}"
        );
    }
    common::assert_gltf_valid(&[&glb]);
}

/// Each format is the same bytes with 1 and 2 threads (and meshopt-compressed glTF too).
#[test]
fn new_formats_are_deterministic() {
    let meshopt = ["--edges", "--instancing", "gpu", "--compress", "meshopt"];
    for (ext, extra) in [
        ("stl", &[][..]),
        ("ply", &[]),
        ("3mf", &[]),
        ("glb", &meshopt[..]),
    ] {
        let a = tmp(&format!("det1.{ext}"));
        let b = tmp(&format!("det2.{ext}"));
        let with = |threads| [&["--threads", threads][..], extra].concat();
        mesh_report(&fixture("assembly.step"), &a, &with("1"));
        mesh_report(&fixture("assembly.step"), &b, &with("2"));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "{ext}"
        );
    }
}
