//! Edge packing (paper Section 3.1 step 2, Section 5): bubbles on a model edge between its
//! two fixed end bubbles, sized by the metric of every face that uses the edge (the finest
//! wins), brought to the equilibrium of the proximity force (eq. 14) with the stable distance
//! of eq. 16: by default solved directly ([`EdgeRelaxation::Respacing`]: in one dimension it
//! is every spring at one ratio l / l0), or by the paper's damped motion of eq. 18.
//!
//! Contract: `pack_edge` returns the curve parameters of the edge's nodes in the edge's own
//! direction, first and last at the edge's end vertices, strictly monotone; the same list
//! serves every face of the edge, so faces meet on the very same nodes. It never fails: an
//! edge too short for a bubble gets its two end nodes only.

use super::bubble::{Rk4Scratch, force, radius_along, rk4_step};
use crate::geom::{Curve, Surface};
use crate::metric::FaceMetric;
use crate::model::{Coedge, CoedgeKind, EdgeId, FaceId, Model};
use glam::{DMat3, DVec3};

/// One face's use of the edge: its metric, its surface and the coedge (for (u, v) hints).
pub struct EdgeUse<'a> {
    /// The face's metric.
    pub metric: &'a FaceMetric,
    /// The face's surface.
    pub surface: &'a Surface,
    /// The face's use of the edge.
    pub coedge: &'a Coedge,
}

/// Packed nodes of one edge.
#[derive(Debug, Clone)]
pub struct EdgeNodes {
    /// Which edge.
    pub edge: EdgeId,
    /// Curve parameters from the edge's start to its end.
    pub t: Vec<f64>,
    /// Relaxation iterations run.
    pub iterations: usize,
    /// Bubbles added and removed by population control.
    pub added: usize,
    /// Bubbles removed by population control.
    pub removed: usize,
    /// Nodes that are model vertices of other edges (touching loops, `mesh::pins`): their
    /// curve parameters (exactly as in `t`) and vertices.
    pub pins: Vec<(f64, crate::model::VertexId)>,
}

impl EdgeNodes {
    /// The edge's ends only (an edge left unpacked when meshing stopped early).
    pub fn unpacked(model: &Model, edge: EdgeId) -> EdgeNodes {
        let e = &model.edges[edge.index()];
        EdgeNodes {
            edge,
            t: vec![e.t_start, e.t_end],
            iterations: 0,
            added: 0,
            removed: 0,
            pins: vec![],
        }
    }
}

/// Options of edge packing. Defaults in `DEFAULT`.
#[derive(Debug, Clone, Copy)]
pub struct EdgePacking {
    /// Largest number of relaxation iterations per round (the initial placement at equal
    /// metric arc length is already the 1D equilibrium up to sampling). Default: 40.
    pub max_iterations: usize,
    /// Stop when no bubble moves more than this fraction of its stable distance in one
    /// iteration. Default: 1e-3.
    pub tolerance: f64,
    /// Damping ratio of each spring (1 = critical). Default: 0.7.
    pub damping: f64,
    /// Chord tolerance (mm) that also bounds the spacing by the curve's own curvature
    /// (eq. 11); 0 leaves the faces' metrics alone. Default: 0.
    pub chord: f64,
    /// Largest angle (radians) the curve's tangent turns over one element. Default: infinity.
    pub angle: f64,
    /// How the bubbles reach their equilibrium. Default: [`EdgeRelaxation::Respacing`].
    pub relaxation: EdgeRelaxation,
}

/// How an edge's bubbles reach their packing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeRelaxation {
    /// The chain's equilibrium solved directly: the nodes re-spaced at equal steps of the
    /// summed l / l0 of their springs until every spring has the same ratio, where eq. 14's
    /// forces balance up to the count's rounding (see `respace`).
    Respacing,
    /// The paper's damped motion (eq. 18, RK4), spring by spring.
    Dynamics,
}

impl EdgePacking {
    /// Defaults, each documented on its field.
    pub const DEFAULT: EdgePacking = EdgePacking {
        max_iterations: 40,
        tolerance: 1e-3,
        damping: 0.7,
        chord: 0.0,
        angle: f64::INFINITY,
        relaxation: EdgeRelaxation::Respacing,
    };
}

/// Every face coedge (in a loop or an inside curve) that uses an edge, per edge: one pass
/// over the model.
pub fn edge_uses(model: &Model) -> Vec<Vec<(FaceId, &Coedge)>> {
    let mut out = vec![Vec::new(); model.edges.len()];
    for (fi, f) in model.faces.iter().enumerate() {
        let coedges = f
            .loops
            .iter()
            .flat_map(|l| &l.coedges)
            .chain(&f.inside_curves);
        for c in coedges {
            if let CoedgeKind::Edge { edge, .. } = c.kind {
                out[edge.index()].push((FaceId(fi as u32), c));
            }
        }
    }
    out
}

