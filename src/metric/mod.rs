//! Metric tensor fields (paper Section 4): what size, shape and direction every bubble has.
//!
//! Pipeline per face: a sizing rule (curvature, isotropic curvature or a user field) gives
//! a tangent-plane metric at any (u, v) (eqs. 6, 11, 22); it is sampled on a background grid in
//! (u, v) as log M_uv, refined until interpolation reproduces the field, and graded so that
//! neighbouring sizes differ by at most `gradation` per element ([`FaceMetric`]). Evaluation
//! interpolates the log-metric and returns M_uv (eqs. 7-9) and the 3x3 ellipsoid tensor M_xyz
//! with the normal diameter min(d1, d2) (eq. 12).
//!
//! Conventions: a metric M has unit ball x^T M x = 1 of radius d/2 (eq. 4), so two bubbles of
//! diameter d touch at distance d; [`PointMetric::length`] measures a step in units of the
//! local diameter (1 = neighbouring bubble centres).

pub mod curvature;
pub mod sizing;
pub mod tensor;
pub mod user;

use crate::geom::Surface;
use crate::model::{FaceId, Model};
use glam::{DMat2, DMat3, DVec2, DVec3};
use serde::Serialize;
pub use sizing::ChordRule;
use tensor::{eigen2, from_diameters2, outer3};
pub use user::UserField;

/// How sizes are derived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MetricKind {
    /// Anisotropic: d1, d2 from the two principal radii (eqs. 6, 11, 12).
    Curvature,
    /// Isotropic: d1 = d2 = d3 from the smallest radius (eq. 22).
    Isotropic,
}

/// Metric length of a (u, v) step in bubble diameters under M_uv (unit ball = the bubble).
pub fn metric_length(m_uv: DMat2, d: DVec2) -> f64 {
    0.5 * d.dot(m_uv * d).max(0.0).sqrt()
}

/// The size field a run asks for: `--metric curvature|isotropic|FILE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldChoice {
    /// The anisotropic curvature field (the default).
    Curvature,
    /// The isotropic field of the smallest radius (eq. 22).
    Isotropic,
    /// A JSON file holding a user field (`docs/inputs.md`, "Metric fields").
    File(std::path::PathBuf),
}

impl std::str::FromStr for FieldChoice {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "curvature" => FieldChoice::Curvature,
            "isotropic" => FieldChoice::Isotropic,
            file => FieldChoice::File(file.into()),
        })
    }
}

impl FieldChoice {
    /// `opts` (validated) with this choice's sizing kind, and the user field it names, read
    /// and compiled; the error names the file.
    pub fn resolve(
        &self,
        opts: &MetricOptions,
    ) -> Result<(MetricOptions, Option<UserField>), String> {
        opts.validate()?;
        let kind = |kind| MetricOptions { kind, ..*opts };
        Ok(match self {
            FieldChoice::Curvature => (kind(MetricKind::Curvature), None),
            FieldChoice::Isotropic => (kind(MetricKind::Isotropic), None),
            FieldChoice::File(path) => {
                let file = path.display();
                let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
                let v: serde_json::Value =
                    serde_json::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
                let user = UserField::parse(&v).map_err(|e| format!("{file}: {e}"))?;
                (*opts, Some(user))
            }
        })
    }
}

/// Options of the metric stage (lyon style: `Copy`, documented defaults, `validate`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MetricOptions {
    /// Chord tolerance e, mm. Default: 0.1.
    pub tolerance: f64,
    /// Largest bubble diameter D_max, mm. Default: infinity, meaning a quarter of the model's
    /// bounding-box diagonal.
    pub max_size: f64,
    /// Smallest bubble diameter D_min, mm, so tiny fillets cannot explode the node count.
    /// Default: 0, meaning the tolerance e (a chord no longer than e never deviates by more than
    /// e/2 from its arc, so no finer size is ever needed).
    pub min_size: f64,
    /// Curvature-based sizing. Default: `Curvature`. A user field replaces it where given.
    pub kind: MetricKind,
    /// What the tolerance bounds. Default: `Face` (see [`sizing`]).
    pub rule: ChordRule,
    /// Largest ratio of neighbouring sizes per element length. Default: 1.5.
    pub gradation: f64,
    /// Largest angle (radians) between the normals at the two ends of an element, along each
    /// principal direction and along curves. Default: infinity (only the chord tolerance
    /// sizes the mesh).
    pub angle: f64,
}

impl MetricOptions {
    /// Defaults, each documented on its field.
    pub const DEFAULT: MetricOptions = MetricOptions {
        tolerance: 0.1,
        max_size: f64::INFINITY,
        min_size: 0.0,
        kind: MetricKind::Curvature,
        rule: ChordRule::Face,
        gradation: 1.5,
        angle: f64::INFINITY,
    };

    /// Checks every option is in its range.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return Err(format!(
                "tolerance must be positive, not {}",
                self.tolerance
            ));
        }
        if !(self.max_size > 0.0) {
            return Err(format!("max size must be positive, not {}", self.max_size));
        }
        if !(self.min_size >= 0.0) || self.min_size > self.max_size {
            return Err(format!(
                "min size {} must be in [0, max size]",
                self.min_size
            ));
        }
        if !(self.gradation > 1.0) {
            return Err(format!("gradation must exceed 1, not {}", self.gradation));
        }
        if !(self.angle > 0.0) {
            return Err(format!("angle must be positive, not {}", self.angle));
        }
        Ok(())
    }

    /// (D_min, D_max) for a model of bounding-box diagonal `size`.
    pub fn bounds(&self, model_size: f64) -> (f64, f64) {
        self.bounds_with(0.25 * model_size)
    }

    /// (D_min, D_max) for one face of `model` whose model (or part, for a relative tolerance)
    /// has diagonal `size`. Without a `max_size`, D_max on a developable surface (a plane,
    /// cylinder, cone or extrusion: straight along its rulings) is the face's own extent
    /// ([`Model::face_diagonal`]): nothing but the face bounds a direction it does not curve
    /// in, so a ruled face becomes strips and a plane is meshed from its boundary. On any
    /// other surface it is a quarter of `size`: where a curved face's curvature only passes
    /// through zero (a torus's top circle), a larger bound stretches bubbles across a line
    /// the gradation, which grades each direction along itself, cannot follow
    /// (fixtures/torus.step took 25% more triangles with its face's extent).
    pub fn bounds_for(&self, model: &Model, face: FaceId, size: f64) -> (f64, f64) {
        let f = &model.faces[face.index()];
        if model.surface(f).kind().is_developable() {
            self.bounds_with(model.face_diagonal(face))
        } else {
            self.bounds(size)
        }
    }

    fn bounds_with(&self, default_max: f64) -> (f64, f64) {
        let d_max = if self.max_size.is_finite() {
            self.max_size
        } else {
            default_max.max(self.tolerance)
        };
        let d_min = if self.min_size > 0.0 {
            self.min_size
        } else {
            self.tolerance
        };
        (d_min.min(d_max), d_max)
    }
}

impl Default for MetricOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The metric at one point of a face.
#[derive(Debug, Clone, Copy)]
pub struct PointMetric {
    /// Parameter-space tensor (eqs. 8-9).
    pub m_uv: DMat2,
    /// Ellipsoid tensor (eq. 12), mm^-2.
    pub m_xyz: DMat3,
    /// Tangent diameters, `d[0] >= d[1]`, mm, along `dir[0]`, `dir[1]`.
    pub d: [f64; 2],
    /// Unit directions of `d[0]` and `d[1]`.
    pub dir: [DVec3; 2],
}

