//! Helpers shared by the end-to-end tests: run the real binary, read manifests.
#![allow(dead_code)]

use glam::DVec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

/// The shared corpus, when this checkout sits beside it.
pub fn corpus() -> Option<PathBuf> {
    let p = root().join("../shared/step-corpus");
    p.join("MANIFEST.tsv").exists().then_some(p)
}

/// The file name, without its extension, of a report's `input`.
pub fn input_stem(report: &serde_json::Value) -> String {
    Path::new(report["input"].as_str().expect("a report names its input"))
        .file_stem()
        .expect("an input file name")
        .to_string_lossy()
        .into_owned()
}

/// The second shared corpus (files bubblemesh was not written against), when present.
pub fn corpus2() -> Option<PathBuf> {
    let p = root().join("../shared/step-corpus-2");
    p.join("MANIFEST.tsv").exists().then_some(p)
}

/// The third shared corpus (issue 33's unseen files), when present.
pub fn corpus3() -> Option<PathBuf> {
    let p = root().join("../shared/step-corpus-3");
    p.join("MANIFEST.tsv").exists().then_some(p)
}

/// The shared IGES corpus, when present.
pub fn iges_corpus() -> Option<PathBuf> {
    let p = root().join("../shared/iges-corpus");
    p.join("MANIFEST.tsv").exists().then_some(p)
}

/// Runs the real binary with these arguments.
pub fn bubblemesh<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bubblemesh"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// [`bubblemesh`] with arguments of mixed types (str, String, Path, PathBuf), each borrowed:
/// `bubblemesh!("mesh", input, "-o", out, "-q")`.
#[macro_export]
macro_rules! bubblemesh {
    ($($arg:expr),* $(,)?) => {
        $crate::common::bubblemesh(&[$(::std::ffi::OsStr::new(&$arg)),*])
    };
}

/// `bubblemesh info --json` on the inputs: (exit code, parsed reports, stderr).
pub fn info_json(inputs: &[&Path]) -> (i32, Vec<serde_json::Value>, String) {
    let mut args = vec!["info".to_string(), "--json".to_string()];
    args.extend(inputs.iter().map(|p| p.display().to_string()));
    let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let out = bubblemesh(&refs);
    let stdout = String::from_utf8(out.stdout).expect("utf-8 output");
    let reports: Vec<serde_json::Value> = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("info --json is not JSON ({e}): {stdout}"));
    (
        out.status.code().unwrap_or(-1),
        reports,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Rows of a tab-separated manifest, keyed by the `name` column.
pub fn read_tsv(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let text = std::fs::read_to_string(path).expect("manifest readable");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split('\t').collect();
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let row: HashMap<String, String> = header
                .iter()
                .zip(l.split('\t'))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
            (row["name"].clone(), row)
        })
        .collect()
}

pub const SURFACE_KINDS: [&str; 9] = [
    "plane",
    "cylinder",
    "cone",
    "sphere",
    "torus",
    "bspline",
    "revolution",
    "extrusion",
    "offset",
];

/// An OBJ file read back: positions per file and triangles (0-based) per `o` object.
pub struct Obj {
    pub positions: Vec<DVec3>,
    pub objects: Vec<Vec<[usize; 3]>>,
}

/// Area of the triangles `tris` over the positions `p` (mm^2).
pub fn area(p: &[DVec3], tris: &[[usize; 3]]) -> f64 {
    tris.iter()
        .map(|t| 0.5 * (p[t[1]] - p[t[0]]).cross(p[t[2]] - p[t[0]]).length())
        .sum()
}

/// Signed area of the triangles projected along `axis`: a planar region's area when they all
/// face that way, less where some face the other way.
pub fn area_along(p: &[DVec3], tris: &[[usize; 3]], axis: DVec3) -> f64 {
    tris.iter()
        .map(|t| 0.5 * (p[t[1]] - p[t[0]]).cross(p[t[2]] - p[t[0]]).dot(axis))
        .sum()
}

/// Volume the triangles enclose (mm^3), positive when they face outward.
pub fn volume(p: &[DVec3], tris: &[[usize; 3]]) -> f64 {
    tris.iter()
        .map(|t| p[t[0]].dot(p[t[1]].cross(p[t[2]])) / 6.0)
        .sum()
}

