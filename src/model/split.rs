//! Splitting a face on a periodic surface at iso-lines into pieces whose loops are
//! consistent: OpenCASCADE's ShapeUpgrade_ShapeDivideClosed, as bubblemesh's fallback for a
//! face whose (u, v) loops cannot be used as they are (issue 33, "no hole by construction")
//! and as the `--split-closed` option.
//!
//! Contract: [`split_face`] cuts face `f`, on a surface closed in one direction, along
//! [`CUTS`] iso-lines of that direction, evenly spaced and placed away from its vertices, into
//! pieces half a period wide. Every boundary edge that crosses a cut is split there (in every
//! face that uses it, so the neighbours share the new vertex); the parts of each cut inside
//! the face become new edges (iso-curves of the surface, with their exact pcurve), each used
//! once each way by the two pieces beside it, and where the face holds a pole (a sphere's, a
//! cone's apex) the cuts run to a vertex there. Each piece's loops are built by the ordinary
//! loop builder, and the pieces replace the face in its shells (the first keeps its id, the
//! others say whose `piece_of` they are). Which parts of a cut lie inside follows from the
//! topology: below the face's lowest crossing a cut is outside, and from there the
//! crossings must alternate, entering and leaving, as the loops' sense says (the face lies
//! left of their travel, right for a reversed face); where they do not, or a piece's loops
//! come out with a pole the cuts did not make or open in (u, v), the split is refused.
//! Nothing is changed when it returns an error. Faces on surfaces closed both ways (tori) are not split.

use super::loops::{RawLoop, build_face_loops};
use super::{Coedge, CoedgeKind, Edge, EdgeId, Face, FaceId, Loop, Model, SurfaceId, VertexId};
use crate::geom::{Curve, Surface, unwrap_near, wrap};
use glam::{DVec2, DVec3};
use std::sync::Arc;

/// Cuts per period: pieces half a period wide never wind around.
pub const CUTS: usize = 2;

/// What a split did, for the report.
#[derive(Debug, Clone)]
pub struct Split {
    /// The pieces, the original face's id first.
    pub pieces: Vec<FaceId>,
    /// The direction cut across (0: u, 1: v) and the cuts' parameters.
    pub dir: usize,
    /// Where the cuts lie in that direction.
    pub cuts: Vec<f64>,
}

/// One use of an edge in the face being split.
type Use = (EdgeId, bool);

/// What was changed, to be undone if a piece fails.
struct Journal {
    lens: [usize; 4],
    edges: Vec<(EdgeId, Edge)>,
    faces: Vec<(FaceId, Vec<Loop>, Vec<Coedge>)>,
}

impl Journal {
    fn of(m: &Model) -> Journal {
        Journal {
            lens: [
                m.vertices.len(),
                m.curves.len(),
                m.edges.len(),
                m.faces.len(),
            ],
            edges: Vec::new(),
            faces: Vec::new(),
        }
    }

    fn edge(&mut self, m: &Model, e: EdgeId) {
        if e.index() < self.lens[2] && self.edges.iter().all(|x| x.0 != e) {
            self.edges.push((e, m.edges[e.index()].clone()));
        }
    }

    fn face(&mut self, m: &Model, f: FaceId) {
        if self.faces.iter().all(|x| x.0 != f) {
            let face = &m.faces[f.index()];
            self.faces
                .push((f, face.loops.clone(), face.inside_curves.clone()));
        }
    }

    fn undo(self, m: &mut Model) {
        for (e, old) in self.edges {
            m.edges[e.index()] = old;
        }
        for (f, loops, inside) in self.faces {
            m.faces[f.index()].loops = loops;
            m.faces[f.index()].inside_curves = inside;
        }
        m.vertices.truncate(self.lens[0]);
        m.curves.truncate(self.lens[1]);
        m.edges.truncate(self.lens[2]);
        m.faces.truncate(self.lens[3]);
    }
}

/// Splits face `face` (module contract); `raw` are its loops as edge uses (the file's, or its
/// built loops' edges) and `same_sense` its sense.
pub fn split_face(
    model: &mut Model,
    face: FaceId,
    same_sense: bool,
    raw: &[RawLoop],
) -> Result<Split, String> {
    let mut journal = Journal::of(model);
    let result = split_journalled(model, &mut journal, face, same_sense, raw);
    if result.is_err() {
        journal.undo(model);
    }
    result
}

