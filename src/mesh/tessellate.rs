//! The meshing pipeline of one model in dimension order (paper Section 3.1): metric per face,
//! edges packed once (in parallel), then faces packed, triangulated (constrained Delaunay,
//! eq. 19 flips) and refined to the chord tolerance, in parallel, each on its own.
//!
//! Contract: [`tessellate`] never drops a face. A face whose packing or triangulation fails
//! falls back to the triangulation of its boundary nodes refined to tolerance (status
//! `Degraded` with the reason), as does a panic in its meshing (a bug); a face still off the
//! tolerance after refinement is `Degraded` too; only a face with no usable boundary is
//! `Failed`. Results are gathered in face order, so the output does not depend on the thread
//! count. [`tessellate_within`] also stops at the limits of a [`Budget`].

use super::boundary::{FaceBoundary, NodeTable, face_boundary};
use super::budget::{Budget, Stop};
use super::delaunay::{
    Cdt, FlipTensor, PlaneMap, TriMesh, anisotropic_flips, lenient_triangulation, metric_root,
};
use super::edges::{EdgeNodes, EdgePacking, EdgeUse, edge_uses, pack_edge};
use super::faces::{FacePacking, PackedFace, Start, pack_face};
use super::insertion::insert;
use super::pinches::{ChordFace, split_coinciding_chords};
use super::quality::{Quality, measure};
use super::refine::{chord_error, out_of_tolerance};
use crate::metric::{FaceMetric, MetricOptions, UserField};
use crate::model::{EdgeId, FaceId, Model};
use glam::{DMat2, DVec2, DVec3};
use rayon::prelude::*;
use serde::Serialize;

/// Options of the whole mesher. Defaults in `DEFAULT`.
#[derive(Debug, Clone)]
pub struct MeshOptions {
    /// The metric stage's options.
    pub metric: MetricOptions,
    /// The edge packing's options.
    pub edges: EdgePacking,
    /// The face packing's options.
    pub faces: FacePacking,
    /// Rounds of chord-error refinement per face. Default: 12.
    pub refine_rounds: usize,
    /// When set, each face's chord tolerance (and the default largest size) is this fraction
    /// of its part's bounding-box diagonal instead of `metric.tolerance`, so a bolt in a large
    /// assembly is meshed as finely, for its size, as the frame. Default: None.
    pub relative: Option<f64>,
    /// A face whose boundary nodes alone meet the chord tolerance (a plane; a cylinder or
    /// cone whose rulings the metric lets run the face's length) is not packed: it gets only
    /// the nodes shape needs, until its triangles' smallest angles in the metric reach this
    /// many degrees where the fixed boundary allows (`mesh::shape`). 0: no shape nodes. With
    /// a finite `metric.max_size` every face is packed (bounded elements). Default: 20.
    pub min_angle_deg: f64,
    /// Split every face on a surface closed one way (not tori) at iso-lines into pieces half
    /// a period wide (`model::split`), as OpenCASCADE's ShapeUpgrade_ShapeDivideClosed does,
    /// before meshing. Faces whose loops cannot be built are split either way. Default: false.
    pub split_closed: bool,
}

impl MeshOptions {
    /// Defaults, each documented on its field.
    pub const DEFAULT: MeshOptions = MeshOptions {
        metric: MetricOptions::DEFAULT,
        edges: EdgePacking::DEFAULT,
        faces: FacePacking::DEFAULT,
        refine_rounds: 12,
        relative: None,
        min_angle_deg: 20.0,
        split_closed: false,
    };

    /// The defaults with chord tolerance `tolerance` (mm).
    pub fn with_tolerance(tolerance: f64) -> MeshOptions {
        MeshOptions {
            metric: MetricOptions {
                tolerance,
                ..MetricOptions::DEFAULT
            },
            ..MeshOptions::DEFAULT
        }
    }
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How a face's meshing ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", content = "reason", rename_all = "lowercase")]
pub enum FaceStatus {
    /// Packed, triangulated and within the tolerance.
    Ok,
    /// Meshed from its boundary nodes only (the reason says why packing was not used), or
    /// meshed but off the chord tolerance (the reason gives the error).
    Degraded(String),
    /// No triangles (the reason says why); the body has a hole there.
    Failed(String),
}

/// Statistics of one face's meshing.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FaceStats {
    /// Bubbles the lattice seeded.
    pub seeded: usize,
    /// Relaxation iterations run (over all packings).
    pub iterations: usize,
    /// Force sums over all packings, one per bubble whose forces from all its neighbours
    /// were summed (RK4: four per step; Euler steps: one, none while the bubble is frozen).
    pub force_evaluations: usize,
    /// `force_evaluations` over the bubbles of the last packing.
    pub force_evaluations_per_bubble: f64,
    /// Bubbles added by population control.
    pub added: usize,
    /// Bubbles removed by population control and the boundary filter.
    pub removed: usize,
    /// Anisotropic flips (eq. 19).
    pub flips: usize,
    /// Nodes inserted by chord-error control, and the rounds it took.
    pub refined_nodes: usize,
    /// Refinement rounds run.
    pub refine_rounds: usize,
    /// Largest sampled distance from the face's triangles to its surface (mm), measured with
    /// the boundary nodes at their (u, v) on the surface: the file's own gap is not in it.
    pub max_chord_error: f64,
    /// Largest distance from a boundary node (a point of its edge) to the face's surface,
    /// where that is the file's gap (its edges off its surface: the mesh follows the edges,
    /// which its neighbours share), mm; 0 where the edges lie on the surface.
    pub boundary_gap: f64,
    /// Triangles dropped because two of their corners are one node (at poles).
    pub collapsed: usize,
    /// Times the face was packed again with its metric shrunk where the tolerance was missed.
    pub repacks: usize,
    /// Meshed from its boundary nodes (they met the tolerance), not packed.
    pub from_boundary: bool,
    /// Nodes that shape refinement added to a face meshed from its boundary.
    pub shape_nodes: usize,
}

/// One face's mesh: its nodes in (u, v) (the first `fixed` are boundary nodes with global
/// ids) and its triangles, oriented so their normals follow the face's.
#[derive(Debug, Clone)]
pub struct FaceMesh {
    /// Which face.
    pub face: FaceId,
    /// Whether it met the contract, and why not.
    pub status: FaceStatus,
    /// Global node ids of its fixed (boundary) nodes, in the order of its first nodes.
    pub global: Vec<u32>,
    /// Its nodes in 3D, mm (boundary nodes from the node table, the rest on the surface).
    pub points: Vec<DVec3>,
    /// Triangles over its nodes, oriented with the face.
    pub triangles: Vec<[u32; 3]>,
    /// The face's (u, v) triangulation before orientation (for quality and pictures).
    pub uv_mesh: TriMesh,
    /// The boundary nodes as the chord error measures them: on the surface at their (u, v)
    /// where the file's edges stand off it (see `fixed_on_surface`), else their points.
    pub fixed_on_surface: Vec<DVec3>,
    /// Packing and refinement figures.
    pub stats: FaceStats,
    /// Quality in the metric.
    pub quality: Quality,
}

impl FaceMesh {
    /// A face with no mesh yet.
    fn empty(face: FaceId, status: FaceStatus) -> FaceMesh {
        FaceMesh {
            face,
            status,
            global: vec![],
            points: vec![],
            triangles: vec![],
            uv_mesh: TriMesh::default(),
            fixed_on_surface: vec![],
            stats: FaceStats::default(),
            quality: Quality::default(),
        }
    }

    /// How many of its nodes are fixed boundary nodes (they come first).
    pub fn fixed(&self) -> usize {
        self.global.len()
    }

    /// Its nodes in (u, v): the triangulation's.
    pub fn uv(&self) -> &[DVec2] {
        &self.uv_mesh.uv
    }
}

