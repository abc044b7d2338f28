//! `bubblemesh info`: what a file holds, as text or JSON, per file.
//!
//! Contract: one [`FileInfo`] per input, in input order, whatever the thread count; a file
//! that cannot be read gives a `FileInfo` with `status: "failed"` and its error, and the others
//! are still reported.

use crate::geom::SurfaceKind;
use crate::io::{ReadOptions, read_model_with};
use crate::model::{CoedgeKind, Model};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One placed body, as `info` reports it.
#[derive(Debug, Serialize)]
pub struct BodyInfo {
    /// The product's name.
    pub name: String,
    /// The placed instance's name (assembly usage), if any.
    pub instance: Option<String>,
    /// Its faces.
    pub faces: usize,
    /// Its shells.
    pub shells: usize,
    /// Row-major 3x4 matrix: part coordinates (mm) -> model coordinates (mm).
    pub placement: [f64; 12],
}

/// One shell of a body.
#[derive(Debug, Serialize)]
pub struct ShellInfo {
    /// The body's index.
    pub body: usize,
    /// Declared closed.
    pub closed: bool,
    /// Its faces.
    pub faces: usize,
}

/// What reading a file found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReadStatus {
    /// Read, every face built, no warning.
    Ok,
    /// Read, every face built, with warnings.
    Warnings,
    /// Read, but some face could not be built (`errors` says which).
    Errors,
    /// Not read (`errors` says why).
    Failed,
}

/// What `bubblemesh info` reports for one file.
#[derive(Debug, Serialize)]
pub struct FileInfo {
    /// The input as given.
    pub input: String,
    /// What reading it found.
    pub status: ReadStatus,
    /// `step` or `patch-json`.
    pub format: String,
    /// FILE_SCHEMA.
    pub schema: String,
    /// FILE_NAME's originating system.
    pub originating_system: String,
    /// FILE_NAME's preprocessor.
    pub preprocessor: String,
    /// The file's length unit.
    pub units: String,
    /// The size of that unit in mm.
    pub unit_mm: f64,
    /// The data's own geometric tolerance, in mm.
    pub tolerance: f64,
    /// Placed bodies.
    pub bodies: Vec<BodyInfo>,
    /// Shells of the placed bodies.
    pub shells: Vec<ShellInfo>,
    /// Faces over all placed bodies (an instanced part counts once per placement).
    pub faces: usize,
    /// Distinct faces in the model.
    pub faces_unique: usize,
    /// Face entities in the file text.
    pub faces_in_file: usize,
    /// Placed faces by surface kind.
    pub faces_by_type: BTreeMap<String, usize>,
    /// Faces whose boundary could not be built (listed in `errors`).
    pub faces_failed: usize,
    /// Model edges.
    pub edges: usize,
    /// Edges the loop builder added (cuts of periodic faces, natural bounds).
    pub edges_synthetic: usize,
    /// Model vertices.
    pub vertices: usize,
    /// Pole coedges (loops through a pole or apex).
    pub poles: usize,
    /// What sewing did, for files whose faces share no edge (IGES).
    pub sewing: Option<crate::model::sew::SewReport>,
    /// The file's entities by type, where the reader counts them (IGES).
    pub entities: BTreeMap<String, usize>,
    /// Distinct face colours.
    pub colours: usize,
    /// What reading found worth saying, naming the entity.
    pub warnings: Vec<String>,
    /// Faces that could not be built, naming the entity.
    pub errors: Vec<String>,
}

impl FileInfo {
    /// The report of a file that could not be read.
    pub fn failed(input: &Path, error: String) -> Self {
        FileInfo {
            input: input.display().to_string(),
            status: ReadStatus::Failed,
            format: String::new(),
            schema: String::new(),
            originating_system: String::new(),
            preprocessor: String::new(),
            units: String::new(),
            unit_mm: 0.0,
            tolerance: 0.0,
            bodies: vec![],
            shells: vec![],
            faces: 0,
            faces_unique: 0,
            faces_in_file: 0,
            faces_by_type: BTreeMap::new(),
            faces_failed: 0,
            edges: 0,
            edges_synthetic: 0,
            vertices: 0,
            poles: 0,
            sewing: None,
            entities: BTreeMap::new(),
            colours: 0,
            warnings: vec![],
            errors: vec![error],
        }
    }