fn split_journalled(
    model: &mut Model,
    journal: &mut Journal,
    face: FaceId,
    same_sense: bool,
    raw: &[RawLoop],
) -> Result<Split, String> {
    let (cutting, uses, mut boundary) = prepare(model, face, same_sense, raw)?;
    let stations = split_at_crossings(model, journal, &cutting, &mut boundary)?;
    // The window each boundary use lies in, by its middle.
    let use_window: Vec<usize> = boundary
        .iter()
        .map(|&(e, _)| {
            let edge = &model.edges[e.index()];
            let c = &model.curves[edge.curve.index()];
            let p = c.point(0.5 * (edge.t_start + edge.t_end));
            cutting.window(cutting.surface.project(p, None)[cutting.dir])
        })
        .collect();
    let mut piece_uses: Vec<Vec<Use>> = vec![Vec::new(); CUTS];
    for (u, &w) in boundary.iter().zip(&use_window) {
        piece_uses[w].push(*u);
    }
    // The vertex at each end's pole, once found or made: (other coordinate, vertex).
    let mut poles: Vec<(f64, VertexId)> = Vec::new();
    for cut in 0..CUTS {
        let along: Vec<(f64, VertexId)> = stations
            .iter()
            .filter(|s| s.0 == cut)
            .map(|s| (s.1, s.2))
            .collect();
        let sides = (&boundary[..], &use_window[..]);
        for e in cut_edges(model, &cutting, cut, along, sides, &uses, &mut poles)? {
            // Run toward +other, the cut has on its left the window below it in dir for u
            // cuts and the one above it for v cuts; a reversed face has them swapped.
            let (right, left) = (cut, (cut + CUTS - 1) % CUTS);
            let (forward, backward) = if cutting.sense * cutting.hand() > 0.0 {
                (left, right)
            } else {
                (right, left)
            };
            piece_uses[forward].push((e, true));
            piece_uses[backward].push((e, false));
        }
    }
    let pieces = build_pieces(model, face, &cutting, same_sense, &piece_uses, &poles)?;
    Ok(Split {
        pieces: commit_pieces(model, face, pieces),
        dir: cutting.dir,
        cuts: cutting.cuts,
    })
}

/// The direction a split cuts across and where.
struct Cutting {
    surface: Arc<Surface>,
    sid: SurfaceId,
    /// 0: the cuts are lines u = c; 1: v = c.
    dir: usize,
    /// The period of that direction.
    per: f64,
    /// The cuts, `CUTS` of them, half a period apart.
    cuts: Vec<f64>,
    /// +1 where the face lies left of its loops' travel, -1 where it lies right.
    sense: f64,
}

impl Cutting {
    /// The window (between cut k and cut k + 1) coordinate `x` lies in.
    fn window(&self, x: f64) -> usize {
        let width = self.per / CUTS as f64;
        (((wrap(x, self.cuts[0], self.per) - self.cuts[0]) / width).floor() as usize).min(CUTS - 1)
    }

    /// The cut nearest coordinate `x`, modulo the period.
    fn nearest_cut(&self, x: f64) -> usize {
        let off = |k: usize| circular(x - self.cuts[k], self.per);
        (0..CUTS)
            .min_by(|&a, &b| off(a).total_cmp(&off(b)))
            .unwrap()
    }

    /// Left of travel along +dir lies +other for u cuts (+1), -other for v cuts (-1).
    fn hand(&self) -> f64 {
        if self.dir == 0 { 1.0 } else { -1.0 }
    }

    /// Cut `c` as a line in (u, v), its parameter the other coordinate.
    fn iso_line(&self, c: f64) -> Curve {
        if self.dir == 0 {
            Curve::Line {
                origin: DVec3::new(c, 0.0, 0.0),
                dir: DVec3::Y,
            }
        } else {
            Curve::Line {
                origin: DVec3::new(0.0, c, 0.0),
                dir: DVec3::X,
            }
        }
    }
}