/// Everything the mesher made of a model.
pub struct Tessellation {
    /// Global ids of vertices and edge nodes.
    pub nodes: NodeTable,
    /// Each edge's nodes.
    pub edges: Vec<EdgeNodes>,
    /// Each face's mesh, in face order.
    pub faces: Vec<FaceMesh>,
    /// Per face: the metric (None where it could not be built; the face then failed).
    pub metrics: Vec<Option<FaceMetric>>,
    /// Per face: the chord tolerance it was meshed to, mm.
    pub tolerances: Vec<f64>,
    /// Seconds spent per stage.
    pub seconds: StageSeconds,
}

/// Wall time of each stage of [`tessellate_within`], seconds.
#[derive(Debug, Clone, Copy, Default, Serialize, serde::Deserialize)]
pub struct StageSeconds {
    /// [`metric_stage`].
    pub metric: f64,
    /// [`edge_stage`].
    pub edges: f64,
    /// [`conforming_stage`].
    pub conforming: f64,
    /// The face stage: packing, triangulation and refinement of every face.
    pub faces: f64,
}

/// Bubble sizes relative to what the chord rule allows. A relaxed packing is not a perfect
/// lattice: its larger triangles miss a tolerance-sized metric, and each miss costs a repack.
/// Measured on the sphere, torus, fillet box and lofted fixtures at 0.01 mm (issue 8): 1.0
/// needed 2-20 repacks per file (up to two per face), 0.95 the fewest triangles and better
/// eps_t, 0.9 more.
const SIZE_AIM: f64 = 0.95;

/// Packings of a face, after the first, with the metric shrunk where it missed. One: with the
/// shrink following each miss's excess, a second repack bought no fewer triangles on the
/// fixtures and cost 50% more time on the 100k-triangle torus (issue 8).
const MAX_REPACKS: usize = 1;

/// A repacked face's size where it missed the tolerance, relative to what the excess alone
/// asks: 0.95 (packings are irregular; a miss's neighbours were near the target too).
const REPACK_AIM: f64 = 0.95;

/// Nodes from which a face's surface points are evaluated on all cores.
const PARALLEL_POINTS: usize = 4096;

/// Relaxation iterations of a repack, which starts from the last packing's bubbles
/// (`faces::Start::From`) instead of a new seed and 60 iterations: the benchmark's torus at
/// 0.01 mm, one thread, 0.76 -> 0.59 s with 2.7% fewer triangles. 10, 20 and 30 gave the same
/// triangles within 0.2% and eps_g 0.0131, 0.0127, 0.0125 on it (sphere, fillet_box alike).
const REPACK_ITERATIONS: usize = 20;

/// Shape nodes a face meshed from its boundary may get: one per this many boundary nodes,
/// the worst triangles mended first. Each costs two triangles, where the boundary alone makes
/// about one per node, as BRepMesh's planes do: a full refinement to 20 degrees (no budget)
/// made fixtures/holed_plate.step's plates 7.5 times their boundary's triangles, and its
/// worst triangles (beside segments of the fixed boundary) stayed as they were; one per 16
/// raised the plates' smallest angle from 0.57 to 0.69 degrees for 9% more triangles there.
const SHAPE_BUDGET: usize = 16;

/// A plane map for spade: the face's mean metric at the centre of its (u, v) box.
fn plane_map(metric: &FaceMetric, uv: &[DVec2]) -> PlaneMap {
    let (lo, hi) = crate::geom::uv_bounds(uv).unwrap_or((DVec2::ZERO, DVec2::ZERO));
    let mut m = DMat2::ZERO;
    for i in 0..5 {
        for j in 0..5 {
            let q = lo + (hi - lo) * DVec2::new(0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64);
            m += metric.m_uv(q);
        }
    }
    PlaneMap {
        origin: (lo + hi) * 0.5,
        to_plane: metric_root(m * (1.0 / 25.0)),
    }
}

/// Triangulates nodes and flips to the metric (eq. 19).
fn triangulate_flipped(
    uv: &[DVec2],
    b: &FaceBoundary,
    map: &PlaneMap,
    metric: &FaceMetric,
    tensor: FlipTensor,
) -> Result<(TriMesh, usize), String> {
    let mut mesh = Cdt::new(uv, &b.loop_segments, &b.inner_segments, map)?.mesh;
    let flips = anisotropic_flips(&mut mesh, |q| metric.m_uv(q), tensor);
    Ok((mesh, flips))
}

/// Meshes one face (module contract); `input` is its metric with its fixed nodes and their
/// plane map, from [`conforming_stage`] (or why it has none). Without `pack`, the face is
/// meshed from its boundary nodes only (the fallback). The stages: the domain (the
/// triangulation of the boundary, or the lenient one of an invalid boundary), the packing
/// attempts ([`FaceJob::pack`]) and the chord-error refinement ([`FaceJob::refine`]).
fn mesh_face(
    model: &Model,
    conformed: &Conformed,
    face: FaceId,
    input: Result<(&FaceMetric, f64, &(FaceBoundary, PlaneMap)), &str>,
    opts: &MeshOptions,
    pack: bool,
    budget: &Budget,
) -> FaceMesh {
    #[cfg(debug_assertions)]
    if pack {
        injected_panic(face);
    }
    let nodes = &conformed.nodes;
    let f = &model.faces[face.index()];
    let (metric, bubbles, (b, map)) = match input {
        Ok(x) => x,
        Err(why) => return FaceMesh::empty(face, FaceStatus::Failed(why.to_string())),
    };
    let surface = model.surface(f);
    let on_surface = fixed_on_surface(b, nodes, surface, opts.metric.tolerance);
    let domain = match Cdt::new(&b.uv, &b.loop_segments, &b.inner_segments, map) {
        Ok(d) => d,
        Err(e) => {
            // The boundary cannot bound a triangulation (an invalid B-rep: loops that cross,
            // nodes that coincide): the face is still covered, from its boundary nodes alone,
            // as well as they allow, and said to be degraded.
            let Some(mut mesh) =
                lenient_triangulation(&b.uv, &b.loop_segments, &b.inner_segments, map)
            else {
                return FaceMesh::empty(face, FaceStatus::Failed(format!("boundary: {e}")));
            };
            anisotropic_flips(&mut mesh, |q| metric.m_uv(q), opts.faces.flip_tensor);
            let out = FaceMesh::empty(
                face,
                FaceStatus::Degraded(format!(
                    "{LENIENT}{e}; meshed leniently from its boundary nodes"
                )),
            );
            let points = b.global.iter().map(|&g| nodes.points[g as usize]).collect();
            return finish_face(
                out,
                mesh,
                b.uv.clone(),
                points,
                on_surface,
                b,
                metric,
                (f.same_sense, surface),
                opts,
                None,
            );
        }
    };
    let job = FaceJob {
        nodes,
        b,
        map,
        surface,
        opts,
        budget,
        segments: b
            .loop_segments
            .iter()
            .chain(&b.inner_segments)
            .map(|&[i, j]| (i.min(j), i.max(j)))
            .collect(),
        creases: surface.crease_lines(),
        domain,
        target: super::refine::sample_target(surface, opts.metric.tolerance, || {
            super::refine::boundary_deviation(
                surface,
                &on_surface.0,
                &b.uv,
                b.loop_segments
                    .iter()
                    .chain(&b.inner_segments)
                    .map(|&[i, j]| (i, j)),
            )
        }),
        fixed_on_surface: on_surface.0.clone(),
    };
    let mut out = FaceMesh::empty(face, FaceStatus::Ok);
    // Packing would only add nodes where the boundary's alone may do: where the metric asks
    // for no more bubbles than the boundary has, try those first.
    let few = bubbles <= b.uv.len() as f64;
    let from_boundary = (pack && few && !opts.metric.max_size.is_finite())
        .then(|| job.mesh_from_boundary(metric, &mut out))
        .flatten();
    let Some(mut packing) = from_boundary.or_else(|| job.pack(metric, pack, &mut out)) else {
        return FaceMesh::empty(face, FaceStatus::Failed("stopped".into()));
    };
    job.refine(&mut packing, &mut out);
    finish_face(
        out,
        packing.mesh,
        packing.uv,
        packing.points,
        on_surface,
        b,
        &packing.metric,
        (f.same_sense, surface),
        opts,
        Some(&packing.clean),
    )
}

