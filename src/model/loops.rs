//! Face boundary loops in parameter space.
//!
//! Contract: given a face's loops as edge uses (or single vertices), produce loops of
//! [`Coedge`]s whose (u, v) samples form closed polygons in one continuous copy of the
//! parameter domain, such that the face is the region left of every loop (right of it when
//! the face's sense is reversed), outer loop first. Specifically:
//! - periodic directions are unwrapped; a seam edge (used twice by the face) is placed on the
//!   two sides of the domain by the side its interior lies on;
//! - loops that wind once around a periodic direction without a seam (two circles bounding a
//!   cylinder, a circle bounding a spherical cap) are joined by a synthetic cut edge, or closed
//!   by the natural boundary / pole they enclose;
//! - a pole (sphere pole, cone apex, collapsed B-spline row) is a [`CoedgeKind::Pole`] segment;
//! - a face bounded by nothing but a vertex (FreeCAD's full torus) gets its natural bounds;
//!   where its surface collapses along a whole line inside them (a revolved whole circle that
//!   crosses the axis twice, a spindle torus), that line is a pole: an inside curve
//!   ([`FaceLoops::inside_curves`]) whose nodes are all one vertex, with the seam split there.
//!
//! Synthetic edges are added to the model as ordinary edges (curves on the surface), so later
//! stages treat them like any other and both sides of a cut share their nodes.

use super::{Coedge, CoedgeKind, Edge, EdgeId, Loop, Model, SurfaceId, VertexId};
use crate::geom::{Curve, Surface, unwrap_near};
use glam::{DVec2, DVec3};
use std::sync::Arc;

/// A face loop as read from the file.
#[derive(Debug, Clone)]
pub enum RawLoop {
    /// Edge uses in loop order: (edge, runs from the edge's start to its end).
    Edges(Vec<(EdgeId, bool)>),
    /// A loop that is a single vertex (VERTEX_LOOP): a pole, or natural bounds.
    Vertex(VertexId),
}

/// Tolerance for closure in (u, v) of a set of coedges.
pub fn uv_tolerance(coedges: &[Coedge]) -> f64 {
    let ext = crate::geom::uv_bounds(coedges.iter().flat_map(|c| c.uv.iter()))
        .filter(|(lo, _)| lo.x.is_finite())
        .map_or(1.0, |(lo, hi)| (hi - lo).max_element());
    1e-5 * ext.max(1e-6)
}

/// [`uv_tolerance`] per direction: 1e-5 of the coedges' extent in that direction (or of its
/// period, where larger), and never under 1e-3 of the scalar one.
pub fn uv_tolerances(coedges: &[Coedge], periods: [Option<f64>; 2]) -> DVec2 {
    let ext = crate::geom::uv_bounds(coedges.iter().flat_map(|c| c.uv.iter()))
        .filter(|(lo, _)| lo.x.is_finite())
        .map_or(DVec2::ONE, |(lo, hi)| hi - lo);
    let floor = 1e-3 * ext.max_element().max(1e-6);
    let per = DVec2::new(periods[0].unwrap_or(0.0), periods[1].unwrap_or(0.0));
    1e-5 * ext.max(per).max(DVec2::splat(floor))
}

/// True when a loop's `area` is nothing next to the size of its polygon (1e-12 of its box's
/// diagonal squared: far below any sliver a CAD system would write, above rounding).
fn encloses_nothing(area: f64, poly: &[DVec2]) -> bool {
    let Some((lo, hi)) = crate::geom::uv_bounds(poly) else {
        return true;
    };
    area.abs() <= 1e-12 * (hi - lo).length_squared()
}

fn signed_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| poly[i].perp_dot(poly[(i + 1) % n]))
        .sum::<f64>()
        * 0.5
}

/// Where the horizontal line at `y` crosses `poly`'s edges, sorted: for every point on that
/// line, [`inside_by_crossings`] answers [`point_in_polygon`] to the bit (the same crossings by
/// the same arithmetic, counted instead of walked), at a binary search a point instead of a
/// pass over the polygon.
pub fn row_crossings(poly: &[DVec2], y: f64) -> Vec<f64> {
    let n = poly.len();
    let mut xs: Vec<f64> = (0..n)
        .filter_map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            ((a.y > y) != (b.y > y)).then(|| a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x))
        })
        .collect();
    xs.sort_unstable_by(f64::total_cmp);
    xs
}

