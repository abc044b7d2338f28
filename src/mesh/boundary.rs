//! Global node numbering (paper Section 3.1 steps 1-2) and each face's fixed nodes in (u, v).
//!
//! Contract: every model vertex is node `v` (its own index); the interior nodes of packed edge
//! `e` follow, edge by edge, in the edge's direction. [`face_boundary`] lists a face's fixed
//! nodes (its loops, inside curves and inside vertices) with their global ids and (u, v), and
//! the constraint segments between them. Both faces of an edge therefore reference the very
//! same nodes: the mesh is watertight by construction, with no welding by distance.

use super::edges::EdgeNodes;
use crate::metric::FaceMetric;
use crate::model::{CoedgeKind, EdgeId, FaceId, Model};
use glam::{DVec2, DVec3};

/// Node ids and positions of the vertices and packed edges of a model.
#[derive(Debug, Clone)]
pub struct NodeTable {
    /// Position of every vertex and edge node, model coordinates (mm).
    pub points: Vec<DVec3>,
    /// Curve parameters of each edge's nodes (ends included), from `EdgeNodes`.
    pub edge_t: Vec<Vec<f64>>,
    /// Id of each edge's first interior node.
    edge_base: Vec<u32>,
    /// Per edge, the interior nodes that are model vertices (touching loops): (k, vertex id).
    edge_pins: Vec<Vec<(usize, u32)>>,
    /// Per vertex, the largest distance from it to where its edges' curves end: the file's
    /// gap at the vertex (OpenCASCADE's tolerant vertices, up to 0.55 mm after a fillet).
    pub vertex_gap: Vec<f64>,
    /// Per vertex, the node that stands for it: itself, or the lowest vertex it is joined to
    /// by edges shorter than `merge_below` (see [`NodeTable::new`]).
    vertex_node: Vec<u32>,
}

impl NodeTable {
    /// Global ids for every vertex and edge node of `model`. The two vertices of an edge
    /// shorter than `merge_below` (an edge of 6e-7 mm in b2_cascade4, under its declared
    /// 1e-2 mm) are one node: as two, the triangles on that edge were slivers that a GLB's
    /// 32-bit floats made degenerate, and its mesh edges non-manifold.
    pub fn new(model: &Model, edges: &[EdgeNodes], merge_below: f64) -> NodeTable {
        let mut points: Vec<DVec3> = model.vertices.iter().map(|v| v.point).collect();
        let mut edge_base = Vec::with_capacity(edges.len());
        let mut edge_t = Vec::with_capacity(edges.len());
        let mut edge_pins = Vec::with_capacity(edges.len());
        for (i, en) in edges.iter().enumerate() {
            debug_assert_eq!(en.edge.index(), i);
            let e = &model.edges[i];
            let curve = &model.curves[e.curve.index()];
            edge_base.push(points.len() as u32);
            for &t in &en.t[1..en.t.len().saturating_sub(1)] {
                points.push(curve.point(t));
            }
            edge_t.push(en.t.clone());
            edge_pins.push(
                (1..en.t.len().saturating_sub(1))
                    .filter_map(|k| {
                        let pin = en.pins.iter().find(|p| p.0 == en.t[k])?;
                        Some((k, pin.1.0))
                    })
                    .collect(),
            );
        }
        let mut vertex_gap = vec![0.0f64; model.vertices.len()];
        for e in &model.edges {
            let curve = &model.curves[e.curve.index()];
            for (v, t) in [(e.start, e.t_start), (e.end, e.t_end)] {
                let d = curve.point(t).distance(model.vertices[v.index()].point);
                if d.is_finite() {
                    vertex_gap[v.index()] = vertex_gap[v.index()].max(d);
                }
            }
        }
        NodeTable {
            points,
            edge_t,
            edge_base,
            edge_pins,
            vertex_gap,
            vertex_node: short_edge_merges(model, edges, merge_below),
        }
    }

    /// The node of vertex `v`.
    pub fn vertex(&self, v: crate::model::VertexId) -> u32 {
        self.vertex_node[v.index()]
    }

