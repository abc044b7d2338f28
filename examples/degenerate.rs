//! Lists degenerate body triangles and their faces: `degenerate FILE TOL`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let opts = MeshOptions::with_tolerance(a[2].parse().unwrap());
    let t = tessellate(&m, &opts, None);
    let bodies = bubblemesh::mesh::assemble::assemble(&m, &t);
    let mut n = 0;
    for b in &bodies {
        let scale = bubblemesh::geom::bbox_diagonal(b.positions.iter().copied());
        for bf in &b.faces {
            for tr in &b.triangles[bf.triangles.clone()] {
                let [p, q, r] = tr.map(|i| b.positions[i as usize]);
                if tr[0] == tr[1]
                    || tr[1] == tr[2]
                    || tr[0] == tr[2]
                    || (q - p).cross(r - p).length() <= 1e-24 * scale * scale
                {
                    n += 1;
                    if n < 6 {
                        println!(
                            "face {} {}: {:?} {:?}",
                            bf.face.0,
                            m.surface(&m.faces[bf.face.index()]).kind().name(),
                            tr,
                            [p, q, r]
                        );
                    }
                }
            }
        }
    }
    println!("{n} degenerate");
    for fm in &t.faces {
        for (i, p) in fm.points.iter().enumerate() {
            for (j, q) in fm.points.iter().enumerate().skip(i + 1) {
                if p.distance(*q) < 1e-6 {
                    println!(
                        "face {} nodes {i} {j} (fixed {}) uv {:?} {:?}",
                        fm.face.0,
                        fm.fixed(),
                        fm.uv[i],
                        fm.uv[j]
                    );
                }
            }
        }
    }
}
