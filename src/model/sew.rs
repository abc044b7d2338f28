//! Sewing: faces that share no edge (IGES trimmed surfaces, loose patches) joined where their
//! boundary curves coincide, so that the mesh shares the very nodes there and closes.
//!
//! Contract: given the model's edges and each face's raw loops (edge uses, before the loops
//! are built in (u, v)), and a distance `d`, [`sew`] rewrites the loops so that
//! 1. the ends of free edges (edges one use refers to) within `d` of each other are one
//!    vertex, nearest first, unless that would join two vertices of one face farther apart
//!    than `d / 100` (a narrow slot or sliver keeps its shape) that are not the ends of one
//!    edge shorter than `d` (which collapses, and leaves its loop);
//! 2. two free edges with the same end vertices whose interiors lie within `d` of each other
//!    (five samples, each projected onto the other curve) are one edge: the second's uses
//!    refer to the first, run the way that follows the first's direction (two of one face
//!    that run opposite ways are its seam);
//! 3. a free edge still free is split at every end of another face's free edge that lies
//!    within `d` of its interior (edges that overlap in part are split at each other's
//!    ends), and step 2 is run again on the pieces.
//!
//! Cost: a uniform grid over vertices and over the edges' sample boxes, so the work is linear
//! in the number of free edges for boundaries of bounded length (no all-pairs search).
//! Deterministic: every choice is made in edge and vertex order.

use super::loops::RawLoop;
use super::{Edge, EdgeId, Model, VertexId};
use glam::DVec3;
use serde::Serialize;
use std::collections::HashMap;

/// What sewing did and left, for the report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SewReport {
    /// The distance within which boundaries were joined, mm.
    pub distance: f64,
    /// Whether the distance was capped (the file's resolution asked for more).
    pub capped: bool,
    /// Free edges before sewing.
    pub free_edges_before: usize,
    /// Vertices joined into others.
    pub vertices_joined: usize,
    /// Edges shorter than the distance whose ends were joined (dropped from their loops).
    pub edges_collapsed: usize,
    /// Edges split at another face's vertex.
    pub edges_split: usize,
    /// Edge pairs made one edge.
    pub edges_joined: usize,
    /// Free edges after sewing.
    pub free_edges: usize,
    /// Their total length, mm.
    pub free_length: f64,
    /// Connected groups of faces (shells) after sewing.
    pub shells: usize,
    /// Of them, the closed ones (no free edge).
    pub closed_shells: usize,
}

/// The sewing distance for a model of bounding-box diagonal `diagonal` whose file states a
/// resolution of `resolution` mm: the resolution, and at least 1e-4 of the diagonal (what
/// OpenCASCADE's sewing is commonly run at), capped at 1e-3 of the diagonal. Returns the
/// distance and whether it was capped.
pub fn distance_for(resolution: f64, diagonal: f64) -> (f64, bool) {
    let want = resolution.max(1e-4 * diagonal);
    let cap = 1e-3 * diagonal;
    if want > cap && cap > 0.0 {
        (cap, true)
    } else {
        (want.max(1e-9), false)
    }
}

/// Union-find over vertex ids; the root of a set is its smallest member.
struct Clusters {
    parent: Vec<u32>,
}

impl Clusters {
    fn root(&mut self, v: u32) -> u32 {
        let mut r = v;
        while self.parent[r as usize] != r {
            r = self.parent[r as usize];
        }
        let mut x = v;
        while self.parent[x as usize] != r {
            let next = self.parent[x as usize];
            self.parent[x as usize] = r;
            x = next;
        }
        r
    }
    fn join(&mut self, a: u32, b: u32) -> u32 {
        let (ra, rb) = (self.root(a), self.root(b));
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        self.parent[hi as usize] = lo;
        lo
    }
}

/// A uniform grid of cells of side `cell`, holding ids.
struct Grid {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl Grid {
    fn new(cell: f64) -> Self {
        Grid {
            cell,
            cells: HashMap::new(),
        }
    }
    fn key(&self, p: DVec3) -> [i64; 3] {
        let q = (p / self.cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    }
    fn insert_box(&mut self, lo: DVec3, hi: DVec3, id: u32) {
        let (a, b) = (self.key(lo), self.key(hi));
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    let v = self.cells.entry([x, y, z]).or_default();
                    if v.last() != Some(&id) {
                        v.push(id);
                    }
                }
            }
        }
    }
    fn near(&self, p: DVec3) -> impl Iterator<Item = u32> + '_ {
        let k = self.key(p);
        (-1..=1).flat_map(move |x| {
            (-1..=1).flat_map(move |y| {
                (-1..=1).flat_map(move |z| {
                    self.cells
                        .get(&[k[0] + x, k[1] + y, k[2] + z])
                        .into_iter()
                        .flatten()
                        .copied()
                })
            })
        })
    }
}