impl PointMetric {
    /// Length of a 3D step in units of the local bubble diameter: 1 means "neighbours".
    pub fn length(&self, step: DVec3) -> f64 {
        0.5 * step.dot(self.m_xyz * step).max(0.0).sqrt()
    }
    /// The same for a step in (u, v).
    pub fn length_uv(&self, step: DVec2) -> f64 {
        metric_length(self.m_uv, step)
    }
}

/// Tangent-plane metric at (u, v) straight from the rule (no cache): diameters and the unit
/// direction of the first. `d` and `n` are the surface's derivatives and unit normal there.
fn raw_tangent(
    s: &Surface,
    uv: DVec2,
    d: &crate::geom::SurfaceDerivs,
    n: DVec3,
    opts: &MetricOptions,
    bounds: (f64, f64),
    user: Option<&UserField>,
) -> Result<(f64, f64, DVec3), String> {
    let (d_min, d_max) = bounds;
    let Some(field) = user else {
        let c = curvature::principal_from(s, uv.x, uv.y, d);
        let size = |k: f64| {
            let rho = 1.0 / k.abs();
            let d = sizing::chord_size(rho, opts.tolerance, opts.rule, d_min, d_max);
            // Packed edges spread to about 1.25 diameters; 0.8 of the angle's chord keeps
            // most within it, and refinement splits the rest.
            d.min(0.8 * sizing::angle_size(rho, opts.angle)).max(d_min)
        };
        // d along the direction of each principal curvature comes from that curvature.
        let (da, db) = (size(c.k[0]), size(c.k[1]));
        return Ok(match opts.kind {
            MetricKind::Curvature => (da, db, c.dir[0]),
            MetricKind::Isotropic => {
                let d = da.min(db);
                (d, d, c.dir[0])
            }
        });
    };
    let tangent = |m: DMat2, su: DVec3, sv: DVec3| -> (f64, f64, DVec3) {
        // A tangent-plane tensor (in the frame t1 = S_u/|S_u|) from a (u, v) one: M_t = A^-T M_uv A^-1.
        let a = tensor::tangent_map(su, sv);
        let ai = a.inverse();
        let mt = ai.transpose() * m * ai;
        let (l, e) = eigen2(mt);
        let t1 = su.normalize();
        let t2 = n.cross(t1);
        (
            2.0 / l[0].sqrt(),
            2.0 / l[1].sqrt(),
            (t1 * e[0].x + t2 * e[0].y).normalize(),
        )
    };
    match field.eval(d.p, uv)? {
        user::UserValue::Xyz(m) => Ok(tangent(tensor::pull_back(m, d.su, d.sv), d.su, d.sv)),
        user::UserValue::Uv(m) => Ok(tangent(m, d.su, d.sv)),
        user::UserValue::Diameters { d1, d2, dir } => {
            let t = dir - n * dir.dot(n);
            let t = if t.length() > 1e-9 {
                t.normalize()
            } else {
                d.su.normalize()
            };
            Ok((d1, d2, t))
        }
        user::UserValue::DiametersUv { d1, d2, dir } => {
            Ok(tangent(from_diameters2(d1, d2, dir), d.su, d.sv))
        }
    }
}

/// The tangent metric as a parameter-space tensor: M_uv = J^T M_t J (the pull-back).
fn uv_tensor(d: &crate::geom::SurfaceDerivs, n: DVec3, d1: f64, d2: f64, e1: DVec3) -> DMat2 {
    let e2 = n.cross(e1);
    let m3 = outer3(e1, e1) * (0.5 * d1).powi(-2) + outer3(e2, e2) * (0.5 * d2).powi(-2);
    tensor::pull_back(m3, d.su, d.sv)
}

/// log of a symmetric positive-definite 2x2 tensor, as (a, b, c) of [[a, b], [b, c]].
fn log2(m: DMat2) -> [f64; 3] {
    let (l, e) = eigen2(m);
    let (l0, l1) = (l[0].max(1e-300).ln(), l[1].max(1e-300).ln());
    let r = tensor::outer2(e[0], e[0]) * l0 + tensor::outer2(e[1], e[1]) * l1;
    [r.x_axis.x, r.x_axis.y, r.y_axis.y]
}

fn exp2(x: [f64; 3]) -> DMat2 {
    // X = mean I + N with N traceless, N^2 = r^2 I: exp X = e^mean (cosh r I + sinh r / r N).
    // Closed form, two exps and no eigenvectors (the packing's hottest call).
    let mean = 0.5 * (x[0] + x[2]);
    let (h, b) = (0.5 * (x[0] - x[2]), x[1]);
    let r = (h * h + b * b).sqrt();
    let (d, o) = if r < 1e-3 {
        // Series: e^+r - e^-r cancels for small r (terms left out below 1e-19).
        let (r2, scale) = (r * r, mean.exp());
        (
            scale * (1.0 + r2 * (0.5 + r2 / 24.0)),
            scale * (1.0 + r2 * (1.0 / 6.0 + r2 / 120.0)),
        )
    } else {
        let (up, down) = ((mean + r).exp(), (mean - r).exp());
        (0.5 * (up + down), 0.5 * (up - down) / r)
    };
    DMat2::from_cols(DVec2::new(d + o * h, o * b), DVec2::new(o * b, d - o * h))
}

/// The face's typical parameter speeds |S_u| and |S_v| (mm per unit of u and of v): the
/// median over a 5 x 5 grid of its (u, v) box, so the zeros at a pole do not count.
fn parameter_speeds(s: &Surface, lo: DVec2, hi: DVec2) -> DVec2 {
    let (mut su, mut sv) = (Vec::with_capacity(25), Vec::with_capacity(25));
    for i in 0..5 {
        for j in 0..5 {
            let q = lo + (hi - lo) * DVec2::new(0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64);
            let d = s.derivs(q.x, q.y);
            su.push(d.su.length());
            sv.push(d.sv.length());
        }
    }
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        let m = x[x.len() / 2];
        if m.is_finite() && m > 1e-300 { m } else { 1.0 }
    };
    DVec2::new(median(su), median(sv))
}

/// At a pole M_uv is singular (moving along the collapsed direction costs nothing in 3D):
/// its eigenvalues are floored so the log stays finite, at 1e-6 of the largest (a stretch of
/// 1000, where the field is clamped near a pole). The floor is taken with u and v scaled to
/// millimetres by the face's typical speeds: in raw (u, v) a cylinder's radian of u is R mm,
/// and a floor there capped the length along the axis at 1000 d / R (as1_motor_occ's 26 m
/// cylinders got 177 mm along their rulings).
fn floor_collapsed(m: DMat2, speed: DVec2) -> DMat2 {
    let (scale, unscale) = (
        DMat2::from_diagonal(speed.recip()),
        DMat2::from_diagonal(speed),
    );
    let (l, e) = eigen2(scale * m * scale);
    let floor = (l[1] * 1e-6).max(1e-300);
    let mm =
        tensor::outer2(e[0], e[0]) * l[0].max(floor) + tensor::outer2(e[1], e[1]) * l[1].max(floor);
    unscale * mm * unscale
}

