//! Prints an edge's curve and the metric of each face using it: `edge_probe FILE EDGE TOL`.
use bubblemesh::mesh::edges::uses_of;
use bubblemesh::metric::{FaceMetric, MetricOptions};
use bubblemesh::model::{EdgeId, FaceId};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let e: usize = a[2].parse().unwrap();
    let opts = MetricOptions {
        tolerance: a[3].parse().unwrap(),
        ..MetricOptions::DEFAULT
    };
    let bounds = opts.bounds(m.extent());
    println!("extent {} bounds {:?}", m.extent(), bounds);
    let metrics: Vec<FaceMetric> = (0..m.faces.len())
        .map(|f| FaceMetric::new(&m, FaceId(f as u32), &opts, bounds, None).unwrap())
        .collect();
    let edge = &m.edges[e];
    let c = &m.curves[edge.curve.index()];
    println!("{:?} t {} {}", c, edge.t_start, edge.t_end);
    for u in uses_of(&m, &metrics, EdgeId(e as u32)) {
        let uv = u.coedge.uv[0];
        let pm = u.metric.at(u.surface, uv);
        println!("surface {:?} uv {uv:?} d {:?}", u.surface.kind(), pm.d);
    }
}