    /// The report of a model read from `input`.
    pub fn of_model(input: &Path, m: &Model) -> Self {
        let bodies = m
            .bodies
            .iter()
            .map(|b| {
                let x = b.placement.matrix3;
                let t = b.placement.translation;
                BodyInfo {
                    name: b.name.clone(),
                    instance: b.instance.clone(),
                    faces: m.part_file_faces(b.part).count(),
                    shells: m.parts[b.part.index()].shells.len(),
                    placement: [
                        x.x_axis.x, x.y_axis.x, x.z_axis.x, t.x, x.x_axis.y, x.y_axis.y,
                        x.z_axis.y, t.y, x.x_axis.z, x.y_axis.z, x.z_axis.z, t.z,
                    ],
                }
            })
            .collect();
        let shells = m
            .bodies
            .iter()
            .enumerate()
            .flat_map(|(bi, b)| {
                m.parts[b.part.index()]
                    .shells
                    .iter()
                    .map(move |s| ShellInfo {
                        body: bi,
                        closed: m.shells[s.index()].closed,
                        faces: m.shells[s.index()]
                            .faces
                            .iter()
                            .filter(|f| m.faces[f.index()].piece_of.is_none())
                            .count(),
                    })
            })
            .collect();
        let faces_by_type = m
            .faces_by_kind()
            .into_iter()
            .map(|(k, n): (SurfaceKind, usize)| (k.name().to_string(), n))
            .collect();
        let poles = m
            .faces
            .iter()
            .flat_map(|f| f.loops.iter())
            .flat_map(|l| l.coedges.iter())
            .filter(|c| matches!(c.kind, CoedgeKind::Pole { .. }))
            .count();
        let mut warnings: Vec<String> = m.warnings.iter().map(|w| w.to_string()).collect();
        let faces = m.placed_face_count();
        if m.provenance.format == "step" && m.file_face_count() != m.provenance.faces_in_file {
            warnings.push(format!(
                "the file has {} face entities and the model {} distinct faces",
                m.provenance.faces_in_file,
                m.file_face_count()
            ));
        }
        FileInfo {
            input: input.display().to_string(),
            status: if m.errors.is_empty() && warnings.is_empty() {
                ReadStatus::Ok
            } else if m.errors.is_empty() {
                ReadStatus::Warnings
            } else {
                ReadStatus::Errors
            },
            format: m.provenance.format.clone(),
            schema: m.provenance.schema.clone(),
            originating_system: m.provenance.originating_system.clone(),
            preprocessor: m.provenance.preprocessor.clone(),
            units: m.provenance.unit_name.clone(),
            unit_mm: m.provenance.unit_mm,
            tolerance: m.tolerance,
            bodies,
            shells,
            faces,
            faces_unique: m.file_face_count(),
            faces_in_file: m.provenance.faces_in_file,
            faces_by_type,
            faces_failed: m.faces.iter().filter(|f| f.error.is_some()).count(),
            edges: m.edges.len(),
            edges_synthetic: m.edges.iter().filter(|e| e.step_id.is_none()).count(),
            vertices: m.vertices.len(),
            poles,
            sewing: m.sewing.clone(),
            entities: m.provenance.entities.clone(),
            colours: {
                let mut c: Vec<[u32; 4]> = m
                    .faces
                    .iter()
                    .filter_map(|f| f.color.map(|c| c.map(f32::to_bits)))
                    .collect();
                c.sort_unstable();
                c.dedup();
                c.len()
            },
            warnings,
            errors: m.errors.iter().map(|e| e.to_string()).collect(),
        }
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.input);
        if self.status == ReadStatus::Failed {
            for e in &self.errors {
                let _ = writeln!(s, "  error: {e}");
            }
            return s;
        }
        let _ = writeln!(s, "  format: {}  schema: {}", self.format, self.schema);
        if !self.originating_system.is_empty() || !self.preprocessor.is_empty() {
            let _ = writeln!(
                s,
                "  written by: {} ({})",
                self.originating_system, self.preprocessor
            );
        }
        let _ = writeln!(
            s,
            "  units: {} (1 unit = {} mm), tolerance {:.3e} mm",
            self.units, self.unit_mm, self.tolerance
        );
        let closed = self.shells.iter().filter(|x| x.closed).count();
        let _ = writeln!(
            s,
            "  bodies: {}  shells: {} ({} closed, {} open)",
            self.bodies.len(),
            self.shells.len(),
            closed,
            self.shells.len() - closed
        );
        for (i, b) in self.bodies.iter().enumerate().take(50) {
            let p = &b.placement;
            let inst = b
                .instance
                .as_ref()
                .map(|n| format!(" as {n:?}"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "    [{i}] {:?}{inst}: {} faces, at ({:.3}, {:.3}, {:.3}) mm",
                b.name, b.faces, p[3], p[7], p[11]
            );
        }
        if self.bodies.len() > 50 {
            let _ = writeln!(s, "    ... {} more", self.bodies.len() - 50);
        }
        let types: Vec<String> = self
            .faces_by_type
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(
            s,
            "  faces: {} placed ({} distinct, {} in the file): {}",
            self.faces,
            self.faces_unique,
            self.faces_in_file,
            types.join(", ")
        );
        let _ = writeln!(
            s,
            "  edges: {} ({} synthetic)  vertices: {}  poles: {}",
            self.edges, self.edges_synthetic, self.vertices, self.poles
        );
        if !self.entities.is_empty() {
            let list: Vec<String> = self
                .entities
                .iter()
                .map(|(k, n)| format!("{n} x {k}"))
                .collect();
            let _ = writeln!(s, "  entities: {}", list.join(", "));
        }
        if self.colours > 0 {
            let _ = writeln!(s, "  face colours: {}", self.colours);
        }
        if let Some(r) = &self.sewing {
            let _ = writeln!(
                s,
                "  sewn within {:.3e} mm{}: {} free edges -> {} ({:.3} mm), {} vertices and {} edge pairs joined, {} edges split; {} shells, {} closed",
                r.distance,
                if r.capped { " (capped)" } else { "" },
                r.free_edges_before,
                r.free_edges,
                r.free_length,
                r.vertices_joined,
                r.edges_joined,
                r.edges_split,
                r.shells,
                r.closed_shells
            );
        }
        for w in self.warnings.iter().take(20) {
            let _ = writeln!(s, "  warning: {w}");
        }
        if self.warnings.len() > 20 {
            let _ = writeln!(s, "  ... {} more warnings", self.warnings.len() - 20);
        }
        for e in &self.errors {
            let _ = writeln!(s, "  error: {e}");
        }
        s
    }
}

