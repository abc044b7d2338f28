//! Cost of each pipeline stage against mesh size (issue 8): the torus fixture (one doubly
//! periodic face, R 20 mm, r 5 mm) meshed to about 1k, 10k, 100k and 1M triangles (chord
//! tolerance 0.15, 0.0156, 0.00156, 0.000156 mm; triangles grow as 1 / tolerance), on one
//! thread and on all cores. Prints a table: STEP read, metric, edges, faces (packing,
//! triangulation with flips, refinement), assembly, GLB export, and microseconds per triangle,
//! so that growth away from linear shows. Then criterion measures the 1k and 10k sizes
//! (whole tessellation and export) with its statistics.
//!
//! Run: `cargo bench --bench stages` (the 1M row takes a minute or more per thread count;
//! `BUBBLEMESH_BENCH_MAX=100000` stops the table at 100k;
//! `BUBBLEMESH_BENCH_MARKDOWN=docs/benchmarks/stages.md` also writes the table there, dated,
//! with the machine's processor, for the benchmark document).
use bubblemesh::{GltfOptions, MeshOptions, Model, Tessellation, assemble, tessellate, write_gltf};
use criterion::{Criterion, Throughput};
use std::time::Instant;

const SIZES: [(&str, usize, f64); 4] = [
    ("1k", 1_000, 0.15),
    ("10k", 10_000, 0.0156),
    ("100k", 100_000, 0.00156),
    ("1M", 1_000_000, 0.000156),
];

fn torus() -> Model {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/torus.step");
    bubblemesh::read_model(&path).expect("fixtures/torus.step")
}

fn export(model: &Model, t: &Tessellation) -> (f64, f64, usize) {
    let start = Instant::now();
    let bodies = assemble(model, t);
    let assembled = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let mut glb = Vec::new();
    write_gltf(
        model,
        &bodies,
        GltfOptions {
            binary: true,
            normals: true,
            axes: Default::default(),
            primitives: Default::default(),
            edges: true,
            instancing: Default::default(),
            compress: Default::default(),
        },
        &mut glb,
    )
    .expect("GLB to memory");
    (assembled, start.elapsed().as_secs_f64(), glb.len())
}

fn table() {
    let max: usize = std::env::var("BUBBLEMESH_BENCH_MAX")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(usize::MAX);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rows = vec![
        "| size | threads | triangles | read s | metric s | edges s | conforming s | faces s | assemble s | export s | total s | us / triangle |".to_string(),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|".to_string(),
    ];
    for row in &rows {
        println!("{row}");
    }
    for (label, n, tolerance) in SIZES {
        if n > max {
            continue;
        }
        for threads in [1, cores] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let row = pool.install(|| {
                let start = Instant::now();
                let model = torus();
                let read = start.elapsed().as_secs_f64();
                let t = tessellate(&model, &MeshOptions::with_tolerance(tolerance), None);
                let triangles: usize = t.faces.iter().map(|f| f.triangles.len()).sum();
                let (assembled, exported, _) = export(&model, &t);
                let s = t.seconds;
                let total = read + s.metric + s.edges + s.conforming + s.faces + assembled + exported;
                format!(
                    "| {label} | {threads} | {triangles} | {read:.4} | {:.4} | {:.4} | {:.4} | {:.3} | {assembled:.4} | {exported:.4} | {total:.3} | {:.2} |",
                    s.metric,
                    s.edges,
                    s.conforming,
                    s.faces,
                    1e6 * total / triangles as f64
                )
            });
            println!("{row}");
            rows.push(row);
        }
    }
    if let Ok(path) = std::env::var("BUBBLEMESH_BENCH_MARKDOWN") {
        let text = format!(
            "# Stages against mesh size\n\nWritten by `cargo bench --bench stages` on {} ({}, {cores} threads): the torus fixture meshed to about 1k, 10k, 100k and 1M triangles, on one thread and on all cores.\n\n{}\n",
            today(),
            processor(),
            rows.join("\n")
        );
        std::fs::write(&path, text).expect("the markdown file is writable");
    }
}

/// The date, from the system's `date` (benchmarks run where it exists).
fn today() -> String {
    std::process::Command::new("date")
        .arg("+%Y-%m-%d")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

/// The processor's model name (Linux), so a table says what it was measured on.
fn processor() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown processor".into())
}

fn criterion_runs() {
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_millis(500))
        .configure_from_args();
    let model = torus();
    let mut g = c.benchmark_group("torus");
    for (label, _, tolerance) in &SIZES[..2] {
        let opts = MeshOptions::with_tolerance(*tolerance);
        let t = tessellate(&model, &opts, None);
        let triangles: usize = t.faces.iter().map(|f| f.triangles.len()).sum();
        g.throughput(Throughput::Elements(triangles as u64));
        g.bench_function(format!("tessellate/{label}"), |b| {
            b.iter(|| tessellate(&model, &opts, None))
        });
        g.bench_function(format!("assemble_export/{label}"), |b| {
            b.iter(|| export(&model, &t))
        });
    }
    g.finish();
    c.final_summary();
}

fn main() {
    table();
    criterion_runs();
}
