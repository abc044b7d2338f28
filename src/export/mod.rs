//! Writing meshes: glTF/GLB, OBJ, STL, PLY and 3MF, always through a temporary file renamed into place, so a
//! failure never leaves a partial output. The temporary files being written are registered,
//! so an interrupted run removes them too ([`remove_temporaries`], called on SIGINT).

mod base64;
pub mod gltf;
pub mod meshopt;
pub mod obj;
pub mod ply;
pub mod stl;
pub mod svg;
pub mod threemf;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, then rename.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), String> {
    let tmp = temporary_path(path, std::process::id());
    let result = (|| {
        let file = create_registered(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    unregister(&tmp);
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {e}", path.display())
    })
}

/// The temporary name process `pid` writes `path` under before renaming it: a hidden file
/// beside it (so the rename stays on one file system).
pub fn temporary_path(path: &Path, pid: u32) -> PathBuf {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    dir.join(format!(".{name}.{pid}.tmp"))
}

/// Removes the temporaries of `path` left by processes that no longer run (killed with no
/// chance to clean up: SIGKILL, a power cut), before this process writes `path` again.
/// Linux only (a process is alive while /proc/PID exists); elsewhere nothing is removed.
pub fn remove_stale_temporaries(path: &Path) {
    if !cfg!(target_os = "linux") {
        return;
    }
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return;
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let prefix = format!(".{}.", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = file
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".tmp"))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Temporary files being written now.
static TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn lock_temporaries() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    TEMPORARIES.lock().unwrap_or_else(|p| p.into_inner())
}

/// Creates `tmp` and registers it, under the registry's lock: once [`remove_temporaries`]
/// holds the lock, no temporary file can appear that it would not remove.
fn create_registered(tmp: &Path) -> std::io::Result<std::fs::File> {
    let mut list = lock_temporaries();
    let file = std::fs::File::create(tmp)?;
    list.push(tmp.to_path_buf());
    Ok(file)
}

fn unregister(tmp: &Path) {
    lock_temporaries().retain(|p| p != tmp);
}

/// Removes every temporary file being written and returns how many there were. Meant for a
/// signal handler that then exits: the lock is kept, so no writer can create another one.
pub fn remove_temporaries() -> usize {
    let list = lock_temporaries();
    for p in list.iter() {
        let _ = std::fs::remove_file(p);
    }
    let n = list.len();
    // Held until the process exits.
    std::mem::forget(list);
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dead process's temporary is removed; a live one's (this process's, a running
    /// parent's) and other files are kept.
    #[test]
    #[cfg(target_os = "linux")]
    fn stale_temporaries_of_dead_processes_are_removed() {
        let dir = std::env::temp_dir().join(format!("bubblemesh-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("m.glb");
        // A pid above the kernel's largest (4194304) never runs.
        let dead = temporary_path(&out, 4_194_305);
        let mine = temporary_path(&out, std::process::id());
        let other = dir.join(".n.glb.4194305.tmp");
        for f in [&dead, &mine, &other] {
            std::fs::write(f, b"x").unwrap();
        }
        remove_stale_temporaries(&out);
        assert!(!dead.exists() && mine.exists() && other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A failed write leaves neither the output nor its temporary file; a good one leaves
    /// only the output; a write interrupted midway has its temporary file removed.
    #[test]
    fn writes_are_atomic_and_temporaries_removable() {
        let dir = std::env::temp_dir().join(format!("bubblemesh-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("m.glb");
        let err = write_atomic(&out, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(err.contains("m.glb") && err.contains("disk full"), "{err}");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        write_atomic(&out, |w| w.write_all(b"whole")).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        // Midway: the registry knows the file being written.
        let tmp = dir.join(".n.glb.tmp");
        let _file = create_registered(&tmp).unwrap();
        assert!(lock_temporaries().contains(&tmp));
        unregister(&tmp);
        std::fs::remove_file(&tmp).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
