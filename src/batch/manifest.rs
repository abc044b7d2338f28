//! The batch manifest (`--manifest FILE.jsonl`): one JSON line per input, appended and flushed
//! as each file finishes, so a run that is killed leaves a valid record of what it finished;
//! and `--resume`, which skips the inputs that line says are done.
//!
//! A line is done (skipped on resume) when its input's size and SHA-256, the hash of the
//! options that shape the output, and every recorded output's SHA-256 still match. A failed
//! file is never done: a timeout or a crash need not recur.

use super::{FileStatus, MeshReport};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Mutex;

/// One line of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// The input as given (or as found under a walked directory).
    pub input: String,
    /// The shard key: its path below the walked directory, or as given.
    pub key: String,
    /// Its size, bytes.
    pub size: u64,
    /// Its SHA-256, hex.
    pub sha256: String,
    /// The SHA-256 of the options that shape the output, and of bubblemesh's version.
    pub options: String,
    /// ok, degraded or failed.
    pub status: FileStatus,
    /// What kind of failure or degradation (see [`super::ErrorClass`]).
    pub error_class: Option<super::ErrorClass>,
    /// The message, as the report gives it.
    pub error: Option<String>,
    /// Seconds per stage, and in all.
    pub seconds: StageTimes,
    /// The peak resident memory while the file was meshed, bytes, where measured.
    pub peak_memory_bytes: Option<u64>,
    /// `file` (the peak of this file alone: an isolated child, or one file at a time) or
    /// `process` (of the whole batch so far: files ran side by side in one process).
    pub peak_memory_scope: Option<String>,
    /// Triangles over all bodies.
    pub triangles: usize,
    /// As the report's `watertight`.
    pub watertight: bool,
    /// As the report's `chord_ratio`: at most 1 when every face is within its tolerance.
    pub chord_ratio: f64,
    /// The files written, each with its SHA-256.
    pub outputs: Vec<OutputFile>,
    /// Run in a child process (`--isolate`).
    pub isolated: bool,
}

/// Seconds per stage of one file.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimes {
    /// Reading the file into a model.
    pub read: f64,
    /// The metric stage.
    pub metric: f64,
    /// The edge stage.
    pub edges: f64,
    /// The conforming stage.
    pub conforming: f64,
    /// The face stage.
    pub faces: f64,
    /// Assembly.
    pub assembly: f64,
    /// Writing the output.
    pub export: f64,
    /// All of them.
    pub total: f64,
}

/// A written file and its hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputFile {
    /// As written (relative to the working directory, if the output was).
    pub path: String,
    /// Its SHA-256, hex.
    pub sha256: String,
}

/// The size and SHA-256 (hex) of a file.
pub fn hash_file(path: &Path) -> std::io::Result<(u64, String)> {
    let mut f = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut size = 0u64;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        size += n as u64;
        hasher.update(&buf[..n]);
    }
    Ok((size, hex(&hasher.finalize())))
}

