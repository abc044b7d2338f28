//! `bubblemesh mesh`: a parallel batch of files, each read, meshed and written on its own,
//! with an ordered outcome per file (oxipng's habit); one bad file never stops the others.

use crate::export::write_atomic;
use crate::io::read_model;
use crate::mesh::assemble::{BodyMesh, assemble};
use crate::mesh::budget::{Budget, Stop};
use crate::mesh::quality::{Quality, combine};
use crate::mesh::tessellate::{
    FaceStatus, MeshOptions, StageSeconds, Tessellation, tessellate_within,
};
use crate::metric::UserField;
use crate::model::Model;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Binary glTF 2.0, one file.
    Glb,
    /// glTF 2.0 JSON with its buffer embedded as a data URI.
    Gltf,
    /// Wavefront OBJ, millimetres, CAD axes.
    Obj,
}

impl Format {
    /// The file name extension.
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
    pub fn choose(flag: Option<Format>, output: Option<&Path>) -> Format {
        flag.or_else(|| {
            output
                .and_then(|o| o.extension())
                .and_then(|e| Format::from_name(&e.to_string_lossy()))
        })
        .unwrap_or(Format::Glb)
    }
}

/// What a batch is asked to do.
#[derive(Debug)]
pub struct BatchOptions {
    /// The mesher's options.
    pub mesh: MeshOptions,
    /// A user metric field for every face without its own (`--metric FILE`).
    pub user: Option<UserField>,
    /// The output format.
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
    /// Reading the file into a model.
    pub read: f64,
    /// The meshing stages.
    #[serde(flatten)]
    pub stages: StageSeconds,
    /// Numbering the nodes per body, orientation, the watertightness check.
    pub assembly: f64,
    /// Writing the output (and the SVG pictures).
    pub export: f64,
}

impl Seconds {
    /// All stages together.
    pub fn total(&self) -> f64 {
        let s = &self.stages;
        self.read + s.metric + s.edges + s.conforming + s.faces + self.assembly + self.export
    }
}

/// What became of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FileStatus {
    /// Every face ok.
    Ok,
    /// Written, but some face degraded or failed (the report's `error` says which and why).
    Degraded,
    /// Nothing written.
    Failed,
}

/// Per-face lines of the report.
#[derive(Debug, Clone, Serialize)]
pub struct FaceReport {
    /// The face's index in the model.
    pub face: usize,
    /// Its STEP entity id.
    pub step_id: Option<u64>,
    /// Its surface kind.
    pub surface: String,
    /// The chord tolerance this face was meshed to, mm.
    pub tolerance: f64,
    /// Its outcome, and the reason where not ok.
    #[serde(flatten)]
    pub status: FaceStatus,
    /// Mesh nodes on it.
    pub nodes: usize,
    /// Triangles on it.
    pub triangles: usize,
    /// Packing and refinement figures.
    #[serde(flatten)]
    pub stats: crate::mesh::tessellate::FaceStats,
    /// Quality in the metric.
    #[serde(flatten)]
    pub quality: Quality,
}

/// Per-body lines of the report.
#[derive(Debug, Clone, Serialize)]
pub struct BodyReport {
    /// The STEP product.
    pub name: String,
    /// The assembly usage it is placed by, if any.
    pub instance: Option<String>,
    /// The chord tolerance of its faces (the largest, should they differ), mm.
    pub tolerance: f64,
    /// Made of closed shells only.
    pub closed: bool,
    /// Faces turned over to agree with their neighbours (the file's senses disagreed).
    pub flipped_faces: Vec<usize>,
    /// Vertices of its mesh.
    pub vertices: usize,
    /// Triangles of its mesh.
    pub triangles: usize,
    /// Closed, oriented and 2-manifold (bodies of closed shells), or manifold (open ones),
    /// and every face of it has triangles.
    pub watertight: bool,
    /// Its edge counts.
    #[serde(flatten)]
    pub edges: crate::mesh::assemble::EdgeCheck,
    /// Quality over its faces.
    #[serde(flatten)]
    pub quality: Quality,
}