/// A face's metric field, cached on a background grid of log M_uv over the face's (u, v) box.
#[derive(Debug, Clone)]
pub struct FaceMetric {
    lo: DVec2,
    hi: DVec2,
    /// Grid steps along u and along v.
    n: [usize; 2],
    /// (n_u + 1) (n_v + 1) nodes, row-major in u: log M_uv.
    logm: Vec<[f64; 3]>,
    /// Grid refinement steps taken (the field's variation decides).
    pub refinements: usize,
    /// Nodes whose sizes the gradation reduced.
    pub graded_nodes: usize,
    /// How much farther apart than this field's diameters the nodes of a boundary curve may
    /// be: 1 / (sqrt(3)/2) where the curvature rule sized a developable surface (a plane,
    /// cylinder, cone, extrusion) with the face rule. There a triangle lies in the convex
    /// hull of its corners, inside the surface, and deviates at most the sagitta of its span
    /// across the rulings, so eq. 11 as printed bounds a boundary chord and the triangles
    /// on it; the face rule's sqrt(3)/2 is for the packed interior. 1 elsewhere.
    pub boundary_stretch: f64,
}

/// A background grid node: log M_uv, and the surface's point and speeds |S_u|, |S_v| there
/// (for the gradation).
type GridNode = ([f64; 3], DVec3, DVec2);

/// Largest grid resolution per direction.
const MAX_GRID: usize = 128;

impl FaceMetric {
    /// Builds the cache for a face. `user` overrides the curvature rule where given.
    /// `bounds` is (D_min, D_max), from [`MetricOptions::bounds`] for the model.
    pub fn new(
        model: &Model,
        face: FaceId,
        opts: &MetricOptions,
        bounds: (f64, f64),
        user: Option<&UserField>,
    ) -> Result<Self, String> {
        opts.validate()?;
        let f = &model.faces[face.index()];
        let s = model.surface(f);
        let polygons: Vec<DVec2> = f.loops.iter().flat_map(|l| l.polygon()).collect();
        let Some((lo, hi)) =
            crate::geom::uv_bounds(&polygons).filter(|(lo, hi)| lo.is_finite() && hi.is_finite())
        else {
            return Err("the face has no boundary in (u, v)".into());
        };
        let pad = (hi - lo).max(DVec2::splat(1e-9)) * 1e-6;
        let (lo, hi) = (lo - pad, hi + pad);
        let speed = parameter_speeds(s, lo, hi);
        let sample = |q: DVec2| -> Result<GridNode, String> {
            // One surface evaluation serves the rule, the pull-back and the gradation.
            let d = s.derivs(q.x, q.y);
            let n = s.normal_from(&d, q.x, q.y);
            let (d1, d2, e1) = raw_tangent(s, q, &d, n, opts, bounds, user)?;
            let m = uv_tensor(&d, n, d1, d2, e1);
            let r = log2(floor_collapsed(m, speed));
            if r.iter().all(|x| x.is_finite()) {
                Ok((r, d.p, DVec2::new(d.su.length(), d.sv.length())))
            } else {
                Err(format!(
                    "the metric is not finite at (u, v) = ({:.6}, {:.6})",
                    q.x, q.y
                ))
            }
        };
        // Refine the whole grid until bilinear interpolation of the log-metric reproduces the
        // field at (a sample of) cell centres within 0.05 in log, about 2.5% in size.
        // Refined per direction: a field that varies along v only (a sphere's, a cone's, a
        // torus's, any surface of revolution's in its own parameters) needs no u nodes beyond
        // the first 8; refined together, the 610 such faces of both corpora that reach a
        // pole, an apex or a torus's flat circles took 128 x 128 samples each.
        let mut n = [8usize, 8];
        let mut refinements = 0;
        let node = |n: [usize; 2], i: f64, j: f64| {
            let d = hi - lo;
            lo + DVec2::new(d.x * i / n[0] as f64, d.y * j / n[1] as f64)
        };
        // The grid at resolution n; `coarser` (at n with a direction halved) gives the nodes
        // it has as they are (node(n, 2i, j) is node(n / 2, i, j) exactly: the factor 2 is
        // exact).
        let grid = |n: [usize; 2],
                    coarser: Option<(&[GridNode], [usize; 2])>|
         -> Result<Vec<GridNode>, String> {
            let mut g = Vec::with_capacity((n[0] + 1) * (n[1] + 1));
            for i in 0..=n[0] {
                for j in 0..=n[1] {
                    g.push(match coarser {
                        Some((c, m)) if i % (n[0] / m[0]) == 0 && j % (n[1] / m[1]) == 0 => {
                            c[(i / (n[0] / m[0])) * (m[1] + 1) + j / (n[1] / m[1])]
                        }
                        _ => sample(node(n, i as f64, j as f64))?,
                    });
                }
            }
            Ok(g)
        };
        let mut nodes = grid(n, None)?;
        loop {
            // Interpolation error (in log) at a sample of cell centres, and of the midpoints
            // of u and of v grid steps: the first decides whether to refine, as the grid
            // was refined before; the others which way.
            let (mut centre, mut along_u, mut along_v): (f64, f64, f64) = (0.0, 0.0, 0.0);
            let stride = [(n[0] / 8).max(1), (n[1] / 8).max(1)];
            let at = |a: usize, b: usize| nodes[a * (n[1] + 1) + b].0;
            let off = |mean: [f64; 3], c: [f64; 3]| {
                (0..3).map(|k| (mean[k] - c[k]).abs()).fold(0.0, f64::max)
            };
            let avg = |x: &[[f64; 3]]| {
                let w = 1.0 / x.len() as f64;
                [0, 1, 2].map(|k| x.iter().map(|v| v[k]).sum::<f64>() * w)
            };
            for i in (0..n[0]).step_by(stride[0]) {
                for j in (0..n[1]).step_by(stride[1]) {
                    let (p, q, r, t) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
                    let c = sample(node(n, i as f64 + 0.5, j as f64 + 0.5))?.0;
                    centre = centre.max(off(avg(&[p, q, r, t]), c));
                    let cu = sample(node(n, i as f64 + 0.5, j as f64))?.0;
                    along_u = along_u.max(off(avg(&[p, q]), cu));
                    let cv = sample(node(n, i as f64, j as f64 + 0.5))?.0;
                    along_v = along_v.max(off(avg(&[p, r]), cv));
                }
            }
            const WITHIN: f64 = 0.05;
            if centre < WITHIN {
                break;
            }
            // Each direction whose steps miss half the allowance; both where neither does
            // (the error is in the cross term).
            let mixed = along_u <= 0.5 * WITHIN && along_v <= 0.5 * WITHIN;
            let refine = [
                n[0] < MAX_GRID && (mixed || along_u > 0.5 * WITHIN),
                n[1] < MAX_GRID && (mixed || along_v > 0.5 * WITHIN),
            ];
            if !refine[0] && !refine[1] {
                break;
            }
            let before = n;
            for k in 0..2 {
                if refine[k] {
                    n[k] *= 2;
                }
            }
            refinements += 1;
            nodes = grid(n, Some((&nodes, before)))?;
        }
        let stretch = user.is_none()
            && opts.kind == MetricKind::Curvature
            && opts.rule == ChordRule::Face
            && !(opts.angle < std::f64::consts::PI)
            && s.kind().is_developable();
        let mut fm = FaceMetric {
            lo,
            hi,
            n,
            logm: nodes.iter().map(|(l, _, _)| *l).collect(),
            refinements,
            graded_nodes: 0,
            boundary_stretch: if stretch {
                1.0 / ChordRule::Face.factor()
            } else {
                1.0
            },
        };
        let points: Vec<(DVec3, DVec2)> = nodes.iter().map(|(_, p, v)| (*p, *v)).collect();
        fm.grade(&points, opts.gradation);
        Ok(fm)
    }

