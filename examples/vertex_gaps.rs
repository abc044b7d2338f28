//! Vertices farther from the ends of their edges' curves than the model's tolerance:
//! `vertex_gaps FILE [MIN_MM]`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let min: f64 = a.get(2).map_or(1e-6, |x| x.parse().unwrap());
    let mut ends: Vec<Vec<(usize, glam::DVec3)>> = vec![vec![]; m.vertices.len()];
    for (ei, e) in m.edges.iter().enumerate() {
        let c = &m.curves[e.curve.index()];
        ends[e.start.index()].push((ei, c.point(e.t_start)));
        ends[e.end.index()].push((ei, c.point(e.t_end)));
    }
    for (vi, v) in m.vertices.iter().enumerate() {
        let worst = ends[vi]
            .iter()
            .map(|(_, p)| p.distance(v.point))
            .fold(0.0, f64::max);
        if worst > min {
            let mean =
                ends[vi].iter().map(|(_, p)| *p).sum::<glam::DVec3>() / ends[vi].len() as f64;
            let spread = ends[vi]
                .iter()
                .map(|(_, p)| p.distance(mean))
                .fold(0.0, f64::max);
            println!(
                "vertex {vi} #{:?} at {:.5?}: edge ends up to {worst:.3e} mm away, within {spread:.3e} of their mean {mean:.5?}",
                v.step_id, v.point
            );
            for (ei, p) in &ends[vi] {
                println!(
                    "  edge {ei} #{:?} {}: {:.3e}",
                    m.edges[*ei].step_id,
                    m.curves[m.edges[*ei].curve.index()].kind(),
                    p.distance(v.point)
                );
            }
        }
    }
}
