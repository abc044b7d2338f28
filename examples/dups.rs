//! Fixed nodes of a face at one position under different ids: `dups FILE TOL FACE`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};
use bubblemesh::metric::MetricOptions;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let opts = MeshOptions {
        metric: MetricOptions {
            tolerance: a[2].parse().unwrap(),
            ..MetricOptions::DEFAULT
        },
        ..MeshOptions::DEFAULT
    };
    let fi: usize = a[3].parse().unwrap();
    let t = tessellate(&m, &opts, None);
    let f = &t.faces[fi];
    for i in 0..f.points.len() {
        for j in i + 1..f.points.len() {
            if f.points[i].distance(f.points[j]) < 1e-9
                && (i >= f.fixed() || j >= f.fixed() || f.global[i] != f.global[j])
            {
                println!(
                    "{i} (global {:?}, uv {:?}) and {j} (global {:?}, uv {:?})",
                    f.global.get(i),
                    f.uv[i],
                    f.global.get(j),
                    f.uv[j]
                );
            }
        }
    }
    println!("vertices {} edge-node ids from there", m.vertices.len());
    let face = &m.faces[fi];
    for l in &face.loops {
        for c in &l.coedges {
            match c.kind {
                bubblemesh::model::CoedgeKind::Edge { edge, forward } => {
                    let e = &m.edges[edge.index()];
                    println!(
                        "edge {} fwd {forward} start v{} end v{} nodes {}",
                        edge.0,
                        e.start.0,
                        e.end.0,
                        t.edges[edge.index()].t.len()
                    );
                }
                bubblemesh::model::CoedgeKind::Pole { vertex } => println!("pole v{}", vertex.0),
            }
        }
    }
}
