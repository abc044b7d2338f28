//! Brute-force closest point check: `probe FILE FACE_ID EDGE_STEP_ID`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let fid: u64 = a[2].parse().unwrap();
    let eid: u64 = a[3].parse().unwrap();
    let f = m.faces.iter().find(|f| f.step_id == Some(fid)).unwrap();
    let s = m.surface(f);
    let e = m.edges.iter().find(|e| e.step_id == Some(eid)).unwrap();
    let c = &m.curves[e.curve.index()];
    let [ru, rv] = s.natural_range();
    for k in 0..5 {
        let t = e.t_start + (e.t_end - e.t_start) * (k as f64 + 0.5) / 5.0;
        let p = c.point(t);
        let q = s.project(p, None);
        let mut best = f64::INFINITY;
        let n = 400;
        for i in 0..=n {
            for j in 0..=n * 4 {
                let u = ru.0 + (ru.1 - ru.0) * i as f64 / n as f64;
                let v = rv.0 + (rv.1 - rv.0) * j as f64 / (4 * n) as f64;
                best = best.min(s.point(u, v).distance(p));
            }
        }
        println!(
            "t {t:.4}: project -> {q:?} dist {:.3e}; brute force min {best:.3e}",
            s.point(q.x, q.y).distance(p)
        );
    }
}