/// How the status of a face meshed leniently (its boundary could not bound a
/// triangulation) begins.
pub const LENIENT: &str = "boundary: ";

/// What one face's packing and refinement work within.
struct FaceJob<'a> {
    nodes: &'a NodeTable,
    b: &'a FaceBoundary,
    map: &'a PlaneMap,
    surface: &'a crate::geom::Surface,
    opts: &'a MeshOptions,
    budget: &'a Budget,
    /// The boundary's segments, (low, high) node pairs.
    segments: std::collections::HashSet<(u32, u32)>,
    /// The surface's C0 knot lines in u and v.
    creases: [Vec<f64>; 2],
    /// The constrained triangulation of the boundary nodes: the region to fill.
    domain: Cdt,
    /// The deviation refinement holds the samples to (`refine::sample_target`).
    target: f64,
    /// The boundary nodes as the chord error measures them ([`fixed_on_surface`]).
    fixed_on_surface: Vec<DVec3>,
}

/// The boundary nodes of a face as its chord error measures them, and the file's gap: a
/// boundary node is a point of its edge, which may stand off the face's surface (an edge
/// off its face, in the file; t106blade_ansa's by 0.73 mm at a 0.22 mm tolerance). The mesh
/// follows the edges, which the neighbours share; what refinement and the chord error judge
/// is the face's own triangulation, so such a node is measured at its (u, v) on the surface,
/// and the gap is reported apart (`boundary_gap`). Only where the (u, v) is the point's foot
/// on the surface, inside its parameter range: a node whose (u, v) is elsewhere (a bug, not
/// the file) keeps its point, and the chord error shows it; a vertex may also be as far
/// from its (u, v)'s point as from where its edges end.
fn fixed_on_surface(
    b: &FaceBoundary,
    nodes: &NodeTable,
    surface: &crate::geom::Surface,
    tolerance: f64,
) -> (Vec<DVec3>, f64) {
    let mut gap: f64 = 0.0;
    let points = b
        .global
        .iter()
        .zip(&b.uv)
        .map(|(&g, q)| {
            let p = nodes.points[g as usize];
            let on = surface.point(q.x, q.y);
            let off = p.distance(on);
            // Beyond a bounded end of the range (`Surface::project_boundary`) the surface
            // stops at its end: the point's overshoot is measured as it is.
            if off <= 1e-3 * tolerance || surface.outside_range(*q) {
                return p;
            }
            let foot = [Some(*q), None]
                .into_iter()
                .map(|hint| {
                    let f = surface.project(p, hint);
                    p.distance(surface.point(f.x, f.y))
                })
                .fold(f64::INFINITY, f64::min);
            // A vertex is as far off as where its edges end allows (the file's gap there,
            // `NodeTable::vertex_gap`: stress 3:234's fillet corners, 0.55 mm from their four
            // edges and 0.2 mm off the plane those edges lie in).
            let vertex_gap = nodes.vertex_gap.get(g as usize).copied().unwrap_or(0.0);
            if off <= foot + 0.1 * tolerance || off <= vertex_gap + 0.1 * tolerance {
                gap = gap.max(off);
                on
            } else {
                p
            }
        })
        .collect();
    (points, gap)
}

/// A packed face, triangulated and measured against the chord tolerance.
struct Packing {
    /// Its nodes: the boundary's, the packed bubbles, the crease chains.
    uv: Vec<DVec2>,
    points: Vec<DVec3>,
    mesh: TriMesh,
    flips: usize,
    /// The samples off the tolerance, with their excess.
    missed: Vec<(DVec2, f64)>,
    /// What refinement rounds found within tolerance (see refine::Clean).
    clean: super::refine::Clean,
    /// The metric it was packed in (shrunk where an earlier packing missed).
    metric: FaceMetric,
    /// No packed bubble was kept.
    no_bubbles: bool,
    /// The packed bubbles kept (a repack starts from them).
    bubbles: Vec<DVec2>,
}

