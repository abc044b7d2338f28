//! Touching loops: a vertex of a face lying on another edge of the same face, away from that
//! edge's ends (a hole touching the outer loop at one point, a loop touching itself, an inside
//! curve ending in the middle of an edge). The file does not split the edge there, so its
//! chords would cross the other loop's near the point and the face could not be triangulated.
//!
//! Contract: [`touch_pins`] lists per edge the curve parameters and vertices of such points
//! (within `near(face)` of the curve, in 3D), sorted by parameter; [`insert_pins`] makes each
//! one a node of the edge, whose global id is then the vertex's (`NodeTable`), so every face of
//! the edge meets the vertex there: the pinch becomes one shared node and the mesh stays
//! watertight. Nodes closer to a pin than a quarter of their interval give way to it, and the
//! chords are checked again.

use crate::model::{CoedgeKind, EdgeId, FaceId, Model, VertexId};

/// Pins of every edge (module contract).
pub fn touch_pins(model: &Model, near: &dyn Fn(FaceId) -> f64) -> Vec<Vec<(f64, VertexId)>> {
    let mut pins: Vec<Vec<(f64, VertexId)>> = vec![vec![]; model.edges.len()];
    for (fi, face) in model.faces.iter().enumerate() {
        if face.error.is_some() {
            continue;
        }
        let near = near(FaceId(fi as u32));
        let coedges = face
            .loops
            .iter()
            .flat_map(|l| &l.coedges)
            .chain(&face.inside_curves);
        let mut edges: Vec<EdgeId> = vec![];
        for c in coedges {
            if let CoedgeKind::Edge { edge, .. } = c.kind {
                edges.push(edge);
            }
        }
        edges.sort_unstable_by_key(|e| e.0);
        edges.dedup();
        let mut vertices: Vec<VertexId> = edges
            .iter()
            .flat_map(|e| {
                let e = &model.edges[e.index()];
                [e.start, e.end]
            })
            .chain(face.inside_vertices.iter().map(|(v, _)| *v))
            .collect();
        vertices.sort_unstable_by_key(|v| v.0);
        vertices.dedup();
        if vertices.len() < 2 {
            continue;
        }
        for &e in &edges {
            let edge = &model.edges[e.index()];
            let curve = &model.curves[edge.curve.index()];
            let (t0, t1) = (edge.t_start, edge.t_end);
            // A box around the edge (its samples, padded by the largest sample spacing) keeps
            // the projections to the few vertices that can be near.
            let n = curve.sample_count(t0, t1).clamp(8, 256);
            let samples: Vec<glam::DVec3> = (0..=n)
                .map(|i| curve.point(t0 + (t1 - t0) * i as f64 / n as f64))
                .collect();
            let step = samples
                .windows(2)
                .map(|w| w[0].distance(w[1]))
                .fold(0.0, f64::max);
            let (lo, hi) = samples.iter().fold(
                (glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY),
                |(lo, hi), p| (lo.min(*p), hi.max(*p)),
            );
            let pad = glam::DVec3::splat(step + near);
            let (ps, pe) = (samples[0], samples[n]);
            for &v in &vertices {
                if v == edge.start || v == edge.end {
                    continue;
                }
                let p = model.vertices[v.index()].point;
                if p.cmplt(lo - pad).any() || p.cmpgt(hi + pad).any() {
                    continue;
                }
                // Not at the edge's own ends (another vertex at the same place is a matter for
                // the loop builder, not a touch).
                if p.distance(ps) <= 10.0 * near || p.distance(pe) <= 10.0 * near {
                    continue;
                }
                let t = curve.project(p, Some((t0.min(t1), t0.max(t1))));
                let inside = (t - t0) * (t1 - t) > 0.0;
                if inside && curve.point(t).distance(p) <= near {
                    pins[e.index()].push((t, v));
                }
            }
        }
    }
    for (e, list) in pins.iter_mut().enumerate() {
        let forward = model.edges[e].t_end >= model.edges[e].t_start;
        list.sort_by(|a, b| {
            let o = a.0.total_cmp(&b.0);
            if forward { o } else { o.reverse() }
        });
        list.dedup_by_key(|p| p.1);
    }
    pins
}

/// Makes each pin a node of `t` (the edge's node parameters from start to end, in order);
/// interior nodes within a quarter of their interval of a pin are removed first. Returns the
/// nodes removed.
pub fn insert_pins(t: &mut Vec<f64>, pins: &[(f64, VertexId)]) -> usize {
    let mut removed = 0;
    let forward = t.last() >= t.first();
    let before = |a: f64, b: f64| if forward { a < b } else { a > b };
    for &(tp, _) in pins {
        let Some(k) = (0..t.len() - 1).find(|&k| !before(tp, t[k]) && before(tp, t[k + 1])) else {
            continue;
        };
        if t[k] == tp {
            continue;
        }
        let len = (t[k + 1] - t[k]).abs();
        // The closer neighbour gives way if it is an interior node and crowds the pin.
        let (da, db) = ((tp - t[k]).abs(), (t[k + 1] - tp).abs());
        if da <= db && da < 0.25 * len && k > 0 {
            t[k] = tp;
            removed += 1;
        } else if db < da && db < 0.25 * len && k + 1 < t.len() - 1 {
            t[k + 1] = tp;
            removed += 1;
        } else {
            t.insert(k + 1, tp);
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pin between two nodes is inserted; one close to an interior node replaces it; one
    /// close to an end vertex is inserted beside it (ends never move).
    #[test]
    fn pins_join_the_edge_nodes() {
        let mut t = vec![0.0, 1.0, 2.0, 3.0];
        assert_eq!(insert_pins(&mut t, &[(1.5, VertexId(7))]), 0);
        assert_eq!(t, vec![0.0, 1.0, 1.5, 2.0, 3.0]);
        let mut t = vec![0.0, 1.0, 2.0, 3.0];
        assert_eq!(insert_pins(&mut t, &[(1.1, VertexId(7))]), 1);
        assert_eq!(t, vec![0.0, 1.1, 2.0, 3.0]);
        let mut t = vec![0.0, 1.0, 2.0, 3.0];
        insert_pins(&mut t, &[(0.1, VertexId(7)), (2.95, VertexId(8))]);
        assert_eq!(t, vec![0.0, 0.1, 1.0, 2.0, 2.95, 3.0]);
        // Reversed parameter order.
        let mut t = vec![3.0, 2.0, 1.0, 0.0];
        insert_pins(&mut t, &[(1.5, VertexId(7))]);
        assert_eq!(t, vec![3.0, 2.0, 1.5, 1.0, 0.0]);
    }
}
