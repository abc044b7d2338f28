//! Packs every edge of a file and prints node counts: `pack_edges FILE TOLERANCE`.
use bubblemesh::mesh::edges::*;
use bubblemesh::metric::{FaceMetric, MetricOptions};
use bubblemesh::model::{EdgeId, FaceId};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let opts = MetricOptions {
        tolerance: a[2].parse().unwrap(),
        ..MetricOptions::DEFAULT
    };
    let bounds = opts.bounds(m.extent());
    let metrics: Vec<FaceMetric> = (0..m.faces.len())
        .map(|f| FaceMetric::new(&m, FaceId(f as u32), &opts, bounds, None).unwrap())
        .collect();
    for e in 0..m.edges.len() {
        let id = EdgeId(e as u32);
        let uses = uses_of(&m, &metrics, id);
        let start = std::time::Instant::now();
        let p = pack_edge(&m, id, &uses, &EdgePacking::DEFAULT, &[]);
        let kind = m.curves[m.edges[e].curve.index()].kind();
        println!(
            "edge {e} {kind}: {} nodes, {} iterations, +{} -{} in {:?}",
            p.t.len(),
            p.iterations,
            p.added,
            p.removed,
            start.elapsed()
        );
    }
}
