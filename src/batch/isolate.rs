//! Crash isolation (`--isolate`): each file is meshed by a child process of bubblemesh itself,
//! watched from outside. A hang past `--timeout`, a resident set past `--max-memory`, an abort,
//! a signal or an exit without a report fails that file with its class, and the batch goes on.
//!
//! The child is `bubblemesh mesh OPTIONS --threads T --isolated-child REPORT -o OUT -- INPUT`;
//! it writes its report (the same JSON as `--report`) to REPORT and exits 0 whatever became of
//! the file. The parent polls the child every few milliseconds (its resident set from
//! `/proc/PID/status`) and reaps it with `wait4`, which also gives its peak memory.

use super::{ErrorClass, MeshReport};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How children are run.
#[derive(Debug, Clone)]
pub struct Isolation {
    /// The bubblemesh executable.
    pub program: PathBuf,
    /// The child's `mesh` options that shape the output (sizing, format, limits).
    pub args: Vec<OsString>,
    /// Kill a child whose resident set exceeds this many bytes.
    pub max_memory: Option<u64>,
}

/// Extra time past `--timeout` before the parent kills a child: the child's own check stops
/// it with a clearer message when it can.
fn grace(timeout: Duration) -> Duration {
    Duration::from_secs(2) + timeout / 10
}

/// How often the parent looks at a running child.
const POLL: Duration = Duration::from_millis(10);

/// A name for the child's report and error files, unique within this process.
fn scratch(ext: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("bubblemesh-child-{}-{n}.{ext}", std::process::id()))
}

/// Meshes `input` into `output` in a child process and returns its report, or the report of
/// its failure.
pub fn mesh_isolated(
    iso: &Isolation,
    input: &Path,
    output: &Path,
    threads: usize,
    timeout: Option<Duration>,
    tolerance: f64,
) -> MeshReport {
    let report_path = scratch("json");
    let stderr_path = scratch("err");
    let report = run_child(
        iso,
        input,
        output,
        threads,
        timeout,
        &report_path,
        &stderr_path,
    )
    .unwrap_or_else(|(class, why)| {
        let mut r = MeshReport::failed(input, tolerance, class, why);
        r.isolated = true;
        r
    });
    let _ = std::fs::remove_file(&report_path);
    let _ = std::fs::remove_file(&stderr_path);
    report
}

#[cfg(not(unix))]
fn run_child(
    _: &Isolation,
    input: &Path,
    _: &Path,
    _: usize,
    _: Option<Duration>,
    _: &Path,
    _: &Path,
) -> Result<MeshReport, (ErrorClass, String)> {
    Err((
        ErrorClass::Crash,
        format!("{}: --isolate needs a Unix system", input.display()),
    ))
}

/// Why the parent stopped a child.
#[cfg(unix)]
enum Killed {
    Timeout(Duration),
    Memory(u64),
}