/// [`point_in_polygon`] of the point (x, y) from the polygon's [`row_crossings`] at y: inside
/// when an odd number of crossings lie right of it.
pub fn inside_by_crossings(crossings: &[f64], x: f64) -> bool {
    (crossings.len() - crossings.partition_point(|&c| c <= x)) % 2 == 1
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(p: DVec2, poly: &[DVec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

fn shift(c: &mut Coedge, dir: usize, by: f64) {
    if by != 0.0 {
        for q in &mut c.uv {
            q[dir] += by;
        }
    }
}

/// The same use of an edge run the other way.
pub fn reverse_coedge(c: &Coedge) -> Coedge {
    let kind = match c.kind {
        CoedgeKind::Edge { edge, forward } => CoedgeKind::Edge {
            edge,
            forward: !forward,
        },
        k => k,
    };
    Coedge {
        kind,
        uv: c.uv.iter().rev().copied().collect(),
        t: c.t.iter().rev().copied().collect(),
    }
}

/// The same loop run the other way.
pub fn reverse_loop(l: &Loop) -> Loop {
    Loop {
        coedges: l.coedges.iter().rev().map(reverse_coedge).collect(),
        uv_area: -l.uv_area,
    }
}

/// Working state of one loop while it is being placed.
struct Work {
    coedges: Vec<Coedge>,
    /// The vertex a coedge starts at.
    starts: Vec<VertexId>,
    pole: Option<VertexId>,
}

struct Builder<'m> {
    model: &'m mut Model,
    surface_id: SurfaceId,
    surface: Arc<Surface>,
    sense: f64,
    geo_tol: f64,
    /// What the steps found worth saying.
    warnings: Vec<String>,
    /// Pole lines inside the face (`interior_pole_lines`), as pole coedges.
    inside: Vec<Coedge>,
}

impl Builder<'_> {
    fn vertex_point(&self, v: VertexId) -> DVec3 {
        self.model.vertices[v.index()].point
    }

    /// [`Self::sample`], remembered for the reader's second pass (`Seats`): the same edge,
    /// range, surface, direction, hint and sense give the same samples.
    fn sample_once(&mut self, edge: EdgeId, forward: bool, hint: Option<DVec2>) -> Coedge {
        let e = &self.model.edges[edge.index()];
        let Some(id) = e.step_id else {
            return self.sample(edge, forward, hint);
        };
        let h = hint.map_or([u64::MAX; 2], |q| [q.x.to_bits(), q.y.to_bits()]);
        let key = crate::model::SampleKey {
            edge: id,
            range: [e.t_start.to_bits(), e.t_end.to_bits()],
            surface: self.surface_id.0,
            forward,
            hint: h,
            sense: self.sense > 0.0,
        };
        // The first pass (the one that lists free edges) keeps its samples; the second reads
        // them.
        let first_pass = !self.model.seats.free.is_empty();
        if !first_pass && let Some(c) = self.model.seats.samples.get(&key) {
            return c.clone();
        }
        let c = self.sample(edge, forward, hint);
        if first_pass {
            self.model.seats.samples.insert(key, c.clone());
        }
        c
    }

    /// Samples an edge use and maps the samples to (u, v), continuing from `hint`.
    fn sample(&self, edge: EdgeId, forward: bool, hint: Option<DVec2>) -> Coedge {
        let e = &self.model.edges[edge.index()];
        let curve = &self.model.curves[e.curve.index()];
        let surf = &*self.surface;
        let mut n = curve.sample_count(e.t_start, e.t_end);
        if !matches!(surf, Surface::Plane { .. }) {
            n = n.max(8);
        }
        if matches!(
            surf,
            Surface::Nurbs(_)
                | Surface::Offset { .. }
                | Surface::Revolution { .. }
                | Surface::Extrusion { .. }
        ) {
            n = n.max(16);
        }
        let pcurve = e
            .pcurves
            .iter()
            .find(|(s, _)| *s == self.surface_id)
            .map(|(_, c)| c.clone());
        let mut ts: Vec<f64> = (0..=n)
            .map(|i| e.t_start + (e.t_end - e.t_start) * i as f64 / n as f64)
            .collect();
        if !forward {
            ts.reverse();
        }
        let [pu, pv] = surf.periods();
        let range = surf.natural_range();
        let in_range = |q: DVec2| {
            (0..2).all(|d| [pu, pv][d].is_some() || (q[d] >= range[d].0 && q[d] <= range[d].1))
        };
        if let Some((first, last)) = pcurve
            .as_ref()
            .and_then(|pc| self.along_pole_line(curve, pc, &ts, hint))
        {
            // The pole segment the loop would have had without the edge (as OpenCASCADE
            // writes it): meshed as one, its nodes all the pole (as an edge of its own it was
            // one segment across the whole pole line, and the triangles at a cone's apex
            // missed the tolerance: stress 20261224:8 in the `poles` style).
            return Coedge {
                kind: CoedgeKind::Pole {
                    vertex: if forward { e.start } else { e.end },
                },
                uv: vec![first, last],
                t: vec![],
            };
        }
        // Each sample's pole direction (a pole is no hint: one of its coordinates is
        // arbitrary) is found once, when the sample is made: asked again of the previous
        // sample and by `settle_pole_samples`, it was a third of the derivatives the loops
        // evaluated.
        // The edge's curve is a curve on this very surface (an IGES 142's): its samples'
        // (u, v) are its own, no projection (a third of reading part131_ansa9, and the
        // projections' rounding left its face's trims crossing). Only where every sample is
        // inside the range and off any degenerate point (on a side along which a derivative
        // vanishes the projection's foot, a hair inside, is what the pole logic below
        // expects: surf114_unknown's sides read as poles, exactly on them).
        let own: Option<&Curve> = match curve.as_ref() {
            Curve::OnSurface { surface, pcurve } if Arc::ptr_eq(surface, &self.surface) => {
                let usable = |q: DVec2| {
                    q.is_finite() && in_range(q) && surf.degenerate_direction(q.x, q.y).is_none()
                };
                // And where it starts at the loop's hint: the second use of a seam (both
                // sides of a closed B-spline sewn into one edge) lies on the other side.
                let extent = (0..2)
                    .map(|d| range[d].1 - range[d].0)
                    .filter(|x| x.is_finite())
                    .fold(0.0, f64::max);
                let starts_at_hint =
                    hint.is_none_or(|h| pcurve.point2(ts[0]).distance(h) <= 1e-7 * extent);
                (starts_at_hint && ts.iter().all(|&t| usable(pcurve.point2(t))))
                    .then_some(&**pcurve)
            }
            _ => None,
        };
        let project = |t: f64, prev: Option<(DVec2, Option<usize>)>| -> (DVec2, Option<usize>) {
            let (mut q, pole) = match own {
                Some(own) => (own.point2(t), None),
                None => {
                    let mut start = prev.filter(|(_, free)| free.is_none()).map(|(h, _)| h);
                    let p = curve.point(t);
                    if let Some(pc) = &pcurve {
                        let q = pc.point2(t);
                        if q.is_finite() && surf.point(q.x, q.y).distance(p) < self.geo_tol {
                            start = Some(q);
                        }
                    }
                    let q = surf.project_boundary(p, start);
                    (q, surf.degenerate_direction(q.x, q.y))
                }
            };
            if let Some((h, free)) = prev {
                // Not near a pole's arbitrary coordinate: that would pick a copy at random.
                if let (Some(per), false) = (pu, free == Some(0)) {
                    q.x = unwrap_near(q.x, h.x, per);
                }
                if let (Some(per), false) = (pv, free == Some(1)) {
                    q.y = unwrap_near(q.y, h.y, per);
                }
            }
            (q, pole)
        };
        let mut uv = Vec::with_capacity(ts.len());
        let mut poles = Vec::with_capacity(ts.len());
        let mut prev = hint.map(|h| (h, surf.degenerate_direction(h.x, h.y)));
        for &t in &ts {
            let (q, pole) = project(t, prev);
            uv.push(q);
            poles.push(pole);
            prev = Some((q, pole));
        }
        settle_pole_samples(&mut uv, &poles, hint);
        // Refine where the (u, v) polygon strays from the curve: the midpoint of a segment,
        // mapped to the surface, must lie within 1/200 of the chord of the curve's midpoint, so
        // that the polygon bounds the face's area to a few 1e-4 (containment tests and areas
        // depend on it). A segment that passed is not measured again; its halves are.
        let mut points: Vec<DVec3> = ts.iter().map(|&t| curve.point(t)).collect();
        let mut passed = vec![false; ts.len() - 1];
        for _ in 0..6 {
            let mut refined = false;
            let (mut t2, mut uv2, mut poles2, mut points2, mut passed2) = (
                vec![ts[0]],
                vec![uv[0]],
                vec![poles[0]],
                vec![points[0]],
                Vec::with_capacity(passed.len()),
            );
            for i in 0..ts.len() - 1 {
                let (a, b) = (points[i], points[i + 1]);
                if !passed[i] {
                    let tm = 0.5 * (ts[i] + ts[i + 1]);
                    let pm = curve.point(tm);
                    let mid = uv[i].lerp(uv[i + 1], 0.5);
                    let dev = surf.point(mid.x, mid.y).distance(pm);
                    if dev > 5e-3 * a.distance(b) + 1e-9 * self.geo_tol.max(1.0)
                        && a.distance(b) > 1e-3 * self.geo_tol
                    {
                        let hint = if poles[i].is_some() {
                            (uv[i + 1], poles[i + 1])
                        } else {
                            (uv[i], poles[i])
                        };
                        let (mut q, pole) = project(tm, Some(hint));
                        // Keep the midpoint in the copy of the domain of its left neighbour
                        // (its right one where the left is a pole).
                        if let Some(per) = pu {
                            q.x = unwrap_near(q.x, hint.0.x, per);
                        }
                        if let Some(per) = pv {
                            q.y = unwrap_near(q.y, hint.0.y, per);
                        }
                        t2.push(tm);
                        uv2.push(q);
                        poles2.push(pole);
                        points2.push(pm);
                        passed2.extend([false, false]);
                        refined = true;
                    } else {
                        passed2.push(true);
                    }
                } else {
                    passed2.push(true);
                }
                t2.push(ts[i + 1]);
                uv2.push(uv[i + 1]);
                poles2.push(poles[i + 1]);
                points2.push(b);
            }
            ts = t2;
            uv = uv2;
            poles = poles2;
            points = points2;
            passed = passed2;
            if !refined || ts.len() > 4096 {
                break;
            }
        }
        settle_pole_samples(&mut uv, &poles, hint);
        self.pass_poles(&mut uv);
        Coedge {
            kind: CoedgeKind::Edge { edge, forward },
            uv,
            t: ts,
        }
    }

    /// The (u, v) ends of an edge that lies along a pole line (a degenerate edge written with
    /// a 3D curve of no length: a B-spline of coincident poles from I-DEAS, CATIA and others;
    /// stress 20261224:23 in the `poles` style) from its PCURVE as it is, shifted by whole
    /// periods across the pole line to start near `hint`. Projection cannot place them: at a
    /// pole one coordinate is arbitrary, so every sample came out at one (u, v) and the loop
    /// turned back along the pole line. None unless every sample is at a pole and the PCURVE
    /// maps onto the curve there.
    fn along_pole_line(
        &self,
        curve: &crate::geom::curve::Curve,
        pc: &crate::geom::curve::Curve,
        ts: &[f64],
        hint: Option<DVec2>,
    ) -> Option<(DVec2, DVec2)> {
        let surf = &*self.surface;
        for &t in ts {
            let q = pc.point2(t);
            if !q.is_finite()
                || surf.degenerate_direction(q.x, q.y).is_none()
                || surf.point(q.x, q.y).distance(curve.point(t)) >= self.geo_tol
            {
                return None;
            }
        }
        let (mut first, mut last) = (pc.point2(ts[0]), pc.point2(ts[ts.len() - 1]));
        if first.distance(last) <= 1e-9 {
            return None;
        }
        if let Some(h) = hint {
            // Along the pole line the hint's coordinate says nothing: shift across it only.
            let free = surf.degenerate_direction(first.x, first.y);
            let periods = surf.periods();
            for d in 0..2 {
                if let (Some(p), false) = (periods[d], free == Some(d)) {
                    let shift = unwrap_near(first[d], h[d], p) - first[d];
                    first[d] += shift;
                    last[d] += shift;
                }
            }
        }
        Some((first, last))
    }

    /// An edge through a pole (a sphere's meridian over its top) comes out on the other
    /// side half a turn over, and half a turn either way is as near: the projection's copy
    /// was a coin toss, and its last sample, projected from the next edge's side, could land
    /// a period from the rest (foot_sw2017's quarter spheres, a 2 pi segment inside the
    /// loop). The samples are made continuous, and at a pole the turn runs the way that keeps
    /// the face on the loop's left: along the top of the domain against the free direction,
    /// along its bottom with it (the other way round for a reversed face).
    fn pass_poles(&self, uv: &mut [DVec2]) {
        let surf = &*self.surface;
        let periods = surf.periods();
        let ranges = surf.natural_range();
        for d in 0..2 {
            let Some(per) = periods[d] else { continue };
            let o = 1 - d;
            for i in 1..uv.len() {
                let (a, b) = (uv[i - 1], uv[i]);
                let mut delta = (b[d] - a[d]).rem_euclid(per);
                if delta > 0.5 * per {
                    delta -= per;
                }
                // Near the pole on both sides (within about 3 degrees of a sphere's pole).
                if delta.abs() > 0.45 * per
                    && nearly_degenerate(surf, a, d, 0.05)
                    && nearly_degenerate(surf, b, d, 0.05)
                {
                    let (lo, hi) = ranges[o];
                    let top = (a[o] - hi).abs() < (a[o] - lo).abs();
                    // u free (d = 0): the top is run towards -u; v free: the right side
                    // (u high) is run towards +v.
                    let sign = if d == 0 { -1.0 } else { 1.0 } * if top { 1.0 } else { -1.0 };
                    delta = sign * self.sense * delta.abs();
                }
                uv[i][d] = a[d] + delta;
            }
        }
    }

    /// A synthetic edge along the straight (u, v) segment a -> b of this face's surface.
    fn add_uv_edge(&mut self, a: DVec2, b: DVec2, va: VertexId, vb: VertexId) -> EdgeId {
        let line = Curve::Line {
            origin: a.extend(0.0),
            dir: (b - a).extend(0.0),
        };
        let curve = self.model.add_curve(Curve::OnSurface {
            surface: self.surface.clone(),
            pcurve: Box::new(line),
        });
        self.model.add_edge(Edge {
            curve,
            t_start: 0.0,
            t_end: 1.0,
            start: va,
            end: vb,
            step_id: None,
            pcurves: vec![],
        })
    }

    fn straight_coedge(&self, edge: EdgeId, forward: bool, a: DVec2, b: DVec2) -> Coedge {
        let n = 8;
        let mut c = Coedge {
            kind: CoedgeKind::Edge {
                edge,
                forward: true,
            },
            uv: (0..=n).map(|i| a.lerp(b, i as f64 / n as f64)).collect(),
            t: (0..=n).map(|i| i as f64 / n as f64).collect(),
        };
        if !forward {
            // The edge runs a -> b; this use runs b -> a.
            c = reverse_coedge(&c);
        }
        c
    }

    fn pole_coedge(&self, v: VertexId, a: DVec2, b: DVec2) -> Coedge {
        Coedge {
            kind: CoedgeKind::Pole { vertex: v },
            uv: vec![a, b],
            t: vec![],
        }
    }

    fn is_pole(&self, q: DVec2) -> Option<usize> {
        self.surface.degenerate_direction(q.x, q.y)
    }

    /// The natural-bounds rectangle (full periods where periodic), with `corner` as its
    /// first corner, reusing `vertex` there when given.
    fn natural_bounds(&mut self, corner: Option<(VertexId, DVec2)>) -> Result<Loop, String> {
        self.natural_bounds_at(corner.map(|c| c.0), corner.map(|c| c.1))
    }

    /// [`Self::natural_bounds`] with its first corner at `at` (periodic directions only) and
    /// `vertex` reused there.
    fn natural_bounds_at(
        &mut self,
        vertex: Option<VertexId>,
        at: Option<DVec2>,
    ) -> Result<Loop, String> {
        let corner = at.map(|q| (vertex, q));
        let s = self.surface.clone();
        let [ru, rv] = s.natural_range();
        let [pu, pv] = s.periods();
        let (u0, v0) = match corner {
            Some((_, q)) => (
                if pu.is_some() { q.x } else { ru.0 },
                if pv.is_some() { q.y } else { rv.0 },
            ),
            None => (ru.0, rv.0),
        };
        let u1 = u0 + pu.unwrap_or(ru.1 - ru.0);
        let v1 = v0 + pv.unwrap_or(rv.1 - rv.0);
        if ![u0, u1, v0, v1].iter().all(|x| x.is_finite()) {
            return Err("the face has no boundary and its surface is unbounded".into());
        }
        // The sides of the domain, counter-clockwise from (u0, v0); the u sides are split where
        // an interior pole line meets them (their corners are the pole, which the line's
        // nodes are: `interior_pole_lines`).
        let poles = interior_pole_lines(&s, (u0, u1), (v0, v1));
        let mut corners = vec![DVec2::new(u0, v0), DVec2::new(u1, v0)];
        corners.extend(poles.iter().map(|&v| DVec2::new(u1, v)));
        corners.push(DVec2::new(u1, v1));
        corners.push(DVec2::new(u0, v1));
        corners.extend(poles.iter().rev().map(|&v| DVec2::new(u0, v)));
        let n = corners.len();
        // Which side each segment k (corners k -> k + 1) is on: 0 bottom, 1 right, 2 top, 3 left.
        let side_of = |k: usize| {
            let (a, b) = (corners[k], corners[(k + 1) % n]);
            if a.y == b.y {
                if a.y == v0 { 0 } else { 2 }
            } else if a.x == u1 {
                1
            } else {
                3
            }
        };
        // Corner vertices, merged where they coincide in 3D (periodic sides, poles); the given
        // vertex goes on the corner where it lies, not always on the first (a sphere's vertex
        // loop at its v = +pi/2 pole put there made both poles one node: stress 2:868,
        // triangles from pole to pole, 3.3 mm off at a 0.012 mm tolerance). The corners are
        // the surface's own points, so coincident ones agree to rounding: they merge within
        // the loop tolerance only while that is small against the surface (the same file
        // declared a 2 mm uncertainty on a 16 mm model, which merged the two poles).
        let grid = (0..25).map(|k| {
            let (a, b) = ((k % 5) as f64 / 4.0, (k / 5) as f64 / 4.0);
            s.point(u0 + a * (u1 - u0), v0 + b * (v1 - v0))
        });
        let merge = self
            .geo_tol
            .min(1e-4 * crate::geom::bbox_diagonal(grid).max(1e-300));
        let given = corner.and_then(|c| c.0);
        let mut verts: Vec<VertexId> = Vec::new();
        for (i, q) in corners.iter().enumerate() {
            let p = s.point(q.x, q.y);
            let found = (0..i).find(|&j| self.vertex_point(verts[j]).distance(p) < merge);
            let v = match (found, given) {
                (Some(j), _) => verts[j],
                (None, Some(v)) if self.vertex_point(v).distance(p) < merge => v,
                _ => self.model.add_vertex(p, None),
            };
            verts.push(v);
        }
        let mut coedges = Vec::new();
        // Segments made as edges, by (side, the segment's v or u range from low to high).
        let mut made: Vec<(usize, (f64, f64), EdgeId)> = Vec::new();
        let span = |a: DVec2, b: DVec2, side: usize| {
            let (x, y) = if side.is_multiple_of(2) {
                (a.x, b.x)
            } else {
                (a.y, b.y)
            };
            (x.min(y), x.max(y))
        };
        for k in 0..n {
            let (a, b) = (corners[k], corners[(k + 1) % n]);
            let (va, vb) = (verts[k], verts[(k + 1) % n]);
            let side = side_of(k);
            let mid = a.lerp(b, 0.5);
            if va == vb && self.is_pole(mid).is_some() {
                coedges.push(self.pole_coedge(va, a, b));
                continue;
            }
            // Opposite sides of a periodic direction are one edge (a seam).
            let range = span(a, b, side);
            let twin = match side {
                2 if pv.is_some() => made
                    .iter()
                    .find(|(s0, r, _)| *s0 == 0 && *r == range)
                    .map(|x| x.2),
                3 if pu.is_some() => made
                    .iter()
                    .find(|(s0, r, _)| *s0 == 1 && *r == range)
                    .map(|x| x.2),
                _ => None,
            };
            match twin {
                Some(e) => {
                    // The twin was made running up its side (low to high); this side runs the
                    // other way, one period over.
                    let (dir, by) = if side == 2 {
                        (1, v1 - v0)
                    } else {
                        (0, u0 - u1)
                    };
                    let mut back = DVec2::ZERO;
                    back[dir] = by;
                    let mut c = reverse_coedge(&self.straight_coedge(e, true, b - back, a - back));
                    shift(&mut c, dir, by);
                    coedges.push(c);
                }
                None => {
                    let e = self.add_uv_edge(a, b, va, vb);
                    made.push((side, range, e));
                    coedges.push(self.straight_coedge(e, true, a, b));
                }
            }
        }
        for (i, &v) in poles.iter().enumerate() {
            // The corner (u1, v) is the pole line's vertex (corner 2 + i).
            let vertex = verts[2 + i];
            self.inside
                .push(self.pole_coedge(vertex, DVec2::new(u0, v), DVec2::new(u1, v)));
        }
        let mut l = Loop {
            coedges,
            uv_area: 0.0,
        };
        if self.sense < 0.0 {
            l.coedges = l.coedges.iter().rev().map(reverse_coedge).collect();
        }
        l.uv_area = signed_area(&l.polygon());
        Ok(l)
    }
}

/// At a pole the degenerate coordinate of a sample is arbitrary: it takes the limit along the
/// edge (its neighbour's value, the loop's `hint` for the first of a run at the start), before
/// refinement (whose midpoints would otherwise land between two copies of the domain) and
/// after.
fn settle_pole_samples(uv: &mut [DVec2], poles: &[Option<usize>], hint: Option<DVec2>) {
    let m = uv.len();
    for i in 0..m {
        if let Some(d) = poles[i] {
            if i + 1 < m && poles[i + 1].is_none() {
                uv[i][d] = uv[i + 1][d];
            } else if i > 0 {
                uv[i][d] = uv[i - 1][d];
            } else if let Some(h) = hint {
                // The first of samples at a pole: the loop's, where it came from (an edge
                // wholly at a pole kept where Newton stopped, and pole_lunes_sphere's lune
                // folded when that moved 0.012 off its neighbours).
                uv[i][d] = h[d];
            }
        }
    }
}

/// The values v strictly inside (v0, v1) where the surface collapses along u for every u: a
/// revolved profile that crosses the axis inside its range (OpenCASCADE writes an arc revolved
/// from axis to axis as the revolution of its whole circle, bounded by a vertex loop alone:
/// stress 2:321, 2:769), or a spindle torus's tube where it crosses the axis. Meshed as an
/// ordinary v line, its nodes met at the axis point from many u and folded there (a
/// non-manifold edge); as a pole line all its nodes are that one point. Scanned at the middle
/// u, refined by golden section on |S_u| (which vanishes linearly there), checked at two u.
fn interior_pole_lines(s: &Surface, (u0, u1): (f64, f64), (v0, v1): (f64, f64)) -> Vec<f64> {
    if !matches!(s, Surface::Revolution { .. } | Surface::Torus { .. }) {
        return Vec::new();
    }
    let um = 0.5 * (u0 + u1);
    let speed = |v: f64| s.derivs(um, v).su.length();
    let n = 256;
    let vs: Vec<f64> = (0..=n)
        .map(|k| v0 + (v1 - v0) * k as f64 / n as f64)
        .collect();
    let (sp, sv): (Vec<f64>, Vec<f64>) = vs
        .iter()
        .map(|&v| {
            let d = s.derivs(um, v);
            (d.su.length(), d.sv.length())
        })
        .unzip();
    let scale = sp.iter().chain(&sv).copied().fold(0.0, f64::max);
    let mut out: Vec<f64> = Vec::new();
    for k in 1..n {
        if !(sp[k] <= sp[k - 1] && sp[k] <= sp[k + 1] && sp[k] < 0.05 * scale) {
            continue;
        }
        let (mut a, mut b) = (vs[k - 1], vs[k + 1]);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let (c, d) = (b - g * (b - a), a + g * (b - a));
            if speed(c) < speed(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let v = 0.5 * (a + b);
        let end = 1e-9 * (v1 - v0);
        let on_line = [um, u0 + 0.3 * (u1 - u0)]
            .iter()
            .all(|&u| s.degenerate_direction(u, v) == Some(0));
        if v - v0 > end && v1 - v > end && on_line && out.iter().all(|&w| (w - v).abs() > end) {
            out.push(v);
        }
    }
    out
}

/// The middle of the widest gap, modulo `period`, between the ranges the loops cover in
/// direction `dir` (the loops' own parameter where there is no gap).
fn widest_gap(loops: &[Loop], dir: usize, period: f64) -> f64 {
    let mut spans: Vec<(f64, f64)> = loops
        .iter()
        .map(|l| {
            let poly = l.polygon();
            let lo = poly.iter().map(|q| q[dir]).fold(f64::INFINITY, f64::min);
            let hi = poly
                .iter()
                .map(|q| q[dir])
                .fold(f64::NEG_INFINITY, f64::max);
            let start = crate::geom::wrap(lo, 0.0, period);
            (start, start + (hi - lo))
        })
        .filter(|s| s.0.is_finite() && s.1.is_finite())
        .collect();
    if spans.is_empty() {
        return 0.0;
    }
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Merge overlapping spans, then look at the gaps, the last wrapping to the first.
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for s in spans {
        match merged.last_mut() {
            Some(m) if s.0 <= m.1 => m.1 = m.1.max(s.1),
            _ => merged.push(s),
        }
    }
    let mut best = (f64::NEG_INFINITY, 0.0);
    for i in 0..merged.len() {
        let end = merged[i].1;
        let next = if i + 1 < merged.len() {
            merged[i + 1].0
        } else {
            merged[0].0 + period
        };
        if next - end > best.0 {
            best = (next - end, 0.5 * (end + next));
        }
    }
    if best.0 > 0.0 { best.1 } else { 0.0 }
}

/// What [`build_face_loops`] returns.
#[derive(Debug)]
pub struct FaceLoops {
    /// Outer loop first, then holes.
    pub loops: Vec<Loop>,
    /// The face's sense, as its loops show it: the file's, unless the outer loop runs
    /// clockwise about the normal the file gives, in which case the loops win (they are what
    /// neighbouring faces agree on) and a warning says so.
    pub same_sense: bool,
    /// What the builder found worth saying.
    pub warnings: Vec<String>,
    /// Pole lines inside the face (a revolved profile that crosses the axis inside the
    /// face's range), as pole coedges: inside curves whose nodes are all one vertex.
    pub inside_curves: Vec<Coedge>,
}

/// Builds a face's loops in (u, v); see the module contract. The steps are the methods of
/// `Builder`, in the order they run here.
pub fn build_face_loops(
    model: &mut Model,
    surface_id: SurfaceId,
    same_sense: bool,
    raw: &[RawLoop],
) -> Result<FaceLoops, String> {
    let surface = model.surfaces[surface_id.index()].clone();
    let geo_tol = (100.0 * model.tolerance).max(1e-6 * model.size()).max(1e-5);
    let mut b = Builder {
        model,
        surface_id,
        surface: surface.clone(),
        sense: if same_sense { 1.0 } else { -1.0 },
        geo_tol,
        warnings: Vec::new(),
        inside: Vec::new(),
    };
    let (mut works, natural_corner) = b.sample_loops(raw);
    if works.iter().all(|w| w.coedges.is_empty()) {
        let l = b.natural_bounds(natural_corner.flatten())?;
        return Ok(FaceLoops {
            loops: vec![l],
            same_sense,
            warnings: b.warnings,
            inside_curves: b.inside,
        });
    }
    if natural_corner.is_some() {
        b.warnings
            .push("a vertex loop off any pole was ignored (the face has other loops)".into());
    }
    let periods = surface.periods();
    for dir in 0..2 {
        if let Some(per) = periods[dir] {
            b.unwrap_direction(&mut works, dir, per)?;
        }
    }
    // A vertex loop at a pole that no cut consumed marks the pole as inside the face.
    let pole_inside = works
        .iter()
        .any(|w| w.pole.is_some() && w.coedges.is_empty());
    works.retain(|w| !w.coedges.is_empty());
    b.open_lune(&mut works);
    let mut loops = b.close_loops(works);
    // Loops that enclose nothing (a boundary that runs out and back along itself): the face
    // has no area to mesh, and calling it a hole would make the whole surface the face.
    if !loops.is_empty()
        && loops
            .iter()
            .all(|l| encloses_nothing(l.uv_area, &l.polygon()))
    {
        return Err("zero-area face: its loops enclose no area".into());
    }
    let same_sense = b.bound_holes_only(&mut loops, same_sense, pole_inside);
    b.order_loops(&mut loops);
    Ok(FaceLoops {
        loops,
        same_sense,
        warnings: b.warnings,
        inside_curves: b.inside,
    })
}

impl Builder<'_> {
    /// Step 1: every edge use sampled; vertex loops classified (a pole, or a corner of the
    /// natural bounds, returned on its own).
    fn sample_loops(&mut self, raw: &[RawLoop]) -> (Vec<Work>, Option<Option<(VertexId, DVec2)>>) {
        let mut works: Vec<Work> = Vec::new();
        let mut natural_corner: Option<Option<(VertexId, DVec2)>> = None;
        for r in raw {
            match r {
                RawLoop::Edges(uses) => {
                    if uses.is_empty() {
                        continue;
                    }
                    let mut coedges: Vec<Coedge> = Vec::new();
                    let mut starts = Vec::new();
                    for &(e, fwd) in uses {
                        let hint = coedges.last().and_then(|c| c.uv.last().copied());
                        coedges.push(self.sample_once(e, fwd, hint));
                        let ed = &self.model.edges[e.index()];
                        starts.push(if fwd { ed.start } else { ed.end });
                    }
                    works.push(Work {
                        coedges,
                        starts,
                        pole: None,
                    });
                }
                RawLoop::Vertex(v) => {
                    let p = self.vertex_point(*v);
                    let q = self.surface.project(p, None);
                    if self.is_pole(q).is_some() {
                        works.push(Work {
                            coedges: vec![],
                            starts: vec![*v],
                            pole: Some(*v),
                        });
                    } else {
                        natural_corner = Some(Some((*v, q)));
                    }
                }
            }
        }
        (works, natural_corner)
    }

    /// Step 2, per periodic direction: seams placed on the side their face's interior lies
    /// on; without a seam, loops chained continuously and those that wind around joined by a
    /// cut or closed by the pole or natural boundary they enclose.
    fn unwrap_direction(
        &mut self,
        works: &mut Vec<Work>,
        dir: usize,
        per: f64,
    ) -> Result<(), String> {
        let surface = self.surface.clone();
        let other = 1 - dir;
        let range_start = surface.natural_range()[dir].0;
        let seam_tol = 1e-7 * per;
        // Edges used twice by this face are seam candidates.
        let mut use_count: std::collections::HashMap<EdgeId, usize> = Default::default();
        for w in works.iter() {
            for c in &w.coedges {
                if let CoedgeKind::Edge { edge, .. } = c.kind {
                    *use_count.entry(edge).or_default() += 1;
                }
            }
        }
        // A coedge along an iso-line of `dir`: its value there, and the span and travel
        // along the other direction.
        let along = |c: &Coedge| -> Option<(f64, (f64, f64), f64)> {
            let CoedgeKind::Edge { .. } = c.kind else {
                return None;
            };
            let (lo, hi) =
                c.uv.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, z), q| {
                        (a.min(q[dir]), z.max(q[dir]))
                    });
            let (a, z) = (c.uv[0][other], c.uv.last().unwrap()[other]);
            (hi - lo < seam_tol.max(1e-9)).then(|| {
                (
                    crate::geom::wrap(lo, range_start, per),
                    (a.min(z), a.max(z)),
                    z - a,
                )
            })
        };
        let isolines: Vec<(f64, (f64, f64), f64)> = works
            .iter()
            .flat_map(|w| w.coedges.iter().filter_map(along))
            .collect();
        // Two different edges along one iso-line, over a common span and run opposite ways,
        // are the two sides of a seam as much as one edge used twice (an edge the file split
        // at a pole: spaceship_alias's seam of #50 in four pieces; chained by continuity,
        // which copy the piece after the pole took was chance).
        let opposed = |(x, (lo, hi), travel): (f64, (f64, f64), f64)| {
            isolines.iter().any(|&(y, (lo2, hi2), travel2)| {
                let d = (x - y).rem_euclid(per);
                (d < seam_tol.max(1e-9) || per - d < seam_tol.max(1e-9))
                    && lo.max(lo2) < hi.min(hi2)
                    && travel * travel2 < 0.0
            })
        };
        let mut seam: Option<f64> = None;
        for w in works.iter() {
            for c in &w.coedges {
                if let (CoedgeKind::Edge { edge, .. }, Some(line)) = (c.kind, along(c))
                    && seam.is_none()
                    && (use_count[&edge] >= 2 || opposed(line))
                {
                    seam = Some(line.0);
                }
            }
        }
        if let Some(c0) = seam {
            let near_seam = |x: f64| {
                let r = (x - c0).rem_euclid(per);
                r < seam_tol.max(1e-9) * 10.0 || per - r < seam_tol.max(1e-9) * 10.0
            };
            // Interior is left of travel (right when the face is reversed): that decides the
            // side of the domain each seam use lies on. Data whose loops run against the face
            // sense (seen in the wild) only close with the other choice: take it, and say so.
            let original: Vec<Vec<Coedge>> = works.iter().map(|w| w.coedges.clone()).collect();
            for attempt in [1.0, -1.0] {
                for (w, orig) in works.iter_mut().zip(&original) {
                    w.coedges = orig.clone();
                    for c in &mut w.coedges {
                        if c.uv.iter().all(|q| near_seam(q[dir])) {
                            let travel = c.uv.last().unwrap()[other] - c.uv[0][other];
                            let s = self.sense * attempt;
                            let high = if dir == 0 {
                                s * travel > 0.0
                            } else {
                                s * travel < 0.0
                            };
                            let target = if high { c0 + per } else { c0 };
                            let by = target - c.uv[0][dir];
                            shift(c, dir, by);
                        } else {
                            let mean = c.uv.iter().map(|q| q[dir]).sum::<f64>() / c.uv.len() as f64;
                            let by = crate::geom::wrap(mean, c0, per) - mean;
                            shift(c, dir, by);
                        }
                    }
                }
                let closes = works.iter().all(|w| {
                    let n = w.coedges.len();
                    (0..n).all(|i| {
                        let (a, z) = (
                            *w.coedges[i].uv.last().unwrap(),
                            w.coedges[(i + 1) % n].uv[0],
                        );
                        (a[dir] - z[dir]).abs() < 0.25 * per
                            || collapses(&surface, a, z, self.geo_tol)
                    })
                });
                if closes {
                    if attempt < 0.0 {
                        self.warnings.push(
                            "seam uses run against the face sense; placed where the loop closes"
                                .into(),
                        );
                    }
                    break;
                }
            }
            return Ok(());
        }
        // No seam: chain continuously, then see which loops wind around.
        let mut winding: Vec<i64> = Vec::new();
        for w in works.iter_mut() {
            if w.coedges.is_empty() {
                winding.push(0);
                continue;
            }
            let first_mean =
                w.coedges[0].uv.iter().map(|q| q[dir]).sum::<f64>() / w.coedges[0].uv.len() as f64;
            let by = crate::geom::wrap(first_mean, range_start, per) - first_mean;
            shift(&mut w.coedges[0], dir, by);
            for i in 1..w.coedges.len() {
                let prev_end = w.coedges[i - 1].uv.last().unwrap()[dir];
                let start = w.coedges[i].uv[0][dir];
                let by = unwrap_near(start, prev_end, per) - start;
                shift(&mut w.coedges[i], dir, by);
            }
            // A loop that closes up to a whole number of periods winds around; one whose ends
            // differ otherwise closes through a pole (step 3 inserts that segment).
            let mut total =
                w.coedges.last().unwrap().uv.last().unwrap()[dir] - w.coedges[0].uv[0][dir];
            let mut k = (total / per).round();
            // Closed up to a whole number of periods: exactly, or within a gap that is one
            // point in 3D where the surface is regular (the loop's first and last edges meet
            // as loosely as its other junctions: an Inventor bore's loop chains B-spline
            // intersection curves and circle arcs whose ends differ by 1e-6 of a turn).
            let closes_around = |w: &Work, total: f64, k: f64| {
                let residual = (total - k * per).abs();
                if residual < 1e-6 * per {
                    return true;
                }
                let last = *w.coedges.last().unwrap().uv.last().unwrap();
                let mut first = w.coedges[0].uv[0];
                first[dir] += k * per;
                residual < 1e-3 * per
                    && surface
                        .point(last.x, last.y)
                        .distance(surface.point(first.x, first.y))
                        < self.geo_tol
                    && !turns_at_pole(&surface, last, first, self.geo_tol)
            };
            // At a pole or apex the direction around is free: a loop that passes through one
            // (a cone sector whose edges meet at the apex) turns there, it does not wind. The
            // chain above may have turned the wrong way at that junction (the two ways are
            // equally near): the coedges after it are moved back by the winding.
            if k != 0.0 && closes_around(w, total, k) {
                let n = w.coedges.len();
                let at_pole = (0..n - 1).find(|&i| {
                    let (a, z) = (*w.coedges[i].uv.last().unwrap(), w.coedges[i + 1].uv[0]);
                    (a[dir] - z[dir]).abs() > 1e-9 * per
                        && turns_at_pole(&surface, a, z, self.geo_tol)
                });
                if let Some(i) = at_pole {
                    for c in &mut w.coedges[i + 1..] {
                        shift(c, dir, -k * per);
                    }
                    total -= k * per;
                    k = 0.0;
                }
            }
            winding.push(if k != 0.0 && closes_around(w, total, k) {
                k as i64
            } else {
                0
            });
        }
        let winders: Vec<usize> = (0..works.len()).filter(|&i| winding[i] != 0).collect();
        if winders.is_empty() {
            return Ok(());
        }
        let poles: Vec<usize> = (0..works.len())
            .filter(|&i| works[i].pole.is_some())
            .collect();
        match (winders.len(), poles.len()) {
            (2, _)
                if winding[winders[0]] == -winding[winders[1]]
                    && winding[winders[0]].abs() == 1 =>
            {
                join_two(self, works, winders[0], winders[1], dir, per)?;
            }
            (1, 1) if winding[winders[0]].abs() == 1 => {
                let pole_v = works[poles[0]].pole.unwrap();
                let pq = surface.project(self.vertex_point(pole_v), None);
                close_to_boundary(self, works, winders[0], dir, Some((pole_v, pq[other])))?;
                works.remove(poles[0]);
            }
            (1, 0) if winding[winders[0]].abs() == 1 => {
                close_to_boundary(self, works, winders[0], dir, None)?;
            }
            _ => {
                return Err(format!(
                    "loops wind around the {} direction {:?} times, which no face can do",
                    ["u", "v"][dir],
                    winders.iter().map(|&i| winding[i]).collect::<Vec<_>>()
                ));
            }
        }
        Ok(())
    }

    /// Step 2b: a loop through two poles (a lune between two meridians) closes either way
    /// round the pole: if no loop runs as an outer loop, take the way that makes one.
    fn open_lune(&self, works: &mut [Work]) {
        let surface = &self.surface;
        let periods = surface.periods();
        let is_outer = |w: &Work| work_area(w) * self.sense > 0.0;
        if !works.iter().any(is_outer) {
            'flip: for w in works.iter_mut() {
                // An edge of no length at a pole (I-DEAS 8 writes one at each end of a
                // sphere's lune, with no PCURVE) sits at whatever u its projection gave:
                // it would count two turns where the loop turns once. Junctions are taken
                // between the edges that have a length; the collapsed ones in between move
                // with the run they end, along the pole line, which changes no area.
                let real: Vec<usize> = (0..w.coedges.len())
                    .filter(|&i| !collapsed_at_pole(surface, &w.coedges[i], self.geo_tol))
                    .collect();
                let n = real.len();
                let junctions: Vec<usize> = (0..n)
                    .filter(|&i| {
                        let (a, z) = (
                            *w.coedges[real[i]].uv.last().unwrap(),
                            w.coedges[real[(i + 1) % n]].uv[0],
                        );
                        a.distance(z) > 1e-9 && turns_at_pole(surface, a, z, self.geo_tol)
                    })
                    .map(|i| real[i])
                    .collect();
                if junctions.len() != 2 {
                    continue;
                }
                for dir in 0..2 {
                    let Some(per) = periods[dir] else { continue };
                    for sign in [1.0, -1.0] {
                        let mut trial = Work {
                            coedges: w.coedges.clone(),
                            starts: w.starts.clone(),
                            pole: None,
                        };
                        for c in &mut trial.coedges[junctions[0] + 1..=junctions[1]] {
                            shift(c, dir, sign * per);
                        }
                        if is_outer(&trial) {
                            w.coedges = trial.coedges;
                            break 'flip;
                        }
                    }
                }
            }
        }
    }

    /// Step 3: pole segments inserted and tiny (u, v) gaps at coedge junctions snapped.
    fn close_loops(&mut self, works: Vec<Work>) -> Vec<Loop> {
        let surface = self.surface.clone();
        let mut loops: Vec<Loop> = Vec::new();
        for w in works {
            let mut out: Vec<Coedge> = Vec::new();
            let n = w.coedges.len();
            let tols = uv_tolerances(&w.coedges, surface.periods());
            let tol = tols.min_element();
            // Gaps measured per direction, in units of that direction's tolerance: u is an
            // angle and v a length on a cone, and in a file in metres one tolerance from
            // both extents was a tenth of a turn, which took a turn at the apex for a gap
            // to close (stress 20261224:66, metre style).
            let within = |a: DVec2, z: DVec2, k: f64| ((a - z).abs() / tols).max_element() <= k;
            for (i, c) in w.coedges.iter().enumerate() {
                out.push(c.clone());
                let next = &w.coedges[(i + 1) % n];
                let (a, z) = (*c.uv.last().unwrap(), next.uv[0]);
                let gap3 = surface.point(a.x, a.y).distance(surface.point(z.x, z.y));
                if !(within(a, z, 1.0) || gap3 < self.geo_tol && within(a, z, 1e3)) {
                    if collapses(&surface, a, z, self.geo_tol) {
                        let v = w.starts[(i + 1) % n];
                        out.push(self.pole_coedge(v, a, z));
                    } else {
                        self.warnings.push(format!(
                            "loop does not close in (u,v): gap {:.3e} after coedge {i}",
                            a.distance(z)
                        ));
                    }
                }
            }
            fold_degenerate_edges_at_poles(&surface, &mut out, tol);
            // Snap: each coedge starts exactly where the previous one ended (the two are one
            // vertex in 3D, within the data's tolerance).
            let m = out.len();
            for i in 0..m {
                let end = *out[i].uv.last().unwrap();
                let next = &mut out[(i + 1) % m];
                let close3 = surface
                    .point(end.x, end.y)
                    .distance(surface.point(next.uv[0].x, next.uv[0].y))
                    < self.geo_tol;
                if within(next.uv[0], end, 1.0) || (close3 && within(next.uv[0], end, 1e3)) {
                    next.uv[0] = end;
                }
            }
            let mut l = Loop {
                coedges: out,
                uv_area: 0.0,
            };
            l.uv_area = signed_area(&l.polygon());
            loops.push(l);
        }
        loops
    }

    /// Step 3b: only holes (a closed surface with holes drilled in it): the natural bounds
    /// are the outer loop; or else the face's sense disagrees with its loops and the loops
    /// win. One hole alone is read as a sense the writer got wrong, unless the face also has
    /// a vertex loop at a pole (`pole_inside`: OpenCASCADE writes one for a sphere's pole
    /// that lies inside the face), which shows that the face extends beyond the loop.
    /// Returns the face's sense.
    fn bound_holes_only(
        &mut self,
        loops: &mut Vec<Loop>,
        same_sense: bool,
        pole_inside: bool,
    ) -> bool {
        let surface = self.surface.clone();
        let mut same_sense = same_sense;
        if !loops.iter().any(|l| l.uv_area * self.sense > 0.0) {
            let biggest = loops.iter().map(|l| l.uv_area.abs()).fold(0.0, f64::max);
            // The seam of the natural bounds goes through the widest gap between the holes, so no
            // hole straddles it.
            let [pu, pv] = surface.periods();
            let corner = DVec2::new(
                pu.map_or(0.0, |p| widest_gap(loops, 0, p)),
                pv.map_or(0.0, |p| widest_gap(loops, 1, p)),
            );
            let natural = if pu.is_some() || pv.is_some() {
                self.natural_bounds_at(None, Some(corner))
            } else {
                self.natural_bounds(None)
            };
            match natural {
                // A closed surface (finite natural bounds) with holes only: the natural bounds are
                // the outer loop when they hold the holes.
                Ok(l)
                    if l.uv_area.abs() > biggest * (1.0 + 1e-9)
                        && (loops.len() > 1 || pole_inside) =>
                {
                    // With a vertex loop at a pole, the file says so itself: nothing to warn of.
                    if !pole_inside {
                        self.warnings.push(
                            "no loop bounds the face from outside: its natural bounds do".into(),
                        );
                    }
                    loops.insert(0, l);
                }
                _ => {
                    self.warnings.push("the face's sense disagrees with its loops (outer loop clockwise about the face normal): following the loops".into());
                    same_sense = !same_sense;
                    self.sense = -self.sense;
                }
            }
        }
        same_sense
    }

    /// Step 4: outer loop first (largest area); holes moved into the outer loop's copy of the
    /// domain.
    fn order_loops(&mut self, loops: &mut [Loop]) {
        let periods = self.surface.periods();
        loops.sort_by(|a, b| b.uv_area.abs().total_cmp(&a.uv_area.abs()));
        if let Some(outer) = loops.first() {
            let outer_poly = outer.polygon();
            let mut moved = Vec::new();
            for (li, l) in loops.iter().enumerate().skip(1) {
                // A hole may touch the outer loop: judge by most of its points, not one.
                let poly = l.polygon();
                let step = (poly.len() / 15).max(1);
                let probes: Vec<DVec2> = poly.iter().step_by(step).copied().collect();
                let inside_with = |off: DVec2| {
                    probes
                        .iter()
                        .filter(|q| point_in_polygon(**q + off, &outer_poly))
                        .count()
                        * 2
                        > probes.len()
                };
                if inside_with(DVec2::ZERO) {
                    continue;
                }
                let mut fixed = None;
                'search: for ku in -1i32..=1 {
                    for kv in -1i32..=1 {
                        let off = DVec2::new(
                            ku as f64 * periods[0].unwrap_or(0.0),
                            kv as f64 * periods[1].unwrap_or(0.0),
                        );
                        if off != DVec2::ZERO && inside_with(off) {
                            fixed = Some(off);
                            break 'search;
                        }
                    }
                }
                match fixed {
                    Some(off) => moved.push((li, off)),
                    None => self.warnings.push(format!(
                        "hole loop {li} lies outside the outer loop in (u,v)"
                    )),
                }
            }
            for (li, off) in moved {
                for c in &mut loops[li].coedges {
                    shift(c, 0, off.x);
                    shift(c, 1, off.y);
                }
            }
            for l in loops.iter().skip(1) {
                if l.uv_area * self.sense > 0.0 {
                    self.warnings
                        .push("a hole loop runs the same way as the outer loop".into());
                    break;
                }
            }
        }
    }
}