/// The cuts for face `face`, its edge uses and those that bound its region (seams and edges
/// of no length left out), or why it is not split.
fn prepare(
    model: &Model,
    face: FaceId,
    same_sense: bool,
    raw: &[RawLoop],
) -> Result<(Cutting, Vec<Use>, Vec<Use>), String> {
    let sid = model.faces[face.index()].surface;
    let surface = model.surfaces[sid.index()].clone();
    let periods = surface.periods();
    let dir = (0..2)
        .find(|&d| periods[d].is_some())
        .ok_or("the surface is not periodic")?;
    let per = periods[dir].unwrap();
    // Closed both ways (a torus), which arc of each cut lies inside would rest on the loops'
    // sense alone, and a file whose sense is off (stress 20261224:441, a fillet's torus band)
    // would get the other three quarters of the tube, `ok` and wrong. Closed one way, the
    // part of a cut below the face's lowest crossing is outside: the sense is checked, not
    // trusted.
    if periods[1 - dir].is_some() {
        return Err("the surface is closed in both directions".into());
    }
    let mut uses: Vec<Use> = Vec::new();
    for l in raw {
        match l {
            RawLoop::Edges(list) => uses.extend(list.iter().copied()),
            // A pole the face holds: the cuts run to it (`pole_vertex`).
            RawLoop::Vertex(v) => {
                let q = surface.project(model.vertices[v.index()].point, None);
                if surface.degenerate_direction(q.x, q.y).is_none() {
                    return Err("a vertex loop off any pole".into());
                }
            }
        }
    }
    // A seam (an edge the face uses both ways) is no boundary of the region, and an edge of
    // no length (collapsed at a pole) bounds nothing either: the loop builder puts poles back.
    let seam = |e: EdgeId| uses.iter().filter(|u| u.0 == e).count() >= 2;
    if uses
        .iter()
        .any(|&(e, _)| seam(e) && !along_iso_line(model, &surface, e, dir, per))
    {
        return Err("it has a seam in its other direction".into());
    }
    let size = model.size().max(1e-9);
    let boundary: Vec<Use> = uses
        .iter()
        .copied()
        .filter(|u| !seam(u.0) && edge_length(model, u.0) > 1e-9 * size)
        .collect();
    if boundary.is_empty() {
        return Err("no boundary edge to cut".into());
    }
    let vertex_coords: Vec<f64> = boundary
        .iter()
        .map(|&(e, _)| {
            let p = model.vertices[model.edges[e.index()].start.index()].point;
            surface.project(p, None)[dir]
        })
        .collect();
    let width = per / CUTS as f64;
    let c0 = widest_gap_middle(&vertex_coords, width);
    let cutting = Cutting {
        surface,
        sid,
        dir,
        per,
        cuts: (0..CUTS).map(|k| c0 + k as f64 * width).collect(),
        sense: if same_sense { 1.0 } else { -1.0 },
    };
    Ok((cutting, uses, boundary))
}

/// Splits the boundary edges where they cross a cut (`boundary` follows); returns each
/// crossing's vertex with the cut it lies on and its other coordinate.
fn split_at_crossings(
    model: &mut Model,
    journal: &mut Journal,
    cutting: &Cutting,
    boundary: &mut Vec<Use>,
) -> Result<Vec<(usize, f64, VertexId)>, String> {
    let (surface, dir) = (&cutting.surface, cutting.dir);
    let mut edges: Vec<EdgeId> = boundary.iter().map(|u| u.0).collect();
    edges.sort();
    edges.dedup();
    let crossings: Vec<(EdgeId, Vec<f64>)> = edges
        .iter()
        .map(|&e| {
            (
                e,
                cut_crossings(model, surface, e, dir, cutting.per, &cutting.cuts),
            )
        })
        .filter(|(_, ts)| !ts.is_empty())
        .collect();
    if crossings.is_empty() {
        return Err("no cut crosses the face's boundary".into());
    }
    let mut stations = Vec::new();
    for (e, mut ts) in crossings {
        let users = faces_using(model, e);
        let edge = &model.edges[e.index()];
        // Split from the edge's end backwards, so that `e` keeps the crossings still to split.
        if edge.t_end < edge.t_start {
            ts.sort_by(|a, b| a.total_cmp(b));
        } else {
            ts.sort_by(|a, b| b.total_cmp(a));
        }
        for t in ts {
            let (v, second) = split_edge(model, journal, &users, e, t);
            replace_use(boundary, e, second);
            let q = surface.project(model.vertices[v.index()].point, None);
            stations.push((cutting.nearest_cut(q[dir]), q[1 - dir], v));
        }
    }
    Ok(stations)
}