    /// Size gradation: between neighbouring grid nodes the smaller diameter may grow by at most
    /// (gradation - 1) per unit of 3D distance (h_i <= h_j + (beta - 1) |x_i - x_j|); where a
    /// node's size must shrink, its whole tensor is scaled (anisotropy kept). Sweeps until
    /// nothing changes. `pos` holds the nodes' points and parameter speeds, row-major as the
    /// log-metric (the grid's samples made them: evaluating them again was a tenth of the
    /// metric stage on B-spline faces).
    ///
    /// A node's size along a grid step is the step's 3D length over its metric length, which
    /// the tangent map at the node measures: where the node's speed along the step is under a
    /// tenth of what the step covers, the map has collapsed across the step (a side where
    /// that derivative vanishes and the other does not, as fitted patches have), the size is
    /// the floor's (`floor_collapsed`), and that step grades nothing at the node. Grading
    /// by it scaled surf114_unknown's tip nodes by 1e6, sizes 0.1 um on a 0.06 mm tolerance.
    /// (At a pole the step along the collapsed direction has no length and is skipped too.)
    fn grade(&mut self, pos: &[(DVec3, DVec2)], beta: f64) {
        // A size within this fraction over its limit is left: sizes are known to a few
        // percent (the grid interpolates within 0.05 in log), and the corrections under it
        // crept on, sweep after sweep; 140 of the corpora's 128-grids ran all 64 sweeps at
        // 1e-9 (36 at 1e-3), grading half the metric stage's time on B-spline faces.
        const GRADE_SLACK: f64 = 1e-3;
        let [nu, nv] = self.n;
        let idx = |i: usize, j: usize| i * (nv + 1) + j;
        let cell = (self.hi - self.lo) / DVec2::new(nu as f64, nv as f64);
        // Each node's size along the u and v grid lines (3D step over its metric length); a
        // node scaled by k (M -> k M) has its sizes divided by sqrt(k).
        let mut h: Vec<[f64; 2]> = self
            .logm
            .iter()
            .map(|lm| {
                let m = exp2(*lm);
                let len = |d: DVec2| 0.5 * d.dot(m * d).max(1e-300).sqrt();
                [
                    1.0 / len(DVec2::new(cell.x, 0.0)),
                    1.0 / len(DVec2::new(0.0, cell.y)),
                ]
            })
            .collect();
        // The 3D length of each node's four grid steps (+u, -u, +v, -v; 0 off the grid),
        // measured once for all sweeps.
        const STEPS: [(i64, i64, usize); 4] = [(1, 0, 0), (-1, 0, 0), (0, 1, 1), (0, -1, 1)];
        let steps: Vec<[(usize, f64); 4]> = (0..h.len())
            .map(|p| {
                let (i, j) = (p / (nv + 1), p % (nv + 1));
                STEPS.map(|(di, dj, dir)| {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if a < 0 || b < 0 || a > nu as i64 || b > nv as i64 {
                        return (usize::MAX, 0.0);
                    }
                    let q = idx(a as usize, b as usize);
                    let dist = pos[p].0.distance(pos[q].0);
                    if pos[p].1[dir] * cell[dir] < 0.1 * dist {
                        return (usize::MAX, 0.0);
                    }
                    (q, dist)
                })
            })
            .collect();
        let mut scale = vec![0.0f64; h.len()];
        for sweep in 0..64 {
            let mut changed = false;
            for k in 0..h.len() {
                // Alternate the sweep direction so fronts cross the grid quickly.
                let k = if sweep % 2 == 0 { k } else { h.len() - 1 - k };
                let p = k;
                for (&(q, dist), &(_, _, dir)) in steps[p].iter().zip(&STEPS) {
                    if q == usize::MAX {
                        continue;
                    }
                    // Sizes in mm: the grid step in 3D times the per-step size factor.
                    let (hp, hq) = (h[p][dir] * dist, h[q][dir] * dist);
                    let limit = hq + (beta - 1.0) * dist;
                    if dist > 0.0 && hp > limit * (1.0 + GRADE_SLACK) {
                        let r = hp / limit;
                        h[p][0] /= r;
                        h[p][1] /= r;
                        scale[p] += 2.0 * r.ln();
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        for (lm, k) in self.logm.iter_mut().zip(&scale) {
            lm[0] += k;
            lm[2] += k;
        }
        self.graded_nodes = scale.iter().filter(|k| **k > 0.0).count();
    }

    /// M_uv at (u, v): bilinear interpolation of the log-metric, then exp.
    pub fn m_uv(&self, uv: DVec2) -> DMat2 {
        let t =
            ((uv - self.lo) / (self.hi - self.lo)).clamp(DVec2::ZERO, DVec2::ONE) * self.steps();
        exp2(self.log_at(t))
    }

    /// log M_uv at grid coordinates `t` (in steps from `lo`, within the grid): bilinear
    /// interpolation of the nodes' log-metric.
    fn log_at(&self, t: DVec2) -> [f64; 3] {
        let [nu, nv] = self.n;
        let (i, j) = (
            (t.x.floor() as usize).min(nu - 1),
            (t.y.floor() as usize).min(nv - 1),
        );
        let (fx, fy) = (t.x - i as f64, t.y - j as f64);
        let at = |a: usize, b: usize| self.logm[a * (nv + 1) + b];
        let (p, q, r, s) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        let mut x = [0.0; 3];
        for k in 0..3 {
            x[k] = p[k] * (1.0 - fx) * (1.0 - fy)
                + q[k] * fx * (1.0 - fy)
                + r[k] * (1.0 - fx) * fy
                + s[k] * fx * fy;
        }
        x
    }

    /// The full metric at (u, v) of `surface`: M_uv, the tangent diameters and directions, and
    /// the ellipsoid M_xyz with the normal diameter min(d1, d2) (eq. 12). At a pole the tangent
    /// frame is taken a little way into the domain, so nothing is NaN.
    pub fn at(&self, surface: &Surface, uv: DVec2) -> PointMetric {
        let d = surface.derivs(uv.x, uv.y);
        let n = d.su.cross(d.sv);
        let scale = d.su.length().max(d.sv.length());
        if n.length() > 1e-9 * scale * scale && scale > 0.0 {
            return self.at_derivs(&d, n.normalize(), uv);
        }
        // At a pole the tangent frame is taken a little way into the domain.
        let mid = (self.lo + self.hi) * 0.5;
        for k in 1..8 {
            let c = uv + (mid - uv) * (1e-6 * 10f64.powi(k));
            let dc = surface.derivs(c.x, c.y);
            let nc = dc.su.cross(dc.sv);
            if nc.length() > 1e-9 * dc.su.length().max(dc.sv.length()).powi(2) {
                let mut pm = self.at_derivs(&dc, nc.normalize(), c);
                pm.m_uv = self.m_uv(uv);
                return pm;
            }
        }
        self.at_derivs(&d, surface.normal(uv.x, uv.y), uv)
    }

    /// [`FaceMetric::at`] for a caller that has the surface derivatives and unit normal at
    /// `uv` already (packing does): no surface evaluation here.
    pub fn at_derivs(&self, d: &crate::geom::SurfaceDerivs, n: DVec3, uv: DVec2) -> PointMetric {
        let m_uv = self.m_uv(uv);
        // Tangent metric M_t = A^-T M_uv A^-1 in the frame (t1 = S_u/|S_u|, t2 = n x t1).
        let a = tensor::tangent_map(d.su, d.sv);
        let (mt, t1) = if a.determinant().abs() > 1e-300 {
            let ai = a.inverse();
            (ai.transpose() * m_uv * ai, d.su.normalize())
        } else {
            (m_uv, d.su.normalize_or(DVec3::X))
        };
        let t2 = n.cross(t1);
        let (l, e) = eigen2(mt);
        let d_major = 2.0 / l[0].max(1e-300).sqrt();
        let d_minor = 2.0 / l[1].max(1e-300).sqrt();
        let dir0 = (t1 * e[0].x + t2 * e[0].y).normalize_or(t1);
        let dir1 = n.cross(dir0);
        let m_xyz = tensor::from_diameters3([d_major, d_minor, d_minor], [dir0, dir1, n]);
        PointMetric {
            m_uv,
            m_xyz,
            d: [d_major, d_minor],
            dir: [dir0, dir1],
        }
    }

    /// Shrinks the bubbles by `factor` (< 1) around the given (u, v) points: the grid nodes of
    /// each point's cell and their neighbours, each node once. The mesher's correction where
    /// the chord tolerance was missed (the rule's estimate was too coarse there).
    pub fn shrink_near(&mut self, points: &[(DVec2, f64)]) {
        // At the resolution of the finer direction in both, so a shrink stays as local as
        // the field's detail (on a sphere's 8 x 128 grid a miss's cell spans an eighth of the
        // turn: 6.5% more triangles). The field is unchanged: within a cell the bilinear
        // interpolant is bilinear on each part of it.
        let m = self.grid_size();
        if self.n != [m, m] {
            self.resample([m, m]);
        }
        // Per grid node the largest shrink asked near it: log M += -2 ln(factor).
        let mut add = vec![0.0f64; self.logm.len()];
        for (q, factor) in points {
            let grow = -2.0 * factor.clamp(1e-3, 1.0).ln(); // k M with k = 1 / factor^2
            let t = ((*q - self.lo) / (self.hi - self.lo)).clamp(DVec2::ZERO, DVec2::ONE)
                * self.steps();
            let (i, j) = (t.x.floor() as i64, t.y.floor() as i64);
            let [nu, nv] = self.n;
            for a in (i - 1).max(0)..=(i + 2).min(nu as i64) {
                for b in (j - 1).max(0)..=(j + 2).min(nv as i64) {
                    let k = a as usize * (nv + 1) + b as usize;
                    add[k] = add[k].max(grow);
                }
            }
        }
        for (m, a) in self.logm.iter_mut().zip(add) {
            m[0] += a;
            m[2] += a;
        }
    }

    /// Calls `visit(metric, area)` at the centres of a 24 x 24 grid of cells over the face's
    /// (u, v) box that lie inside its trimmed region; `area` is the cell's area on the surface.
    pub fn grid_samples(
        &self,
        model: &Model,
        face: FaceId,
        mut visit: impl FnMut(PointMetric, f64),
    ) {
        let f = &model.faces[face.index()];
        let s = model.surface(f);
        let polys: Vec<Vec<DVec2>> = f.loops.iter().map(|l| l.polygon()).collect();
        if polys.is_empty() {
            return;
        }
        let k = 24;
        let cell = (self.hi - self.lo) / k as f64;
        // Each row's crossings with the loops once, not a pass over every loop per cell.
        use crate::model::loops::{inside_by_crossings, row_crossings};
        let rows: Vec<Vec<Vec<f64>>> = (0..k)
            .map(|j| {
                let y = (self.lo + cell * DVec2::new(0.5, j as f64 + 0.5)).y;
                polys.iter().map(|poly| row_crossings(poly, y)).collect()
            })
            .collect();
        for i in 0..k {
            for j in 0..k {
                let q = self.lo + cell * DVec2::new(i as f64 + 0.5, j as f64 + 0.5);
                let row = &rows[j];
                let inside = inside_by_crossings(&row[0], q.x)
                    && !row[1..].iter().any(|h| inside_by_crossings(h, q.x));
                if inside {
                    let dd = s.derivs(q.x, q.y);
                    let area = dd.su.cross(dd.sv).length() * cell.x * cell.y;
                    visit(self.at(s, q), area);
                }
            }
        }
    }

    /// Bubbles the face needs, estimated on the grid of [`FaceMetric::grid_samples`].
    pub fn bubbles_estimate(&self, model: &Model, face: FaceId) -> f64 {
        let mut n = 0.0;
        self.grid_samples(model, face, |pm, area| n += bubbles_in(&pm, area));
        n
    }

    /// The grid at resolution `n` (multiples of the present one per direction), each new
    /// node the bilinear interpolation of the log-metric: the same field.
    fn resample(&mut self, n: [usize; 2]) {
        let [nu, nv] = self.n;
        let mut logm = Vec::with_capacity((n[0] + 1) * (n[1] + 1));
        for i in 0..=n[0] {
            for j in 0..=n[1] {
                logm.push(self.log_at(DVec2::new(
                    i as f64 * nu as f64 / n[0] as f64,
                    j as f64 * nv as f64 / n[1] as f64,
                )));
            }
        }
        self.n = n;
        self.logm = logm;
    }

    /// The background grid's resolution: its steps along the direction with more.
    pub fn grid_size(&self) -> usize {
        self.n[0].max(self.n[1])
    }

    /// The grid's steps along u and v, as a vector.
    fn steps(&self) -> DVec2 {
        DVec2::new(self.n[0] as f64, self.n[1] as f64)
    }
}

/// Metric length of a curve piece (in units of the local diameter, so the number of
/// bubbles that fit), measured in each face's metric: the finest wins, so both faces of an
/// edge agree on its nodes. `faces` pairs each face's metric and surface with the (u, v) of
/// the curve at the sample parameters `ts` (from the face's coedge).
pub fn curve_metric_length(
    curve: &crate::geom::Curve,
    ts: &[f64],
    faces: &[(&FaceMetric, &Surface, Vec<DVec2>)],
) -> f64 {
    let mut total = 0.0;
    for w in 0..ts.len().saturating_sub(1) {
        let (a, b) = (curve.point(ts[w]), curve.point(ts[w + 1]));
        let step = b - a;
        let mut finest: f64 = 0.0;
        for (fm, s, uvs) in faces {
            let mid = (uvs[w] + uvs[w + 1]) * 0.5;
            finest = finest.max(fm.at(s, mid).length(step));
        }
        if faces.is_empty() {
            finest = step.length();
        }
        total += finest;
    }
    total
}

/// Per-face summary for `bubblemesh info --metric`.
#[derive(Debug, Clone, Serialize)]
pub struct FaceMetricSummary {
    /// The face's index.
    pub face: usize,
    /// Its STEP entity id.
    pub step_id: Option<u64>,
    /// Its surface kind.
    pub surface: String,
    /// Range of the major tangent diameter over samples inside the face, mm.
    pub d1: [f64; 2],
    /// Range of the minor tangent diameter, mm.
    pub d2: [f64; 2],
    /// Largest d1 / d2.
    pub anisotropy: f64,
    /// Background grid resolution and graded nodes.
    pub grid: usize,
    /// Grid nodes the gradation changed.
    pub graded_nodes: usize,
    /// Bubbles the face needs, estimated: area over the area of one (hexagonally packed) bubble.
    pub bubbles_estimate: f64,
    /// Why the face has no metric, if it has none.
    pub error: Option<String>,
}

/// Bubbles covering `area`: a hexagonally packed bubble of diameters d1, d2 covers
/// sqrt(3)/2 d1 d2.
fn bubbles_in(pm: &PointMetric, area: f64) -> f64 {
    area / (0.75f64.sqrt() * pm.d[0] * pm.d[1])
}

/// Summaries of every face of a model.
pub fn summarize(
    model: &Model,
    opts: &MetricOptions,
    user: Option<&UserField>,
) -> Vec<FaceMetricSummary> {
    use rayon::prelude::*;
    // Measured once: it walks every face's loops.
    let size = model.extent();
    (0..model.faces.len())
        .into_par_iter()
        .map(|fi| {
            let f = &model.faces[fi];
            let s = model.surface(f);
            let mut sum = FaceMetricSummary {
                face: fi,
                step_id: f.step_id,
                surface: s.kind().name().to_string(),
                d1: [f64::INFINITY, 0.0],
                d2: [f64::INFINITY, 0.0],
                anisotropy: 1.0,
                grid: 0,
                graded_nodes: 0,
                bubbles_estimate: 0.0,
                error: f.error.clone(),
            };
            if f.error.is_some() || f.loops.is_empty() {
                return sum;
            }
            let face_user = match (&f.metric, user) {
                (Some(spec), _) => match UserField::compile(spec) {
                    Ok(u) => Some(u),
                    Err(e) => {
                        sum.error = Some(e);
                        return sum;
                    }
                },
                (None, _) => None,
            };
            let field = face_user.as_ref().or(user);
            let bounds = opts.bounds_for(model, FaceId(fi as u32), size);
            match FaceMetric::new(model, FaceId(fi as u32), opts, bounds, field) {
                Err(e) => sum.error = Some(e),
                Ok(fm) => {
                    sum.grid = fm.grid_size();
                    sum.graded_nodes = fm.graded_nodes;
                    fm.grid_samples(model, FaceId(fi as u32), |pm, area| {
                        sum.d1 = [sum.d1[0].min(pm.d[0]), sum.d1[1].max(pm.d[0])];
                        sum.d2 = [sum.d2[0].min(pm.d[1]), sum.d2[1].max(pm.d[1])];
                        sum.anisotropy = sum.anisotropy.max(pm.d[0] / pm.d[1]);
                        sum.bubbles_estimate += bubbles_in(&pm, area);
                    });
                }
            }
            sum
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Frame;

    /// The closed-form exp inverts the eigen log, from isotropic tensors (r = 0, the series
    /// branch) to anisotropy 1e6 in any direction.
    #[test]
    fn exp2_inverts_log2() {
        for (l0, l1, angle) in [
            (1.0, 1.0, 0.0),
            (4.0, 4.0 * (1.0 + 1e-9), 0.3),
            (1e-6, 1.0, 1.1),
            (2.5, 0.7, -2.0),
            (1e3, 1e-3, 0.5),
        ] {
            let e = DVec2::new(f64::cos(angle), f64::sin(angle));
            let m = tensor::outer2(e, e) * l0 + tensor::outer2(e.perp(), e.perp()) * l1;
            let back = exp2(log2(m));
            let scale = l0.max(l1);
            for (x, y) in m.to_cols_array().iter().zip(back.to_cols_array()) {
                assert!((x - y).abs() <= 1e-12 * scale, "{m:?} -> {back:?}");
            }
        }
    }

    fn one_face_model(s: Surface, lo: DVec2, hi: DVec2) -> Model {
        use crate::model::*;
        let mut m = Model::default();
        let sid = m.add_surface(s);
        let corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
        let coedges = (0..4)
            .map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                Coedge {
                    kind: CoedgeKind::Pole {
                        vertex: VertexId(0),
                    },
                    uv: vec![a, b],
                    t: vec![],
                }
            })
            .collect();
        m.add_vertex(DVec3::ZERO, None);
        m.faces.push(Face {
            surface: sid,
            same_sense: true,
            loops: vec![Loop {
                coedges,
                uv_area: 1.0,
            }],
            inside_curves: vec![],
            inside_vertices: vec![],
            step_id: None,
            name: String::new(),
            color: None,
            error: None,
            metric: None,
            piece_of: None,
        });
        m
    }

    fn opts(e: f64, dmax: f64) -> MetricOptions {
        MetricOptions {
            tolerance: e,
            max_size: dmax,
            ..MetricOptions::DEFAULT
        }
    }

    /// Sphere of radius R: isotropic, d = sqrt(3)/2 * 2 sqrt(2 e R - e^2) (face rule), and
    /// the third diameter along the normal equals it (eq. 12).
    #[test]
    fn sphere_is_isotropic_with_closed_form_size() {
        let (r, e) = (10.0, 0.05);
        let m = one_face_model(
            Surface::Sphere {
                frame: Frame::WORLD,
                radius: r,
            },
            DVec2::new(0.0, -1.2),
            DVec2::new(std::f64::consts::TAU, 1.2),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(e, 100.0),
            opts(e, 100.0).bounds(1.0),
            None,
        )
        .unwrap();
        let want = 0.75f64.sqrt() * 2.0 * (2.0 * e * r - e * e).sqrt();
        let s = m.surface(&m.faces[0]);
        for uv in [
            DVec2::new(0.3, 0.2),
            DVec2::new(4.0, -1.0),
            DVec2::new(2.0, 1.1),
        ] {
            let pm = fm.at(s, uv);
            assert!(
                (pm.d[0] - want).abs() < 0.03 * want && (pm.d[1] - want).abs() < 0.03 * want,
                "{:?} vs {want}",
                pm.d
            );
            let n = s.normal(uv.x, uv.y);
            assert!(
                (2.0 / n.dot(pm.m_xyz * n).sqrt() - pm.d[1]).abs() < 1e-9 * want,
                "eq. 12 normal diameter"
            );
        }
    }

    /// A whole sphere, pole to pole: its field varies with the latitude v alone, so its grid
    /// is refined along v only (8 steps around), and still gives the closed-form size
    /// everywhere but at the poles themselves. A shrink near one point stays local: the grid
    /// is resampled square first, and a point a quarter turn away keeps its size.
    #[test]
    fn a_sphere_grid_is_refined_along_its_latitude_only() {
        let (r, e) = (10.0, 0.05);
        let half = std::f64::consts::FRAC_PI_2;
        let m = one_face_model(
            Surface::Sphere {
                frame: Frame::WORLD,
                radius: r,
            },
            DVec2::new(0.0, -half),
            DVec2::new(std::f64::consts::TAU, half),
        );
        let o = opts(e, 100.0);
        let mut fm = FaceMetric::new(&m, FaceId(0), &o, o.bounds(1.0), None).unwrap();
        assert_eq!(fm.n[0], 8, "{:?}", fm.n);
        assert!(fm.n[1] > 8, "{:?}", fm.n);
        let want = 0.75f64.sqrt() * 2.0 * (2.0 * e * r - e * e).sqrt();
        let s = m.surface(&m.faces[0]);
        let size = |fm: &FaceMetric, uv: DVec2| fm.at(s, uv).d;
        for k in 0..40 {
            let uv = DVec2::new(0.157 * k as f64, -1.45 + 0.0725 * k as f64);
            let d = size(&fm, uv);
            assert!(
                (d[0] - want).abs() < 0.03 * want && (d[1] - want).abs() < 0.03 * want,
                "{uv}: {d:?} vs {want}"
            );
        }
        let (near, far) = (DVec2::new(1.0, 0.3), DVec2::new(1.0 + half, 0.3));
        let before = size(&fm, far);
        fm.shrink_near(&[(near, 0.5)]);
        assert_eq!(fm.n, [fm.n[1], fm.n[1]]);
        assert!(size(&fm, near)[0] < 0.6 * want);
        let after = size(&fm, far);
        assert!(
            (after[0] - before[0]).abs() < 1e-9 * want,
            "{before:?} {after:?}"
        );
    }

    /// Cylinder radius R: D_max along the axis, the chord size from R around it.
    #[test]
    fn cylinder_is_long_along_its_axis() {
        let (r, e, dmax) = (5.0, 0.02, 8.0);
        let m = one_face_model(
            Surface::Cylinder {
                frame: Frame::WORLD,
                radius: r,
            },
            DVec2::new(0.0, 0.0),
            DVec2::new(3.0, 20.0),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(e, dmax),
            opts(e, dmax).bounds(1.0),
            None,
        )
        .unwrap();
        let pm = fm.at(m.surface(&m.faces[0]), DVec2::new(1.0, 10.0));
        let around = 0.75f64.sqrt() * 2.0 * (2.0 * e * r - e * e).sqrt();
        assert!((pm.d[0] - dmax).abs() < 0.03 * dmax, "{:?}", pm.d);
        assert!(
            (pm.d[1] - around).abs() < 0.03 * around,
            "{:?} vs {around}",
            pm.d
        );
        assert!(
            pm.dir[0].cross(DVec3::Z).length() < 0.02,
            "major axis along the cylinder axis"
        );
        // The parameter-space tensor measures a step around the circle as its arc length.
        let step = DVec2::new(0.01, 0.0);
        assert!((pm.length_uv(step) - r * 0.01 / around).abs() < 0.03 * r * 0.01 / around);
    }

    /// Torus: both sizes vary with the minor angle v as the closed forms say.
    #[test]
    fn torus_sizes_follow_both_radii() {
        let (rr, r, e) = (20.0, 4.0, 0.01);
        let m = one_face_model(
            Surface::Torus {
                frame: Frame::WORLD,
                major: rr,
                minor: r,
            },
            DVec2::new(0.0, 0.0),
            DVec2::new(std::f64::consts::TAU, std::f64::consts::TAU),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &MetricOptions {
                gradation: 100.0,
                ..opts(e, 50.0)
            },
            opts(e, 50.0).bounds(1.0),
            None,
        )
        .unwrap();
        let s = m.surface(&m.faces[0]);
        let size = |rho: f64| sizing::chord_size(rho, e, ChordRule::Face, e, 50.0);
        for v in [0.3, 2.0, 3.0, 5.0] {
            let pm = fm.at(s, DVec2::new(1.0, v));
            let rho_u = ((rr + r * f64::cos(v)) / f64::cos(v)).abs();
            let mut want = [size(r), size(rho_u)];
            want.sort_by(|a, b| b.total_cmp(a));
            assert!(
                (pm.d[0] - want[0]).abs() < 0.05 * want[0]
                    && (pm.d[1] - want[1]).abs() < 0.05 * want[1],
                "v {v}: {:?} vs {want:?}",
                pm.d
            );
        }
    }

    /// Issue 19: the size around a cylinder or cone follows eq. 11 with its radius of
    /// curvature at any radius, and the size along its rulings is the face's own extent. The
    /// pole floor, once taken in raw (u, v) where a radian of u is R mm, capped the length
    /// along the axis at 1000 d / R (as1_motor_occ's 26 m cylinders: 177 mm).
    #[test]
    fn ruled_sizes_follow_eq11_at_every_radius() {
        for r in [1.0, 10.0, 1e3, 1e4, 1e5] {
            let e = 1e-3 * r;
            let around = |rho: f64| sizing::chord_size(rho, e, ChordRule::Face, e, f64::INFINITY);
            let semi = 0.3f64;
            for (s, rho) in [
                (
                    Surface::Cylinder {
                        frame: Frame::WORLD,
                        radius: r,
                    },
                    r,
                ),
                (
                    Surface::Cone {
                        frame: Frame::WORLD,
                        radius: r,
                        semi_angle: semi,
                    },
                    // At v = 0 the normal section around the axis has radius r / cos(semi).
                    r / semi.cos(),
                ),
            ] {
                let name = s.kind().name();
                let m = one_face_model(s, DVec2::new(0.0, -0.1 * r), DVec2::new(1.0, 0.1 * r));
                let o = opts(e, f64::INFINITY);
                let bounds = o.bounds_for(&m, FaceId(0), m.extent());
                assert!((bounds.1 - m.face_diagonal(FaceId(0))).abs() < 1e-9 * r);
                let fm = FaceMetric::new(&m, FaceId(0), &o, bounds, None).unwrap();
                let pm = fm.at(m.surface(&m.faces[0]), DVec2::new(0.5, 0.0));
                let want = around(rho);
                assert!(
                    (pm.d[1] - want).abs() < 0.03 * want,
                    "{name} R {r}: around {} vs {want}",
                    pm.d[1]
                );
                assert!(
                    (pm.d[0] - bounds.1).abs() < 0.03 * bounds.1,
                    "{name} R {r}: along {} vs the face's extent {}",
                    pm.d[0],
                    bounds.1
                );
                // Its boundary curves may take eq. 11 as printed (the edge rule).
                assert!((fm.boundary_stretch * ChordRule::Face.factor() - 1.0).abs() < 1e-12);
            }
        }
    }

    /// A torus of 100 m major radius: both sizes from its two radii of curvature (face rule:
    /// doubly curved), at the outer equator.
    #[test]
    fn large_torus_sizes_follow_both_radii() {
        let (rr, r, e) = (1e5, 2e3, 1.0);
        let m = one_face_model(
            Surface::Torus {
                frame: Frame::WORLD,
                major: rr,
                minor: r,
            },
            DVec2::new(0.0, -0.5),
            DVec2::new(0.2, 0.5),
        );
        let o = opts(e, f64::INFINITY);
        let fm =
            FaceMetric::new(&m, FaceId(0), &o, o.bounds_for(&m, FaceId(0), 1e7), None).unwrap();
        let pm = fm.at(m.surface(&m.faces[0]), DVec2::new(0.1, 0.0));
        let size = |rho: f64| sizing::chord_size(rho, e, ChordRule::Face, e, f64::INFINITY);
        let (along, across) = (size(rr + r), size(r));
        assert!(
            (pm.d[0] - along).abs() < 0.03 * along,
            "{:?} vs {along}",
            pm.d
        );
        assert!(
            (pm.d[1] - across).abs() < 0.03 * across,
            "{:?} vs {across}",
            pm.d
        );
    }

    #[test]
    fn plane_is_d_max_everywhere() {
        let m = one_face_model(
            Surface::Plane {
                frame: Frame::WORLD,
            },
            DVec2::ZERO,
            DVec2::new(50.0, 30.0),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(0.1, 7.0),
            opts(0.1, 7.0).bounds(1.0),
            None,
        )
        .unwrap();
        let pm = fm.at(m.surface(&m.faces[0]), DVec2::new(20.0, 10.0));
        assert!((pm.d[0] - 7.0).abs() < 1e-9 && (pm.d[1] - 7.0).abs() < 1e-9);
        assert_eq!(fm.refinements, 0, "a constant field needs no refinement");
    }

    /// A cubic sheet whose first two control rows coincide: S_u vanishes along the whole side
    /// u = 0, which is a 10 mm line, not a point (fitted patches end so: surf114_unknown).
    /// Along that side the face's diameter in 3D stays at least the tolerance, the smallest
    /// the rule gives: the collapsed direction's floored size once graded every node near
    /// the side, anisotropy kept, down to a thousandth of it.
    #[test]
    fn a_side_where_one_derivative_vanishes_grades_nothing() {
        use crate::geom::{NurbsSurface, surface::BSplineFace};
        let rows = [(0.0, 0.0), (0.0, 0.0), (5.0, 2.0), (10.0, 0.0)];
        let pts: Vec<Vec<DVec3>> = rows
            .iter()
            .map(|&(x, z)| vec![DVec3::new(x, 0.0, z), DVec3::new(x, 10.0, z)])
            .collect();
        let knots_u = vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
        let knots_v = vec![0.0, 0.0, 1.0, 1.0];
        let n = NurbsSurface::new(3, 1, knots_u, knots_v, &pts, &[]).unwrap();
        let s = Surface::Nurbs(BSplineFace::new(n));
        assert!(s.derivs(0.0, 0.5).su.length() < 1e-12);
        let m = one_face_model(s, DVec2::ZERO, DVec2::ONE);
        let tolerance = 0.01;
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(tolerance, 5.0),
            opts(tolerance, 5.0).bounds(10.0),
            None,
        )
        .unwrap();
        for v in [0.1, 0.5, 0.9] {
            for u in [0.0, 1e-3, 1e-2] {
                let q = DVec2::new(u, v);
                let sv = m.surface(&m.faces[0]).derivs(u, v).sv.length();
                let along_v = sv / metric_length(fm.m_uv(q), DVec2::Y);
                assert!(along_v > 0.9 * tolerance, "at {q}: {along_v} mm");
            }
        }
    }

    /// Poles: at a sphere pole and a cone apex every value is finite.
    #[test]
    fn poles_give_finite_metrics() {
        let m = one_face_model(
            Surface::Sphere {
                frame: Frame::WORLD,
                radius: 3.0,
            },
            DVec2::new(0.0, -std::f64::consts::FRAC_PI_2),
            DVec2::new(std::f64::consts::TAU, std::f64::consts::FRAC_PI_2),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(0.01, 5.0),
            opts(0.01, 5.0).bounds(1.0),
            None,
        )
        .unwrap();
        let pm = fm.at(
            m.surface(&m.faces[0]),
            DVec2::new(1.0, std::f64::consts::FRAC_PI_2),
        );
        assert!(pm.m_xyz.is_finite() && pm.m_uv.is_finite() && pm.d[0].is_finite());
        let cone = Surface::Cone {
            frame: Frame::WORLD,
            radius: 1.0,
            semi_angle: 0.4,
        };
        let apex = -1.0 / 0.4f64.tan();
        let m = one_face_model(
            cone,
            DVec2::new(0.0, apex),
            DVec2::new(std::f64::consts::TAU, 0.0),
        );
        let fm = FaceMetric::new(
            &m,
            FaceId(0),
            &opts(0.01, 5.0),
            opts(0.01, 5.0).bounds(1.0),
            None,
        )
        .unwrap();
        let pm = fm.at(m.surface(&m.faces[0]), DVec2::new(2.0, apex));
        assert!(pm.m_xyz.is_finite() && pm.d[1] > 0.0);
    }

    /// Metric length along an edge: a full circle on a cylinder of radius R holds 2 pi R / d
    /// bubbles of the around-size d; next to a plane (D_max) the cylinder, finer, wins.
    #[test]
    fn edge_metric_length_takes_the_finest_face() {
        let (r, e) = (5.0, 0.02);
        let m = one_face_model(
            Surface::Cylinder {
                frame: Frame::WORLD,
                radius: r,
            },
            DVec2::new(0.0, 0.0),
            DVec2::new(6.3, 20.0),
        );
        let o = opts(e, 8.0);
        let cyl = FaceMetric::new(&m, FaceId(0), &o, o.bounds(1.0), None).unwrap();
        let plane_model = one_face_model(
            Surface::Plane {
                frame: Frame::WORLD,
            },
            DVec2::new(-10.0, -10.0),
            DVec2::new(10.0, 10.0),
        );
        let plane = FaceMetric::new(&plane_model, FaceId(0), &o, o.bounds(1.0), None).unwrap();
        let circle = crate::geom::Curve::Circle {
            frame: Frame::WORLD,
            radius: r,
        };
        let ts: Vec<f64> = (0..=400)
            .map(|i| std::f64::consts::TAU * i as f64 / 400.0)
            .collect();
        let cyl_uv: Vec<DVec2> = ts.iter().map(|t| DVec2::new(*t, 0.0)).collect();
        let plane_uv: Vec<DVec2> = ts
            .iter()
            .map(|t| DVec2::new(r * t.cos(), r * t.sin()))
            .collect();
        let (cs, ps) = (
            m.surface(&m.faces[0]),
            plane_model.surface(&plane_model.faces[0]),
        );
        let around = 0.75f64.sqrt() * 2.0 * (2.0 * e * r - e * e).sqrt();
        let want = std::f64::consts::TAU * r / around;
        let both = curve_metric_length(
            &circle,
            &ts,
            &[(&plane, ps, plane_uv.clone()), (&cyl, cs, cyl_uv)],
        );
        assert!((both - want).abs() < 0.02 * want, "{both} vs {want}");
        let plane_only = curve_metric_length(&circle, &ts, &[(&plane, ps, plane_uv)]);
        assert!((plane_only - std::f64::consts::TAU * r / 8.0).abs() < 0.02 * plane_only);
    }

    /// Gradation: a tiny source in a coarse background may not make sizes jump.
    #[test]
    fn gradation_limits_size_jumps() {
        let m = one_face_model(
            Surface::Plane {
                frame: Frame::WORLD,
            },
            DVec2::ZERO,
            DVec2::new(100.0, 100.0),
        );
        let spec = serde_json::json!({"type": "sources", "points": [{"at": [50, 50, 0], "size": 0.5, "growth": 5.0}], "background": 20});
        let user = UserField::parse(&spec).unwrap();
        let o = MetricOptions {
            gradation: 1.2,
            ..opts(0.1, 20.0)
        };
        let fm = FaceMetric::new(&m, FaceId(0), &o, o.bounds(1.0), Some(&user)).unwrap();
        assert!(fm.graded_nodes > 0);
        let s = m.surface(&m.faces[0]);
        // 10 mm from the source the ungraded size is 20 (capped); graded it is at most
        // (size near the source) + 0.2 * 10 mm, with the grid's interpolation slack.
        let near = fm.at(s, DVec2::new(50.0, 50.0)).d[0];
        let far = fm.at(s, DVec2::new(60.0, 50.0)).d[0];
        assert!(
            far <= near + 0.2 * 10.0 + 2.0,
            "near {near}, 10 mm away {far}"
        );
    }
}
