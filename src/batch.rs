//! `bubblemesh mesh`: a parallel batch of files, each read, meshed and written on its own,
//! with an ordered outcome per file (oxipng's habit); one bad file never stops the others.

use crate::export::write_atomic;
use crate::io::read_model;
use crate::mesh::assemble::{BodyMesh, assemble};
use crate::mesh::budget::Budget;
use crate::mesh::quality::{Quality, combine};
use crate::mesh::tessellate::{FaceStatus, MeshOptions, tessellate_within};
use crate::metric::UserField;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    Glb,
    Gltf,
    Obj,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Glb => "glb",
            Format::Gltf => "gltf",
            Format::Obj => "obj",
        }
    }

    /// The format a name asks for: `glb`, `gltf` or `obj`.
    pub fn from_name(name: &str) -> Option<Format> {
        match name.to_ascii_lowercase().as_str() {
            "glb" => Some(Format::Glb),
            "gltf" => Some(Format::Gltf),
            "obj" => Some(Format::Obj),
            _ => None,
        }
    }

    /// `-f` when given, else the output file's extension, else GLB.
    pub fn choose(flag: Option<&str>, output: Option<&Path>) -> Result<Format, String> {
        if let Some(f) = flag {
            return Format::from_name(f).ok_or_else(|| format!("unknown format {f:?}"));
        }
        Ok(output
            .and_then(|o| o.extension())
            .and_then(|e| Format::from_name(&e.to_string_lossy()))
            .unwrap_or(Format::Glb))
    }
}

/// What a batch is asked to do.
#[derive(Debug)]
pub struct BatchOptions {
    pub mesh: MeshOptions,
    pub user: Option<UserField>,
    pub format: Format,
    /// Write vertex normals (glTF NORMAL, OBJ vn).
    pub normals: bool,
    /// Output file (one input) or directory (several); None: beside each input.
    pub output: Option<PathBuf>,
    /// Directory for per-face SVG pictures in (u, v).
    pub svg: Option<PathBuf>,
    /// Wall time allowed per file (`--timeout`); None: no limit.
    pub timeout: Option<std::time::Duration>,
    /// Triangles allowed per file (`--max-triangles`); None: no limit.
    pub max_triangles: Option<usize>,
}

/// Seconds per stage of one file.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Seconds {
    pub read: f64,
    pub metric: f64,
    pub edges: f64,
    pub faces: f64,
    pub export: f64,
}

/// Per-face lines of the report.
#[derive(Debug, Clone, Serialize)]
pub struct FaceReport {
    pub face: usize,
    pub step_id: Option<u64>,
    pub surface: String,
    /// The chord tolerance this face was meshed to, mm.
    pub tolerance: f64,
    #[serde(flatten)]
    pub status: FaceStatus,
    pub nodes: usize,
    pub triangles: usize,
    #[serde(flatten)]
    pub stats: crate::mesh::tessellate::FaceStats,
    #[serde(flatten)]
    pub quality: Quality,
}

/// Per-body lines of the report.
#[derive(Debug, Clone, Serialize)]
pub struct BodyReport {
    pub name: String,
    pub instance: Option<String>,
    /// The chord tolerance of its faces (the largest, should they differ), mm.
    pub tolerance: f64,
    /// Made of closed shells only.
    pub closed: bool,
    /// Faces turned over to agree with their neighbours (the file's senses disagreed).
    pub flipped_faces: Vec<usize>,
    pub vertices: usize,
    pub triangles: usize,
    pub watertight: bool,
    #[serde(flatten)]
    pub edges: crate::mesh::assemble::EdgeCheck,
    #[serde(flatten)]
    pub quality: Quality,
}

/// The outcome of one input file.
#[derive(Debug, Clone, Serialize)]
pub struct MeshReport {
    pub input: String,
    pub output: Option<String>,
    /// ok, degraded (some face degraded or failed) or failed (nothing written).
    pub status: String,
    pub error: Option<String>,
    /// The chord tolerance, mm (with `--relative`, the largest of the bodies').
    pub tolerance: f64,
    /// The `--relative` fraction, if given: each body's tolerance is this fraction of its
    /// bounding-box diagonal.
    pub relative: Option<f64>,
    pub bodies: usize,
    pub faces: usize,
    pub faces_degraded: usize,
    pub faces_failed: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Every body of closed shells is closed, oriented and 2-manifold with no degenerate
    /// triangle; bodies of open shells are manifold.
    pub watertight: bool,
    /// Bodies with an open shell (free edges expected there).
    pub open_bodies: usize,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    pub degenerate_triangles: usize,
    pub max_chord_error: f64,
    /// The largest ratio of a face's sampled chord error to its tolerance: at most 1 when
    /// every face is within its tolerance.
    pub chord_ratio: f64,
    pub eps_t: f64,
    pub eps_g: f64,
    pub min_angle_metric_deg: f64,
    pub seconds: Seconds,
    pub body_reports: Vec<BodyReport>,
    pub face_reports: Vec<FaceReport>,
}

