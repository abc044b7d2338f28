//! `bubblemesh mesh`: a batch of files, each read, meshed and written on its own, with an
//! ordered outcome per file (oxipng's habit); one bad file never stops the others. Files run
//! one at a time (their faces in parallel) or `jobs` at a time, in this process or each in a
//! child process ([`isolate`]); a manifest line per finished file ([`manifest`]) lets a killed
//! run resume, and [`inputs`] splits a list into shards for many machines.

pub mod inputs;
pub mod isolate;
pub mod manifest;
pub mod memory;

use crate::export::write_atomic;
use crate::io::read_model_with;
use crate::mesh::assemble::{BodyMesh, assemble};
use crate::mesh::budget::{Budget, Stop};
use crate::mesh::quality::{Quality, combine};
use crate::mesh::tessellate::{
    FaceStatus, LENIENT, MeshOptions, StageSeconds, Tessellation, tessellate_within,
};
use crate::metric::UserField;
use crate::model::Model;
pub use inputs::{InputFile, Shard};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Binary glTF 2.0, one file.
    Glb,
    /// glTF 2.0 JSON with its buffer embedded as a data URI.
    Gltf,
    /// Wavefront OBJ, millimetres, CAD axes.
    Obj,
    /// STL (binary; ASCII with `--stl-ascii`), millimetres, CAD axes.
    Stl,
    /// PLY (binary) with each triangle's B-rep face and body, millimetres, CAD axes.
    Ply,
    /// 3MF, one object per body with its colours, millimetres, +Z up.
    #[value(name = "3mf")]
    #[serde(rename = "3mf")]
    ThreeMf,
}

impl Format {
    /// The file name extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Glb => "glb",
            Format::Gltf => "gltf",
            Format::Obj => "obj",
            Format::Stl => "stl",
            Format::Ply => "ply",
            Format::ThreeMf => "3mf",
        }
    }

    /// The format a name (an extension) asks for.
    pub fn from_name(name: &str) -> Option<Format> {
        [
            Format::Glb,
            Format::Gltf,
            Format::Obj,
            Format::Stl,
            Format::Ply,
            Format::ThreeMf,
        ]
        .into_iter()
        .find(|f| f.extension().eq_ignore_ascii_case(name))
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
    /// How inputs are read (`--sew`).
    pub read: crate::io::ReadOptions,
    /// A user metric field for every face without its own (`--metric FILE`).
    pub user: Option<UserField>,
    /// The output format and how it is written.
    pub form: OutputForm,
    /// Output file (one input) or directory (several); None: beside each input.
    pub output: Option<PathBuf>,
    /// `output` is a directory (a batch: several files, a directory, a list or a shard).
    pub output_is_dir: bool,
    /// Directory for per-face SVG pictures in (u, v).
    pub svg: Option<PathBuf>,
    /// Wall time allowed per file (`--timeout`); None: no limit.
    pub timeout: Option<std::time::Duration>,
    /// Triangles allowed per file (`--max-triangles`); None: no limit.
    pub max_triangles: Option<usize>,
    /// Files meshed at once (`--jobs`): 1 meshes one file at a time, its faces in parallel.
    pub jobs: usize,
    /// Run each file in a child process (`--isolate`).
    pub isolate: Option<isolate::Isolation>,
    /// Append a line per finished file to this JSONL file (`--manifest`).
    pub manifest: Option<PathBuf>,
    /// Skip the files the manifest says are done (`--resume`).
    pub resume: bool,
    /// The hash of the options that shape the output ([`options_hash`]).
    pub options_hash: String,
    /// Set from outside to stop meshing (the Python module's Ctrl-C); None: never.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// The output's form: the format and how it is written (all of it in the options hash).
#[derive(Debug)]
pub struct OutputForm {
    /// The output format.
    pub format: Format,
    /// Write vertex normals (glTF NORMAL, OBJ vn).
    pub normals: bool,
    /// glTF's up axis and unit (`--up`, `--units`).
    pub axes: crate::export::gltf::Axes,
    /// glTF's primitives: per material with face ids, or per face (`--primitives`).
    pub primitives: crate::export::gltf::Primitives,
    /// glTF: a LINES primitive per body with its model edges (`--edges`).
    pub edges: bool,
    /// glTF: repeated products as nodes or GPU instances (`--instancing`).
    pub instancing: crate::export::gltf::Instancing,
    /// glTF: quantized and meshopt-compressed buffers (`--compress`).
    pub compress: crate::export::gltf::Compress,
    /// STL as ASCII (`--stl-ascii`).
    pub stl_ascii: bool,
    /// STL: one file per body, named after its product (`--split bodies`).
    pub split_bodies: bool,
}

/// The SHA-256 of what shapes the output: bubblemesh's version, the mesher's options, the
/// output's form and the bytes of a user metric file (`user_field`).
pub fn options_hash(
    mesh: &MeshOptions,
    form: &OutputForm,
    user_field: Option<&[u8]>,
    read: &crate::io::ReadOptions,
) -> String {
    let user = user_field.map(manifest::hash_bytes);
    // Only a reading option that is not the default adds a line (the hashes of earlier
    // manifests stay as they were).
    let sew = if read.sew == crate::io::iges::Sew::Off {
        "sew off\n"
    } else {
        ""
    };
    manifest::hash_text(&format!(
        "bubblemesh {}\n{mesh:?}\n{form:?}\nuser field {user:?}\n{sew}",
        env!("CARGO_PKG_VERSION")
    ))
}

/// What kind of failure (or degradation) a file met: the manifest's `error_class`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorClass {
    /// The file could not be read into a model (not STEP, truncated, unsupported entities).
    Read,
    /// No face could be meshed.
    NoFaceMeshed,
    /// `--timeout` passed (stopped by the file's own budget, or killed with `--isolate`).
    Timeout,
    /// `--max-triangles` would be passed.
    TooManyTriangles,
    /// `--max-memory` passed (killed, `--isolate`).
    OutOfMemory,
    /// The isolated process died (a signal, an abort, an exit without a report).
    Crash,
    /// A bug, caught (a panic): the message says where.
    Bug,
    /// The output could not be written, or would overwrite an input or another output.
    Output,
    /// Written, with degraded or failed faces.
    Degraded,
    /// Stopped by its caller (the Python module's Ctrl-C).
    Cancelled,
}

