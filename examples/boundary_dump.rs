//! Prints a face's fixed nodes: `boundary_dump FILE FACE TOL`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let face: usize = a[2].parse().unwrap();
    let opts = MeshOptions::with_tolerance(a[3].parse().unwrap());
    let t = tessellate(&m, &opts, None);
    let metric = t.metrics[face].as_ref();
    let b = bubblemesh::mesh::boundary::face_boundary(
        &m,
        &t.nodes,
        bubblemesh::model::FaceId(face as u32),
        metric,
    );
    for (i, (q, g)) in b.uv.iter().zip(&b.global).enumerate() {
        println!(
            "{i}: global {g} uv ({:.6}, {:.6}) src {:?}",
            q.x,
            q.y,
            b.segment_source.get(i)
        );
    }
    let f = &m.faces[face];
    for l in &f.loops {
        for c in &l.coedges {
            println!(
                "coedge t {:?}..{:?} ({} samples)",
                c.t.first(),
                c.t.last(),
                c.t.len()
            );
        }
    }
    for e in &t.edges {
        println!("edge {:?} t {:?}", e.edge, &e.t[..e.t.len().min(4)]);
    }
}
