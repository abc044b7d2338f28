//! The B-rep model every later stage works on: an arena of vertices, edges, faces, shells,
//! parts (shape definitions) and bodies (placed instances of parts).
//!
//! Topology is kept apart from geometry (spade's habit): topology refers to geometry by id,
//! and [`Model::check`] is the one invariant checker, called by the readers and by every test.
//! All lengths are millimetres. Each face carries its boundary loops already expressed in its
//! own (u, v): seams unwrapped, poles as explicit boundary segments, outer loop first.

pub mod field;
pub mod heal;
pub mod loops;
pub mod sew;
pub mod split;

use crate::geom::{Curve, Surface, SurfaceKind};
use glam::{DAffine3, DVec2, DVec3};
use serde::Serialize;
use std::sync::Arc;

macro_rules! id_type {
    ($name:ident) => {
        /// A typed index into the model's arena.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
        pub struct $name(pub u32);
        impl $name {
            /// The index into its vector.
            pub fn index(self) -> usize {
                self.0 as usize
            }
        }
    };
}
id_type!(VertexId);
id_type!(CurveId);
id_type!(SurfaceId);
id_type!(EdgeId);
id_type!(FaceId);
id_type!(ShellId);
id_type!(PartId);

/// A model vertex.
#[derive(Debug, Clone)]
pub struct Vertex {
    /// Where, mm.
    pub point: DVec3,
    /// STEP entity id, when the vertex came from one (None: made by the loop builder).
    pub step_id: Option<u64>,
}

/// A bounded piece of a curve, run from `t_start` to `t_end` (which may decrease).
#[derive(Debug, Clone)]
pub struct Edge {
    /// Its curve.
    pub curve: CurveId,
    /// Curve parameter at its start.
    pub t_start: f64,
    /// Curve parameter at its end.
    pub t_end: f64,
    /// Start vertex.
    pub start: VertexId,
    /// End vertex.
    pub end: VertexId,
    /// Its STEP entity id.
    pub step_id: Option<u64>,
    /// Parameter-space images of this edge on particular surfaces (STEP pcurves), each
    /// sharing the edge curve's parameter; used only after being checked against the surface.
    pub pcurves: Vec<(SurfaceId, Arc<Curve>)>,
}

/// One use of an edge (or of a pole) in a face's loop, with its (u, v) image.
#[derive(Debug, Clone)]
pub struct Coedge {
    /// What it runs along.
    pub kind: CoedgeKind,
    /// Samples in the face's (u, v), in loop order, continuous along the loop.
    pub uv: Vec<DVec2>,
    /// The edge-curve parameter of each sample (empty for a pole).
    pub t: Vec<f64>,
}

