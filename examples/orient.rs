//! Counts triangles whose normal opposes the face's normal: `orient FILE TOL`.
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
    let t = tessellate(&m, &opts, None);
    for fm in &t.faces {
        let f = &m.faces[fm.face.index()];
        let s = m.surface(f);
        let (mut good, mut bad) = (0, 0);
        for tr in &fm.triangles {
            let [p, q, r] = tr.map(|i| fm.points[i as usize]);
            let uv = (fm.uv[tr[0] as usize] + fm.uv[tr[1] as usize] + fm.uv[tr[2] as usize]) / 3.0;
            let n = s.normal(uv.x, uv.y) * if f.same_sense { 1.0 } else { -1.0 };
            if (q - p).cross(r - p).dot(n) > 0.0 {
                good += 1
            } else {
                bad += 1
            }
        }
        if bad > 0 {
            println!(
                "face {} #{:?} {}: {good} good {bad} bad",
                fm.face.0,
                f.step_id,
                s.kind().name()
            );
        }
    }
}
