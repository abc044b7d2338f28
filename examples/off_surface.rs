//! The nodes of one face farthest from its surface: `off_surface FILE TOLERANCE FACE_INDEX`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let mut opts = MeshOptions::DEFAULT;
    opts.metric.tolerance = a[2].parse().unwrap();
    let fi: usize = a[3].parse().unwrap();
    let t = tessellate(&m, &opts, None);
    let fm = &t.faces[fi];
    let s = m.surface(&m.faces[fi]);
    let mut rows: Vec<(f64, usize)> = fm
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let q = s.project(*p, Some(fm.uv()[i]));
            (p.distance(s.point(q.x, q.y)), i)
        })
        .collect();
    rows.sort_by(|x, y| y.0.total_cmp(&x.0));
    println!(
        "face {fi}: {} nodes, {} boundary",
        fm.points.len(),
        fm.fixed()
    );
    for (d, i) in rows.iter().take(12) {
        let kind = if *i < fm.fixed() {
            "boundary"
        } else {
            "interior"
        };
        println!(
            "  node {i} ({kind}, global {:?}) {d:.3e} mm off, uv {:.5?}, at {:.4?}",
            fm.global.get(*i),
            fm.uv()[*i],
            fm.points[*i]
        );
    }
}