/// Whether segments a-b and p-q cross at a point inside both (touching at an end, as a cut
/// does at its own vertices, does not count).
fn segments_cross(a: DVec2, b: DVec2, p: DVec2, q: DVec2) -> bool {
    let scale = (b - a).length().max((q - p).length()).max(1e-300);
    let eps = 1e-9 * scale * scale;
    let o1 = (b - a).perp_dot(p - a);
    let o2 = (b - a).perp_dot(q - a);
    let o3 = (q - p).perp_dot(a - p);
    let o4 = (q - p).perp_dot(b - p);
    ((o1 > eps && o2 < -eps) || (o1 < -eps && o2 > eps))
        && ((o3 > eps && o4 < -eps) || (o3 < -eps && o4 > eps))
}

/// Signed (u, v) area of a loop being placed, closing each gap with a straight segment.
fn work_area(w: &Work) -> f64 {
    let poly: Vec<DVec2> = w
        .coedges
        .iter()
        .flat_map(|c| c.uv[..c.uv.len() - 1].iter().copied())
        .collect();
    signed_area(&poly)
}

/// True when a coedge is an edge of no length at a pole or apex: every sample is the same
/// point in 3D, where the surface degenerates.
fn collapsed_at_pole(s: &Surface, c: &Coedge, tol: f64) -> bool {
    let first = c.uv[0];
    let p = s.point(first.x, first.y);
    matches!(c.kind, CoedgeKind::Edge { .. })
        && s.degenerate_direction(first.x, first.y).is_some()
        && c.uv.iter().all(|q| s.point(q.x, q.y).distance(p) < tol)
}