/// The uses of each edge by the faces: (face, loop, position).
fn uses(model: &Model, faces: &[Vec<RawLoop>]) -> Vec<Vec<(u32, u32, u32)>> {
    let mut out = vec![Vec::new(); model.edges.len()];
    for (f, loops) in faces.iter().enumerate() {
        for (l, raw) in loops.iter().enumerate() {
            if let RawLoop::Edges(list) = raw {
                for (k, (e, _)) in list.iter().enumerate() {
                    out[e.index()].push((f as u32, l as u32, k as u32));
                }
            }
        }
    }
    out
}

/// Parameters along `range` of `c` dense enough that the nearest of them to a point lies
/// next to the nearest point: four per knot span of a B-spline (a curve on a surface: of its
/// pcurve; writers' knots can crowd a curve's whole turn into a sliver of its range), 64
/// uniform otherwise.
fn sample_params(c: &crate::geom::Curve, range: (f64, f64)) -> Vec<f64> {
    use crate::geom::Curve;
    let nurbs = match c {
        Curve::Nurbs(n) => Some(n),
        Curve::OnSurface { pcurve, .. } => match pcurve.as_ref() {
            Curve::Nurbs(n) => Some(n),
            _ => None,
        },
        _ => None,
    };
    let mut breaks = vec![range.0];
    if let Some(n) = nurbs {
        breaks.extend(
            n.knots
                .iter()
                .copied()
                .filter(|k| *k > range.0 && *k < range.1),
        );
        breaks.dedup();
    }
    breaks.push(range.1);
    let per = if breaks.len() > 2 { 4 } else { 64 };
    let mut out = Vec::with_capacity(per * breaks.len());
    for w in breaks.windows(2) {
        for i in 0..per {
            out.push(w[0] + (w[1] - w[0]) * i as f64 / per as f64);
        }
    }
    out.push(range.1);
    out
}

/// The parameter of the point of `c` on `range` closest to `p`: each local minimum of the
/// distance over [`sample_params`] refined by a golden-section search between its
/// neighbours (the distance is unimodal there; Newton from a curve's own few samples can stop
/// at a local minimum, and a curve that comes near a point twice has two), the best kept.
fn closest(c: &crate::geom::Curve, range: (f64, f64), p: DVec3) -> f64 {
    let ts = sample_params(c, range);
    let dist = |t: f64| c.point(t).distance_squared(p);
    let ds: Vec<f64> = ts.iter().map(|t| dist(*t)).collect();
    let n = ts.len() - 1;
    let mut minima: Vec<usize> = (0..=n)
        .filter(|&i| (i == 0 || ds[i] <= ds[i - 1]) && (i == n || ds[i] <= ds[i + 1]))
        .collect();
    minima.sort_by(|a, b| ds[*a].total_cmp(&ds[*b]));
    minima.truncate(4);
    let mut best = (ts[minima[0]], ds[minima[0]]);
    for i in minima {
        let t = golden(&dist, ts[i.saturating_sub(1)], ts[(i + 1).min(n)]);
        let dt = dist(t);
        if dt < best.1 {
            best = (t, dt);
        }
    }
    best.0
}

/// The minimum of `f` on [lo, hi] by golden-section search.
fn golden(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..48 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}

