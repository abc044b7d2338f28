//! Issue 9 end to end: limits (`--timeout`, `--max-triangles`), interrupts, a panic in one
//! face, and outputs that would overwrite inputs or each other. Each runs the real binary.

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

fn stderr_of(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Names in `dir`, sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    n.sort();
    n
}

/// A file over its time limit fails with a message naming the file and the limit, leaves
/// nothing behind, and the batch goes on to the next file.
#[test]
fn timeout_fails_that_file_only() {
    let dir = tmp("timeout-in");
    let out = tmp("timeout-out");
    std::fs::create_dir_all(&dir).unwrap();
    // The torus at 1e-4 mm needs about a million triangles: minutes, not half a second.
    std::fs::copy(fixture("torus.step"), dir.join("a_slow.step")).unwrap();
    // A plane is quick at any tolerance (its sizes come from the largest size, not e).
    std::fs::copy(fixture("touching_loops.json"), dir.join("b_quick.json")).unwrap();
    let o = bubblemesh!(
        "mesh",
        dir,
        "-o",
        out,
        "-t",
        "0.0001",
        "--timeout",
        "0.5",
        "--max-triangles",
        "0",
        "-q"
    );
    assert_eq!(o.status.code(), Some(1));
    let err = stderr_of(&o);
    assert!(
        err.contains("a_slow.step") && err.contains("timed out after 0.5 s"),
        "{err}"
    );
    assert!(!err.contains("b_quick"), "{err}");
    assert_eq!(names_in(&out), vec!["b_quick.glb".to_string()]);
}

/// The triangle limit: a mesh the metric says is too big is refused before meshing (with the
/// estimate), one that passes the estimate but grows past the limit is stopped while
/// meshing, and a limit above the mesh changes nothing.
#[test]
fn max_triangles_refuses_before_and_while_meshing() {
    let input = fixture("torus.step");
    let out = tmp("limit.glb");
    let run = |limit: &str| {
        bubblemesh!(
            "mesh",
            input,
            "-o",
            out,
            "-t",
            "0.01",
            "--max-triangles",
            limit,
            "-q"
        )
    };
    let o = run("1");
    assert_eq!(o.status.code(), Some(1));
    let err = stderr_of(&o);
    assert!(
        err.contains("torus.step") && err.contains("--max-triangles"),
        "{err}"
    );
    let estimate: usize = err
        .split("about ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no estimate in {err}"));
    assert!(!out.exists(), "nothing written");
    let full = mesh_report(&input, &out, &["-t", "0.01"]);
    let triangles = full["triangles"].as_u64().unwrap() as usize;
    // The estimate leaves out chord refinement: below the mesh, but not far below.
    assert!(
        estimate < triangles && 2 * estimate > triangles,
        "estimate {estimate}, mesh {triangles}"
    );
    std::fs::remove_file(&out).unwrap();
    let between = ((estimate + triangles) / 2).to_string();
    let o = run(&between);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr_of(&o);
    assert!(err.contains("the mesh reached"), "{err}");
    assert!(!out.exists(), "nothing written");
    let o = run(&(triangles + 1).to_string());
    assert!(o.status.success(), "{}", stderr_of(&o));
    assert!(out.exists());
}

/// SIGINT in the middle of a batch: exit code 130, no temporary file left, and every output
/// that is there is a whole GLB.
#[test]
fn interrupt_leaves_no_partial_file() {
    let dir = tmp("sigint-in");
    let out = tmp("sigint-out");
    std::fs::create_dir_all(&dir).unwrap();
    for k in 0..4 {
        std::fs::copy(fixture("torus.step"), dir.join(format!("t{k}.step"))).unwrap();
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_bubblemesh"))
        .args([
            "mesh",
            dir.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-t",
            "0.003",
            "-q",
        ])
        .spawn()
        .unwrap();
    // Long enough for the first file (a few seconds each) to be written or nearly so.
    std::thread::sleep(std::time::Duration::from_millis(4000));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "the batch was still running");
    let names = names_in(&out);
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
    assert!(names.len() < 4, "the batch finished before the interrupt");
    for n in &names {
        let (doc, bin) = read_glb(&out.join(n));
        assert!(
            doc["meshes"].as_array().is_some_and(|m| !m.is_empty()),
            "{n}"
        );
        assert!(!bin.is_empty(), "{n}");
    }
}