/// The outcome of one input file.
#[derive(Debug, Clone, Serialize)]
pub struct MeshReport {
    /// The input as given.
    pub input: String,
    /// The file written (None when it failed).
    pub output: Option<String>,
    /// ok, degraded (some face degraded or failed) or failed (nothing written).
    pub status: FileStatus,
    /// Why it failed, or the degraded and failed faces with their reasons.
    pub error: Option<String>,
    /// The chord tolerance, mm (with `--relative`, the largest of the bodies').
    pub tolerance: f64,
    /// The `--relative` fraction, if given: each body's tolerance is this fraction of its
    /// bounding-box diagonal.
    pub relative: Option<f64>,
    /// Placed bodies.
    pub bodies: usize,
    /// Faces of the model.
    pub faces: usize,
    /// Faces degraded (meshed, with a reason).
    pub faces_degraded: usize,
    /// Faces failed (no triangles).
    pub faces_failed: usize,
    /// Vertices over all bodies.
    pub vertices: usize,
    /// Triangles over all bodies.
    pub triangles: usize,
    /// Every body of closed shells is closed, oriented and 2-manifold with no degenerate
    /// triangle; bodies of open shells are manifold; and every face has triangles.
    pub watertight: bool,
    /// Bodies with an open shell (free edges expected there).
    pub open_bodies: usize,
    /// Faces with no triangles (failed ones), counted per placed body: holes in the bodies.
    pub empty_faces: usize,
    /// Edges used by one triangle, over all bodies.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles or twice the same way.
    pub nonmanifold_edges: usize,
    /// Triangles with two corners on one vertex.
    pub degenerate_triangles: usize,
    /// The largest sampled distance from the mesh to the surface, mm (the file's own gaps
    /// between edges and faces not counted: they are `max_boundary_gap`).
    pub max_chord_error: f64,
    /// The largest distance from a face's boundary nodes (points of its edges) to its
    /// surface, where the file's edges stand off their faces, mm.
    pub max_boundary_gap: f64,
    /// The largest ratio of a face's sampled chord error to its tolerance: at most 1 when
    /// every face is within its tolerance.
    pub chord_ratio: f64,
    /// Topological irregularity (eq. 20).
    pub eps_t: f64,
    /// Geometric irregularity (eq. 21).
    pub eps_g: f64,
    /// The smallest triangle angle in the metric, degrees.
    pub min_angle_metric_deg: f64,
    /// Wall time per stage.
    pub seconds: Seconds,
    /// Per placed body.
    pub body_reports: Vec<BodyReport>,
    /// Per face.
    pub face_reports: Vec<FaceReport>,
}

impl MeshReport {
    fn failed(input: &Path, tolerance: f64, error: String) -> Self {
        MeshReport {
            input: input.display().to_string(),
            output: None,
            status: FileStatus::Failed,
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
            empty_faces: 0,
            boundary_edges: 0,
            nonmanifold_edges: 0,
            degenerate_triangles: 0,
            max_chord_error: 0.0,
            max_boundary_gap: 0.0,
            chord_ratio: 0.0,
            eps_t: 0.0,
            eps_g: 0.0,
            min_angle_metric_deg: 0.0,
            seconds: Seconds::default(),
            body_reports: vec![],
            face_reports: vec![],
        }
    }