    /// Global id of node k (0 = start vertex, last = end vertex) of edge `e`.
    pub fn edge_node(&self, model: &Model, e: EdgeId, k: usize) -> u32 {
        let last = self.edge_t[e.index()].len() - 1;
        let edge = &model.edges[e.index()];
        if k == 0 {
            self.vertex(edge.start)
        } else if k == last {
            self.vertex(edge.end)
        } else if let Some(&(_, v)) = self.edge_pins[e.index()].iter().find(|p| p.0 == k) {
            self.vertex_node[v as usize]
        } else {
            self.edge_base[e.index()] + k as u32 - 1
        }
    }
}

/// Per vertex, its node: vertices joined by an edge whose ends are its only nodes and lie
/// closer than `merge_below` are one node, the lowest vertex id of their group (union-find,
/// so a chain of such edges is one node too).
fn short_edge_merges(model: &Model, edges: &[EdgeNodes], merge_below: f64) -> Vec<u32> {
    let mut root: Vec<u32> = (0..model.vertices.len() as u32).collect();
    fn find(root: &mut [u32], mut v: u32) -> u32 {
        while root[v as usize] != v {
            root[v as usize] = root[root[v as usize] as usize];
            v = root[v as usize];
        }
        v
    }
    for (e, en) in model.edges.iter().zip(edges) {
        let (a, b) = (e.start, e.end);
        if a == b || en.t.len() != 2 {
            continue;
        }
        let (pa, pb) = (
            model.vertices[a.index()].point,
            model.vertices[b.index()].point,
        );
        if pa.distance(pb) < merge_below {
            let (ra, rb) = (find(&mut root, a.0), find(&mut root, b.0));
            root[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    (0..root.len() as u32).map(|v| find(&mut root, v)).collect()
}

/// A face's fixed nodes and constraints, ready for packing and triangulation.
#[derive(Debug, Clone, Default)]
pub struct FaceBoundary {
    /// Its nodes in (u, v): vertices and edge nodes, in loop order.
    pub uv: Vec<DVec2>,
    /// Global node id of each fixed node.
    pub global: Vec<u32>,
    /// Segments of the boundary loops (they bound the region).
    pub loop_segments: Vec<[u32; 2]>,
    /// Segments of inside curves (kept as mesh edges, not bounding).
    pub inner_segments: Vec<[u32; 2]>,
    /// Ranges of `loop_segments` (and of `segment_source`) of each loop.
    pub loop_ranges: Vec<std::ops::Range<u32>>,
    /// For each loop segment then each inner segment: the edge and the interval of its nodes
    /// (k to k + 1 in the edge's direction) it follows; None along a pole.
    pub segment_source: Vec<Option<(EdgeId, usize)>>,
}

impl FaceBoundary {
    /// Local index of a node, reusing one with the same global id at the same (u, v) (an
    /// inside curve ending on a loop vertex).
    fn node(&mut self, global: u32, uv: DVec2, merge: f64) -> u32 {
        for (i, g) in self.global.iter().enumerate().rev() {
            if *g == global && self.uv[i].distance(uv) <= merge {
                return i as u32;
            }
        }
        self.uv.push(uv);
        self.global.push(global);
        self.uv.len() as u32 - 1
    }
}

/// A node on a coedge: global id, (u, v), and the edge interval from it to the next node.
type CoedgeNode = (u32, DVec2, Option<(EdgeId, usize)>);

/// The nodes along one coedge (from its start, its end excluded unless `include_end`).
fn coedge_nodes(
    model: &Model,
    nodes: &NodeTable,
    face: FaceId,
    c: &crate::model::Coedge,
    include_end: bool,
    pole_spacing: &dyn Fn(DVec2, DVec2) -> usize,
) -> Vec<CoedgeNode> {
    let f = &model.faces[face.index()];
    let surface = model.surface(f);
    match c.kind {
        CoedgeKind::Pole { vertex } => {
            // Nodes along the pole's (u, v) segment, all the pole vertex: the triangles of the
            // first ring then fan from a pole node beside them instead of slivers reaching
            // far along the boundary (the collapsed triangles between pole nodes are dropped).
            let (a, b) = (c.uv[0], *c.uv.last().unwrap());
            let n = pole_spacing(a, b).max(1);
            let mut out: Vec<CoedgeNode> = (0..n)
                .map(|k| (nodes.vertex(vertex), a.lerp(b, k as f64 / n as f64), None))
                .collect();
            if include_end {
                out.push((nodes.vertex(vertex), b, None));
            }
            out
        }
        CoedgeKind::Edge { edge, forward } => {
            let ts = &nodes.edge_t[edge.index()];
            let n = ts.len();
            let curve = &model.curves[model.edges[edge.index()].curve.index()];
            let order: Vec<usize> = if forward {
                (0..n).collect()
            } else {
                (0..n).rev().collect()
            };
            let take = if include_end { n } else { n - 1 };
            let periods = surface.periods();
            let mut prev = c.uv[0];
            order[..take]
                .iter()
                .enumerate()
                .map(|(i, &k)| {
                    let uv = if i == 0 {
                        c.uv[0]
                    } else if i == n - 1 {
                        *c.uv.last().unwrap()
                    } else {
                        // Near a pole the samples' own copy of a periodic direction is not
                        // reliable: keep to the previous node where it is a short step.
                        // A node at a pole (an edge through it: a meridian of a sphere)
                        // has no copy of its own and is no guide for the next: the edge's
                        // samples place both (the next node after a pole keeps the copy
                        // the loop's samples have there: foot_sw2017).
                        let mut q = c.uv_at(curve, surface, ts[k]);
                        let prev_free = surface.degenerate_direction(prev.x, prev.y);
                        for d in 0..2 {
                            if let (Some(p), false) = (periods[d], prev_free == Some(d)) {
                                let near = crate::geom::unwrap_near(q[d], prev[d], p);
                                if (near - prev[d]).abs() <= p / 3.0 {
                                    q[d] = near;
                                }
                            }
                        }
                        q
                    };
                    if surface.degenerate_direction(uv.x, uv.y).is_none() || i == 0 {
                        prev = uv;
                    }
                    let interval = if forward { k } else { k.wrapping_sub(1) };
                    let source = (interval < n - 1).then_some((edge, interval));
                    (nodes.edge_node(model, edge, k), uv, source)
                })
                .collect()
        }
    }
}

/// The fixed nodes of a face (module contract). `metric` spaces the nodes along poles.
pub fn face_boundary(
    model: &Model,
    nodes: &NodeTable,
    face: FaceId,
    metric: Option<&FaceMetric>,
) -> FaceBoundary {
    let f = &model.faces[face.index()];
    let mut b = FaceBoundary::default();
    let (lo, hi) = crate::geom::uv_bounds(
        f.loops
            .iter()
            .flat_map(|l| l.coedges.iter().flat_map(|c| c.uv.iter())),
    )
    .unwrap_or((DVec2::ZERO, DVec2::ZERO));
    let centre = (lo + hi) * 0.5;
    // Metric length of a pole segment measured where the first ring of bubbles will be,
    // three quarters of a diameter into the face (at the pole itself the segment has no
    // length in 3D).
    let pole_spacing = |a: DVec2, b: DVec2| -> usize {
        let Some(m) = metric else { return 1 };
        let d = b - a;
        let mut len = 0.0;
        let steps = 16;
        for k in 0..steps {
            let q = a.lerp(b, (k as f64 + 0.5) / steps as f64);
            let perp = if d.x.abs() >= d.y.abs() {
                DVec2::new(0.0, (centre.y - q.y).signum())
            } else {
                DVec2::new((centre.x - q.x).signum(), 0.0)
            };
            let per_unit = crate::metric::metric_length(m.m_uv(q), perp);
            let inset = if per_unit > 0.0 {
                q + perp * (0.75 / per_unit).min((hi - lo).max_element())
            } else {
                q
            };
            len += crate::metric::metric_length(m.m_uv(inset), d / steps as f64);
        }
        if len.is_finite() {
            (len.round() as usize).clamp(1, 2048)
        } else {
            1
        }
    };
    let tol = crate::model::loops::uv_tolerance(
        &f.loops
            .iter()
            .flat_map(|l| l.coedges.iter().cloned())
            .collect::<Vec<_>>(),
    );
    let face_left = f.loops.first().is_none_or(|l| l.uv_area >= 0.0);
    for l in &f.loops {
        // A node met again at the same (u, v) (a loop touching another, or itself, at a
        // vertex: `mesh::pins`) is the same local node, so the pinch is one point.
        let start = b.loop_segments.len() as u32;
        let mut ids = Vec::new();
        let mut sources = Vec::new();
        for c in &l.coedges {
            for (g, uv, source) in coedge_nodes(model, nodes, face, c, false, &pole_spacing) {
                ids.push(b.node(g, uv, tol));
                sources.push(source);
            }
        }
        unfold_crossed_lobes(&mut b.uv, &ids, &sources, face_left);
        let (ids, sources) = without_spikes(ids, sources);
        let n = ids.len();
        for k in 0..n {
            b.loop_segments.push([ids[k], ids[(k + 1) % n]]);
            b.segment_source.push(sources[k]);
        }
        b.loop_ranges.push(start..b.loop_segments.len() as u32);
    }
    let mut inner_sources = Vec::new();
    for c in &f.inside_curves {
        let list = coedge_nodes(model, nodes, face, c, true, &pole_spacing);
        let ids: Vec<u32> = list.iter().map(|(g, uv, _)| b.node(*g, *uv, tol)).collect();
        for (k, w) in ids.windows(2).enumerate() {
            b.inner_segments.push([w[0], w[1]]);
            inner_sources.push(list[k].2);
        }
    }
    for (v, uv) in &f.inside_vertices {
        b.node(nodes.vertex(*v), *uv, tol);
    }
    b.segment_source.extend(inner_sources);
    merge_synthetic_vertices(model, nodes, &mut b);
    separate_slit_nodes(&mut b, face_left);
    b
}

/// Where two coedges of a loop leave their common vertex nearly tangent to each other, the
/// file's rounding can put one's (u, v) curve a hair past the other's, once or back and forth:
/// the loop then crosses itself next to the vertex, and no triangulation takes it
/// (spring_inventor2011: a helical tube's end cut leaves its seam line tangentially, 7e-4 rad
/// (1.4 um) past it for 0.2 of v at one end, and wanders 4e-5 rad either side of the other
/// line for 2.4 of v at the other end; both faces were meshed leniently, 12 mm off).
/// The incoming coedge's nodes from its farthest crossing to the vertex are laid along the
/// outgoing one's polyline, in their order, a thousandth of its shortest segment there inside
/// the face: the two run side by side from the vertex, a sliver inside the face. Only the
/// (u, v) the triangulation sees moves; the nodes' 3D positions are their edges'. A lobe is
/// taken only when it is thin (its width under a tenth of its length) and within 256 segments
/// of the vertex on each side; anything else is left to the checks after this.
/// `face_left`: the face lies left of the loops' travel.
fn unfold_crossed_lobes(
    uv: &mut [DVec2],
    ids: &[u32],
    sources: &[Option<(EdgeId, usize)>],
    face_left: bool,
) {
    let n = ids.len();
    if n < 4 {
        return;
    }
    const REACH: usize = 256;
    let edge_of = |k: usize| sources[k % n].map(|s| s.0);
    let at = |uv: &[DVec2], k: usize| uv[ids[k % n] as usize];
    for p in 0..n {
        // p: a vertex between two coedges (segment p - 1 on one edge, segment p on another).
        let before = (p + n - 1) % n;
        if edge_of(before).is_none() || edge_of(p).is_none() || edge_of(before) == edge_of(p) {
            continue;
        }
        let v = at(uv, p);
        let (into, out) = (at(uv, before) - v, at(uv, p + 1) - v);
        let (li, lo) = (into.length(), out.length());
        if !(li > 0.0 && lo > 0.0) || into.dot(out) < 0.985 * li * lo {
            continue;
        }
        // Segments back along the incoming coedge (i: from node p - i - 1 to p - i, the one
        // into the vertex first) and on along the outgoing one (j: from node p + j to
        // p + j + 1, the one out of it first).
        let reach = REACH.min(n / 2);
        let incoming = (0..reach)
            .take_while(|&i| edge_of(p + n - i - 1) == edge_of(before))
            .count();
        let outgoing = (0..reach)
            .take_while(|&j| edge_of(p + j) == edge_of(p))
            .count();
        let mut far: Option<(usize, usize)> = None;
        for i in 0..incoming {
            let (a, b) = (at(uv, p + n - i - 1), at(uv, p + n - i));
            for j in 0..outgoing {
                let (c, d) = (at(uv, p + j), at(uv, p + j + 1));
                if crate::geom::segments_cross(a, b, c, d) {
                    let (fi, fj) = far.unwrap_or((0, 0));
                    far = Some((fi.max(i), fj.max(j)));
                }
            }
        }
        // A crossing on the segment into the vertex leaves no node between it and the vertex.
        let Some((far_i, far_j)) = far.filter(|f| f.0 > 0) else {
            continue;
        };
        // The outgoing side: the vertex, then its nodes to past the farthest crossing.
        let side: Vec<DVec2> = (0..=far_j + 1).map(|k| at(uv, p + k)).collect();
        let steps: Vec<f64> = side.windows(2).map(|w| w[0].distance(w[1])).collect();
        let length: f64 = steps.iter().sum();
        let shortest = steps.iter().copied().fold(f64::INFINITY, f64::min);
        // The incoming nodes from the vertex back to the farthest crossing's inner end.
        let lobe: Vec<usize> = (1..=far_i).map(|k| (p + n - k) % n).collect();
        let placed: Vec<(f64, DVec2)> = lobe
            .iter()
            .map(|&k| along_polyline(&side, at(uv, k)))
            .collect();
        let width = (lobe.iter().zip(&placed))
            .map(|(&k, (_, f))| at(uv, k).distance(*f))
            .fold(0.0, f64::max);
        if !(width < 0.1 * length) || !(shortest > 0.0) {
            continue;
        }
        // Nearest the vertex first: each node at least as far along as the one before.
        let inset = 1e-3 * shortest;
        let mut s_prev = 0.0;
        for (&k, &(s, _)) in lobe.iter().zip(&placed) {
            let s = s.max(s_prev + 1e-3 * inset).min(length);
            s_prev = s;
            let (q, dir) = point_along(&side, s);
            let left = DVec2::new(-dir.y, dir.x);
            uv[ids[k] as usize] = q + left * if face_left { inset } else { -inset };
        }
    }
}

/// The arc length along the polyline `line` of its point nearest `q`, and that point.
fn along_polyline(line: &[DVec2], q: DVec2) -> (f64, DVec2) {
    let mut best = (f64::INFINITY, 0.0, line[0]);
    let mut start = 0.0;
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = b - a;
        let len = ab.length();
        let t = if len > 0.0 {
            ((q - a).dot(ab) / (len * len)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let f = a + ab * t;
        let d = f.distance_squared(q);
        if d < best.0 {
            best = (d, start + t * len, f);
        }
        start += len;
    }
    (best.1, best.2)
}

/// The point at arc length `s` along the polyline `line`, and the unit direction there.
fn point_along(line: &[DVec2], s: f64) -> (DVec2, DVec2) {
    let mut start = 0.0;
    let mut last = (line[0], DVec2::X);
    for w in line.windows(2) {
        let ab = w[1] - w[0];
        let len = ab.length();
        if len == 0.0 {
            continue;
        }
        let dir = ab / len;
        if s <= start + len {
            return (w[0] + dir * (s - start).max(0.0), dir);
        }
        start += len;
        last = (w[1], dir);
    }
    last
}

/// A loop's nodes (local ids) with what encloses nothing taken out: a segment from a node to
/// itself (a closed edge of no length, a B-spline collapsed at a pole that I-DEAS writes
/// between two pole runs, has its one vertex as its only node) and a spike out and back
/// along the same nodes (FreeCAD's cover runs one line edge out to a vertex and a shorter
/// edge on the same line back: the two faces beside the spike meet there, and the spike's
/// own triangles made their shared mesh edge non-manifold). `sources[k]` is the source of
/// the segment from node k; a loop that is nothing but a spike is kept as it is.
fn without_spikes(
    mut ids: Vec<u32>,
    mut sources: Vec<Option<(EdgeId, usize)>>,
) -> (Vec<u32>, Vec<Option<(EdgeId, usize)>>) {
    loop {
        let n = ids.len();
        if n < 3 {
            break;
        }
        let at = (0..n).find(|&k| {
            let next = ids[(k + 1) % n];
            next == ids[k] || ids[(k + 2) % n] == ids[k]
        });
        let Some(k) = at else { break };
        let (k1, k2) = ((k + 1) % n, (k + 2) % n);
        // Drop node k + 1 (a repeat of k, or a spike's tip) and, for a spike, the return to k
        // at k + 2, keeping k's source for what follows.
        let mut drop = vec![k1];
        if ids[k1] != ids[k] {
            drop.push(k2);
        }
        if n - drop.len() < 3 {
            break;
        }
        let keep_source = sources[*drop.last().unwrap()];
        drop.sort_unstable();
        for &d in drop.iter().rev() {
            ids.remove(d);
            sources.remove(d);
        }
        let k_now = k - drop.iter().filter(|&&d| d < k).count();
        sources[k_now] = keep_source;
    }
    (ids, sources)
}

/// Where two edges of the face are one curve (a slit of no width: an imprinted curve written as
/// a hole, there and back), their nodes, packed alike on the same curve but distinct, meet at
/// one (u, v), which no triangulation takes. The later of each pair moves a hair (1e-9 of the boundary's extent) to its face
/// side: the two chains then run side by side with the slit between them, outside the face.
/// Only the (u, v) the triangulation sees moves; the node's 3D position is its edge's.
/// `face_left`: the face lies left of its loops' travel (their outer loop turns
/// counter-clockwise).
fn separate_slit_nodes(b: &mut FaceBoundary, face_left: bool) {
    let extent =
        b.uv.iter()
            .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(*q), hi.max(*q))
            });
    let size = (extent.1 - extent.0).length();
    let hair = 1e-9 * size;
    // Nodes at one (u, v) to rounding (their points are one in 3D, projected from two edges),
    // found through a grid of cells a hundred hairs wide.
    let cell = (100.0 * hair).max(1e-300);
    let key = |q: DVec2| ((q.x / cell).floor() as i64, (q.y / cell).floor() as i64);
    let mut grid: rustc_hash::FxHashMap<(i64, i64), Vec<u32>> = Default::default();
    let mut moves = Vec::new();
    for r in &b.loop_ranges {
        let segs = &b.loop_segments[r.start as usize..r.end as usize];
        let n = segs.len();
        for k in 0..n {
            let i = segs[k][0];
            let q = b.uv[i as usize];
            let (cx, cy) = key(q);
            let twin = (-1..=1)
                .flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
                .filter_map(|c| grid.get(&c))
                .flatten()
                .copied()
                .find(|&j| b.uv[j as usize].distance(q) <= 1e-12 * size);
            match twin {
                Some(j) if b.global[j as usize] != b.global[i as usize] => {
                    let (prev, next) = (segs[(k + n - 1) % n][0], segs[k][1]);
                    let d = b.uv[next as usize] - b.uv[prev as usize];
                    let left = DVec2::new(-d.y, d.x).normalize_or_zero();
                    moves.push((i, if face_left { left } else { -left } * hair));
                }
                Some(_) => {}
                None => grid.entry((cx, cy)).or_default().push(i),
            }
        }
    }
    for (i, by) in moves {
        b.uv[i as usize] += by;
    }
}

/// A vertex the loop builder made (a pole it closed a loop at, the end of a cut) can land on
/// a node of a real edge: a boundary through the pole. Within this face, which alone uses
/// such a vertex, it becomes that node, so the triangles between the two collapse (and are
/// dropped, as at any pole) instead of standing degenerate between two coincident vertices.
fn merge_synthetic_vertices(model: &Model, nodes: &NodeTable, b: &mut FaceBoundary) {
    // Within the file's uncertainty, but never a sizeable part of the face: a file that
    // declared 2 mm on a 16 mm model (stress 2:868) merged a sphere's pole with the seam
    // node 1.7 mm from it.
    let extent = crate::geom::bbox_diagonal(b.global.iter().map(|&g| nodes.points[g as usize]));
    let tol = model.tolerance.min(1e-2 * extent).max(1e-12);
    let synthetic = |g: u32| {
        (g as usize) < model.vertices.len() && model.vertices[g as usize].step_id.is_none()
    };
    let ids: Vec<u32> = b.global.clone();
    for g in ids.iter().copied().filter(|g| synthetic(*g)) {
        let p = nodes.points[g as usize];
        if let Some(&other) = ids
            .iter()
            .find(|&&o| o != g && !synthetic(o) && nodes.points[o as usize].distance(p) <= tol)
        {
            for x in b.global.iter_mut().filter(|x| **x == g) {
                *x = other;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pair of segments of the closed polygon `ids` that are not neighbours and cross.
    fn crossings(uv: &[DVec2], ids: &[u32]) -> usize {
        let n = ids.len();
        let seg = |k: usize| (uv[ids[k] as usize], uv[ids[(k + 1) % n] as usize]);
        let mut count = 0;
        for a in 0..n {
            for b in a + 2..n {
                if (b + 1) % n == a {
                    continue;
                }
                let ((p, q), (r, t)) = (seg(a), seg(b));
                count += usize::from(crate::geom::segments_cross(p, q, r, t));
            }
        }
        count
    }

    /// A counter-clockwise loop of three edges: B along y = 0 from the vertex V, C up at
    /// x = 3, and A back to V nearly along B, but on the wrong side of it and wandering
    /// across it (spring_inventor2011's end cut against its tube's line). A's nodes past the
    /// crossing are laid along B just inside the face, in their order; nothing else moves,
    /// and the loop no longer crosses itself.
    #[test]
    fn a_lobe_past_a_tangent_neighbour_is_laid_inside() {
        let edge = |e: u32, k: usize| Some((EdgeId(e), k));
        let mut uv = vec![
            DVec2::new(0.0, 0.0),   // V: B starts
            DVec2::new(1.0, 0.0),   // B
            DVec2::new(2.0, 0.0),   // B
            DVec2::new(3.0, 0.0),   // C starts
            DVec2::new(3.0, 1.0),   // A starts
            DVec2::new(2.0, -0.01), // A, past B
            DVec2::new(1.5, 0.002), // A, back inside
            DVec2::new(1.0, -0.01), // A, past B again
        ];
        let ids: Vec<u32> = (0..uv.len() as u32).collect();
        let sources = vec![
            edge(1, 0),
            edge(1, 1),
            edge(1, 2),
            edge(2, 0),
            edge(0, 0),
            edge(0, 1),
            edge(0, 2),
            edge(0, 3),
        ];
        assert!(crossings(&uv, &ids) > 0);
        let before = uv.clone();
        unfold_crossed_lobes(&mut uv, &ids, &sources, true);
        assert_eq!(crossings(&uv, &ids), 0, "{uv:?}");
        assert_eq!(uv[..5], before[..5]);
        for k in 5..8 {
            assert!(uv[k].y > 0.0 && uv[k].y <= 1.001e-3, "node {k}: {}", uv[k]);
        }
        assert!(uv[5].x > uv[6].x && uv[6].x > uv[7].x);
        // A loop that crosses itself away from any vertex is left alone.
        let mut far = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(0.0, 2.0),
        ];
        let (ids, sources) = (
            (0..4).collect::<Vec<u32>>(),
            vec![edge(0, 0), edge(1, 0), edge(2, 0), edge(3, 0)],
        );
        let kept = far.clone();
        unfold_crossed_lobes(&mut far, &ids, &sources, true);
        assert_eq!(far, kept);
    }
}