impl Coedge {
    /// (u, v) at curve parameter `t` linearly between the coedge's two samples around it (the
    /// nearest end outside them): no projection.
    pub fn uv_between_samples(&self, t: f64) -> DVec2 {
        let (ts, uvs) = (&self.t, &self.uv);
        let n = ts.len();
        if n < 2 {
            return uvs[0];
        }
        let increasing = ts[n - 1] >= ts[0];
        let k = if increasing {
            ts.partition_point(|x| *x < t)
        } else {
            ts.partition_point(|x| *x > t)
        }
        .clamp(1, n - 1);
        let (a, b) = (ts[k - 1], ts[k]);
        let f = if b != a {
            ((t - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        uvs[k - 1].lerp(uvs[k], f)
    }

    /// (u, v) on `surface` of the point at `t` of the edge's `curve`, in the copy of a
    /// periodic domain the coedge runs in, from its samples as a hint.
    pub fn uv_at(&self, curve: &Curve, surface: &Surface, t: f64) -> DVec2 {
        let hint = self.uv_between_samples(t);
        let q = surface.project_boundary(curve.point(t), Some(hint));
        let [pu, pv] = surface.periods();
        DVec2::new(
            pu.map_or(q.x, |p| crate::geom::unwrap_near(q.x, hint.x, p)),
            pv.map_or(q.y, |p| crate::geom::unwrap_near(q.y, hint.y, p)),
        )
    }
}

/// What a coedge runs along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoedgeKind {
    /// An edge run forward (start -> end) or backward.
    Edge {
        /// The edge.
        edge: EdgeId,
        /// Run from its start to its end.
        forward: bool,
    },
    /// A segment of the (u, v) boundary that maps to one point in 3D (sphere pole, cone apex).
    Pole {
        /// The vertex it is.
        vertex: VertexId,
    },
}

/// A closed loop of coedges in a face's (u, v).
#[derive(Debug, Clone)]
pub struct Loop {
    /// Its coedges, head to tail.
    pub coedges: Vec<Coedge>,
    /// Signed area in (u, v); positive counter-clockwise.
    pub uv_area: f64,
}

impl Loop {
    /// The coedges after which the loop is open in (u, v), with the gap: where one ends
    /// farther from the next one's start than [`loops::uv_tolerance`].
    pub fn uv_gaps(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        let tol = loops::uv_tolerance(&self.coedges);
        let n = self.coedges.len();
        (0..n).filter_map(move |i| {
            let (a, b) = (
                self.coedges[i].uv.last()?,
                self.coedges[(i + 1) % n].uv.first()?,
            );
            let gap = a.distance(*b);
            (gap > tol).then_some((i, gap))
        })
    }

    /// Whether each coedge ends where the next starts in (u, v), as [`Model::check`]
    /// requires.
    pub fn closed_in_uv(&self) -> bool {
        self.uv_gaps().next().is_none()
    }

    /// The closed (u, v) polygon of the loop (each coedge's last sample dropped, as it is the
    /// next one's first).
    pub fn polygon(&self) -> Vec<DVec2> {
        let mut out = Vec::new();
        for c in &self.coedges {
            out.extend_from_slice(&c.uv[..c.uv.len().saturating_sub(1)]);
        }
        out
    }
}

/// A face: a trimmed region of a surface.
#[derive(Debug, Clone)]
pub struct Face {
    /// Its surface.
    pub surface: SurfaceId,
    /// False when the face's normal is opposite to S_u x S_v.
    pub same_sense: bool,
    /// Outer loop first, then holes.
    pub loops: Vec<Loop>,
    /// Curves inside the face on which mesh nodes must lie (paper, Section 1).
    pub inside_curves: Vec<Coedge>,
    /// Points inside the face on which a mesh node must lie.
    pub inside_vertices: Vec<(VertexId, DVec2)>,
    /// Its STEP entity id.
    pub step_id: Option<u64>,
    /// Its name.
    pub name: String,
    /// Its colour, linear RGBA.
    pub color: Option<[f32; 4]>,
    /// Why the face's boundary could not be built, if it could not (the face is kept, never
    /// dropped; its loops are then empty and the mesher must degrade it).
    pub error: Option<String>,
    /// A metric field given with the face (patch files), for the metric stage.
    pub metric: Option<field::FieldSpec>,
    /// The face this one is a piece of, split at its seam (`split`); None for a face as read
    /// (the first piece keeps the face's own id and is None too).
    pub piece_of: Option<FaceId>,
}

/// A shell: faces joined along their edges.
#[derive(Debug, Clone)]
pub struct Shell {
    /// Its faces.
    pub faces: Vec<FaceId>,
    /// Declared closed (CLOSED_SHELL) or open.
    pub closed: bool,
    /// Its STEP entity id.
    pub step_id: Option<u64>,
}

/// A shape definition: what one product's representation holds.
#[derive(Debug, Clone)]
pub struct Part {
    /// The product's name.
    pub name: String,
    /// Its shells.
    pub shells: Vec<ShellId>,
    /// The STEP item the part was read from (solid, shell model, face set).
    pub step_id: Option<u64>,
}

/// A placed instance of a part.
#[derive(Debug, Clone)]
pub struct Body {
    /// The product's name.
    pub name: String,
    /// The instance's own name (the assembly usage's), when it has one.
    pub instance: Option<String>,
    /// The part it places.
    pub part: PartId,
    /// Part coordinates (mm) to model coordinates (mm).
    pub placement: DAffine3,
    /// The product occurrence of the assembly tree it belongs to (None: placed on its own,
    /// as patch files' bodies and geometry no product reaches).
    pub occurrence: Option<usize>,
}

/// How a placed thing is named in outputs: its product, and `product:instance` where the
/// usage has a name of its own.
pub fn instance_label(name: &str, instance: Option<&str>) -> String {
    match instance {
        Some(i) if i != name => format!("{name}:{i}"),
        _ => name.to_string(),
    }
}

/// A node of the assembly tree: a root product, or a product's use in its parent
/// (NEXT_ASSEMBLY_USAGE_OCCURRENCE). Its world placement is its ancestors' transforms and its
/// own composed, which is the `placement` of its bodies.
#[derive(Debug, Clone)]
pub struct Occurrence {
    /// The product's name.
    pub name: String,
    /// The usage's own name, when it has one.
    pub instance: Option<String>,
    /// The occurrence it is used in (None: a root product).
    pub parent: Option<usize>,
    /// Its coordinates (mm) to its parent's (mm).
    pub transform: DAffine3,
}

/// A problem found while reading, tied to where it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// STEP entity id (#123) or patch index, when known.
    pub entity: Option<u64>,
    /// STEP entity type or patch element.
    pub entity_type: Option<String>,
    /// What it says.
    pub message: String,
}

impl std::fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.entity, &self.entity_type) {
            (Some(id), Some(t)) => write!(f, "#{id} {t}: {}", self.message),
            (Some(id), None) => write!(f, "#{id}: {}", self.message),
            (None, Some(t)) => write!(f, "{t}: {}", self.message),
            (None, None) => write!(f, "{}", self.message),
        }
    }
}

