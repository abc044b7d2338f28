//! Command-line interface: clap's derive (the low-level arguments, as typed values) and their
//! one conversion to the library's options (ripgrep's low-level -> high-level arguments).

use crate::batch::{BatchOptions, Format};
use crate::mesh::MeshOptions;
use crate::mesh::delaunay::FlipTensor;
use crate::mesh::edges::EdgeRelaxation;
use crate::mesh::faces::Relaxation;
use crate::metric::{ChordRule, FieldChoice, MetricOptions, UserField};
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
    Mesh(Box<MeshArgs>),
}

/// What every command takes: the inputs and the thread count.
#[derive(Debug, clap::Args)]
pub struct Inputs {
    /// Number of worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also read input paths from this file, one per line (`-`: standard input); blank
    /// lines and lines starting with # are skipped.
    #[arg(long, value_name = "FILE")]
    pub files_from: Option<PathBuf>,
    /// Take only shard K of N (1 <= K <= N) of the inputs: a file belongs to the shard its
    /// key hashes to (its path below the directory it was found under, or its path as
    /// given), so N machines given the same list split it without talking to each other.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<crate::batch::Shard>,
    /// Sew faces that share no edge (IGES trimmed surfaces) where their boundaries coincide
    /// within a distance from the file's resolution and the model's size: `auto` (wherever
    /// faces share no edge) or `off`.
    #[arg(long, value_enum, default_value_t = SewArg::Auto)]
    pub sew: SewArg,
    /// STEP (.step, .stp), IGES (.igs, .iges) or patch (.json) files, or directories to
    /// search for them.
    #[arg(required_unless_present = "files_from")]
    pub inputs: Vec<PathBuf>,
}

/// `--sew`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SewArg {
    /// Wherever faces share no edge.
    Auto,
    /// Never.
    Off,
}

impl Inputs {
    /// How the inputs are read.
    pub fn read_options(&self) -> crate::io::ReadOptions {
        crate::io::ReadOptions {
            sew: match self.sew {
                SewArg::Auto => crate::io::iges::Sew::Auto,
                SewArg::Off => crate::io::iges::Sew::Off,
            },
        }
    }

