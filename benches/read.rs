//! STEP read benchmark: Part 21 parse, then decode into the B-rep model (loops in (u, v)),
//! on the largest corpus file (asm2017_sw_large, 3 MB, 2,046 placed faces) when the corpus is
//! beside the checkout, and on the largest project fixture always.
//! Run: `cargo bench --bench read`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;

fn inputs() -> Vec<(String, Vec<u8>)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut out = vec![];
    for p in [
        root.join("../shared/step-corpus/asm2017_sw_large.step"),
        root.join("../shared/step-corpus/b1_euclid.step"),
        root.join("fixtures/fillet_box.step"),
    ] {
        if let Ok(b) = std::fs::read(&p) {
            out.push((p.file_stem().unwrap().to_string_lossy().into_owned(), b));
        }
    }
    out
}

fn read(c: &mut Criterion) {
    let mut g = c.benchmark_group("step_read");
    g.sample_size(10);
    for (name, bytes) in inputs() {
        g.bench_function(format!("{name}/parse"), |b| {
            b.iter(|| bubblemesh::io::step::parse::parse(&bytes).unwrap())
        });
        g.bench_function(format!("{name}/parse+decode"), |b| {
            b.iter(|| bubblemesh::io::step::read(&bytes).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, read);
criterion_main!(benches);