impl MeshReport {
    fn failed(input: &Path, tolerance: f64, error: String) -> Self {
        MeshReport {
            input: input.display().to_string(),
            output: None,
            status: "failed".into(),
            error: Some(error),
            tolerance,
            relative: None,
            bodies: 0,
            faces: 0,
            faces_degraded: 0,
            faces_failed: 0,
            vertices: 0,
            triangles: 0,
            watertight: false,
            open_bodies: 0,
            boundary_edges: 0,
            nonmanifold_edges: 0,
            degenerate_triangles: 0,
            max_chord_error: 0.0,
            chord_ratio: 0.0,
            eps_t: 0.0,
            eps_g: 0.0,
            min_angle_metric_deg: 0.0,
            seconds: Seconds::default(),
            body_reports: vec![],
            face_reports: vec![],
        }
    }

    pub fn to_text(&self) -> String {
        match &self.error {
            Some(e) if self.status == "failed" => format!("{}: FAILED: {e}\n", self.input),
            _ => format!(
                "{} -> {}: {} bodies, {} faces ({} degraded, {} failed), {} vertices, {} triangles, {}, {}, eps_t {:.3}, eps_g {:.4}, {:.2} s\n",
                self.input,
                self.output.as_deref().unwrap_or("-"),
                self.bodies,
                self.faces,
                self.faces_degraded,
                self.faces_failed,
                self.vertices,
                self.triangles,
                if self.watertight {
                    "watertight".to_string()
                } else {
                    format!(
                        "NOT watertight ({} boundary, {} non-manifold edges)",
                        self.boundary_edges, self.nonmanifold_edges
                    )
                },
                match self.relative {
                    None => format!(
                        "max chord {:.3e} mm (tolerance {})",
                        self.max_chord_error, self.tolerance
                    ),
                    Some(f) => format!(
                        "max chord {:.3} of tolerance ({f} of each body's size, at most {:.3e} mm)",
                        self.chord_ratio, self.tolerance
                    ),
                },
                self.eps_t,
                self.eps_g,
                self.seconds.read
                    + self.seconds.metric
                    + self.seconds.edges
                    + self.seconds.faces
                    + self.seconds.export
            ),
        }
    }
}

/// The output path of one input.
pub fn output_path(input: &Path, opts: &BatchOptions, batch: bool) -> PathBuf {
    let name =
        Path::new(input.file_name().unwrap_or_default()).with_extension(opts.format.extension());
    match &opts.output {
        Some(o) if !batch => o.clone(),
        Some(dir) => dir.join(name),
        None => input.with_extension(opts.format.extension()),
    }
}

/// What a batch tells as it goes (called from worker threads).
pub trait Progress: Sync {
    /// `input` is read and has `faces` faces to mesh.
    fn faces_started(&self, _input: &Path, _faces: usize) {}
    /// One more face of the current file is meshed.
    fn face_done(&self) {}
    /// A file is done (written or failed).
    fn file_done(&self, report: &MeshReport);
}

/// A closure over the finished files is a progress report that ignores faces.
impl<F: Fn(&MeshReport) + Sync> Progress for F {
    fn file_done(&self, report: &MeshReport) {
        self(report)
    }
}

