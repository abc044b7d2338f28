//! Prints the (u,v) loops of one STEP face: `cargo run --release --example face_loops FILE ID`.
use bubblemesh::model::CoedgeKind;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&args[1])).unwrap();
    let id: u64 = args[2].parse().unwrap();
    for f in m.faces.iter().filter(|f| f.step_id == Some(id)) {
        let s = m.surface(f);
        println!(
            "surface {:?} periods {:?} range {:?} same_sense {} error {:?}",
            s.kind(),
            s.periods(),
            s.natural_range(),
            f.same_sense,
            f.error
        );
        for q in args.iter().skip(3) {
            let uv: Vec<f64> = q.split(',').map(|x| x.parse().unwrap()).collect();
            let d = s.derivs(uv[0], uv[1]);
            println!(
                " at {uv:?}: p {} |su| {:.3e} |sv| {:.3e} degenerate {:?}",
                d.p,
                d.su.length(),
                d.sv.length(),
                s.degenerate_direction(uv[0], uv[1])
            );
        }
        for (li, l) in f.loops.iter().enumerate() {
            println!(" loop {li} area {:.6}", l.uv_area);
            for c in &l.coedges {
                let k = match c.kind {
                    CoedgeKind::Edge { edge, forward } => format!(
                        "edge {} (#{:?}) fwd {forward} {}",
                        edge.0,
                        m.edges[edge.index()].step_id,
                        m.edge_curve(edge).kind()
                    ),
                    CoedgeKind::Pole { vertex } => format!("pole v{}", vertex.0),
                };
                let dev = match c.kind {
                    CoedgeKind::Edge { edge, .. } => {
                        c.uv.iter()
                            .zip(&c.t)
                            .map(|(q, t)| s.point(q.x, q.y).distance(m.edge_curve(edge).point(*t)))
                            .fold(0.0, f64::max)
                    }
                    _ => 0.0,
                };
                println!(
                    "   {k}: {:?} -> {:?} ({} samples, max off {dev:.2e})",
                    c.uv.first().unwrap(),
                    c.uv.last().unwrap(),
                    c.uv.len()
                );
                if std::env::var("SAMPLES").is_ok_and(|v| v == "all")
                    || (std::env::var("SAMPLES").is_ok() && dev > 1e-2)
                {
                    if let CoedgeKind::Edge { edge, .. } = c.kind {
                        for (q, t) in c.uv.iter().zip(&c.t) {
                            println!(
                                "      t {t:.5} uv {q:?} off {:.3e} degenerate {:?}",
                                s.point(q.x, q.y).distance(m.edge_curve(edge).point(*t)),
                                s.degenerate_direction(q.x, q.y)
                            );
                        }
                    }
                }
            }
        }
    }
}
#[allow(dead_code)]
fn unused() {}