/// The new edges along cut `cut` inside the face, between its crossings `along` (other
/// coordinate, vertex), and on to a pole the face holds; `sides` are the boundary uses with
/// their windows, whose directions say which way each crossing goes.
fn cut_edges(
    model: &mut Model,
    cutting: &Cutting,
    cut: usize,
    mut along: Vec<(f64, VertexId)>,
    (boundary, use_window): (&[Use], &[usize]),
    uses: &[Use],
    poles: &mut Vec<(f64, VertexId)>,
) -> Result<Vec<EdgeId>, String> {
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    if along.is_empty() {
        return Ok(Vec::new());
    }
    let (surface, dir, c) = (&cutting.surface, cutting.dir, cutting.cuts[cut]);
    // Above each crossing is inside when the boundary leaving it heads into the window on
    // the side the face lies.
    let mut above: Vec<bool> = along
        .iter()
        .map(|&(_, v)| {
            let out = boundary
                .iter()
                .zip(use_window)
                .find(|(u, _)| start_of(model, u) == v)
                .map(|(_, &w)| w);
            let travel = if out == Some(cut) { 1.0 } else { -1.0 };
            cutting.sense * cutting.hand() * travel > 0.0
        })
        .collect();
    // Where the other direction ends at a pole (a sphere, a cone's apex) the cut runs on to
    // it when the face holds it: a crossing that leaves below it, or enters above it.
    let (lo, hi) = surface.natural_range()[1 - dir];
    if !above[0]
        && let Some(v) = pole_vertex(model, surface, uses, poles, dir, c, lo)
    {
        along.insert(0, (lo, v));
        above.insert(0, true);
    }
    if above[above.len() - 1]
        && let Some(v) = pole_vertex(model, surface, uses, poles, dir, c, hi)
    {
        along.push((hi, v));
        above.push(false);
    }
    // Below the lowest crossing the cut is outside: from there they enter and leave in turn.
    if !along.len().is_multiple_of(2) {
        return Err(format!(
            "an odd number of crossings ({}) on a cut",
            along.len()
        ));
    }
    let mut out = Vec::new();
    for pair in along.chunks(2).zip(above.chunks(2)) {
        let ([(wa, va), (wb, vb)], [true, false]) = pair else {
            return Err("the crossings along a cut do not alternate".into());
        };
        let line = cutting.iso_line(c);
        let curve = model.add_curve(Curve::OnSurface {
            surface: surface.clone(),
            pcurve: Box::new(line.clone()),
        });
        out.push(model.add_edge(Edge {
            curve,
            t_start: *wa,
            t_end: *wb,
            start: *va,
            end: *vb,
            step_id: None,
            pcurves: vec![(cutting.sid, Arc::new(line))],
        }));
    }
    Ok(out)
}

/// Each piece's uses chained into loops and built, as faces like `face`.
fn build_pieces(
    model: &mut Model,
    face: FaceId,
    cutting: &Cutting,
    same_sense: bool,
    piece_uses: &[Vec<Use>],
    poles: &[(f64, VertexId)],
) -> Result<Vec<Face>, String> {
    let template = model.faces[face.index()].clone();
    let mut pieces: Vec<Face> = Vec::new();
    for list in piece_uses.iter().filter(|l| !l.is_empty()) {
        let raw: Vec<RawLoop> = chain(model, list)?
            .into_iter()
            .map(RawLoop::Edges)
            .collect();
        let built = build_face_loops(model, cutting.sid, same_sense, &raw)
            .map_err(|e| format!("a piece: {e}"))?;
        // A pole the builder puts anywhere but where a cut ends at one (a spindle torus
        // whose tube crosses the axis) means the piece's region is not the one the cuts
        // made: no split rather than a wrong face.
        let stray_pole = built.loops.iter().flat_map(|l| &l.coedges).any(|c| {
            matches!(c.kind, CoedgeKind::Pole { vertex } if poles.iter().all(|p| p.1 != vertex))
        });
        if stray_pole || !built.inside_curves.is_empty() {
            return Err("a piece's loops pass a pole the cuts did not end at".into());
        }
        if built.loops.iter().any(|l| !l.closed_in_uv()) {
            return Err("a piece's loops do not close in (u, v)".into());
        }
        pieces.push(Face {
            same_sense: built.same_sense,
            loops: built.loops,
            inside_curves: built.inside_curves,
            inside_vertices: vec![],
            error: None,
            ..template.clone()
        });
    }
    if pieces.len() < 2 {
        return Err("the cuts leave the face in one piece".into());
    }
    Ok(pieces)
}

/// The pieces in place of `face`: the first in its slot, the others appended (their
/// `piece_of` says whose), each after it in its shells. Returns their ids.
fn commit_pieces(model: &mut Model, face: FaceId, pieces: Vec<Face>) -> Vec<FaceId> {
    let mut ids = vec![face];
    let mut pieces = pieces.into_iter();
    model.faces[face.index()] = pieces.next().unwrap();
    for p in pieces {
        model.faces.push(Face {
            piece_of: Some(face),
            ..p
        });
        ids.push(FaceId(model.faces.len() as u32 - 1));
    }
    for s in &mut model.shells {
        if let Some(at) = s.faces.iter().position(|&f| f == face) {
            for (k, &id) in ids.iter().enumerate().skip(1) {
                s.faces.insert(at + k, id);
            }
        }
    }
    ids
}