impl FaceJob<'_> {
    /// `points` with the boundary nodes as the chord error measures them.
    fn measured(&self, points: &[DVec3]) -> Vec<DVec3> {
        super::refine::measured_points(points, &self.fixed_on_surface)
    }

    /// The samples of `mesh` (over `points`) off the chord tolerance, with their excess
    /// (`refine::out_of_tolerance`, the boundary nodes as the chord error measures them).
    fn misses(
        &self,
        mesh: &TriMesh,
        points: &[DVec3],
        clean: &mut super::refine::Clean,
    ) -> Vec<(DVec2, f64)> {
        let m = &self.opts.metric;
        out_of_tolerance(
            mesh,
            &self.measured(points),
            self.surface,
            (m.tolerance, self.target),
            m.angle,
            clean,
        )
    }

    /// The positions of nodes `uv` in order ([`FaceJob::point`]).
    fn points(&self, uv: &[DVec2]) -> Vec<DVec3> {
        let point = |(i, q): (usize, &DVec2)| self.point(i, *q);
        if uv.len() >= PARALLEL_POINTS {
            uv.par_iter().enumerate().map(point).collect()
        } else {
            uv.iter().enumerate().map(point).collect()
        }
    }

    /// The position of node i: boundary nodes from the node table, the others on the surface.
    fn point(&self, i: usize, q: DVec2) -> DVec3 {
        if i < self.b.global.len() {
            self.nodes.points[self.b.global[i] as usize]
        } else {
            self.surface.point(q.x, q.y)
        }
    }

    /// Packing, with a fallback to the boundary nodes alone. Where the packed mesh misses the
    /// chord tolerance at more than a few samples, the metric was too coarse there: it is
    /// shrunk around those samples and the face packed again from its bubbles (at most
    /// MAX_REPACKS times), so the nodes the tolerance needs are bubbles of the packing, not
    /// unrelaxed insertions.
    /// None when the budget ran out.
    fn pack(&self, metric: &FaceMetric, pack: bool, out: &mut FaceMesh) -> Option<Packing> {
        let mut local = metric.clone();
        let mut attempt = 0;
        // A repack's start: the last packing's bubbles and the metric it was packed in.
        let mut start: Option<(Vec<DVec2>, FaceMetric)> = None;
        loop {
            let from = start
                .as_ref()
                .map(|(bubbles, before)| (&bubbles[..], before));
            let packing = self.attempt(local, pack, from, out)?;
            let last = attempt == MAX_REPACKS
                || out.status != FaceStatus::Ok
                || packing.no_bubbles
                || self.budget.exhausted();
            if last || packing.missed.len() * 100 <= packing.uv.len() + 200 {
                out.stats.flips = packing.flips;
                return Some(packing);
            }
            // Chord error grows as the size squared: shrink each miss's neighbourhood by the
            // square root of its excess, a little more so the repacked face does not just miss
            // again (a fixed 0.8 shrank a sphere's whole packing to 0.8 of its size when its
            // misses were only a few percent over: 1.56 times the triangles needed).
            let shrink: Vec<(DVec2, f64)> = packing
                .missed
                .iter()
                .map(|&(q, excess)| (q, (REPACK_AIM / excess.sqrt()).clamp(0.5, REPACK_AIM)))
                .collect();
            local = packing.metric.clone();
            local.shrink_near(&shrink);
            start = Some((packing.bubbles, packing.metric));
            attempt += 1;
            out.stats.repacks += 1;
        }
    }

    /// The face meshed from its boundary nodes with the nodes shape needs (`mesh::shape`), when
    /// the boundary nodes alone meet the chord tolerance; None when they do not (or the face
    /// has creases, whose chains a packing places), and the face is packed.
    fn mesh_from_boundary(&self, metric: &FaceMetric, out: &mut FaceMesh) -> Option<Packing> {
        let (b, opts) = (self.b, self.opts);
        if self.creases.iter().any(|c| !c.is_empty()) || self.budget.exhausted() {
            return None;
        }
        let tensor = opts.faces.flip_tensor;
        // The domain is the triangulation of the boundary nodes: flipped, it is the face.
        let mut mesh = self.domain.mesh.clone();
        let mut flips = anisotropic_flips(&mut mesh, |q| metric.m_uv(q), tensor);
        let mut points = self.points(&b.uv);
        let mut clean = super::refine::Clean::default();
        if !self.misses(&mesh, &points, &mut clean).is_empty() {
            return None;
        }
        let floor = opts.min_angle_deg.to_radians();
        let added = if floor > 0.0 {
            super::shape::shape_nodes(
                &mesh,
                |q| metric.m_uv(q),
                floor,
                b.uv.len() / SHAPE_BUDGET,
                |extra| {
                    let uv: Vec<DVec2> = b.uv.iter().chain(extra).copied().collect();
                    triangulate_flipped(&uv, b, self.map, metric, tensor)
                        .ok()
                        .map(|m| m.0)
                },
            )
        } else {
            vec![]
        };
        let uv: Vec<DVec2> = b.uv.iter().chain(&added).copied().collect();
        let mut missed = vec![];
        if !added.is_empty() {
            (mesh, flips) = triangulate_flipped(&uv, b, self.map, metric, tensor).ok()?;
            points = self.points(&uv);
            clean = super::refine::Clean::default();
            missed = self.misses(&mesh, &points, &mut clean);
        }
        out.stats.flips = flips;
        out.stats.from_boundary = true;
        out.stats.shape_nodes = added.len();
        Some(Packing {
            uv,
            points,
            mesh,
            flips,
            missed,
            clean,
            metric: metric.clone(),
            no_bubbles: added.is_empty(),
            bubbles: vec![],
        })
    }

    /// One packing in `local`, its bubbles filtered, the crease chains added, triangulated,
    /// flipped and measured. None when the budget ran out.
    fn attempt(
        &self,
        local: FaceMetric,
        pack: bool,
        start: Option<(&[DVec2], &FaceMetric)>,
        out: &mut FaceMesh,
    ) -> Option<Packing> {
        let (b, opts, surface, domain) = (self.b, self.opts, self.surface, &self.domain);
        let budget = self.budget;
        let packed = crate::error::catch_panic(|| {
            if pack {
                let start = match start {
                    Some((bubbles, before)) => Start::From(bubbles, REPACK_ITERATIONS, before),
                    None => Start::Seed,
                };
                pack_face(b, domain, &local, self.map, &opts.faces, start, &|| {
                    budget.exhausted()
                })
            } else {
                Ok(PackedFace::default())
            }
        })
        .unwrap_or_else(|panic| Err(format!("internal error in packing: {panic}")));
        if budget.exhausted() {
            return None;
        }
        let mut packed = match packed {
            Ok(p) => p,
            Err(e) => {
                out.status = FaceStatus::Degraded(format!("packing: {e}"));
                PackedFace::default()
            }
        };
        out.stats.seeded = packed.seeded;
        out.stats.iterations += packed.iterations;
        out.stats.force_evaluations += packed.force_sums;
        out.stats.force_evaluations_per_bubble =
            out.stats.force_evaluations as f64 / packed.uv.len().max(1) as f64;
        out.stats.added += packed.added;
        out.stats.removed += packed.removed;
        // A bubble that ended within a tenth of the tolerance (in 3D) of a fixed node adds a
        // near-degenerate triangle and nothing else; where the parametrisation collapses (a
        // pole) the metric cannot see it, so the test is in 3D. So does one pressed against a
        // boundary segment (within a tenth of its length): the sliver it makes with the
        // segment stands across the surface, and refinement would only split it closer. The
        // test is in (u, v) too: a bubble on the boundary's curve between two of its nodes
        // is a sagitta off their chord in 3D, up to a fifth of it on a coarsely split arc,
        // and on the segment in (u, v) (tough2nd_sw2016's #343: a seeded bubble there, and
        // refinement piled nodes on the line until the face folded).
        let too_close = 0.1 * opts.metric.tolerance;
        let fixed_point = |i: u32| self.nodes.points[b.global[i as usize] as usize];
        let clear = |q: DVec2| {
            let p = surface.point(q.x, q.y);
            domain.triangle_at(q).is_none_or(|t| {
                let near_corner = t.iter().any(|&i| fixed_point(i).distance(p) < too_close);
                let near_segment = (0..3).any(|k| {
                    let (i, j) = (t[k], t[(k + 1) % 3]);
                    let (pi, pj) = (fixed_point(i), fixed_point(j));
                    let (qi, qj) = (b.uv[i as usize], b.uv[j as usize]);
                    self.segments.contains(&(i.min(j), i.max(j)))
                        && (crate::geom::point_segment_distance(p, pi, pj)
                            < too_close.max(0.1 * pi.distance(pj))
                            || crate::geom::point_segment_distance2(q, qi, qj)
                                < 0.05 * qi.distance(qj))
                });
                !near_corner && !near_segment
            })
        };
        // Creases (C0 knot lines) become chains of nodes and constraints; bubbles next to
        // them give way.
        let (lo, hi) = crate::geom::uv_bounds(&b.uv).unwrap_or_default();
        let (crease_uv, crease_segments) = super::creases::crease_chain(
            &self.creases,
            (lo, hi),
            |q| local.m_uv(q),
            |q| domain.contains(q),
            clear,
            |p, q| {
                let ends = [surface.point(p.x, p.y), surface.point(q.x, q.y)];
                super::refine::edge_bound(surface, ends, [p, q]) <= self.target
            },
            (b.uv.len() + packed.uv.len()) as u32,
        );
        let keep: Vec<bool> = (packed.uv.iter())
            .map(|&q| {
                clear(q)
                    && (crease_uv.is_empty()
                        || !super::creases::near_crease(&self.creases, q, local.m_uv(q)))
            })
            .collect();
        let mobile: Vec<DVec2> = (packed.uv.iter().zip(&keep))
            .filter_map(|(q, keep)| keep.then_some(*q))
            .collect();
        out.stats.removed += packed.uv.len() - mobile.len();
        // The chain's indices were counted from all packed bubbles: renumber past the kept.
        let shift = (packed.uv.len() - mobile.len()) as u32;
        let mut bc = b.clone();
        bc.inner_segments
            .extend(crease_segments.iter().map(|s| [s[0] - shift, s[1] - shift]));
        let mut uv: Vec<DVec2> =
            b.uv.iter()
                .chain(&mobile)
                .chain(&crease_uv)
                .copied()
                .collect();
        let tensor = opts.faces.flip_tensor;
        // The packing's last adjacency is the triangulation of these nodes, flipped, but for
        // the bubbles dropped here: they are taken out of it (`mesh::removal`) rather than
        // the face triangulated and flipped anew (a twelfth of meshing the 1M torus).
        let gone: Vec<u32> = (keep.iter().enumerate())
            .filter(|(_, keep)| !**keep)
            .map(|(i, _)| (b.uv.len() + i) as u32)
            .collect();
        let reused = (packed.mesh.take())
            .filter(|_| crease_uv.is_empty())
            .and_then(|mut m| {
                let m_uv = |q: DVec2| local.m_uv(q);
                super::removal::remove_nodes(&mut m, &gone, &m_uv, tensor).then_some((m, 0))
            });
        let triangulated = reused.map(Ok).unwrap_or_else(|| {
            triangulate_flipped(&uv, &bc, self.map, &local, tensor).or_else(|e| {
                if crease_uv.is_empty() {
                    return Err(e);
                }
                // A chain that meets the boundary badly costs the face its chain, not its
                // packing.
                uv.truncate(b.uv.len() + mobile.len());
                triangulate_flipped(&uv, b, self.map, &local, tensor)
            })
        });
        let (mesh, flips) = match triangulated {
            Ok(m) => m,
            Err(e) => {
                out.status = FaceStatus::Degraded(format!("triangulation of packed nodes: {e}"));
                uv.truncate(b.uv.len());
                let mut m = domain.mesh.clone();
                let fl = anisotropic_flips(&mut m, |q| local.m_uv(q), tensor);
                (m, fl)
            }
        };
        let points = self.points(&uv);
        let mut clean = super::refine::Clean::default();
        let missed = self.misses(&mesh, &points, &mut clean);
        Some(Packing {
            uv,
            points,
            mesh,
            flips,
            missed,
            clean,
            metric: local,
            no_bubbles: mobile.is_empty(),
            bubbles: mobile,
        })
    }

    /// Chord error control, starting from the samples the packing already measured: nodes
    /// inserted at the worst samples, up to `refine_rounds`.
    fn refine(&self, p: &mut Packing, out: &mut FaceMesh) {
        let opts = self.opts;
        let mut measured = Some(std::mem::take(&mut p.missed));
        for _ in 0..opts.refine_rounds {
            if self.budget.exhausted() {
                break;
            }
            let extra = measured
                .take()
                .unwrap_or_else(|| self.misses(&p.mesh, &p.points, &mut p.clean));
            if extra.is_empty() {
                break;
            }
            // Inserted one by one into the triangulation (`mesh::insertion`); a node it
            // refuses (on a boundary segment, or flat against an edge) is left out.
            let before = p.uv.len();
            let mut hint = 0;
            let tensor = opts.faces.flip_tensor;
            for &(q, _) in &extra {
                let metric = |q: DVec2| p.metric.m_uv(q);
                if let Ok(flips) = insert(&mut p.mesh, q, &mut hint, &metric, tensor) {
                    p.uv.push(q);
                    out.stats.flips += flips;
                }
            }
            if p.uv.len() == before {
                break;
            }
            for i in before..p.uv.len() {
                let q = p.uv[i];
                p.points.push(self.point(i, q));
            }
            out.stats.refined_nodes += p.uv.len() - before;
            out.stats.refine_rounds += 1;
        }
    }
}