/// The SHA-256 (hex) of bytes.
pub fn hash_bytes(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The SHA-256 (hex) of a text.
pub fn hash_text(text: &str) -> String {
    hash_bytes(text.as_bytes())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl ManifestEntry {
    /// The line for a finished file.
    pub fn of(
        report: &MeshReport,
        key: String,
        input_hash: &(u64, String),
        options: &str,
    ) -> ManifestEntry {
        let s = &report.seconds;
        let outputs = report
            .outputs
            .iter()
            .filter(|_| report.status != FileStatus::Failed)
            .map(|p| OutputFile {
                path: p.clone(),
                sha256: hash_file(Path::new(p)).map(|h| h.1).unwrap_or_default(),
            })
            .collect();
        ManifestEntry {
            input: report.input.clone(),
            key,
            size: input_hash.0,
            sha256: input_hash.1.clone(),
            options: options.to_string(),
            status: report.status,
            error_class: report.error_class,
            error: report.error.clone(),
            seconds: StageTimes {
                read: s.read,
                metric: s.stages.metric,
                edges: s.stages.edges,
                conforming: s.stages.conforming,
                faces: s.stages.faces,
                assembly: s.assembly,
                export: s.export,
                total: s.total(),
            },
            peak_memory_bytes: report.peak_memory_bytes,
            peak_memory_scope: report.peak_memory_scope.clone(),
            triangles: report.triangles,
            watertight: report.watertight,
            chord_ratio: report.chord_ratio,
            outputs,
            isolated: report.isolated,
        }
    }

    /// True when this line says `input` (of this size and hash) was meshed with these options
    /// and its outputs are still the files it wrote.
    pub fn is_done(&self, input_hash: &(u64, String), options: &str) -> bool {
        self.status != FileStatus::Failed
            && self.size == input_hash.0
            && self.sha256 == input_hash.1
            && self.options == options
            && !self.outputs.is_empty()
            && self
                .outputs
                .iter()
                .all(|o| hash_file(Path::new(&o.path)).is_ok_and(|(_, h)| h == o.sha256))
    }
}

/// An open manifest, appended to line by line from any worker.
#[derive(Debug)]
pub struct Manifest {
    file: Mutex<std::fs::File>,
    path: std::path::PathBuf,
}

impl Manifest {
    /// Opens (or creates) the manifest for appending. A last line cut short by a killed run
    /// is ended first, so the next line starts on its own.
    pub fn open(path: &Path) -> Result<Manifest, String> {
        let named = |e: std::io::Error| format!("{}: {e}", path.display());
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(named)?;
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .read(true)
            .open(path)
            .map_err(named)?;
        let len = file.metadata().map_err(named)?.len();
        if len > 0 {
            use std::io::{Seek, SeekFrom};
            let mut last = [0u8; 1];
            file.seek(SeekFrom::Start(len - 1)).map_err(named)?;
            file.read_exact(&mut last).map_err(named)?;
            if last[0] != b'\n' {
                file.write_all(b"\n").map_err(named)?;
            }
        }
        Ok(Manifest {
            file: Mutex::new(file),
            path: path.to_path_buf(),
        })
    }

    /// Appends one line and flushes it to the file.
    pub fn append(&self, entry: &ManifestEntry) -> Result<(), String> {
        let mut line = serde_json::to_string(entry).expect("a manifest line serialises");
        line.push('\n');
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        // One write per line: with O_APPEND, lines of processes sharing the file stay whole.
        f.write_all(line.as_bytes())
            .and_then(|_| f.flush())
            .map_err(|e| format!("{}: {e}", self.path.display()))
    }
}

/// The lines of a manifest by input, the last line of each input winning; lines that do not
/// parse (a line cut short by a killed run) are skipped. A missing file is an empty manifest.
pub fn load(path: &Path) -> Result<HashMap<String, ManifestEntry>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(HashMap::new()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str::<ManifestEntry>(l).ok())
        .map(|e| (e.input.clone(), e))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(input: &str, output: &Path, sha: &str) -> ManifestEntry {
        ManifestEntry {
            input: input.into(),
            key: input.into(),
            size: 3,
            sha256: "abc".into(),
            options: "opts".into(),
            status: FileStatus::Ok,
            error_class: None,
            error: None,
            seconds: StageTimes::default(),
            peak_memory_bytes: None,
            peak_memory_scope: None,
            triangles: 12,
            watertight: true,
            chord_ratio: 0.5,
            outputs: vec![OutputFile {
                path: output.display().to_string(),
                sha256: sha.into(),
            }],
            isolated: false,
        }
    }

    /// A manifest whose last line was cut short still loads; the next append starts on a
    /// new line; the last line of an input wins; done-ness follows every hash.
    #[test]
    fn cut_lines_are_skipped_and_hashes_decide() {
        let dir = std::env::temp_dir().join(format!("bubblemesh-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("a.glb");
        std::fs::write(&out, b"mesh").unwrap();
        let out_hash = hash_file(&out).unwrap().1;
        assert_eq!(out_hash, hash_text("mesh"));
        let path = dir.join("m.jsonl");
        let first = serde_json::to_string(&entry("a.step", &out, "stale")).unwrap();
        let second = serde_json::to_string(&entry("a.step", &out, &out_hash)).unwrap();
        std::fs::write(&path, format!("{first}\n{}", &second[..second.len() / 2])).unwrap();
        assert_eq!(load(&path).unwrap()["a.step"].outputs[0].sha256, "stale");
        let m = Manifest::open(&path).unwrap();
        m.append(&entry("a.step", &out, &out_hash)).unwrap();
        drop(m);
        let loaded = load(&path).unwrap();
        let e = &loaded["a.step"];
        let input = (3, "abc".to_string());
        assert!(e.is_done(&input, "opts"));
        assert!(!e.is_done(&input, "other options"));
        assert!(!e.is_done(&(3, "changed input".into()), "opts"));
        std::fs::write(&out, b"edited").unwrap();
        assert!(!e.is_done(&input, "opts"), "an output changed since");
        std::fs::remove_file(&out).unwrap();
        assert!(!e.is_done(&input, "opts"), "an output removed since");
        assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// SHA-256 against the standard's test vector ("abc", FIPS 180-2).
    #[test]
    fn sha256_matches_the_standard() {
        assert_eq!(
            hash_text("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