/// Meshes one file and writes its output.
pub fn mesh_file(
    input: &Path,
    output: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> MeshReport {
    let tol = opts.mesh.metric.tolerance;
    if is_input(output, &[input]) {
        return MeshReport::failed(
            input,
            tol,
            format!("{}: the output would overwrite the input", input.display()),
        );
    }
    let t0 = std::time::Instant::now();
    let model = match read_model(input) {
        Ok(m) => m,
        Err(e) => return MeshReport::failed(input, tol, e.to_string()),
    };
    let read = t0.elapsed().as_secs_f64();
    progress.faces_started(input, model.faces.len());
    let budget = Budget::new(opts.timeout, opts.max_triangles);
    let tess = match tessellate_within(&model, &opts.mesh, opts.user.as_ref(), &budget, &|| {
        progress.face_done()
    }) {
        Ok(t) => t,
        Err(why) => return MeshReport::failed(input, tol, format!("{}: {why}", input.display())),
    };
    let tol = tess.tolerances.iter().copied().fold(0.0, f64::max);
    let tol = if tol > 0.0 {
        tol
    } else {
        opts.mesh.metric.tolerance
    };
    let bodies = assemble(&model, &tess);
    let t1 = std::time::Instant::now();
    if let Some(dir) = &opts.svg {
        if let Err(e) = crate::svg::write_faces(&model, &tess, input, dir) {
            return MeshReport::failed(input, tol, e);
        }
    }
    let written = write_atomic(output, |w| match opts.format {
        Format::Obj => crate::export::obj::write_obj(&model, &bodies, opts.normals, w),
        Format::Glb | Format::Gltf => {
            let gltf = crate::export::gltf::GltfOptions {
                binary: opts.format == Format::Glb,
                normals: opts.normals,
            };
            crate::export::gltf::write_gltf(&model, &bodies, gltf, w)
        }
    });
    if let Err(e) = written {
        return MeshReport::failed(input, tol, e);
    }
    let export = t1.elapsed().as_secs_f64();
    let face_reports: Vec<FaceReport> = tess
        .faces
        .iter()
        .map(|f| {
            let face = &model.faces[f.face.index()];
            FaceReport {
                face: f.face.index(),
                step_id: face.step_id,
                surface: model.surface(face).kind().name().to_string(),
                tolerance: tess.tolerances[f.face.index()],
                status: f.status.clone(),
                nodes: f.uv.len(),
                triangles: f.triangles.len(),
                stats: f.stats.clone(),
                quality: f.quality.clone(),
            }
        })
        .collect();
    let degraded = tess
        .faces
        .iter()
        .filter(|f| matches!(f.status, FaceStatus::Degraded(_)))
        .count();
    let failed = tess
        .faces
        .iter()
        .filter(|f| matches!(f.status, FaceStatus::Failed(_)))
        .count();
    let q = combine(tess.faces.iter().map(|f| &f.quality));
    let sum = |g: fn(&BodyMesh) -> usize| bodies.iter().map(g).sum::<usize>();
    let reasons: Vec<String> = tess
        .faces
        .iter()
        .filter_map(|f| match &f.status {
            FaceStatus::Ok => None,
            FaceStatus::Degraded(r) | FaceStatus::Failed(r) => {
                let id = model.faces[f.face.index()]
                    .step_id
                    .map(|i| format!(" (#{i})"))
                    .unwrap_or_default();
                Some(format!("face {}{id}: {r}", f.face.index()))
            }
        })
        .collect();
    MeshReport {
        input: input.display().to_string(),
        output: Some(output.display().to_string()),
        status: if degraded + failed > 0 {
            "degraded"
        } else {
            "ok"
        }
        .into(),
        error: (!reasons.is_empty()).then(|| reasons.join("; ")),
        tolerance: tol,
        relative: opts.mesh.relative,
        bodies: bodies.len(),
        faces: model.faces.len(),
        faces_degraded: degraded,
        faces_failed: failed,
        vertices: sum(|b| b.positions.len()),
        triangles: sum(|b| b.triangles.len()),
        watertight: bodies.iter().all(|b| b.watertight()),
        open_bodies: bodies.iter().filter(|b| !b.closed).count(),
        boundary_edges: sum(|b| b.edges.boundary_edges),
        nonmanifold_edges: sum(|b| b.edges.nonmanifold_edges),
        degenerate_triangles: sum(|b| b.edges.degenerate_triangles),
        max_chord_error: tess
            .faces
            .iter()
            .map(|f| f.stats.max_chord_error)
            .fold(0.0, f64::max),
        chord_ratio: tess
            .faces
            .iter()
            .map(|f| f.stats.max_chord_error / tess.tolerances[f.face.index()])
            .fold(0.0, f64::max),
        eps_t: q.eps_t,
        eps_g: q.eps_g,
        min_angle_metric_deg: q.min_angle_metric_deg,
        seconds: Seconds {
            read,
            metric: tess.seconds[0],
            edges: tess.seconds[1],
            faces: tess.seconds[2],
            export,
        },
        body_reports: bodies
            .iter()
            .map(|b| BodyReport {
                name: b.name.clone(),
                instance: b.instance.clone(),
                tolerance: b
                    .faces
                    .iter()
                    .map(|f| tess.tolerances[f.face.index()])
                    .fold(0.0, f64::max),
                closed: b.closed,
                flipped_faces: b.flipped.iter().map(|f| f.index()).collect(),
                vertices: b.positions.len(),
                triangles: b.triangles.len(),
                watertight: b.watertight(),
                edges: b.edges,
                quality: combine(b.faces.iter().map(|f| &tess.faces[f.face.index()].quality)),
            })
            .collect(),
        face_reports,
    }
}

/// The absolute path `p` names, whether or not it exists yet (its directory resolved).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (dir.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Why `outputs[i]` may not be written: it is one of the inputs, or an earlier file's output.
fn output_conflict(files: &[PathBuf], outputs: &[PathBuf], i: usize) -> Option<String> {
    let out = resolved(&outputs[i]);
    if let Some(input) = files.iter().find(|f| resolved(f) == out) {
        return Some(format!(
            "{}: the output {} would overwrite the input {}",
            files[i].display(),
            outputs[i].display(),
            input.display()
        ));
    }
    let earlier = (0..i).find(|&j| resolved(&outputs[j]) == out)?;
    Some(format!(
        "{}: the output {} is already the output of {} (rename one of them)",
        files[i].display(),
        outputs[i].display(),
        files[earlier].display()
    ))
}

/// Meshes every file; the reports come back in input order. Files are taken one at a time
/// (each file's faces run in parallel), so memory holds one model at a time per worker.
pub fn mesh_files(
    files: &[PathBuf],
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Vec<MeshReport> {
    let batch = files.len() > 1;
    let outputs: Vec<PathBuf> = files.iter().map(|f| output_path(f, opts, batch)).collect();
    files
        .iter()
        .zip(&outputs)
        .enumerate()
        .map(|(i, (f, out))| {
            if let Some(why) = output_conflict(files, &outputs, i) {
                let r = MeshReport::failed(f, opts.mesh.metric.tolerance, why);
                progress.file_done(&r);
                return r;
            }
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                mesh_file(f, out, opts, progress)
            }))
            .unwrap_or_else(|p| {
                MeshReport::failed(
                    f,
                    opts.mesh.metric.tolerance,
                    format!(
                        "{}: internal error (a bug, please report it): {}",
                        f.display(),
                        crate::info::panic_message(&p)
                    ),
                )
            });
            progress.file_done(&r);
            r
        })
        .collect()
}