/// The end of every face's meshing: the chord error measured (a face off the tolerance is
/// degraded, said rather than hidden: its boundary nodes are off its surface, in an invalid
/// B-rep), the quality in the metric, the triangles turned to the face's sense with those
/// collapsed at a pole dropped.
#[allow(clippy::too_many_arguments)]
fn finish_face(
    mut out: FaceMesh,
    mesh: TriMesh,
    uv: Vec<DVec2>,
    points: Vec<DVec3>,
    (fixed_on_surface, boundary_gap): (Vec<DVec3>, f64),
    b: &FaceBoundary,
    metric: &FaceMetric,
    (same_sense, surface): (bool, &crate::geom::Surface),
    opts: &MeshOptions,
    clean: Option<&super::refine::Clean>,
) -> FaceMesh {
    let measured = super::refine::measured_points(&points, &fixed_on_surface);
    out.stats.max_chord_error = chord_error(&mesh, &measured, surface, clean);
    out.stats.boundary_gap = boundary_gap;
    out.fixed_on_surface = fixed_on_surface;
    if out.status == FaceStatus::Ok && out.stats.max_chord_error > opts.metric.tolerance {
        out.status = FaceStatus::Degraded(format!(
            "chord error {:.3e} mm exceeds the tolerance {:.3e} mm after {} refinement rounds",
            out.stats.max_chord_error, opts.metric.tolerance, out.stats.refine_rounds
        ));
    }
    out.quality = measure(&mesh, b.global.len(), |q| metric.m_uv(q));
    let (triangles, collapsed) = mesh.oriented_triangles(&b.global, same_sense);
    out.triangles = triangles;
    out.stats.collapsed += collapsed;
    // The triangulation was made of these very nodes: the face keeps one copy.
    debug_assert_eq!(uv, mesh.uv);
    drop(uv);
    out.global = b.global.clone();
    out.points = points;
    out.uv_mesh = mesh;
    out
}

/// Fault injection for the test of the panic path (debug builds only):
/// `BUBBLEMESH_PANIC_FACE=i` makes the packing attempt of face i panic.
#[cfg(debug_assertions)]
fn injected_panic(face: FaceId) {
    let chosen = std::env::var("BUBBLEMESH_PANIC_FACE").ok();
    if chosen.and_then(|v| v.parse::<usize>().ok()) == Some(face.index()) {
        panic!("injected panic in face {}", face.index());
    }
}

/// A face's fixed nodes and plane map (None for a face with no boundary or no metric).
type Boundary = Option<(FaceBoundary, PlaneMap)>;

/// What the conforming stage hands to the face stage.
pub struct Conformed {
    /// The edges' nodes, split where they had to be.
    pub edges: Vec<EdgeNodes>,
    /// Global node ids over them.
    pub nodes: NodeTable,
    /// Per face: its fixed nodes and plane map (None where it has no boundary or metric).
    pub boundaries: Vec<Boundary>,
    /// Every boundary segment of every face, as (low, high) global node pairs.
    pub segments: std::collections::HashSet<(u32, u32)>,
}

/// The loop segments of a face that stray from their edge near a pole (see
/// [`conforming_stage`]), as (edge, interval).
fn straying_near_a_pole(
    model: &Model,
    face: FaceId,
    b: &FaceBoundary,
    edges: &[EdgeNodes],
    strays: f64,
) -> Vec<(EdgeId, usize)> {
    use crate::geom::Surface;
    let f = &model.faces[face.index()];
    let surface = model.surface(f);
    if !matches!(
        surface,
        Surface::Sphere { .. }
            | Surface::Cone { .. }
            | Surface::Torus { .. }
            | Surface::Revolution { .. }
    ) {
        return Vec::new();
    }
    b.loop_segments
        .iter()
        .zip(&b.segment_source)
        .filter_map(|(&[i, j], src)| {
            let (e, k) = (*src)?;
            let mid = b.uv[i as usize].lerp(b.uv[j as usize], 0.5);
            let d = surface.derivs(mid.x, mid.y);
            let (a, c) = (d.su.length(), d.sv.length());
            if a.min(c) >= 0.5 * a.max(c) {
                return None;
            }
            let t = &edges[e.index()].t;
            let t_mid = 0.5 * (t[k] + t[k + 1]);
            // The edge's own (u, v) curve at the interval's middle, on the surface too.
            let along = f
                .loops
                .iter()
                .flat_map(|l| &l.coedges)
                .filter(
                    |c| matches!(c.kind, crate::model::CoedgeKind::Edge { edge, .. } if edge == e),
                )
                .filter_map(|c| uv_at(c, t_mid))
                .map(|q| surface.point(q.x, q.y).distance(d.p))
                .fold(f64::INFINITY, f64::min);
            (along.is_finite() && along > strays).then_some((e, k))
        })
        .collect()
}

/// A coedge's (u, v) at edge parameter `t`, between its samples (None outside them).
fn uv_at(c: &crate::model::Coedge, t: f64) -> Option<DVec2> {
    c.t.windows(2).zip(c.uv.windows(2)).find_map(|(ts, qs)| {
        let (lo, hi) = (ts[0].min(ts[1]), ts[0].max(ts[1]));
        (lo <= t && t <= hi && hi > lo).then(|| qs[0].lerp(qs[1], (t - ts[0]) / (ts[1] - ts[0])))
    })
}