#[cfg(unix)]
fn run_child(
    iso: &Isolation,
    input: &Path,
    output: &Path,
    threads: usize,
    timeout: Option<Duration>,
    report_path: &Path,
    stderr_path: &Path,
) -> Result<MeshReport, (ErrorClass, String)> {
    use std::process::{Command, Stdio};
    let name = input.display();
    let crash = |why: String| (ErrorClass::Crash, format!("{name}: {why}"));
    let stderr = std::fs::File::create(stderr_path)
        .map_err(|e| crash(format!("{}: {e}", stderr_path.display())))?;
    let mut cmd = Command::new(&iso.program);
    cmd.arg("mesh")
        .args(&iso.args)
        .arg("--threads")
        .arg(threads.to_string())
        .arg("--isolated-child")
        .arg(report_path)
        .arg("-o")
        .arg(output)
        .arg("--")
        .arg(input)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(stderr));
    let mut child = cmd
        .spawn()
        .map_err(|e| crash(format!("cannot start {}: {e}", iso.program.display())))?;
    let pid = child.id();
    let _running = Running::register(pid);
    let start = Instant::now();
    let mut killed = None;
    let (status, peak) = loop {
        if let Some(done) = reap(pid, false) {
            break done;
        }
        if let Some(t) = timeout.filter(|&t| start.elapsed() > t + grace(t)) {
            killed = Some(Killed::Timeout(t));
        } else if let Some(cap) = iso.max_memory {
            if let Some(rss) = super::memory::resident(pid).filter(|&r| r > cap) {
                killed = Some(Killed::Memory(rss));
            }
        }
        if killed.is_some() {
            let _ = child.kill();
            break reap(pid, true).unwrap_or((-1, 0));
        }
        std::thread::sleep(POLL);
    };
    if let Some(k) = killed {
        // The child's temporary output, cut short: it never renames it, and no signal
        // handler of its own ran to remove it.
        let _ = std::fs::remove_file(crate::export::temporary_path(output, pid));
        return Err(match k {
            Killed::Timeout(t) => (
                ErrorClass::Timeout,
                format!(
                    "{name}: still running after {:.1} s (--timeout {}), killed (--isolate); nothing written",
                    start.elapsed().as_secs_f64(),
                    t.as_secs_f64()
                ),
            ),
            Killed::Memory(rss) => (
                ErrorClass::OutOfMemory,
                format!(
                    "{name}: resident memory {} MiB passed --max-memory {} MiB, killed (--isolate); nothing written",
                    rss >> 20,
                    iso.max_memory.unwrap_or(0) >> 20
                ),
            ),
        });
    }
    let last_words = || {
        let text = std::fs::read_to_string(stderr_path).unwrap_or_default();
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        let tail = lines[lines.len().saturating_sub(3)..].join(" / ");
        if tail.is_empty() {
            String::new()
        } else {
            format!(" (it said: {tail})")
        }
    };
    if libc::WIFSIGNALED(status) {
        let _ = std::fs::remove_file(crate::export::temporary_path(output, pid));
        let sig = libc::WTERMSIG(status);
        let hint = if sig == libc::SIGKILL {
            ", by the system's out-of-memory killer or by hand"
        } else {
            ""
        };
        return Err(crash(format!(
            "the isolated process was killed by signal {sig} ({}{hint}){}; nothing written",
            signal_name(sig),
            last_words()
        )));
    }
    let code = libc::WEXITSTATUS(status);
    let text = std::fs::read_to_string(report_path).unwrap_or_default();
    let parsed: Option<Vec<MeshReport>> = serde_json::from_str(&text).ok();
    match parsed {
        Some(mut list) if code == 0 && list.len() == 1 => {
            let mut r = list.remove(0);
            r.isolated = true;
            r.peak_memory_bytes = Some(peak);
            r.peak_memory_scope = Some("file".into());
            // The report's own text, whole (the parent reads back only its summary fields).
            r.raw_json = super::one_report_json(&text);
            Ok(r)
        }
        _ => Err(crash(format!(
            "the isolated process exited with code {code} without a report{}; nothing written",
            last_words()
        ))),
    }
}

/// Children running now, so an interrupted batch can stop them ([`kill_children`]).
static RUNNING: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());

/// A child's place in [`RUNNING`], given up when it is reaped.
struct Running(u32);

impl Running {
    fn register(pid: u32) -> Running {
        RUNNING.lock().unwrap_or_else(|p| p.into_inner()).push(pid);
        Running(pid)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        RUNNING
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .retain(|&p| p != self.0);
    }
}

/// Sends SIGTERM to every running child (each removes its own temporary output on it).
pub fn kill_children() {
    #[cfg(unix)]
    for &pid in RUNNING.lock().unwrap_or_else(|p| p.into_inner()).iter() {
        // SAFETY: kill has no memory effects; a pid already reaped is not in the list.
        unsafe {
            libc::kill(pid as libc::pid_t, libc::SIGTERM);
        }
    }
}

/// Waits for `pid` (blocking or not): its wait status and peak resident set in bytes.
#[cfg(unix)]
fn reap(pid: u32, block: bool) -> Option<(i32, u64)> {
    let mut status = 0;
    // SAFETY: wait4 writes only the two out-parameters, both valid for the call.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let flags = if block { 0 } else { libc::WNOHANG };
    loop {
        let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, flags, &mut usage) };
        if r == pid as libc::pid_t {
            // ru_maxrss is in KiB on Linux.
            return Some((status, usage.ru_maxrss.max(0) as u64 * 1024));
        }
        if r == -1 && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
            continue;
        }
        return None;
    }
}

#[cfg(unix)]
fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGABRT => "SIGABRT, an abort",
        libc::SIGSEGV => "SIGSEGV, a segmentation fault",
        libc::SIGBUS => "SIGBUS",
        libc::SIGILL => "SIGILL",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