/// Seconds per stage of one file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FileStatus {
    /// Every face ok.
    Ok,
    /// Written, but some face degraded or failed (the report's `error` says which and why).
    Degraded,
    /// Nothing written.
    Failed,
}

impl FileStatus {
    /// The status as the report spells it.
    pub fn name(self) -> &'static str {
        match self {
            FileStatus::Ok => "ok",
            FileStatus::Degraded => "degraded",
            FileStatus::Failed => "failed",
        }
    }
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
    /// The face it is a piece of, split at its seam (the first piece is the face itself).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub piece_of: Option<usize>,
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

/// The outcome of one input file. It reads back (an isolated child's report) with its
/// summary fields only: the per-body and per-face lines stay in [`MeshReport::raw_json`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshReport {
    /// The input as given.
    pub input: String,
    /// The file written (None when it failed; with `--split bodies`, the first).
    pub output: Option<String>,
    /// Every file written (one, or one per body with `--split bodies`).
    #[serde(default)]
    pub outputs: Vec<String>,
    /// ok, degraded (some face degraded or failed) or failed (nothing written).
    pub status: FileStatus,
    /// Why it failed, or the degraded and failed faces with their reasons.
    pub error: Option<String>,
    /// The kind of failure or degradation, where there is one.
    pub error_class: Option<ErrorClass>,
    /// The chord tolerance, mm (with `--relative`, the largest of the bodies').
    #[serde(deserialize_with = "nan_if_null")]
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
    #[serde(deserialize_with = "nan_if_null")]
    pub max_chord_error: f64,
    /// The largest distance from a face's boundary nodes (points of its edges) to its
    /// surface, where the file's edges stand off their faces, mm.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_boundary_gap: f64,
    /// The largest ratio of a face's sampled chord error to its tolerance: at most 1 when
    /// every face is within its tolerance.
    #[serde(deserialize_with = "nan_if_null")]
    pub chord_ratio: f64,
    /// Topological irregularity (eq. 20).
    #[serde(deserialize_with = "nan_if_null")]
    pub eps_t: f64,
    /// Geometric irregularity (eq. 21).
    #[serde(deserialize_with = "nan_if_null")]
    pub eps_g: f64,
    /// The smallest triangle angle in the metric, degrees.
    #[serde(deserialize_with = "nan_if_null")]
    pub min_angle_metric_deg: f64,
    /// Wall time per stage.
    pub seconds: Seconds,
    /// The peak resident memory while it was meshed, bytes, where measured.
    pub peak_memory_bytes: Option<u64>,
    /// `file` (this file's own peak: an isolated child, or one file at a time in this
    /// process) or `process` (the batch's peak so far: files ran side by side).
    pub peak_memory_scope: Option<String>,
    /// Meshed in a child process (`--isolate`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub isolated: bool,
    /// Not meshed: the manifest says it was done with these options (`--resume`); the
    /// figures are the manifest's.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub resumed: bool,
    /// Per placed body.
    #[serde(skip_deserializing)]
    pub body_reports: Vec<BodyReport>,
    /// Per face.
    #[serde(skip_deserializing)]
    pub face_reports: Vec<FaceReport>,
    /// This report's JSON as an isolated child wrote it (with its body and face lines),
    /// written back as it is into `--report`.
    #[serde(skip)]
    pub raw_json: Option<String>,
}

