//! Model healing: the repairs that need the whole model, run once between reading and
//! meshing (as BRepMesh's model healer runs before its face discretisation). The per-face
//! repairs (seams placed, poles and cuts added, loops closed, a face's sense decided by its
//! loops) happen where the face's (u, v) loops are built, in `model::loops`; this stage
//! settles what only the neighbours can tell.
//!
//! Contract: [`heal`] changes only faces the loop builder flagged, and says what it changed
//! in the model's warnings.

use super::loops::reverse_loop;
use super::{CoedgeKind, Model};

/// Runs every model-wide repair; returns the faces changed.
pub fn heal(model: &mut Model) -> usize {
    settle_overruled_senses(model)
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