    /// The one-line summary printed per file; a degraded file says so first, with its counts.
    pub fn to_text(&self) -> String {
        if let (FileStatus::Failed, Some(e)) = (self.status, &self.error) {
            return format!("{}: FAILED: {e}\n", self.input);
        }
        let degraded = if self.status == FileStatus::Degraded {
            format!(
                "DEGRADED ({} failed and {} degraded of {} faces): ",
                self.faces_failed, self.faces_degraded, self.faces
            )
        } else {
            String::new()
        };
        let watertight = if self.watertight {
            "watertight".to_string()
        } else {
            format!(
                "NOT watertight ({} boundary, {} non-manifold edges, {} faces without triangles)",
                self.boundary_edges, self.nonmanifold_edges, self.empty_faces
            )
        };
        let chord = match self.relative {
            None => format!(
                "max chord {:.3e} mm (tolerance {})",
                self.max_chord_error, self.tolerance
            ),
            Some(f) => format!(
                "max chord {:.3} of tolerance ({f} of each body's size, at most {:.3e} mm)",
                self.chord_ratio, self.tolerance
            ),
        };
        // The file's own gap, where its edges (or vertices) stand off their faces by more
        // than the tolerance: the mesh follows the edges there.
        let chord = if self.max_boundary_gap > self.tolerance {
            format!(
                "{chord}, edges or vertices up to {:.3e} mm off their faces (the file's)",
                self.max_boundary_gap
            )
        } else {
            chord
        };
        format!(
            "{} -> {}: {degraded}{} bodies, {} faces ({} degraded, {} failed), {} vertices, {} triangles, {watertight}, {chord}, eps_t {:.3}, eps_g {:.4}, {:.2} s\n",
            self.input,
            self.output.as_deref().unwrap_or("-"),
            self.bodies,
            self.faces,
            self.faces_degraded,
            self.faces_failed,
            self.vertices,
            self.triangles,
            self.eps_t,
            self.eps_g,
            self.seconds.total()
        )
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

/// Meshes one file and writes its output: read, the meshing stages, assembly, export, and
/// the report.
pub fn mesh_file(
    input: &Path,
    output: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> MeshReport {
    let fail = |tol: f64, why: String| MeshReport::failed(input, tol, why);
    let tol = opts.mesh.metric.tolerance;
    if is_input(output, &[input]) {
        let why = format!("{}: the output would overwrite the input", input.display());
        return fail(tol, why);
    }
    let mut seconds = Seconds::default();
    let t0 = std::time::Instant::now();
    let model = match read_model(input) {
        Ok(m) => m,
        Err(e) => return fail(tol, e.to_string()),
    };
    seconds.read = t0.elapsed().as_secs_f64();
    progress.faces_started(input, model.faces.len());
    let budget = Budget::new(opts.timeout, opts.max_triangles);
    let face_done = || progress.face_done();
    let mut tess =
        match tessellate_within(&model, &opts.mesh, opts.user.as_ref(), &budget, &face_done) {
            Ok(t) => t,
            Err(why) => return fail(tol, format!("{}: {}", input.display(), stop_message(&why))),
        };
    seconds.stages = tess.seconds;
    let tol = tess.tolerances.iter().copied().fold(0.0, f64::max);
    let tol = if tol > 0.0 {
        tol
    } else {
        opts.mesh.metric.tolerance
    };
    if !tess.faces.is_empty() && tess.faces.iter().all(|f| f.triangles.is_empty()) {
        // A file none of whose faces meshed (a misspelt surface entity, say) is not a
        // degraded mesh but no mesh: it fails, and nothing is written.
        let first = tess.faces.iter().find_map(|f| match &f.status {
            FaceStatus::Failed(r) | FaceStatus::Degraded(r) => Some(r.as_str()),
            FaceStatus::Ok => None,
        });
        let why = format!(
            "{}: no face could be meshed ({} faces; the first: {}); nothing written",
            input.display(),
            tess.faces.len(),
            first.unwrap_or("no triangles")
        );
        return fail(tol, why);
    }
    let t1 = std::time::Instant::now();
    let bodies = assemble(&model, &tess);
    degrade_faces_at_open_edges(&mut tess, &bodies);
    seconds.assembly = t1.elapsed().as_secs_f64();
    let t2 = std::time::Instant::now();
    if let Err(e) = export(&model, &tess, &bodies, input, output, opts) {
        return fail(tol, e);
    }
    seconds.export = t2.elapsed().as_secs_f64();
    MeshReport::of(input, output, opts, &model, &tess, &bodies, tol, seconds)
}

/// A body that should be closed and is not, though its faces are `ok`: the conformity between
/// neighbouring faces failed somewhere. Each `ok` face at one of its boundary or non-manifold
/// edges is degraded, with the counts, so the file says so instead of passing as ok.
fn degrade_faces_at_open_edges(tess: &mut Tessellation, bodies: &[BodyMesh]) {
    for b in bodies.iter().filter(|b| b.closed && !b.edges.watertight()) {
        for (face, boundary, nonmanifold) in crate::mesh::assemble::faces_at_open_edges(b) {
            let f = &mut tess.faces[face.index()];
            if f.status == FaceStatus::Ok {
                f.status = FaceStatus::Degraded(format!(
                    "conformity: {boundary} boundary and {nonmanifold} non-manifold mesh edges \
                     in the closed body '{}' (its neighbours' meshes do not meet it there)",
                    b.name
                ));
            }
        }
    }
}

/// Why a file stopped, with the option that set the limit and what to do about it.
fn stop_message(stop: &Stop) -> String {
    match stop {
        Stop::Timeout { .. } => format!("{stop} (--timeout); nothing written"),
        Stop::TooManyTriangles { .. } => {
            format!("{stop} (--max-triangles); nothing written (raise the tolerance or the limit)")
        }
    }
}

/// Writes the SVG pictures (if asked) and the output file, atomically.
fn export(
    model: &Model,
    tess: &Tessellation,
    bodies: &[BodyMesh],
    input: &Path,
    output: &Path,
    opts: &BatchOptions,
) -> Result<(), String> {
    if let Some(dir) = &opts.svg {
        crate::export::svg::write_faces(model, tess, input, dir)?;
    }
    write_atomic(output, |w| match opts.format {
        Format::Obj => crate::export::obj::write_obj(model, bodies, opts.normals, w),
        Format::Glb | Format::Gltf => {
            let gltf = crate::export::gltf::GltfOptions {
                binary: opts.format == Format::Glb,
                normals: opts.normals,
            };
            crate::export::gltf::write_gltf(model, bodies, gltf, w)
        }
    })
}

impl MeshReport {
    /// The report of a file that was meshed and written.
    #[allow(clippy::too_many_arguments)]
    fn of(
        input: &Path,
        output: &Path,
        opts: &BatchOptions,
        model: &Model,
        tess: &Tessellation,
        bodies: &[BodyMesh],
        tolerance: f64,
        seconds: Seconds,
    ) -> MeshReport {
        let count =
            |want: fn(&FaceStatus) -> bool| tess.faces.iter().filter(|f| want(&f.status)).count();
        let degraded = count(|s| matches!(s, FaceStatus::Degraded(_)));
        let failed = count(|s| matches!(s, FaceStatus::Failed(_)));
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
                FileStatus::Degraded
            } else {
                FileStatus::Ok
            },
            error: (!reasons.is_empty()).then(|| reasons.join("; ")),
            tolerance,
            relative: opts.mesh.relative,
            bodies: bodies.len(),
            faces: model.faces.len(),
            faces_degraded: degraded,
            faces_failed: failed,
            vertices: sum(|b| b.positions.len()),
            triangles: sum(|b| b.triangles.len()),
            watertight: bodies.iter().all(|b| b.watertight()),
            open_bodies: bodies.iter().filter(|b| !b.closed).count(),
            empty_faces: sum(|b| b.empty_faces()),
            boundary_edges: sum(|b| b.edges.boundary_edges),
            nonmanifold_edges: sum(|b| b.edges.nonmanifold_edges),
            degenerate_triangles: sum(|b| b.edges.degenerate_triangles),
            max_chord_error: tess
                .faces
                .iter()
                .map(|f| f.stats.max_chord_error)
                .fold(0.0, f64::max),
            max_boundary_gap: tess
                .faces
                .iter()
                .map(|f| f.stats.boundary_gap)
                .fold(0.0, f64::max),
            chord_ratio: tess
                .faces
                .iter()
                .map(|f| f.stats.max_chord_error / tess.tolerances[f.face.index()])
                .fold(0.0, f64::max),
            eps_t: q.eps_t,
            eps_g: q.eps_g,
            min_angle_metric_deg: q.min_angle_metric_deg,
            seconds,
            body_reports: bodies.iter().map(|b| BodyReport::of(b, tess)).collect(),
            face_reports: tess
                .faces
                .iter()
                .map(|f| FaceReport::of(f, model, tess))
                .collect(),
        }
    }
}

impl FaceReport {
    fn of(f: &crate::mesh::tessellate::FaceMesh, model: &Model, tess: &Tessellation) -> Self {
        let face = &model.faces[f.face.index()];
        FaceReport {
            face: f.face.index(),
            step_id: face.step_id,
            surface: model.surface(face).kind().name().to_string(),
            tolerance: tess.tolerances[f.face.index()],
            status: f.status.clone(),
            nodes: f.uv().len(),
            triangles: f.triangles.len(),
            stats: f.stats.clone(),
            quality: f.quality.clone(),
        }
    }
}

impl BodyReport {
    fn of(b: &BodyMesh, tess: &Tessellation) -> Self {
        BodyReport {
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
        }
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
            let r = crate::error::catch_bug(|| mesh_file(f, out, opts, progress)).unwrap_or_else(
                |bug| {
                    let why = format!("{}: {bug}", f.display());
                    MeshReport::failed(f, opts.mesh.metric.tolerance, why)
                },
            );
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
