//! Command-line interface: clap's derive (the low-level arguments, as typed values) and their
//! one conversion to the library's options (ripgrep's low-level -> high-level arguments).

use bubblemesh::batch::{BatchOptions, Format};
use bubblemesh::mesh::MeshOptions;
use bubblemesh::mesh::delaunay::FlipTensor;
use bubblemesh::metric::{ChordRule, FieldChoice, MetricOptions, UserField};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Anisotropic triangle meshes of CAD models by ellipsoidal bubble packing.
#[derive(Debug, Parser)]
#[command(name = "bubblemesh", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print what each input holds: schema, units, bodies, shells, faces by surface type,
    /// edges, vertices, warnings and errors.
    Info(InfoArgs),
    /// Print per face the metric the mesh will follow, before meshing: ranges of the bubble
    /// diameters d1 >= d2 (mm), the anisotropy d1/d2, and an estimate of the bubble count.
    Metric(MetricArgs),
    /// Mesh each input and write the mesh (GLB, glTF or OBJ) with the nodes shared along
    /// edges, so each body is watertight; print a line per file (and JSON with --report).
    Mesh(MeshArgs),
}

/// What every command takes: the inputs and the thread count.
#[derive(Debug, clap::Args)]
pub struct Inputs {
    /// Number of worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// STEP (.step, .stp) or patch (.json) files, or directories to search for them.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// Print machine-readable JSON (an array, one object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub inputs: Inputs,
}

#[derive(Debug, clap::Args)]
pub struct MetricArgs {
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub sizing: SizingArgs,
    #[command(flatten)]
    pub inputs: Inputs,
}

/// Vertex normals in the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Normals {
    /// The exact surface normals, split along face boundaries.
    Surface,
    /// None (glTF: one shared position set per body, so the file is index-watertight).
    None,
}

#[derive(Debug, clap::Args)]
pub struct MeshArgs {
    /// Output file (one input) or directory (several inputs; names mirror the inputs).
    /// Default: beside each input, with the format's extension.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Output format (default: from the output's extension, else glb). glTF and GLB are
    /// in metres with +Y up; OBJ in millimetres with the CAD axes.
    #[arg(short = 'f', long, value_enum, ignore_case = true)]
    pub format: Option<Format>,
    /// Vertex normals. Default: surface for glTF/GLB, none for OBJ.
    #[arg(long, value_enum)]
    pub normals: Option<Normals>,
    #[command(flatten)]
    pub sizing: SizingArgs,
    /// Tolerance as a fraction of each model's bounding-box diagonal (instead of -t).
    #[arg(long, value_name = "FRAC")]
    pub relative: Option<f64>,
    /// Relaxation iterations per face (default 60; the paper uses 30 to 100).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Smallest angle in degrees (in the metric) that a face meshed from its boundary nodes
    /// is refined to, where its fixed boundary allows: such a face (a plane, a cylinder whose
    /// boundary nodes alone meet the tolerance) gets only the nodes shape needs. 0: none.
    /// With --max-size every face is packed instead (bounded elements).
    #[arg(long, value_name = "DEG", default_value_t = 20.0)]
    pub min_angle: f64,
    /// The tensor of the anisotropic Delaunay test (eq. 19): `barycentre` (M_uv at the
    /// barycentre of the four nodes, the paper's Section 6) or `average` (the mean of the
    /// four nodes' M_uv, the paper's footnote c).
    #[arg(long, value_enum, default_value = "barycentre")]
    pub flip_tensor: FlipTensor,
    /// Give up on a file after this many seconds of meshing (it fails with a message,
    /// nothing written; the batch goes on). Default: no limit.
    #[arg(long, value_name = "SECS")]
    pub timeout: Option<f64>,
    /// Fail a file whose mesh would have more than N triangles, judged from the metric
    /// before meshing and counted while meshing, instead of running out of memory.
    /// 0: no limit.
    #[arg(long, value_name = "N", default_value_t = 20_000_000)]
    pub max_triangles: usize,
    /// Write the per-file report (JSON) to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write one SVG picture per face in parameter space into this directory.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// No per-file lines on standard output.
    #[arg(short = 'q', long)]
    pub quiet: bool,
    /// Exit 0 when no file failed, even if some are degraded (by default a degraded file
    /// makes the exit code 3).
    #[arg(long)]
    pub allow_degraded: bool,
    #[command(flatten)]
    pub inputs: Inputs,
}