/// File-level facts that `info` reports.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Provenance {
    /// `step` or `patch-json`.
    pub format: String,
    /// FILE_SCHEMA.
    pub schema: String,
    /// FILE_NAME's originating system.
    pub originating_system: String,
    /// FILE_NAME's preprocessor.
    pub preprocessor: String,
    /// The length unit of the file, e.g. "mm" or "inch", and its size in mm.
    pub unit_name: String,
    /// The size of the file's length unit in mm (the model is in mm).
    pub unit_mm: f64,
    /// Faces the file declares (ADVANCED_FACE and friends, counted in the text).
    pub faces_in_file: usize,
    /// Entities of the file by type, where the reader counts them (IGES: "144 trimmed
    /// surface" -> 73).
    pub entities: std::collections::BTreeMap<String, usize>,
}

/// An arena B-rep; see the module contract.
#[derive(Debug, Default, Clone)]
pub struct Model {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Curves.
    pub curves: Vec<Arc<Curve>>,
    /// Surfaces.
    pub surfaces: Vec<Arc<Surface>>,
    /// Edges.
    pub edges: Vec<Edge>,
    /// Faces.
    pub faces: Vec<Face>,
    /// Shells.
    pub shells: Vec<Shell>,
    /// Parts (shape definitions).
    pub parts: Vec<Part>,
    /// Bodies (placed parts).
    pub bodies: Vec<Body>,
    /// The assembly tree, parents before children, in the order the file nests them.
    pub occurrences: Vec<Occurrence>,
    /// What reading found worth saying.
    pub warnings: Vec<Diagnostic>,
    /// Faces that could not be built, with the reason; they are counted, never silently lost.
    pub errors: Vec<Diagnostic>,
    /// Geometric tolerance of the data (mm), used by loop closure and `check`.
    pub tolerance: f64,
    /// Where the model came from.
    pub provenance: Provenance,
    /// Closed edges the loop builder may re-seat, and where it asked for them (the reader's
    /// second pass applies them).
    pub seats: Seats,
    /// What sewing did, where the reader sewed faces that share no edge (IGES).
    pub sewing: Option<sew::SewReport>,
}

/// Where the one vertex of a closed edge sits is the writer's choice, and a face on a
/// periodic surface without a seam is cut from loop to loop through the vertices. Where a
/// loop is a closed edge whose vertex no other edge uses, the cut can run straight along
/// the surface's ruling instead, from the other loop's vertex, or through the gap between the
/// face's holes (an Inventor engine block's bores: the vertex cut ran through a hole
/// crossing the bore). The loop builder asks for the vertex to sit there; the STEP reader
/// reads the file again with it moved, so that every face of the edge sees it there.
#[derive(Debug, Default, Clone)]
pub struct Seats {
    /// STEP ids of closed edges (a circle or ellipse with one vertex) whose vertex nothing
    /// else in the file refers to: free to move along the edge.
    pub free: std::collections::HashSet<u64>,
    /// Asked for: STEP id of the edge -> the curve parameter its vertex should sit at (the
    /// first face to ask wins).
    pub requests: std::collections::BTreeMap<u64, f64>,
    /// Edge uses sampled in (u, v) by the first pass, read by the second: most faces touch
    /// no re-seated edge and sample just as before.
    pub samples: std::collections::HashMap<SampleKey, Coedge>,
}

