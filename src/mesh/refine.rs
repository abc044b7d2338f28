//! Chord error control: after triangulation, samples of each triangle (its centroid and the
//! three points halfway from it to the corners) and of each interior edge (its quarter points
//! and midpoint) are projected onto the surface; where the distance exceeds the tolerance
//! (less a margin for what lies between the samples, [`SAMPLE_MARGIN`]) the metric was too
//! coarse there, and a node is inserted at the worst sample's (u, v) before the
//! face is triangulated again. (Centroid and midpoints alone bound a quadratic surface's
//! deviation; on strongly cubic patches it peaks off them, see [`SAMPLE_MARGIN`].)
//!
//! Contract: `refine` adds nodes only strictly inside the face (never on a boundary
//! segment, so neighbouring faces keep sharing their edge nodes) and stops when no sample is
//! out of tolerance or after `max_rounds`. [`chord_error`] measures the largest distance from
//! the mesh to the exact surface on samples of every triangle, by projecting each mesh point
//! onto the surface (not only at the vertices).

use super::delaunay::{NONE, TriMesh, undirected};
use crate::geom::{Surface, point_segment_distance};
use glam::{DVec2, DVec3};

/// Distance from p to the triangle a, b, c.
pub fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let n = (b - a).cross(c - a);
    let n2 = n.length_squared();
    if n2 > 0.0 {
        let h = (p - a).dot(n) / n2;
        let q = p - n * h;
        // Barycentric test of the foot point.
        let inside = (b - a).cross(q - a).dot(n) >= 0.0
            && (c - b).cross(q - b).dot(n) >= 0.0
            && (a - c).cross(q - c).dot(n) >= 0.0;
        if inside {
            return (h * n2.sqrt()).abs();
        }
    }
    point_segment_distance(p, a, b)
        .min(point_segment_distance(p, b, c))
        .min(point_segment_distance(p, c, a))
}

/// Distance from a mesh point to the piece of surface around `hint` (its foot point from
/// there, [`Surface::project_near`]).
pub(crate) fn deviation(surface: &Surface, p: DVec3, hint: DVec2) -> f64 {
    let q = surface.project_near(p, hint);
    p.distance(surface.point(q.x, q.y))
}