/// The (low, high) global node pairs of every face's boundary segments.
fn global_segments(boundaries: &[Boundary]) -> std::collections::HashSet<(u32, u32)> {
    boundaries
        .iter()
        .flatten()
        .flat_map(|(b, _)| {
            b.loop_segments
                .iter()
                .chain(&b.inner_segments)
                .map(|&[i, j]| {
                    let (a, c) = (b.global[i as usize], b.global[j as usize]);
                    (a.min(c), a.max(c))
                })
        })
        .collect()
}

/// Stage 3: where an edge's chords (straight in a face's (u, v)) cross another boundary
/// segment of the face, or stray from the edge near a pole, splits those intervals of the
/// edges at their parameter midpoints, for every face that uses them, until no face has one
/// (at most 8 rounds). Returns the edges, their node table and every face's boundary over it.
///
/// Straying: on a sphere, cone, torus or surface of revolution, where the parametrisation
/// degenerates towards a pole (one tangent under half the other), a straight (u, v) segment
/// between two nodes of an edge swings around the pole, and the face's (u, v) region with it:
/// interior nodes then land outside the face (stress model 2:396, 0.22 mm off at 0.014 mm).
/// A chord strays when the surface point of its (u, v) midpoint is more than twice the face's
/// tolerance from the surface point of the edge's own (u, v) curve there. (B-splines are left
/// out: an edge off its B-spline, as key_alias's, strays at every node.)
pub fn conforming_stage(
    model: &Model,
    metrics: &[Result<FaceMetric, String>],
    settings: &FaceSettings,
    mut edges: Vec<EdgeNodes>,
) -> Conformed {
    let boundaries = |nodes: &NodeTable| -> Vec<Boundary> {
        (0..model.faces.len())
            .into_par_iter()
            .map(|f| {
                let metric = metrics[f].as_ref().ok()?;
                if model.faces[f].error.is_some() {
                    return None;
                }
                let b = face_boundary(model, nodes, FaceId(f as u32), Some(metric));
                let map = plane_map(metric, &b.uv);
                Some((b, map))
            })
            .collect()
    };
    // Vertices closer than this across an edge are one node: 1e-5 of the finest tolerance
    // moves nothing measurably. (At 1e-3 a face of b2_cascade4, two arcs 1.2e-4 mm apart at
    // one end, collapsed to nothing.)
    let merge_below = settings
        .opts
        .iter()
        .map(|o| 1e-5 * o.metric.tolerance)
        .fold(f64::INFINITY, f64::min);
    for _round in 0..8 {
        let nodes = NodeTable::new(model, &edges, merge_below);
        let faces = boundaries(&nodes);
        let mut splits: Vec<(EdgeId, usize)> = faces
            .par_iter()
            .enumerate()
            .flat_map_iter(|(fi, fb)| {
                let Some((b, map)) = fb else {
                    return Vec::new();
                };
                let all: Vec<[u32; 2]> = b
                    .loop_segments
                    .iter()
                    .chain(&b.inner_segments)
                    .copied()
                    .collect();
                // A loop of fewer than three nodes cannot bound a triangle: split its edges.
                let mut out: Vec<(EdgeId, usize)> = b
                    .loop_ranges
                    .iter()
                    .filter(|r| r.len() < 3)
                    .flat_map(|r| r.clone().filter_map(|i| b.segment_source[i as usize]))
                    .collect();
                out.extend(
                    super::delaunay::crossing_segments(&b.uv, &all, map)
                        .into_iter()
                        .filter_map(|i| b.segment_source[i]),
                );
                let strays = 2.0 * settings.opts[fi].metric.tolerance;
                out.extend(straying_near_a_pole(
                    model,
                    FaceId(fi as u32),
                    b,
                    &edges,
                    strays,
                ));
                out
            })
            .collect();
        if splits.is_empty() {
            return Conformed {
                edges,
                nodes,
                segments: global_segments(&faces),
                boundaries: faces,
            };
        }
        splits.sort_unstable();
        splits.dedup();
        // Highest interval first, so the lower indices stay valid.
        for &(e, k) in splits.iter().rev() {
            let t = &mut edges[e.index()].t;
            if k + 1 < t.len() {
                let mid = 0.5 * (t[k] + t[k + 1]);
                t.insert(k + 1, mid);
                edges[e.index()].added += 1;
            }
        }
    }
    let nodes = NodeTable::new(model, &edges, merge_below);
    let boundaries = boundaries(&nodes);
    Conformed {
        edges,
        nodes,
        segments: global_segments(&boundaries),
        boundaries,
    }
}

/// Meshes a model (module contract). `user` is a user metric field, if any.
pub fn tessellate(model: &Model, opts: &MeshOptions, user: Option<&UserField>) -> Tessellation {
    tessellate_within(model, opts, user, &Budget::unlimited(), &|| {})
        .expect("an unlimited budget is never spent")
}

/// [`tessellate`] within `budget`, calling `face_done` as each face is meshed (from the
/// worker threads). With a triangle limit, the metric's estimate of the mesh is checked
/// before any packing; an `Err` says which limit was hit (nothing of the mesh is kept).
///
/// The stages, in dimension order: [`metric_stage`], [`edge_stage`], [`conforming_stage`],
/// `face_stage` (assembly into bodies is `mesh::assemble`, after this).
pub fn tessellate_within(
    model: &Model,
    opts: &MeshOptions,
    user: Option<&UserField>,
    budget: &Budget,
    face_done: &(dyn Fn() + Sync),
) -> Result<Tessellation, Stop> {
    let mut seconds = StageSeconds::default();
    let settings = FaceSettings::of(model, opts);
    let (metrics, bubbles) = timed(&mut seconds.metric, || {
        let mut metrics = metric_stage(model, &settings, user);
        let bubbles = bubble_estimates(model, &metrics);
        unpadded_boundaries(model, &mut metrics, &bubbles);
        (metrics, bubbles)
    });
    if let Some(limit) = budget.max_triangles() {
        check_estimate(&bubbles, limit)?;
    }
    let edges = timed(&mut seconds.edges, || {
        edge_stage(model, &settings, &metrics, opts, budget)
    });
    if let Some(why) = budget.reason() {
        return Err(why);
    }
    let conformed = timed(&mut seconds.conforming, || {
        conforming_stage(model, &metrics, &settings, edges)
    });
    let faces = timed(&mut seconds.faces, || {
        let inputs = FaceInputs {
            conformed: &conformed,
            metrics: &metrics,
            bubbles: &bubbles,
            settings: &settings,
        };
        let mut faces = face_stage(model, &inputs, budget, face_done);
        split_shared_chords(model, &conformed, &metrics, &mut faces);
        faces
    });
    if let Some(why) = budget.reason() {
        return Err(why);
    }
    Ok(Tessellation {
        nodes: conformed.nodes,
        edges: conformed.edges,
        faces,
        metrics: metrics.into_iter().map(Result::ok).collect(),
        tolerances: settings.opts.iter().map(|o| o.metric.tolerance).collect(),
        seconds,
    })
}

/// Runs `stage`, adding its wall time to `seconds`.
fn timed<T>(seconds: &mut f64, stage: impl FnOnce() -> T) -> T {
    let t0 = std::time::Instant::now();
    let out = stage();
    *seconds += t0.elapsed().as_secs_f64();
    out
}

/// Per face: the size its defaults derive from (the model's, or its part's with a relative
/// tolerance) and its options (the same for all, or with the tolerance scaled to that size).
pub struct FaceSettings {
    /// Per face, mm.
    pub sizes: Vec<f64>,
    /// Per face.
    pub opts: Vec<MeshOptions>,
}