/// A panic in one face's packing (a bug, injected here) costs that face its packing only: it
/// is meshed from its boundary, reported degraded with the panic's message, and the body
/// stays watertight. (The injection hook exists in debug builds only.)
#[test]
#[cfg_attr(
    not(debug_assertions),
    ignore = "the panic-injection hook is compiled into debug builds only"
)]
fn panic_in_one_face_degrades_that_face() {
    let out = tmp("panic.obj");
    let report = tmp("panic.json");
    let o = Command::new(env!("CARGO_BIN_EXE_bubblemesh"))
        .env("BUBBLEMESH_PANIC_FACE", "3")
        .args([
            "mesh",
            fixture("fillet_box.step").to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    // Degraded, not failed: written, and exit 3 (issue 17).
    assert_eq!(o.status.code(), Some(3), "{}", stderr_of(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let r = &r[0];
    assert_eq!(r["status"], "degraded");
    assert_eq!(r["faces_degraded"], 1);
    assert_eq!(r["faces_failed"], 0);
    assert_eq!(r["watertight"], true);
    let face = &r["face_reports"][3];
    assert_eq!(face["status"], "degraded");
    let why = face["reason"].as_str().unwrap();
    assert!(
        why.contains("injected panic in face 3") && why.contains("meshed from its boundary"),
        "{why}"
    );
    assert!(face["triangles"].as_u64().unwrap() > 0);
    let obj = read_obj(&out);
    assert_eq!(obj.objects.len(), 1);
    assert_eq!(check_closed(&obj.positions, &obj.objects[0]), (0, 0, 0));
}

/// Outputs never overwrite inputs: `-o` naming the input, a report naming an input (usage
/// error, before any work), and two named inputs of one stem in a batch (the second
/// refused; found under a directory, they keep their places below it instead).
#[test]
fn outputs_never_overwrite_inputs_or_each_other() {
    let dir = tmp("overwrite-in");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::create_dir_all(dir.join("b")).unwrap();
    let a = dir.join("a/part.step");
    let b = dir.join("b/part.stp");
    std::fs::copy(fixture("cone.step"), &a).unwrap();
    std::fs::copy(fixture("cone.step"), &b).unwrap();
    let original = std::fs::read(&a).unwrap();

    let o = bubblemesh!("mesh", a, "-o", a, "-q");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr_of(&o).contains("would overwrite the input"),
        "{}",
        stderr_of(&o)
    );

    let o = bubblemesh!("mesh", a, "--report", a, "-q");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_of(&o).contains("report"), "{}", stderr_of(&o));
    assert!(!dir.join("a/part.glb").exists(), "refused before any work");

    // Named files go to DIR/NAME: two of one stem collide, and the second is refused.
    let out = tmp("overwrite-out");
    let o = bubblemesh!("mesh", a, b, "-o", out, "-q");
    assert_eq!(o.status.code(), Some(1));
    let err = stderr_of(&o);
    assert!(err.contains("is already the output of"), "{err}");
    assert_eq!(names_in(&out), vec!["part.glb".to_string()]);
    // Found by walking a directory, each keeps its place below it: no collision.
    let mirrored = tmp("overwrite-mirrored");
    let o = bubblemesh!("mesh", dir, "-o", mirrored, "-q");
    assert_eq!(o.status.code(), Some(0), "{}", stderr_of(&o));
    assert!(mirrored.join("a/part.glb").exists() && mirrored.join("b/part.glb").exists());
    assert_eq!(std::fs::read(&a).unwrap(), original);
    assert_eq!(std::fs::read(&b).unwrap(), original);
}

/// The whole corpus (when present) meshed twice, with 1 and 2 threads: every GLB byte for
/// byte the same (thread count and run both vary; the report's timings are the only
/// difference allowed).
#[test]
fn corpus_output_is_identical_across_threads_and_runs() {
    let Some(corpus) = corpus() else {
        eprintln!("skipped: the corpus is not present");
        return;
    };
    let run = |threads: &str| {
        let out = tmp(&format!("determinism-{threads}"));
        let o = bubblemesh!(
            "mesh",
            corpus,
            "-o",
            out,
            "--relative",
            "2e-3",
            "--threads",
            threads,
            "-q"
        );
        // spaceship_alias is degraded, not failed: every file is written, and the exit code
        // says some file is degraded (3).
        assert_eq!(o.status.code(), Some(3), "{}", stderr_of(&o));
        out
    };
    let (one, two) = (run("1"), run("2"));
    let names = names_in(&one);
    assert_eq!(names.len(), 32, "{names:?}");
    assert_eq!(names, names_in(&two));
    let differ: Vec<&String> = names
        .iter()
        .filter(|n| std::fs::read(one.join(n)).unwrap() != std::fs::read(two.join(n)).unwrap())
        .collect();
    assert!(
        differ.is_empty(),
        "outputs differ between 1 and 2 threads: {differ:?}"
    );
}
