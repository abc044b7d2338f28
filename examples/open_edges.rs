//! Lists the boundary and non-manifold edges of each body with the faces that use them:
//! `open_edges FILE RELATIVE|tTOLERANCE [v [EDGE]]`.
use bubblemesh::mesh::assemble::assemble;
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};
use std::collections::BTreeMap;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let mut opts = MeshOptions::DEFAULT;
    // RELATIVE, or tVALUE for an absolute tolerance (mm).
    match a[2].strip_prefix('t') {
        Some(t) => opts.metric.tolerance = t.parse().unwrap(),
        None => opts.relative = Some(a[2].parse().unwrap()),
    }
    let t = tessellate(&m, &opts, None);
    if let Some(e) = a.get(4) {
        let e: usize = e.parse().unwrap();
        for (fi, f) in m.faces.iter().enumerate() {
            for (li, l) in f.loops.iter().enumerate() {
                for c in &l.coedges {
                    if let bubblemesh::model::CoedgeKind::Edge { edge, forward } = c.kind {
                        if edge.index() == e {
                            let fm = &t.faces[fi];
                            let ids: Vec<u32> = (0..t.nodes.edge_t[e].len())
                                .map(|k| t.nodes.edge_node(&m, edge, k))
                                .collect();
                            let present = ids.iter().filter(|g| fm.global.contains(g)).count();
                            println!(
                                "edge {e} used by face {fi} loop {li} forward {forward}: {} of {} nodes in the face",
                                present,
                                ids.len()
                            );
                        }
                    }
                }
            }
        }
    }
    if let Some(e) = a.get(4) {
        let e: usize = e.parse().unwrap();
        let me = &m.edges[e];
        let c = &m.curves[me.curve.index()];
        for (oi, o) in m.edges.iter().enumerate() {
            let oc = &m.curves[o.curve.index()];
            let mid = c.point(0.5 * (me.t_start + me.t_end));
            let tt = oc.project(mid, Some((o.t_start.min(o.t_end), o.t_start.max(o.t_end))));
            let d = oc.point(tt).distance(mid);
            if d < 0.5 && oi != e {
                let users: Vec<usize> = m.faces.iter().enumerate().filter(|(_, f)| f.loops.iter().flat_map(|l| &l.coedges).any(|c| matches!(c.kind, bubblemesh::model::CoedgeKind::Edge { edge, .. } if edge.index() == oi))).map(|(i, _)| i).collect();
                println!(
                    "edge {oi} #{:?} {} mid {:.2e} from edge {e}; vertices {:?}-{:?} vs {:?}-{:?}; faces {users:?}",
                    o.step_id,
                    oc.kind(),
                    d,
                    o.start,
                    o.end,
                    me.start,
                    me.end
                );
            }
        }
    }
    for fm in &t.faces {
        let mesh = &fm.uv_mesh;
        let mut open = 0;
        for tr in 0..mesh.tri.len() {
            for k in 0..3 {
                if mesh.nbr[tr][k] == bubblemesh::mesh::delaunay::NONE
                    && mesh.fixed[tr] & (1 << k) == 0
                {
                    open += 1;
                }
            }
        }
        if fm.stats.collapsed > 0 && a.len() > 3 {
            for t in &mesh.tri {
                let g = t.map(|i| fm.global.get(i as usize).copied().unwrap_or(u32::MAX - i));
                if g[0] == g[1] || g[1] == g[2] || g[2] == g[0] {
                    println!(
                        "  face {} collapsed uv triangle {:?} globals {g:?} uv {:.6?}",
                        fm.face.index(),
                        t,
                        t.map(|i| mesh.uv[i as usize])
                    );
                }
            }
        }
        if let (Some(g1), Some(g2)) = (
            std::env::var("PAIR_A")
                .ok()
                .and_then(|x| x.parse::<u32>().ok()),
            std::env::var("PAIR_B")
                .ok()
                .and_then(|x| x.parse::<u32>().ok()),
        ) {
            for t in &mesh.tri {
                let g = t.map(|i| fm.global.get(i as usize).copied().unwrap_or(u32::MAX - i));
                if g.contains(&g1) && g.contains(&g2) {
                    println!(
                        "  face {} triangle {:?} globals {g:?} uv {:.5?}",
                        fm.face.index(),
                        t,
                        t.map(|i| mesh.uv[i as usize])
                    );
                }
            }
        }
        if open > 0 || fm.stats.collapsed > 0 {
            println!(
                "face {} #{:?}: {} uv triangles, {} triangles, {} collapsed, {} unconstrained open edges",
                fm.face.index(),
                m.faces[fm.face.index()].step_id,
                mesh.tri.len(),
                fm.triangles.len(),
                fm.stats.collapsed,
                open
            );
        }
    }
    if a.len() > 3 {
        // Distinct global nodes at one position.
        let pts = &t.nodes.points;
        let mut order: Vec<usize> = (0..pts.len()).collect();
        order.sort_by(|&i, &j| pts[i].x.total_cmp(&pts[j].x));
        for w in 0..order.len() {
            for v in w + 1..order.len() {
                let (i, j) = (order[w], order[v]);
                if pts[j].x - pts[i].x > 1e-9 {
                    break;
                }
                if pts[i].distance(pts[j]) < 1e-9 {
                    let users = |g: usize| -> Vec<usize> {
                        t.faces
                            .iter()
                            .filter(|f| f.global.contains(&(g as u32)))
                            .map(|f| f.face.index())
                            .collect()
                    };
                    println!(
                        "nodes {i} and {j} coincide at {:.4}: faces {:?} / {:?}",
                        pts[i],
                        users(i),
                        users(j)
                    );
                }
            }
        }
    }
    for (bi, b) in assemble(&m, &t).into_iter().enumerate() {
        let inverse = m.bodies[bi].placement.inverse();
        let mut uses: BTreeMap<(u32, u32), Vec<(usize, bool)>> = BTreeMap::new();
        for f in &b.faces {
            for tri in &b.triangles[f.triangles.clone()] {
                for k in 0..3 {
                    let (p, q) = (tri[k], tri[(k + 1) % 3]);
                    uses.entry((p.min(q), p.max(q)))
                        .or_default()
                        .push((f.face.index(), p < q));
                }
            }
        }
        let mut by_faces: BTreeMap<String, usize> = BTreeMap::new();
        let verbose = a.len() > 3;
        for (&(p, q), u) in &uses {
            let bad = u.len() != 2 || u[0].1 == u[1].1;
            if bad && verbose {
                let mid = (b.positions[p as usize] + b.positions[q as usize]) * 0.5;
                let (mut best, mut be) = (f64::INFINITY, 0);
                for (ei, e) in m.edges.iter().enumerate() {
                    let c = &m.curves[e.curve.index()];
                    let t = c.project(mid, Some((e.t_start.min(e.t_end), e.t_start.max(e.t_end))));
                    let d = c.point(t).distance(mid);
                    if d < best {
                        best = d;
                        be = ei;
                    }
                }
                let e = &m.edges[be];
                for end in [p, q] {
                    let x = inverse.transform_point3(b.positions[end as usize]);
                    for &(fi, _) in u {
                        let fm = &t.faces[fi];
                        let near = fm
                            .points
                            .iter()
                            .map(|y| y.distance(x))
                            .fold(f64::INFINITY, f64::min);
                        println!(
                            "    vertex {end} {x:.4}: nearest point of face {fi} {near:.2e} away"
                        );
                        for (l, y) in fm.points.iter().enumerate() {
                            if y.distance(x) < 1e-6 * (1.0 + x.length()) {
                                println!(
                                    "    vertex {end} {x:.5}: face {fi} local {l} global {} ({}) uv {:.5?}",
                                    fm.global.get(l).copied().unwrap_or(u32::MAX),
                                    if l < fm.fixed() {
                                        "boundary"
                                    } else {
                                        "interior"
                                    },
                                    fm.uv_mesh.uv.get(l)
                                );
                            }
                        }
                    }
                }
                println!(
                    "  {u:?} at {mid:.4}: nearest edge {be} #{:?} ({:.2e} away), len {:.3}, nodes {}",
                    e.step_id,
                    best,
                    p.min(q),
                    t.nodes.edge_t[be].len()
                );
            }
            if bad {
                let key = u
                    .iter()
                    .map(|(f, d)| {
                        format!(
                            "{f}#{}{}",
                            m.faces[*f].step_id.unwrap_or(0),
                            if *d { "+" } else { "-" }
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(" ");
                *by_faces.entry(key).or_default() += 1;
            }
        }
        for (k, n) in by_faces {
            println!("{n:5} edges used by {k}");
        }
    }
}
