//! Dataset-scale batches through the real binary: the manifest, resume after a killed run,
//! shards, lists of files, several files at once, and crash isolation (provoked through the
//! debug-only hook, so those tests run in debug builds: `cargo test`).

mod common;

use common::{fixture, root};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bubblemesh-batch-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small tree of models: fixtures copied under `dir/models`, some in a subdirectory, with
/// the names given (so the debug hook can pick them out by name).
fn models(dir: &Path, names: &[(&str, &str)]) -> PathBuf {
    let m = dir.join("models");
    for (name, source) in names {
        let to = m.join(name);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(fixture(source), &to).unwrap();
    }
    m
}

fn manifest(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every manifest line is JSON"))
        .collect()
}

fn sha256(path: &Path) -> String {
    use sha2::Digest;
    let bytes = std::fs::read(path).unwrap();
    sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bubblemesh"))
}

const FIVE: [(&str, &str); 5] = [
    ("plate.step", "holed_plate.step"),
    ("round/torus.step", "torus.step"),
    ("round/sphere.step", "sphere.step"),
    ("cone.step", "cone.step"),
    ("box.step", "fillet_box.step"),
];

/// Every line names its input with its size and hash, the options hash, the status and class,
/// the stages' seconds, the peak memory of this file alone (one file at a time), and its
/// outputs with their hashes, which are the files' own. A garbage file's line says `read`.
#[test]
fn manifest_records_each_file_with_its_hashes() {
    let dir = scratch("manifest");
    let m = models(&dir, &FIVE[..3]);
    std::fs::write(m.join("garbage.step"), b"ISO-10303-21;\nnot a step file\n").unwrap();
    let out = bin()
        .args(["mesh", "-t", "0.2", "-q", "--manifest"])
        .arg(dir.join("m.jsonl"))
        .arg("-o")
        .arg(dir.join("out"))
        .arg(&m)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "the garbage file fails the batch"
    );
    let lines = manifest(&dir.join("m.jsonl"));
    assert_eq!(lines.len(), 4);
    let by_key: BTreeMap<&str, &Value> = lines
        .iter()
        .map(|l| (l["key"].as_str().unwrap(), l))
        .collect();
    let keys: Vec<&str> = by_key.keys().copied().collect();
    assert_eq!(
        keys,
        [
            "garbage.step",
            "plate.step",
            "round/sphere.step",
            "round/torus.step"
        ]
    );
    let bad = by_key["garbage.step"];
    assert_eq!(bad["status"], "failed");
    assert_eq!(bad["error_class"], "read");
    assert!(bad["outputs"].as_array().unwrap().is_empty());
    let options = &lines[0]["options"];
    for key in ["plate.step", "round/sphere.step", "round/torus.step"] {
        let l = by_key[key];
        assert_eq!(l["status"], "ok", "{l}");
        assert_eq!(&l["options"], options, "one options hash for the batch");
        let input = Path::new(l["input"].as_str().unwrap());
        assert_eq!(l["sha256"], sha256(input));
        assert_eq!(l["size"], std::fs::metadata(input).unwrap().len());
        let outputs = l["outputs"].as_array().unwrap();
        assert_eq!(outputs.len(), 1);
        let written = Path::new(outputs[0]["path"].as_str().unwrap());
        // The output mirrors the input's place below the walked directory.
        assert!(
            written.ends_with(Path::new(key).with_extension("glb")),
            "{written:?}"
        );
        assert_eq!(outputs[0]["sha256"], sha256(written));
        assert!(l["triangles"].as_u64().unwrap() > 0 && l["watertight"] == true);
        let s = &l["seconds"];
        assert!(s["total"].as_f64().unwrap() >= s["faces"].as_f64().unwrap());
        assert_eq!(l["peak_memory_scope"], "file");
        assert!(l["peak_memory_bytes"].as_u64().unwrap() > 1 << 20);
    }
    // Another tolerance is other options.
    let again = bin()
        .args(["mesh", "-t", "0.3", "-q", "--manifest"])
        .arg(dir.join("m2.jsonl"))
        .arg("-o")
        .arg(dir.join("out2"))
        .arg(m.join("plate.step"))
        .output()
        .unwrap();
    assert!(again.status.success());
    assert_ne!(&manifest(&dir.join("m2.jsonl"))[0]["options"], options);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The file system identity of a file: a rewrite (write to a temporary, rename) changes it.