/// Splits every face on a surface closed one way (`--split-closed`): what OpenCASCADE's
/// ShapeUpgrade_ShapeDivideClosed does, for a user who wants faces without seams, and the
/// test of [`split_face`] on every such face of real files. A face that cannot be split
/// (on a torus, with inside curves, loops the cuts leave in one piece) stays as it is; the
/// reasons are returned per face.
pub fn split_closed_faces(model: &mut Model) -> Vec<(FaceId, Result<Split, String>)> {
    let periodic: Vec<FaceId> = (0..model.faces.len() as u32)
        .map(FaceId)
        .filter(|&f| on_periodic_surface(model, f) && model.faces[f.index()].error.is_none())
        .collect();
    split_faces(model, &periodic)
}

/// Whether a face's surface is periodic in u or v.
pub fn on_periodic_surface(model: &Model, face: FaceId) -> bool {
    let f = &model.faces[face.index()];
    model.surfaces[f.surface.index()]
        .periods()
        .iter()
        .any(|p| p.is_some())
}

/// Splits each of `faces` (built faces: their loops' edges are the uses) by [`split_face`].
pub fn split_faces(model: &mut Model, faces: &[FaceId]) -> Vec<(FaceId, Result<Split, String>)> {
    let mut out = Vec::new();
    for &id in faces {
        let face = &model.faces[id.index()];
        if !face.inside_curves.is_empty() || !face.inside_vertices.is_empty() {
            out.push((id, Err("it has inside curves or vertices".into())));
            continue;
        }
        let raw: Vec<RawLoop> = face
            .loops
            .iter()
            .map(|l| {
                RawLoop::Edges(
                    l.coedges
                        .iter()
                        .filter_map(|c| match c.kind {
                            CoedgeKind::Edge { edge, forward } => Some((edge, forward)),
                            CoedgeKind::Pole { .. } => None,
                        })
                        .collect(),
                )
            })
            .collect();
        let same_sense = face.same_sense;
        out.push((id, split_face(model, id, same_sense, &raw)));
    }
    out
}