impl FaceSettings {
    /// The settings of every face of `model` under `opts`.
    pub fn of(model: &Model, opts: &MeshOptions) -> FaceSettings {
        let sizes = match opts.relative {
            None => vec![model.extent(); model.faces.len()],
            Some(_) => model.face_extents(),
        };
        let opts = sizes
            .iter()
            .map(|&size| {
                let mut o = opts.clone();
                if let Some(frac) = opts.relative {
                    o.metric.tolerance = frac * size;
                }
                o
            })
            .collect();
        FaceSettings { sizes, opts }
    }
}

/// Stage 1: each face's metric (in parallel), or why it has none (a face whose boundary
/// failed, a user field that does not compile or evaluate).
pub fn metric_stage(
    model: &Model,
    settings: &FaceSettings,
    user: Option<&UserField>,
) -> Vec<Result<FaceMetric, String>> {
    (0..model.faces.len())
        .into_par_iter()
        .map(|f| {
            let face = &model.faces[f];
            if let Some(e) = &face.error {
                return Err(format!("no boundary: {e}"));
            }
            // Sized for the tolerance refinement holds the samples to, and bubbles a little
            // smaller than the ideal (SIZE_AIM), so the packing meets it as packed and
            // refinement only mends.
            let face_opts = &settings.opts[f].metric;
            let o = &MetricOptions {
                tolerance: super::refine::SAMPLE_MARGIN * SIZE_AIM * SIZE_AIM * face_opts.tolerance,
                ..*face_opts
            };
            let bounds = face_opts.bounds_for(model, FaceId(f as u32), settings.sizes[f]);
            let face_user = face.metric.as_ref().map(UserField::compile).transpose();
            face_user
                .and_then(|own| {
                    FaceMetric::new(model, FaceId(f as u32), o, bounds, own.as_ref().or(user))
                })
                .map_err(|e| format!("no metric: {e}"))
        })
        .collect()
}

/// Per face, the bubbles its metric asks for (`FaceMetric::bubbles_estimate`; 0 without a
/// metric), measured once: the triangle limit and the face stage both use it.
fn bubble_estimates(model: &Model, metrics: &[Result<FaceMetric, String>]) -> Vec<f64> {
    (0..model.faces.len())
        .into_par_iter()
        .map(|f| {
            metrics[f]
                .as_ref()
                .map_or(0.0, |m| m.bubbles_estimate(model, FaceId(f as u32)))
        })
        .collect()
}

/// The boundary of a developable face that will likely be meshed from its boundary nodes (its
/// metric asks for no more bubbles than its loops are long in it) drops SIZE_AIM from its
/// stretch: that margin is for the irregularity of a 2D packing, and such a face is not
/// packed, while its edges are spaced evenly in 1D.
fn unpadded_boundaries(model: &Model, metrics: &mut [Result<FaceMetric, String>], bubbles: &[f64]) {
    let uses = super::edges::edge_uses(model);
    let margin_of = |f: usize| super::refine::sample_margin(model.surface(&model.faces[f]));
    let exact = |f: usize| margin_of(f) > super::refine::SAMPLE_MARGIN;
    metrics.par_iter_mut().enumerate().for_each(|(f, m)| {
        let Ok(m) = m else { return };
        if m.boundary_stretch <= 1.0 {
            return;
        }
        let perimeter: f64 = model.faces[f]
            .loops
            .iter()
            .map(|l| {
                let p = l.polygon();
                (0..p.len())
                    .map(|i| {
                        let (a, b) = (p[i], p[(i + 1) % p.len()]);
                        crate::metric::metric_length(m.m_uv((a + b) * 0.5), b - a)
                    })
                    .sum::<f64>()
            })
            .sum();
        // Along a ruling or across all of them (a cylinder's lines and circles): a curve
        // that crosses the rulings aslant (a thread's helix) meets triangles whose span
        // across them is wider than its chord's, and the face is packed.
        let aligned = model.faces[f]
            .loops
            .iter()
            .flat_map(|l| &l.coedges)
            .all(|c| {
                let (lo, hi) = crate::geom::uv_bounds(&c.uv).unwrap_or_default();
                let span = hi - lo;
                span.x <= 1e-9 * (1.0 + lo.x.abs()) || span.y <= 1e-9 * (1.0 + lo.y.abs())
            });
        if aligned && bubbles[f] <= perimeter {
            // Where the samples see the deviation exactly (planes, cylinders) on this face
            // and on every face across its edges, the boundary's chords may take what the
            // faces' checks hold them to there (`refine::EXACT_MARGIN`, not the sampling's
            // margin). (Next to a torus a chord at the cylinder's tolerance stands a
            // little farther off the torus, and the edge's chord control halves it there:
            // zylkopf_catia5's fillets took 52 triangles more.)
            let neighbours_exact = || {
                model.faces[f]
                    .loops
                    .iter()
                    .flat_map(|l| &l.coedges)
                    .filter_map(|c| match c.kind {
                        crate::model::CoedgeKind::Edge { edge, .. } => Some(edge),
                        _ => None,
                    })
                    .all(|e| uses[e.index()].iter().all(|(g, _)| exact(g.index())))
            };
            let margin = if exact(f) && neighbours_exact() {
                super::refine::SAMPLE_MARGIN / margin_of(f)
            } else {
                1.0
            };
            m.boundary_stretch /= SIZE_AIM * margin.sqrt();
        }
    });
}

/// Fails when the metric's estimate of the mesh is over `limit` triangles: two triangles per
/// node; the estimate ignores refinement, so a model it rejects would certainly exceed it.
fn check_estimate(bubbles: &[f64], limit: usize) -> Result<(), Stop> {
    // Summed in face order: the same figure whatever the thread count.
    let estimate: f64 = bubbles.iter().map(|b| 2.0 * b).sum();
    if estimate > limit as f64 {
        return Err(Stop::TooManyTriangles {
            triangles: estimate.min(usize::MAX as f64) as usize,
            limit,
            estimated: true,
        });
    }
    Ok(())
}

/// Stage 2: every model edge packed once (in parallel) in the finest metric of its faces,
/// to the finest tolerance of its faces.
pub fn edge_stage(
    model: &Model,
    settings: &FaceSettings,
    metrics: &[Result<FaceMetric, String>],
    opts: &MeshOptions,
    budget: &Budget,
) -> Vec<EdgeNodes> {
    let uses = edge_uses(model);
    // Vertices within a hundredth of the tolerance of another edge of their face touch it.
    let pins =
        super::pins::touch_pins(model, &|f| 0.01 * settings.opts[f.index()].metric.tolerance);
    (0..model.edges.len())
        .into_par_iter()
        .map(|e| {
            if budget.exhausted() {
                return EdgeNodes::unpacked(model, EdgeId(e as u32));
            }
            let usable: Vec<_> = uses[e]
                .iter()
                .filter_map(|(f, c)| {
                    Some(EdgeUse {
                        metric: metrics[f.index()].as_ref().ok()?,
                        surface: model.surface(&model.faces[f.index()]),
                        coedge: c,
                    })
                })
                .collect();
            let chord = uses[e]
                .iter()
                .map(|(f, _)| settings.opts[f.index()].metric.tolerance)
                .fold(f64::INFINITY, f64::min);
            let chord = if chord.is_finite() {
                chord
            } else {
                opts.metric.tolerance
            };
            let edge_opts = EdgePacking {
                chord,
                angle: opts.metric.angle,
                ..opts.edges
            };
            pack_edge(model, EdgeId(e as u32), &usable, &edge_opts, &pins[e])
        })
        .collect()
}

