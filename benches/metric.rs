//! Metric evaluations per second on a B-spline face (the lofted fixture's largest), cached
//! (background grid: interpolate log M_uv, rebuild M_xyz) against direct evaluation from the
//! principal curvatures, in the same run. Run: `cargo bench --bench metric`.

use bubblemesh::metric::{FaceMetric, MetricOptions, curvature};
use bubblemesh::model::FaceId;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec2;
use std::hint::black_box;

fn metric(c: &mut Criterion) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/lofted.step");
    let m = bubblemesh::io::read_model(&path).unwrap();
    let face = (0..m.faces.len())
        .filter(|&i| m.surface(&m.faces[i]).kind() == bubblemesh::geom::SurfaceKind::Bspline)
        .max_by(|&a, &b| {
            m.approximate_area(FaceId(a as u32), 50)
                .total_cmp(&m.approximate_area(FaceId(b as u32), 50))
        })
        .unwrap();
    let opts = MetricOptions {
        tolerance: 0.01,
        ..MetricOptions::DEFAULT
    };
    let s = m.surface(&m.faces[face]);
    let fm = FaceMetric::new(
        &m,
        FaceId(face as u32),
        &opts,
        opts.bounds(m.extent()),
        None,
    )
    .unwrap();
    let polygon = m.faces[face].loops[0].polygon();
    let (lo, hi) = polygon.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(a, b), q| (a.min(*q), b.max(*q)),
    );
    let pts: Vec<DVec2> = (0..1000)
        .map(|i| {
            lo + (hi - lo)
                * DVec2::new(
                    ((i * 37) % 1000) as f64 / 1000.0,
                    ((i * 91) % 1000) as f64 / 1000.0,
                )
        })
        .collect();
    let mut g = c.benchmark_group("metric_eval");
    g.throughput(Throughput::Elements(pts.len() as u64));
    g.bench_function("cached (M_uv and M_xyz)", |b| {
        b.iter(|| pts.iter().map(|q| fm.at(s, *q).d[1]).sum::<f64>())
    });
    g.bench_function("cached (M_uv only)", |b| {
        b.iter(|| pts.iter().map(|q| fm.m_uv(*q).x_axis.x).sum::<f64>())
    });
    g.bench_function("direct (principal curvatures)", |b| {
        b.iter(|| {
            pts.iter()
                .map(|q| curvature::principal(s, q.x, q.y).k[1])
                .sum::<f64>()
        })
    });
    g.bench_function("build the face cache", |b| {
        b.iter(|| {
            black_box(
                FaceMetric::new(
                    &m,
                    FaceId(face as u32),
                    &opts,
                    opts.bounds(m.extent()),
                    None,
                )
                .unwrap()
                .grid_size(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, metric);
criterion_main!(benches);
