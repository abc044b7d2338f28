//! Thin entry point: parse the command line, run the command, map the outcome to an exit code
//! (0 every file ok, 1 some file failed, 2 usage error, 3 some file degraded and none failed).

use bubblemesh::cli;

use bubblemesh::batch::FileStatus;
use bubblemesh::info::ReadStatus;
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    run(cli::Cli::parse())
}

/// Exit code of a usage error.
const USAGE: u8 = 2;

fn run(cli: cli::Cli) -> ExitCode {
    match cli.command {
        cli::Command::Info(args) => info(args),
        cli::Command::Metric(args) => metric(args),
        cli::Command::Mesh(args) => mesh(*args),
    }
    .unwrap_or_else(|usage| {
        eprintln!("error: {usage}");
        ExitCode::from(USAGE)
    })
}

/// `bubblemesh info`: a file that could not be read, or with faces that could not be built,
/// fails.
fn info(args: cli::InfoArgs) -> Result<ExitCode, String> {
    let files = paths(&prepare(&args.inputs)?.0);
    let reports = bubblemesh::info::info(&files, &args.inputs.read_options());
    Ok(finish(
        &reports,
        args.json,
        |r| r.to_text(),
        |r| (r.status == ReadStatus::Failed || !r.errors.is_empty()).then(|| r.errors.join("; ")),
    ))
}

/// `bubblemesh metric`: a file with a face whose metric fails, fails.
fn metric(args: cli::MetricArgs) -> Result<ExitCode, String> {
    let files = paths(&prepare(&args.inputs)?.0);
    let (opts, user) = args.sizing.resolve()?;
    let reports =
        bubblemesh::info::metric(&files, &opts, user.as_ref(), &args.inputs.read_options());
    Ok(finish(
        &reports,
        args.json,
        |r| r.to_text(),
        |r| (r.status != ReadStatus::Ok).then(|| r.errors.join("; ")),
    ))
}

/// Exit code of `mesh` when some file is degraded and none failed (0 with --allow-degraded).
const DEGRADED: u8 = 3;

/// `bubblemesh mesh`: exit 1 when some file failed, else 3 when some file is degraded.
fn mesh(args: cli::MeshArgs) -> Result<ExitCode, String> {
    let (files, batch) = prepare(&args.inputs)?;
    let opts = args.batch_options(&paths(&files), batch)?;
    interrupt_removes_temporaries();
    if let Some(report) = &args.isolated_child {
        return isolated_child(&files, &opts, report);
    }
    if opts.output_is_dir {
        if let Some(dir) = &opts.output {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
    }
    // Bars on a terminal only (not with --quiet, not when piped): over the files of a batch,
    // and over the faces of a large file (one file at a time only).
    use std::io::IsTerminal as _;
    let terminal = !args.quiet && std::io::stderr().is_terminal();
    let progress = Bars::new(terminal, files.len(), args.quiet, opts.jobs == 1);
    let reports = bubblemesh::batch::mesh_files(&files, &opts, &progress)?;
    progress.finish();
    if let Some(path) = &args.report {
        let text = bubblemesh::batch::reports_json(&reports);
        if let Err(e) = bubblemesh::export::write_atomic(path, |w| w.write_all(text.as_bytes())) {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(1));
        }
    }
    let any = |status| reports.iter().any(|r| r.status == status);
    Ok(if any(FileStatus::Failed) {
        ExitCode::from(1)
    } else if any(FileStatus::Degraded) && !args.allow_degraded {
        ExitCode::from(DEGRADED)
    } else {
        ExitCode::SUCCESS
    })
}

/// The child of `--isolate`: mesh the one input, write the report where the parent reads it,
/// exit 0 whatever became of the file (the report says).
fn isolated_child(
    files: &[bubblemesh::batch::InputFile],
    opts: &bubblemesh::batch::BatchOptions,
    report: &std::path::Path,
) -> Result<ExitCode, String> {
    if files.len() != 1 {
        return Err("--isolated-child takes exactly one input".into());
    }
    let quiet = |_: &bubblemesh::batch::MeshReport| {};
    let reports = bubblemesh::batch::mesh_files(files, opts, &quiet)?;
    let text = bubblemesh::batch::reports_json(&reports);
    bubblemesh::export::write_atomic(report, |w| w.write_all(text.as_bytes()))?;
    Ok(ExitCode::SUCCESS)
}

/// Thread count, then the input files (listed, directories walked, the shard taken).
fn prepare(inputs: &cli::Inputs) -> Result<(Vec<bubblemesh::batch::InputFile>, bool), String> {
    if let Some(n) = inputs.threads {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global();
    }
    inputs.files()
}

fn paths(files: &[bubblemesh::batch::InputFile]) -> Vec<PathBuf> {
    files.iter().map(|f| f.path.clone()).collect()
}

/// Prints the reports as JSON or text; exit 1 when any of them failed.
fn finish<R: serde::Serialize>(
    reports: &[R],
    json: bool,
    text: impl Fn(&R) -> String,
    failed: impl Fn(&R) -> Option<String>,
) -> ExitCode {
    if json {
        let json = serde_json::to_string_pretty(reports).expect("reports serialise");
        print_out(&format!("{json}\n"));
    } else {
        for r in reports {
            print_out(&text(r));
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

/// Writes to standard output; a reader that went away (`| head`) is no error: the meshes are
/// the work and go on being written, and the lines are merely not read.
fn print_out(text: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// On SIGINT, SIGTERM or SIGHUP: remove the output files being written (finished outputs
/// are complete; nothing partial is left) and exit with 130.
fn interrupt_removes_temporaries() {
    let installed = ctrlc::set_handler(|| {
        bubblemesh::batch::isolate::kill_children();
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
    /// A bar per large file: only when files run one at a time.
    face_bars: bool,
}

impl Bars {
    /// Files with at least this many faces get a bar of their own.
    const LARGE_FILE_FACES: usize = 100;

    fn new(terminal: bool, files: usize, quiet: bool, face_bars: bool) -> Bars {
        let multi = indicatif::MultiProgress::new();
        let files = (terminal && files > 1)
            .then(|| multi.add(Self::bar(files, "{bar:40} {pos}/{len} files {elapsed}")));
        Bars {
            multi,
            files,
            faces: std::sync::Mutex::new(None),
            terminal,
            quiet,
            face_bars,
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
        if self.terminal && self.face_bars && faces >= Self::LARGE_FILE_FACES {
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
                print_out(&r.to_text());
            }
            if r.status == FileStatus::Failed {
                if let Some(e) = &r.error {
                    eprintln!("error: {e}");
                }
            }
        });
    }
}
