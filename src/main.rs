//! Thin entry point: parse the command line, run the command, map the outcome to an exit code
//! (0 every file ok, 1 some file failed, 2 usage error).

mod cli;

use bubblemesh::metric::{ChordRule, MetricOptions};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Thread count, then the input files (directories expanded); None (after a message) when no
/// input file is left.
fn prepare(threads: Option<usize>, inputs: &[PathBuf]) -> Option<Vec<PathBuf>> {
    if let Some(n) = threads {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global();
    }
    let files = bubblemesh::info::expand_inputs(inputs);
    if files.is_empty() {
        eprintln!("error: no .step, .stp or .json file among the inputs");
        return None;
    }
    Some(files)
}

/// Prints the reports as JSON or text; exit 1 when any of them failed.
fn finish<R: serde::Serialize>(
    reports: &[R],
    json: bool,
    text: impl Fn(&R) -> String,
    failed: impl Fn(&R) -> Option<String>,
) -> ExitCode {
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(reports).expect("reports serialise")
        );
    } else {
        for r in reports {
            print!("{}", text(r));
        }
    }
    let mut any = false;
    for r in reports {
        if let Some(why) = failed(r) {
            any = true;
            if json && !why.is_empty() {
                eprintln!("error: {why}");
            }
        }
    }
    if any {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

fn metric_options(sizing: &cli::SizingArgs) -> MetricOptions {
    MetricOptions {
        tolerance: sizing.tolerance,
        max_size: sizing.max_size.unwrap_or(f64::INFINITY),
        min_size: sizing.min_size.unwrap_or(0.0),
        gradation: sizing.gradation,
        angle: sizing.angle.unwrap_or(f64::INFINITY),
        rule: if sizing.chord_rule == "edge" {
            ChordRule::Edge
        } else {
            ChordRule::Face
        },
        ..MetricOptions::DEFAULT
    }
}

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match args.command {
        cli::Command::Info {
            json,
            threads,
            inputs,
        } => {
            let Some(files) = prepare(threads, &inputs) else {
                return ExitCode::from(2);
            };
            let reports = bubblemesh::info::info(&files);
            // A file that could not be read, or with faces that could not be built, fails.
            finish(
                &reports,
                json,
                |r| r.to_text(),
                |r| (r.status == "failed" || !r.errors.is_empty()).then(|| r.errors.join("; ")),
            )
        }
        cli::Command::Metric {
            json,
            threads,
            sizing,
            inputs,
        } => {
            let Some(files) = prepare(threads, &inputs) else {
                return ExitCode::from(2);
            };
            let opts = metric_options(&sizing);
            match bubblemesh::info::metric(&files, &opts, &sizing.field) {
                Ok(reports) => finish(
                    &reports,
                    json,
                    |r| r.to_text(),
                    |r| (r.status != "ok").then(|| r.errors.join("; ")),
                ),
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        cli::Command::Mesh {
            output,
            format,
            normals,
            sizing,
            relative,
            iterations,
            flip_tensor,
            threads,
            timeout,
            max_triangles,
            report,
            svg,
            quiet,
            inputs,
        } => {
            let Some(files) = prepare(threads, &inputs) else {
                return ExitCode::from(2);
            };
            if let Some(path) = report
                .as_deref()
                .filter(|r| bubblemesh::batch::is_input(r, &files))
            {
                eprintln!(
                    "error: the report {} would overwrite an input",
                    path.display()
                );
                return ExitCode::from(2);
            }
            let timeout = match timeout {
                None => None,
                Some(s) if s > 0.0 && s.is_finite() => Some(std::time::Duration::from_secs_f64(s)),
                Some(s) => {
                    eprintln!("error: --timeout must be a positive number of seconds, got {s}");
                    return ExitCode::from(2);
                }
            };
            interrupt_removes_temporaries();
            let (metric, user) =
                match bubblemesh::info::resolve_field(&metric_options(&sizing), &sizing.field) {
                    Ok(x) => x,
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(2);
                    }
                };
            let format = match bubblemesh::batch::Format::choose(
                format.as_deref(),
                output.as_deref().filter(|_| files.len() == 1),
            ) {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let normals = match normals.as_deref() {
                Some(n) => n == "surface",
                None => format != bubblemesh::batch::Format::Obj,
            };
            if let Some(f) = relative {
                if !(f > 0.0 && f < 1.0) {
                    eprintln!("error: --relative must be in (0, 1), got {f}");
                    return ExitCode::from(2);
                }
            }
            let mut mesh = bubblemesh::mesh::tessellate::MeshOptions {
                metric,
                ..bubblemesh::mesh::tessellate::MeshOptions::DEFAULT
            };
            if let Some(n) = iterations {
                mesh.faces.max_iterations = n;
            }
            if flip_tensor == "average" {
                mesh.faces.flip_tensor = bubblemesh::mesh::delaunay::FlipTensor::Average;
            }
            mesh.relative = relative;
            if files.len() > 1 {
                if let Some(dir) = &output {
                    if let Err(e) = std::fs::create_dir_all(dir) {
                        eprintln!("error: {}: {e}", dir.display());
                        return ExitCode::from(2);
                    }
                }
            }
            let opts = bubblemesh::batch::BatchOptions {
                mesh,
                user,
                format,
                normals,
                output,
                svg,
                timeout,
                max_triangles: (max_triangles > 0).then_some(max_triangles),
            };
            // Bars on a terminal only (not with --quiet, not when piped): over the files of
            // a batch, and over the faces of a large file.
            use std::io::IsTerminal as _;
            let progress = Bars::new(
                !quiet && std::io::stderr().is_terminal(),
                files.len(),
                quiet,
            );
            let reports = bubblemesh::batch::mesh_files(&files, &opts, &progress);
            progress.finish();
            if let Some(path) = report {
                let text = serde_json::to_string_pretty(&reports).expect("reports serialise");
                if let Err(e) =
                    bubblemesh::export::write_atomic(&path, |w| w.write_all(text.as_bytes()))
                {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
            }
            if reports.iter().any(|r| r.status == "failed") {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP: remove the output files being written (finished outputs
/// are complete; nothing partial is left) and exit with 130.
fn interrupt_removes_temporaries() {
    let installed = ctrlc::set_handler(|| {
        let n = bubblemesh::export::remove_temporaries();
        eprintln!("\ninterrupted: {n} unfinished output file(s) removed");
        std::process::exit(130);
    });
    if let Err(e) = installed {
        eprintln!(
            "warning: cannot handle interrupts ({e}); an interrupted run may leave temporary files"
        );
    }
}

/// The mesh command's progress: a line per finished file, and indicatif bars on a terminal.
struct Bars {
    multi: indicatif::MultiProgress,
    files: Option<indicatif::ProgressBar>,
    faces: std::sync::Mutex<Option<indicatif::ProgressBar>>,
    terminal: bool,
    quiet: bool,
}

impl Bars {
    /// Files with at least this many faces get a bar of their own.
    const LARGE_FILE_FACES: usize = 100;

    fn new(terminal: bool, files: usize, quiet: bool) -> Bars {
        let multi = indicatif::MultiProgress::new();
        let files = (terminal && files > 1)
            .then(|| multi.add(Self::bar(files, "{bar:40} {pos}/{len} files {elapsed}")));
        Bars {
            multi,
            files,
            faces: std::sync::Mutex::new(None),
            terminal,
            quiet,
        }
    }

    fn bar(len: usize, template: &str) -> indicatif::ProgressBar {
        let b = indicatif::ProgressBar::new(len as u64);
        b.set_style(indicatif::ProgressStyle::with_template(template).expect("a valid template"));
        b
    }

    fn finish(&self) {
        if let Some(b) = &self.files {
            b.finish_and_clear();
        }
    }
}

impl bubblemesh::batch::Progress for Bars {
    fn faces_started(&self, input: &std::path::Path, faces: usize) {
        if self.terminal && faces >= Self::LARGE_FILE_FACES {
            let name = input.file_name().unwrap_or_default().to_string_lossy();
            let template = format!("{{bar:40}} {{pos}}/{{len}} faces of {name} {{elapsed}}");
            let bar = self.multi.add(Self::bar(faces, &template));
            *self.faces.lock().expect("bar lock") = Some(bar);
        }
    }

    fn face_done(&self) {
        if let Some(b) = &*self.faces.lock().expect("bar lock") {
            b.inc(1);
        }
    }

    fn file_done(&self, r: &bubblemesh::batch::MeshReport) {
        if let Some(b) = self.faces.lock().expect("bar lock").take() {
            b.finish_and_clear();
            self.multi.remove(&b);
        }
        if let Some(b) = &self.files {
            b.inc(1);
        }
        // Above the files bar while it shows, so the lines do not tear it.
        self.multi.suspend(|| {
            if !self.quiet {
                print!("{}", r.to_text());
            }
            if r.status == "failed" {
                if let Some(e) = &r.error {
                    eprintln!("error: {e}");
                }
            }
        });
    }
}
