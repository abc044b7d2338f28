//! Model healing: the repairs that need the whole model, run once between reading and
//! meshing (as BRepMesh's model healer runs before its face discretisation). The per-face
//! repairs (seams placed, poles and cuts added, loops closed, a face's sense decided by its
//! loops) happen where the face's (u, v) loops are built, in `model::loops`; this stage
//! settles what only the neighbours can tell.
//!
//! Contract: [`heal`] changes only faces the loop builder flagged, and says what it changed
//! in the model's warnings.

use super::loops::reverse_loop;
use super::{CoedgeKind, Model, VertexId};

/// Runs every model-wide repair; returns the faces changed.
pub fn heal(model: &mut Model) -> usize {
    merge_joint_vertices(model);
    settle_overruled_senses(model)
}

/// Where one coedge of a loop ends at a vertex and the next starts at another one at the
/// same point (within the model's tolerance), the two are one vertex: the loop is closed
/// there, and meshing them as two nodes would leave the edges on either side unconnected
/// (stress 3:902: OpenCASCADE's fuse of a sphere centred on a cylinder's wall wrote the
/// cylinder's seam ending at #227 and the intersection curves meeting it at #76, both at one
/// point; the cylinder and sphere meshes did not meet, a hole in a closed body). Each vertex
/// is renamed to the first of its group, with a warning; returns the vertices merged.
pub fn merge_joint_vertices(model: &mut Model) -> usize {
    let n = model.vertices.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    let ends = |model: &Model, kind: &CoedgeKind| match *kind {
        CoedgeKind::Edge { edge, forward } => {
            let e = &model.edges[edge.index()];
            if forward {
                (e.start, e.end)
            } else {
                (e.end, e.start)
            }
        }
        CoedgeKind::Pole { vertex } => (vertex, vertex),
    };
    let mut joints = vec![];
    for f in &model.faces {
        for l in &f.loops {
            let k = l.coedges.len();
            for i in 0..k {
                let (_, a) = ends(model, &l.coedges[i].kind);
                let (b, _) = ends(model, &l.coedges[(i + 1) % k].kind);
                if a != b
                    && model.vertices[a.index()]
                        .point
                        .distance(model.vertices[b.index()].point)
                        <= model.tolerance
                {
                    joints.push((a, b));
                }
            }
        }
    }
    let mut merged = 0;
    for (a, b) in joints {
        let (ra, rb) = (root(&mut parent, a.0), root(&mut parent, b.0));
        if ra != rb {
            let (keep, gone) = (ra.min(rb), ra.max(rb));
            parent[gone as usize] = keep;
            merged += 1;
            let name = |v: u32| match model.vertices[v as usize].step_id {
                Some(id) => format!("#{id}"),
                None => format!("vertex {v}"),
            };
            model.warnings.push(super::Diagnostic {
                entity: model.vertices[gone as usize].step_id,
                entity_type: Some(
                    if model.provenance.format == "step" {
                        "VERTEX_POINT"
                    } else {
                        "vertex"
                    }
                    .into(),
                ),
                message: format!(
                    "{} and {} are one point where a loop's edges meet: merged",
                    name(keep),
                    name(gone)
                ),
            });
        }
    }
    if merged == 0 {
        return 0;
    }
    let map: Vec<VertexId> = (0..n as u32)
        .map(|v| VertexId(root(&mut parent, v)))
        .collect();
    for e in &mut model.edges {
        e.start = map[e.start.index()];
        e.end = map[e.end.index()];
    }
    for f in &mut model.faces {
        for c in f
            .loops
            .iter_mut()
            .flat_map(|l| l.coedges.iter_mut())
            .chain(f.inside_curves.iter_mut())
        {
            if let CoedgeKind::Pole { vertex } = &mut c.kind {
                *vertex = map[vertex.index()];
            }
        }
        for (v, _) in &mut f.inside_vertices {
            *v = map[v.index()];
        }
    }
    merged
}

/// Where the loop builder followed a face's loops against its stated sense, but the face's
/// neighbours use its edges in the same directions as it does (so its loops, not its sense,
/// are the reversed ones: a FACE_BOUND flagged .F. that the writer did not mean, as
/// OpenCASCADE's wire-orientation fix assumes), reverses the face's loops and restores the
/// stated sense. Returns the faces changed. Runs once per model, after all faces are built.
pub fn settle_overruled_senses(model: &mut Model) -> usize {
    const MARK: &str = "the face's sense disagrees with its loops";
    let overruled: Vec<u64> = model
        .warnings
        .iter()
        .filter(|w| w.message.starts_with(MARK))
        .filter_map(|w| w.entity)
        .collect();
    if overruled.is_empty() {
        return 0;
    }
    // Every use of every edge: (face, forward).
    let mut uses: std::collections::HashMap<u32, Vec<(usize, bool)>> = Default::default();
    for (fi, f) in model.faces.iter().enumerate() {
        for c in f.loops.iter().flat_map(|l| &l.coedges) {
            if let CoedgeKind::Edge { edge, forward } = c.kind {
                uses.entry(edge.0).or_default().push((fi, forward));
            }
        }
    }
    let mut changed = 0;
    for fi in 0..model.faces.len() {
        let f = &model.faces[fi];
        if !f.step_id.is_some_and(|id| overruled.contains(&id)) {
            continue;
        }
        let (mut same, mut opposite) = (0, 0);
        for c in f.loops.iter().flat_map(|l| &l.coedges) {
            if let CoedgeKind::Edge { edge, forward } = c.kind {
                for &(g, fw) in &uses[&edge.0] {
                    if g != fi {
                        if fw == forward {
                            same += 1;
                        } else {
                            opposite += 1;
                        }
                    }
                }
            }
        }
        if same > opposite {
            let face = &mut model.faces[fi];
            face.loops = face.loops.iter().map(reverse_loop).collect();
            face.same_sense = !face.same_sense;
            let id = face.step_id;
            model.warnings.push(super::Diagnostic {
                entity: id,
                entity_type: Some("face".into()),
                message: "its neighbours use its edges as its stated sense does: its loops were reversed instead".into(),
            });
            changed += 1;
        }
    }
    changed
}