/// After stage 4: the chords two faces share split (`mesh::pinches`), and the changed faces'
/// chord error and quality measured again.
fn split_shared_chords(
    model: &Model,
    conformed: &Conformed,
    metrics: &[Result<FaceMetric, String>],
    faces: &mut [FaceMesh],
) {
    let mut views: Vec<ChordFace> = faces
        .iter_mut()
        .map(|fm| {
            let f = &model.faces[fm.face.index()];
            ChordFace {
                global: &fm.global,
                uv_mesh: &mut fm.uv_mesh,
                points: &mut fm.points,
                triangles: &mut fm.triangles,
                added: &mut fm.stats.refined_nodes,
                surface: model.surface(f),
                same_sense: f.same_sense,
            }
        })
        .collect();
    let changed = split_coinciding_chords(&mut views, &conformed.segments);
    drop(views);
    for fi in changed {
        let fm = &mut faces[fi];
        let surface = model.surface(&model.faces[fi]);
        let measured = super::refine::measured_points(&fm.points, &fm.fixed_on_surface);
        fm.stats.max_chord_error = chord_error(&fm.uv_mesh, &measured, surface, None);
        if let Ok(metric) = &metrics[fi] {
            fm.quality = measure(&fm.uv_mesh, fm.fixed(), |q| metric.m_uv(q));
        }
    }
}

/// What the face stage works from: the earlier stages' results.
#[derive(Clone, Copy)]
struct FaceInputs<'a> {
    conformed: &'a Conformed,
    metrics: &'a [Result<FaceMetric, String>],
    /// Per face, the bubbles its metric asks for.
    bubbles: &'a [f64],
    settings: &'a FaceSettings,
}

/// Stage 4: every face meshed (in parallel, gathered in face order). A panic here is a bug;
/// it costs the face its packing only: the face is meshed again from its boundary nodes and
/// reported degraded (failed if that panics too).
fn face_stage(
    model: &Model,
    inputs: &FaceInputs,
    budget: &Budget,
    face_done: &(dyn Fn() + Sync),
) -> Vec<FaceMesh> {
    let FaceInputs {
        conformed,
        metrics,
        bubbles,
        settings,
    } = *inputs;
    (0..model.faces.len())
        .into_par_iter()
        .map(|f| {
            let face = FaceId(f as u32);
            if budget.exhausted() {
                return FaceMesh::empty(face, FaceStatus::Failed("stopped".into()));
            }
            let input = match (&metrics[f], &conformed.boundaries[f]) {
                (Ok(m), Some(b)) => Ok((m, bubbles[f], b)),
                (Err(e), _) => Err(e.as_str()),
                (Ok(_), None) => Err("no boundary"),
            };
            let attempt = |pack: bool| {
                crate::error::catch_bug(|| {
                    mesh_face(
                        model,
                        conformed,
                        face,
                        input,
                        &settings.opts[f],
                        pack,
                        budget,
                    )
                })
            };
            let mesh = attempt(true).unwrap_or_else(|bug| match attempt(false) {
                Ok(mut m) => {
                    m.status = FaceStatus::Degraded(format!("{bug}; meshed from its boundary"));
                    m
                }
                Err(again) => FaceMesh::empty(face, FaceStatus::Failed(again)),
            });
            budget.add_triangles(mesh.triangles.len());
            face_done();
            mesh
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square plane patch of `side` mm with a constant isotropic metric of diameter 1 mm.
    fn flat_square(side: f64) -> Model {
        crate::io::patch::square_plane(
            side,
            serde_json::json!({"type": "constant", "tensor_uv": [[4, 0], [0, 4]]}),
        )
    }

    /// A repack starts from the last packing's bubbles (issue 18: a new seed and 60 more
    /// iterations doubled a face's time). Where the metric was shrunk by 0.8 the edges grow
    /// to 1.25 diameters, under the usual split threshold: population control splits them
    /// from `faces::SHRUNK_SPLIT` there, and the repack reaches the bubble count of a packing
    /// seeded afresh in the shrunk metric within 10%, in at most REPACK_ITERATIONS.
    #[test]
    fn repacks_from_its_bubbles_to_the_density_of_a_new_seed() {
        // A 12 mm square of diameter-1 bubbles, its boundary nodes 1 mm apart, packed; then
        // the metric shrunk by 0.8 around its centre (the grid cells there and their
        // neighbours).
        let model = flat_square(12.0);
        let own = model.faces[0].metric.as_ref().map(UserField::compile);
        let own = own.transpose().unwrap();
        let opts = MetricOptions::DEFAULT;
        let bounds = opts.bounds(model.extent());
        let metric = FaceMetric::new(&model, FaceId(0), &opts, bounds, own.as_ref()).unwrap();
        let corners = [(0.0, 0.0), (12.0, 0.0), (12.0, 12.0), (0.0, 12.0)].map(DVec2::from);
        let uv: Vec<DVec2> = (0..48)
            .map(|i| corners[i / 12].lerp(corners[(i / 12 + 1) % 4], (i % 12) as f64 / 12.0))
            .collect();
        let b = FaceBoundary {
            global: (0..48).collect(),
            loop_segments: (0..48u32).map(|i| [i, (i + 1) % 48]).collect(),
            inner_segments: vec![],
            loop_ranges: std::iter::once(0..48).collect(),
            segment_source: vec![None; 48],
            uv,
        };
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: glam::DMat2::IDENTITY,
        };
        let domain = Cdt::new(&b.uv, &b.loop_segments, &[], &map).unwrap();
        let packing = FacePacking::DEFAULT;
        let pack = |m: &FaceMetric, start: Start| {
            pack_face(&b, &domain, m, &map, &packing, start, &|| false).unwrap()
        };
        let first = pack(&metric, Start::Seed);
        let mut shrunk = metric.clone();
        shrunk.shrink_near(&[(DVec2::splat(6.0), 0.8)]);
        let fresh = pack(&shrunk, Start::Seed);
        let warm = pack(&shrunk, Start::From(&first.uv, REPACK_ITERATIONS, &metric));
        // Told nothing was shrunk, population control leaves edges of 1.25 diameters alone.
        let unsplit = pack(&shrunk, Start::From(&first.uv, REPACK_ITERATIONS, &shrunk));
        let n = |p: &PackedFace| p.uv.len() as f64;
        eprintln!(
            "first {}, fresh {}, warm {} in {} iterations, unsplit {}",
            n(&first),
            n(&fresh),
            n(&warm),
            warm.iterations,
            n(&unsplit)
        );
        assert!(
            n(&fresh) > 1.1 * n(&first),
            "the shrink asks for more bubbles"
        );
        assert!((n(&warm) / n(&fresh) - 1.0).abs() < 0.1);
        assert!(warm.iterations <= REPACK_ITERATIONS);
        assert!(n(&unsplit) < 1.1 * n(&first));
        assert!(warm.uv.iter().all(|q| domain.contains(*q)));
    }

    /// Issue 4's lattice test: on a flat square with a uniform isotropic metric the packed
    /// nodes form a near-hexagonal lattice: at least 90% of interior nodes have degree 6 and
    /// 95% of the edges are within [0.8, 1.25] of the target length.
    #[test]
    fn flat_square_packs_to_a_hexagonal_lattice() {
        let model = flat_square(40.0);
        let tess = tessellate(&model, &MeshOptions::DEFAULT, None);
        let f = &tess.faces[0];
        assert_eq!(f.status, FaceStatus::Ok);
        let q = &f.quality;
        let six = q.degree_histogram[6] as f64 / q.interior_nodes as f64;
        let edges = f.uv_mesh.edges();
        let within = edges
            .iter()
            .filter(|(a, b, _)| {
                let l = f.uv()[*a as usize].distance(f.uv()[*b as usize]);
                (0.8..=1.25).contains(&l)
            })
            .count() as f64
            / edges.len() as f64;
        eprintln!(
            "{} interior nodes, degree 6: {:.3}, edges within: {:.3}, eps_t {:.3} eps_g {:.4}, stats {:?}",
            q.interior_nodes, six, within, q.eps_t, q.eps_g, f.stats
        );
        assert!(six >= 0.9, "degree-6 fraction {six}");
        assert!(within >= 0.95, "edges within [0.8, 1.25]: {within}");
    }
}