/// JSON's null (serde_json writes NaN and infinities so) read back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The reports as `--report` writes them: a pretty-printed JSON array, each isolated child's
/// report as the child wrote it.
pub fn reports_json(reports: &[MeshReport]) -> String {
    if reports.is_empty() {
        return "[]".into();
    }
    let items: Vec<String> = reports
        .iter()
        .map(|r| match &r.raw_json {
            Some(raw) => raw.clone(),
            None => one_report_json(
                &serde_json::to_string_pretty(std::slice::from_ref(r)).expect("reports serialise"),
            )
            .expect("a one-element array"),
        })
        .collect();
    format!("[\n{}\n]", items.join(",\n"))
}

/// The one object of a pretty-printed one-element array, with its indentation in the array.
fn one_report_json(array: &str) -> Option<String> {
    let inner = array.trim_end().strip_prefix("[\n")?.strip_suffix("\n]")?;
    Some(inner.to_string())
}

impl MeshReport {
    fn failed(input: &Path, tolerance: f64, class: ErrorClass, error: String) -> Self {
        MeshReport {
            input: input.display().to_string(),
            output: None,
            outputs: vec![],
            status: FileStatus::Failed,
            error: Some(error),
            error_class: Some(class),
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
            peak_memory_bytes: None,
            peak_memory_scope: None,
            isolated: false,
            resumed: false,
            body_reports: vec![],
            face_reports: vec![],
            raw_json: None,
        }
    }

    /// The report of a file the manifest says is done (`--resume`): its recorded figures.
    fn resumed(entry: &manifest::ManifestEntry, tolerance: f64) -> Self {
        let input = Path::new(&entry.input);
        let mut r = MeshReport::failed(input, tolerance, ErrorClass::Read, String::new());
        r.output = entry.outputs.first().map(|o| o.path.clone());
        r.outputs = entry.outputs.iter().map(|o| o.path.clone()).collect();
        r.status = entry.status;
        r.error_class = entry.error_class;
        r.error = entry.error.clone();
        r.triangles = entry.triangles;
        r.watertight = entry.watertight;
        r.chord_ratio = entry.chord_ratio;
        r.isolated = entry.isolated;
        r.resumed = true;
        r
    }

