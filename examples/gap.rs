//! Largest distance from a face's edge curves to its surface: `gap FILE FACE_INDEX`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let f = &m.faces[a[2].parse::<usize>().unwrap()];
    let s = m.surface(f);
    for c in f.loops.iter().flat_map(|l| &l.coedges) {
        if let bubblemesh::model::CoedgeKind::Edge { edge, .. } = c.kind {
            let e = &m.edges[edge.index()];
            let curve = &m.curves[e.curve.index()];
            let mut worst: f64 = 0.0;
            for k in 0..=200 {
                let t = e.t_start + (e.t_end - e.t_start) * k as f64 / 200.0;
                let uv = c.uv_at(curve, s, t);
                worst = worst.max(curve.point(t).distance(s.point(uv.x, uv.y)));
            }
            println!(
                "edge {} {}: curve-to-surface gap {worst:.4e} mm",
                edge.0,
                curve.kind()
            );
        }
    }
}
