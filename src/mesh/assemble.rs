//! Watertight assembly (paper Section 3.1): one vertex array per body, in which every model
//! vertex, edge node and face node appears once, so two faces sharing an edge use the very
//! same vertex indices along it. No welding by distance.
//!
//! Contract: [`assemble`] numbers face-interior nodes after the vertex and edge nodes, face by
//! face in id order; each body lists its faces (its part's shells, in order) with their
//! triangles over the body's own vertex array, placed by the body's transform. [`edge_check`]
//! counts boundary, non-manifold and misoriented edges of a triangle list.

use super::tessellate::{FaceStatus, Tessellation};
use crate::model::{FaceId, Model};
use glam::DVec3;
use serde::Serialize;

/// One face's part of a body mesh.
#[derive(Debug, Clone)]
pub struct BodyFace {
    pub face: FaceId,
    /// Range into the body's `triangles`.
    pub triangles: std::ops::Range<usize>,
}

/// The mesh of one placed body.
#[derive(Debug, Clone)]
pub struct BodyMesh {
    pub name: String,
    pub instance: Option<String>,
    /// Positions in model coordinates (mm), the body's placement applied.
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub faces: Vec<BodyFace>,
    pub edges: EdgeCheck,
    /// Every shell of the body is declared closed (so its mesh must be).
    pub closed: bool,
}

impl BodyMesh {
    /// Closed bodies: closed, oriented, 2-manifold, no degenerate triangle. Open bodies (loose
    /// faces, open shells) have free edges by design; they must still be manifold.
    pub fn watertight(&self) -> bool {
        if self.closed {
            self.edges.watertight()
        } else {
            self.edges.nonmanifold_edges == 0 && self.edges.degenerate_triangles == 0
        }
    }
}

/// Edge-use figures of a triangle list.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct EdgeCheck {
    /// Edges used by one triangle only.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles, or twice in the same direction.
    pub nonmanifold_edges: usize,
    /// Triangles with two equal corners or zero area.
    pub degenerate_triangles: usize,
}

impl EdgeCheck {
    pub fn watertight(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.degenerate_triangles == 0
    }
}

/// Counts the edge uses (module contract). Closed, consistently oriented and 2-manifold means
/// every directed edge is used once and its reverse once.
pub fn edge_check(positions: &[DVec3], triangles: &[[u32; 3]]) -> EdgeCheck {
    let mut half: Vec<(u32, u32, bool)> = Vec::with_capacity(triangles.len() * 3);
    let mut out = EdgeCheck::default();
    let scale = crate::geom::bbox_diagonal(positions.iter().copied()).max(1e-300);
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        if t[0] == t[1]
            || t[1] == t[2]
            || t[2] == t[0]
            || (b - a).cross(c - a).length() <= 1e-24 * scale * scale
        {
            out.degenerate_triangles += 1;
        }
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            half.push((p.min(q), p.max(q), p < q));
        }
    }
    half.sort_unstable();
    let mut i = 0;
    while i < half.len() {
        let mut j = i;
        while j < half.len() && (half[j].0, half[j].1) == (half[i].0, half[i].1) {
            j += 1;
        }
        match j - i {
            1 => out.boundary_edges += 1,
            2 if half[i].2 != half[i + 1].2 => {}
            _ => out.nonmanifold_edges += 1,
        }
        i = j;
    }
    out
}

/// Body meshes of a tessellation (module contract).
pub fn assemble(model: &Model, tess: &Tessellation) -> Vec<BodyMesh> {
    // Global ids of face-interior nodes.
    let mut base = Vec::with_capacity(tess.faces.len());
    let mut next = tess.nodes.points.len() as u32;
    for f in &tess.faces {
        base.push(next);
        next += (f.uv.len() - f.fixed()) as u32;
    }
    let total = next as usize;
    let mut local = vec![u32::MAX; total];
    let mut stamp = vec![u32::MAX; total];
    let mut out = Vec::with_capacity(model.bodies.len());
    for (bi, body) in model.bodies.iter().enumerate() {
        let part = &model.parts[body.part.index()];
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut faces = Vec::new();
        for s in &part.shells {
            for &fid in &model.shells[s.index()].faces {
                let fm = &tess.faces[fid.index()];
                let start = triangles.len();
                if !matches!(fm.status, FaceStatus::Failed(_)) {
                    let nf = fm.fixed();
                    for t in &fm.triangles {
                        let mut tri = [0u32; 3];
                        for k in 0..3 {
                            let i = t[k] as usize;
                            let g = if i < nf {
                                fm.global[i] as usize
                            } else {
                                (base[fid.index()] + (i - nf) as u32) as usize
                            };
                            if stamp[g] != bi as u32 {
                                stamp[g] = bi as u32;
                                local[g] = positions.len() as u32;
                                positions.push(body.placement.transform_point3(fm.points[i]));
                            }
                            tri[k] = local[g];
                        }
                        triangles.push(tri);
                    }
                }
                faces.push(BodyFace {
                    face: fid,
                    triangles: start..triangles.len(),
                });
            }
        }
        let edges = edge_check(&positions, &triangles);
        let closed = part.shells.iter().all(|s| model.shells[s.index()].closed);
        out.push(BodyMesh {
            closed,
            name: body.name.clone(),
            instance: body.instance.clone(),
            positions,
            triangles,
            faces,
            edges,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tetrahedron is closed; one triangle fewer leaves three boundary edges; a flipped
    /// triangle makes its three edges used twice in one direction.
    #[test]
    fn edge_check_on_a_tetrahedron() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let mut t = vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];
        assert!(edge_check(&p, &t).watertight());
        let open = edge_check(&p, &t[..3]);
        assert_eq!((open.boundary_edges, open.nonmanifold_edges), (3, 0));
        t[3] = [0, 2, 3];
        let bad = edge_check(&p, &t);
        assert_eq!((bad.boundary_edges, bad.nonmanifold_edges), (0, 3));
    }
}
