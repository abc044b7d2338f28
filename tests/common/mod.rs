//! Helpers shared by the end-to-end tests: run the real binary, read manifests.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

/// The shared corpus, when this checkout sits beside it.
pub fn corpus() -> Option<PathBuf> {
    let p = root().join("../shared/step-corpus");
    p.join("MANIFEST.tsv").exists().then_some(p)
}

pub fn bubblemesh(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bubblemesh"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// `bubblemesh info --json` on the inputs: (exit code, parsed reports, stderr).
pub fn info_json(inputs: &[&Path]) -> (i32, Vec<serde_json::Value>, String) {
    let mut args = vec!["info".to_string(), "--json".to_string()];
    args.extend(inputs.iter().map(|p| p.display().to_string()));
    let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let out = bubblemesh(&refs);
    let stdout = String::from_utf8(out.stdout).expect("utf-8 output");
    let reports: Vec<serde_json::Value> = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("info --json is not JSON ({e}): {stdout}"));
    (
        out.status.code().unwrap_or(-1),
        reports,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Rows of a tab-separated manifest, keyed by the `name` column.
pub fn read_tsv(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let text = std::fs::read_to_string(path).expect("manifest readable");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split('\t').collect();
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let row: HashMap<String, String> = header
                .iter()
                .zip(l.split('\t'))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
            (row["name"].clone(), row)
        })
        .collect()
}

pub const SURFACE_KINDS: [&str; 9] = [
    "plane",
    "cylinder",
    "cone",
    "sphere",
    "torus",
    "bspline",
    "revolution",
    "extrusion",
    "offset",
];
