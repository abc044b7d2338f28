//! Prints each face's stated sense against its outer loop's turning: `senses FILE`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    for (i, f) in m.faces.iter().enumerate() {
        let area = f.loops.first().map(|l| l.uv_area).unwrap_or(0.0);
        let flag = if (area > 0.0) != f.same_sense {
            "DISAGREE"
        } else {
            ""
        };
        println!(
            "face {i} #{:?} {} same_sense {} outer area {area:.4} loops {} {flag}",
            f.step_id,
            m.surface(f).kind().name(),
            f.same_sense,
            f.loops.len()
        );
    }
}