/// True when the (u, v) segment a -> z maps to one point in 3D (a pole).
fn collapses(s: &Surface, a: DVec2, z: DVec2, tol: f64) -> bool {
    let pa = s.point(a.x, a.y);
    (1..=4).all(|k| {
        let q = a.lerp(z, k as f64 / 4.0);
        s.point(q.x, q.y).distance(pa) < tol
    })
}

/// An edge of no length at a pole (a B-spline collapsed there, written between two runs
/// along the pole by I-DEAS 8) takes whatever (u, v) its projection gives, and the pole runs
/// before and after it go there and back: a spike along the pole line, out of the face (its
/// triangles lay over the surface beyond the face, 14 times the tolerance off). The edge is
/// moved to where the first run starts, and the second run goes straight on from there.
fn fold_degenerate_edges_at_poles(surface: &Surface, out: &mut Vec<Coedge>, tol: f64) {
    let mut k = 1;
    while out.len() >= 3 && k < out.len() {
        let n = out.len();
        let (prev, next) = (k - 1, (k + 1) % n);
        let c = &out[k];
        let degenerate = matches!(c.kind, CoedgeKind::Edge { .. })
            && c.uv.iter().all(|q| q.distance(c.uv[0]) <= tol)
            && surface.degenerate_direction(c.uv[0].x, c.uv[0].y).is_some();
        let same_pole = match (out[prev].kind, out[next].kind) {
            (CoedgeKind::Pole { vertex: a }, CoedgeKind::Pole { vertex: b }) => a == b,
            _ => false,
        };
        if degenerate && same_pole {
            let a = out[prev].uv[0];
            for q in &mut out[k].uv {
                *q = a;
            }
            out[next].uv[0] = a;
            out.remove(prev);
            // The edge is now at `prev`; look past the run after it.
            k = prev + 1;
        } else {
            k += 1;
        }
    }
}