impl Split {
    /// Where the cuts lie, for messages: "u = 0.785398, 3.926991 into 2 pieces".
    pub fn describe(&self) -> String {
        format!(
            "{} = {} into {} pieces",
            ["u", "v"][self.dir],
            self.cuts
                .iter()
                .map(|c| format!("{c:.6}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.pieces.len()
        )
    }
}

/// The vertex at the pole where the cut x_dir = `c` meets the end `w` of the other
/// direction, if the surface collapses there: a vertex of the face's edges at that point
/// (a cone's apex, where its seam starts), else one made for it, shared by every cut.
fn pole_vertex(
    model: &mut Model,
    surface: &Surface,
    uses: &[Use],
    poles: &mut Vec<(f64, VertexId)>,
    dir: usize,
    c: f64,
    w: f64,
) -> Option<VertexId> {
    if !w.is_finite() {
        return None;
    }
    let q = if dir == 0 {
        DVec2::new(c, w)
    } else {
        DVec2::new(w, c)
    };
    if surface.degenerate_direction(q.x, q.y) != Some(dir) {
        return None;
    }
    if let Some(&(_, v)) = poles.iter().find(|p| p.0 == w) {
        return Some(v);
    }
    let p = surface.point(q.x, q.y);
    let near = 1e-6 * model.size().max(1.0) + 10.0 * model.tolerance;
    let found = uses
        .iter()
        .flat_map(|&(e, _)| [model.edges[e.index()].start, model.edges[e.index()].end])
        .find(|v| model.vertices[v.index()].point.distance(p) <= near);
    let v = found.unwrap_or_else(|| model.add_vertex(p, None));
    poles.push((w, v));
    Some(v)
}

/// Where a use starts and ends.
fn start_of(m: &Model, &(e, fwd): &Use) -> VertexId {
    let edge = &m.edges[e.index()];
    if fwd { edge.start } else { edge.end }
}

fn end_of(m: &Model, &(e, fwd): &Use) -> VertexId {
    let edge = &m.edges[e.index()];
    if fwd { edge.end } else { edge.start }
}

/// The faces whose loops or inside curves use edge `e`.
fn faces_using(m: &Model, e: EdgeId) -> Vec<FaceId> {
    (0..m.faces.len())
        .filter(|&f| {
            let face = &m.faces[f];
            face.loops
                .iter()
                .flat_map(|l| &l.coedges)
                .chain(&face.inside_curves)
                .any(|c| matches!(c.kind, CoedgeKind::Edge { edge, .. } if edge == e))
        })
        .map(|f| FaceId(f as u32))
        .collect()
}

/// Whether edge `e` runs along an iso-line x_dir = const of the surface (a seam of that
/// direction): its samples' coordinate varies by under 1e-6 of the period.
fn along_iso_line(model: &Model, surface: &Surface, e: EdgeId, dir: usize, per: f64) -> bool {
    let edge = &model.edges[e.index()];
    let c = &model.curves[edge.curve.index()];
    let mut hint = None;
    // Where the surface collapses (a cone's apex, where its seam starts) x_dir is anything.
    let xs: Vec<f64> = (0..=8)
        .filter_map(|k| {
            let t = edge.t_start + (edge.t_end - edge.t_start) * k as f64 / 8.0;
            let q = surface.project(c.point(t), hint);
            hint = Some(q);
            (surface.degenerate_direction(q.x, q.y) != Some(dir)).then_some(q[dir])
        })
        .collect();
    xs.iter().all(|&x| circular(x - xs[0], per) < 1e-6 * per)
}

/// Length of an edge, roughly (its chord polygon at a few samples).
fn edge_length(model: &Model, e: EdgeId) -> f64 {
    let edge = &model.edges[e.index()];
    let c = &model.curves[edge.curve.index()];
    let n = 16;
    (0..n)
        .map(|k| {
            let t = |k: usize| edge.t_start + (edge.t_end - edge.t_start) * k as f64 / n as f64;
            c.point(t(k)).distance(c.point(t(k + 1)))
        })
        .sum()
}

/// |x| modulo `period`: the distance from 0 the short way round.
fn circular(x: f64, period: f64) -> f64 {
    unwrap_near(x, 0.0, period).abs()
}

/// The offset in `[0, width)` farthest (modulo `width`) from every value of `xs`: where the
/// cuts stay clear of the face's vertices.
fn widest_gap_middle(xs: &[f64], width: f64) -> f64 {
    let mut r: Vec<f64> = xs
        .iter()
        .filter(|x| x.is_finite())
        .map(|&x| x.rem_euclid(width))
        .collect();
    if r.is_empty() {
        return 0.5 * width;
    }
    r.sort_by(|a, b| a.total_cmp(b));
    let mut best = (
        r[0] + width - r[r.len() - 1],
        0.5 * (r[r.len() - 1] + r[0] + width),
    );
    for w in r.windows(2) {
        if w[1] - w[0] > best.0 {
            best = (w[1] - w[0], 0.5 * (w[0] + w[1]));
        }
    }
    best.1.rem_euclid(width)
}

/// Parameters where edge `e` crosses one of `cuts` (lines x_dir = c, modulo `per`): sign
/// changes of the wrapped offset between dense samples, refined by bisection.
fn cut_crossings(
    model: &Model,
    surface: &Surface,
    e: EdgeId,
    dir: usize,
    per: f64,
    cuts: &[f64],
) -> Vec<f64> {
    let edge = &model.edges[e.index()];
    let curve = &model.curves[edge.curve.index()];
    let (t0, t1) = (edge.t_start, edge.t_end);
    let n = (4 * curve.sample_count(t0, t1)).clamp(32, 2000);
    let ts: Vec<f64> = (0..=n)
        .map(|k| t0 + (t1 - t0) * k as f64 / n as f64)
        .collect();
    let mut hint = None;
    let xs: Vec<f64> = ts
        .iter()
        .map(|&t| {
            let q = surface.project(curve.point(t), hint);
            hint = Some(q);
            q[dir]
        })
        .collect();
    let offset = |x: f64, c: f64| {
        let d = wrap(x - c, -0.5 * per, per);
        if d == -0.5 * per { 0.5 * per } else { d }
    };
    let mut out = Vec::new();
    for &c in cuts {
        for k in 0..n {
            let (a, b) = (offset(xs[k], c), offset(xs[k + 1], c));
            // A sign change near the cut, not the jump half a period away; a sample on the
            // cut counts as past it, so it is crossed once.
            if (a < 0.0) == (b < 0.0) || (a - b).abs() > 0.25 * per {
                continue;
            }
            let (mut lo, mut hi) = (ts[k], ts[k + 1]);
            let mut h = Some(surface.project(curve.point(lo), None));
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let q = surface.project(curve.point(mid), h);
                h = Some(q);
                if (offset(q[dir], c) < 0.0) == (a < 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let t = 0.5 * (lo + hi);
            // Not at the edge's ends: a vertex on a cut stays a vertex.
            if (t - t0).abs() > 1e-9 * (t1 - t0).abs() && (t1 - t).abs() > 1e-9 * (t1 - t0).abs() {
                out.push(t);
            }
        }
    }
    out
}

/// Splits edge `e` at curve parameter `t`: `e` keeps the part from its start, a new edge
/// the rest; the coedges over `e` of `users` (the faces that use it) are split with it.
/// Returns the new vertex and the new edge.
fn split_edge(
    model: &mut Model,
    journal: &mut Journal,
    users: &[FaceId],
    e: EdgeId,
    t: f64,
) -> (VertexId, EdgeId) {
    journal.edge(model, e);
    let old = model.edges[e.index()].clone();
    let curve = model.curves[old.curve.index()].clone();
    let v = model.add_vertex(curve.point(t), None);
    let second = model.add_edge(Edge {
        t_start: t,
        start: v,
        ..old.clone()
    });
    let edge = &mut model.edges[e.index()];
    edge.t_end = t;
    edge.end = v;
    for &fid in users {
        journal.face(model, fid);
        let s = model.surfaces[model.faces[fid.index()].surface.index()].clone();
        let f = &mut model.faces[fid.index()];
        let split_all = |list: &mut Vec<Coedge>| {
            let mut out = Vec::with_capacity(list.len() + 1);
            for c in list.drain(..) {
                match c.kind {
                    CoedgeKind::Edge { edge, forward } if edge == e => {
                        let (a, b) = split_coedge(&c, &curve, &s, t, e, second, forward);
                        out.push(a);
                        out.push(b);
                    }
                    _ => out.push(c),
                }
            }
            *list = out;
        };
        for l in &mut f.loops {
            split_all(&mut l.coedges);
        }
        split_all(&mut f.inside_curves);
    }
    (v, second)
}

/// A coedge over an edge split at `t` as the two coedges over its parts, in travel order.
fn split_coedge(
    c: &Coedge,
    curve: &Curve,
    surface: &Surface,
    t: f64,
    first: EdgeId,
    second: EdgeId,
    forward: bool,
) -> (Coedge, Coedge) {
    // Samples in travel order; the split falls between k - 1 and k.
    let rising = c.t.last() > c.t.first();
    let before = |x: f64| if rising { x < t } else { x > t };
    let k =
        c.t.iter()
            .position(|&x| !before(x))
            .unwrap_or(c.t.len())
            .max(1);
    let k = k.min(c.t.len() - 1);
    let q = c.uv_at(curve, surface, t);
    let mut head = Coedge {
        kind: c.kind,
        uv: c.uv[..k].to_vec(),
        t: c.t[..k].to_vec(),
    };
    head.uv.push(q);
    head.t.push(t);
    let mut tail = Coedge {
        kind: c.kind,
        uv: vec![q],
        t: vec![t],
    };
    tail.uv.extend_from_slice(&c.uv[k..]);
    tail.t.extend_from_slice(&c.t[k..]);
    // Forward, the head runs over the first part; backward, over the second.
    let (h, tl) = if forward {
        (first, second)
    } else {
        (second, first)
    };
    head.kind = CoedgeKind::Edge { edge: h, forward };
    tail.kind = CoedgeKind::Edge { edge: tl, forward };
    (head, tail)
}

/// In a list of uses, the use of `e` split in two: (e, true) becomes (e, true), (second,
/// true); (e, false) becomes (second, false), (e, false).
fn replace_use(uses: &mut Vec<Use>, e: EdgeId, second: EdgeId) {
    let mut out = Vec::with_capacity(uses.len() + 1);
    for &(x, fwd) in uses.iter() {
        if x == e {
            if fwd {
                out.push((e, true));
                out.push((second, true));
            } else {
                out.push((second, false));
                out.push((e, false));
            }
        } else {
            out.push((x, fwd));
        }
    }
    *uses = out;
}

/// The uses chained head to tail into closed loops.
fn chain(m: &Model, list: &[Use]) -> Result<Vec<Vec<Use>>, String> {
    let mut used = vec![false; list.len()];
    let mut loops = Vec::new();
    for first in 0..list.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let start = start_of(m, &list[first]);
        let mut l = vec![list[first]];
        let mut at = end_of(m, &list[first]);
        while at != start {
            let next = (0..list.len())
                .find(|&i| !used[i] && start_of(m, &list[i]) == at)
                .ok_or("a piece's boundary does not close")?;
            used[next] = true;
            l.push(list[next]);
            at = end_of(m, &list[next]);
        }
        loops.push(l);
    }
    Ok(loops)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Frame;
    use crate::model::Shell;

    /// A cylinder of radius 10 between z = 0 and z = `h`, bounded by its two circles (one
    /// vertex each, at angle `at`), with no seam: the face `split_face` is for.
    fn band(h: f64, at: f64) -> (Model, FaceId, Vec<RawLoop>) {
        let mut m = Model {
            tolerance: 1e-6,
            ..Model::default()
        };
        let s = m.add_surface(Surface::Cylinder {
            frame: Frame::WORLD,
            radius: 10.0,
        });
        let circle = |m: &mut Model, z: f64| {
            let frame = Frame {
                origin: DVec3::new(0.0, 0.0, z),
                ..Frame::WORLD
            };
            let c = m.add_curve(Curve::Circle {
                frame,
                radius: 10.0,
            });
            let v = m.add_vertex(DVec3::new(10.0 * at.cos(), 10.0 * at.sin(), z), None);
            m.add_edge(Edge {
                curve: c,
                t_start: at,
                t_end: at + std::f64::consts::TAU,
                start: v,
                end: v,
                step_id: None,
                pcurves: vec![],
            })
        };
        let bottom = circle(&mut m, 0.0);
        let top = circle(&mut m, h);
        // Outward normal: the band lies left of the bottom circle run counter-clockwise.
        let raw = vec![
            RawLoop::Edges(vec![(bottom, true)]),
            RawLoop::Edges(vec![(top, false)]),
        ];
        let fl = build_face_loops(&mut m, s, true, &raw).expect("a band the builder can build");
        m.faces.push(Face {
            surface: s,
            same_sense: true,
            loops: fl.loops,
            inside_curves: vec![],
            inside_vertices: vec![],
            step_id: Some(1),
            name: String::new(),
            color: None,
            error: None,
            metric: None,
            piece_of: None,
        });
        m.shells.push(Shell {
            faces: vec![FaceId(0)],
            closed: false,
            step_id: None,
        });
        (m, FaceId(0), raw)
    }

    #[test]
    fn a_band_splits_into_two_halves_that_cover_it() {
        let (mut m, f, raw) = band(5.0, 0.3);
        let whole = m.approximate_area(f, 64);
        let split = split_face(&mut m, f, true, &raw).expect("a band splits");
        assert_eq!(split.pieces.len(), 2);
        assert_eq!(
            m.shells[0].faces, split.pieces,
            "the pieces replace the face in its shell"
        );
        assert!(m.check().is_empty(), "{:?}", m.check());
        // Each piece is half the band: the cuts are half a period apart.
        let area: Vec<f64> = split
            .pieces
            .iter()
            .map(|&p| m.approximate_area(p, 64))
            .collect();
        let expected = std::f64::consts::TAU * 10.0 * 5.0;
        assert!((whole - expected).abs() < 1e-3 * expected, "{whole}");
        for a in &area {
            assert!((a - 0.5 * expected).abs() < 1e-3 * expected, "{area:?}");
        }
        // The two circles, the builder's own cut joining them (for the whole band), each
        // circle's two new parts, then the two cut edges: each used by both pieces, once
        // each way.
        assert_eq!(m.edges.len(), 2 + 1 + 4 + 2);
        for cut in 7..9 {
            let uses: Vec<bool> = split
                .pieces
                .iter()
                .flat_map(|&p| m.faces[p.index()].loops.iter().flat_map(|l| &l.coedges))
                .filter_map(|c| match c.kind {
                    CoedgeKind::Edge { edge, forward } if edge.0 == cut => Some(forward),
                    _ => None,
                })
                .collect();
            assert_eq!(uses.len(), 2, "cut edge {cut}: {uses:?}");
            assert_ne!(uses[0], uses[1]);
        }
        assert_eq!(m.faces[split.pieces[1].index()].piece_of, Some(f));
    }

    #[test]
    fn loops_whose_sense_disagrees_are_left_whole() {
        // Both circles run the same way: no consistent face, and nothing is changed.
        let (mut m, f, _) = band(5.0, 0.3);
        let before = (m.edges.len(), m.vertices.len(), m.faces[0].loops.len());
        let raw = vec![
            RawLoop::Edges(vec![(EdgeId(0), true)]),
            RawLoop::Edges(vec![(EdgeId(1), true)]),
        ];
        assert!(split_face(&mut m, f, true, &raw).is_err());
        assert_eq!(
            (m.edges.len(), m.vertices.len(), m.faces[0].loops.len()),
            before
        );
        assert_eq!(m.edges[0].t_end - m.edges[0].t_start, std::f64::consts::TAU);
        assert!(m.check().is_empty());
    }

    #[test]
    fn cuts_stay_clear_of_the_vertices() {
        // Vertices at 0.1 and 0.2 of a width of 1: the widest gap runs from 0.2 round to 1.1.
        let c = widest_gap_middle(&[0.1, 0.2, 1.15], 1.0);
        assert!((c - 0.65).abs() < 1e-12, "{c}");
        assert_eq!(widest_gap_middle(&[], 2.0), 1.0);
    }

    #[test]
    fn circular_distance_is_modulo_the_period() {
        assert!((circular(6.2, std::f64::consts::TAU) - 0.0831853).abs() < 1e-6);
        assert!((circular(-0.5, 4.0) - 0.5).abs() < 1e-12);
    }
}