/// Expands directories (recursively, sorted) into their .step/.stp/.json files.
pub fn expand_inputs(inputs: &[PathBuf]) -> Vec<PathBuf> {
    crate::batch::inputs::expand(inputs)
        .into_iter()
        .map(|f| f.path)
        .collect()
}

/// Reads one file; a panic while reading (a bug) fails that file with its message.
pub fn read_caught(p: &Path, read: &ReadOptions) -> Result<Model, String> {
    crate::error::catch_bug(|| read_model_with(p, read))
        .map_err(|bug| format!("{}: {bug}", p.display()))?
        .map_err(|e| e.to_string())
}

/// Reads every input (in parallel) and reports in input order.
pub fn info(inputs: &[PathBuf], read: &ReadOptions) -> Vec<FileInfo> {
    inputs
        .par_iter()
        .map(|p| match read_caught(p, read) {
            Ok(m) => FileInfo::of_model(p, &m),
            Err(e) => FileInfo::failed(p, e),
        })
        .collect()
}

/// What `bubblemesh metric` reports for one file.
#[derive(Debug, Serialize)]
pub struct MetricReport {
    /// The input as given.
    pub input: String,
    /// `ok`, `errors` (some face has no metric) or `failed` (not read).
    pub status: ReadStatus,
    /// The chord tolerance, mm.
    pub tolerance: f64,
    /// The largest bubble diameter, mm.
    pub max_size: f64,
    /// The smallest bubble diameter, mm.
    pub min_size: f64,
    /// Per face.
    pub faces: Vec<crate::metric::FaceMetricSummary>,
    /// Faces whose metric failed, and why.
    pub errors: Vec<String>,
}