/// What an edge use's samples in (u, v) depend on (`Seats::samples`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SampleKey {
    /// The edge's STEP id.
    pub edge: u64,
    /// Its parameter range (bits).
    pub range: [u64; 2],
    /// The face's surface.
    pub surface: u32,
    /// Run from start to end.
    pub forward: bool,
    /// Where the previous use ended, in (u, v) (bits; all ones for none).
    pub hint: [u64; 2],
    /// The face's sense.
    pub sense: bool,
}

impl Model {
    /// Adds a vertex.
    pub fn add_vertex(&mut self, point: DVec3, step_id: Option<u64>) -> VertexId {
        self.vertices.push(Vertex { point, step_id });
        VertexId(self.vertices.len() as u32 - 1)
    }

    /// Adds a curve.
    pub fn add_curve(&mut self, c: Curve) -> CurveId {
        self.curves.push(Arc::new(c));
        CurveId(self.curves.len() as u32 - 1)
    }

    /// Adds a surface.
    pub fn add_surface(&mut self, s: Surface) -> SurfaceId {
        self.surfaces.push(Arc::new(s));
        SurfaceId(self.surfaces.len() as u32 - 1)
    }

    /// Adds an edge.
    pub fn add_edge(&mut self, e: Edge) -> EdgeId {
        self.edges.push(e);
        EdgeId(self.edges.len() as u32 - 1)
    }

    /// A face's surface.
    pub fn surface(&self, f: &Face) -> &Surface {
        &self.surfaces[f.surface.index()]
    }

    /// An edge's curve.
    pub fn edge_curve(&self, e: EdgeId) -> &Curve {
        &self.curves[self.edges[e.index()].curve.index()]
    }