/// True when the (u, v) junction a -> z is a turn at a pole or apex: it collapses in 3D and
/// the surface degenerates there (its derivative along the jump nearly vanishes against the
/// other). Two coedges that meet a few 1e-6 apart in (u, v) on a cylinder (an NX notched
/// tube end's vertex, rounded differently by its two edges) also collapse, but they meet
/// where the surface is regular: no turn, the loop winds on.
fn turns_at_pole(s: &Surface, a: DVec2, z: DVec2, tol: f64) -> bool {
    if !collapses(s, a, z, tol) {
        return false;
    }
    let dir = if (z.x - a.x).abs() >= (z.y - a.y).abs() {
        0
    } else {
        1
    };
    [a, z, a.lerp(z, 0.5)]
        .iter()
        .any(|&q| nearly_degenerate(s, q, dir, 1e-3))
}

/// Whether the surface's speed along parameter direction `dir` at `q` is at most `ratio` of
/// its speed across it: at or near a pole, where that direction barely moves the point.
fn nearly_degenerate(s: &Surface, q: DVec2, dir: usize, ratio: f64) -> bool {
    let d = s.derivs(q.x, q.y);
    let (along, across) = if dir == 0 {
        (d.su.length(), d.sv.length())
    } else {
        (d.sv.length(), d.su.length())
    };
    along <= ratio * along.max(across)
}

