//! Watertight assembly (paper Section 3.1): one vertex array per body, in which every model
//! vertex, edge node and face node appears once, so two faces sharing an edge use the very
//! same vertex indices along it. No welding by distance.
//!
//! Contract: [`assemble`] numbers face-interior nodes after the vertex and edge nodes, face by
//! face in id order; each body lists its faces (its part's shells, in order) with their
//! triangles over the body's own vertex array, placed by the body's transform. [`edge_check`]
//! counts boundary, non-manifold and misoriented edges of a triangle list. Faces that run
//! along a shared edge the same way as their neighbour are turned over (`mesh::orient`) and
//! listed in `flipped`.

use super::tessellate::{FaceStatus, Tessellation};
use crate::model::{FaceId, Model};
use glam::DVec3;
use serde::Serialize;

/// One face's part of a body mesh.
#[derive(Debug, Clone)]
pub struct BodyFace {
    /// Which face.
    pub face: FaceId,
    /// Range into the body's `triangles`.
    pub triangles: std::ops::Range<usize>,
    /// The body vertices this face uses, in order of first use by its triangles.
    pub vertices: Vec<u32>,
    /// Unit normal of the face at each of `vertices`, out of the material: the exact surface
    /// normal (flipped where the face's sense is against its surface's), or where the surface
    /// has none (a pole, a cone's apex) the area-weighted mean of the face's triangles there.
    pub normals: Vec<DVec3>,
    /// The chord tolerance it was meshed to, mm.
    pub tolerance: f64,
    /// Its largest sampled chord error, mm: what is left of the tolerance is how far a writer
    /// may move its vertices (quantization) with the face still within it.
    pub max_chord_error: f64,
}

impl BodyFace {
    /// The face's triangles (`triangles` is its body's list) over its own vertex list: index k
    /// is `vertices[k]` with normal `normals[k]`.
    pub fn local_triangles(&self, triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
        let slot: std::collections::HashMap<u32, u32> = self
            .vertices
            .iter()
            .enumerate()
            .map(|(k, &v)| (v, k as u32))
            .collect();
        triangles[self.triangles.clone()]
            .iter()
            .map(|t| t.map(|i| slot[&i]))
            .collect()
    }
}

/// The mesh of one placed body.
#[derive(Debug, Clone)]
pub struct BodyMesh {
    /// The STEP product.
    pub name: String,
    /// The assembly usage it is placed by, if any.
    pub instance: Option<String>,
    /// Positions in model coordinates (mm), the body's placement applied.
    pub positions: Vec<DVec3>,
    /// Triangles over `positions`, oriented out of the material.
    pub triangles: Vec<[u32; 3]>,
    /// Each face's part.
    pub faces: Vec<BodyFace>,
    /// Its edge counts.
    pub edges: EdgeCheck,
    /// Every shell of the body is declared closed (so its mesh must be).
    pub closed: bool,
    /// Faces turned over to agree with their neighbours (`mesh::orient`).
    pub flipped: Vec<FaceId>,
    /// The model edges of its faces as polylines over `positions`: the very nodes the faces
    /// share along them, in the order the faces' loops first use each edge.
    pub brep_edges: Vec<BodyEdge>,
}

/// One model edge of a body, as the mesh has it.
#[derive(Debug, Clone)]
pub struct BodyEdge {
    /// Which edge.
    pub edge: crate::model::EdgeId,
    /// Its nodes from start to end, as body vertices; runs broken where a node has no
    /// triangle in this body (a failed face on both sides).
    pub runs: Vec<Vec<u32>>,
}

impl BodyMesh {
    /// Its name in outputs ([`crate::model::instance_label`]).
    pub fn label(&self) -> String {
        crate::model::instance_label(&self.name, self.instance.as_deref())
    }

    /// Closed bodies: closed, oriented, 2-manifold, no degenerate triangle. Open bodies (loose
    /// faces, open shells) have free edges by design; they must still be manifold.
    ///
    /// Either way every face of the body must have triangles: a face with none is a hole,
    /// whatever the edges of the others say.
    pub fn watertight(&self) -> bool {
        let edges = if self.closed {
            self.edges.watertight()
        } else {
            self.edges.nonmanifold_edges == 0 && self.edges.degenerate_triangles == 0
        };
        edges && self.empty_faces() == 0
    }

