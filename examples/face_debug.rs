//! Prints the worst boundary segments of one face: `face_debug FILE FACE TOLERANCE`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let face: usize = a[2].parse().unwrap();
    let opts = MeshOptions::with_tolerance(a[3].parse().unwrap());
    let t = tessellate(&m, &opts, None);
    let fm = &t.faces[face];
    let f = &m.faces[face];
    let s = m.surface(f);
    println!("status {:?} surface {}", fm.status, s.kind().name());
    for (a, b, c) in fm.uv_mesh.edges() {
        let (pa, pb) = (fm.points[a as usize], fm.points[b as usize]);
        let mid = (pa + pb) * 0.5;
        let um = (fm.uv[a as usize] + fm.uv[b as usize]) * 0.5;
        let q = s.project(mid, Some(um));
        let d = mid.distance(s.point(q.x, q.y));
        if d > 0.05 {
            println!(
                "edge {a}-{b} constrained {c} len {:.4} dev {:.4} uv {:?} {:?} proj {:?}",
                pa.distance(pb),
                d,
                fm.uv[a as usize],
                fm.uv[b as usize],
                q
            );
        }
    }
    for l in &f.loops {
        for c in &l.coedges {
            if let bubblemesh::model::CoedgeKind::Edge { edge, .. } = c.kind {
                let e = &m.edges[edge.index()];
                println!(
                    "edge {} {}: {} nodes, t {:?}",
                    edge.0,
                    m.curves[e.curve.index()].kind(),
                    t.edges[edge.index()].t.len(),
                    (e.t_start, e.t_end)
                );
            }
        }
    }
}