/// The (u, v) segments of every loop, in its own copy of the domain and the copies one
/// period either side in `dir`.
fn loop_segments_in_copies(works: &[Work], dir: usize, per: f64) -> Vec<(DVec2, DVec2)> {
    let mut out = Vec::new();
    for k in [0.0, per, -per] {
        let mut off = DVec2::ZERO;
        off[dir] = k;
        for c in works.iter().flat_map(|w| &w.coedges) {
            out.extend(c.uv.windows(2).map(|w| (w[0] + off, w[1] + off)));
        }
    }
    out
}

/// Whether the straight (u, v) cut a -> b crosses one of `segments`, or passes through one
/// of their ends (a loop's sample on the cut's line, as an arc's middle sample lies on a cut
/// along the ruling through it).
fn cut_crosses(segments: &[(DVec2, DVec2)], a: DVec2, b: DVec2) -> bool {
    let (lo, hi) = (a.min(b), a.max(b));
    let d = b - a;
    let len2 = d.length_squared().max(1e-300);
    let eps = 1e-9 * len2.sqrt();
    let on_cut = |p: DVec2| {
        let s = (p - a).dot(d) / len2;
        s > 1e-9 && s < 1.0 - 1e-9 && (p - a).perp_dot(d).abs() / len2.sqrt() <= eps
    };
    segments.iter().any(|&(p, q)| {
        p.min(q).cmple(hi).all()
            && p.max(q).cmpge(lo).all()
            && (segments_cross(a, b, p, q) || on_cut(p) || on_cut(q))
    })
}

/// Where a loop made of one closed edge crosses `u` (in `dir`, modulo `per`): its (u, v)
/// there and the curve parameter, found between the samples that bracket it and refined on
/// the surface (an ellipse's u is not linear in its parameter).
fn closed_loop_at(
    surface: &Surface,
    curve: &Curve,
    c: &Coedge,
    u: f64,
    dir: usize,
    per: f64,
) -> Option<(DVec2, f64)> {
    let lo = c.uv.iter().map(|q| q[dir]).fold(f64::INFINITY, f64::min);
    let target = crate::geom::wrap(u, lo, per);
    let k = (0..c.uv.len() - 1).find(|&k| {
        let (a, z) = (c.uv[k][dir] - target, c.uv[k + 1][dir] - target);
        a * z <= 0.0 && a != z
    })?;
    let at = |t: f64| {
        let q = surface.project_boundary(curve.point(t), Some(c.uv[k]));
        let mut q = q;
        q[dir] = unwrap_near(q[dir], target, per);
        q
    };
    // Regula falsi on the bracket.
    let (mut ta, mut tz) = (c.t[k], c.t[k + 1]);
    let (mut fa, mut fz) = (c.uv[k][dir] - target, c.uv[k + 1][dir] - target);
    let mut t = ta;
    for _ in 0..40 {
        t = if fz != fa {
            ta - fa * (tz - ta) / (fz - fa)
        } else {
            ta
        };
        let f = at(t)[dir] - target;
        if f.abs() < 1e-12 * per {
            break;
        }
        if (f < 0.0) == (fa < 0.0) {
            (ta, fa) = (t, f);
        } else {
            (tz, fz) = (t, f);
        }
    }
    Some((at(t), t))
}