    /// Faces of the body with no triangles.
    pub fn empty_faces(&self) -> usize {
        self.faces.iter().filter(|f| f.triangles.is_empty()).count()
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
    /// Closed bodies closed, oriented and 2-manifold with no degenerate triangle; open bodies manifold.
    pub fn watertight(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.degenerate_triangles == 0
    }
}

/// The faces of `body` whose triangles use one of its boundary or non-manifold edges, with
/// how many of each they touch, in face order: where a body that should be closed is not.
/// Boundary edges for which `explained` holds (body vertex pairs, low first) are not counted.
pub fn faces_at_open_edges(
    body: &BodyMesh,
    explained: &dyn Fn((u32, u32)) -> bool,
) -> Vec<(FaceId, usize, usize)> {
    let mut owner = vec![0usize; body.triangles.len()];
    for (k, f) in body.faces.iter().enumerate() {
        owner[f.triangles.clone()].fill(k);
    }
    let mut counts = vec![(0usize, 0usize); body.faces.len()];
    let mut faces = Vec::new();
    for_each_edge(&body.triangles, |kind, uses, pair| {
        if kind == EdgeKind::Manifold || (kind == EdgeKind::Boundary && explained(pair)) {
            return;
        }
        faces.clear();
        faces.extend(uses.iter().map(|&t| owner[t as usize]));
        faces.sort_unstable();
        faces.dedup();
        for &k in &faces {
            if kind == EdgeKind::Boundary {
                counts[k].0 += 1;
            } else {
                counts[k].1 += 1;
            }
        }
    });
    body.faces
        .iter()
        .zip(counts)
        .filter(|(_, (b, n))| b + n > 0)
        .map(|(f, (b, n))| (f.face, b, n))
        .collect()
}

/// How a mesh edge is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EdgeKind {
    /// By two triangles running it opposite ways.
    Manifold,
    /// By one triangle.
    Boundary,
    /// By more than two, or by two running it the same way.
    NonManifold,
}

/// Calls `visit` once per undirected edge of `triangles` with how it is used and the
/// triangles (indices) using it: every directed edge of a closed, consistently oriented
/// 2-manifold is used once and its reverse once.
fn for_each_edge(triangles: &[[u32; 3]], mut visit: impl FnMut(EdgeKind, &[u32], (u32, u32))) {
    let mut half: Vec<(u32, u32, bool, u32)> = Vec::with_capacity(triangles.len() * 3);
    for (ti, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            half.push((p.min(q), p.max(q), p < q, ti as u32));
        }
    }
    half.sort_unstable();
    let mut uses = Vec::new();
    let mut i = 0;
    while i < half.len() {
        let mut j = i;
        while j < half.len() && (half[j].0, half[j].1) == (half[i].0, half[i].1) {
            j += 1;
        }
        let kind = match j - i {
            1 => EdgeKind::Boundary,
            2 if half[i].2 != half[i + 1].2 => EdgeKind::Manifold,
            _ => EdgeKind::NonManifold,
        };
        uses.clear();
        uses.extend(half[i..j].iter().map(|h| h.3));
        visit(kind, &uses, (half[i].0, half[i].1));
        i = j;
    }
}

/// Counts the edge uses (module contract). Closed, consistently oriented and 2-manifold means
/// every directed edge is used once and its reverse once.
pub fn edge_check(positions: &[DVec3], triangles: &[[u32; 3]]) -> EdgeCheck {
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
    }
    for_each_edge(triangles, |kind, _, _| match kind {
        EdgeKind::Manifold => {}
        EdgeKind::Boundary => out.boundary_edges += 1,
        EdgeKind::NonManifold => out.nonmanifold_edges += 1,
    });
    out
}