pub fn read_obj(path: &Path) -> Obj {
    let text = std::fs::read_to_string(path).expect("OBJ written");
    let mut obj = Obj {
        positions: vec![],
        objects: vec![],
    };
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let v: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
                obj.positions.push(DVec3::new(v[0], v[1], v[2]));
            }
            Some("o") => obj.objects.push(vec![]),
            Some("f") => {
                // `f v`, `f v//vn` or `f v/vt/vn`: the position index comes first.
                let v: Vec<usize> = it
                    .map(|x| x.split('/').next().unwrap().parse::<usize>().unwrap() - 1)
                    .collect();
                obj.objects.last_mut().unwrap().push([v[0], v[1], v[2]]);
            }
            _ => {}
        }
    }
    obj
}

/// The mesh checker of these tests, independent of the library's: every directed edge once
/// and its reverse once (closed, oriented, 2-manifold); no triangle with repeated or
/// coincident corners or zero area. Returns (boundary, non-manifold, degenerate).
pub fn check_closed(p: &[DVec3], tris: &[[usize; 3]]) -> (usize, usize, usize) {
    let mut directed = std::collections::HashMap::new();
    let mut degenerate = 0;
    for t in tris {
        let [a, b, c] = t.map(|i| p[i]);
        if (b - a).cross(c - a).length() == 0.0 {
            degenerate += 1;
        }
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0usize) += 1;
        }
    }
    let (mut boundary, mut nonmanifold) = (0, 0);
    for (&(a, b), &n) in &directed {
        let back = directed.get(&(b, a)).copied().unwrap_or(0);
        if n > 1 || back > 1 {
            nonmanifold += 1;
        } else if back == 0 {
            boundary += 1;
        }
    }
    (boundary, nonmanifold, degenerate)
}

pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bubblemesh-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// A GLB file read back with no glTF library: its JSON document and binary chunk.
pub fn read_glb(path: &Path) -> (serde_json::Value, Vec<u8>) {
    let bytes = std::fs::read(path).expect("GLB written");
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF", "{}: GLB magic", path.display());
    assert_eq!(word(4), 2, "GLB version");
    assert_eq!(word(8), bytes.len(), "GLB length field");
    let json_len = word(12);
    assert_eq!(&bytes[16..20], b"JSON");
    let doc = serde_json::from_slice(&bytes[20..20 + json_len]).expect("GLB JSON chunk");
    let mut bin = vec![];
    let at = 20 + json_len;
    if at < bytes.len() {
        assert_eq!(&bytes[at + 4..at + 8], b"BIN\0");
        bin = bytes[at + 8..at + 8 + word(at)].to_vec();
    }
    (doc, bin)
}

/// The bytes of accessor `index` (tightly packed elements of `size` bytes each).
pub fn accessor_bytes<'a>(
    doc: &serde_json::Value,
    bin: &'a [u8],
    index: usize,
    size: usize,
) -> Vec<&'a [u8]> {
    let a = &doc["accessors"][index];
    let v = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let start = v["byteOffset"].as_u64().unwrap_or(0) as usize
        + a["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = v["byteStride"].as_u64().map(|s| s as usize).unwrap_or(size);
    (0..a["count"].as_u64().unwrap() as usize)
        .map(|k| &bin[start + k * stride..start + k * stride + size])
        .collect()
}

/// A VEC3 float accessor's values.
pub fn accessor_vec3(doc: &serde_json::Value, bin: &[u8], index: usize) -> Vec<DVec3> {
    assert_eq!(doc["accessors"][index]["componentType"], 5126);
    assert_eq!(doc["accessors"][index]["type"], "VEC3");
    accessor_bytes(doc, bin, index, 12)
        .into_iter()
        .map(|b| {
            let f = |k: usize| f32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap()) as f64;
            DVec3::new(f(0), f(1), f(2))
        })
        .collect()
}

