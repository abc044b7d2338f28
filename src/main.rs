//! Thin entry point: parse the command line, run the command, map the outcome to an exit code
//! (0 every file ok, 1 some file failed, 2 usage error).

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn threads(n: Option<usize>) {
    if let Some(n) = n {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global();
    }
}

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match args.command {
        cli::Command::Metric {
            json,
            threads: t,
            sizing,
            inputs,
        } => {
            threads(t);
            let files = bubblemesh::info::expand_inputs(&inputs);
            if files.is_empty() {
                eprintln!("error: no .step, .stp or .json file among the inputs");
                return ExitCode::from(2);
            }
            let opts = bubblemesh::metric::MetricOptions {
                tolerance: sizing.tolerance,
                max_size: sizing.max_size.unwrap_or(f64::INFINITY),
                min_size: sizing.min_size.unwrap_or(0.0),
                gradation: sizing.gradation,
                rule: if sizing.chord_rule == "edge" {
                    bubblemesh::metric::ChordRule::Edge
                } else {
                    bubblemesh::metric::ChordRule::Face
                },
                ..bubblemesh::metric::MetricOptions::DEFAULT
            };
            let reports = match bubblemesh::info::metric(&files, &opts, &sizing.field) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&reports).expect("reports serialise")
                );
            } else {
                for r in &reports {
                    print!("{}", r.to_text());
                }
            }
            if reports.iter().any(|r| r.status != "ok") {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        cli::Command::Info {
            json,
            threads,
            inputs,
        } => {
            if let Some(n) = threads {
                let _ = rayon::ThreadPoolBuilder::new()
                    .num_threads(n.max(1))
                    .build_global();
            }
            let files = bubblemesh::info::expand_inputs(&inputs);
            if files.is_empty() {
                eprintln!("error: no .step, .stp or .json file among the inputs");
                return ExitCode::from(2);
            }
            let reports = bubblemesh::info::info(&files);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&reports).expect("reports serialise")
                );
            } else {
                for r in &reports {
                    print!("{}", r.to_text());
                }
            }
            // A file that could not be read, or with faces that could not be built, fails.
            let mut failed = false;
            for r in &reports {
                if r.status == "failed" || !r.errors.is_empty() {
                    failed = true;
                    if json {
                        eprintln!("error: {}", r.errors.join("; "));
                    }
                }
            }
            if failed {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}