#[cfg(debug_assertions)]
fn identity(p: &Path) -> (u64, std::time::SystemTime) {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(p).unwrap();
    (m.ino(), m.modified().unwrap())
}

/// A run killed in the middle of its third file, then `--resume`: the two finished files are
/// skipped (their outputs not rewritten), the rest meshed, each output written exactly once,
/// one manifest line per file. Then a changed input and a removed output run again, and
/// other options mesh everything again.
#[test]
#[cfg(debug_assertions)]
fn resume_after_a_killed_run_writes_each_output_once() {
    let dir = scratch("resume");
    let m = models(&dir, &FIVE);
    let (out, man) = (dir.join("out"), dir.join("m.jsonl"));
    let run = |extra: &[&str], hook: Option<&str>| {
        let mut c = bin();
        c.args(["mesh", "-t", "0.2", "-q", "--manifest"])
            .arg(&man)
            .arg("-o")
            .arg(&out)
            .args(extra)
            .arg(&m);
        if let Some(h) = hook {
            c.env("BUBBLEMESH_DEBUG_HOOK", h);
        }
        c
    };
    // Sorted order: box, cone, plate, round/sphere, round/torus; the run hangs on plate.
    let mut child = run(&[], Some("hang:plate.step")).spawn().unwrap();
    let start = std::time::Instant::now();
    while manifest(&man).len() < 2 {
        assert!(
            start.elapsed().as_secs() < 120,
            "the first two files never finished"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let first: BTreeMap<String, _> = manifest(&man)
        .iter()
        .map(|l| {
            let o = PathBuf::from(l["outputs"][0]["path"].as_str().unwrap());
            (l["key"].as_str().unwrap().to_string(), identity(&o))
        })
        .collect();
    assert_eq!(
        first.keys().map(String::as_str).collect::<Vec<_>>(),
        ["box.step", "cone.step"]
    );
    let resumed = run(&["--resume"], None).output().unwrap();
    assert!(resumed.status.success(), "{resumed:?}");
    let stdout = String::from_utf8_lossy(&resumed.stdout);
    assert_eq!(
        stdout.matches("skipped, done before").count(),
        0,
        "-q prints nothing"
    );
    let lines = manifest(&man);
    let keys: Vec<&str> = lines.iter().map(|l| l["key"].as_str().unwrap()).collect();
    assert_eq!(
        keys,
        [
            "box.step",
            "cone.step",
            "plate.step",
            "round/sphere.step",
            "round/torus.step"
        ],
        "one line per file: the skipped ones are not recorded again"
    );
    for (key, id) in &first {
        let o = out.join(Path::new(key).with_extension("glb"));
        assert_eq!(&identity(&o), id, "{key} was written again");
    }
    for l in &lines {
        let o = Path::new(l["outputs"][0]["path"].as_str().unwrap());
        assert_eq!(l["outputs"][0]["sha256"], sha256(o));
    }
    // Nothing of the killed run's is left beside the outputs.
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.extension().is_none_or(|e| e != "glb"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A changed input, and a removed output, run again; the others are skipped.
    let cone = m.join("cone.step");
    let mut text = std::fs::read(&cone).unwrap();
    text.extend_from_slice(b"\n");
    std::fs::write(&cone, text).unwrap();
    std::fs::remove_file(out.join("round/torus.glb")).unwrap();
    let third = run(&["--resume"], None).output().unwrap();
    assert!(third.status.success());
    let stdout = String::from_utf8_lossy(&third.stdout);
    let lines = manifest(&man);
    let added: Vec<&str> = lines[5..]
        .iter()
        .map(|l| l["key"].as_str().unwrap())
        .collect();
    assert_eq!(added, ["cone.step", "round/torus.step"], "{stdout}");
    // Other options: everything again.
    let other = run(&["--resume", "--min-angle", "15"], None)
        .output()
        .unwrap();
    assert!(other.status.success());
    assert_eq!(manifest(&man).len(), 12);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Shards 1..N of one directory cover every file exactly once, whatever N; the keys are
/// relative to the walked directory, so the same tree elsewhere splits the same way.
#[test]
fn shards_cover_every_file_exactly_once() {
    let dir = scratch("shards");
    let m = models(&dir, &FIVE);
    let list = |shard: &str, root: &Path| -> Vec<String> {
        let o = bin()
            .args(["info", "--json", "--shard", shard])
            .arg(root)
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
        let v: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
        v.iter()
            .map(|r| {
                let p = PathBuf::from(r["file"].as_str().or(r["input"].as_str()).unwrap());
                p.strip_prefix(root).unwrap().display().to_string()
            })
            .collect()
    };
    let all: BTreeSet<String> = FIVE.iter().map(|(n, _)| n.to_string()).collect();
    for n in [1, 2, 3, 7] {
        let mut seen = BTreeSet::new();
        for k in 1..=n {
            for f in list(&format!("{k}/{n}"), &m) {
                assert!(seen.insert(f.clone()), "{f} in two shards of {n}");
            }
        }
        assert_eq!(seen, all, "shards of {n}");
    }
    // The same tree under another name splits the same way.
    let moved = dir.join("elsewhere");
    std::fs::rename(&m, &moved).unwrap();
    let before: Vec<String> = {
        std::fs::rename(&moved, &m).unwrap();
        let l = list("2/3", &m);
        std::fs::rename(&m, &moved).unwrap();
        l
    };
    assert_eq!(list("2/3", &moved), before);
    let bad = bin()
        .args(["info", "--shard", "4/3"])
        .arg(&moved)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("K/N"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--files-from` reads a list (comments and blank lines skipped), or standard input.
#[test]
fn files_from_a_list_or_standard_input() {
    let dir = scratch("files-from");
    let m = models(&dir, &FIVE[..3]);
    let list = dir.join("list.txt");
    std::fs::write(
        &list,
        format!(
            "# two of the three\n{}\n\n{}\n",
            m.join("plate.step").display(),
            m.join("round/sphere.step").display()
        ),
    )
    .unwrap();
    let o = bin()
        .args(["mesh", "-t", "0.2", "--files-from"])
        .arg(&list)
        .arg("-o")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), 2, "{stdout}");
    assert!(dir.join("out/plate.glb").exists() && dir.join("out/sphere.glb").exists());
    // A batch whose list, shard or directory leaves one file still writes into `-o DIR` (a
    // one-file shard once wrote DIR itself as the file).
    let one = dir.join("one.txt");
    std::fs::write(&one, format!("{}\n", m.join("plate.step").display())).unwrap();
    let single = m.join("round");
    std::fs::remove_file(single.join("torus.step")).unwrap();
    for (args, out) in [
        (
            vec!["--files-from".to_string(), one.display().to_string()],
            "one-list",
        ),
        (vec![single.display().to_string()], "one-dir"),
    ] {
        let o = bin()
            .args(["mesh", "-t", "0.2", "-q", "-o"])
            .arg(dir.join(out))
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}: {o:?}");
        assert!(dir.join(out).is_dir(), "{args:?}: -o is a directory");
        assert_eq!(walk(&dir.join(out)).len(), 1, "{args:?}");
    }
    use std::io::Write;
    let mut c = bin()
        .args(["info", "--files-from", "-"])
        .arg(m.join("round/torus.step"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    writeln!(
        c.stdin.take().unwrap(),
        "{}",
        m.join("plate.step").display()
    )
    .unwrap();
    let o = c.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("torus.step") && stdout.contains("plate.step"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two files at once, in this process or each in a child: the same bytes as one at a time,
/// the lines in input order.
#[test]
fn jobs_and_isolation_change_nothing_in_the_output() {
    let dir = scratch("jobs");
    let m = models(&dir, &FIVE);
    let run = |name: &str, extra: &[&str]| -> (String, BTreeMap<PathBuf, Vec<u8>>) {
        let out = dir.join(name);
        let o = bin()
            .args(["mesh", "-t", "0.1"])
            .args(extra)
            .arg("-o")
            .arg(&out)
            .arg(&m)
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
        let files = walk(&out)
            .into_iter()
            .map(|p| {
                (
                    p.strip_prefix(&out).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                )
            })
            .collect();
        let order: Vec<String> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| l.split(" -> ").next().unwrap().to_string())
            .collect();
        (order.join("\n"), files)
    };
    let one = run("one", &[]);
    assert_eq!(one.1.len(), 5);
    for extra in [
        &["--jobs", "2"][..],
        &["--isolate"],
        &["--isolate", "--jobs", "3"],
    ] {
        let other = run(&format!("o{}", extra.len()), extra);
        assert_eq!(other.0, one.0, "{extra:?}: lines in input order");
        assert!(other.1 == one.1, "{extra:?}: the outputs differ");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// With `--isolate`, a file that hangs past --timeout, aborts, eats memory past
/// --max-memory or panics fails with its class; the others are written; the exit code says
/// some file failed; nothing partial is left. Without `--isolate`, the abort takes the whole
/// batch down: what the option is for.
#[test]
#[cfg(debug_assertions)]
fn isolation_survives_each_provoked_crash() {
    let dir = scratch("isolate");
    let m = models(
        &dir,
        &[
            ("a_ok.step", "holed_plate.step"),
            ("b_hang.step", "holed_plate.step"),
            ("c_abort.step", "holed_plate.step"),
            ("d_oom.step", "holed_plate.step"),
            ("e_panic.step", "holed_plate.step"),
            ("f_ok.step", "sphere.step"),
        ],
    );
    let hooks = "hang:b_hang,abort:c_abort,oom:d_oom,panic:e_panic";
    let (out, man) = (dir.join("out"), dir.join("m.jsonl"));
    let o = bin()
        .args(["mesh", "-t", "0.2", "--isolate", "--jobs", "2"])
        .args(["--timeout", "1", "--max-memory", "400M", "--manifest"])
        .arg(&man)
        .arg("-o")
        .arg(&out)
        .arg(&m)
        .env("BUBBLEMESH_DEBUG_HOOK", hooks)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let class: BTreeMap<String, (String, Value)> = manifest(&man)
        .iter()
        .map(|l| {
            (
                l["key"].as_str().unwrap().to_string(),
                (
                    l["status"].as_str().unwrap().into(),
                    l["error_class"].clone(),
                ),
            )
        })
        .collect();
    let want = |s: &str, c: Value| (s.to_string(), c);
    assert_eq!(class["a_ok.step"], want("ok", Value::Null));
    assert_eq!(class["b_hang.step"], want("failed", "timeout".into()));
    assert_eq!(class["c_abort.step"], want("failed", "crash".into()));
    assert_eq!(class["d_oom.step"], want("failed", "out_of_memory".into()));
    assert_eq!(class["e_panic.step"], want("failed", "bug".into()));
    assert_eq!(class["f_ok.step"], want("ok", Value::Null));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("c_abort.step") && stderr.contains("SIGABRT"),
        "{stderr}"
    );
    assert!(stderr.contains("--max-memory"), "{stderr}");
    let written: BTreeSet<String> = walk(&out)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        written,
        BTreeSet::from(["a_ok.glb".to_string(), "f_ok.glb".to_string()])
    );
    for l in manifest(&man) {
        assert_eq!(l["isolated"], true);
    }
    // The same batch in one process: the abort ends it.
    let o = bin()
        .args(["mesh", "-t", "0.2", "-o"])
        .arg(dir.join("inproc"))
        .arg(&m)
        .env("BUBBLEMESH_DEBUG_HOOK", "abort:c_abort")
        .output()
        .unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(o.status.signal(), Some(6), "{o:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The README's batch recipes, run as written: GNU parallel over shards (where `parallel`
/// is installed), and the Slurm array job's command with the variables Slurm sets. Each
/// covers every file once, with the outputs of a plain run.
#[test]
fn readme_batch_recipes_run_as_written() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let line_of = |start: &str| -> String {
        readme
            .lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("the README has a line starting with '{start}'"))
            .to_string()
    };
    let dir = scratch("recipes");
    let _ = models(&dir, &FIVE);
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_bubblemesh"))
        .parent()
        .unwrap();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let shell = |line: &str, env: &[(&str, String)]| {
        let o = Command::new("bash")
            .args(["-c", line])
            .current_dir(&dir)
            .env("PATH", &path)
            .envs(env.iter().map(|(k, v)| (k, v)))
            .output()
            .unwrap();
        assert!(o.status.success(), "{line}: {o:?}");
    };
    let plain = dir.join("plain");
    let o = bin()
        .args(["mesh", "-q", "-o"])
        .arg(&plain)
        .arg(dir.join("models"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let expect: BTreeMap<PathBuf, String> = walk(&plain)
        .iter()
        .map(|p| (p.strip_prefix(&plain).unwrap().to_path_buf(), sha256(p)))
        .collect();
    let check = |out: &str| {
        let out = dir.join(out);
        let got: BTreeMap<PathBuf, String> = walk(&out)
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "glb"))
            .map(|p| (p.strip_prefix(&out).unwrap().to_path_buf(), sha256(p)))
            .collect();
        assert_eq!(got, expect, "{}", out.display());
        let mut inputs = BTreeSet::new();
        for part in walk(&out)
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
        {
            for l in manifest(part) {
                assert!(inputs.insert(l["key"].as_str().unwrap().to_string()));
            }
        }
        assert_eq!(inputs.len(), FIVE.len());
    };
    // The library run, then the same line resumed: nothing is meshed again.
    let library = line_of("bubblemesh mesh models/ -o out/ --jobs 2 --isolate");
    shell(&library, &[]);
    check("out");
    let before = manifest(&dir.join("out/manifest.jsonl"));
    assert!(before.iter().all(|l| l["isolated"] == true));
    shell(&format!("{library} --resume"), &[]);
    assert_eq!(manifest(&dir.join("out/manifest.jsonl")), before);
    let slurm = line_of("bubblemesh mesh models/ -o out-slurm/");
    for k in 1..=3 {
        shell(
            &slurm,
            &[
                ("SLURM_ARRAY_TASK_ID", k.to_string()),
                ("SLURM_ARRAY_TASK_COUNT", "3".into()),
            ],
        );
    }
    check("out-slurm");
    let has_parallel = Command::new("parallel").arg("--version").output().is_ok();
    if has_parallel {
        shell(&line_of("parallel "), &[]);
        check("out-parallel");
    } else if std::env::var_os("BUBBLEMESH_REQUIRE_TOOLS").is_some() {
        panic!("GNU parallel is not installed (.ci/run installs it)");
    } else {
        eprintln!("skipped: GNU parallel is not installed");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The Dask driver (scripts/distributed/dask_batch.py) on a local cluster the test starts:
/// its merged manifest equals a single process's, file by file, and a shard cut short
/// resumes to the same (`.ci/run` runs it on corpus-2 with the release binary too).
#[test]
fn dask_driver_matches_a_single_process() {
    let Some(mut python) = common::venv_python("distributed") else {
        return;
    };
    let o = python
        .arg(root().join("scripts/distributed/test_dask_batch.py"))
        .arg("--bubblemesh")
        .arg(env!("CARGO_BIN_EXE_bubblemesh"))
        .arg(root().join("fixtures"))
        .args(["--", "-t", "0.2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("merged manifest equals the single run's"),
        "{stdout}"
    );
}
