//! Wavefront OBJ: `o` per body, `g` per face (named after its STEP id), positions welded per
//! body (the watertight topology), millimetres, CAD axes; optionally `vn` per face vertex (the
//! exact surface normals, so split along face boundaries) referenced as `f v//vn`.
//!
//! Contract: the output is a pure function of the meshes (fixed float formatting), so equal
//! meshes give byte-identical files.

use crate::mesh::assemble::BodyMesh;
use crate::model::Model;
use std::io::Write;

fn clean(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_whitespace() || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect();
    if s.is_empty() { "unnamed".into() } else { s }
}

/// Writes all bodies into one OBJ stream.
pub fn write_obj(
    model: &Model,
    bodies: &[BodyMesh],
    normals: bool,
    w: &mut dyn Write,
) -> std::io::Result<()> {
    writeln!(w, "# bubblemesh {} (mm)", env!("CARGO_PKG_VERSION"))?;
    let mut offset = 1usize;
    let mut normal_offset = 1usize;
    for (bi, b) in bodies.iter().enumerate() {
        writeln!(w, "o {}", clean(&format!("{bi}_{}", b.label())))?;
        for p in &b.positions {
            writeln!(w, "v {:.9} {:.9} {:.9}", p.x, p.y, p.z)?;
        }
        for f in &b.faces {
            let face = &model.faces[f.face.index()];
            let label = match face.step_id {
                Some(id) => format!("face{}_#{id}", f.face.0),
                None => format!("face{}", f.face.0),
            };
            writeln!(w, "g {}", clean(&label))?;
            let tris = &b.triangles[f.triangles.clone()];
            if normals {
                for n in &f.normals {
                    writeln!(w, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z)?;
                }
                for (t, l) in tris.iter().zip(f.local_triangles(&b.triangles)) {
                    let [a, b, c] =
                        [0, 1, 2].map(|k| (t[k] as usize + offset, l[k] as usize + normal_offset));
                    writeln!(w, "f {}//{} {}//{} {}//{}", a.0, a.1, b.0, b.1, c.0, c.1)?;
                }
                normal_offset += f.normals.len();
            } else {
                for t in tris {
                    let [a, b, c] = t.map(|i| i as usize + offset);
                    writeln!(w, "f {a} {b} {c}")?;
                }
            }
        }
        offset += b.positions.len();
    }
    Ok(())
}