/// The uses of one edge with their faces' metrics (`metrics[f]` is face f's), from
/// [`edge_uses`].
pub fn uses_with_metrics<'a>(
    model: &'a Model,
    metrics: &'a [FaceMetric],
    uses: &[(FaceId, &'a Coedge)],
) -> Vec<EdgeUse<'a>> {
    uses.iter()
        .map(|(f, c)| EdgeUse {
            metric: &metrics[f.index()],
            surface: model.surface(&model.faces[f.index()]),
            coedge: c,
        })
        .collect()
}

/// The uses of `edge` with their faces' metrics (`metrics[f]` is face f's).
pub fn uses_of<'a>(model: &'a Model, metrics: &'a [FaceMetric], edge: EdgeId) -> Vec<EdgeUse<'a>> {
    let all = edge_uses(model);
    uses_with_metrics(model, metrics, &all[edge.index()])
}

/// The sizing along one edge, sampled once: at each sample parameter the ellipsoid of every
/// face that uses the edge (linearly interpolated in between, which keeps it positive
/// definite) and the curve's own chord radius. Packing then needs no surface projection.
pub struct EdgeField {
    ts: Vec<f64>,
    /// Per sample, per use: M_xyz.
    m: Vec<Vec<DMat3>>,
    /// Per sample: radius allowed by the curve's own bend (infinite when straight or off).
    curve_r: Vec<f64>,
    /// Fallback radius where no face gives one (half the parameter speed).
    fallback: Vec<f64>,
    /// Largest distance between the curve and the faces' surfaces at the samples: the
    /// file's own gap, which the faces' chord measure adds to the chord's.
    pub max_gap: f64,
}

impl EdgeField {
    /// The finest metric of the edge's faces, sampled at `ts`, with the chord and angle bounds.
    pub fn new(curve: &Curve, uses: &[EdgeUse], chord: f64, angle: f64, ts: &[f64]) -> EdgeField {
        let mut m = Vec::with_capacity(ts.len());
        let mut curve_r = Vec::with_capacity(ts.len());
        let mut fallback = Vec::with_capacity(ts.len());
        let mut max_gap: f64 = 0.0;
        // The file's gap where the reader projected the curve onto each face: the coedge's
        // own samples, exact foot points.
        for u in uses {
            for (t, q) in u.coedge.t.iter().zip(&u.coedge.uv) {
                max_gap = max_gap.max(curve.point(*t).distance(u.surface.point(q.x, q.y)));
            }
        }
        for &t in ts {
            // The ellipsoid restricted to the tangent plane (no normal axis): a chord of a
            // curved edge leaves the tangent plane by half its turning angle, and eq. 12's
            // normal axis min(d1, d2) would then shrink its stable distance by up to the
            // anisotropy d1/d2 (a 24 m circle on a cylinder got 40x its nodes). Faces pack
            // in the tangent plane too (`mesh::faces`).
            m.push(
                uses.iter()
                    .map(|u| {
                        // Where on the face, for its metric: between the reader's samples,
                        // whose (u, v) polygon maps within 1/200 of a chord of the curve. A
                        // projection per sample and face was a quarter of meshing
                        // tough2nd_sw2016 and changed the sizes by nothing that shows.
                        let uv = u.coedge.uv_between_samples(t);
                        let pm = u.metric.at(u.surface, uv);
                        let n = pm.dir[0].cross(pm.dir[1]);
                        let k = u.metric.boundary_stretch;
                        crate::metric::tensor::from_diameters3(
                            [k * pm.d[0], k * pm.d[1], f64::INFINITY],
                            [pm.dir[0], pm.dir[1], n],
                        )
                    })
                    .collect(),
            );
            let [_, d1, d2] = curve.eval2(t);
            let speed = d1.length();
            let mut r = f64::INFINITY;
            if speed > 0.0 {
                // The curve's own bend (eq. 11 with its radius of curvature): a trimming
                // curve on a plane is curved where the plane's metric is not.
                let kappa = d1.cross(d2).length() / (speed * speed * speed);
                if kappa > 0.0 {
                    let rho = 1.0 / kappa;
                    if chord > 0.0 {
                        r = if rho > chord {
                            (2.0 * chord * rho - chord * chord).sqrt()
                        } else {
                            rho
                        };
                    }
                    r = r.min(0.4 * crate::metric::sizing::angle_size(rho, angle));
                }
            }
            curve_r.push(r);
            fallback.push(0.5 * speed.max(1e-12));
        }
        EdgeField {
            ts: ts.to_vec(),
            m,
            curve_r,
            fallback,
            max_gap,
        }
    }

    /// The bubble radius (centre to boundary) at curve parameter `t` along 3D direction
    /// `dir`: the smallest over the faces (the finest metric wins) and the curve's bend.
    pub fn radius(&self, t: f64, dir: DVec3) -> f64 {
        self.radius_at(self.locate(t), dir)
    }