impl Builder<'_> {
    /// Asks for a closed edge's vertex to sit where the cut between two winding loops runs
    /// straight along the ruling and crosses nothing (`Seats`): under the other loop's vertex
    /// that gives the shortest such cut, or, when both loops are free closed edges and the
    /// face has holes, in the middle of the widest gap between the holes. Only the STEP
    /// reader's first pass asks (it lists the free edges); nothing is asked when the vertex
    /// is there already.
    fn request_seats(
        &mut self,
        works: &[Work],
        (ia, ib): (usize, usize),
        dir: usize,
        per: f64,
        segments: &[(DVec2, DVec2)],
    ) {
        let free = |w: &Work| -> Option<(EdgeId, u64)> {
            let [c] = w.coedges.as_slice() else {
                return None;
            };
            let CoedgeKind::Edge { edge, .. } = c.kind else {
                return None;
            };
            let e = &self.model.edges[edge.index()];
            let id = e.step_id?;
            let periodic = self.model.curves[e.curve.index()].period().is_some();
            (e.start == e.end && periodic && self.model.seats.free.contains(&id))
                .then_some((edge, id))
        };
        let (fa, fb) = (free(&works[ia]), free(&works[ib]));
        if fa.is_none() && fb.is_none() {
            return;
        }
        let surface = self.surface.clone();
        let on = |w: &Work, edge: EdgeId, u: f64| {
            let curve = self.model.edge_curve(edge);
            closed_loop_at(&surface, curve, &w.coedges[0], u, dir, per)
        };
        // (edge id, the curve parameter its vertex goes to, its (u, v) there).
        let mut moves: Vec<(u64, f64, DVec2)> = Vec::new();
        let vertex_u = |w: &Work| w.coedges[0].uv[0][dir];
        match (fa, fb) {
            (Some((ea, ida)), Some((eb, idb))) if works.len() > 2 => {
                let holes: Vec<Loop> = (0..works.len())
                    .filter(|&k| k != ia && k != ib)
                    .map(|k| Loop {
                        coedges: works[k].coedges.clone(),
                        uv_area: 0.0,
                    })
                    .collect();
                let u = widest_gap(&holes, dir, per);
                if let (Some((qa, ta)), Some((qb, tb))) =
                    (on(&works[ia], ea, u), on(&works[ib], eb, u))
                {
                    moves.push((ida, ta, qa));
                    moves.push((idb, tb, qb));
                    let mut qb = qb;
                    qb[dir] = unwrap_near(qb[dir], qa[dir], per);
                    if cut_crosses(segments, qa, qb) {
                        moves.clear();
                    }
                }
            }
            (_, Some((eb, idb))) | (Some((eb, idb)), None) => {
                // The free loop (B where both are) moves under the vertex of the other that
                // gives the shortest clear cut.
                let (fixed, mover) = if fb.is_some() { (ia, ib) } else { (ib, ia) };
                let mut best: Option<(f64, u64, f64, DVec2)> = None;
                for k in 0..works[fixed].coedges.len() {
                    let qa = works[fixed].coedges[k].uv[0];
                    let Some((mut qb, t)) = on(&works[mover], eb, qa[dir]) else {
                        continue;
                    };
                    qb[dir] = unwrap_near(qb[dir], qa[dir], per);
                    let len = qa.distance(qb);
                    if best.is_none_or(|b| len < b.0) && !cut_crosses(segments, qa, qb) {
                        best = Some((len, idb, t, qb));
                    }
                }
                if let Some((_, id, t, q)) = best {
                    moves.push((id, t, q));
                }
            }
            _ => {}
        }
        for (id, t, q) in moves {
            // Nothing to ask where the vertex is there already.
            let now = works
                .iter()
                .find(|w| free(w).is_some_and(|f| f.1 == id))
                .map(vertex_u);
            let already = now.is_some_and(|u| {
                let d = (u - q[dir]).rem_euclid(per);
                d.min(per - d) < 1e-9 * per
            });
            if !already && t.is_finite() && q.is_finite() {
                self.model.seats.requests.entry(id).or_insert(t);
            }
        }
    }
}

/// Rotates a loop so that it starts at coedge `k`, shifting the coedges that move to the end
/// by the loop's winding so that it stays continuous.
fn rotate(w: &mut Work, k: usize, dir: usize, per: f64) {
    let total = w.coedges.last().unwrap().uv.last().unwrap()[dir] - w.coedges[0].uv[0][dir];
    let by = (total / per).round() * per;
    for c in &mut w.coedges[..k] {
        shift(c, dir, by);
    }
    w.coedges.rotate_left(k);
    w.starts.rotate_left(k);
}

/// The share of a turn past which a cut between vertices is re-seated (`Seats`): cylblock's
/// bore cut of 0.056 turns ran within 0.05 mm of an edge's chords and crossed them.
const SLANTED_CUT: f64 = 0.05;