/// The length of a polyline.
fn polyline_length(pts: &[DVec3]) -> f64 {
    pts.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Whether some edge is used by only one use of these loops.
pub fn has_free_edges(model: &Model, faces: &[Vec<RawLoop>]) -> bool {
    uses(model, faces).iter().any(|u| u.len() == 1)
}

/// Points along an edge, from its start to its end.
fn samples(model: &Model, e: &Edge, n: usize) -> Vec<DVec3> {
    let c = &model.curves[e.curve.index()];
    (0..=n)
        .map(|i| c.point(e.t_start + (e.t_end - e.t_start) * i as f64 / n as f64))
        .collect()
}

/// Sews `faces` (raw loops over `model`'s edges) within `distance`; see the module contract.
/// Returns the report (its shells are counted by the caller, with [`shells`]).
pub fn sew(model: &mut Model, faces: &mut [Vec<RawLoop>], distance: f64) -> SewReport {
    let d = distance;
    let mut report = SewReport {
        distance: d,
        ..Default::default()
    };
    let use_list = uses(model, faces);
    let free: Vec<u32> = (0..model.edges.len() as u32)
        .filter(|e| use_list[*e as usize].len() == 1)
        .collect();
    report.free_edges_before = free.len();
    if free.is_empty() {
        return report;
    }
    // 1. Vertices of free edges joined within d, nearest pairs first; two of one face only
    //    where they are the ends of one edge shorter than d (which then collapses).
    let mut faces_of: HashMap<u32, Vec<u32>> = HashMap::new();
    // Short edges by their end vertices, with the face that has them.
    let mut short: HashMap<(u32, u32), u32> = HashMap::new();
    for &e in &free {
        let f = use_list[e as usize][0].0;
        let ed = &model.edges[e as usize];
        for v in [ed.start.0, ed.end.0] {
            let list = faces_of.entry(v).or_default();
            if !list.contains(&f) {
                list.push(f);
            }
        }
    }
    // Short edges may collapse only in loops that keep three edges longer than d (a face
    // smaller than the distance keeps its shape).
    for (fi, loops) in faces.iter().enumerate() {
        for raw in loops {
            let RawLoop::Edges(list) = raw else { continue };
            let lengths: Vec<f64> = list
                .iter()
                .map(|(e, _)| polyline_length(&samples(model, &model.edges[e.index()], 8)))
                .collect();
            if lengths.iter().filter(|l| **l > d).count() < 3 {
                continue;
            }
            for ((e, _), l) in list.iter().zip(&lengths) {
                let ed = &model.edges[e.index()];
                if *l <= d && ed.start != ed.end && use_list[e.index()].len() == 1 {
                    short.insert(
                        (ed.start.0.min(ed.end.0), ed.start.0.max(ed.end.0)),
                        fi as u32,
                    );
                }
            }
        }
    }
    let mut verts: Vec<u32> = faces_of.keys().copied().collect();
    verts.sort_unstable();
    let mut clusters = Clusters {
        parent: (0..model.vertices.len() as u32).collect(),
    };
    let mut grid = Grid::new(2.0 * d);
    let mut pairs: Vec<(f64, u32, u32)> = Vec::new();
    for &v in &verts {
        let p = model.vertices[v as usize].point;
        for w in grid.near(p) {
            let dist = model.vertices[w as usize].point.distance(p);
            if dist <= d {
                pairs.push((dist, w.min(v), w.max(v)));
            }
        }
        grid.insert_box(p, p, v);
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    for (dist, v, w) in pairs {
        let (rv, rw) = (clusters.root(v), clusters.root(w));
        if rv == rw {
            continue;
        }
        let (fv, fw) = (&faces_of[&rv], &faces_of[&rw]);
        // Only the face whose short edge joins the two may be in both, unless they are the
        // same point to a hundredth of the distance (a seam's ends, written twice).
        let own = short.get(&(v, w));
        if dist > 0.01 * d && fv.iter().any(|f| fw.contains(f) && Some(f) != own) {
            continue;
        }
        let mut merged = fv.clone();
        for f in fw {
            if !merged.contains(f) {
                merged.push(*f);
            }
        }
        let r = clusters.join(rv, rw);
        faces_of.insert(r, merged);
        report.vertices_joined += 1;
    }
    let root_of = |c: &mut Clusters, v: VertexId| VertexId(c.root(v.0));
    for &e in &free {
        let ed = &mut model.edges[e as usize];
        ed.start = root_of(&mut clusters, ed.start);
        ed.end = root_of(&mut clusters, ed.end);
    }
    // Edges whose ends became one vertex and that are shorter than d are gone.
    let collapsed: std::collections::HashSet<u32> = free
        .iter()
        .copied()
        .filter(|e| {
            let ed = &model.edges[*e as usize];
            ed.start == ed.end && polyline_length(&samples(model, ed, 8)) <= d
        })
        .collect();
    if !collapsed.is_empty() {
        for loops in faces.iter_mut() {
            for raw in loops.iter_mut() {
                if let RawLoop::Edges(list) = raw
                    && list.len() > 1
                {
                    list.retain(|(e, _)| !collapsed.contains(&e.0));
                }
            }
        }
        report.edges_collapsed = collapsed.len();
    }
    // 2. Whole edges that coincide joined; 3. what is left split at the other faces'
    // vertices (after the whole matches, so no edge is cut at a vertex of a sliver beside
    // it); 4. the pieces joined.
    join_coinciding(model, faces, d, &mut report);
    split_at_vertices(model, faces, d, &faces_of, &mut report);
    join_coinciding(model, faces, d, &mut report);
    // What is left free.
    let use_list = uses(model, faces);
    for (e, u) in use_list.iter().enumerate() {
        if u.len() == 1 {
            report.free_edges += 1;
            let pts = samples(model, &model.edges[e], 16);
            report.free_length += polyline_length(&pts);
        }
    }
    report
}

/// Step 3: each free edge split at the ends of other faces' free edges that lie within `d`
/// of its interior.
fn split_at_vertices(
    model: &mut Model,
    faces: &mut [Vec<RawLoop>],
    d: f64,
    faces_of: &HashMap<u32, Vec<u32>>,
    report: &mut SewReport,
) {
    let use_list = uses(model, faces);
    let free: Vec<u32> = (0..model.edges.len() as u32)
        .filter(|e| use_list[*e as usize].len() == 1)
        .collect();
    if free.is_empty() {
        return;
    }
    let roots: Vec<u32> = {
        let mut r: Vec<u32> = free
            .iter()
            .flat_map(|e| {
                let ed = &model.edges[*e as usize];
                [ed.start.0, ed.end.0]
            })
            .collect();
        r.sort_unstable();
        r.dedup();
        r
    };
    let mut boxes = Vec::with_capacity(free.len());
    let mut extent_sum = 0.0;
    for &e in &free {
        let pts = samples(model, &model.edges[e as usize], 16);
        let lo = pts.iter().fold(DVec3::INFINITY, |a, p| a.min(*p)) - DVec3::splat(d);
        let hi = pts.iter().fold(DVec3::NEG_INFINITY, |a, p| a.max(*p)) + DVec3::splat(d);
        extent_sum += (hi - lo).max_element();
        boxes.push((lo, hi));
    }
    let cell = (extent_sum / free.len() as f64).max(4.0 * d);
    let mut edge_grid = Grid::new(cell);
    for (i, (lo, hi)) in boxes.iter().enumerate() {
        edge_grid.insert_box(*lo, *hi, i as u32);
    }
    let mut splits: Vec<Vec<(f64, VertexId)>> = vec![Vec::new(); free.len()];
    for &r in &roots {
        let p = model.vertices[r as usize].point;
        let mut cand: Vec<u32> = edge_grid.near(p).collect();
        cand.sort_unstable();
        cand.dedup();
        for i in cand {
            let (lo, hi) = boxes[i as usize];
            if p.cmplt(lo).any() || p.cmpgt(hi).any() {
                continue;
            }
            let e = free[i as usize] as usize;
            let ed = &model.edges[e];
            if ed.start.0 == r || ed.end.0 == r {
                continue;
            }
            let face = use_list[e][0].0;
            if faces_of.get(&r).is_some_and(|f| f.contains(&face)) {
                continue;
            }
            let c = &model.curves[ed.curve.index()];
            let range = (ed.t_start.min(ed.t_end), ed.t_start.max(ed.t_end));
            let t = closest(c, range, p);
            let q = c.point(t);
            if q.distance(p) > d
                || q.distance(model.vertices[ed.start.index()].point) <= d
                || q.distance(model.vertices[ed.end.index()].point) <= d
            {
                continue;
            }
            splits[i as usize].push((t, VertexId(r)));
        }
    }
    for (i, mut at) in splits.into_iter().enumerate() {
        if at.is_empty() {
            continue;
        }
        let e = free[i] as usize;
        let ed = model.edges[e].clone();
        let up = ed.t_end >= ed.t_start;
        at.sort_by(|a, b| {
            let o = a.0.total_cmp(&b.0);
            if up { o } else { o.reverse() }
        });
        at.dedup_by(|a, b| a.1 == b.1);
        report.edges_split += 1;
        // The first piece keeps the edge's id; the others are new edges.
        let mut pieces = vec![EdgeId(e as u32)];
        let mut ts: Vec<(f64, VertexId)> = vec![(ed.t_start, ed.start)];
        ts.extend(at.iter().copied());
        ts.push((ed.t_end, ed.end));
        model.edges[e].t_end = ts[1].0;
        model.edges[e].end = ts[1].1;
        for w in ts.windows(2).skip(1) {
            pieces.push(model.add_edge(Edge {
                t_start: w[0].0,
                t_end: w[1].0,
                start: w[0].1,
                end: w[1].1,
                pcurves: vec![],
                ..ed.clone()
            }));
        }
        let (f, l, _) = use_list[e][0];
        if let RawLoop::Edges(list) = &mut faces[f as usize][l as usize] {
            let k = list
                .iter()
                .position(|(x, _)| x.index() == e)
                .expect("the use is in its loop");
            let fwd = list[k].1;
            let mut seq: Vec<(EdgeId, bool)> = pieces.iter().map(|p| (*p, fwd)).collect();
            if !fwd {
                seq.reverse();
            }
            list.splice(k..=k, seq);
        }
    }
}

/// Steps 2 and 4: free edges with the same end vertices that coincide become one.
fn join_coinciding(model: &Model, faces: &mut [Vec<RawLoop>], d: f64, report: &mut SewReport) {
    let use_list = uses(model, faces);
    let free: Vec<u32> = (0..model.edges.len() as u32)
        .filter(|e| use_list[*e as usize].len() == 1)
        .collect();
    let mut by_ends: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for &e in &free {
        let ed = &model.edges[e as usize];
        let key = (ed.start.0.min(ed.end.0), ed.start.0.max(ed.end.0));
        by_ends.entry(key).or_default().push(e);
    }
    let mut groups: Vec<Vec<u32>> = by_ends.into_values().filter(|g| g.len() > 1).collect();
    groups.sort_unstable();
    let mut replace: HashMap<u32, (u32, bool)> = HashMap::new();
    for g in &groups {
        let mut taken = vec![false; g.len()];
        for i in 0..g.len() {
            if taken[i] {
                continue;
            }
            for j in i + 1..g.len() {
                if taken[j] {
                    continue;
                }
                if let Some(same) = coincide(model, g[i], g[j], d) {
                    taken[i] = true;
                    taken[j] = true;
                    replace.insert(g[j], (g[i], same));
                    report.edges_joined += 1;
                    break;
                }
            }
        }
    }
    for loops in faces.iter_mut() {
        for raw in loops.iter_mut() {
            if let RawLoop::Edges(list) = raw {
                for (e, fwd) in list.iter_mut() {
                    if let Some(&(keep, same)) = replace.get(&e.0) {
                        *e = EdgeId(keep);
                        *fwd = *fwd == same;
                    }
                }
            }
        }
    }
}

/// Whether free edges `a` and `b` (the same end vertices) coincide within `d`: Some(true)
/// when they run the same way, Some(false) when opposite, None when they do not coincide.
fn coincide(model: &Model, a: u32, b: u32, d: f64) -> Option<bool> {
    let (ea, eb) = (&model.edges[a as usize], &model.edges[b as usize]);
    let (ca, cb) = (
        &model.curves[ea.curve.index()],
        &model.curves[eb.curve.index()],
    );
    let range_b = (eb.t_start.min(eb.t_end), eb.t_start.max(eb.t_end));
    let mut tb = Vec::new();
    for f in [0.1, 0.3, 0.5, 0.7, 0.9] {
        let p = ca.point(ea.t_start + (ea.t_end - ea.t_start) * f);
        let t = closest(cb, range_b, p);
        if cb.point(t).distance(p) > d {
            return None;
        }
        tb.push(t);
    }
    // Direction: along b's parameter as a's samples advance, against b's own direction.
    let b_up = eb.t_end >= eb.t_start;
    let advancing = tb[4] > tb[0];
    if ea.start != ea.end {
        let same_ends = ea.start == eb.start;
        // The samples must agree with the ends (a closed loop of two arcs is no match).
        if same_ends != (advancing == b_up) {
            return None;
        }
        return Some(same_ends);
    }
    Some(advancing == b_up)
}

/// Turns faces of one sewn shell over so that each edge two of them share is used once each
/// way (loose faces carry no orientation of their own: IGES 144 faces follow their surfaces'
/// normals, which a writer may point either way). Breadth first from the first face, in face
/// order; a face reached both ways (a non-orientable or non-manifold shell) keeps its first.
/// Returns the faces turned over.
pub fn orient(model: &mut Model, faces: &[super::FaceId]) -> usize {
    use super::CoedgeKind;
    let mut by_edge: HashMap<u32, Vec<(usize, bool)>> = HashMap::new();
    for (k, f) in faces.iter().enumerate() {
        for l in &model.faces[f.index()].loops {
            for c in &l.coedges {
                if let CoedgeKind::Edge { edge, forward } = c.kind {
                    by_edge.entry(edge.0).or_default().push((k, forward));
                }
            }
        }
    }
    let mut flip: Vec<Option<bool>> = vec![None; faces.len()];
    let mut neighbours: Vec<Vec<(usize, bool)>> = vec![Vec::new(); faces.len()];
    let mut edges: Vec<&u32> = by_edge.keys().collect();
    edges.sort_unstable();
    for e in edges {
        let uses = &by_edge[e];
        if let [(a, fa), (b, fb)] = uses[..]
            && a != b
        {
            // Opposite uses agree as they are; the same way, one of the two turns.
            neighbours[a].push((b, fa == fb));
            neighbours[b].push((a, fa == fb));
        }
    }
    let mut turned = 0;
    for start in 0..faces.len() {
        if flip[start].is_some() {
            continue;
        }
        flip[start] = Some(false);
        let mut queue = std::collections::VecDeque::from([start]);
        while let Some(a) = queue.pop_front() {
            let fa = flip[a].expect("set when queued");
            for &(b, differ) in &neighbours[a] {
                if flip[b].is_none() {
                    flip[b] = Some(fa ^ differ);
                    queue.push_back(b);
                }
            }
        }
    }
    for (k, f) in faces.iter().enumerate() {
        if flip[k] == Some(true) {
            let face = &mut model.faces[f.index()];
            for l in face.loops.iter_mut() {
                *l = super::loops::reverse_loop(l);
            }
            face.same_sense = !face.same_sense;
            turned += 1;
        }
    }
    turned
}

/// Faces joined through shared edges, each group with whether it is closed (every edge of
/// it used twice): shells, in order of their first face.
pub fn shells(model: &Model, faces: &[Vec<RawLoop>]) -> Vec<(Vec<usize>, bool)> {
    let use_list = uses(model, faces);
    let mut parent: Vec<usize> = (0..faces.len()).collect();
    fn root(p: &mut [usize], x: usize) -> usize {
        let mut r = x;
        while p[r] != r {
            r = p[r];
        }
        p[x] = r;
        r
    }
    for u in &use_list {
        for w in u.windows(2) {
            let (a, b) = (
                root(&mut parent, w[0].0 as usize),
                root(&mut parent, w[1].0 as usize),
            );
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<(Vec<usize>, bool)> = Vec::new();
    let mut index: HashMap<usize, usize> = HashMap::new();
    for f in 0..faces.len() {
        let r = root(&mut parent, f);
        let g = *index.entry(r).or_insert_with(|| {
            groups.push((Vec::new(), true));
            groups.len() - 1
        });
        groups[g].0.push(f);
    }
    for u in &use_list {
        if u.len() == 1 {
            let r = root(&mut parent, u[0].0 as usize);
            groups[index[&r]].1 = false;
        }
    }
    // A face with no edge at all (natural bounds) is closed only if its surface is.
    for (f, loops) in faces.iter().enumerate() {
        if loops
            .iter()
            .all(|l| matches!(l, RawLoop::Edges(v) if v.is_empty()))
        {
            let r = root(&mut parent, f);
            groups[index[&r]].1 = false;
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Curve;

    /// A face of the polygon `pts` in z = 0, each side an edge of its own.
    fn polygon(m: &mut Model, pts: &[DVec3]) -> Vec<RawLoop> {
        let vs: Vec<VertexId> = pts.iter().map(|p| m.add_vertex(*p, None)).collect();
        let mut list = Vec::new();
        for i in 0..vs.len() {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            let c = m.add_curve(Curve::Line {
                origin: a,
                dir: b - a,
            });
            list.push((
                m.add_edge(Edge {
                    curve: c,
                    t_start: 0.0,
                    t_end: 1.0,
                    start: vs[i],
                    end: vs[(i + 1) % vs.len()],
                    step_id: None,
                    pcurves: vec![],
                }),
                true,
            ));
        }
        vec![RawLoop::Edges(list)]
    }

    fn p(x: f64, y: f64) -> DVec3 {
        DVec3::new(x, y, 0.0)
    }

    /// Two unit squares side by side in z = 0, each with its own four edges: the shared side
    /// is two edges until sewn.
    fn two_squares(gap: f64, right_split: bool) -> (Model, Vec<Vec<RawLoop>>) {
        let mut m = Model::default();
        let left = polygon(&mut m, &[p(0., 0.), p(1., 0.), p(1., 1.), p(0., 1.)]);
        let g = gap;
        let right = if right_split {
            // The right face's left side has a vertex in its middle.
            polygon(
                &mut m,
                &[
                    p(1. + g, 0.),
                    p(2., 0.),
                    p(2., 1.),
                    p(1. + g, 1.),
                    p(1. + g, 0.5),
                ],
            )
        } else {
            polygon(
                &mut m,
                &[p(1. + g, 0.), p(2., 0.), p(2., 1.), p(1. + g, 1.)],
            )
        };
        (m, vec![left, right])
    }

    #[test]
    fn coinciding_sides_become_one_edge_within_the_distance_only() {
        let (mut m, mut faces) = two_squares(1e-4, false);
        let r = sew(&mut m, &mut faces, 1e-3);
        assert_eq!((r.vertices_joined, r.edges_joined, r.free_edges), (2, 1, 6));
        let s = shells(&m, &faces);
        assert_eq!(s, vec![(vec![0, 1], false)]);
        // Farther apart than the distance: nothing joins.
        let (mut m, mut faces) = two_squares(1e-2, false);
        let r = sew(&mut m, &mut faces, 1e-3);
        assert_eq!((r.vertices_joined, r.edges_joined, r.free_edges), (0, 0, 8));
        assert_eq!(shells(&m, &faces).len(), 2);
    }

    #[test]
    fn a_side_is_split_where_the_other_face_has_a_vertex() {
        let (mut m, mut faces) = two_squares(0.0, true);
        let r = sew(&mut m, &mut faces, 1e-3);
        // The left square's right side is cut at (1, 0.5); both halves join the right
        // face's two edges there.
        assert_eq!(r.edges_split, 1);
        assert_eq!(r.edges_joined, 2);
        assert_eq!(r.free_edges, 6);
        let RawLoop::Edges(l) = &faces[0][0] else {
            panic!()
        };
        assert_eq!(l.len(), 5);
    }

    #[test]
    fn a_short_edge_collapses_but_a_narrow_gap_of_one_face_stays() {
        // A face whose bottom has an edge shorter than the distance near its corner: its ends
        // become one vertex and the edge leaves the loop.
        let mut m = Model::default();
        let mut faces = vec![polygon(
            &mut m,
            &[p(0., 0.), p(1. - 1e-4, 0.), p(1., 0.), p(1., 1.), p(0., 1.)],
        )];
        let r = sew(&mut m, &mut faces, 1e-3);
        assert_eq!((r.vertices_joined, r.edges_collapsed), (1, 1));
        let RawLoop::Edges(l) = &faces[0][0] else {
            panic!()
        };
        assert_eq!(l.len(), 4);
        // Two vertices of one face close together but not the ends of one edge (a slot
        // narrower than the distance) are never joined.
        let mut m = Model::default();
        let mut faces = vec![polygon(
            &mut m,
            // Two notches whose tips come within 6e-4 of each other.
            &[
                p(0., 0.),
                p(1., 0.),
                p(0.5, 0.4997),
                p(1., 1.),
                p(0., 1.),
                p(0.5, 0.5003),
            ],
        )];
        let r = sew(&mut m, &mut faces, 1e-3);
        assert_eq!((r.vertices_joined, r.edges_collapsed), (0, 0));
        let r = sew(&mut m, &mut faces, 1e-3);
        assert_eq!(r.free_edges, 6);
    }

    #[test]
    fn distance_follows_resolution_and_size_and_is_capped() {
        assert_eq!(distance_for(1e-6, 100.0), (1e-2, false));
        assert_eq!(distance_for(0.05, 100.0), (0.05, false));
        assert_eq!(distance_for(1.0, 100.0), (0.1, true));
    }
}