    /// The one-line summary printed per file; a degraded file says so first, with its counts.
    pub fn to_text(&self) -> String {
        if self.resumed {
            return format!(
                "{} -> {}: skipped, done before with these options (manifest: {}, {} triangles)\n",
                self.input,
                self.output.as_deref().unwrap_or("-"),
                self.status.name(),
                self.triangles
            );
        }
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
        let more = match self.outputs.len() {
            0 | 1 => String::new(),
            n => format!(" (and {} more)", n - 1),
        };
        format!(
            "{} -> {}{more}: {degraded}{} bodies, {} faces ({} degraded, {} failed), {} vertices, {} triangles, {watertight}, {chord}, eps_t {:.3}, eps_g {:.4}, {:.2} s\n",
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

/// The output path of one input: `-o FILE` for a lone input; under `-o DIR`, a file found
/// below a walked directory keeps its path below it, a file named directly its name; without
/// `-o`, beside the input.
pub fn output_path(input: &InputFile, opts: &BatchOptions, batch: bool) -> PathBuf {
    let ext = opts.form.format.extension();
    match (&opts.output, &input.below) {
        (Some(o), _) if !batch => o.clone(),
        (Some(dir), Some(below)) => dir.join(below).with_extension(ext),
        (Some(dir), None) => {
            dir.join(Path::new(input.path.file_name().unwrap_or_default()).with_extension(ext))
        }
        (None, _) => input.path.with_extension(ext),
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

/// One file read and meshed in memory: what [`mesh_file`] writes, and what the Python
/// module hands over as arrays.
pub struct Meshed {
    /// The model read (faces split where a lenient face was split at its seam).
    pub model: Model,
    /// Its tessellation.
    pub tess: Tessellation,
    /// One watertight vertex array per placed body.
    pub bodies: Vec<BodyMesh>,
    /// The largest tolerance its faces were meshed to, mm.
    pub tolerance: f64,
    /// Seconds per stage (export not yet counted).
    pub seconds: Seconds,
}

impl Meshed {
    /// The file's report, as [`mesh_file`] gives it (`output`: what was written, if anything).
    pub fn report(&self, input: &Path, output: Option<&Path>, opts: &BatchOptions) -> MeshReport {
        MeshReport::of(
            input,
            output,
            opts,
            &self.model,
            &self.tess,
            &self.bodies,
            self.tolerance,
            self.seconds.clone(),
        )
    }
}

/// Reads and meshes one file, writing nothing: read, the meshing stages and assembly. `Err`
/// is the failed file's report (read error, a limit, no face meshed).
pub fn mesh_model(
    input: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Result<Meshed, Box<MeshReport>> {
    let fail = |tol: f64, class, why: String| Box::new(MeshReport::failed(input, tol, class, why));
    let tol = opts.mesh.metric.tolerance;
    #[cfg(debug_assertions)]
    debug_hook(input);
    let mut seconds = Seconds::default();
    let t0 = std::time::Instant::now();
    let mut model = match read_model_with(input, &opts.read) {
        Ok(m) => m,
        Err(e) => return Err(fail(tol, ErrorClass::Read, e.to_string())),
    };
    if opts.mesh.split_closed {
        // A face that cannot be split is meshed whole, as without the option.
        crate::model::split::split_closed_faces(&mut model);
    }
    seconds.read = t0.elapsed().as_secs_f64();
    progress.faces_started(input, model.faces.len());
    let budget = Budget::new(opts.timeout, opts.max_triangles).cancelled_by(opts.cancel.clone());
    let face_done = || progress.face_done();
    let mut tess =
        match tessellate_within(&model, &opts.mesh, opts.user.as_ref(), &budget, &face_done) {
            Ok(t) => t,
            Err(why) => {
                let class = match why {
                    Stop::Timeout { .. } => ErrorClass::Timeout,
                    Stop::TooManyTriangles { .. } => ErrorClass::TooManyTriangles,
                    Stop::Cancelled => ErrorClass::Cancelled,
                };
                let why = format!("{}: {}", input.display(), stop_message(&why));
                return Err(fail(tol, class, why));
            }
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
        // Every face's reason, not only the first's.
        let mut r = fail(tol, ErrorClass::NoFaceMeshed, why);
        r.faces = model.faces.len();
        (r.faces_degraded, r.faces_failed) = degraded_and_failed(&tess);
        r.face_reports = (tess.faces.iter())
            .map(|f| FaceReport::of(f, &model, &tess))
            .collect();
        return Err(r);
    }
    let t1 = std::time::Instant::now();
    let mut bodies = assemble(&model, &tess);
    degrade_faces_at_open_edges(&model, &mut tess, &bodies);
    seconds.assembly = t1.elapsed().as_secs_f64();
    if let Some((m, t, b)) = split_lenient_faces(&model, &tess, &bodies, opts, &budget, &face_done)
    {
        (model, tess, bodies) = (m, t, b);
    }
    Ok(Meshed {
        model,
        tess,
        bodies,
        tolerance: tol,
        seconds,
    })
}

/// Meshes one file and writes its output: [`mesh_model`], export, and the report.
pub fn mesh_file(
    input: &Path,
    output: &Path,
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> MeshReport {
    let tol = opts.mesh.metric.tolerance;
    if is_input(output, &[input]) {
        let why = format!("{}: the output would overwrite the input", input.display());
        return MeshReport::failed(input, tol, ErrorClass::Output, why);
    }
    let mut m = match mesh_model(input, opts, progress) {
        Ok(m) => m,
        Err(report) => return *report,
    };
    let t2 = std::time::Instant::now();
    let written = match export(&m.model, &m.tess, &m.bodies, input, output, opts) {
        Ok(w) => w,
        Err(e) => return MeshReport::failed(input, m.tolerance, ErrorClass::Output, e),
    };
    m.seconds.export = t2.elapsed().as_secs_f64();
    let mut r = m.report(input, Some(output), opts);
    r.output = written.first().map(|p| p.display().to_string());
    r.outputs = written.iter().map(|p| p.display().to_string()).collect();
    r
}

/// A face on a periodic surface whose boundary could not bound a triangulation (segments
/// crossing where its loops meet the seam) was meshed leniently: split at its seam
/// (`model::split`), its pieces' loops are consistent. The model with those faces split is
/// meshed again, and kept if it comes out better: fewer faces not `ok`, no more open closed
/// bodies. None: nothing to split, or the split did not help (or ran out of budget).
fn split_lenient_faces(
    model: &Model,
    tess: &Tessellation,
    bodies: &[BodyMesh],
    opts: &BatchOptions,
    budget: &Budget,
    face_done: &(dyn Fn() + Sync),
) -> Option<(Model, Tessellation, Vec<BodyMesh>)> {
    let lenient: Vec<crate::model::FaceId> = tess
        .faces
        .iter()
        .filter(|f| matches!(&f.status, FaceStatus::Degraded(r) if r.starts_with(LENIENT)))
        .map(|f| f.face)
        .filter(|&f| crate::model::split::on_periodic_surface(model, f))
        .collect();
    if lenient.is_empty() {
        return None;
    }
    let mut split_model = model.clone();
    let mut split_any = false;
    for (face, r) in crate::model::split::split_faces(&mut split_model, &lenient) {
        let Ok(split) = r else { continue };
        split_any = true;
        let why = match &tess.faces[face.index()].status {
            FaceStatus::Degraded(r) => r.clone(),
            _ => String::new(),
        };
        split_model.warnings.push(crate::model::Diagnostic {
            entity: model.faces[face.index()].step_id,
            entity_type: Some("face".into()),
            message: format!("{why}: split at {} and meshed again", split.describe()),
        });
    }
    if !split_any {
        return None;
    }
    let mut again = tessellate_within(
        &split_model,
        &opts.mesh,
        opts.user.as_ref(),
        budget,
        face_done,
    )
    .ok()?;
    let again_bodies = assemble(&split_model, &again);
    degrade_faces_at_open_edges(&split_model, &mut again, &again_bodies);
    let score = |t: &Tessellation, b: &[BodyMesh]| {
        (
            t.faces
                .iter()
                .filter(|f| f.status != FaceStatus::Ok)
                .count(),
            b.iter()
                .filter(|b| b.closed && !b.edges.watertight())
                .count(),
        )
    };
    let (before, after) = (score(tess, bodies), score(&again, &again_bodies));
    (after.0 < before.0 && after.1 <= before.1).then_some((split_model, again, again_bodies))
}

/// A body that should be closed and is not, though its faces are `ok`: the conformity between
/// neighbouring faces failed somewhere. Each `ok` face at one of its boundary or non-manifold
/// edges is degraded, with the counts, so the file says so instead of passing as ok. Not at
/// the hole a failed face leaves ([`failed_faces_edges`]): that face is reported failed, and
/// its neighbours, meshed to the tolerance on their own edges, are what they are.
fn degrade_faces_at_open_edges(model: &Model, tess: &mut Tessellation, bodies: &[BodyMesh]) {
    for b in bodies.iter().filter(|b| b.closed && !b.edges.watertight()) {
        let hole = failed_faces_edges(model, tess, b);
        let explained = |pair: (u32, u32)| hole.contains(&pair);
        for (face, boundary, nonmanifold) in
            crate::mesh::assemble::faces_at_open_edges(b, &explained)
        {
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

/// The mesh edges (body vertex pairs, low first) along the model edges of a body's failed
/// faces: those their loops use, and, where a failed face has no loops (they could not be
/// built), every edge only one face of the body uses, whose other use was that face's.
fn failed_faces_edges(
    model: &Model,
    tess: &Tessellation,
    b: &BodyMesh,
) -> std::collections::HashSet<(u32, u32)> {
    use crate::model::CoedgeKind;
    let failed: Vec<crate::model::FaceId> = b
        .faces
        .iter()
        .map(|f| f.face)
        .filter(|f| matches!(tess.faces[f.index()].status, FaceStatus::Failed(_)))
        .collect();
    let mut out = std::collections::HashSet::new();
    if failed.is_empty() {
        return out;
    }
    let edges_of = |f: crate::model::FaceId| {
        model.faces[f.index()]
            .loops
            .iter()
            .flat_map(|l| &l.coedges)
            .filter_map(|c| match c.kind {
                CoedgeKind::Edge { edge, .. } => Some(edge),
                CoedgeKind::Pole { .. } => None,
            })
    };
    let mut hole: std::collections::HashSet<crate::model::EdgeId> =
        failed.iter().flat_map(|&f| edges_of(f)).collect();
    if failed
        .iter()
        .any(|f| model.faces[f.index()].loops.is_empty())
    {
        let mut uses: std::collections::HashMap<crate::model::EdgeId, usize> = Default::default();
        for f in &b.faces {
            for e in edges_of(f.face) {
                *uses.entry(e).or_default() += 1;
            }
        }
        hole.extend(uses.into_iter().filter(|(_, n)| *n == 1).map(|(e, _)| e));
    }
    for be in b.brep_edges.iter().filter(|e| hole.contains(&e.edge)) {
        for run in &be.runs {
            for w in run.windows(2) {
                out.insert((w[0].min(w[1]), w[0].max(w[1])));
            }
        }
    }
    out
}

/// Why a file stopped, with the option that set the limit and what to do about it.
fn stop_message(stop: &Stop) -> String {
    match stop {
        Stop::Timeout { .. } => format!("{stop} (--timeout); nothing written"),
        Stop::TooManyTriangles { .. } => {
            format!("{stop} (--max-triangles); nothing written (raise the tolerance or the limit)")
        }
        Stop::Cancelled => format!("{stop}; nothing written"),
    }
}

/// Writes the SVG pictures (if asked) and the output file, atomically; with `--split
/// bodies`, a file per body, all or none. Returns the files written.
fn export(
    model: &Model,
    tess: &Tessellation,
    bodies: &[BodyMesh],
    input: &Path,
    output: &Path,
    opts: &BatchOptions,
) -> Result<Vec<PathBuf>, String> {
    if let Some(dir) = &opts.svg {
        crate::export::svg::write_faces(model, tess, input, dir)?;
    }
    // Under `-o DIR`, a file below a walked directory goes to the same place below DIR.
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let name = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let form = &opts.form;
    let stl = |bodies: &[&BodyMesh], w: &mut dyn std::io::Write| {
        if form.stl_ascii {
            crate::export::stl::write_ascii(&name, bodies, w)
        } else {
            crate::export::stl::write_binary(&name, bodies, w)
        }
    };
    if form.split_bodies {
        let mut written: Vec<PathBuf> = Vec::new();
        for (path, body) in split_paths(output, bodies).into_iter().zip(bodies) {
            crate::export::remove_stale_temporaries(&path);
            if let Err(e) = write_atomic(&path, |w| stl(&[body], w)) {
                for p in &written {
                    let _ = std::fs::remove_file(p);
                }
                return Err(e);
            }
            written.push(path);
        }
        return Ok(written);
    }
    crate::export::remove_stale_temporaries(output);
    write_atomic(output, |w| match form.format {
        Format::Obj => crate::export::obj::write_obj(model, bodies, form.normals, w),
        Format::Glb | Format::Gltf => {
            let gltf = crate::export::gltf::GltfOptions {
                binary: form.format == Format::Glb,
                normals: form.normals,
                axes: form.axes,
                primitives: form.primitives,
                edges: form.edges,
                instancing: form.instancing,
                compress: form.compress,
            };
            crate::export::gltf::write_gltf(model, bodies, gltf, w)
        }
        Format::Stl => stl(&bodies.iter().collect::<Vec<_>>(), w),
        Format::Ply => crate::export::ply::write_ply(bodies, w),
        Format::ThreeMf => crate::export::threemf::write_3mf(model, bodies, w),
    })?;
    Ok(vec![output.to_path_buf()])
}

/// `--split bodies`: OUT.EXT becomes OUT.PRODUCT.EXT per body (characters a file name should
/// not hold replaced by `_`), a repeated product numbered from its second body on.
pub fn split_paths(output: &Path, bodies: &[BodyMesh]) -> Vec<PathBuf> {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    bodies
        .iter()
        .map(|b| {
            let clean: String = b
                .name
                .chars()
                .map(|c| {
                    if c.is_alphanumeric() || "-_+".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let clean = if clean.is_empty() {
                "body".into()
            } else {
                clean
            };
            let n = seen.entry(clean.clone()).or_insert(0);
            *n += 1;
            let product = if *n == 1 {
                clean
            } else {
                format!("{clean}_{n}")
            };
            output.with_file_name(format!("{stem}.{product}.{ext}"))
        })
        .collect()
}

/// How many of the faces came out degraded and how many failed.
fn degraded_and_failed(tess: &Tessellation) -> (usize, usize) {
    let count =
        |want: fn(&FaceStatus) -> bool| tess.faces.iter().filter(|f| want(&f.status)).count();
    (
        count(|s| matches!(s, FaceStatus::Degraded(_))),
        count(|s| matches!(s, FaceStatus::Failed(_))),
    )
}

impl MeshReport {
    /// The report of a file that was meshed and written.
    #[allow(clippy::too_many_arguments)]
    fn of(
        input: &Path,
        output: Option<&Path>,
        opts: &BatchOptions,
        model: &Model,
        tess: &Tessellation,
        bodies: &[BodyMesh],
        tolerance: f64,
        seconds: Seconds,
    ) -> MeshReport {
        let (degraded, failed) = degraded_and_failed(tess);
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
            output: output.map(|o| o.display().to_string()),
            outputs: output.iter().map(|o| o.display().to_string()).collect(),
            status: if degraded + failed > 0 {
                FileStatus::Degraded
            } else {
                FileStatus::Ok
            },
            error: (!reasons.is_empty()).then(|| reasons.join("; ")),
            error_class: (!reasons.is_empty()).then_some(ErrorClass::Degraded),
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
            peak_memory_bytes: None,
            peak_memory_scope: None,
            isolated: false,
            resumed: false,
            raw_json: None,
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
            piece_of: face.piece_of.map(|p| p.index()),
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

/// Meshes every file; the reports come back in input order, and `progress` hears of each
/// file in input order too. With `jobs` 1 files run one at a time (each file's faces in
/// parallel), so memory holds one model at a time; with more, that many files at once, each
/// on a worker of its own (in this process, or each in a child process with `isolate`). With
/// a manifest, a line is appended as each file finishes (in the order they finish); with
/// `resume`, the files it records as done are skipped. The error is the manifest's.
pub fn mesh_files(
    files: &[InputFile],
    opts: &BatchOptions,
    progress: &dyn Progress,
) -> Result<Vec<MeshReport>, String> {
    let batch = opts.output_is_dir;
    let outputs: Vec<PathBuf> = files.iter().map(|f| output_path(f, opts, batch)).collect();
    let paths: Vec<PathBuf> = files.iter().map(|f| f.path.clone()).collect();
    let done = match (&opts.manifest, opts.resume) {
        (Some(m), true) => manifest::load(m)?,
        _ => Default::default(),
    };
    let manifest = opts
        .manifest
        .as_deref()
        .map(manifest::Manifest::open)
        .transpose()?;
    let jobs = opts.jobs.clamp(1, files.len().max(1));
    // Each child gets every thread: with several children the system shares the cores, and
    // the last large file of a batch is not left on one thread (both corpora, 2 jobs: 25.8 s
    // with threads / jobs each, 21.1 s with all).
    let child_threads = rayon::current_num_threads();
    // Each file's peak memory is its own when it runs alone in this process.
    let own_peak = jobs == 1 && opts.isolate.is_none() && memory::peak().is_some();
    let tol = opts.mesh.metric.tolerance;
    let run_one = |i: usize| -> MeshReport {
        let (f, out) = (&paths[i], &outputs[i]);
        if let Some(why) = output_conflict(&paths, &outputs, i) {
            return MeshReport::failed(f, tol, ErrorClass::Output, why);
        }
        let input_hash = match manifest.as_ref().map(|_| manifest::hash_file(f)) {
            Some(Err(e)) => {
                let why = format!("{}: {e}", f.display());
                return MeshReport::failed(f, tol, ErrorClass::Read, why);
            }
            Some(Ok(h)) => Some(h),
            None => None,
        };
        let key = f.display().to_string();
        if let (Some(entry), Some(h)) = (done.get(&key), &input_hash) {
            if entry.is_done(h, &opts.options_hash) {
                return MeshReport::resumed(entry, tol);
            }
        }
        let mut r = match &opts.isolate {
            Some(iso) => isolate::mesh_isolated(iso, f, out, child_threads, opts.timeout, tol),
            None => {
                let measured = own_peak && memory::reset_peak();
                let mut r = crate::error::catch_bug(|| mesh_file(f, out, opts, progress))
                    .unwrap_or_else(|bug| {
                        let why = format!("{}: {bug}", f.display());
                        MeshReport::failed(f, tol, ErrorClass::Bug, why)
                    });
                r.peak_memory_bytes = memory::peak();
                r.peak_memory_scope = r
                    .peak_memory_bytes
                    .map(|_| if measured { "file" } else { "process" }.to_string());
                r
            }
        };
        if let (Some(m), Some(h)) = (&manifest, &input_hash) {
            let entry = manifest::ManifestEntry::of(&r, files[i].key(), h, &opts.options_hash);
            if let Err(e) = m.append(&entry) {
                // The file itself is fine; the record of it is not: say so, and fail it so
                // the exit code tells (a resume would mesh it again).
                r.status = FileStatus::Failed;
                r.error_class = Some(ErrorClass::Output);
                r.error = Some(format!("{}: the manifest line: {e}", f.display()));
            }
        }
        r
    };
    let ordered = InOrder::new(files.len(), progress);
    if jobs == 1 {
        (0..files.len()).for_each(|i| ordered.done(i, run_one(i)));
    } else {
        let next = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..jobs {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= files.len() {
                            break;
                        }
                        ordered.done(i, run_one(i));
                    }
                });
            }
        });
    }
    Ok(ordered.into_reports())
}

/// Finished reports, handed to the progress in input order however they finish.
struct InOrder<'a> {
    state: std::sync::Mutex<(usize, Vec<Option<MeshReport>>)>,
    progress: &'a dyn Progress,
}

impl<'a> InOrder<'a> {
    fn new(n: usize, progress: &'a dyn Progress) -> Self {
        InOrder {
            state: std::sync::Mutex::new((0, vec![None; n])),
            progress,
        }
    }

    fn done(&self, i: usize, report: MeshReport) {
        let mut guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let (next, slots) = &mut *guard;
        slots[i] = Some(report);
        while let Some(Some(r)) = slots.get(*next) {
            self.progress.file_done(r);
            *next += 1;
        }
    }

    fn into_reports(self) -> Vec<MeshReport> {
        let (_, slots) = self.state.into_inner().unwrap_or_else(|p| p.into_inner());
        slots.into_iter().flatten().collect()
    }
}

/// Debug builds only: `BUBBLEMESH_DEBUG_HOOK=KIND:TEXT[,KIND:TEXT...]` makes the meshing of
/// an input whose path contains TEXT hang, abort, panic or allocate without end (KIND `hang`,
/// `abort`, `panic`, `oom`), so the tests can provoke what `--isolate` must survive.
#[cfg(debug_assertions)]
fn debug_hook(input: &Path) {
    let Ok(spec) = std::env::var("BUBBLEMESH_DEBUG_HOOK") else {
        return;
    };
    let path = input.display().to_string();
    for (kind, text) in spec.split(',').filter_map(|h| h.split_once(':')) {
        if text.is_empty() || !path.contains(text) {
            continue;
        }
        match kind {
            "hang" => loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            },
            "abort" => std::process::abort(),
            "panic" => panic!("debug hook: panic while meshing {path}"),
            "oom" => {
                // Resident, not merely reserved: every page written. Bounded (8 GiB), in case
                // no cap stops it.
                let mut blocks: Vec<Vec<u8>> = Vec::new();
                for _ in 0..128 {
                    blocks.push(vec![1u8; 64 << 20]);
                    std::hint::black_box(&blocks);
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                std::process::abort();
            }
            _ => {}
        }
    }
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