/// True when `path` is one of `files` (the report must not overwrite an input either).
pub fn is_input(path: &Path, files: &[impl AsRef<Path>]) -> bool {
    let p = resolved(path);
    files.iter().any(|f| resolved(f.as_ref()) == p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two inputs with one stem write the same file: the second is refused, not overwritten;
    /// an output that is an input is refused (checked on names, before any file exists).
    #[test]
    fn conflicting_outputs_are_refused() {
        let files = vec![PathBuf::from("a/part.step"), PathBuf::from("b/part.stp")];
        let outputs = vec![PathBuf::from("out/part.glb"), PathBuf::from("out/part.glb")];
        assert_eq!(output_conflict(&files, &outputs, 0), None);
        let why = output_conflict(&files, &outputs, 1).unwrap();
        assert!(why.contains("already the output of a/part.step"), "{why}");
        let outputs = vec![PathBuf::from("b/part.stp"), PathBuf::from("out/x.glb")];
        let why = output_conflict(&files, &outputs, 0).unwrap();
        assert!(
            why.contains("would overwrite the input b/part.stp"),
            "{why}"
        );
    }

    /// The report path is compared with the inputs as files, not as spellings.
    #[test]
    fn report_path_is_compared_as_a_file() {
        let dir = std::env::temp_dir().join(format!("bubblemesh-is-input-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let input = dir.join("x.step");
        std::fs::write(&input, b"").unwrap();
        let files = vec![input.clone()];
        assert!(is_input(&dir.join("sub/../x.step"), &files));
        assert!(!is_input(&dir.join("y.json"), &files));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