/// An f32 accessor of `width` components per element (VEC3: 3, VEC4: 4).
pub fn accessor_floats(
    doc: &serde_json::Value,
    bin: &[u8],
    index: usize,
    width: usize,
) -> Vec<Vec<f64>> {
    assert_eq!(doc["accessors"][index]["componentType"], 5126);
    accessor_bytes(doc, bin, index, 4 * width)
        .into_iter()
        .map(|b| {
            (0..width)
                .map(|k| f32::from_le_bytes(b[4 * k..4 * k + 4].try_into().unwrap()) as f64)
                .collect()
        })
        .collect()
}

/// A SCALAR f32 accessor's values.
pub fn accessor_f32(doc: &serde_json::Value, bin: &[u8], index: usize) -> Vec<f32> {
    let a = &doc["accessors"][index];
    let view = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
        + a["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = view["byteStride"].as_u64().unwrap_or(4) as usize;
    (0..a["count"].as_u64().unwrap() as usize)
        .map(|i| {
            let at = start + i * stride;
            f32::from_le_bytes(bin[at..at + 4].try_into().unwrap())
        })
        .collect()
}

pub fn accessor_u32(doc: &serde_json::Value, bin: &[u8], index: usize) -> Vec<usize> {
    assert_eq!(doc["accessors"][index]["componentType"], 5125);
    accessor_bytes(doc, bin, index, 4)
        .into_iter()
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize)
        .collect()
}

/// The Khronos glTF-Validator runner (`scripts/gltf/validate.mjs`) when its npm package is
/// installed; None otherwise, which fails the calling test when BUBBLEMESH_REQUIRE_TOOLS is set
/// (as `.ci/run` does), so CI cannot skip it silently.
pub fn gltf_validator() -> Option<Command> {
    let dir = root().join("scripts/gltf");
    if dir.join("node_modules/gltf-validator").exists() {
        let mut c = Command::new("node");
        c.arg(dir.join("validate.mjs"));
        return Some(c);
    }
    require_tools("gltf-validator (npm ci --prefix scripts/gltf)");
    None
}

/// The Khronos glTF-Validator passes every one of `files` with no error and no warning
/// (infos and hints allowed); nothing is checked where it is not installed (as for
/// [`gltf_validator`]).
pub fn assert_gltf_valid<P: AsRef<Path>>(files: &[P]) {
    let Some(mut validator) = gltf_validator() else {
        return;
    };
    let o = validator
        .args(files.iter().map(|f| f.as_ref()))
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert_eq!(
        stdout.matches(": 0 errors, 0 warnings").count(),
        files.len(),
        "{stdout}"
    );
}

/// `node scripts/gltf/render.mjs` (three.js's GLTFLoader in headless Chromium) when three.js
/// and Chromium are installed; None as for [`gltf_validator`].
pub fn threejs_renderer() -> Option<Command> {
    let dir = root().join("scripts/gltf");
    let chromium = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if dir.join("node_modules/three").exists()
        && dir.join("node_modules/playwright-core").exists()
        && chromium.exists()
    {
        let mut c = Command::new("node");
        c.arg(dir.join("render.mjs"));
        return Some(c);
    }
    require_tools("three.js and Chromium (npm ci --prefix scripts/gltf; apt-get install chromium)");
    None
}

/// The project's Python (scripts/setup-python.sh) when it has `module`; None as for
/// [`gltf_validator`].
pub fn venv_python(module: &str) -> Option<Command> {
    let py = root().join(".venv/bin/python");
    let ok = py.exists()
        && Command::new(&py)
            .args(["-c", &format!("import {module}")])
            .output()
            .is_ok_and(|o| o.status.success());
    if ok {
        return Some(Command::new(py));
    }
    require_tools(&format!(
        "Python module {module} (bash scripts/setup-python.sh)"
    ));
    None
}

