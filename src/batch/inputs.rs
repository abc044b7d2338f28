//! The files of a batch: inputs given on the command line or in a list file, directories
//! walked (sorted), each file with the key that names it independently of where the batch
//! runs (its path relative to the directory it was found under), and the stable split of a
//! file list into shards by that key (`--shard K/N`).

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// One input of a batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFile {
    /// The path to open, as given or as found.
    pub path: PathBuf,
    /// For a file found by walking a directory argument, its path below that directory (the
    /// output mirrors it under `-o DIR`); for a file named directly, None.
    pub below: Option<PathBuf>,
}

impl InputFile {
    /// A file named directly.
    pub fn named(path: impl Into<PathBuf>) -> InputFile {
        InputFile {
            path: path.into(),
            below: None,
        }
    }

    /// The shard key: the path below the walked directory, or the path as given, with `/`
    /// separators and no leading `./`, so every machine that is handed the same list (or the
    /// same directory, wherever it is mounted) computes the same key.
    pub fn key(&self) -> String {
        let p = self.below.as_deref().unwrap_or(&self.path);
        let parts: Vec<String> = p
            .components()
            .filter_map(|c| match c {
                std::path::Component::CurDir => None,
                // An absolute path's root: joined, the key starts with one `/`.
                std::path::Component::RootDir => Some(String::new()),
                c => Some(c.as_os_str().to_string_lossy().into_owned()),
            })
            .collect();
        parts.join("/")
    }
}

/// True when `p` is a file the batch reads (by extension: `.step`, `.stp`, `.json`).
fn is_model_file(p: &Path) -> bool {
    crate::io::InputFormat::of(p).is_some()
}

/// The inputs: each directory walked recursively (its model files sorted by path, each with
/// its path below the directory), each file as given.
pub fn expand(inputs: &[PathBuf]) -> Vec<InputFile> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut found = Vec::new();
            collect(p, &mut found);
            found.sort();
            out.extend(found.into_iter().map(|f| {
                let below = f.strip_prefix(p).ok().map(Path::to_path_buf);
                InputFile { path: f, below }
            }));
        } else {
            out.push(InputFile::named(p));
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
        } else if is_model_file(&p) {
            out.push(p);
        }
    }
}

/// The paths listed in `list` (`-`: standard input), one per line; blank lines and lines
/// starting with `#` are skipped. A listed directory is walked like one on the command line.
pub fn files_from(list: &Path) -> Result<Vec<PathBuf>, String> {
    let text = if list == Path::new("-") {
        std::io::read_to_string(std::io::stdin()).map_err(|e| format!("standard input: {e}"))?
    } else {
        std::fs::read_to_string(list).map_err(|e| format!("{}: {e}", list.display()))?
    };
    Ok(text
        .lines()
        .map(|l| l.trim_end_matches('\r'))
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(PathBuf::from)
        .collect())
}

/// Shard `index` (1-based) of `count`: the files whose key hashes to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1 to `count`.
    pub index: u64,
    /// How many shards the list is split into.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard takes K/N with 1 <= K <= N (shard K of N), not '{s}'");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = k.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The shard (1 to `count`) a key belongs to: the first eight bytes of the key's SHA-256,
    /// big-endian, modulo `count`, plus one. SHA-256 rather than a fast hash: the assignment
    /// must not change between versions, platforms or word sizes.
    pub fn of(key: &str, count: u64) -> u64 {
        let digest = Sha256::digest(key.as_bytes());
        let first = u64::from_be_bytes(digest[..8].try_into().expect("eight bytes"));
        first % count + 1
    }

    /// True when `file` is in this shard.
    pub fn contains(&self, file: &InputFile) -> bool {
        Shard::of(&file.key(), self.count) == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keys do not depend on how the directory was spelt, only on the path below it.
    #[test]
    fn keys_are_relative_to_the_walked_directory() {
        let f = InputFile {
            path: PathBuf::from("/mnt/a/corpus/sub/x.step"),
            below: Some(PathBuf::from("sub/x.step")),
        };
        assert_eq!(f.key(), "sub/x.step");
        assert_eq!(InputFile::named("./parts/y.stp").key(), "parts/y.stp");
        assert_eq!(InputFile::named("/mnt/a/x.step").key(), "/mnt/a/x.step");
    }

    /// Every key lands in exactly one shard, and the split is roughly even (a hash that put
    /// everything in one shard would fail this).
    #[test]
    fn shards_partition_a_list() {
        let keys: Vec<String> = (0..4000)
            .map(|i| format!("dir{}/part{i}.step", i % 7))
            .collect();
        let n = 5;
        let mut sizes = [0usize; 5];
        for k in &keys {
            let s = Shard::of(k, n);
            assert!((1..=n).contains(&s));
            let owners = (1..=n)
                .filter(|&i| Shard { index: i, count: n }.contains(&InputFile::named(k.as_str())))
                .count();
            assert_eq!(owners, 1, "{k}");
            sizes[(s - 1) as usize] += 1;
        }
        assert!(sizes.iter().all(|&c| (700..=900).contains(&c)), "{sizes:?}");
    }

    /// The assignment is fixed: machines of one run may run different builds. The values are
    /// Python's `int.from_bytes(hashlib.sha256(key).digest()[:8], 'big') % 1000 + 1`.
    #[test]
    fn shard_assignment_is_stable() {
        let got: Vec<u64> = ["a.step", "b.step", "sub/c.stp"]
            .iter()
            .map(|k| Shard::of(k, 1000))
            .collect();
        assert_eq!(got, vec![458, 871, 152]);
    }

    #[test]
    fn shard_syntax() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
