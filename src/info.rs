//! `bubblemesh info`: what a file holds, as text or JSON, per file.
//!
//! Contract: one [`FileInfo`] per input, in input order, whatever the thread count; a file
//! that cannot be read gives a `FileInfo` with `status: "failed"` and its error, and the others
//! are still reported.

use crate::geom::SurfaceKind;
use crate::io::read_model;
use crate::model::{CoedgeKind, Model};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Serialize)]
pub struct BodyInfo {
    /// The product's name.
    pub name: String,
    /// The placed instance's name (assembly usage), if any.
    pub instance: Option<String>,
    pub faces: usize,
    pub shells: usize,
    /// Row-major 3x4 matrix: part coordinates (mm) -> model coordinates (mm).
    pub placement: [f64; 12],
}

#[derive(Debug, Serialize)]
pub struct ShellInfo {
    pub body: usize,
    pub closed: bool,
    pub faces: usize,
}

#[derive(Debug, Serialize)]
pub struct FileInfo {
    pub input: String,
    /// "ok", "warnings" (read, with warnings) or "failed".
    pub status: String,
    pub format: String,
    pub schema: String,
    pub originating_system: String,
    pub preprocessor: String,
    pub units: String,
    pub unit_mm: f64,
    /// The data's own geometric tolerance, in mm.
    pub tolerance: f64,
    pub bodies: Vec<BodyInfo>,
    pub shells: Vec<ShellInfo>,
    /// Faces over all placed bodies (an instanced part counts once per placement).
    pub faces: usize,
    /// Distinct faces in the model.
    pub faces_unique: usize,
    /// Face entities in the file text.
    pub faces_in_file: usize,
    pub faces_by_type: BTreeMap<String, usize>,
    /// Faces whose boundary could not be built (listed in `errors`).
    pub faces_failed: usize,
    pub edges: usize,
    /// Edges the loop builder added (cuts of periodic faces, natural bounds).
    pub edges_synthetic: usize,
    pub vertices: usize,
    pub poles: usize,
    pub warnings: Vec<String>,
    pub errors: Vec<String>,
}

impl FileInfo {
    pub fn failed(input: &Path, error: String) -> Self {
        FileInfo {
            input: input.display().to_string(),
            status: "failed".into(),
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
            warnings: vec![],
            errors: vec![error],
        }
    }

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
                    faces: m.part_faces(b.part).count(),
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
                        faces: m.shells[s.index()].faces.len(),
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
        if m.provenance.format == "step" && m.faces.len() != m.provenance.faces_in_file {
            warnings.push(format!(
                "the file has {} face entities and the model {} distinct faces",
                m.provenance.faces_in_file,
                m.faces.len()
            ));
        }
        FileInfo {
            input: input.display().to_string(),
            status: if m.errors.is_empty() && warnings.is_empty() {
                "ok"
            } else if m.errors.is_empty() {
                "warnings"
            } else {
                "errors"
            }
            .into(),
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
            faces_unique: m.faces.len(),
            faces_in_file: m.provenance.faces_in_file,
            faces_by_type,
            faces_failed: m.faces.iter().filter(|f| f.error.is_some()).count(),
            edges: m.edges.len(),
            edges_synthetic: m.edges.iter().filter(|e| e.step_id.is_none()).count(),
            vertices: m.vertices.len(),
            poles,
            warnings,
            errors: m.errors.iter().map(|e| e.to_string()).collect(),
        }
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.input);
        if self.status == "failed" {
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
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut found = Vec::new();
            collect(p, &mut found);
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    out
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if crate::io::InputFormat::of(&p).is_some() {
            out.push(p);
        }
    }
}

/// Reads every input (in parallel) and reports in input order.
pub fn info(inputs: &[PathBuf]) -> Vec<FileInfo> {
    inputs
        .par_iter()
        .map(|p| match std::panic::catch_unwind(|| read_model(p)) {
            Ok(Ok(m)) => FileInfo::of_model(p, &m),
            Ok(Err(e)) => FileInfo::failed(p, e.to_string()),
            Err(panic) => FileInfo::failed(
                p,
                format!(
                    "{}: internal error (a bug, please report it): {}",
                    p.display(),
                    panic_message(&panic)
                ),
            ),
        })
        .collect()
}

/// The message of a caught panic.
pub fn panic_message(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// What `bubblemesh metric` reports for one file.
#[derive(Debug, Serialize)]
pub struct MetricReport {
    pub input: String,
    pub status: String,
    pub tolerance: f64,
    pub max_size: f64,
    pub min_size: f64,
    pub faces: Vec<crate::metric::FaceMetricSummary>,
    pub errors: Vec<String>,
}

impl MetricReport {
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.input);
        if self.status == "failed" {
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

/// The metric summary of every input, in input order. `field` is `curvature`, `isotropic`
/// or a JSON file holding a user field.
/// The metric options and user field for `--metric curvature|isotropic|FILE`.
pub fn resolve_field(
    opts: &crate::metric::MetricOptions,
    field: &str,
) -> Result<
    (
        crate::metric::MetricOptions,
        Option<crate::metric::UserField>,
    ),
    String,
> {
    use crate::metric::{MetricKind, MetricOptions, UserField};
    opts.validate()?;
    let (opts, user) = match field {
        "curvature" => (
            MetricOptions {
                kind: MetricKind::Curvature,
                ..*opts
            },
            None,
        ),
        "isotropic" => (
            MetricOptions {
                kind: MetricKind::Isotropic,
                ..*opts
            },
            None,
        ),
        file => {
            let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
            let v: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
            (
                *opts,
                Some(UserField::parse(&v).map_err(|e| format!("{file}: {e}"))?),
            )
        }
    };
    Ok((opts, user))
}

pub fn metric(
    inputs: &[PathBuf],
    opts: &crate::metric::MetricOptions,
    field: &str,
) -> Result<Vec<MetricReport>, String> {
    let (opts, user) = resolve_field(opts, field)?;
    Ok(inputs
        .par_iter()
        .map(|p| {
            let read = std::panic::catch_unwind(|| read_model(p));
            match read {
                Ok(Ok(m)) => {
                    let (d_min, d_max) = opts.bounds(m.extent());
                    let faces = crate::metric::summarize(&m, &opts, user.as_ref());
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
                        status: if errors.is_empty() { "ok" } else { "errors" }.into(),
                        tolerance: opts.tolerance,
                        max_size: d_max,
                        min_size: d_min,
                        faces,
                        errors,
                    }
                }
                Ok(Err(e)) => MetricReport {
                    input: p.display().to_string(),
                    status: "failed".into(),
                    tolerance: opts.tolerance,
                    max_size: 0.0,
                    min_size: 0.0,
                    faces: vec![],
                    errors: vec![e.to_string()],
                },
                Err(panic) => MetricReport {
                    input: p.display().to_string(),
                    status: "failed".into(),
                    tolerance: opts.tolerance,
                    max_size: 0.0,
                    min_size: 0.0,
                    faces: vec![],
                    errors: vec![format!(
                        "{}: internal error (a bug, please report it): {}",
                        p.display(),
                        panic_message(&panic)
                    )],
                },
            }
        })
        .collect())
}