/// Sizing options shared by the commands that compute a metric.
#[derive(Debug, clap::Args)]
pub struct SizingArgs {
    /// Chord tolerance e in mm: the mesh stays within e of the surface.
    #[arg(short = 't', long, default_value_t = 0.1)]
    pub tolerance: f64,
    /// Largest bubble diameter in mm (default: each face's own extent, the diagonal of its
    /// boundary's bounding box: where a face does not curve, nothing but the face bounds its
    /// elements).
    #[arg(long)]
    pub max_size: Option<f64>,
    /// Smallest bubble diameter in mm (default: the tolerance).
    #[arg(long)]
    pub min_size: Option<f64>,
    /// Size field: `curvature` (anisotropic, principal curvatures), `isotropic` (smallest
    /// radius), or a JSON file with a user field (see docs/inputs.md, "Metric fields").
    #[arg(
        long = "metric",
        default_value = "curvature",
        value_name = "curvature|isotropic|FILE"
    )]
    pub field: FieldChoice,
    /// Largest ratio of neighbouring sizes per element.
    #[arg(long, default_value_t = 1.5)]
    pub gradation: f64,
    /// Largest angle in radians between the normals at the ends of an element (along each
    /// principal direction and along curves). Default: no limit.
    #[arg(long, value_name = "RAD")]
    pub angle: Option<f64>,
    /// What the tolerance bounds: `face` (deviation at triangle centroids) or `edge` (the
    /// paper's eq. 11: the sagitta of each edge).
    #[arg(long, value_enum, default_value = "face")]
    pub chord_rule: ChordRule,
}

impl SizingArgs {
    /// The metric options and the user field these arguments ask for (the field file read).
    pub fn resolve(&self) -> Result<(MetricOptions, Option<UserField>), String> {
        let opts = MetricOptions {
            tolerance: self.tolerance,
            max_size: self.max_size.unwrap_or(f64::INFINITY),
            min_size: self.min_size.unwrap_or(0.0),
            gradation: self.gradation,
            angle: self.angle.unwrap_or(f64::INFINITY),
            rule: self.chord_rule,
            ..MetricOptions::DEFAULT
        };
        self.field.resolve(&opts)
    }
}

impl MeshArgs {
    /// The batch these arguments ask for over `files`, or the usage error.
    pub fn batch_options(&self, files: &[PathBuf]) -> Result<BatchOptions, String> {
        if let Some(path) = self
            .report
            .as_deref()
            .filter(|r| bubblemesh::batch::is_input(r, files))
        {
            return Err(format!(
                "the report {} would overwrite an input",
                path.display()
            ));
        }
        let timeout = match self.timeout {
            None => None,
            Some(s) if s > 0.0 && s.is_finite() => Some(std::time::Duration::from_secs_f64(s)),
            Some(s) => {
                return Err(format!(
                    "--timeout must be a positive number of seconds, got {s}"
                ));
            }
        };
        if let Some(f) = self.relative {
            if !(f > 0.0 && f < 1.0) {
                return Err(format!("--relative must be in (0, 1), got {f}"));
            }
        }
        let (metric, user) = self.sizing.resolve()?;
        let format = Format::choose(
            self.format,
            self.output.as_deref().filter(|_| files.len() == 1),
        );
        let normals = match self.normals {
            Some(n) => n == Normals::Surface,
            None => format != Format::Obj,
        };
        let mut mesh = MeshOptions {
            metric,
            relative: self.relative,
            min_angle_deg: self.min_angle,
            ..MeshOptions::DEFAULT
        };
        if !(0.0..60.0).contains(&self.min_angle) {
            return Err(format!(
                "--min-angle must be at least 0 and below 60 degrees, not {}",
                self.min_angle
            ));
        }
        if let Some(n) = self.iterations {
            mesh.faces.max_iterations = n;
        }
        mesh.faces.flip_tensor = self.flip_tensor;
        Ok(BatchOptions {
            mesh,
            user,
            format,
            normals,
            output: self.output.clone(),
            svg: self.svg.clone(),
            timeout,
            max_triangles: (self.max_triangles > 0).then_some(self.max_triangles),
        })
    }
}
