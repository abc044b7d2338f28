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
}
