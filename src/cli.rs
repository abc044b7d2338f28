//! Command-line interface (clap derive only; no logic here).

use clap::{Parser, Subcommand};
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
    Info {
        /// Print machine-readable JSON (an array, one object per file) instead of text.
        #[arg(long)]
        json: bool,
        /// Number of worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,

        /// STEP (.step, .stp) or patch (.json) files, or directories to search for them.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
    },
    /// Print per face the metric the mesh will follow, before meshing: ranges of the bubble
    /// diameters d1 >= d2 (mm), the anisotropy d1/d2, and an estimate of the bubble count.
    Metric {
        /// Print machine-readable JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Number of worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        #[command(flatten)]
        sizing: SizingArgs,
        /// STEP (.step, .stp) or patch (.json) files, or directories to search for them.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
    },
    /// Mesh each input and write the mesh (GLB, glTF or OBJ) with the nodes shared along
    /// edges, so each body is watertight; print a line per file (and JSON with --report).
    Mesh {
        /// Output file (one input) or directory (several inputs; names mirror the inputs).
        /// Default: beside each input, with the format's extension.
        #[arg(short = 'o', long)]
        output: Option<PathBuf>,
        /// Output format (default: from the output's extension, else glb). glTF and GLB are
        /// in metres with +Y up; OBJ in millimetres with the CAD axes.
        #[arg(short = 'f', long, value_parser = ["glb", "gltf", "obj"])]
        format: Option<String>,
        /// Vertex normals: `surface` (the exact surface normals, split along face boundaries)
        /// or `none` (glTF: one shared position set per body, so the file is
        /// index-watertight). Default: surface for glTF/GLB, none for OBJ.
        #[arg(long, value_parser = ["surface", "none"])]
        normals: Option<String>,
        #[command(flatten)]
        sizing: SizingArgs,
        /// Tolerance as a fraction of each model's bounding-box diagonal (instead of -t).
        #[arg(long, value_name = "FRAC")]
        relative: Option<f64>,
        /// Relaxation iterations per face (default 60; the paper uses 30 to 100).
        #[arg(long)]
        iterations: Option<usize>,
        /// The tensor of the anisotropic Delaunay test (eq. 19): `barycentre` (M_uv at the
        /// barycentre of the four nodes, the paper's Section 6) or `average` (the mean of the
        /// four nodes' M_uv, the paper's footnote c).
        #[arg(long, default_value = "barycentre", value_parser = ["barycentre", "average"])]
        flip_tensor: String,
        /// Number of worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Give up on a file after this many seconds of meshing (it fails with a message,
        /// nothing written; the batch goes on). Default: no limit.
        #[arg(long, value_name = "SECS")]
        timeout: Option<f64>,
        /// Fail a file whose mesh would have more than N triangles, judged from the metric
        /// before meshing and counted while meshing, instead of running out of memory.
        /// 0: no limit.
        #[arg(long, value_name = "N", default_value_t = 20_000_000)]
        max_triangles: usize,
        /// Write the per-file report (JSON) to this file.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Write one SVG picture per face in parameter space into this directory.
        #[arg(long)]
        svg: Option<PathBuf>,
        /// No per-file lines on standard output.
        #[arg(short = 'q', long)]
        quiet: bool,
        /// STEP (.step, .stp) or patch (.json) files, or directories to search for them.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
    },
}

/// Sizing options shared by the commands that compute a metric.
#[derive(Debug, clap::Args)]
pub struct SizingArgs {
    /// Chord tolerance e in mm: the mesh stays within e of the surface.
    #[arg(short = 't', long, default_value_t = 0.1)]
    pub tolerance: f64,
    /// Largest bubble diameter in mm (default: a quarter of the model's diagonal).
    #[arg(long)]
    pub max_size: Option<f64>,
    /// Smallest bubble diameter in mm (default: the tolerance).
    #[arg(long)]
    pub min_size: Option<f64>,
    /// Size field: `curvature` (anisotropic, principal curvatures), `isotropic` (smallest
    /// radius), or a JSON file with a user field (see README, "Metric fields").
    #[arg(
        long = "metric",
        default_value = "curvature",
        value_name = "curvature|isotropic|FILE"
    )]
    pub field: String,
    /// Largest ratio of neighbouring sizes per element.
    #[arg(long, default_value_t = 1.5)]
    pub gradation: f64,
    /// Largest angle in radians between the normals at the ends of an element (along each
    /// principal direction and along curves). Default: no limit.
    #[arg(long, value_name = "RAD")]
    pub angle: Option<f64>,
    /// What the tolerance bounds: `face` (deviation at triangle centroids) or `edge` (the
    /// paper's eq. 11: the sagitta of each edge).
    #[arg(long, default_value = "face", value_parser = ["face", "edge"])]
    pub chord_rule: String,
}