/// Body meshes of a tessellation (module contract).
pub fn assemble(model: &Model, tess: &Tessellation) -> Vec<BodyMesh> {
    // Global ids of face-interior nodes.
    let mut base = Vec::with_capacity(tess.faces.len());
    let mut next = tess.nodes.points.len() as u32;
    for f in &tess.faces {
        base.push(next);
        next += (f.uv().len() - f.fixed()) as u32;
    }
    let total = next as usize;
    let mut local = vec![u32::MAX; total];
    let mut stamp = vec![u32::MAX; total];
    // Which face of which body last used each node (its first use in a face lists it there).
    let mut face_stamp = vec![u32::MAX; total];
    let mut face_seq = 0u32;
    let mut out = Vec::with_capacity(model.bodies.len());
    for (bi, body) in model.bodies.iter().enumerate() {
        let part = &model.parts[body.part.index()];
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut faces = Vec::new();
        let linear = body.placement.matrix3;
        let normal_map = linear.inverse().transpose();
        let mirrored = linear.determinant() < 0.0;
        for s in &part.shells {
            for &fid in &model.shells[s.index()].faces {
                let fm = &tess.faces[fid.index()];
                let start = triangles.len();
                // Face node of each of the face's vertices, in first-use order.
                let mut used = Vec::new();
                if !matches!(fm.status, FaceStatus::Failed(_)) {
                    let nf = fm.fixed();
                    face_seq += 1;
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
                            if face_stamp[g] != face_seq {
                                face_stamp[g] = face_seq;
                                used.push((local[g], i));
                            }
                        }
                        if mirrored {
                            tri.swap(1, 2);
                        }
                        triangles.push(tri);
                    }
                }
                let face = &model.faces[fid.index()];
                let normals = face_normals(
                    model.surface(face),
                    face.same_sense,
                    fm.uv(),
                    &used,
                    &positions,
                    &triangles[start..],
                    normal_map,
                );
                faces.push(BodyFace {
                    face: fid,
                    triangles: start..triangles.len(),
                    vertices: used.iter().map(|&(v, _)| v).collect(),
                    normals,
                    tolerance: tess.tolerances[fid.index()],
                    max_chord_error: fm.stats.max_chord_error,
                });
            }
        }
        let closed = part.shells.iter().all(|s| model.shells[s.index()].closed);
        let ranges: Vec<_> = faces.iter().map(|f| f.triangles.clone()).collect();
        let mut flipped = Vec::new();
        for (f, turn) in faces.iter_mut().zip(super::orient::orient_faces(
            &positions, &triangles, &ranges, closed,
        )) {
            if turn {
                for t in &mut triangles[f.triangles.clone()] {
                    t.swap(1, 2);
                }
                for n in &mut f.normals {
                    *n = -*n;
                }
                flipped.push(f.face);
            }
        }
        let edges = edge_check(&positions, &triangles);
        // The model edges of the part's faces, each once, with the body's vertex of each node.
        let mut brep_edges: Vec<BodyEdge> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for s in &part.shells {
            for &fid in &model.shells[s.index()].faces {
                let face = &model.faces[fid.index()];
                let coedges = face
                    .loops
                    .iter()
                    .flat_map(|l| &l.coedges)
                    .chain(&face.inside_curves);
                for c in coedges {
                    let crate::model::CoedgeKind::Edge { edge, .. } = c.kind else {
                        continue;
                    };
                    if !seen.insert(edge) || edge.index() >= tess.nodes.edge_t.len() {
                        continue;
                    }
                    let mut runs: Vec<Vec<u32>> = vec![vec![]];
                    for k in 0..tess.nodes.edge_t[edge.index()].len() {
                        let g = tess.nodes.edge_node(model, edge, k) as usize;
                        if stamp[g] == bi as u32 {
                            runs.last_mut().expect("a run").push(local[g]);
                        } else if !runs.last().expect("a run").is_empty() {
                            runs.push(vec![]);
                        }
                    }
                    runs.retain(|r| r.len() >= 2);
                    if !runs.is_empty() {
                        brep_edges.push(BodyEdge { edge, runs });
                    }
                }
            }
        }
        out.push(BodyMesh {
            brep_edges,
            closed,
            name: body.name.clone(),
            instance: body.instance.clone(),
            positions,
            triangles,
            faces,
            edges,
            flipped,
        });
    }
    out
}

/// Vertex normals of one face (see [`BodyFace::normals`]) in body coordinates: `normal_map`
/// takes surface normals there, `positions` are placed already. `used` lists the face's
/// (body vertex, face node) pairs.
fn face_normals(
    surface: &crate::geom::Surface,
    same_sense: bool,
    uv: &[glam::DVec2],
    used: &[(u32, usize)],
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    normal_map: glam::DMat3,
) -> Vec<DVec3> {
    let sign = if same_sense { 1.0 } else { -1.0 };
    let mut normals: Vec<Option<DVec3>> = used
        .iter()
        .map(|&(_, i)| {
            let d = surface.derivs(uv[i].x, uv[i].y);
            let n = d.su.cross(d.sv);
            (n.length() > 1e-8 * d.su.length() * d.sv.length() && n.is_finite())
                .then(|| (normal_map * (sign * n)).normalize())
        })
        .collect();
    if normals.iter().any(Option::is_none) {
        // Where the surface has no normal, the mean of the incident triangles' (the face's
        // triangles are already oriented out of the material).
        let slot: std::collections::HashMap<u32, usize> =
            used.iter().enumerate().map(|(k, &(v, _))| (v, k)).collect();
        let mut sum = vec![DVec3::ZERO; used.len()];
        for t in triangles {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let n = (b - a).cross(c - a);
            for i in t {
                sum[slot[i]] += n;
            }
        }
        for (n, s) in normals.iter_mut().zip(sum) {
            if n.is_none() {
                *n = Some(s.normalize_or(DVec3::Z));
            }
        }
    }
    normals.into_iter().map(|n| n.unwrap_or(DVec3::Z)).collect()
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