/// Barycentric samples of a triangle: the centroid and halfway from it to each corner.
const TRIANGLE_SAMPLES: [[f64; 3]; 4] = [
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
    [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
    [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
];

/// Where a quadratic that vanishes at a triangle's corners, e = a l0 l1 + b l1 l2 + c l2 l0
/// in barycentrics, has an interior extremum, from its values s at the three points halfway
/// from the centroid to each corner (`TRIANGLE_SAMPLES[1..]`): (|e| there, barycentrics),
/// or None where it has none inside. (On a surface whose second fundamental form is H, a
/// flat triangle's deviation is such a quadratic; its peak is at the triangle's circumcentre
/// in H, which the fixed samples can miss by 6% or more when the triangle is not equilateral
/// in H: stress 3:701. A peak on an edge is the edge's midpoint, which the edge samples
/// measure: on a boundary segment no node may go, and the edges' own refinement answers.)
fn quadratic_peak(s: [f64; 3]) -> Option<(f64, [f64; 3])> {
    // s0 = (4a + b + 4c)/36, s1 = (4a + 4b + c)/36, s2 = (a + 4b + 4c)/36: solve for a, b, c.
    let r = s.map(|v| 36.0 * v);
    let t3 = (r[0] + r[1] + r[2]) / 3.0; // 3 (a + b + c)
    let a = (r[0] + r[1] - 2.0 * r[2] + t3) / 9.0;
    let b = (r[1] + r[2] - 2.0 * r[0] + t3) / 9.0;
    let c = (r[2] + r[0] - 2.0 * r[1] + t3) / 9.0;
    // Gradient zero in (l0, l1), l2 = 1 - l0 - l1:
    //   -2c l0 + (a - b - c) l1 = -c,   (a - b - c) l0 - 2b l1 = -b.
    // An extremum only where the Hessian [-2c, m; m, -2b] is definite (else a saddle, whose
    // largest |e| is on an edge).
    let m = a - b - c;
    let det = 4.0 * b * c - m * m;
    if det <= 1e-12 * (a.abs() + b.abs() + c.abs()).powi(2) {
        return None;
    }
    let l0 = (2.0 * b * c + m * b) / det;
    let l1 = (2.0 * b * c + m * c) / det;
    let l = [l0, l1, 1.0 - l0 - l1];
    if l.iter().any(|&x| x <= 0.0) {
        return None;
    }
    Some((
        (a * l[0] * l[1] + b * l[1] * l[2] + c * l[2] * l[0]).abs(),
        l,
    ))
}

/// Edge samples, as fractions from its first end.
const EDGE_SAMPLES: [f64; 3] = [0.25, 0.5, 0.75];

/// The worst sample of a triangle: (deviation, its (u, v)). The fixed samples, then the
/// peak of the quadratic they describe ([`quadratic_peak`]) where it promises more than they
/// found.
#[cfg(test)]
fn triangle_worst(surface: &Surface, p: [DVec3; 3], q: [DVec2; 3]) -> (f64, DVec2) {
    triangle_worst_above(surface, p, q, 0.0)
}

/// [`triangle_worst`], or where that is clearly at most `enough`, the same figure from no
/// projection: the distance from each sample to the surface's point at the sample's own
/// (u, v) bounds its distance to the surface from above, and where those distances and the
/// peak their signed parts predict between the samples are all within `enough`, the larger
/// of the two answers. Refinement asks `enough` = half its target: projections were most of
/// its time (50% of key_catia4_theorem's samples).
fn triangle_worst_above(
    surface: &Surface,
    p: [DVec3; 3],
    q: [DVec2; 3],
    enough: f64,
) -> (f64, DVec2) {
    let normal = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
    let at = |w: [f64; 3]| {
        (
            p[0] * w[0] + p[1] * w[1] + p[2] * w[2],
            q[0] * w[0] + q[1] * w[1] + q[2] * w[2],
        )
    };
    // The worst of the fixed samples and their signed deviations along the triangle's
    // normal, each measured from its foot point (`project`) or from the surface's point at
    // its own (u, v), an upper bound.
    let samples = |project: bool| {
        let mut worst = (0.0, q[0]);
        let mut signed = [0.0; 3];
        for (k, w) in TRIANGLE_SAMPLES.iter().enumerate() {
            let (x, uv) = at(*w);
            let foot = if project {
                surface.project_near(x, uv)
            } else {
                uv
            };
            let off = x - surface.point(foot.x, foot.y);
            let d = off.length();
            if k > 0 {
                signed[k - 1] = off.dot(normal);
            }
            if d > worst.0 {
                worst = (d, uv);
            }
        }
        (worst, signed)
    };
    if enough > 0.0 {
        let (bound, signed) = samples(false);
        let peak = quadratic_peak(signed).map_or(0.0, |(d, _)| d);
        if bound.0 <= enough && peak <= enough {
            return (bound.0.max(peak), bound.1);
        }
    }
    let (mut worst, signed) = samples(true);
    if let Some((predicted, l)) = quadratic_peak(signed)
        && predicted > 1.01 * worst.0
    {
        // Kept a twelfth of the way in from each side: never a node on a boundary segment
        // or a sliver beside one.
        let floor = 1.0 / 12.0;
        let k = l.map(|x| x.max(floor));
        let sum = k[0] + k[1] + k[2];
        let (x, uv) = at(k.map(|x| x / sum));
        let d = deviation(surface, x, uv);
        if d > worst.0 {
            worst = (d, uv);
        }
    }
    worst
}

/// Where a triangle straddles a crease of its surface (a C0 knot line), the ridge runs
/// between its samples: the line's crossings of the triangle's edges and their middle are
/// measured, and the worst over `target` is returned, on the crease (its middle instead when
/// the worst is on a boundary segment, where no node may go; `fixed` has bit k for edge k).
fn crease_worst(
    surface: &Surface,
    creases: &[Vec<f64>; 2],
    p: [DVec3; 3],
    q: [DVec2; 3],
    fixed: u8,
    target: f64,
) -> Option<DVec2> {
    let mut found: Option<(f64, DVec2)> = None;
    for (dir, knots) in creases.iter().enumerate() {
        for &k in knots {
            // Crossings of the line (coordinate dir) = k with the edges, k as in TriMesh::edge.
            let mut cross: Vec<(DVec2, DVec3, bool)> = Vec::with_capacity(2);
            for e in 0..3 {
                let (i, j) = ((e + 1) % 3, (e + 2) % 3);
                let (a, b) = (q[i][dir] - k, q[j][dir] - k);
                if a * b < 0.0 {
                    let f = a / (a - b);
                    let mut uv = q[i].lerp(q[j], f);
                    uv[dir] = k;
                    cross.push((uv, p[i].lerp(p[j], f), fixed & (1 << e) != 0));
                }
            }
            let [x, y] = cross[..] else { continue };
            let mid = ((x.0 + y.0) * 0.5, (x.1 + y.1) * 0.5, false);
            for s in [x, y, mid] {
                let d = deviation(surface, s.1, s.0);
                if d > target && found.is_none_or(|f| d > f.0) {
                    found = Some((d, if s.2 { mid.0 } else { s.0 }));
                }
            }
        }
    }
    found.map(|f| f.1)
}

/// The worst sample of an edge: (deviation, its (u, v)).
fn edge_worst(surface: &Surface, p: [DVec3; 2], q: [DVec2; 2]) -> (f64, DVec2) {
    EDGE_SAMPLES
        .iter()
        .map(|&f| {
            let uv = q[0].lerp(q[1], f);
            (deviation(surface, p[0].lerp(p[1], f), uv), uv)
        })
        .fold((0.0, q[0]), |a, b| if b.0 > a.0 { b } else { a })
}

/// An upper bound of an edge's deviation at [`EDGE_SAMPLES`], from no projection: the
/// distance from each sample of the chord between `p` to the surface's point at the sample's
/// own (u, v) along `q`.
pub(crate) fn edge_bound(surface: &Surface, p: [DVec3; 2], q: [DVec2; 2]) -> f64 {
    EDGE_SAMPLES.iter().fold(0.0, |d: f64, &f| {
        let uv = q[0].lerp(q[1], f);
        d.max(p[0].lerp(p[1], f).distance(surface.point(uv.x, uv.y)))
    })
}

/// [`edge_worst`]'s deviation, or where that is at most `enough`, the same figure from no
/// projection: the distance from each sample to the surface's point at its own (u, v), an
/// upper bound (as [`triangle_worst_above`] bounds a triangle's).
fn edge_worst_above(surface: &Surface, p: [DVec3; 2], q: [DVec2; 2], enough: f64) -> f64 {
    let bound = edge_bound(surface, p, q);
    if bound <= enough {
        bound
    } else {
        edge_worst(surface, p, q).0
    }
}

/// The samples see a triangle's deviation to within a few percent on smooth surfaces but up
/// to 10% low on strongly cubic ones (random bicubic patches of tests/properties.rs against a
/// 231-point grid per triangle), so refinement holds them to this fraction of the tolerance;
/// with it the grid found every case within the tolerance.
pub const SAMPLE_MARGIN: f64 = 0.95;

/// The fraction of the tolerance the samples are held to on `surface`: [`EXACT_MARGIN`] on
/// planes and cylinders, where the samples see the deviation exactly, [`SAMPLE_MARGIN`]
/// elsewhere. A triangle with its corners on a plane lies in it; on a cylinder of radius R
/// the deviation of a point inside is R - r (r its distance to the axis), and over a
/// triangle inscribed in the cylinder, whose projection along the axis is a triangle
/// inscribed in a circle, the largest R - r is at the point nearest the axis: on an edge
/// (a chord of the circle) at the chord's middle, which is the edge's own middle, a sample.
/// (On a cone the section is a conic and the peak moves off the middle: the margin stays.)
pub fn sample_margin(surface: &Surface) -> f64 {
    if exact_samples(surface) {
        EXACT_MARGIN
    } else {
        SAMPLE_MARGIN
    }
}

/// Whether the samples see a triangle's deviation from `surface` exactly (planes and
/// cylinders: see [`sample_margin`]).
fn exact_samples(surface: &Surface) -> bool {
    matches!(
        surface.kind(),
        crate::geom::SurfaceKind::Plane | crate::geom::SurfaceKind::Cylinder
    )
}

/// The deviation the samples of a face on `surface` are held to: [`sample_margin`] of the
/// tolerance, and where the samples are exact (planes, cylinders) no less than what the
/// face's boundary chords deviate already (`boundary`, measured only there; at most the
/// tolerance). There the
/// boundary sets the face's chord error: a cylinder's circles split into the fewest chords
/// within the tolerance may stand a hair over the margin (fixtures/holed_plate_inch.step's
/// 152 mm hole at 0.01 mm: 277 chords at 0.9801 of it), and every quad's diagonal, which
/// deviates as much as the chord beside it, missed; the node refinement put in each (277)
/// lowered nothing. Elsewhere the margin covers what the samples miss, and stays.
pub fn sample_target(surface: &Surface, tolerance: f64, boundary: impl FnOnce() -> f64) -> f64 {
    let margin = sample_margin(surface) * tolerance;
    if exact_samples(surface) {
        margin.max(boundary().min(tolerance))
    } else {
        margin
    }
}

/// The largest deviation from `surface` of the chords between boundary nodes `segments`
/// (pairs into `points` and `uv`), at their middles.
pub fn boundary_deviation(
    surface: &Surface,
    points: &[DVec3],
    uv: &[DVec2],
    segments: impl Iterator<Item = (u32, u32)>,
) -> f64 {
    segments
        .map(|(i, j)| {
            let (i, j) = (i as usize, j as usize);
            let x = (points[i] + points[j]) * 0.5;
            let foot = surface.project_near(x, (uv[i] + uv[j]) * 0.5);
            x.distance(surface.point(foot.x, foot.y))
        })
        .fold(0.0, f64::max)
}

/// Where the samples are exact, 2% of the tolerance is still kept: room for a writer to move
/// the nodes (`--compress meshopt` puts them on a 16-bit grid, up to 1.3e-5 of the mesh's
/// extent away, 1.3% of a tolerance of 1e-3 of its diagonal) with the faces still within it.
pub const EXACT_MARGIN: f64 = 0.98;

/// A triangle with corners on the surface and no side longer than `longest` (under half
/// the chord target) departs from it by at most k longest^2 / 6, k the largest principal
/// curvature: interpolation error of a quadratic over the triangle's smallest enclosing
/// circle, of radius at most longest / sqrt(3). Near a pole the samples' (u, v), interpolated
/// between corners a period apart, land far from the triangle and its projection can
/// measure an error that is not there (stress 2:602: refinement piled 300 nodes within
/// 0.02 mm of the pole, folding two triangles over one another).
fn within_by_size(surface: &Surface, uc: DVec2, longest: f64, target: f64) -> bool {
    if longest >= 0.5 * target {
        return false;
    }
    let k = crate::metric::curvature::principal(surface, uc.x, uc.y).k;
    let kmax = k[0].abs().max(k[1].abs());
    kmax * longest * longest / 6.0 <= target
}

/// The excess reported for insertions not asked by a chord deviation (folds, creases, normal
/// turns): as if 1.56 times over, a size shrink of 0.8.
pub const OTHER_EXCESS: f64 = 1.5625;

/// Triangles and interior edges found within tolerance by an earlier round over the same
/// nodes, with the deviation their samples measured (NaN where none was measured: too small
/// to need it), per triangle slot: what a triangle or edge asks for is a function of its
/// corners alone, so a later round skips the slots whose corners are those it judged and
/// measures only what the new nodes changed; the result is the same as measuring everything,
/// and [`chord_error`] takes the deviations from here instead of measuring the final mesh
/// again (it was a sixth of meshing both corpora). Kept by slot, not in a map keyed by the
/// corners: the lookups of a million-triangle face missed the cache at every triangle and
/// edge in each of its rounds. Valid while node indices keep their (u, v): refinement only
/// appends nodes; a new packing needs a new `Clean`.
#[derive(Debug, Default)]
pub struct Clean {
    /// Per triangle slot, its corners when it was judged ([`NONE`] when never).
    judged: Vec<[u32; 3]>,
    /// Per slot, the triangle's deviation when it was clean ([`NOT_CLEAN`] when it was not).
    triangle: Vec<f64>,
    /// Per slot and edge k, the same for the interior edges the slot owns (those whose other
    /// triangle is higher-numbered).
    edges: Vec<[f64; 3]>,
}

/// The mark of a triangle or edge that was not found clean.
const NOT_CLEAN: f64 = f64::NEG_INFINITY;

impl Clean {
    /// Whether slot t holds the triangle it held when judged.
    fn current(&self, mesh: &TriMesh, t: usize) -> bool {
        self.judged.get(t) == Some(&mesh.tri[t])
    }
    /// Whether triangle t was found clean.
    fn triangle_clean(&self, mesh: &TriMesh, t: usize) -> bool {
        self.current(mesh, t) && self.triangle[t] != NOT_CLEAN
    }
    /// Whether edge k of t was found clean.
    fn edge_clean(&self, mesh: &TriMesh, t: usize, k: usize) -> bool {
        self.current(mesh, t) && self.edges[t][k] != NOT_CLEAN
    }
    /// The deviation measured on clean triangle t.
    fn triangle(&self, mesh: &TriMesh, t: usize) -> Option<f64> {
        let d = self.triangle_clean(mesh, t).then(|| self.triangle[t])?;
        (!d.is_nan()).then_some(d)
    }
    /// The deviation measured on clean edge k of t.
    fn edge(&self, mesh: &TriMesh, t: usize, k: usize) -> Option<f64> {
        let d = self.edge_clean(mesh, t, k).then(|| self.edges[t][k])?;
        (!d.is_nan()).then_some(d)
    }
    /// Slot t about to take what its judgement found: reset where it holds another triangle.
    fn judging(&mut self, mesh: &TriMesh, t: usize) {
        if self.judged.len() < mesh.tri.len() {
            self.judged.resize(mesh.tri.len(), [NONE; 3]);
            self.triangle.resize(mesh.tri.len(), NOT_CLEAN);
            self.edges.resize(mesh.tri.len(), [NOT_CLEAN; 3]);
        }
        if !self.current(mesh, t) {
            self.judged[t] = mesh.tri[t];
            self.triangle[t] = NOT_CLEAN;
            self.edges[t] = [NOT_CLEAN; 3];
        }
    }
    /// How many triangles and edges are recorded clean (a test's measure).
    #[cfg(test)]
    fn recorded(&self, mesh: &TriMesh) -> (usize, usize) {
        let t = 0..mesh.tri.len().min(self.judged.len());
        (
            t.clone().filter(|&t| self.triangle_clean(mesh, t)).count(),
            t.flat_map(|t| (0..3).map(move |k| (t, k)))
                .filter(|&(t, k)| self.edge_clean(mesh, t, k))
                .count(),
        )
    }
}

/// An interior edge of triangle t that spans more than a third of a period of the surface
/// from a copy of a seam node (its index k), unless it ends at a pole. A node joined to both
/// copies of a seam node (or an edge joining the two copies) makes triangles that share an
/// edge four times in 3D (stress 3:962: a loft that narrows to 0.1 mm inside its face, where
/// the chord test needs no node across the period and the Delaunay joined the seam's two
/// sides); with no such edge, a seam node's neighbours keep to its side. Asked whatever the
/// triangle's size, so a pinch gets nodes around. (Not for every wide edge: beside a pole
/// line inside a face, wide fans are the surface's own, and splitting them piled 500 nodes
/// there, stress 4:189.)
fn wide_edge(
    mesh: &TriMesh,
    t: usize,
    periods: [Option<f64>; 2],
    surface: &Surface,
    seam_twin: &[bool],
) -> Option<usize> {
    (0..3).find(|&k| {
        if mesh.fixed[t] & (1 << k) != 0 {
            return false;
        }
        let (i, j) = mesh.edge(t, k);
        if !seam_twin[i as usize] && !seam_twin[j as usize] {
            return false;
        }
        let (p, q) = (mesh.uv[i as usize], mesh.uv[j as usize]);
        let spans = (0..2).any(|d| periods[d].is_some_and(|per| (p[d] - q[d]).abs() > per / 3.0));
        spans
            && surface.degenerate_direction(p.x, p.y).is_none()
            && surface.degenerate_direction(q.x, q.y).is_none()
    })
}

/// Which nodes are one copy of a seam node: another node lies at the same point (to
/// rounding) over half a period away in (u, v).
fn seam_twins(mesh: &TriMesh, points: &[DVec3], periods: [Option<f64>; 2]) -> Vec<bool> {
    let n = mesh.uv.len().min(points.len());
    let mut out = vec![false; mesh.uv.len()];
    if periods.iter().all(Option::is_none) {
        return out;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| points[a].x.total_cmp(&points[b].x));
    for w in 0..order.len() {
        let a = order[w];
        let near = 1e-9 * (1.0 + points[a].length());
        for &b in &order[w + 1..] {
            if points[b].x - points[a].x > near {
                break;
            }
            let apart = (0..2).any(|d| {
                periods[d].is_some_and(|per| (mesh.uv[a][d] - mesh.uv[b][d]).abs() > 0.5 * per)
            });
            if apart && points[a].distance(points[b]) <= near {
                out[a] = true;
                out[b] = true;
            }
        }
    }
    out
}

/// The (u, v) where nodes should be inserted (module contract): the worst sample of each
/// triangle and of each interior edge whose mesh point lies farther than
/// `target` (mm, [`sample_target`]) from the surface (the same samples as [`chord_error`], so
/// refinement ends within it), and the
/// midpoint of each interior edge longer than the tolerance whose end normals differ by more
/// than `angle` radians.
pub fn out_of_tolerance(
    mesh: &TriMesh,
    points: &[DVec3],
    surface: &Surface,
    (tolerance, target): (f64, f64),
    angle: f64,
    clean: &mut Clean,
) -> Vec<(DVec2, f64)> {
    let mut out = Vec::new();
    // A new node at least a twentieth of the tolerance (in 3D) from the corners it splits and
    // from the other new nodes of the round: never a pile of nodes at one point.
    let gap = 0.05 * tolerance;
    let creases = surface.crease_lines();
    let mut taken: rustc_hash::FxHashSet<[i64; 3]> = Default::default();
    // `excess`: the deviation over the target where known (the metric's shrink follows it),
    // else OTHER_EXCESS.
    let mut push = |q: DVec2, excess: f64, corners: &[DVec3], out: &mut Vec<(DVec2, f64)>| {
        let p = surface.point(q.x, q.y);
        if corners.iter().any(|c| c.distance(p) < gap) {
            return;
        }
        let cell = (p / gap).floor();
        if taken.insert([cell.x as i64, cell.y as i64, cell.z as i64]) {
            out.push((q, excess));
        }
    };
    let periods = surface.periods();
    let seam_twin = seam_twins(mesh, points, periods);
    // Each triangle and its edges judged on their own (on all cores for a large face), then
    // the requests taken in triangle order: the same requests as one pass in that order.
    let judge = |t: usize| -> Verdict {
        let skip_triangle = clean.triangle_clean(mesh, t);
        let [a, b, c] = mesh.tri[t].map(|i| i as usize);
        let (pa, pb, pc) = (points[a], points[b], points[c]);
        let uc = (mesh.uv[a] + mesh.uv[b] + mesh.uv[c]) / 3.0;
        if !skip_triangle && let Some(mid) = wide_edge(mesh, t, periods, surface, &seam_twin) {
            let (i, j) = mesh.edge(t, mid);
            return Verdict::Wide(undirected(i, j));
        }
        // A triangle small against the tolerance is within it whatever its (u, v) shape;
        // splitting it (a fold at a seam, a fan at a pole) would only pile up nodes.
        let longest = pa.distance(pb).max(pb.distance(pc)).max(pc.distance(pa));
        if longest < 0.05 * tolerance || within_by_size(surface, uc, longest, target) {
            return Verdict::Small;
        }
        let mut ask = None;
        let mut measured = f64::NAN;
        // A triangle standing across the surface (its normal more than 75 degrees from the
        // surface's) is a fold the chord test cannot see: near a pole or a seam, three nodes
        // of one boundary curve can make a valid (u, v) triangle that is flat along the curve
        // in 3D. Both get a node at the centroid.
        let n = (pb - pa).cross(pc - pa);
        let folded = !skip_triangle && n.length() > 0.0 && {
            let ns = surface.normal(uc.x, uc.y);
            n.normalize().dot(ns) < 0.25
        };
        if skip_triangle {
        } else if folded {
            ask = Some((uc, OTHER_EXCESS));
        } else {
            let q = [mesh.uv[a], mesh.uv[b], mesh.uv[c]];
            let (worst, at) = triangle_worst_above(surface, [pa, pb, pc], q, 0.5 * target);
            measured = worst;
            if worst > target {
                ask = Some((at, worst / target));
            } else if let Some(at) =
                crease_worst(surface, &creases, [pa, pb, pc], q, mesh.fixed[t], target)
            {
                ask = Some((at, OTHER_EXCESS));
            }
        }
        let clean_triangle = (ask.is_none() && !skip_triangle).then_some(measured);
        let mut edges = [EdgeVerdict::Skip; 3];
        for (k, verdict) in edges.iter_mut().enumerate() {
            let o = mesh.nbr[t][k];
            // Each interior edge once (from its lower-numbered triangle); boundary segments
            // belong to the edge packing.
            if mesh.fixed[t] & (1 << k) != 0 || o == super::delaunay::NONE || (o as usize) < t {
                continue;
            }
            if clean.edge_clean(mesh, t, k) {
                continue;
            }
            let (i, j) = mesh.edge(t, k);
            let mut measured = f64::NAN;
            let (i, j) = (i as usize, j as usize);
            let um = (mesh.uv[i] + mesh.uv[j]) * 0.5;
            let length = points[i].distance(points[j]);
            let turns = || {
                let (ni, nj) = (
                    surface.normal(mesh.uv[i].x, mesh.uv[i].y),
                    surface.normal(mesh.uv[j].x, mesh.uv[j].y),
                );
                ni.angle_between(nj) > angle
            };
            if length >= 0.05 * tolerance {
                let (worst, at) =
                    edge_worst(surface, [points[i], points[j]], [mesh.uv[i], mesh.uv[j]]);
                measured = worst;
                if worst > target {
                    *verdict = EdgeVerdict::Ask(at, worst / target, [i as u32, j as u32]);
                    continue;
                }
            }
            if angle < std::f64::consts::PI && length > tolerance && turns() {
                *verdict = EdgeVerdict::Ask(um, OTHER_EXCESS, [i as u32, j as u32]);
                continue;
            }
            *verdict = EdgeVerdict::Clean(measured);
        }
        Verdict::Judged {
            ask,
            clean_triangle,
            edges,
        }
    };
    let verdicts: Vec<Verdict> = if mesh.tri.len() >= PARALLEL_TRIANGLES {
        use rayon::prelude::*;
        (0..mesh.tri.len()).into_par_iter().map(judge).collect()
    } else {
        (0..mesh.tri.len()).map(judge).collect()
    };
    let mut wide: rustc_hash::FxHashSet<(u32, u32)> = Default::default();
    for (t, verdict) in verdicts.into_iter().enumerate() {
        match verdict {
            Verdict::Wide(key) => {
                if wide.insert(key) {
                    let (i, j) = (key.0 as usize, key.1 as usize);
                    out.push(((mesh.uv[i] + mesh.uv[j]) * 0.5, OTHER_EXCESS));
                }
            }
            Verdict::Small => {}
            Verdict::Judged {
                ask,
                clean_triangle,
                edges,
            } => {
                if let Some((q, excess)) = ask {
                    let corners = mesh.tri[t].map(|i| points[i as usize]);
                    push(q, excess, &corners, &mut out);
                }
                clean.judging(mesh, t);
                if let Some(measured) = clean_triangle {
                    clean.triangle[t] = measured;
                }
                for (k, edge) in edges.into_iter().enumerate() {
                    match edge {
                        EdgeVerdict::Skip => {}
                        EdgeVerdict::Ask(q, excess, [i, j]) => {
                            let corners = [points[i as usize], points[j as usize]];
                            push(q, excess, &corners, &mut out);
                        }
                        EdgeVerdict::Clean(measured) => clean.edges[t][k] = measured,
                    }
                }
            }
        }
    }
    out
}

/// Triangles from which [`out_of_tolerance`] judges a mesh on all cores: below it handing the
/// work to threads costs more than it saves.
const PARALLEL_TRIANGLES: usize = 2048;

/// What [`out_of_tolerance`] finds of one triangle and of the interior edges it owns.
enum Verdict {
    /// An edge across a third of a period from a seam node (`wide_edge`): a node at its middle.
    Wide((u32, u32)),
    /// Smaller than the tolerance can see: nothing asked, nothing recorded.
    Small,
    /// Measured: a node asked at a sample with its excess, or the triangle clean with its
    /// deviation; per edge the same.
    Judged {
        ask: Option<(DVec2, f64)>,
        clean_triangle: Option<f64>,
        edges: [EdgeVerdict; 3],
    },
}

#[derive(Clone, Copy)]
enum EdgeVerdict {
    Skip,
    Ask(DVec2, f64, [u32; 2]),
    Clean(f64),
}

/// `points` with the first `fixed.len()` (a face's boundary nodes) replaced by `fixed`: the
/// positions the chord error measures them at (`tessellate::fixed_on_surface`).
pub fn measured_points(points: &[DVec3], fixed: &[DVec3]) -> Vec<DVec3> {
    let mut out = points.to_vec();
    let n = fixed.len().min(out.len());
    out[..n].copy_from_slice(&fixed[..n]);
    out
}

/// Largest distance from the mesh to the surface, at the samples of every triangle and of
/// every edge (boundary edges included, each edge once), each mesh point projected onto the
/// surface from its (u, v) as the hint. What `clean` holds of these nodes was measured by
/// [`out_of_tolerance`] on these very samples and is taken from there.
pub fn chord_error(
    mesh: &TriMesh,
    points: &[DVec3],
    surface: &Surface,
    clean: Option<&Clean>,
) -> f64 {
    let mut worst: f64 = 0.0;
    for (t, tri) in mesh.tri.iter().enumerate() {
        let [a, b, c] = tri.map(|i| i as usize);
        let p = [points[a], points[b], points[c]];
        let q = [mesh.uv[a], mesh.uv[b], mesh.uv[c]];
        // What is not known is measured where its upper bound (no projection) could raise
        // the worst so far: the same maximum, from a fraction of the projections.
        let known = clean.and_then(|c| c.triangle(mesh, t));
        worst = worst.max(known.unwrap_or_else(|| triangle_worst_above(surface, p, q, worst).0));
        for k in 0..3 {
            let o = mesh.nbr[t][k];
            if o != super::delaunay::NONE && (o as usize) < t {
                continue;
            }
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            // Boundary segments are never in `clean`: measured here.
            let known = clean.and_then(|c| c.edge(mesh, t, k));
            let (p, q) = ([p[i], p[j]], [q[i], q[j]]);
            worst = worst.max(known.unwrap_or_else(|| edge_worst_above(surface, p, q, worst)));
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distances to a right triangle in z = 0: above its inside (height), beside an edge
    /// (distance to the edge), beyond a corner (distance to the corner).
    #[test]
    fn point_triangle_distance_cases() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        assert!((point_triangle_distance(DVec3::new(0.2, 0.2, 0.5), a, b, c) - 0.5).abs() < 1e-15);
        assert!((point_triangle_distance(DVec3::new(0.5, -1.0, 0.0), a, b, c) - 1.0).abs() < 1e-15);
        assert!(
            (point_triangle_distance(DVec3::new(-3.0, -4.0, 0.0), a, b, c) - 5.0).abs() < 1e-15
        );
        assert!(
            (point_segment_distance(DVec3::new(2.0, 1.0, 0.0), a, b) - 2f64.sqrt()).abs() < 1e-15
        );
    }

    /// The barycentric points of a triangle at step 1/n, corners and sides included.
    fn barycentric_grid(n: usize) -> impl Iterator<Item = [f64; 3]> {
        (0..=n).flat_map(move |i| {
            (0..=n - i).map(move |j| [i, j, n - i - j].map(|k| k as f64 / n as f64))
        })
    }

    /// The quadratic's interior peak from its three samples, against a fine barycentric grid:
    /// bowls whose peak is inside (the isotropic error of a tall acute triangle, where the
    /// fixed samples see 94%) are found; saddles and ridges, whose largest value is on an
    /// edge (the edge samples' business), have none inside.
    #[test]
    fn quadratic_peak_finds_an_interior_peak() {
        let grid_max = |e: &dyn Fn([f64; 3]) -> f64| {
            barycentric_grid(200).fold((0.0, [0.0; 3]), |best: (f64, [f64; 3]), l| {
                if e(l).abs() > best.0 {
                    (e(l).abs(), l)
                } else {
                    best
                }
            })
        };
        for (a, b, c, inside) in [
            (1.0, 0.8, 0.9, true),
            (2.0, 2.0, 1.5, true),
            (1.0, -1.0, 0.5, false),
            (0.0, 1.0, 0.0, false),
            (-1.0, -0.9, -1.1, true),
        ] {
            let e = |l: [f64; 3]| a * l[0] * l[1] + b * l[1] * l[2] + c * l[2] * l[0];
            let s = [
                e(TRIANGLE_SAMPLES[1]),
                e(TRIANGLE_SAMPLES[2]),
                e(TRIANGLE_SAMPLES[3]),
            ];
            let (grid, at) = grid_max(&e);
            match quadratic_peak(s) {
                Some((found, l)) => {
                    assert!(inside, "{a} {b} {c}: no interior peak expected, got {l:?}");
                    assert!(
                        (found - grid).abs() <= 1e-4 * grid,
                        "{a} {b} {c}: {found} vs {grid}"
                    );
                    assert!((e(l).abs() - found).abs() < 1e-12);
                }
                None => assert!(!inside && at.contains(&0.0), "{a} {b} {c}: peak at {at:?}"),
            }
        }
    }

    /// A sphere of radius 10 and, near its equator where (u, v) is nearly isometric, an acute
    /// (u, v) triangle `scale` across whose circumcentre the fixed samples miss by 6% on a
    /// paraboloid.
    fn off_centre_triangle(scale: f64) -> (Surface, [DVec2; 3]) {
        let sphere = Surface::Sphere {
            frame: crate::geom::Frame::WORLD,
            radius: 10.0,
        };
        let q = [
            DVec2::new(0.0106, 0.637),
            DVec2::new(0.96, -0.483),
            DVec2::new(-0.491, -0.0723),
        ]
        .map(|x| x * scale);
        (sphere, q)
    }

    /// On a sphere, a triangle whose circumcentre is far from its centroid and inside it: the
    /// fixed samples (inner and edge) find under 0.97 of the deviation measured on a dense
    /// grid, `triangle_worst` with the edge samples all of it.
    #[test]
    fn triangle_worst_finds_the_peak_off_the_samples() {
        let (sphere, q) = off_centre_triangle(0.2);
        let p = q.map(|uv| sphere.point(uv.x, uv.y));
        let grid = barycentric_grid(60)
            .map(|w| {
                let x = p[0] * w[0] + p[1] * w[1] + p[2] * w[2];
                let uv = q[0] * w[0] + q[1] * w[1] + q[2] * w[2];
                deviation(&sphere, x, uv)
            })
            .fold(0.0, f64::max);
        let edges = (0..3)
            .map(|k| edge_worst(&sphere, [p[k], p[(k + 1) % 3]], [q[k], q[(k + 1) % 3]]).0)
            .fold(0.0, f64::max);
        let fixed = TRIANGLE_SAMPLES
            .iter()
            .map(|w| {
                deviation(
                    &sphere,
                    p[0] * w[0] + p[1] * w[1] + p[2] * w[2],
                    q[0] * w[0] + q[1] * w[1] + q[2] * w[2],
                )
            })
            .fold(edges, f64::max);
        let found = triangle_worst(&sphere, p, q).0.max(edges);
        assert!(fixed < 0.97 * grid, "fixed samples {fixed} of {grid}");
        assert!(found >= 0.995 * grid, "{found} of {grid}");
    }

    /// The cheap figure refinement takes first: where a triangle's deviation is well within
    /// `enough` it answers within 1% of the measured worst (the samples' bound, the peak
    /// between them predicted) and within `enough`; where it is not, the measured worst
    /// itself. The off-centre triangle, and that triangle grown fivefold (deviation 25
    /// times).
    #[test]
    fn triangle_worst_above_bounds_what_it_does_not_measure() {
        let mut branches = [false; 2];
        for scale in [0.02, 0.1] {
            let (sphere, q) = off_centre_triangle(scale);
            let p = q.map(|uv| sphere.point(uv.x, uv.y));
            let measured = triangle_worst(&sphere, p, q).0;
            let enough = 0.01;
            let (answer, _) = triangle_worst_above(&sphere, p, q, enough);
            if measured < 0.5 * enough {
                assert!(answer <= enough, "{answer} for {measured}");
                assert!(
                    (answer - measured).abs() < 0.01 * measured,
                    "{answer} for {measured}"
                );
                branches[0] = true;
            } else {
                assert_eq!(answer, measured, "scale {scale}");
                branches[1] = true;
            }
        }
        assert_eq!(branches, [true, true], "both cases met");
    }

    /// The size test on spheres at a 0.01 target: a triangle of 0.004 on a sphere of radius 1
    /// departs at most 2.7e-6 (within, whatever its samples would say); on one of radius
    /// 1e-4 (curvature 1e4) it may depart 0.027, so it is measured; one of 0.006 is over half
    /// the target and always measured.
    #[test]
    fn small_triangles_are_within_by_size_unless_sharply_curved() {
        use crate::geom::Frame;
        let sphere = |radius| Surface::Sphere {
            frame: Frame::WORLD,
            radius,
        };
        let uc = DVec2::new(0.3, 0.2);
        assert!(within_by_size(&sphere(1.0), uc, 0.004, 0.01));
        assert!(!within_by_size(&sphere(1e-4), uc, 0.004, 0.01));
        assert!(!within_by_size(&sphere(1.0), uc, 0.006, 0.01));
    }

    /// On a cylinder the samples are held to 0.98 of the tolerance, or to what its boundary
    /// chords deviate already when that is more (never over the tolerance); on a sphere to
    /// 0.95 whatever the boundary. A circle of n chords deviates R (1 - cos(pi / n)).
    #[test]
    fn samples_are_held_no_tighter_than_the_boundary_on_exact_faces() {
        use crate::geom::Frame;
        let cylinder = Surface::Cylinder {
            frame: Frame::WORLD,
            radius: 152.4,
        };
        let sphere = Surface::Sphere {
            frame: Frame::WORLD,
            radius: 152.4,
        };
        let n = 277;
        let uv: Vec<DVec2> = (0..=n)
            .map(|i| DVec2::new(std::f64::consts::TAU * i as f64 / n as f64, 0.0))
            .collect();
        let points: Vec<DVec3> = uv.iter().map(|q| cylinder.point(q.x, q.y)).collect();
        let deviation =
            boundary_deviation(&cylinder, &points, &uv, (0..n as u32).map(|i| (i, i + 1)));
        let exact = 152.4 * (1.0 - (std::f64::consts::PI / n as f64).cos());
        assert!(
            (deviation - exact).abs() < 1e-9 * exact,
            "{deviation} vs {exact}"
        );
        assert!(deviation > 0.0098 && deviation < 0.0099);
        assert_eq!(sample_target(&cylinder, 0.01, || deviation), deviation);
        assert_eq!(
            sample_target(&cylinder, 0.01, || 0.005),
            0.01 * EXACT_MARGIN
        );
        assert_eq!(sample_target(&cylinder, 0.01, || 0.02), 0.01);
        assert_eq!(
            sample_target(&sphere, 0.01, || deviation),
            0.01 * SAMPLE_MARGIN
        );
    }

    /// A face large enough to be judged on all cores asks for the very nodes, in the same
    /// order, and records the same clean triangles and edges, on one thread and on two: a
    /// 40 x 40 grid (3,042 triangles) on a cylinder of radius 2, coarse enough to miss.
    #[test]
    fn out_of_tolerance_is_the_same_on_any_thread_count() {
        use crate::geom::Frame;
        use crate::mesh::delaunay::{PlaneMap, triangulate};
        let surface = Surface::Cylinder {
            frame: Frame::WORLD,
            radius: 2.0,
        };
        let uv: Vec<DVec2> = (0..40)
            .flat_map(|i| {
                (0..40)
                    .map(move |j| DVec2::new(0.04 * i as f64 + 0.002 * j as f64, 0.05 * j as f64))
            })
            .collect();
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: glam::DMat2::IDENTITY,
        };
        let mesh = triangulate(&uv, &[], &[], &map).unwrap();
        assert!(mesh.tri.len() >= PARALLEL_TRIANGLES);
        let points: Vec<DVec3> = uv.iter().map(|q| surface.point(q.x, q.y)).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut clean = Clean::default();
                let asked =
                    out_of_tolerance(&mesh, &points, &surface, (4e-4, 3.8e-4), 0.3, &mut clean);
                let tris: Vec<_> = (clean.judged.iter().zip(&clean.triangle))
                    .filter(|(_, d)| **d != NOT_CLEAN)
                    .map(|(k, d)| (*k, d.to_bits()))
                    .collect();
                let edges: Vec<_> = (clean.judged.iter().zip(&clean.edges))
                    .map(|(k, d)| (*k, d.map(f64::to_bits)))
                    .collect();
                (asked, tris, edges)
            })
        };
        let one = run(1);
        assert!(
            !one.0.is_empty() && !one.1.is_empty(),
            "some asked, some clean"
        );
        assert_eq!(one, run(2));
    }

    /// A round that skips what the last round found clean asks for exactly the nodes a round
    /// measuring everything asks for, and the chord error it recorded is the one measured
    /// afresh: a grid on a cylinder of radius 2, fine then coarse across it (a 0.01
    /// tolerance), then the same mesh with half its first requests inserted (as refinement
    /// inserts them: the slots the insertions left alone keep what was recorded).
    #[test]
    fn clean_rounds_ask_what_full_rounds_ask() {
        use crate::geom::Frame;
        use crate::mesh::delaunay::{PlaneMap, triangulate};
        let surface = Surface::Cylinder {
            frame: Frame::WORLD,
            radius: 2.0,
        };
        let mut uv = Vec::new();
        // Fine columns (chord sagitta 6e-4, clean) then coarse ones (0.04, asked).
        for u in [0.0, 0.05, 0.1, 0.15, 0.2, 0.5, 0.8, 1.1] {
            for j in 0..=4 {
                uv.push(DVec2::new(u, 0.5 * j as f64));
            }
        }
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: glam::DMat2::IDENTITY,
        };
        let mesh_of = |uv: &[DVec2]| {
            let mesh = triangulate(uv, &[], &[], &map).unwrap();
            let points: Vec<DVec3> = uv.iter().map(|q| surface.point(q.x, q.y)).collect();
            (mesh, points)
        };
        // Held to 0.98 of the 0.01 tolerance, as a cylinder's samples are.
        let ask = |(mesh, points): &(TriMesh, Vec<DVec3>), clean: &mut Clean| {
            out_of_tolerance(mesh, points, &surface, (0.01, 0.0098), f64::INFINITY, clean)
        };
        let mut clean = Clean::default();
        let (mut mesh, mut points) = mesh_of(&uv);
        let first = ask(&(mesh.clone(), points.clone()), &mut clean);
        assert!(!first.is_empty() && clean.recorded(&mesh).0 > 0);
        let mut hint = 0;
        let iso = |_: DVec2| glam::DMat2::IDENTITY;
        let tensor = crate::mesh::delaunay::FlipTensor::Barycentre;
        for &(q, _) in first.iter().take(first.len() / 2) {
            crate::mesh::insertion::insert(&mut mesh, q, &mut hint, &iso, tensor).unwrap();
            points.push(surface.point(q.x, q.y));
        }
        let kept = clean.recorded(&mesh);
        assert!(
            kept.0 > 0 && kept.1 > 0,
            "some triangles and edges untouched: {kept:?}"
        );
        let refined = (mesh, points);
        let with_clean = ask(&refined, &mut clean);
        let full = ask(&refined, &mut Clean::default());
        assert_eq!(with_clean, full);
        // The chord error taken from what the rounds measured is the one measured afresh.
        let (mesh, points) = &refined;
        let measured = chord_error(mesh, points, &surface, None);
        let reused = chord_error(mesh, points, &surface, Some(&clean));
        assert!(measured > 0.0098 && (reused - measured).abs() <= 1e-12 * measured);
    }
}