    /// The input files: the arguments and the listed paths, directories walked, then the
    /// shard's part; an error when there is no input file at all (an empty shard is not one).
    /// Also whether the inputs are a batch (a directory, a list, a shard or several files),
    /// whose `-o` is a directory however few files are left in it.
    pub fn files(&self) -> Result<(Vec<crate::batch::InputFile>, bool), String> {
        let mut given = self.inputs.clone();
        if let Some(list) = &self.files_from {
            given.extend(crate::batch::inputs::files_from(list)?);
        }
        let files = crate::batch::inputs::expand(&given);
        if files.is_empty() {
            return Err("no .step, .stp, .igs, .iges or .json file among the inputs".into());
        }
        let batch = files.len() > 1
            || self.files_from.is_some()
            || self.shard.is_some()
            || self.inputs.iter().any(|p| p.is_dir());
        let files = match self.shard {
            Some(shard) => files.into_iter().filter(|f| shard.contains(f)).collect(),
            None => files,
        };
        Ok((files, batch))
    }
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

/// What `--split` splits a model's output by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Split {
    /// One file per placed body.
    Bodies,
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
    /// in metres with +Y up (see --up, --units); OBJ, STL, PLY and 3MF in millimetres with
    /// the CAD axes (3MF's own convention: +Z up).
    #[arg(short = 'f', long, value_enum, ignore_case = true)]
    pub format: Option<Format>,
    /// glTF/GLB: the up axis of the file (y: glTF's convention; z: the CAD axes).
    #[arg(long, value_enum, default_value = "y")]
    pub up: crate::export::gltf::Up,
    /// glTF/GLB: the unit of the file's positions (m: glTF's convention; mm: the CAD unit).
    #[arg(long, value_enum, default_value = "m")]
    pub units: crate::export::gltf::Units,
    /// glTF/GLB: one primitive per body and material, each vertex with its B-rep face as a
    /// feature id (EXT_mesh_features), or one primitive per B-rep face.
    #[arg(long, value_enum, default_value = "material")]
    pub primitives: crate::export::gltf::Primitives,
    /// glTF/GLB: add a LINES primitive per body with its B-rep edges, on the very nodes the
    /// faces share, each vertex with its edge as a feature id (edge index and STEP id in the
    /// mesh's extras).
    #[arg(long)]
    pub edges: bool,
    /// glTF/GLB: each product's mesh is written once; its occurrences are nodes (`nodes`), or
    /// sibling occurrences of one product one node with EXT_mesh_gpu_instancing (`gpu`).
    #[arg(long, value_enum, default_value = "nodes")]
    pub instancing: crate::export::gltf::Instancing,
    /// glTF/GLB: `meshopt` quantizes (KHR_mesh_quantization: positions on a 16-bit grid whose
    /// step keeps every face within its tolerance, else f32; normals in 8 bits) and
    /// compresses every buffer view (EXT_meshopt_compression); readers need both extensions
    /// (three.js with its MeshoptDecoder, Babylon.js, gltf-transform, gltfpack).
    #[arg(long, value_enum, default_value = "none")]
    pub compress: crate::export::gltf::Compress,
    /// STL: write ASCII instead of binary.
    #[arg(long)]
    pub stl_ascii: bool,
    /// STL: one file per body, OUT.PRODUCT.stl (for printing parts one by one).
    #[arg(long, value_enum, value_name = "bodies")]
    pub split: Option<Split>,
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
    /// Split every face on a surface closed one way (cylinder, cone, sphere, revolution,
    /// extrusion; not tori) at two iso-lines half a period apart before meshing, as
    /// OpenCASCADE's ShapeUpgrade_ShapeDivideClosed does: faces without seams. Faces whose
    /// loops cannot be built are split either way.
    #[arg(long)]
    pub split_closed: bool,
    /// The tensor of the anisotropic Delaunay test (eq. 19): `barycentre` (M_uv at the
    /// barycentre of the four nodes, the paper's Section 6) or `average` (the mean of the
    /// four nodes' M_uv, the paper's footnote c).
    #[arg(long, value_enum, default_value = "barycentre")]
    pub flip_tensor: FlipTensor,
    /// How bubbles move to their packing, both by eq. 18: `euler` (semi-implicit Euler
    /// steps, one force sum a step, settled bubbles frozen; edges brought straight to their
    /// equilibrium) or `dynamics` (the paper's RK4 steps on edges and faces).
    #[arg(long, value_enum, default_value = "euler")]
    pub relaxation: Relaxation,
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
    /// Files meshed at once (each on a worker of its own; the threads are shared). Default 1:
    /// one file at a time, its faces in parallel, one model in memory.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub jobs: usize,
    /// Mesh each file in a child process, watched from outside: a hang (past --timeout), a
    /// crash or memory past --max-memory fails that file and the batch goes on.
    #[arg(long)]
    pub isolate: bool,
    /// With --isolate: kill a file's process when its resident memory passes this size
    /// (bytes, or with K, M, G, T), failing the file as out of memory.
    #[arg(long, value_name = "SIZE", requires = "isolate")]
    pub max_memory: Option<String>,
    /// Append one JSON line per finished file to this file (JSONL): input, size, SHA-256,
    /// options hash, status, error class, seconds, peak memory, triangles, outputs with their
    /// SHA-256 (docs/batch.md). Each line is flushed as its file finishes.
    #[arg(long, value_name = "FILE.jsonl")]
    pub manifest: Option<PathBuf>,
    /// With --manifest: skip each input the manifest records as done (ok or degraded) with
    /// the same input hash, the same options and outputs still as written; mesh the rest.
    #[arg(long, requires = "manifest")]
    pub resume: bool,
    /// Internal (--isolate): mesh the one input, write its report to FILE, exit 0.
    #[arg(long, value_name = "FILE", hide = true)]
    pub isolated_child: Option<PathBuf>,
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
    /// `batch`: the inputs are a batch ([`Inputs::files`]), so `-o` names a directory.
    pub fn batch_options(&self, files: &[PathBuf], batch: bool) -> Result<BatchOptions, String> {
        let output_is_dir = self.output.as_deref().is_some_and(|o| {
            batch || files.len() > 1 || o.is_dir() || o.as_os_str().to_string_lossy().ends_with('/')
        });
        for (what, path) in [("report", &self.report), ("manifest", &self.manifest)] {
            if let Some(path) = path.as_deref().filter(|p| crate::batch::is_input(p, files)) {
                return Err(format!(
                    "the {what} {} would overwrite an input",
                    path.display()
                ));
            }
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
            self.output.as_deref().filter(|_| !output_is_dir),
        );
        let normals = match self.normals {
            Some(n) => n == Normals::Surface,
            None => format != Format::Obj,
        };
        if self.split.is_some() && format != Format::Stl {
            return Err(format!(
                "--split bodies is for STL (one printable file per body), not {}",
                format.extension()
            ));
        }
        if self.edges && !matches!(format, Format::Glb | Format::Gltf) {
            return Err(format!(
                "--edges is for glTF and GLB, not {}",
                format.extension()
            ));
        }
        if self.compress != crate::export::gltf::Compress::None
            && !matches!(format, Format::Glb | Format::Gltf)
        {
            return Err(format!(
                "--compress is for glTF and GLB, not {}",
                format.extension()
            ));
        }
        if self.stl_ascii && format != Format::Stl {
            return Err(format!(
                "--stl-ascii is for STL, not {}",
                format.extension()
            ));
        }
        let axes = crate::export::gltf::Axes {
            up: self.up,
            units: self.units,
        };
        let mut mesh = MeshOptions {
            metric,
            relative: self.relative,
            min_angle_deg: self.min_angle,
            split_closed: self.split_closed,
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
        mesh.faces.relaxation = self.relaxation;
        mesh.edges.relaxation = match self.relaxation {
            Relaxation::Euler => EdgeRelaxation::Respacing,
            Relaxation::Dynamics => EdgeRelaxation::Dynamics,
        };
        if self.jobs == 0 {
            return Err("--jobs must be at least 1".into());
        }
        let user_bytes = match &self.sizing.field {
            FieldChoice::File(path) => {
                Some(std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?)
            }
            _ => None,
        };
        let form = crate::batch::OutputForm {
            format,
            normals,
            axes,
            primitives: self.primitives,
            edges: self.edges,
            instancing: self.instancing,
            compress: self.compress,
            stl_ascii: self.stl_ascii,
            split_bodies: self.split.is_some(),
        };
        let read = self.inputs.read_options();
        let options_hash = crate::batch::options_hash(&mesh, &form, user_bytes.as_deref(), &read);
        let isolate = if self.isolate {
            let max_memory = self
                .max_memory
                .as_deref()
                .map(crate::batch::memory::parse_size)
                .transpose()
                .map_err(|e| format!("--max-memory: {e}"))?;
            let program = std::env::current_exe()
                .map_err(|e| format!("--isolate: cannot find this program: {e}"))?;
            Some(crate::batch::isolate::Isolation {
                program,
                args: self.child_args(),
                max_memory,
            })
        } else {
            None
        };
        Ok(BatchOptions {
            mesh,
            read,
            user,
            form,
            output: self.output.clone(),
            output_is_dir,
            svg: self.svg.clone(),
            timeout,
            max_triangles: (self.max_triangles > 0).then_some(self.max_triangles),
            jobs: self.jobs,
            isolate,
            manifest: self.manifest.clone(),
            resume: self.resume,
            options_hash,
            cancel: None,
        })
    }

    /// The `mesh` options an isolated child needs to mesh one file as this process would:
    /// everything that shapes the output or limits the file (not the inputs, the output, the
    /// threads, or what only the batch does). `child_args_mesh_as_the_parent` holds it to that.
    pub fn child_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = Vec::new();
        let mut put = |flag: &str, value: String| {
            a.push(flag.into());
            a.push(value.into());
        };
        if let Some(f) = self.format {
            put("--format", f.extension().into());
        }
        if self.inputs.sew == SewArg::Off {
            put("--sew", "off".into());
        }
        if let Some(n) = self.normals {
            put(
                "--normals",
                n.to_possible_value().expect("a value").get_name().into(),
            );
        }
        let z = &self.sizing;
        put("--tolerance", z.tolerance.to_string());
        if let Some(v) = z.max_size {
            put("--max-size", v.to_string());
        }
        if let Some(v) = z.min_size {
            put("--min-size", v.to_string());
        }
        put(
            "--metric",
            match &z.field {
                FieldChoice::Curvature => "curvature".into(),
                FieldChoice::Isotropic => "isotropic".into(),
                FieldChoice::File(p) => p.display().to_string(),
            },
        );
        put("--gradation", z.gradation.to_string());
        if let Some(v) = z.angle {
            put("--angle", v.to_string());
        }
        put(
            "--chord-rule",
            z.chord_rule
                .to_possible_value()
                .expect("a value")
                .get_name()
                .into(),
        );
        if let Some(v) = self.relative {
            put("--relative", v.to_string());
        }
        if let Some(v) = self.iterations {
            put("--iterations", v.to_string());
        }
        put("--min-angle", self.min_angle.to_string());
        put(
            "--flip-tensor",
            self.flip_tensor
                .to_possible_value()
                .expect("a value")
                .get_name()
                .into(),
        );
        put(
            "--relaxation",
            self.relaxation
                .to_possible_value()
                .expect("a value")
                .get_name()
                .into(),
        );
        if let Some(v) = self.timeout {
            put("--timeout", v.to_string());
        }
        put("--max-triangles", self.max_triangles.to_string());
        if let Some(dir) = &self.svg {
            put("--svg", dir.display().to_string());
        }
        let name =
            |v: Option<clap::builder::PossibleValue>| v.expect("a value").get_name().to_string();
        put("--up", name(self.up.to_possible_value()));
        put("--units", name(self.units.to_possible_value()));
        put("--primitives", name(self.primitives.to_possible_value()));
        put("--instancing", name(self.instancing.to_possible_value()));
        put("--compress", name(self.compress.to_possible_value()));
        if let Some(s) = self.split {
            put("--split", name(s.to_possible_value()));
        }
        if self.split_closed {
            a.push("--split-closed".into());
        }
        if self.stl_ascii {
            a.push("--stl-ascii".into());
        }
        if self.edges {
            a.push("--edges".into());
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh_args(line: &[&str]) -> MeshArgs {
        let argv = ["bubblemesh", "mesh"].iter().chain(line);
        match Cli::try_parse_from(argv).expect("the line parses").command {
            Command::Mesh(m) => *m,
            _ => unreachable!(),
        }
    }

    /// A child given `child_args` meshes with the very options of its parent: every option
    /// set away from its default, on both sides of the process boundary.
    #[test]
    fn child_args_mesh_as_the_parent() {
        let parent = mesh_args(&[
            "-f",
            "obj",
            "--normals",
            "surface",
            "-t",
            "0.02",
            "--max-size",
            "7.5",
            "--min-size",
            "0.125",
            "--metric",
            "isotropic",
            "--gradation",
            "1.3",
            "--angle",
            "0.4",
            "--chord-rule",
            "edge",
            "--relative",
            "0.002",
            "--iterations",
            "45",
            "--min-angle",
            "12.5",
            "--flip-tensor",
            "average",
            "--relaxation",
            "dynamics",
            "--timeout",
            "30",
            "--max-triangles",
            "1000",
            "--svg",
            "pics",
            "--isolate",
            "x.step",
        ]);
        let files = [PathBuf::from("x.step")];
        let shape = |o: &BatchOptions| {
            format!(
                "{:?} {:?} {:?} {:?} {:?} {}",
                o.mesh, o.form, o.svg, o.timeout, o.max_triangles, o.options_hash
            )
        };
        // The output form's options, each away from its default, in the formats they are for.
        let gltf = mesh_args(&[
            "-f",
            "gltf",
            "--up",
            "z",
            "--units",
            "mm",
            "--primitives",
            "face",
            "--edges",
            "--instancing",
            "gpu",
            "--compress",
            "meshopt",
            "x.step",
        ]);
        let stl = mesh_args(&["-f", "stl", "--stl-ascii", "--split", "bodies", "x.step"]);
        // And the defaults: a bare child is the bare parent.
        let bare = mesh_args(&["x.step"]);
        for parent in [parent, gltf, stl, bare] {
            let mut line: Vec<String> = parent
                .child_args()
                .iter()
                .map(|a| a.to_string_lossy().into_owned())
                .collect();
            line.push("x.step".into());
            let refs: Vec<&str> = line.iter().map(String::as_str).collect();
            let child = mesh_args(&refs);
            let (p, c) = (
                parent.batch_options(&files, false).unwrap(),
                child.batch_options(&files, false).unwrap(),
            );
            assert_eq!(shape(&p), shape(&c));
        }
    }
}