    /// Faces of a part, in order.
    pub fn part_faces(&self, part: PartId) -> impl Iterator<Item = FaceId> + '_ {
        self.parts[part.index()]
            .shells
            .iter()
            .flat_map(|s| self.shells[s.index()].faces.iter().copied())
    }

    /// Faces counted per placed instance, as OpenCASCADE counts them for assemblies.
    pub fn placed_face_count(&self) -> usize {
        self.bodies
            .iter()
            .map(|b| self.part_file_faces(b.part).count())
            .sum()
    }

    /// Faces of a part as the file has them: the pieces of a face split at its seam
    /// (`split`) count as that one face.
    pub fn part_file_faces(&self, part: PartId) -> impl Iterator<Item = FaceId> + '_ {
        self.part_faces(part)
            .filter(|f| self.faces[f.index()].piece_of.is_none())
    }

    /// How many faces the model has as the file has them (a split face counts once).
    pub fn file_face_count(&self) -> usize {
        self.faces.iter().filter(|f| f.piece_of.is_none()).count()
    }

    /// Placed faces by surface kind, every kind listed.
    pub fn faces_by_kind(&self) -> Vec<(SurfaceKind, usize)> {
        let mut counts = std::collections::BTreeMap::new();
        for b in &self.bodies {
            for f in self.part_file_faces(b.part) {
                *counts
                    .entry(self.surface(&self.faces[f.index()]).kind())
                    .or_insert(0) += 1;
            }
        }
        SurfaceKind::ALL
            .iter()
            .map(|k| (*k, counts.get(k).copied().unwrap_or(0)))
            .collect()
    }

    /// Area of a face in mm^2 by midpoint quadrature of |S_u x S_v| over an n x n grid of
    /// its (u, v) box, counting cells whose centre is inside the outer loop and outside the
    /// holes. An independent check of the loops: a wrong seam or pole shows up as a wrong area.
    pub fn approximate_area(&self, face: FaceId, n: usize) -> f64 {
        let f = &self.faces[face.index()];
        let Some(outer) = f.loops.first() else {
            return 0.0;
        };
        let polys: Vec<Vec<DVec2>> = f.loops.iter().map(|l| l.polygon()).collect();
        let Some((lo, hi)) = crate::geom::uv_bounds(&outer.polygon()) else {
            return 0.0;
        };
        let s = self.surface(f);
        let cell = (hi - lo) / n as f64;
        let mut area = 0.0;
        for i in 0..n {
            for j in 0..n {
                let q = lo + cell * DVec2::new(i as f64 + 0.5, j as f64 + 0.5);
                let inside = loops::point_in_polygon(q, &polys[0])
                    && !polys[1..].iter().any(|h| loops::point_in_polygon(q, h));
                if inside {
                    let d = s.derivs(q.x, q.y);
                    area += d.su.cross(d.sv).length() * cell.x * cell.y;
                }
            }
        }
        area
    }

    /// Diagonal of the bounding box of all vertices (in part coordinates), mm.
    pub fn size(&self) -> f64 {
        crate::geom::bbox_diagonal(self.vertices.iter().map(|v| v.point))
    }

    /// Diagonal of the bounding box of the geometry itself, mm: vertices and every loop's
    /// samples mapped to 3D (a full torus has one vertex but a size). Part coordinates.
    pub fn extent(&self) -> f64 {
        let faces = self.faces.iter().collect::<Vec<_>>();
        crate::geom::bbox_diagonal(
            self.vertices
                .iter()
                .map(|v| v.point)
                .chain(self.face_samples(&faces)),
        )
    }

    /// Points along every loop of `faces` (every fourth sample), in part coordinates.
    fn face_samples<'a>(&'a self, faces: &'a [&'a Face]) -> impl Iterator<Item = DVec3> + 'a {
        faces.iter().flat_map(|f| {
            let s = &self.surfaces[f.surface.index()];
            f.loops
                .iter()
                .flat_map(|l| &l.coedges)
                .flat_map(move |c| c.uv.iter().step_by(4).map(move |q| s.point(q.x, q.y)))
        })
    }

    /// The diagonal of the bounding box of one face's boundary (every loop sample and the
    /// face's vertices), mm: how far the face itself extends, the size bound of directions
    /// along which it does not curve.
    pub fn face_diagonal(&self, face: FaceId) -> f64 {
        let f = &self.faces[face.index()];
        let s = &self.surfaces[f.surface.index()];
        crate::geom::bbox_diagonal(
            f.loops
                .iter()
                .flat_map(|l| &l.coedges)
                .flat_map(|c| c.uv.iter().map(|q| s.point(q.x, q.y))),
        )
    }

    /// Per face, the diagonal of the bounding box of its part's geometry (the part's faces'
    /// loops), mm: what a tolerance relative to each body's size is relative to (a placement
    /// is rigid, so every instance of a part has its size). Faces in no placed part:
    /// `extent()`.
    pub fn face_extents(&self) -> Vec<f64> {
        let mut out = vec![f64::NAN; self.faces.len()];
        let mut placed: Vec<PartId> = self.bodies.iter().map(|b| b.part).collect();
        placed.sort_unstable_by_key(|p| p.0);
        placed.dedup();
        for &part in &placed {
            let ids: Vec<FaceId> = self.part_faces(part).collect();
            let faces: Vec<&Face> = ids.iter().map(|f| &self.faces[f.index()]).collect();
            let size = crate::geom::bbox_diagonal(self.face_samples(&faces));
            for f in ids {
                let o = &mut out[f.index()];
                *o = if o.is_nan() { size } else { o.min(size) };
            }
        }
        if out.iter().any(|x| !(*x > 0.0)) {
            let whole = self.extent();
            for o in &mut out {
                if !(*o > 0.0) {
                    *o = whole;
                }
            }
        }
        out
    }

    /// The model's invariants. Returns every violation found (empty when valid):
    /// - ids in range, no NaN anywhere;
    /// - every edge's curve passes through its vertices at its end parameters;
    /// - every loop is closed in 3D and in (u, v), with consecutive coedges meeting;
    /// - every coedge sample lies on the face's surface and on its edge curve;
    /// - in a closed shell every edge is used by exactly two coedges with opposite senses
    ///   (a seam: twice by the same face).
    pub fn check(&self) -> Vec<String> {
        let mut bad = Vec::new();
        // CAD data is only as exact as its writer: edges typically sit on their surfaces to
        // 1e-4 of the model size, so that is what counts as "on" here.
        let tol = self.tolerance.max(1e-9);
        let geo_tol = 10.0 * tol + 1e-4 * self.size();
        for (i, v) in self.vertices.iter().enumerate() {
            if !v.point.is_finite() {
                bad.push(format!("vertex {i} is not finite"));
            }
        }
        for (i, e) in self.edges.iter().enumerate() {
            if e.curve.index() >= self.curves.len()
                || e.start.index() >= self.vertices.len()
                || e.end.index() >= self.vertices.len()
            {
                bad.push(format!("edge {i} refers to a missing curve or vertex"));
                continue;
            }
            let c = &self.curves[e.curve.index()];
            for (t, v) in [(e.t_start, e.start), (e.t_end, e.end)] {
                let d = c.point(t).distance(self.vertices[v.index()].point);
                if !(d <= geo_tol) {
                    bad.push(format!(
                        "edge {i}{}: curve misses its vertex by {d:.3e} mm",
                        step_ref(e.step_id)
                    ));
                }
            }
        }
        for (fi, f) in self.faces.iter().enumerate() {
            if f.surface.index() >= self.surfaces.len() {
                bad.push(format!("face {fi} refers to a missing surface"));
                continue;
            }
            let s = self.surface(f);
            let name = format!("face {fi}{}", step_ref(f.step_id));
            if f.error.is_some() {
                continue; // reported in Model::errors already
            }
            if f.loops.is_empty() {
                bad.push(format!("{name} has no loop"));
            }
            for (li, l) in f.loops.iter().enumerate() {
                if l.coedges.is_empty() {
                    bad.push(format!("{name} loop {li} is empty"));
                    continue;
                }
                if !l.uv_area.is_finite() {
                    bad.push(format!("{name} loop {li} has a non-finite area"));
                }
                for (ci, gap) in l.uv_gaps() {
                    bad.push(format!(
                        "{name} loop {li} is open in (u,v) after coedge {ci}: gap {gap:.3e}"
                    ));
                }
                for (ci, c) in l.coedges.iter().enumerate() {
                    if c.uv.is_empty() || c.uv.iter().any(|q| !q.is_finite()) {
                        bad.push(format!(
                            "{name} loop {li} coedge {ci} has no or non-finite (u,v)"
                        ));
                        continue;
                    }
                    let next = &l.coedges[(ci + 1) % l.coedges.len()];
                    if let CoedgeKind::Edge { edge, forward } = c.kind {
                        if edge.index() >= self.edges.len() {
                            bad.push(format!("{name} refers to a missing edge"));
                            continue;
                        }
                        let e = &self.edges[edge.index()];
                        let curve = &self.curves[e.curve.index()];
                        for (q, t) in c.uv.iter().zip(&c.t) {
                            let d = s.point(q.x, q.y).distance(curve.point(*t));
                            if !(d <= geo_tol) {
                                bad.push(format!("{name} loop {li}: (u,v) of edge {}{} is {d:.3e} mm off its curve", edge.0, step_ref(e.step_id)));
                                break;
                            }
                        }
                        let b = if forward { e.end } else { e.start };
                        let next_start = match next.kind {
                            CoedgeKind::Edge {
                                edge: n,
                                forward: nf,
                            } => {
                                let ne = &self.edges[n.index()];
                                Some(if nf { ne.start } else { ne.end })
                            }
                            CoedgeKind::Pole { vertex } => Some(vertex),
                        };
                        if let Some(ns) = next_start {
                            let d = self.vertices[b.index()]
                                .point
                                .distance(self.vertices[ns.index()].point);
                            if !(d <= geo_tol) {
                                bad.push(format!("{name} loop {li} is open in 3D after edge {}{}: gap {d:.3e} mm", edge.0, step_ref(e.step_id)));
                            }
                        }
                    }
                }
            }
        }
        for (si, sh) in self.shells.iter().enumerate() {
            if !sh.closed {
                continue;
            }
            let mut uses: std::collections::HashMap<EdgeId, (i32, i32)> = Default::default();
            for f in &sh.faces {
                // STEP loops run counter-clockwise about the face's own normal (sense
                // included), so neighbours run a shared edge in opposite directions.
                let face = &self.faces[f.index()];
                for l in &face.loops {
                    for c in &l.coedges {
                        if let CoedgeKind::Edge { edge, forward } = c.kind {
                            let e = uses.entry(edge).or_default();
                            if forward {
                                e.0 += 1;
                            } else {
                                e.1 += 1;
                            }
                        }
                    }
                }
            }
            let mut unpaired: Vec<_> = uses
                .iter()
                .filter(|(_, (a, b))| !(*a == 1 && *b == 1))
                .map(|(e, u)| (*e, *u))
                .collect();
            unpaired.sort();
            if !unpaired.is_empty() {
                let (e, (a, b)) = unpaired[0];
                bad.push(format!(
                    "closed shell {si}{}: {} edges not used once in each sense (first: edge {}{} used {a} + {b} times)",
                    step_ref(sh.step_id),
                    unpaired.len(),
                    e.0,
                    step_ref(self.edges[e.index()].step_id)
                ));
            }
        }
        bad
    }
}

fn step_ref(id: Option<u64>) -> String {
    id.map(|i| format!(" (#{i})")).unwrap_or_default()
}
