//! The boundary segments of one face that cross another after the conforming stage, with
//! their source edge and the distance of their ends to the face's other edges:
//! `crossings FILE FACE_INDEX [RELATIVE]` (default 1e-3, as `mesh --relative`).
use bubblemesh::mesh::{budget::Budget, delaunay, tessellate as t};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let fi: usize = a[2].parse().unwrap();
    let mut opts = t::MeshOptions::with_tolerance(0.01);
    opts.relative = Some(a.get(3).map_or(1e-3, |x| x.parse().unwrap()));
    let settings = t::FaceSettings::of(&m, &opts);
    let metrics = t::metric_stage(&m, &settings, None);
    let edges = t::edge_stage(&m, &settings, &metrics, &opts, &Budget::unlimited());
    let c = t::conforming_stage(&m, &metrics, &settings, edges);
    let (b, map) = c.boundaries[fi].as_ref().expect("the face has a boundary");
    let tol = settings.opts[fi].metric.tolerance;
    println!("face {fi} tolerance {tol:.4e}");
    let all: Vec<[u32; 2]> = b
        .loop_segments
        .iter()
        .chain(&b.inner_segments)
        .copied()
        .collect();
    let mut face_edges: Vec<_> = b.segment_source.iter().flatten().map(|s| s.0).collect();
    face_edges.sort_unstable_by_key(|e| e.0);
    face_edges.dedup();
    let point = |i: u32| c.nodes.points[b.global[i as usize] as usize];
    for i in delaunay::crossing_segments(&b.uv, &all, map) {
        let [p, q] = all[i];
        let src = b.segment_source[i];
        let mut near = String::new();
        for &e in face_edges.iter().filter(|&&e| Some(e) != src.map(|s| s.0)) {
            let edge = &m.edges[e.index()];
            let curve = &m.curves[edge.curve.index()];
            let range = (edge.t_start.min(edge.t_end), edge.t_start.max(edge.t_end));
            let d = |x: glam::DVec3| curve.point(curve.project(x, Some(range))).distance(x);
            let mid = (point(p) + point(q)) * 0.5;
            if d(mid) < 5.0 * tol {
                near += &format!(
                    " e{}: {:.2e} {:.2e} {:.2e}",
                    e.0,
                    d(point(p)),
                    d(mid),
                    d(point(q))
                );
            }
        }
        println!(
            "segment {i} of {:?}: uv {:?} -> {:?}, 3D length {:.3e}; near{near}",
            src,
            b.uv[p as usize],
            b.uv[q as usize],
            point(p).distance(point(q))
        );
    }
}
