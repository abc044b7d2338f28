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
    let uses = uses_of(&m, &metrics, EdgeId(e as u32));
    let ts: Vec<f64> = (0..=8)
        .map(|i| edge.t_start + (edge.t_end - edge.t_start) * i as f64 / 8.0)
        .collect();
    let field = bubblemesh::mesh::edges::EdgeField::new(c, &uses, opts.tolerance, &ts);
    for &t in &ts {
        let d = c.eval2(t)[1].normalize();
        println!("t {t:.4} radius along {:.3}", field.radius(t, d));
    }
    let p = bubblemesh::mesh::edges::pack_edge(
        &m,
        EdgeId(e as u32),
        &uses,
        &bubblemesh::mesh::edges::EdgePacking {
            chord: opts.tolerance,
            ..bubblemesh::mesh::edges::EdgePacking::DEFAULT
        },
    );
    println!("packed {} nodes +{} -{}", p.t.len(), p.added, p.removed);
    let gaps: Vec<String> =
        p.t.windows(2)
            .take(40)
            .map(|w| format!("{:.4}", c.point(w[0]).distance(c.point(w[1]))))
            .collect();
    println!("gaps {}", gaps.join(" "));
    println!("t first {:?} last {:?}", &p.t[..4], &p.t[p.t.len() - 3..]);
    let p0 = bubblemesh::mesh::edges::pack_edge(
        &m,
        EdgeId(e as u32),
        &uses,
        &bubblemesh::mesh::edges::EdgePacking::DEFAULT,
    );
    println!(
        "without chord: {} nodes +{} -{}",
        p0.t.len(),
        p0.added,
        p0.removed
    );
    for u in uses_of(&m, &metrics, EdgeId(e as u32)) {
        let uv = u.coedge.uv[0];
        let pm = u.metric.at(u.surface, uv);
        println!(
            "surface {:?} uv {uv:?} d {:?} dir {:?}",
            u.surface.kind(),
            pm.d,
            pm.dir
        );
    }
}
