//! Zero-width slits: two edges of one face that run together, closer than the tolerance,
//! along a stretch, where a tangential boolean left a slit of (almost) no width. Stress model
//! 1:15: a plane face's edges #21 and #559 lie 0.3 um apart over 6 mm at a 0.043 mm
//! tolerance. Packed on its own, each edge puts its nodes elsewhere, and as each chord strays
//! from its curve more than the slit is wide, the chords of the two cross all along and the
//! face cannot be triangulated ("boundary segments cross").
//!
//! Contract: [`match_slits`] takes each pair of edges of a face (the lower id leads) and,
//! wherever at least two consecutive interior nodes of the second lie within `near(face)` of
//! the first, replaces them by the feet on the second of the first's nodes in that stretch
//! (the nodes around the stretch, the ends and pinned nodes stay). Both edges then have one
//! set of node positions along the slit, the slit's width apart, and their chords run side
//! by side. An edge is moved at most once (by its first pair), so the result does not depend
//! on the order moves would otherwise cascade in; faces and pairs are taken in id order.
//! Where the two curves are one (1:15), the matched nodes meet at one (u, v):
//! `boundary::separate_slit_nodes` parts them by a hair for the triangulation.

use super::edges::EdgeNodes;
use crate::model::{CoedgeKind, EdgeId, FaceId, Model};
use glam::DVec3;

/// Moves the nodes of the second edge of each slit (module contract).
pub fn match_slits(model: &Model, edges: &mut [EdgeNodes], near: &dyn Fn(FaceId) -> f64) {
    let mut moved = vec![false; model.edges.len()];
    for (fi, face) in model.faces.iter().enumerate() {
        if face.error.is_some() {
            continue;
        }
        let near = near(FaceId(fi as u32));
        if !(near > 0.0) {
            continue;
        }
        let mut ids: Vec<EdgeId> = face
            .loops
            .iter()
            .flat_map(|l| &l.coedges)
            .filter_map(|c| match c.kind {
                CoedgeKind::Edge { edge, .. } => Some(edge),
                _ => None,
            })
            .collect();
        ids.sort_unstable_by_key(|e| e.0);
        ids.dedup();
        let boxes: Vec<(DVec3, DVec3)> = ids
            .iter()
            .map(|e| node_box(model, &edges[e.index()], near))
            .collect();
        for (i, &a) in ids.iter().enumerate() {
            for (j, &b) in ids.iter().enumerate().skip(i + 1) {
                if moved[b.index()] || !overlap(boxes[i], boxes[j]) {
                    continue;
                }
                let lead = edges[a.index()].t.clone();
                if follow(model, a, &lead, &mut edges[b.index()], near) {
                    moved[b.index()] = true;
                }
            }
        }
    }
}

/// The box of an edge's nodes, padded by `pad` and by the largest chord (a chord's middle
/// can be that far from its ends).
fn node_box(model: &Model, nodes: &EdgeNodes, pad: f64) -> (DVec3, DVec3) {
    let curve = &model.curves[model.edges[nodes.edge.index()].curve.index()];
    let points: Vec<DVec3> = nodes.t.iter().map(|&t| curve.point(t)).collect();
    let chord = points
        .windows(2)
        .map(|w| w[0].distance(w[1]))
        .fold(0.0, f64::max);
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let grow = DVec3::splat(pad + chord);
    (lo - grow, hi + grow)
}

fn overlap(a: (DVec3, DVec3), b: (DVec3, DVec3)) -> bool {
    a.0.cmple(b.1).all() && b.0.cmple(a.1).all()
}

/// Distance from `p` to the edge `e`'s curve within the edge, and the foot's parameter.
fn foot(model: &Model, e: EdgeId, p: DVec3) -> (f64, f64) {
    let edge = &model.edges[e.index()];
    let curve = &model.curves[edge.curve.index()];
    // Low end first, as `pins` projects: a circle's foot is wrapped into the period that
    // starts there.
    let (t0, t1) = (edge.t_start, edge.t_end);
    let t = curve.project(p, Some((t0.min(t1), t0.max(t1))));
    (curve.point(t).distance(p), t)
}