/// Triangles trimesh (an independent glTF reader) finds in each of `files`, every mesh
/// instance counted; None where trimesh is not installed (as for [`gltf_validator`]).
///
/// Primitives are merged per mesh on load: trimesh names each further primitive's scene node
/// with 6 random hex digits, so on a file of ~1,000 faces two collide in about one load in
/// thirty and a face silently goes missing from the scene.
pub fn trimesh_triangle_counts(files: &[PathBuf]) -> Option<Vec<u64>> {
    let mut python = venv_python("trimesh")?;
    let o = python
        .arg("-c")
        .arg(
            "import sys, trimesh\n\
             for f in sys.argv[1:]:\n\
             \x20   s = trimesh.load(f, force='scene', process=False, merge_primitives=True)\n\
             \x20   print(sum(len(g.faces) for g in s.dump()))",
        )
        .args(files)
        .output()
        .expect("python runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let counts: Vec<u64> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.trim().parse().unwrap())
        .collect();
    assert_eq!(counts.len(), files.len(), "trimesh read every file");
    Some(counts)
}

fn require_tools(what: &str) {
    if std::env::var_os("BUBBLEMESH_REQUIRE_TOOLS").is_some() {
        panic!("{what} is required (BUBBLEMESH_REQUIRE_TOOLS is set) but not installed");
    }
    eprintln!("skipped: {what} not installed");
}

/// Meshes `input` to `out` with extra arguments (at `-t 0.05` unless they give `-t`); returns
/// the report's first entry.
pub fn mesh_report(input: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let report = out.with_extension("report.json");
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "mesh".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--report".as_ref(),
        report.as_os_str(),
        "-q".as_ref(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    if !extra.contains(&"-t") {
        args.extend(["-t", "0.05"].map(std::ffi::OsStr::new));
    }
    let o = bubblemesh(&args);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    // Exit 0 for an ok file, 3 for a degraded one (issue 17's exit codes).
    let expected = if r[0]["status"] == "degraded" { 3 } else { 0 };
    assert_eq!(
        o.status.code(),
        Some(expected),
        "{}: {} {}",
        input.display(),
        r[0]["status"],
        String::from_utf8_lossy(&o.stderr)
    );
    r[0].clone()
}

/// Per face: its status and the largest ratio of the distance from the mesh to the exact
/// surface to the face's tolerance, on ten barycentric samples of every triangle, each
/// projected onto the face's surface from its (u, v): denser than the centroid and edge midpoints the mesher
/// checks.
pub fn dense_face_ratios(
    model: &bubblemesh::model::Model,
    opts: &bubblemesh::mesh::tessellate::MeshOptions,
) -> Vec<(bubblemesh::mesh::tessellate::FaceStatus, f64)> {
    let tess = bubblemesh::mesh::tessellate::tessellate(model, opts, None);
    tess.faces
        .iter()
        .map(|fm| {
            let s = model.surface(&model.faces[fm.face.index()]);
            let tol = tess.tolerances[fm.face.index()];
            let mut worst: f64 = 0.0;
            for t in &fm.uv_mesh.tri {
                let [a, b, c] = t.map(|i| i as usize);
                for (wa, wb) in [
                    (1.0 / 3.0, 1.0 / 3.0),
                    (0.6, 0.2),
                    (0.2, 0.6),
                    (0.2, 0.2),
                    (0.5, 0.5),
                    (0.5, 0.0),
                    (0.0, 0.5),
                    (0.25, 0.25),
                    (0.75, 0.125),
                    (0.125, 0.75),
                ] {
                    let wc = 1.0 - wa - wb;
                    let p = fm.points[a] * wa + fm.points[b] * wb + fm.points[c] * wc;
                    let hint = fm.uv()[a] * wa + fm.uv()[b] * wb + fm.uv()[c] * wc;
                    // The foot on the triangle's own piece of surface (not another sheet
                    // of it that passes nearer).
                    let q = s.project_near(p, hint);
                    worst = worst.max(p.distance(s.point(q.x, q.y)) / tol);
                }
            }
            (fm.status.clone(), worst)
        })
        .collect()
}

/// The largest of [`dense_face_ratios`], every face required ok.
pub fn dense_chord_ratio(
    name: &str,
    model: &bubblemesh::model::Model,
    opts: &bubblemesh::mesh::tessellate::MeshOptions,
) -> f64 {
    let mut worst: f64 = 0.0;
    for (status, r) in dense_face_ratios(model, opts) {
        assert_eq!(
            status,
            bubblemesh::mesh::tessellate::FaceStatus::Ok,
            "{name}"
        );
        worst = worst.max(r);
    }
    worst
}
