//! Evaluates a face's surface: `surf_eval FILE FACE_INDEX U V`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let f = &m.faces[a[2].parse::<usize>().unwrap()];
    let (u, v): (f64, f64) = (a[3].parse().unwrap(), a[4].parse().unwrap());
    let s = m.surface(f);
    let d = s.derivs(u, v);
    println!(
        "range {:?} P {:?} N {:?}",
        s.natural_range(),
        s.point(u, v),
        d.su.cross(d.sv)
    );
}
