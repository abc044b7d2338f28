//! PLY (binary little-endian 1.0) for learning pipelines: one vertex list over all bodies
//! (welded per body), millimetres, CAD axes, and per triangle its B-rep face (`face_id`, the
//! face's index in the model, as the report's `face`) and its body (`body_id`, the index in
//! the report's `body_reports`).
//!
//! Written by hand: a text header and fixed records; the PLY crates on crates.io are
//! unmaintained or read-only. Contract: a pure function of the meshes.

use crate::mesh::assemble::BodyMesh;
use std::io::Write;

/// Writes every body into one PLY stream.
pub fn write_ply(bodies: &[BodyMesh], w: &mut dyn Write) -> std::io::Result<()> {
    let vertices: usize = bodies.iter().map(|b| b.positions.len()).sum();
    let faces: usize = bodies.iter().map(|b| b.triangles.len()).sum();
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment bubblemesh {} millimetres, CAD axes\n\
         comment face_id: the B-rep face (the report's face index); body_id: the report's body\n\
         element vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {faces}\nproperty list uchar int vertex_indices\nproperty int face_id\n\
         property int body_id\nend_header\n",
        env!("CARGO_PKG_VERSION")
    )?;
    for b in bodies {
        for p in &b.positions {
            for x in [p.x, p.y, p.z] {
                w.write_all(&(x as f32).to_le_bytes())?;
            }
        }
    }
    let mut offset = 0u32;
    for (body, b) in bodies.iter().enumerate() {
        for f in &b.faces {
            for t in &b.triangles[f.triangles.clone()] {
                let mut record = [0u8; 1 + 12 + 8];
                record[0] = 3;
                for (k, i) in t.iter().enumerate() {
                    record[1 + 4 * k..5 + 4 * k].copy_from_slice(&(i + offset).to_le_bytes());
                }
                record[13..17].copy_from_slice(&(f.face.index() as i32).to_le_bytes());
                record[17..21].copy_from_slice(&(body as i32).to_le_bytes());
                w.write_all(&record)?;
            }
        }
        offset += b.positions.len() as u32;
    }
    Ok(())
}