    /// Where `t` lies among the samples: the sample interval's end index and the fraction
    /// along it (found once per bubble where several radii are asked there).
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.ts.len();
        let increasing = self.ts[n - 1] >= self.ts[0];
        let k = if increasing {
            self.ts.partition_point(|x| *x < t)
        } else {
            self.ts.partition_point(|x| *x > t)
        }
        .clamp(1, n - 1);
        let (a, b) = (self.ts[k - 1], self.ts[k]);
        let f = if b != a {
            ((t - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (k, f)
    }

    /// [`Self::radius`] at a place [`Self::locate`] found.
    pub fn radius_at(&self, (k, f): (usize, f64), dir: DVec3) -> f64 {
        let mut r = self.curve_r[k - 1] * (1.0 - f) + self.curve_r[k] * f;
        if !r.is_finite() {
            r = self.curve_r[k - 1].min(self.curve_r[k]);
        }
        for (ma, mb) in self.m[k - 1].iter().zip(&self.m[k]) {
            r = r.min(radius_along(&(*ma * (1.0 - f) + *mb * f), dir));
        }
        if r.is_finite() {
            r
        } else {
            self.fallback[k - 1] * (1.0 - f) + self.fallback[k] * f
        }
    }
}

/// Packs one edge; see the module contract.
/// `pins` (from `mesh::pins::touch_pins`) become nodes before chord control.
pub fn pack_edge(
    model: &Model,
    edge: EdgeId,
    uses: &[EdgeUse],
    opts: &EdgePacking,
    pins: &[(f64, crate::model::VertexId)],
) -> EdgeNodes {
    let chord = opts.chord;
    let e = &model.edges[edge.index()];
    let curve = &model.curves[e.curve.index()];
    let (t0, t1) = (e.t_start, e.t_end);
    // Metric arc length on a fine sampling: bubbles are placed at equal metric spacing.
    let n = (curve.sample_count(t0, t1) * 4).clamp(16, 4000);
    let ts: Vec<f64> = (0..=n)
        .map(|i| t0 + (t1 - t0) * i as f64 / n as f64)
        .collect();
    let field = EdgeField::new(curve, uses, chord, opts.angle, &ts);
    let mut s = vec![0.0; ts.len()];
    for i in 1..ts.len() {
        let (a, b) = (curve.point(ts[i - 1]), curve.point(ts[i]));
        let d = b - a;
        let len = d.length();
        let r = if len > 0.0 {
            field.radius(0.5 * (ts[i - 1] + ts[i]), d / len)
        } else {
            1.0
        };
        s[i] = s[i - 1] + if len > 0.0 { len / (2.0 * r) } else { 0.0 };
    }
    let total = *s.last().unwrap();
    // Bounded whatever the metric says (a NaN or absurd size gives few nodes, which chord
    // control then refines). Rounded to the nearest count, so spacings may run up to 1.5
    // diameters on a short edge, which the face rule's margin absorbs; where every face
    // stretched its sizes to eq. 11's own (`FaceMetric::boundary_stretch`) that margin is
    // gone, and rounding down would leave chords over the tolerance that chord control then
    // halves (nist_ctc04_rd's 12.5 mm half circles: 4 segments, split to 8): rounded up.
    let stretched = !uses.is_empty() && uses.iter().all(|u| u.metric.boundary_stretch > 1.0);
    let count = if total.is_finite() {
        let n = if stretched {
            total.ceil()
        } else {
            total.round()
        };
        (n as usize).clamp(1, 4095)
    } else {
        1
    };
    let at_s = |x: f64| -> f64 {
        let k = s.partition_point(|v| *v < x).clamp(1, s.len() - 1);
        let (a, b) = (s[k - 1], s[k]);
        let f = if b > a { (x - a) / (b - a) } else { 0.0 };
        ts[k - 1] + (ts[k] - ts[k - 1]) * f
    };
    let mut t: Vec<f64> = (0..=count)
        .map(|k| at_s(total * k as f64 / count as f64))
        .collect();
    t[0] = t0;
    t[count] = t1;
    let mut result = EdgeNodes {
        edge,
        t: vec![],
        iterations: 0,
        added: 0,
        removed: 0,
        pins: pins.to_vec(),
    };
    for _round in 0..3 {
        result.iterations += match opts.relaxation {
            EdgeRelaxation::Respacing => respace(curve, &field, &mut t, opts),
            EdgeRelaxation::Dynamics => relax(curve, &field, &mut t, opts),
        };
        if !control_population(curve, &field, &mut t, &mut result) {
            break;
        }
    }
    result.removed += crate::mesh::pins::insert_pins(&mut t, pins);
    if opts.chord > 0.0 {
        // Within the tolerance less the file's curve-to-surface gap (up to half of it), so
        // the chords meet the tolerance against the surfaces too.
        let target = opts.chord - field.max_gap.min(0.5 * opts.chord);
        result.added += refine_chords(curve, &mut t, target);
        // The faces measure a chord's middle against their surfaces (where a curve runs
        // along a surface's parameter boundary the two measures differ a little): split
        // what they would find over the tolerance.
        result.added += refine_against_surfaces(curve, uses, &mut t, opts.chord);
        // No node within a hundredth of the tolerance of its neighbour (a bubble pushed
        // against a pole, where the metric vanishes): it would only make a degenerate
        // triangle in every face of the edge.
        let min_gap = 0.01 * opts.chord;
        let end = curve.point(t[t.len() - 1]);
        let mut kept = vec![t[0]];
        let mut last = curve.point(t[0]);
        for &x in &t[1..t.len() - 1] {
            let p = curve.point(x);
            let pinned = pins.iter().any(|q| q.0 == x);
            if pinned || (p.distance(last) >= min_gap && p.distance(end) >= min_gap) {
                kept.push(x);
                last = p;
            } else {
                result.removed += 1;
            }
        }
        kept.push(t[t.len() - 1]);
        t = kept;
    }
    result.t = t;
    result
}

/// Chord control on an edge: splits (at the parameter midpoint) every interval whose curve
/// strays more than `tolerance` from its chord, sampled at the interval's quarter points, so
/// the boundary of every face meets the tolerance whatever the packing's spacing (population
/// control tolerates gaps up to 1.5 stable distances). Returns the nodes added.
pub fn refine_chords(curve: &Curve, t: &mut Vec<f64>, tolerance: f64) -> usize {
    let span = (t[t.len() - 1] - t[0]).abs();
    let mut added = 0;
    let mut k = 0;
    while k + 1 < t.len() && t.len() < 1 << 20 {
        let (a, b) = (t[k], t[k + 1]);
        let (pa, pb) = (curve.point(a), curve.point(b));
        let worst = [0.25, 0.5, 0.75]
            .iter()
            .map(|f| crate::geom::point_segment_distance(curve.point(a + (b - a) * f), pa, pb))
            .fold(0.0, f64::max);
        if worst > tolerance && (b - a).abs() > 1e-12 * span {
            t.insert(k + 1, 0.5 * (a + b));
            added += 1;
        } else {
            k += 1;
        }
    }
    added
}

/// Splits (at the parameter midpoint) every interval whose chord's middle lies farther than
/// `tolerance` from one of the edge's face surfaces, the measure the face stage reports.
/// Returns the nodes added.
fn refine_against_surfaces(
    curve: &Curve,
    uses: &[EdgeUse],
    t: &mut Vec<f64>,
    tolerance: f64,
) -> usize {
    let span = (t[t.len() - 1] - t[0]).abs();
    let mut added = 0;
    let mut k = 0;
    while k + 1 < t.len() && added < 4096 {
        let (a, b) = (t[k], t[k + 1]);
        let (pa, pb) = (curve.point(a), curve.point(b));
        let tm = 0.5 * (a + b);
        // At the chord's quarter points and middle (as the faces measure it), and only where
        // the measure is sound: the curve's own point there projects close to the surface (a
        // pcurve far off its edge gives hints that find a wrong foot point).
        // Where the edge stands off a face (the file's gap), the face measures the chord
        // between its ends' foot points on the surface (`tessellate::fixed_on_surface`):
        // so is it here, so the surface between two nodes is within the tolerance too
        // (t106blade_ansa: nodes spaced for an edge 0.73 mm off a blade's rounded side).
        let over = pa.distance(pb) >= 0.05 * tolerance
            && uses.iter().any(|u| {
                let foot = |x: f64, p: DVec3| {
                    let q = u.coedge.uv_at(curve, u.surface, x);
                    let s = u.surface.point(q.x, q.y);
                    if s.distance(p) > 1e-3 * tolerance && !u.surface.outside_range(q) {
                        s
                    } else {
                        p
                    }
                };
                let (fa, fb) = (foot(a, pa), foot(b, pb));
                [0.25, 0.5, 0.75].iter().any(|&f| {
                    let tf = a + (b - a) * f;
                    let hint = u.coedge.uv_at(curve, u.surface, tf);
                    let deviation = |p| crate::mesh::refine::deviation(u.surface, p, hint);
                    (deviation(pa.lerp(pb, f)) > tolerance
                        && deviation(curve.point(tf)) <= 0.5 * tolerance)
                        || ((fa != pa || fb != pb) && deviation(fa.lerp(fb, f)) > tolerance)
                })
            });
        if over && (b - a).abs() > 1e-9 * span {
            t.insert(k + 1, tm);
            added += 1;
        } else {
            k += 1;
        }
    }
    added
}

/// Re-spaces the interior bubbles of `t` (the ends are fixed) until every spring between
/// neighbours has the same ratio w = l / l0 of its length to its stable distance (eq. 16),
/// or no bubble would move more than `opts.tolerance` of its spacing; keeps their order.
/// Returns the iterations run.
///
/// Why: on a curve the packing's forces act along one line, and a chain whose springs all
/// stand at one ratio is the minimum of sum w^2 for its metric length (Cauchy-Schwarz). With
/// as many bubbles as the metric length rounds to, that ratio is within half a bubble's share
/// of 1, where eq. 14's force vanishes. Dynamics (eq. 18) carries a change along the chain
/// one spring per step, so a long edge needs steps in proportion to its bubbles squared: of
/// mve100_sw2012's edges, those of about 2,000 bubbles ran all 3 x 40 RK4 steps unsettled.
/// Here every step moves all bubbles at once: each lands where the summed w reaches its
/// share, linear within the spring it falls in; each step costs one curve point per bubble
/// against the four force sums of an RK4 step.
fn respace(curve: &Curve, field: &EdgeField, t: &mut [f64], opts: &EdgePacking) -> usize {
    let m = t.len();
    if m <= 2 {
        return 0;
    }
    let mut p: Vec<DVec3> = Vec::with_capacity(m);
    let mut at: Vec<(usize, f64)> = Vec::with_capacity(m);
    let mut summed = vec![0.0; m];
    let mut next = t.to_vec();
    let mut iterations = 0;
    // The step taken towards the re-spaced places: whole at first, halved whenever the
    // largest move fails to shrink by a tenth. The field is interpolated between samples
    // about two per bubble apart on a long edge, and a whole step then swings about the
    // equilibrium by a percent of a spacing (mve100_sw2012).
    const MIN_STEP: f64 = 1.0 / 16.0;
    let mut step = 1.0;
    let mut last_moved = f64::INFINITY;
    for _ in 0..opts.max_iterations {
        p.clear();
        at.clear();
        for &x in t.iter() {
            p.push(curve.point(x));
            at.push(field.locate(x));
        }
        for g in 0..m - 1 {
            // A spring of no length, or of no finite positive ratio, adds nothing.
            let w = spring_ratio(field, (p[g], at[g]), (p[g + 1], at[g + 1]))
                .filter(|w| *w > 0.0 && w.is_finite())
                .unwrap_or(0.0);
            summed[g + 1] = summed[g] + w;
        }
        let total = summed[m - 1];
        if !(total > 0.0 && total.is_finite()) {
            break;
        }
        iterations += 1;
        let mut g = 0;
        let mut moved: f64 = 0.0;
        for k in 1..m - 1 {
            let share = total * k as f64 / (m - 1) as f64;
            while summed[g + 1] < share {
                g += 1;
            }
            let w = summed[g + 1] - summed[g];
            let f = if w > 0.0 {
                ((share - summed[g]) / w).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let target = t[g] + (t[g + 1] - t[g]) * f;
            next[k] = t[k] + step * (target - t[k]);
            // Against the bubble's own spacing (its stable distance in the parameter): a
            // curve's parameter can run 70 times faster in one place than on average.
            let local = 0.5 * (t[k + 1] - t[k - 1]).abs();
            if local > 0.0 {
                moved = moved.max((target - t[k]).abs() / local);
            }
        }
        // Settled: left as they are, not moved by less than the tolerance (a circle's even
        // spacing would take the ripple of the field's interpolation, and a disc its fan).
        if moved < opts.tolerance {
            break;
        }
        // Strictly between its neighbours, as the contract asks (a share that lands on an
        // old node exactly can repeat it where a spring had no length).
        if next
            .windows(2)
            .all(|w| (w[1] - w[0]) * (t[m - 1] - t[0]) > 0.0)
        {
            t[1..m - 1].copy_from_slice(&next[1..m - 1]);
        } else {
            break;
        }
        if moved > 0.9 * last_moved {
            if step <= MIN_STEP {
                // As near as this field's interpolation lets it come.
                break;
            }
            step = (0.5 * step).max(MIN_STEP);
        }
        last_moved = moved;
    }
    iterations
}

/// Moves the interior bubbles of `t` (the ends are fixed) by eq. 14 forces between
/// neighbours, eq. 18 with RK4, until no bubble moves more than `opts.tolerance` of the mean
/// spacing in an iteration; keeps their order. Returns the iterations run.
fn relax(curve: &Curve, field: &EdgeField, t: &mut [f64], opts: &EdgePacking) -> usize {
    let m = t.len();
    if m <= 2 {
        return 0;
    }
    let (ta, tb) = (t[0], t[m - 1]);
    let mut x: Vec<f64> = t[1..m - 1].to_vec();
    let mut v = vec![0.0; x.len()];
    let mut scratch = Rk4Scratch::default();
    let c = 2.0 * opts.damping;
    let spacing = (tb - ta).abs() / (m - 1) as f64;
    let mut iterations = 0;
    // Per force sum: each bubble's point and tangent from one evaluation, and each spring's
    // force once for the two bubbles it joins (the same numbers, in the same order, as
    // evaluating them per bubble and per side: IEEE negation and addition are exact and
    // commutative, so the packing is bit for bit what it was at a third of the curve and
    // metric evaluations: pm2_cascade3's edge relaxation was 27% of its time).
    let mut all: Vec<f64> = Vec::with_capacity(m);
    let mut p: Vec<DVec3> = Vec::with_capacity(m);
    let mut d1: Vec<DVec3> = Vec::with_capacity(m);
    let mut at: Vec<(usize, f64)> = Vec::with_capacity(m);
    let mut spring: Vec<Option<(DVec3, f64)>> = Vec::with_capacity(m);
    for _ in 0..opts.max_iterations {
        let before = x.clone();
        rk4_step(&mut x, &mut v, 0.3, &mut scratch, |x, v, acc| {
            all.clear();
            all.push(ta);
            all.extend_from_slice(x);
            all.push(tb);
            p.clear();
            d1.clear();
            at.clear();
            for t in &all {
                let e = curve.eval2(*t);
                p.push(e[0]);
                d1.push(e[1]);
                at.push(field.locate(*t));
            }
            // Spring g joins bubbles g and g + 1: its vector from g to g + 1 and its force
            // (None where the two coincide).
            spring.clear();
            for g in 0..all.len() - 1 {
                let d = p[g + 1] - p[g];
                let l = d.length();
                if l <= 0.0 {
                    spring.push(None);
                    continue;
                }
                let u = d / l;
                let l0 = field.radius_at(at[g + 1], -u) + field.radius_at(at[g], u);
                // k0 = l0^2 gives every spring unit stiffness in parameter units (per unit
                // of l/l0), so one time step suits every scale.
                spring.push(Some((d, force(l, l0, l0 * l0) * l0 / l)));
            }
            for i in 0..x.len() {
                let k = i + 1;
                let speed2 = d1[k].length_squared().max(1e-300);
                let mut f_t = 0.0;
                // The tangential part, mapped to the parameter: F . C' / |C'|^2, from the
                // spring behind (pushing along g -> g + 1) and the one ahead (against it).
                if let Some((d, f)) = spring[k - 1] {
                    f_t += f * d.dot(d1[k]) / speed2;
                }
                if let Some((d, f)) = spring[k] {
                    f_t += f * (-d).dot(d1[k]) / speed2;
                }
                acc[i] = f_t - c * v[i];
            }
        });
        // No bubble may pass a neighbour or an end: one that would goes back to where it was
        // (the old positions are in order, so reverting always ends in order).
        let dir = (tb - ta).signum();
        loop {
            let mut reverted = false;
            for i in 0..x.len() {
                let a = if i == 0 { ta } else { x[i - 1] };
                let b = if i + 1 == x.len() { tb } else { x[i + 1] };
                let in_order = (x[i] - a) * dir > 0.0 && (b - x[i]) * dir > 0.0;
                if !in_order && x[i] != before[i] {
                    x[i] = before[i];
                    v[i] = 0.0;
                    reverted = true;
                }
            }
            if !reverted {
                break;
            }
        }
        iterations += 1;
        let moved = x
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if moved < opts.tolerance * spacing {
            break;
        }
    }
    t[1..m - 1].copy_from_slice(&x);
    iterations
}

/// l / l0 between the bubbles at parameters a and b.
fn gap_ratio(curve: &Curve, field: &EdgeField, a: f64, b: f64) -> f64 {
    let ends = |t: f64| (curve.point(t), field.locate(t));
    spring_ratio(field, ends(a), ends(b)).unwrap_or(0.0)
}

/// l / l0 of the spring between bubbles at points `pa`, `pb` with their places in the field
/// (`EdgeField::locate`): the chord over the two radii along it (eq. 16). None where the two
/// points coincide.
fn spring_ratio(
    field: &EdgeField,
    (pa, at_a): (DVec3, (usize, f64)),
    (pb, at_b): (DVec3, (usize, f64)),
) -> Option<f64> {
    let d = pb - pa;
    let l = d.length();
    if l <= 0.0 {
        return None;
    }
    let u = d / l;
    Some(l / (field.radius_at(at_a, u) + field.radius_at(at_b, -u)))
}

/// Population control: a gap much longer than its stable distance (w > 1.5, where the force
/// ends) gets a bubble at its middle; of a pair much closer (w < 0.5) the interior one goes.
/// Returns whether anything changed.
fn control_population(
    curve: &Curve,
    field: &EdgeField,
    t: &mut Vec<f64>,
    result: &mut EdgeNodes,
) -> bool {
    let mut changed = false;
    let mut k = 0;
    // Bounded work whatever the metric says: at most 4096 bubbles per edge, and no split of a
    // parameter gap that floating point can no longer halve.
    let span = (t[t.len() - 1] - t[0]).abs();
    while k + 1 < t.len() {
        if t.len() >= 4096 || (t[k + 1] - t[k]).abs() <= 1e-12 * span {
            k += 1;
            continue;
        }
        let ends = |t: f64| (curve.point(t), field.locate(t));
        if let Some(w) = spring_ratio(field, ends(t[k]), ends(t[k + 1])) {
            if w > 1.5 {
                // Split, and look at the left half again (halving until within reach).
                t.insert(k + 1, 0.5 * (t[k] + t[k + 1]));
                result.added += 1;
                changed = true;
                continue;
            } else if w < 0.5 && t.len() > 2 {
                let r = if k + 1 == t.len() - 1 { k } else { k + 1 };
                // Remove only if the gap it leaves is within reach, or a split would put the
                // bubble straight back (ping-pong where the metric changes fast, at poles).
                if r != 0 && gap_ratio(curve, field, t[r - 1], t[r + 1]) <= 1.5 {
                    t.remove(r);
                    result.removed += 1;
                    changed = true;
                    continue;
                }
            }
        }
        k += 1;
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::MetricOptions;

    fn pack_all(path: &str, tol: f64) -> (Model, Vec<EdgeNodes>) {
        let m = crate::io::read_model(std::path::Path::new(&format!(
            "{}/fixtures/{path}",
            env!("CARGO_MANIFEST_DIR")
        )))
        .unwrap();
        let opts = MetricOptions {
            tolerance: tol,
            ..MetricOptions::DEFAULT
        };
        let metrics: Vec<FaceMetric> = (0..m.faces.len())
            .map(|f| {
                let bounds = opts.bounds_for(&m, FaceId(f as u32), m.extent());
                FaceMetric::new(&m, FaceId(f as u32), &opts, bounds, None).unwrap()
            })
            .collect();
        let mut out = vec![];
        for e in 0..m.edges.len() {
            let id = EdgeId(e as u32);
            let uses = uses_of(&m, &metrics, id);
            out.push(pack_edge(&m, id, &uses, &EdgePacking::DEFAULT, &[]));
        }
        (m, out)
    }

    /// The plate's hole circles: bubbles at the cylinder's around-size (finer than the plane's
    /// D_max, so the cylinder wins), evenly spaced, ends fixed, order kept.
    #[test]
    fn circle_edges_take_the_finest_face_and_space_evenly() {
        let tol = 0.02;
        let (m, packed) = pack_all("holed_plate.step", tol);
        let mut circles = 0;
        for p in &packed {
            let e = &m.edges[p.edge.index()];
            let crate::geom::Curve::Circle { radius, .. } = &*m.curves[e.curve.index()] else {
                continue;
            };
            circles += 1;
            // The cylinder is developable: eq. 11 as printed (the edge rule) sizes it.
            let around = 2.0 * (2.0 * tol * radius - tol * tol).sqrt();
            let want = (std::f64::consts::TAU * radius / around).round() as usize;
            assert!(
                (p.t.len() as i64 - 1 - want as i64).abs() <= 1,
                "r {radius}: {} intervals, want {want}",
                p.t.len() - 1
            );
            assert_eq!((p.t[0], *p.t.last().unwrap()), (e.t_start, e.t_end));
            let gaps: Vec<f64> = p.t.windows(2).map(|w| w[1] - w[0]).collect();
            let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
            assert!(
                gaps.iter()
                    .all(|g| (g / mean - 1.0).abs() < 0.05 && g.signum() == mean.signum()),
                "{gaps:?}"
            );
        }
        assert_eq!(circles, 4);
    }

    /// Relaxation evens out a bad start: on a straight edge of uniform metric, bubbles pushed
    /// together at one end spread to equal spacing; population control then adds a bubble to
    /// a gap too long and removes one from a pair too close.
    #[test]
    fn relaxation_evens_spacing_and_population_control_adds_and_removes() {
        let (m, _) = pack_all("holed_plate.step", 0.05);
        let opts = MetricOptions {
            tolerance: 0.05,
            ..MetricOptions::DEFAULT
        };
        // Sizes of exactly D_max (not stretched along the boundary: the test sets the spacing).
        let metrics: Vec<FaceMetric> = (0..m.faces.len())
            .map(|f| {
                let mut fm =
                    FaceMetric::new(&m, FaceId(f as u32), &opts, opts.bounds(m.extent()), None)
                        .unwrap();
                fm.boundary_stretch = 1.0;
                fm
            })
            .collect();
        // The longest straight edge (60 mm: longer than 1.5 D_max, so a lone gap must split).
        let length = |e: usize| {
            let c = &m.curves[m.edges[e].curve.index()];
            c.point(m.edges[e].t_start)
                .distance(c.point(m.edges[e].t_end))
        };
        let line = (0..m.edges.len())
            .filter(|&e| {
                matches!(
                    &*m.curves[m.edges[e].curve.index()],
                    crate::geom::Curve::Line { .. }
                )
            })
            .max_by(|&a, &b| length(a).total_cmp(&length(b)))
            .unwrap();
        let id = EdgeId(line as u32);
        let uses = uses_of(&m, &metrics, id);
        let e = &m.edges[line];
        let curve = &m.curves[e.curve.index()];
        let (a, b) = (e.t_start, e.t_end);
        let len = curve.point(a).distance(curve.point(b));
        // A straight edge of length L with k interior bubbles: at equilibrium all gaps equal.
        let k = 3usize;
        let t = vec![
            a,
            a + 0.05 * (b - a),
            a + 0.1 * (b - a),
            a + 0.15 * (b - a),
            b,
        ];
        let ts: Vec<f64> = (0..=64).map(|i| a + (b - a) * i as f64 / 64.0).collect();
        let field = EdgeField::new(curve, &uses, 0.0, f64::INFINITY, &ts);
        // The outer gaps exceed the force's reach only if L / (k+1) > 1.5 l0; else all equal.
        let d = opts.bounds(m.extent()).1;
        assert!(
            len / (k + 1) as f64 <= 1.5 * d,
            "gaps within the force's reach"
        );
        let start = t.clone();
        for relaxation in [EdgeRelaxation::Respacing, EdgeRelaxation::Dynamics] {
            let mut t = start.clone();
            let opts = EdgePacking {
                relaxation,
                ..EdgePacking::DEFAULT
            };
            let iters = match relaxation {
                EdgeRelaxation::Respacing => respace(curve, &field, &mut t, &opts),
                EdgeRelaxation::Dynamics => relax(curve, &field, &mut t, &opts),
            };
            let gaps: Vec<f64> = t.windows(2).map(|w| (w[1] - w[0]) / (b - a)).collect();
            assert!(
                gaps.iter().all(|g| (g - 0.25).abs() < 0.02),
                "{relaxation:?}: {gaps:?} after {iters} iterations"
            );
        }
        // A long chain, crowded towards one end: re-spacing settles it in a few steps, where
        // dynamics moves a change one spring per step and is still uneven after its 40.
        let n = 60;
        let crowded: Vec<f64> = (0..=n)
            .map(|i| a + (b - a) * (i as f64 / n as f64).powi(2))
            .collect();
        let unevenness = |t: &[f64]| {
            t.windows(2)
                .map(|w| ((w[1] - w[0]) / (b - a) * n as f64 - 1.0).abs())
                .fold(0.0, f64::max)
        };
        let mut respaced = crowded.clone();
        let steps = respace(curve, &field, &mut respaced, &EdgePacking::DEFAULT);
        assert!(
            unevenness(&respaced) < 0.01 && steps <= 5,
            "{} after {steps} steps",
            unevenness(&respaced)
        );
        let mut moved = crowded.clone();
        relax(curve, &field, &mut moved, &EdgePacking::DEFAULT);
        assert!(unevenness(&moved) > 0.1, "{}", unevenness(&moved));
        // Population control on a deliberately bad set.
        let mut result = EdgeNodes {
            edge: id,
            t: vec![],
            iterations: 0,
            added: 0,
            removed: 0,
            pins: vec![],
        };
        let mut sparse = vec![a, b];
        assert!(len > 1.5 * d);
        assert!(control_population(curve, &field, &mut sparse, &mut result));
        // Split at midpoints until every gap is within the force's reach.
        assert!(sparse.len() >= 3, "the long gap got a bubble at its middle");
        for w in sparse.windows(2) {
            assert!(curve.point(w[0]).distance(curve.point(w[1])) <= 1.5 * d * (1.0 + 1e-9));
        }
        let q = |f: f64| a + f * (b - a);
        let mut crowded = vec![a, q(1e-3), q(0.25), q(0.5), q(0.75), b];
        control_population(curve, &field, &mut crowded, &mut result);
        assert_eq!(
            crowded,
            vec![a, q(0.25), q(0.5), q(0.75), b],
            "the bubble crowding an end goes"
        );
    }

    /// Every edge of every STEP fixture (seams, poles' neighbours, B-spline edges, synthetic
    /// cuts) packs with its ends fixed and its nodes strictly monotone. (The sphere's seam
    /// once made population control split and merge the same gap forever, where the metric
    /// changes fast at a pole.)
    #[test]
    fn every_fixture_edge_packs_monotone_with_fixed_ends() {
        for f in [
            "holed_plate.step",
            "sphere.step",
            "torus.step",
            "cone.step",
            "fillet_box.step",
            "lofted.step",
            "open_shell.step",
            "assembly.step",
        ] {
            let (m, packed) = pack_all(f, 0.05);
            for p in &packed {
                let e = &m.edges[p.edge.index()];
                assert_eq!((p.t[0], *p.t.last().unwrap()), (e.t_start, e.t_end), "{f}");
                let dir = (e.t_end - e.t_start).signum();
                assert!(
                    p.t.windows(2).all(|w| (w[1] - w[0]) * dir > 0.0),
                    "{f}: {:?}",
                    p.t
                );
                assert!(p.iterations <= 3 * EdgePacking::DEFAULT.max_iterations);
            }
        }
    }

    /// A straight edge between faces that do not curve across it is one segment: D_max is each
    /// face's own extent, which no edge of the face exceeds. Every edge keeps its vertices.
    #[test]
    fn line_edges_between_planes_are_one_segment() {
        let (m, packed) = pack_all("holed_plate.step", 0.05);
        let uses = edge_uses(&m);
        let mut lines = 0;
        for p in &packed {
            let e = &m.edges[p.edge.index()];
            if !matches!(&*m.curves[e.curve.index()], crate::geom::Curve::Line { .. }) {
                continue;
            }
            let c = &m.curves[e.curve.index()];
            let len = c.point(e.t_start).distance(c.point(e.t_end));
            let d_max = uses[p.edge.index()]
                .iter()
                .map(|(f, _)| m.face_diagonal(*f))
                .fold(f64::INFINITY, f64::min);
            assert!(len <= d_max);
            assert_eq!(p.t.len() - 1, 1, "line of {len} mm");
            lines += 1;
        }
        assert!(
            lines >= 12,
            "the plate's box has 12 straight edges, not {lines}"
        );
    }
}