impl MetricReport {
    /// The text `metric` prints without --json.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.input);
        if self.status == ReadStatus::Failed {
            for e in &self.errors {
                let _ = writeln!(s, "  error: {e}");
            }
            return s;
        }
        let _ = writeln!(
            s,
            "  tolerance {} mm, sizes in [{:.4}, {:.4}] mm",
            self.tolerance, self.min_size, self.max_size
        );
        let _ = writeln!(
            s,
            "  {:>6} {:>9} {:>10} {:>21} {:>21} {:>8} {:>10}",
            "face", "entity", "surface", "d1 range (mm)", "d2 range (mm)", "d1/d2", "bubbles"
        );
        for f in &self.faces {
            let id = f.step_id.map(|i| format!("#{i}")).unwrap_or_default();
            match &f.error {
                Some(e) => {
                    let _ = writeln!(s, "  {:>6} {:>9} {:>10} error: {e}", f.face, id, f.surface);
                }
                None if f.d1[0].is_finite() => {
                    let _ = writeln!(
                        s,
                        "  {:>6} {:>9} {:>10} {:>10.4}-{:<10.4} {:>10.4}-{:<10.4} {:>8.2} {:>10.0}",
                        f.face,
                        id,
                        f.surface,
                        f.d1[0],
                        f.d1[1],
                        f.d2[0],
                        f.d2[1],
                        f.anisotropy,
                        f.bubbles_estimate
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "  {:>6} {:>9} {:>10} (no sample inside the face)",
                        f.face, id, f.surface
                    );
                }
            }
        }
        let total: f64 = self.faces.iter().map(|f| f.bubbles_estimate).sum();
        let _ = writeln!(s, "  about {total:.0} bubbles in all");
        for e in &self.errors {
            let _ = writeln!(s, "  error: {e}");
        }
        s
    }
}

/// The metric summary of every input, in input order, under `opts` and `user` (from
/// [`crate::metric::FieldChoice::resolve`]).
pub fn metric(
    inputs: &[PathBuf],
    opts: &crate::metric::MetricOptions,
    user: Option<&crate::metric::UserField>,
    read: &ReadOptions,
) -> Vec<MetricReport> {
    inputs
        .par_iter()
        .map(|p| match read_caught(p, read) {
            Ok(m) => {
                // D_max is each face's own (`MetricOptions::bounds_for`): the range of them.
                let size = m.extent();
                let (d_min, d_max) = (0..m.faces.len())
                    .map(|f| opts.bounds_for(&m, crate::model::FaceId(f as u32), size))
                    .fold((opts.tolerance, opts.tolerance), |(a, b), (lo, hi)| {
                        (lo.min(a), hi.max(b))
                    });
                let faces = crate::metric::summarize(&m, opts, user);
                let errors: Vec<String> = faces
                    .iter()
                    .filter_map(|f| {
                        f.error.as_ref().map(|e| {
                            format!(
                                "face {}{}: {e}",
                                f.face,
                                f.step_id.map(|i| format!(" (#{i})")).unwrap_or_default()
                            )
                        })
                    })
                    .collect();
                MetricReport {
                    input: p.display().to_string(),
                    status: if errors.is_empty() {
                        ReadStatus::Ok
                    } else {
                        ReadStatus::Errors
                    },
                    tolerance: opts.tolerance,
                    max_size: d_max,
                    min_size: d_min,
                    faces,
                    errors,
                }
            }
            Err(e) => MetricReport {
                input: p.display().to_string(),
                status: ReadStatus::Failed,
                tolerance: opts.tolerance,
                max_size: 0.0,
                min_size: 0.0,
                faces: vec![],
                errors: vec![e],
            },
        })
        .collect()
}
