//! STL, binary (the default: 50 bytes a triangle) or ASCII: millimetres, CAD axes, every
//! triangle with its own unit normal, wound counter-clockwise seen from outside (the bodies'
//! triangles are oriented out of the material, so a slicer takes the file as it is).
//!
//! Written by hand rather than with stl_io: the format is a header, a count and fixed
//! 50-byte records, and stl_io writes binary only and wants its own triangle type copied
//! from ours. Contract: a pure function of the meshes (equal meshes, equal bytes).

use crate::mesh::assemble::BodyMesh;
use glam::DVec3;
use std::io::Write;

/// The unit normal of a triangle by the right-hand rule (zero when degenerate).
fn facet_normal(p: [DVec3; 3]) -> DVec3 {
    (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero()
}

fn corners(b: &BodyMesh, t: &[u32; 3]) -> [DVec3; 3] {
    t.map(|i| b.positions[i as usize])
}

/// Binary STL of `bodies`, the header naming the model.
pub fn write_binary(name: &str, bodies: &[&BodyMesh], w: &mut dyn Write) -> std::io::Result<()> {
    let mut header = [b' '; 80];
    let text = format!("bubblemesh {} mm: {name}", env!("CARGO_PKG_VERSION"));
    // A header starting "solid" makes some readers take the file for ASCII.
    let text = text.trim_start_matches("solid");
    for (h, c) in header.iter_mut().zip(text.bytes()) {
        *h = c;
    }
    w.write_all(&header)?;
    let count: usize = bodies.iter().map(|b| b.triangles.len()).sum();
    let count = u32::try_from(count)
        .map_err(|_| std::io::Error::other("more than 2^32 triangles: STL cannot count them"))?;
    w.write_all(&count.to_le_bytes())?;
    let mut record = [0u8; 50];
    for b in bodies {
        for t in &b.triangles {
            let p = corners(b, t);
            let n = facet_normal(p);
            for (k, v) in [n, p[0], p[1], p[2]].iter().enumerate() {
                for (c, x) in [v.x, v.y, v.z].iter().enumerate() {
                    let at = 12 * k + 4 * c;
                    record[at..at + 4].copy_from_slice(&(*x as f32).to_le_bytes());
                }
            }
            w.write_all(&record)?;
        }
    }
    Ok(())
}

/// ASCII STL: one `solid` named after the model, every body's triangles in it.
pub fn write_ascii(name: &str, bodies: &[&BodyMesh], w: &mut dyn Write) -> std::io::Result<()> {
    let name: String = name
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    writeln!(w, "solid {name}")?;
    for b in bodies {
        for t in &b.triangles {
            let p = corners(b, t);
            let n = facet_normal(p);
            writeln!(
                w,
                "  facet normal {:e} {:e} {:e}",
                n.x as f32, n.y as f32, n.z as f32
            )?;
            writeln!(w, "    outer loop")?;
            for v in p {
                writeln!(
                    w,
                    "      vertex {:e} {:e} {:e}",
                    v.x as f32, v.y as f32, v.z as f32
                )?;
            }
            writeln!(w, "    endloop")?;
            writeln!(w, "  endfacet")?;
        }
    }
    writeln!(w, "endsolid {name}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::assemble::EdgeCheck;

    fn tetrahedron() -> BodyMesh {
        BodyMesh {
            name: "tet".into(),
            instance: None,
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
            // Outward: the base (z = 0) seen from below is counter-clockwise.
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
            faces: vec![],
            edges: EdgeCheck::default(),
            closed: true,
            flipped: vec![],
            brep_edges: vec![],
        }
    }

    /// 84 + 50 per triangle bytes; the base's normal points down (out of the solid); the
    /// header never starts with "solid".
    #[test]
    fn binary_records_carry_outward_normals() {
        let mut out = Vec::new();
        write_binary("solid tet", &[&tetrahedron()], &mut out).unwrap();
        assert_eq!(out.len(), 84 + 4 * 50);
        assert!(!out.starts_with(b"solid"));
        assert_eq!(u32::from_le_bytes(out[80..84].try_into().unwrap()), 4);
        let f = |at: usize| f32::from_le_bytes(out[at..at + 4].try_into().unwrap());
        assert_eq!([f(84), f(88), f(92)], [0.0, 0.0, -1.0]);
        // Every normal points away from the centroid (0.25, 0.25, 0.25).
        for k in 0..4 {
            let r = 84 + 50 * k;
            let n = DVec3::new(f(r) as f64, f(r + 4) as f64, f(r + 8) as f64);
            let c = DVec3::new(f(r + 12) as f64, f(r + 16) as f64, f(r + 20) as f64);
            assert!(n.dot(c - DVec3::splat(0.25)) > 0.0, "facet {k}");
        }
    }

    #[test]
    fn ascii_has_one_facet_per_triangle() {
        let mut out = Vec::new();
        write_ascii("my part", &[&tetrahedron()], &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with("solid my_part\n") && text.ends_with("endsolid my_part\n"));
        assert_eq!(text.matches("facet normal").count(), 4);
        assert_eq!(text.matches("vertex").count(), 12);
    }
}
