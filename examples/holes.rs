//! Explains boundary edges of a closed body: `holes FILE TOL`.
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};
use std::collections::HashMap;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let m = bubblemesh::io::read_model(std::path::Path::new(&a[1])).unwrap();
    let opts = MeshOptions::with_tolerance(a[2].parse().unwrap());
    let t = tessellate(&m, &opts, None);
    let mut base = vec![];
    let mut next = t.nodes.points.len() as u32;
    for f in &t.faces {
        base.push(next);
        next += (f.uv.len() - f.fixed()) as u32;
    }
    let gid = |fi: usize, i: u32| -> u32 {
        let f = &t.faces[fi];
        if (i as usize) < f.fixed() {
            f.global[i as usize]
        } else {
            base[fi] + i - f.fixed() as u32
        }
    };
    let mut dir: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (fi, f) in t.faces.iter().enumerate() {
        for tr in &f.triangles {
            for k in 0..3 {
                dir.entry((gid(fi, tr[k]), gid(fi, tr[(k + 1) % 3])))
                    .or_default()
                    .push(fi);
            }
        }
    }
    let mut n = 0;
    for (&(p, q), fs) in &dir {
        if dir.contains_key(&(q, p)) || n > 8 {
            continue;
        }
        n += 1;
        let holders: Vec<usize> = t
            .faces
            .iter()
            .enumerate()
            .filter(|(_, f)| f.global.contains(&p) && f.global.contains(&q))
            .map(|(i, _)| i)
            .collect();
        println!(
            "edge {p}->{q} in face {:?}; faces holding both: {:?}",
            fs, holders
        );
        for &h in &holders {
            let f = &t.faces[h];
            let ip: Vec<usize> = (0..f.fixed()).filter(|&i| f.global[i] == p).collect();
            let iq: Vec<usize> = (0..f.fixed()).filter(|&i| f.global[i] == q).collect();
            let mesh_edge = f.uv_mesh.edges().iter().any(|e| {
                (ip.contains(&(e.0 as usize)) && iq.contains(&(e.1 as usize)))
                    || (iq.contains(&(e.0 as usize)) && ip.contains(&(e.1 as usize)))
            });
            println!(
                "   face {h} {}: p at {:?} q at {:?} mesh edge {mesh_edge} collapsed {} status {:?}",
                m.surface(&m.faces[h]).kind().name(),
                ip.iter().map(|&i| f.uv[i]).collect::<Vec<_>>(),
                iq.iter().map(|&i| f.uv[i]).collect::<Vec<_>>(),
                f.stats.collapsed,
                f.status
            );
        }
    }
}