/// Moves the interior nodes of `follower` that run along edge `lead_id` (its nodes `lead`)
/// onto the feet of the lead's nodes; returns whether any moved.
fn follow(
    model: &Model,
    lead_id: EdgeId,
    lead: &[f64],
    follower: &mut EdgeNodes,
    near: f64,
) -> bool {
    let f_id = follower.edge;
    let f_curve = &model.curves[model.edges[f_id.index()].curve.index()];
    let l_curve = &model.curves[model.edges[lead_id.index()].curve.index()];
    let t = &follower.t;
    let n = t.len();
    if n < 4 {
        return false;
    }
    let pinned = |x: f64| follower.pins.iter().any(|p| p.0 == x);
    let close: Vec<bool> = (0..n)
        .map(|k| {
            k > 0
                && k + 1 < n
                && !pinned(t[k])
                && foot(model, lead_id, f_curve.point(t[k])).0 <= near
        })
        .collect();
    // Runs of at least two close interior nodes, replaced from the last so the indices of
    // the earlier ones hold.
    let mut runs = Vec::new();
    let mut k = 1;
    while k + 1 < n {
        if close[k] {
            let start = k;
            while k + 1 < n && close[k] {
                k += 1;
            }
            if k - start >= 2 {
                runs.push((start, k - 1));
            }
        } else {
            k += 1;
        }
    }
    if runs.is_empty() {
        return false;
    }
    let increasing = t[n - 1] > t[0];
    let mut new_t = follower.t.clone();
    let mut changed = false;
    for &(k0, k1) in runs.iter().rev() {
        // The span strictly between the nodes around the run, a little inside so no new
        // node lands on them.
        let (lo, hi) = (new_t[k0 - 1], new_t[k1 + 1]);
        let margin = 1e-3 * (hi - lo).abs();
        let inside = |s: f64| {
            if increasing {
                s > lo + margin && s < hi - margin
            } else {
                s < lo - margin && s > hi + margin
            }
        };
        let mut feet: Vec<f64> = lead
            .iter()
            .filter_map(|&s| {
                let (d, tf) = foot(model, f_id, l_curve.point(s));
                (d <= near && inside(tf)).then_some(tf)
            })
            .collect();
        feet.sort_unstable_by(|a, b| a.total_cmp(b));
        if !increasing {
            feet.reverse();
        }
        feet.dedup_by(|a, b| (*a - *b).abs() <= margin);
        if feet.is_empty() {
            continue;
        }
        new_t.splice(k0..=k1, feet);
        changed = true;
    }
    if changed {
        follower.t = new_t;
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Curve;
    use crate::model::{Edge, Vertex};

    /// Two lines 1e-4 apart along x from 0 to 10 (a slit), nodes of the first at every unit,
    /// of the second at odd places: the second's interior nodes (1.3 .. 8.7) give way to the
    /// feet of the first's (1 .. 9), its ends stay; a third line 1 away is left alone.
    #[test]
    fn nodes_of_a_slit_follow_the_first_edge() {
        let mut model = Model::default();
        let edge = |model: &mut Model, y: f64| {
            let c = model.add_curve(Curve::Line {
                origin: DVec3::new(0.0, y, 0.0),
                dir: DVec3::X,
            });
            model.vertices.push(Vertex {
                point: DVec3::new(0.0, y, 0.0),
                step_id: None,
            });
            model.vertices.push(Vertex {
                point: DVec3::new(10.0, y, 0.0),
                step_id: None,
            });
            let n = model.vertices.len() as u32;
            model.edges.push(Edge {
                curve: c,
                t_start: 0.0,
                t_end: 10.0,
                start: crate::model::VertexId(n - 2),
                end: crate::model::VertexId(n - 1),
                step_id: None,
                pcurves: vec![],
            });
            EdgeId(model.edges.len() as u32 - 1)
        };
        let (a, b, c) = (
            edge(&mut model, 0.0),
            edge(&mut model, 1e-4),
            edge(&mut model, 1.0),
        );
        let nodes = |e: EdgeId, t: Vec<f64>| EdgeNodes {
            edge: e,
            t,
            iterations: 0,
            added: 0,
            removed: 0,
            pins: vec![],
        };
        let lead: Vec<f64> = (0..=10).map(f64::from).collect();
        let odd = vec![0.0, 1.3, 2.9, 4.1, 5.7, 7.2, 8.7, 10.0];
        let mut b_nodes = nodes(b, odd.clone());
        assert!(follow(&model, a, &lead, &mut b_nodes, 1e-3));
        let expected: Vec<f64> = (0..=10).map(f64::from).collect();
        assert_eq!(b_nodes.t.len(), expected.len(), "{:?}", b_nodes.t);
        for (x, y) in b_nodes.t.iter().zip(expected) {
            assert!((x - y).abs() < 1e-9, "{:?}", b_nodes.t);
        }
        let mut c_nodes = nodes(c, odd.clone());
        assert!(!follow(&model, a, &lead, &mut c_nodes, 1e-3));
        assert_eq!(c_nodes.t, odd);
    }
}