/// Joins two loops that wind in opposite senses around periodic direction `dir` with a
/// synthetic cut edge between a vertex of each (the pair closest in `dir`).
fn join_two(
    b: &mut Builder,
    works: &mut Vec<Work>,
    ia: usize,
    ib: usize,
    dir: usize,
    per: f64,
) -> Result<(), String> {
    // Closest in `dir`; among pairs equally close (vertices lined up across the face), the
    // shortest cut, so it does not run along an edge of the face that lies on the same line;
    // and never a cut that crosses either loop (the first such pair in that order wins).
    let mut pairs = Vec::new();
    let tie = 1e-9 * per;
    for i in 0..works[ia].coedges.len() {
        for j in 0..works[ib].coedges.len() {
            let (qa, qb) = (works[ia].coedges[i].uv[0], works[ib].coedges[j].uv[0]);
            let d = (unwrap_near(qb[dir], qa[dir], per) - qa[dir]).abs();
            let across = (qb[1 - dir] - qa[1 - dir]).abs();
            pairs.push(((d / tie).round(), across, i, j));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    // Every loop of the face, the holes too (an Inventor bore's hole straddles the line
    // between the two circles' vertices: cylblock_inv2015), each in the copies of the domain
    // beside it: a loop is continuous, not wrapped, so the part of it that the cut passes may
    // lie one period over (an NX tube end whose notch curves dip past the seam from the
    // other side: part281390_nx9).
    let segments = loop_segments_in_copies(works, dir, per);
    let crosses = |i: usize, j: usize| -> bool {
        let qa = works[ia].coedges[i].uv[0];
        let mut qb = works[ib].coedges[j].uv[0];
        qb[dir] = unwrap_near(qb[dir], qa[dir], per);
        cut_crosses(&segments, qa, qb)
    };
    let clear = pairs.iter().copied().find(|p| !crosses(p.2, p.3));
    let (_, _, i, j) = clear.unwrap_or(pairs[0]);
    // A cut that crosses a loop, or winds a good part of a turn on its way (a helix that
    // runs along the other loop and dips across its chords), is worth a second reading.
    let slant = {
        let (qa, qb) = (works[ia].coedges[i].uv[0], works[ib].coedges[j].uv[0]);
        (unwrap_near(qb[dir], qa[dir], per) - qa[dir]).abs()
    };
    if clear.is_none() || slant > SLANTED_CUT * per {
        b.request_seats(works, (ia, ib), dir, per, &segments);
    }
    let (mut wa, mut wb) = if ia < ib {
        let wb = works.remove(ib);
        let wa = works.remove(ia);
        (wa, wb)
    } else {
        let wa = works.remove(ia);
        let wb = works.remove(ib);
        (wa, wb)
    };
    rotate(&mut wa, i, dir, per);
    rotate(&mut wb, j, dir, per);
    // B continues where A ends, in `dir`. When the other direction is periodic too (a torus),
    // B may sit one period above or below A there: the copy that makes the joined loop run
    // the right way round bounds the face.
    let a_start = wa.coedges[0].uv[0];
    let a_end = *wa.coedges.last().unwrap().uv.last().unwrap();
    let other = 1 - dir;
    let b_start0 = wb.coedges[0].uv[0];
    let by = unwrap_near(b_start0[dir], a_end[dir], per) - b_start0[dir];
    for c in &mut wb.coedges {
        shift(c, dir, by);
    }
    let other_shifts: Vec<f64> = match b.surface.periods()[other] {
        Some(p2) => vec![0.0, p2, -p2],
        None => vec![0.0],
    };
    let (va, vb) = (wa.starts[0], wb.starts[0]);
    let mut chosen: Option<Vec<Coedge>> = None;
    for &dv in &other_shifts {
        let mut bb = wb.coedges.clone();
        for c in &mut bb {
            shift(c, other, dv);
        }
        let b_start = bb[0].uv[0];
        let b_end = *bb.last().unwrap().uv.last().unwrap();
        let mut coedges = wa.coedges.clone();
        coedges.push(b.straight_coedge(EdgeId(u32::MAX), true, a_end, b_start));
        coedges.extend(bb);
        coedges.push(b.straight_coedge(EdgeId(u32::MAX), false, a_start, b_end));
        let poly: Vec<DVec2> = coedges
            .iter()
            .flat_map(|c| c.uv[..c.uv.len() - 1].iter().copied())
            .collect();
        if chosen.is_none() || signed_area(&poly) * b.sense > 0.0 {
            let right_way = signed_area(&poly) * b.sense > 0.0;
            chosen = Some(coedges);
            if right_way {
                break;
            }
        }
    }
    let mut coedges = chosen.unwrap();
    // Now make the cut a real edge: from A's end to B's start in this copy of the domain.
    let n = coedges.len();
    let (cut_a, cut_b) = (
        coedges[wa.coedges.len()].uv[0],
        *coedges[wa.coedges.len()].uv.last().unwrap(),
    );
    let cut = b.add_uv_edge(cut_a, cut_b, va, vb);
    for k in [wa.coedges.len(), n - 1] {
        if let CoedgeKind::Edge { forward, .. } = coedges[k].kind {
            coedges[k].kind = CoedgeKind::Edge { edge: cut, forward };
        }
    }
    let mut starts = wa.starts;
    starts.push(va);
    starts.extend(wb.starts);
    starts.push(vb);
    works.push(Work {
        coedges,
        starts,
        pole: None,
    });
    Ok(())
}

/// Closes a loop that winds once around `dir` by the boundary of the domain it encloses in the
/// other direction: a pole (given as a vertex loop, or found at the natural range's end) or a
/// natural boundary curve.
fn close_to_boundary(
    b: &mut Builder,
    works: &mut [Work],
    ia: usize,
    dir: usize,
    pole: Option<(VertexId, f64)>,
) -> Result<(), String> {
    let other = 1 - dir;
    let w = &mut works[ia];
    let a_start = w.coedges[0].uv[0];
    let a_end = *w.coedges.last().unwrap().uv.last().unwrap();
    let travel = a_end[dir] - a_start[dir];
    // Interior lies left of travel (right when the face is reversed).
    let toward_high = if dir == 0 {
        b.sense * travel > 0.0
    } else {
        b.sense * travel < 0.0
    };
    let [ru, rv] = b.surface.natural_range();
    let range = if other == 0 { ru } else { rv };
    let bound = match pole {
        Some((_, x)) => x,
        None if toward_high => range.1,
        None => range.0,
    };
    if !bound.is_finite() {
        return Err(format!(
            "one loop winds around the {} direction of an unbounded surface: the face is not closed",
            ["u", "v"][dir]
        ));
    }
    let mut up_end = a_end;
    up_end[other] = bound;
    let mut back_end = a_start;
    back_end[other] = bound;
    let va = w.starts[0];
    let p_bound = b.surface.point(up_end.x, up_end.y);
    let is_pole = b.is_pole(up_end.lerp(back_end, 0.37)).is_some();
    let vb = match pole {
        Some((v, _)) => v,
        None => b.model.add_vertex(p_bound, None),
    };
    let cut = b.add_uv_edge(a_start, back_end, va, vb);
    let up = {
        let mut c = b.straight_coedge(cut, true, a_start, back_end);
        shift(&mut c, dir, a_end[dir] - a_start[dir]);
        c
    };
    let across = if is_pole {
        b.pole_coedge(vb, up_end, back_end)
    } else {
        let e = b.add_uv_edge(up_end, back_end, vb, vb);
        b.straight_coedge(e, true, up_end, back_end)
    };
    let down = b.straight_coedge(cut, false, a_start, back_end);
    let w = &mut works[ia];
    w.coedges.push(up);
    w.starts.push(va);
    w.coedges.push(across);
    w.starts.push(vb);
    w.coedges.push(down);
    w.starts.push(vb);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Frame;
    use crate::model::Edge;

    /// A comb (non-convex, with horizontal edges and vertices at the rows asked) answers the
    /// same by its row crossings as by the walk over its edges, at every point of a grid that
    /// passes through its vertices' heights and x positions.
    #[test]
    fn row_crossings_answer_as_point_in_polygon() {
        let comb: Vec<DVec2> = [
            (0.0, 0.0),
            (5.0, 0.0),
            (5.0, 3.0),
            (4.0, 3.0),
            (4.0, 1.0),
            (3.0, 1.0),
            (3.0, 3.0),
            (2.0, 3.0),
            (1.5, 1.0),
            (1.0, 3.0),
            (0.0, 3.0),
        ]
        .map(DVec2::from)
        .to_vec();
        let mut inside = 0;
        for j in 0..=12 {
            let y = -0.5 + 0.333 * j as f64;
            let ys = [y, 1.0, 3.0, 0.0];
            for y in ys {
                let crossings = row_crossings(&comb, y);
                for i in 0..=40 {
                    let x = -0.5 + 0.15 * i as f64;
                    let walked = point_in_polygon(DVec2::new(x, y), &comb);
                    assert_eq!(inside_by_crossings(&crossings, x), walked, "({x}, {y})");
                    inside += walked as usize;
                }
            }
        }
        assert!(
            inside > 100,
            "the grid must reach inside the comb to test anything"
        );
    }

    /// A cone's face from its base circle (radius 10 at z = 0) to its apex (z = -10), whose
    /// seam is two different line edges, up to the apex and back down: the two sides of one
    /// seam, whichever way the loop starts and whether the cone is analytic or a B-spline
    /// (whose seam's copy a projection picks at random), bound the whole face (2 pi x 10 in
    /// (u, v) on the first, 4 x 1 on the second), never a run up and down one side. (The case
    /// that needed the iso-line test, a seam split at a pole with a piece of no length there,
    /// is spaceship_alias's face #52: tests/degenerate.rs.)
    #[test]
    fn a_seam_of_two_edges_through_a_pole_bounds_the_whole_face() {
        // The same cone as a rational B-spline: u from 0 to 4 round the axis (a quarter
        // circle per span), v from the apex (0) to the base (1).
        let spline_cone = || {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            let ring = [
                (1.0, 0.0, 1.0),
                (1.0, 1.0, h),
                (0.0, 1.0, 1.0),
                (-1.0, 1.0, h),
                (-1.0, 0.0, 1.0),
                (-1.0, -1.0, h),
                (0.0, -1.0, 1.0),
                (1.0, -1.0, h),
                (1.0, 0.0, 1.0),
            ];
            let points: Vec<Vec<DVec3>> = ring
                .iter()
                .map(|&(x, y, _)| {
                    vec![
                        DVec3::new(0.0, 0.0, -10.0),
                        DVec3::new(10.0 * x, 10.0 * y, 0.0),
                    ]
                })
                .collect();
            let weights: Vec<Vec<f64>> = ring.iter().map(|&(_, _, w)| vec![w, w]).collect();
            let knots_u = vec![0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 4.0];
            let nurbs = crate::geom::nurbs::NurbsSurface::new(
                2,
                1,
                knots_u,
                vec![0.0, 0.0, 1.0, 1.0],
                &points,
                &weights,
            )
            .expect("a valid cone");
            Surface::Nurbs(crate::geom::surface::BSplineFace::new(nurbs))
        };
        let cone = |spline: bool| {
            if spline {
                spline_cone()
            } else {
                Surface::Cone {
                    frame: Frame::WORLD,
                    radius: 10.0,
                    semi_angle: std::f64::consts::FRAC_PI_4,
                }
            }
        };
        for (spline, second_first) in [(false, false), (false, true), (true, false), (true, true)] {
            let mut m = Model {
                tolerance: 1e-6,
                ..Model::default()
            };
            let whole = if spline {
                4.0
            } else {
                std::f64::consts::TAU * 10.0
            };
            let s = m.add_surface(cone(spline));
            let base = m.add_vertex(DVec3::new(10.0, 0.0, 0.0), None);
            let apex = m.add_vertex(DVec3::new(0.0, 0.0, -10.0), None);
            let circle = m.add_curve(Curve::Circle {
                frame: Frame::WORLD,
                radius: 10.0,
            });
            let edge = |m: &mut Model, curve, t_end: f64, start, end| {
                m.add_edge(Edge {
                    curve,
                    t_start: 0.0,
                    t_end,
                    start,
                    end,
                    step_id: None,
                    pcurves: vec![],
                })
            };
            let rim = edge(&mut m, circle, std::f64::consts::TAU, base, base);
            let len = 200f64.sqrt();
            let down = m.add_curve(Curve::Line {
                origin: DVec3::new(10.0, 0.0, 0.0),
                dir: DVec3::new(-10.0, 0.0, -10.0) / len,
            });
            let up = m.add_curve(Curve::Line {
                origin: DVec3::new(0.0, 0.0, -10.0),
                dir: DVec3::new(10.0, 0.0, 10.0) / len,
            });
            let to_apex = edge(&mut m, down, len, base, apex);
            let from_apex = edge(&mut m, up, len, apex, base);
            // The face lies left of the rim run clockwise seen from +z (outward normal).
            let mut uses = vec![(rim, false), (to_apex, true), (from_apex, true)];
            if second_first {
                uses.rotate_left(2);
            }
            let fl = build_face_loops(&mut m, s, true, &[RawLoop::Edges(uses)])
                .expect("the face's loop builds");
            assert_eq!(fl.loops.len(), 1);
            let area = fl.loops[0].uv_area.abs();
            assert!(
                (area - whole).abs() < 1e-6 * whole,
                "uv area {area}, the whole face is {whole} (B-spline: {spline}, second edge first: \
                 {second_first})"
            );
        }
    }

    /// Edges whose curves are curves on the face's own surface (IGES 142s) take their
    /// samples' (u, v) from those curves exactly, with no projection (the projections were a
    /// third of reading part131_ansa9): a rectangle in the (u, v) of a curved bicubic patch
    /// comes back as its own sides, its corners shared by the sides that meet there.
    #[test]
    fn curves_on_the_faces_own_surface_give_their_uv_exactly() {
        let points: Vec<Vec<DVec3>> = (0..4)
            .map(|i| {
                (0..4)
                    .map(|j| {
                        let (x, y) = (i as f64, j as f64);
                        DVec3::new(x, y, 0.3 * (x - 1.5) * (y - 1.5) + 0.1 * x * x)
                    })
                    .collect()
            })
            .collect();
        let knots = vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
        let nurbs = crate::geom::nurbs::NurbsSurface::new(3, 3, knots.clone(), knots, &points, &[])
            .expect("a valid patch");
        let mut m = Model {
            tolerance: 1e-6,
            ..Model::default()
        };
        let s = m.add_surface(Surface::Nurbs(crate::geom::surface::BSplineFace::new(
            nurbs,
        )));
        let surface = m.surfaces[s.index()].clone();
        let corners = [
            DVec2::new(0.1, 0.2),
            DVec2::new(0.9, 0.2),
            DVec2::new(0.9, 0.7),
            DVec2::new(0.1, 0.7),
        ];
        let vertices: Vec<VertexId> = corners
            .iter()
            .map(|q| m.add_vertex(surface.point(q.x, q.y), None))
            .collect();
        let mut uses = Vec::new();
        let mut lines = Vec::new();
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let line = Curve::Line {
                origin: a.extend(0.0),
                dir: (b - a).extend(0.0),
            };
            lines.push(line.clone());
            let curve = m.add_curve(Curve::OnSurface {
                surface: surface.clone(),
                pcurve: Box::new(line),
            });
            uses.push((
                m.add_edge(Edge {
                    curve,
                    t_start: 0.0,
                    t_end: 1.0,
                    start: vertices[k],
                    end: vertices[(k + 1) % 4],
                    step_id: None,
                    pcurves: vec![],
                }),
                true,
            ));
        }
        let fl = build_face_loops(&mut m, s, true, &[RawLoop::Edges(uses)])
            .expect("the face's loop builds");
        let coedges = &fl.loops[0].coedges;
        assert_eq!(coedges.len(), 4);
        for (c, line) in coedges.iter().zip(&lines) {
            assert!(c.uv.len() >= 2);
            let n = c.uv.len();
            for (k, (q, t)) in c.uv.iter().zip(&c.t).enumerate() {
                // The ends are the loop's joints, shared with the neighbours' ends.
                if k == 0 || k == n - 1 {
                    assert!(q.distance(line.point2(*t)) < 1e-15, "end at t = {t}: {q}");
                } else {
                    assert_eq!(*q, line.point2(*t), "at t = {t}");
                }
            }
        }
        let area = fl.loops[0].uv_area;
        assert!((area - 0.8 * 0.5).abs() < 1e-12, "{area}");
    }

    /// Out and back along a line encloses nothing; a 20 x 0.01 sliver encloses something.
    #[test]
    fn zero_area_is_told_from_a_sliver() {
        let d = |x: f64, y: f64| DVec2::new(x, y);
        let check = |p: &[DVec2]| encloses_nothing(signed_area(p), p);
        assert!(check(&[d(0.0, 0.0), d(10.0, 0.0), d(20.0, 0.0)]));
        assert!(check(&[]));
        assert!(!check(&[
            d(0.0, 0.0),
            d(20.0, 0.0),
            d(20.0, 0.01),
            d(0.0, 0.01)
        ]));
    }
}
