//! Surfaces: S(u,v) with S_u, S_v, S_uu, S_uv, S_vv, normals, periodicity, natural
//! parameter range and point inversion (closed form where it exists, Newton from a hint or from
//! a cached sample grid otherwise).
//!
//! Parametrisations follow ISO 10303-42: cylinder, sphere, torus and revolution take u as the
//! angle around the axis; a cone's v is the height along its axis (not the generatrix length,
//! as OpenCASCADE uses), so STEP pcurves can be checked against S directly.

use super::curve::Curve;
use super::nurbs::{NurbsSurface, SurfaceDerivs};
use super::{Frame, unwrap_near, wrap};
use glam::{DVec2, DVec3};
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, TAU};
use std::sync::OnceLock;

/// The surface types counted by `info` (the columns of the corpus manifest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SurfaceKind {
    /// PLANE.
    Plane,
    /// CYLINDRICAL_SURFACE.
    Cylinder,
    /// CONICAL_SURFACE.
    Cone,
    /// SPHERICAL_SURFACE.
    Sphere,
    /// TOROIDAL_SURFACE.
    Torus,
    /// B-spline and NURBS surfaces.
    Bspline,
    /// SURFACE_OF_REVOLUTION.
    Revolution,
    /// SURFACE_OF_LINEAR_EXTRUSION.
    Extrusion,
    /// OFFSET_SURFACE.
    Offset,
    /// Anything else.
    Other,
}

impl SurfaceKind {
    /// Straight along its rulings, with zero Gaussian curvature: a plane, cylinder, cone or
    /// linear extrusion.
    pub fn is_developable(self) -> bool {
        matches!(
            self,
            SurfaceKind::Plane | SurfaceKind::Cylinder | SurfaceKind::Cone | SurfaceKind::Extrusion
        )
    }

    /// Every kind, in report order.
    pub const ALL: [SurfaceKind; 10] = [
        SurfaceKind::Plane,
        SurfaceKind::Cylinder,
        SurfaceKind::Cone,
        SurfaceKind::Sphere,
        SurfaceKind::Torus,
        SurfaceKind::Bspline,
        SurfaceKind::Revolution,
        SurfaceKind::Extrusion,
        SurfaceKind::Offset,
        SurfaceKind::Other,
    ];

    /// The kind's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            SurfaceKind::Plane => "plane",
            SurfaceKind::Cylinder => "cylinder",
            SurfaceKind::Cone => "cone",
            SurfaceKind::Sphere => "sphere",
            SurfaceKind::Torus => "torus",
            SurfaceKind::Bspline => "bspline",
            SurfaceKind::Revolution => "revolution",
            SurfaceKind::Extrusion => "extrusion",
            SurfaceKind::Offset => "offset",
            SurfaceKind::Other => "other",
        }
    }
}

/// Every surface kind the model holds, with its parametrisation (ISO 10303-42's).
#[derive(Debug, Clone)]
pub enum Surface {
    /// S = o + u x + v y.
    Plane {
        /// Origin and axes.
        frame: Frame,
    },
    /// S = o + r (cos u x + sin u y) + v z.
    Cylinder {
        /// Axis placement.
        frame: Frame,
        /// Radius, mm.
        radius: f64,
    },
    /// S = o + (r + v tan a)(cos u x + sin u y) + v z.
    Cone {
        /// Axis placement.
        frame: Frame,
        /// Radius at v = 0, mm.
        radius: f64,
        /// Half angle at the apex, radians.
        semi_angle: f64,
    },
    /// S = o + r cos v (cos u x + sin u y) + r sin v z, v in [-pi/2, pi/2].
    Sphere {
        /// Centre and axes.
        frame: Frame,
        /// Radius, mm.
        radius: f64,
    },
    /// S = o + (R + r cos v)(cos u x + sin u y) + r sin v z.
    Torus {
        /// Centre and axes.
        frame: Frame,
        /// Major radius R, mm.
        major: f64,
        /// Minor radius r, mm.
        minor: f64,
    },
    /// A B-spline or NURBS surface.
    Nurbs(BSplineFace),
    /// S(u, v) = rotation of C(v) by angle u about the axis through `origin` along `axis`.
    Revolution {
        /// The profile C(v).
        curve: Box<Curve>,
        /// A point of the axis.
        origin: DVec3,
        /// The axis direction.
        axis: DVec3,
        /// The profile's closed period (`Curve::closed_period`): the surface's in v.
        period: Option<f64>,
    },
    /// S(u, v) = C(u) + v dir.
    Extrusion {
        /// The profile C(u).
        curve: Box<Curve>,
        /// The extrusion vector.
        dir: DVec3,
        /// The profile's closed period (`Curve::closed_period`): the surface's in u.
        period: Option<f64>,
    },
    /// S = B + d N_B.
    Offset {
        /// The basis surface B.
        basis: Box<Surface>,
        /// The offset d along its normal, mm.
        distance: f64,
    },
}

/// A NURBS surface plus what the loop builder needs: closure (a closed direction is treated as
/// periodic with the period of its parameter range) and a lazily built sample grid for
/// point inversion without a hint.
#[derive(Debug, Clone)]
pub struct BSplineFace {
    /// The surface.
    pub nurbs: NurbsSurface,
    /// Closed in u (treated as periodic).
    pub closed_u: bool,
    /// Closed in v.
    pub closed_v: bool,
    /// Diagonal of the control net's bounding box: the length scale of the surface.
    pub size: f64,
    grid: OnceLock<SampleGrid>,
}

#[derive(Debug, Clone)]
struct SampleGrid {
    uv: Vec<DVec2>,
    p: Vec<DVec3>,
    /// At a pole (a collapsed row or column): no start for Newton, which cannot leave it.
    pole: Vec<bool>,
}

impl BSplineFace {
    /// (u, v) brought into the parameter range along its closed directions (a point past
    /// the seam of a closed B-spline is the same point one period back).
    fn wrapped(&self, u: f64, v: f64) -> (f64, f64) {
        let (u0, u1) = self.nurbs.range_u();
        let (v0, v1) = self.nurbs.range_v();
        let u = if self.closed_u && (u < u0 || u > u1) {
            wrap(u, u0, u1 - u0)
        } else {
            u
        };
        let v = if self.closed_v && (v < v0 || v > v1) {
            wrap(v, v0, v1 - v0)
        } else {
            v
        };
        (u, v)
    }

    /// A face surface for `nurbs`, its closed directions found.
    pub fn new(nurbs: NurbsSurface) -> Self {
        let (u0, u1) = nurbs.range_u();
        let (v0, v1) = nurbs.range_v();
        let scale = super::bbox_diagonal(nurbs.ctrl.iter().flatten().map(|c| c.truncate() / c.w))
            .max(1e-300);
        let tol = 1e-7 * scale;
        let closed_u = (0..=8).all(|i| {
            let v = v0 + (v1 - v0) * i as f64 / 8.0;
            nurbs.point(u0, v).distance(nurbs.point(u1, v)) < tol
        });
        let closed_v = (0..=8).all(|i| {
            let u = u0 + (u1 - u0) * i as f64 / 8.0;
            nurbs.point(u, v0).distance(nurbs.point(u, v1)) < tol
        });
        Self {
            nurbs,
            closed_u,
            closed_v,
            size: scale,
            grid: OnceLock::new(),
        }
    }

    fn grid(&self) -> &SampleGrid {
        self.grid.get_or_init(|| {
            let (su, sv) = self.nurbs.span_counts();
            let nu = (su * (self.nurbs.degree_u + 1)).clamp(8, 96);
            let nv = (sv * (self.nurbs.degree_v + 1)).clamp(8, 96);
            let (u0, u1) = self.nurbs.range_u();
            let (v0, v1) = self.nurbs.range_v();
            let mut uv = Vec::with_capacity((nu + 1) * (nv + 1));
            let mut p = Vec::with_capacity(uv.capacity());
            for i in 0..=nu {
                for j in 0..=nv {
                    let q = DVec2::new(
                        u0 + (u1 - u0) * i as f64 / nu as f64,
                        v0 + (v1 - v0) * j as f64 / nv as f64,
                    );
                    uv.push(q);
                    p.push(self.nurbs.point(q.x, q.y));
                }
            }
            // A row (column) whose samples all coincide is a pole.
            let tol = 1e-9 * self.size.max(1e-300);
            let mut pole = vec![false; p.len()];
            for i in 0..=nu {
                let row = &p[i * (nv + 1)..(i + 1) * (nv + 1)];
                if row.iter().all(|x| x.distance(row[0]) < tol) {
                    pole[i * (nv + 1)..(i + 1) * (nv + 1)]
                        .iter_mut()
                        .for_each(|f| *f = true);
                }
            }
            for j in 0..=nv {
                if (0..=nu).all(|i| p[i * (nv + 1) + j].distance(p[j]) < tol) {
                    (0..=nu).for_each(|i| pole[i * (nv + 1) + j] = true);
                }
            }
            SampleGrid { uv, p, pole }
        })
    }
}

/// A finite stand-in for an unbounded parameter range.
fn bounded(r: (f64, f64)) -> (f64, f64) {
    if r.0.is_finite() && r.1.is_finite() {
        r
    } else {
        (-1e3, 1e3)
    }
}

/// Rotation of `q` by angle `a` about the unit axis `d` through the origin, and its first two
/// derivatives with respect to `a`.
fn rotate3(q: DVec3, d: DVec3, a: f64) -> [DVec3; 3] {
    let along = d * q.dot(d);
    let perp = q - along;
    let side = d.cross(perp);
    let (s, c) = a.sin_cos();
    [
        along + perp * c + side * s,
        -perp * s + side * c,
        -perp * c - side * s,
    ]
}

impl Surface {
    /// The surface of revolution of `curve` about the axis through `origin` along `axis`,
    /// closed in v when the curve is (its period found once, here).
    pub fn revolution(curve: Curve, origin: DVec3, axis: DVec3) -> Surface {
        let period = curve.closed_period();
        Surface::Revolution {
            curve: Box::new(curve),
            origin,
            axis,
            period,
        }
    }

    /// The extrusion of `curve` along `dir`, closed in u when the curve is.
    pub fn extrusion(curve: Curve, dir: DVec3) -> Surface {
        let period = curve.closed_period();
        Surface::Extrusion {
            curve: Box::new(curve),
            dir,
            period,
        }
    }

    /// Parameter lines along which the surface is only C0 (creases): interior knots of a
    /// B-spline surface repeated at least its degree times, as (u values, v values), where the
    /// normals either side of the line differ. A mesh whose triangles straddle one misses the
    /// ridge between their samples. A knot of full multiplicity whose sides meet tangent is no
    /// crease: a rational circle's quadrants are C0 in their parameter but smooth (zoo.dev's
    /// exhaust manifold: taken for ridges, refinement asked for nodes along them every round
    /// and stopped, after 12, at 1.6 times the tolerance).
    pub fn crease_lines(&self) -> [Vec<f64>; 2] {
        let Surface::Nurbs(b) = self else {
            return [vec![], vec![]];
        };
        let n = &b.nurbs;
        let ranges = [n.range_u(), n.range_v()];
        let mut out = [
            c0_knots(&n.knots_u, n.degree_u),
            c0_knots(&n.knots_v, n.degree_v),
        ];
        for (d, lines) in out.iter_mut().enumerate() {
            let (lo, hi) = ranges[1 - d];
            let step = 1e-9 * (ranges[d].1 - ranges[d].0);
            lines.retain(|&k| {
                (0..=8).any(|i| {
                    let w = lo + (hi - lo) * (0.05 + 0.9 * i as f64 / 8.0);
                    let at = |x: f64| if d == 0 { (x, w) } else { (w, x) };
                    let (a, z) = (at(k - step), at(k + step));
                    let (na, nz) = (self.normal(a.0, a.1), self.normal(z.0, z.1));
                    // A side where the surface degenerates (no normal) says nothing.
                    na.is_finite() && nz.is_finite() && na.dot(nz) < (1e-4f64).cos()
                })
            });
        }
        out
    }

    /// Its kind.
    pub fn kind(&self) -> SurfaceKind {
        match self {
            Surface::Plane { .. } => SurfaceKind::Plane,
            Surface::Cylinder { .. } => SurfaceKind::Cylinder,
            Surface::Cone { .. } => SurfaceKind::Cone,
            Surface::Sphere { .. } => SurfaceKind::Sphere,
            Surface::Torus { .. } => SurfaceKind::Torus,
            Surface::Nurbs(_) => SurfaceKind::Bspline,
            Surface::Revolution { .. } => SurfaceKind::Revolution,
            Surface::Extrusion { .. } => SurfaceKind::Extrusion,
            Surface::Offset { .. } => SurfaceKind::Offset,
        }
    }

    /// Periods in u and v. Closed B-spline directions count as periodic, with the period of
    /// their parameter range (evaluation wraps into that range).
    pub fn periods(&self) -> [Option<f64>; 2] {
        match self {
            Surface::Plane { .. } => [None, None],
            // Swept along a closed curve, the surface closes along it.
            Surface::Extrusion { period, .. } => [*period, None],
            Surface::Cylinder { .. } | Surface::Cone { .. } | Surface::Sphere { .. } => {
                [Some(TAU), None]
            }
            Surface::Revolution { period, .. } => [Some(TAU), *period],
            Surface::Torus { .. } => [Some(TAU), Some(TAU)],
            Surface::Nurbs(b) => {
                let (u0, u1) = b.nurbs.range_u();
                let (v0, v1) = b.nurbs.range_v();
                [b.closed_u.then_some(u1 - u0), b.closed_v.then_some(v1 - v0)]
            }
            Surface::Offset { basis, .. } => basis.periods(),
        }
    }

    /// The natural parameter range, a full period in periodic directions.
    pub fn natural_range(&self) -> [(f64, f64); 2] {
        let inf = (f64::NEG_INFINITY, f64::INFINITY);
        match self {
            Surface::Plane { .. } => [inf, inf],
            Surface::Cylinder { .. } => [(0.0, TAU), inf],
            // The nappe that starts at the apex (r + v tan a = 0).
            Surface::Cone {
                radius, semi_angle, ..
            } => [(0.0, TAU), (-radius / semi_angle.tan(), f64::INFINITY)],
            Surface::Sphere { .. } => [(0.0, TAU), (-FRAC_PI_2, FRAC_PI_2)],
            Surface::Torus { .. } => [(0.0, TAU), (0.0, TAU)],
            Surface::Nurbs(b) => [b.nurbs.range_u(), b.nurbs.range_v()],
            Surface::Revolution { curve, .. } => [(0.0, TAU), curve.range()],
            Surface::Extrusion { curve, .. } => [curve.range(), inf],
            Surface::Offset { basis, .. } => basis.natural_range(),
        }
    }

    /// Point and first and second partial derivatives.
    pub fn derivs(&self, u: f64, v: f64) -> SurfaceDerivs {
        match self {
            Surface::Plane { frame } => SurfaceDerivs {
                p: frame.origin + frame.x * u + frame.y * v,
                su: frame.x,
                sv: frame.y,
                ..Default::default()
            },
            Surface::Cylinder { frame, radius } => {
                let (s, c) = u.sin_cos();
                let (x, y) = (frame.x * *radius, frame.y * *radius);
                SurfaceDerivs {
                    p: frame.origin + x * c + y * s + frame.z * v,
                    su: -x * s + y * c,
                    sv: frame.z,
                    suu: -x * c - y * s,
                    ..Default::default()
                }
            }
            Surface::Cone {
                frame,
                radius,
                semi_angle,
            } => {
                let (s, c) = u.sin_cos();
                let t = semi_angle.tan();
                let r = radius + v * t;
                let radial = frame.x * c + frame.y * s;
                let radial_u = -frame.x * s + frame.y * c;
                SurfaceDerivs {
                    p: frame.origin + radial * r + frame.z * v,
                    su: radial_u * r,
                    sv: radial * t + frame.z,
                    suu: -radial * r,
                    suv: radial_u * t,
                    svv: DVec3::ZERO,
                }
            }
            Surface::Sphere { frame, radius } => {
                let (su_, cu) = u.sin_cos();
                let (sv_, cv) = v.sin_cos();
                let radial = frame.x * cu + frame.y * su_;
                let radial_u = -frame.x * su_ + frame.y * cu;
                let r = *radius;
                SurfaceDerivs {
                    p: frame.origin + radial * (r * cv) + frame.z * (r * sv_),
                    su: radial_u * (r * cv),
                    sv: radial * (-r * sv_) + frame.z * (r * cv),
                    suu: -radial * (r * cv),
                    suv: radial_u * (-r * sv_),
                    svv: radial * (-r * cv) - frame.z * (r * sv_),
                }
            }
            Surface::Torus {
                frame,
                major,
                minor,
            } => {
                let (su_, cu) = u.sin_cos();
                let (sv_, cv) = v.sin_cos();
                let radial = frame.x * cu + frame.y * su_;
                let radial_u = -frame.x * su_ + frame.y * cu;
                let w = major + minor * cv;
                SurfaceDerivs {
                    p: frame.origin + radial * w + frame.z * (minor * sv_),
                    su: radial_u * w,
                    sv: radial * (-minor * sv_) + frame.z * (minor * cv),
                    suu: -radial * w,
                    suv: radial_u * (-minor * sv_),
                    svv: radial * (-minor * cv) - frame.z * (minor * sv_),
                }
            }
            Surface::Nurbs(b) => {
                let (u, v) = b.wrapped(u, v);
                b.nurbs.derivs(u, v)
            }
            Surface::Revolution {
                curve,
                origin,
                axis,
                period,
            } => {
                let [c, c1, c2] = curve.eval2(curve.wrapped(v, *period));
                let [p, pu, puu] = rotate3(c - *origin, *axis, u);
                let [d1, d1u, _] = rotate3(c1, *axis, u);
                let [d2, _, _] = rotate3(c2, *axis, u);
                SurfaceDerivs {
                    p: *origin + p,
                    su: pu,
                    sv: d1,
                    suu: puu,
                    suv: d1u,
                    svv: d2,
                }
            }
            Surface::Extrusion { curve, dir, period } => {
                let [c, c1, c2] = curve.eval2(curve.wrapped(u, *period));
                SurfaceDerivs {
                    p: c + *dir * v,
                    su: c1,
                    sv: *dir,
                    suu: c2,
                    ..Default::default()
                }
            }
            Surface::Offset { basis, distance } => offset_derivs(basis, *distance, u, v),
        }
    }

    /// S(u, v).
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        match self {
            Surface::Nurbs(b) => {
                let (u, v) = b.wrapped(u, v);
                b.nurbs.point(u, v)
            }
            _ => self.derivs(u, v).p,
        }
    }

    /// Unit normal S_u x S_v / |S_u x S_v|. At a pole (one tangent vanishes) the normal is
    /// taken as the limit from a nearby interior point, so it is never NaN.
    pub fn normal(&self, u: f64, v: f64) -> DVec3 {
        self.normal_from(&self.derivs(u, v), u, v)
    }

    /// [`Self::normal`] from derivatives the caller already has at (u, v) (evaluated again
    /// only at a pole).
    pub fn normal_from(&self, d: &SurfaceDerivs, u: f64, v: f64) -> DVec3 {
        let n = d.su.cross(d.sv);
        let scale = (d.su.length() + d.sv.length()).max(1e-300);
        if n.length() > 1e-10 * scale * scale {
            return n.normalize();
        }
        // Step a little into the parameter domain and retry.
        let [ru, rv] = self.natural_range();
        let mid = |r: (f64, f64), x: f64| {
            if r.0.is_finite() && r.1.is_finite() {
                (r.0 + r.1) / 2.0
            } else {
                x
            }
        };
        let (mu, mv) = (mid(ru, u), mid(rv, v));
        for k in 1..=6 {
            let f = 1e-6 * 10f64.powi(k - 1);
            let (uu, vv) = (u + (mu - u) * f, v + (mv - v) * f);
            let d = self.derivs(uu, vv);
            let n = d.su.cross(d.sv);
            if n.length() > 1e-14 {
                return n.normalize();
            }
        }
        DVec3::Z
    }

    /// Whether (u, v) lies outside the parameter range in a bounded (non-periodic) direction:
    /// where [`Self::project_boundary`] went past the range's end (the surface evaluates
    /// there at the end).
    pub fn outside_range(&self, q: DVec2) -> bool {
        let (range, periods) = (self.natural_range(), self.periods());
        (0..2).any(|d| periods[d].is_none() && (q[d] < range[d].0 || q[d] > range[d].1))
    }

    /// [`Self::project`] for a point of a face's boundary, which may lie beyond the edge of a
    /// B-spline's parameter range (an edge of a tolerant B-rep: crankshaft_acis has edges
    /// 0.17 mm off their B-spline face, outside it): where the foot is held at a bounded end
    /// of the range and the point lies beyond it along the surface, the parameter goes on
    /// past the end by the first-order step r.S_x / |S_x|^2. Two such edges that meet at a
    /// small angle then keep their order in (u, v) instead of both landing on the boundary
    /// line, one over the other. (The surface evaluates out-of-range parameters at the end.)
    pub fn project_boundary(&self, p: DVec3, hint: Option<DVec2>) -> DVec2 {
        let mut uv = self.project(p, hint);
        let Surface::Nurbs(b) = self else {
            return uv;
        };
        if self.degenerate_direction(uv.x, uv.y).is_some() {
            return uv;
        }
        let d = self.derivs(uv.x, uv.y);
        let r = p - d.p;
        let periods = self.periods();
        let range = self.natural_range();
        let mut step = DVec2::ZERO;
        for dir in 0..2 {
            let (lo, hi) = range[dir];
            if periods[dir].is_some() || !(hi > lo) {
                continue;
            }
            let tangent = if dir == 0 { d.su } else { d.sv };
            let len2 = tangent.length_squared();
            if len2 <= 0.0 {
                continue;
            }
            let s = r.dot(tangent) / len2;
            let at_low = uv[dir] <= lo + 1e-12 * (hi - lo) && s < 0.0;
            let at_high = uv[dir] >= hi - 1e-12 * (hi - lo) && s > 0.0;
            // Beyond rounding: a point on the boundary stays on it.
            if (at_low || at_high) && s.abs() * len2.sqrt() > 1e-7 * b.size {
                step[dir] = s;
            }
        }
        uv += step;
        uv
    }

    /// Parameters of the point of the surface closest to `p`. With a `hint` Newton starts
    /// there; without one it starts from the closed form (analytic kinds) or from the nearest
    /// sample of a cached grid. Periodic coordinates come back near the hint, else in the
    /// natural range.
    pub fn project(&self, p: DVec3, hint: Option<DVec2>) -> DVec2 {
        let guess = match self {
            Surface::Plane { frame } => {
                let l = frame.to_local(p);
                return DVec2::new(l.x, l.y);
            }
            Surface::Cylinder { frame, .. } => {
                let l = frame.to_local(p);
                DVec2::new(wrap(l.y.atan2(l.x), 0.0, TAU), l.z)
            }
            Surface::Cone {
                frame,
                radius,
                semi_angle,
            } => {
                let l = frame.to_local(p);
                let t = semi_angle.tan();
                let rho = l.x.hypot(l.y);
                let u = l.y.atan2(l.x);
                // The foot on the generator through the point, and on the generator of the
                // other nappe half a turn over: the nearer one in 3D. (Testing only whether
                // the first falls past the apex missed a point on the other nappe whose first
                // foot is the apex itself: a Euclid screw's cone face lies wholly there.)
                // Both measured in the point's half-plane through the axis, where the near
                // nappe's point at v lies at (r + v t, v) and the other's at -(r + v t).
                let v_near = ((rho - radius) * t + l.z) / (t * t + 1.0);
                let v_far = ((-rho - radius) * t + l.z) / (t * t + 1.0);
                let off = |side: f64, v: f64| {
                    DVec2::new(rho - side * (radius + v * t), l.z - v).length_squared()
                };
                if off(-1.0, v_far) < off(1.0, v_near) {
                    DVec2::new(wrap(u + std::f64::consts::PI, 0.0, TAU), v_far)
                } else {
                    DVec2::new(wrap(u, 0.0, TAU), v_near)
                }
            }
            Surface::Sphere { frame, .. } => {
                let l = frame.to_local(p);
                DVec2::new(wrap(l.y.atan2(l.x), 0.0, TAU), l.z.atan2(l.x.hypot(l.y)))
            }
            Surface::Torus {
                frame,
                major,
                minor,
            } => {
                let l = frame.to_local(p);
                let u = l.y.atan2(l.x);
                let rho = l.x.hypot(l.y) - major;
                let near = DVec2::new(wrap(u, 0.0, TAU), wrap(l.z.atan2(rho), 0.0, TAU));
                // The meridian on the other side of the axis: where the minor radius is the
                // larger (a spindle or horn torus, r >= R) its circle crosses the axis, and
                // the part of the surface beyond the axis (R + r cos v < 0) is reached only
                // from there. Whichever meridian's circle is nearer holds the foot point; on
                // the circle where the surface meets itself both do, and the hint decides.
                let rho_far = -l.x.hypot(l.y) - major;
                let off = |rho: f64| (rho.hypot(l.z) - minor).abs();
                let (d_near, d_far) = (off(rho), off(rho_far));
                let far = DVec2::new(
                    wrap(u + std::f64::consts::PI, 0.0, TAU),
                    wrap(l.z.atan2(rho_far), 0.0, TAU),
                );
                let tie = 1e-9 * (major + minor);
                let nearer_hint = |a: DVec2, b: DVec2, h: DVec2| {
                    let d = |q: DVec2| {
                        let du = (q.x - h.x + std::f64::consts::PI).rem_euclid(TAU)
                            - std::f64::consts::PI;
                        let dv = (q.y - h.y + std::f64::consts::PI).rem_euclid(TAU)
                            - std::f64::consts::PI;
                        du.hypot(dv)
                    };
                    d(b) < d(a)
                };
                if d_far + tie < d_near
                    || ((d_far - d_near).abs() <= tie
                        && minor >= major
                        && hint.is_some_and(|h| nearer_hint(near, far, h)))
                {
                    far
                } else {
                    near
                }
            }
            _ => {
                let start = hint.unwrap_or_else(|| self.grid_guess(p));
                let (mut uv, at_uv) = self.newton(p, start);
                if hint.is_some() {
                    // A hint may lead to a far local minimum: unless Newton ended at a true
                    // foot point (residual normal to the surface) close by, compare with a
                    // fresh start from the sample grid.
                    let d = at_uv.unwrap_or_else(|| self.derivs(uv.x, uv.y));
                    let r = d.p - p;
                    let dist = r.length();
                    // Length scale of the surface itself (not of where it sits).
                    let scale = match self {
                        Surface::Nurbs(b) => b.size,
                        _ => 1.0,
                    };
                    // A foot point within a thousandth of the surface's size is the one the
                    // hint meant: CAD edges lie that far off their faces, and most past a
                    // B-spline's range, held at its end (a test of the distance to 1e-5 of the
                    // size and of the residual without the range's ends sent 42% of
                    // ventilator_catia5's and 34% of tough2nd_sw2016's loop samples on to
                    // the grid, whose answer was never nearer).
                    let foot =
                        dist <= 1e-9 * scale || (dist <= 1e-3 * scale && self.is_foot(p, uv, &d));
                    if !foot {
                        let alt = self.newton(p, self.grid_guess(p)).0;
                        if self.point(alt.x, alt.y).distance(p) < dist - 1e-9 * scale {
                            uv = alt;
                        }
                    }
                }
                uv
            }
        };
        // The closed forms above are the exact foot points (the nearest point lies in the
        // meridian plane of p), so only the other kinds went through Newton.
        let mut uv = guess;
        let [pu, pv] = self.periods();
        if let Some(h) = hint {
            if let Some(per) = pu {
                uv.x = unwrap_near(uv.x, h.x, per);
            }
            if let Some(per) = pv {
                uv.y = unwrap_near(uv.y, h.y, per);
            }
        }
        uv
    }

    /// Parameters of the foot point Newton reaches from `hint`: the nearest point of the
    /// piece of surface around the hint, where [`Surface::project`] would take a nearer point
    /// of another sheet. A triangle's chord error is its distance from the surface it spans:
    /// stress 3:701's revolved arc passes 0.04 mm from its own generatrix circle's other arc,
    /// and the chord error measured there read 0.95 E where the face was 1.07 E away. Falls
    /// back to `project` where Newton ends off a foot point, and for the closed forms.
    pub fn project_near(&self, p: DVec3, hint: DVec2) -> DVec2 {
        if matches!(
            self,
            Surface::Plane { .. }
                | Surface::Cylinder { .. }
                | Surface::Cone { .. }
                | Surface::Sphere { .. }
                | Surface::Torus { .. }
        ) {
            return self.project(p, Some(hint));
        }
        let (uv, at_uv) = self.newton(p, hint);
        let d = at_uv.unwrap_or_else(|| self.derivs(uv.x, uv.y));
        let r = d.p - p;
        let dist = r.length();
        let tol = (1e-6 * dist).max(rounding_residual(p, dist));
        let normal =
            r.dot(d.su).abs() <= tol * d.su.length() && r.dot(d.sv).abs() <= tol * d.sv.length();
        if !normal || Self::degenerate_from(&d).is_some() {
            return self.project(p, Some(hint));
        }
        let mut uv = uv;
        let [pu, pv] = self.periods();
        if let Some(per) = pu {
            uv.x = unwrap_near(uv.x, hint.x, per);
        }
        if let Some(per) = pv {
            uv.y = unwrap_near(uv.y, hint.y, per);
        }
        uv
    }

    /// A start for Newton without a hint: the nearest non-pole sample of the cached grid
    /// (B-splines), or a guess from the profile curve (revolution, extrusion, offset).
    fn grid_guess(&self, p: DVec3) -> DVec2 {
        if let Surface::Nurbs(b) = self {
            let g = b.grid();
            let mut best = (f64::INFINITY, 0);
            for (i, q) in g.p.iter().enumerate() {
                let d = q.distance_squared(p);
                if d < best.0 && !g.pole[i] {
                    best = (d, i);
                }
            }
            return g.uv[best.1];
        }
        match self {
            // The profile point nearest p in p's meridian half-plane, and the angle to it.
            Surface::Revolution {
                curve,
                origin,
                axis,
                ..
            } => {
                let rel = p - *origin;
                let (h, rad) = (rel.dot(*axis), (rel - *axis * rel.dot(*axis)).length());
                let (a, b) = bounded(curve.range());
                let n = (curve.sample_count(a, b) * 4).clamp(32, 400);
                let mut best = (f64::INFINITY, a);
                for i in 0..=n {
                    let v = a + (b - a) * i as f64 / n as f64;
                    let c = curve.point(v) - *origin;
                    let (ch, cr) = (c.dot(*axis), (c - *axis * c.dot(*axis)).length());
                    let d = (ch - h).powi(2) + (cr - rad).powi(2);
                    if d < best.0 {
                        best = (d, v);
                    }
                }
                let c = curve.point(best.1) - *origin;
                let (cp, pp) = (c - *axis * c.dot(*axis), rel - *axis * rel.dot(*axis));
                let u = if cp.length() > 1e-300 && pp.length() > 1e-300 {
                    cp.cross(pp).dot(*axis).atan2(cp.dot(pp))
                } else {
                    0.0
                };
                DVec2::new(wrap(u, 0.0, TAU), best.1)
            }
            // The curve point nearest p seen along the extrusion, then the height.
            Surface::Extrusion { curve, dir, .. } => {
                let d = dir.normalize_or_zero();
                let flat = |x: DVec3| x - d * x.dot(d);
                let (a, b) = bounded(curve.range());
                let n = (curve.sample_count(a, b) * 4).clamp(32, 400);
                let mut best = (f64::INFINITY, a);
                for i in 0..=n {
                    let u = a + (b - a) * i as f64 / n as f64;
                    let dd = flat(curve.point(u) - p).length_squared();
                    if dd < best.0 {
                        best = (dd, u);
                    }
                }
                let v = (p - curve.point(best.1)).dot(*dir) / dir.length_squared().max(1e-300);
                DVec2::new(best.1, v)
            }
            Surface::Offset { basis, .. } => basis.project(p, None),
            // Analytic kinds never come here (closed forms); keep a safe answer anyway.
            _ => DVec2::ZERO,
        }
    }

    /// True where `uv` (with its derivatives `d`) is a foot point of `p`: the residual is
    /// normal to the surface, its tangential part a millionth of the distance or what rounding
    /// leaves, except in a direction where `uv` is held at the end of a non-periodic range
    /// (the answer there for a point past the end).
    fn is_foot(&self, p: DVec3, uv: DVec2, d: &SurfaceDerivs) -> bool {
        let r = d.p - p;
        let rl = r.length();
        let [ru, rv] = self.natural_range();
        let [pu, pv] = self.periods();
        let held = |x: f64, per: Option<f64>, r: (f64, f64)| {
            per.is_none()
                && ((x - r.0).abs() <= 1e-12 * (1.0 + r.0.abs())
                    || (x - r.1).abs() <= 1e-12 * (1.0 + r.1.abs()))
        };
        let tol = (1e-6 * rl).max(rounding_residual(p, rl));
        let ortho_u = held(uv.x, pu, ru) || r.dot(d.su).abs() <= tol * d.su.length();
        let ortho_v = held(uv.y, pv, rv) || r.dot(d.sv).abs() <= tol * d.sv.length();
        rl <= 1e-10 * (1.0 + p.length()) || (ortho_u && ortho_v)
    }

    /// Newton from `start`; where it stalls off a foot point (at a C0 knot the one-sided
    /// derivatives can point nowhere useful), restarts a little way off in each direction and
    /// keeps the best. With the derivatives at the answer where they were evaluated there
    /// (a projection's checks need them: evaluating them again was half its cost on a
    /// degree-9 B-spline).
    fn newton(&self, p: DVec3, start: DVec2) -> (DVec2, Option<SurfaceDerivs>) {
        let (uv, at_uv) = self.newton_once(p, start);
        let d = at_uv.unwrap_or_else(|| self.derivs(uv.x, uv.y));
        let foot = self.is_foot(p, uv, &d);
        if !foot {
            let [ru, rv] = self.natural_range();
            let (ru, rv) = (bounded(ru), bounded(rv));
            let mut best = ((d.p - p).length(), uv);
            for off in [
                DVec2::new(1e-3 * (ru.1 - ru.0), 0.0),
                DVec2::new(0.0, 1e-3 * (rv.1 - rv.0)),
            ] {
                for sign in [1.0, -1.0] {
                    let q = self.newton_once(p, uv + off * sign).0;
                    let dq = self.point(q.x, q.y).distance(p);
                    if dq < best.0 {
                        best = (dq, q);
                    }
                }
            }
            if best.1 != uv {
                return (best.1, None);
            }
        }
        (uv, Some(d))
    }

    /// Damped Newton on the closest-point conditions (S - p).S_u = (S - p).S_v = 0, clamped to
    /// the natural range in non-periodic directions; with the derivatives at the answer where
    /// the last iteration evaluated them there.
    fn newton_once(&self, p: DVec3, start: DVec2) -> (DVec2, Option<SurfaceDerivs>) {
        let [ru, rv] = self.natural_range();
        let [pu, pv] = self.periods();
        let clamp = |q: DVec2| {
            DVec2::new(
                if pu.is_some() {
                    q.x
                } else {
                    q.x.clamp(ru.0, ru.1)
                },
                if pv.is_some() {
                    q.y
                } else {
                    q.y.clamp(rv.0, rv.1)
                },
            )
        };
        let mut uv = clamp(start);
        // The first iteration's derivatives, unless the start moves off a pole.
        let mut next = Some(self.derivs(uv.x, uv.y));
        // Newton cannot leave a pole (one tangent vanishes there): start just off it, at the
        // best of a scan of the coordinate the pole does not fix.
        if let Some(d) = next.as_ref().and_then(Self::degenerate_from) {
            next = None;
            let e = 1 - d;
            let (rd, re) = if d == 0 { (ru, rv) } else { (rv, ru) };
            let (lo, hi) = bounded(re);
            let delta = 1e-3 * (hi - lo);
            let off = if uv[e] + delta <= hi { delta } else { -delta };
            let (a, b) = bounded(rd);
            let mut best = (f64::INFINITY, uv);
            for k in 0..64 {
                let mut q = uv;
                q[d] = a + (b - a) * (k as f64 + 0.5) / 64.0;
                q[e] += off;
                let dq = self.point(q.x, q.y).distance_squared(p);
                if dq < best.0 {
                    best = (dq, q);
                }
            }
            uv = clamp(best.1);
        }
        let mut dist = self.point(uv.x, uv.y).distance_squared(p);
        let mut last = None;
        for _ in 0..50 {
            let d = next.take().unwrap_or_else(|| self.derivs(uv.x, uv.y));
            last = None;
            let r = d.p - p;
            let g = DVec2::new(r.dot(d.su), r.dot(d.sv));
            // Converged: the residual is normal to the surface (or nil) to rounding, in each
            // direction not held at the end of the range.
            let rl = r.length();
            let noise = (1e-10 * rl).max(rounding_residual(p, rl));
            // A direction held at the end of the range, the descent pointing out of it: the
            // foot is on that side of the range (an edge a little past a B-spline face's end),
            // and only the other direction may move. Stepping in both, every iteration's line
            // search failed (36 evaluations each, then restarts): 31 million evaluations for
            // tough2nd_sw2016's loops, whose edges run 1e-4 mm past their faces; 1.6 million
            // now, and the file reads in 1.7 s instead of 5.0.
            let held = |x: f64, gx: f64, per: Option<f64>, r: (f64, f64)| {
                per.is_none() && ((x <= r.0 && gx > 0.0) || (x >= r.1 && gx < 0.0))
            };
            let (held_u, held_v) = (held(uv.x, g.x, pu, ru), held(uv.y, g.y, pv, rv));
            if rl <= 1e-300
                || ((held_u || g.x.abs() <= noise * d.su.length())
                    && (held_v || g.y.abs() <= noise * d.sv.length()))
            {
                last = Some(d);
                break;
            }
            let a = d.su.length_squared() + r.dot(d.suu);
            let b = d.su.dot(d.sv) + r.dot(d.suv);
            let c = d.sv.length_squared() + r.dot(d.svv);
            let det = a * c - b * b;
            // Newton where the distance is locally convex; otherwise (or when Newton does
            // not improve, e.g. across a C0 knot whose one-sided derivatives mislead) a
            // Gauss-Newton step per direction. In one direction only where the other is held.
            let gu = d.su.length_squared().max(1e-300);
            let gv = d.sv.length_squared().max(1e-300);
            let free = |s: DVec2| {
                DVec2::new(
                    if held_u { 0.0 } else { s.x },
                    if held_v { 0.0 } else { s.y },
                )
            };
            let descent = free(DVec2::new(-g.x / gu, -g.y / gv));
            let newton = if held_u || held_v {
                let (h, gh) = if held_u { (c, g.y) } else { (a, g.x) };
                (h > 0.0).then(|| {
                    free(if held_u {
                        DVec2::new(0.0, -gh / h)
                    } else {
                        DVec2::new(-gh / h, 0.0)
                    })
                })
            } else {
                (det.abs() > 1e-300 && a > 0.0 && det > 0.0)
                    .then(|| DVec2::new(-(c * g.x - b * g.y) / det, -(a * g.y - b * g.x) / det))
            };
            // At a knot evaluation takes the span to the right; the left one may point home.
            // (Evaluated only when the other two steps fail: it costs a derivative.)
            let at = uv;
            let left = move || {
                let h = DVec2::new(
                    1e-9 * (ru.1 - ru.0).abs().clamp(1e-9, 1e9),
                    1e-9 * (rv.1 - rv.0).abs().clamp(1e-9, 1e9),
                );
                let dl = self.derivs(at.x - h.x, at.y - h.y);
                let gl = DVec2::new(r.dot(dl.su), r.dot(dl.sv));
                DVec2::new(
                    -gl.x / dl.su.length_squared().max(1e-300),
                    -gl.y / dl.sv.length_squared().max(1e-300),
                )
            };
            let mut improved = false;
            let before = uv;
            // No step longer than a quarter period or half the range: near a pole a tangent
            // nearly vanishes and the raw step would fly off.
            let limit = |x: f64, per: Option<f64>, r: (f64, f64)| {
                let m = per.map(|p| 0.25 * p).unwrap_or_else(|| {
                    if r.0.is_finite() && r.1.is_finite() {
                        0.5 * (r.1 - r.0)
                    } else {
                        f64::INFINITY
                    }
                });
                x.clamp(-m, m)
            };
            for k in 0..3 {
                let first = match k {
                    0 => newton,
                    1 => Some(descent),
                    _ => Some(left()),
                };
                let Some(mut step) = first.filter(|s| s.is_finite()) else {
                    continue;
                };
                step = DVec2::new(limit(step.x, pu, ru), limit(step.y, pv, rv));
                for _ in 0..12 {
                    let cand = clamp(uv + step);
                    let dn = self.point(cand.x, cand.y).distance_squared(p);
                    if dn < dist {
                        improved = true;
                        uv = cand;
                        dist = dn;
                        break;
                    }
                    step *= 0.5;
                }
                if improved {
                    break;
                }
            }
            // Done when nothing improves or the parameters stop moving.
            if !improved {
                last = Some(d);
                break;
            }
            if (uv - before).length() <= 1e-13 * (1.0 + uv.length()) {
                break;
            }
        }
        (uv, last)
    }

    /// True where S_u or S_v (nearly) vanishes: a pole of the parametrisation, where u (or v)
    /// does not determine the point.
    pub fn degenerate_direction(&self, u: f64, v: f64) -> Option<usize> {
        Self::degenerate_from(&self.derivs(u, v))
    }

    /// [`Self::degenerate_direction`] from derivatives the caller already has.
    pub fn degenerate_from(d: &SurfaceDerivs) -> Option<usize> {
        let (a, b) = (d.su.length(), d.sv.length());
        let scale = a.max(b).max(1e-300);
        if a < 1e-7 * scale {
            Some(0)
        } else if b < 1e-7 * scale {
            Some(1)
        } else {
            None
        }
    }
}

/// The tangential residual rounding leaves at a foot point, a distance `rl` from `p`: that of
/// the residual itself, and that below which a step removing it (it shortens the distance by
/// t^2 / 2 rl) is lost in the rounding of the distance, about 1e-15 |p|. Newton that asks for
/// less can only fail its line search: 36 point evaluations per projection, 1.7 of the 2.2
/// million reading ventilator_catia5 took.
fn rounding_residual(p: DVec3, rl: f64) -> f64 {
    let scale = 1.0 + p.length();
    (1e-12 * scale).max((1e-14 * scale * rl).sqrt())
}

/// Offset surface derivatives. First derivatives are exact (Weingarten: N_u from S_uu, S_uv);
/// second derivatives would need third derivatives of the basis, so they are central
/// differences of the exact first derivatives.
fn offset_derivs(basis: &Surface, dist: f64, u: f64, v: f64) -> SurfaceDerivs {
    let first = |u: f64, v: f64| {
        let d = basis.derivs(u, v);
        let n = d.su.cross(d.sv);
        let len = n.length();
        if len < 1e-300 {
            return (d.p, d.su, d.sv);
        }
        let nn = n / len;
        let nu = d.suu.cross(d.sv) + d.su.cross(d.suv);
        let nv = d.suv.cross(d.sv) + d.su.cross(d.svv);
        let dnu = (nu - nn * nn.dot(nu)) / len;
        let dnv = (nv - nn * nn.dot(nv)) / len;
        (d.p + nn * dist, d.su + dnu * dist, d.sv + dnv * dist)
    };
    let (p, su, sv) = first(u, v);
    let h = 1e-5;
    let (_, su_p, sv_p) = first(u + h, v);
    let (_, su_m, sv_m) = first(u - h, v);
    let (_, su_q, sv_q) = first(u, v + h);
    let (_, su_r, sv_r) = first(u, v - h);
    SurfaceDerivs {
        p,
        su,
        sv,
        suu: (su_p - su_m) / (2.0 * h),
        suv: ((sv_p - sv_m) + (su_q - su_r)) / (4.0 * h),
        svv: (sv_q - sv_r) / (2.0 * h),
    }
}

/// Interior knots of multiplicity at least `degree` (where a B-spline is C0 or less).
fn c0_knots(knots: &[f64], degree: usize) -> Vec<f64> {
    let (Some(&first), Some(&last)) = (knots.first(), knots.last()) else {
        return vec![];
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < knots.len() {
        let mut j = i;
        while j < knots.len() && knots[j] == knots[i] {
            j += 1;
        }
        if knots[i] > first && knots[i] < last && j - i >= degree.max(1) {
            out.push(knots[i]);
        }
        i = j;
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geom::nurbs::NurbsCurve;

    /// A flat patch (0..10 mm over parameters 0..1): a point 0.5 mm beyond its u = 0 side
    /// projects onto that side, and as a boundary point 0.05 past it (first order, exact on
    /// a plane); a point on the side, or off the patch along its normal, projects as before.
    #[test]
    fn boundary_points_beyond_a_bspline_go_past_its_range() {
        let pts: Vec<Vec<DVec3>> = (0..2)
            .map(|i| {
                (0..2)
                    .map(|j| DVec3::new(10.0 * i as f64, 10.0 * j as f64, 0.0))
                    .collect()
            })
            .collect();
        let n = NurbsSurface::new(
            1,
            1,
            vec![0.0, 0.0, 1.0, 1.0],
            vec![0.0, 0.0, 1.0, 1.0],
            &pts,
            &[],
        )
        .unwrap();
        let s = Surface::Nurbs(BSplineFace::new(n));
        let beyond = DVec3::new(-0.5, 5.0, 0.0);
        assert!(s.project(beyond, None).distance(DVec2::new(0.0, 0.5)) < 1e-12);
        assert!(
            s.project_boundary(beyond, None)
                .distance(DVec2::new(-0.05, 0.5))
                < 1e-12
        );
        let on = DVec3::new(0.0, 5.0, 0.0);
        assert!(s.project_boundary(on, None).distance(DVec2::new(0.0, 0.5)) < 1e-12);
        let above = DVec3::new(3.0, 5.0, 2.0);
        assert!(
            s.project_boundary(above, None)
                .distance(DVec2::new(0.3, 0.5))
                < 1e-12
        );
    }

    /// Edge samples lie off their faces (up to the file's tolerance) and past a B-spline's
    /// range: from a hint a sample's foot point comes back as from the sample grid, and
    /// Newton stops there. Its stop and foot test allow what rounding leaves of the residual;
    /// asked for less, the line search failed through 36 evaluations per projection, and the
    /// hint was dropped for the grid whenever the point lay 1e-5 of the size off the surface.
    #[test]
    fn off_surface_points_project_from_a_hint_as_from_scratch() {
        let s = Surface::Nurbs(BSplineFace::new(crate::geom::nurbs::tests::test_surface(
            true, 3,
        )));
        let [(u0, u1), (v0, v1)] = s.natural_range();
        let size = match &s {
            Surface::Nurbs(b) => b.size,
            _ => unreachable!(),
        };
        for (fu, fv) in [
            (0.3, 0.4),
            (0.71, 0.18),
            (0.5, 0.93),
            (1.0, 0.6),
            (0.25, 0.0),
        ] {
            let uv = DVec2::new(u0 + fu * (u1 - u0), v0 + fv * (v1 - v0));
            let d = s.derivs(uv.x, uv.y);
            let normal = d.su.cross(d.sv).normalize();
            for off in [0.0, 1e-7, 1e-5, 1e-4] {
                let p = d.p + normal * (off * size);
                let hint = uv + DVec2::new(0.01 * (u1 - u0), -0.01 * (v1 - v0));
                let from_hint = s.project(p, Some(hint));
                let fresh = s.project(p, None);
                let at = |q: DVec2| s.point(q.x, q.y);
                assert!(
                    at(from_hint).distance(at(fresh)) < 1e-9 * size,
                    "({fu}, {fv}) {off}: {from_hint} from the hint, {fresh} from the grid"
                );
                assert!(
                    at(from_hint).distance(p) <= off * size * (1.0 + 1e-6) + 1e-12 * size,
                    "({fu}, {fv}) {off}: not the foot point"
                );
                let dq = s.derivs(from_hint.x, from_hint.y);
                assert!(s.is_foot(p, from_hint, &dq), "({fu}, {fv}) {off}");
            }
        }
    }

    /// A curved patch (a quadratic bump over 10 x 10 mm): points past its u = 1 side, above
    /// and below it, project onto that side, at the v a dense scan of the side finds, in a
    /// step or two once there (the held direction does not stop the other from moving).
    #[test]
    fn points_past_a_curved_patch_project_onto_its_side() {
        let pts: Vec<Vec<DVec3>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| {
                        let z = if (i, j) == (1, 1) {
                            4.0
                        } else {
                            (i + 2 * j) as f64 * 0.3
                        };
                        DVec3::new(5.0 * i as f64, 5.0 * j as f64, z)
                    })
                    .collect()
            })
            .collect();
        let k = vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let s = Surface::Nurbs(BSplineFace::new(
            NurbsSurface::new(2, 2, k.clone(), k, &pts, &[]).unwrap(),
        ));
        for p in [
            DVec3::new(10.4, 3.0, 2.0),
            DVec3::new(11.0, 7.5, -1.0),
            DVec3::new(10.01, 0.5, 0.7),
        ] {
            let q = s.project(p, Some(DVec2::new(0.5, 0.5)));
            let scan = (0..=20000)
                .map(|i| i as f64 / 20000.0)
                .min_by(|a, b| {
                    let d = |v: f64| s.point(1.0, v).distance(p);
                    d(*a).total_cmp(&d(*b))
                })
                .unwrap();
            assert!((q.x - 1.0).abs() < 1e-12, "{p}: u {}", q.x);
            assert!((q.y - scan).abs() < 1e-4, "{p}: v {} against {scan}", q.y);
        }
    }

    /// A triple interior knot of a cubic is a crease; a double one is not; the ends never.
    #[test]
    fn creases_are_knot_lines_where_the_normal_turns() {
        // Along u, a quadratic of two knot spans joined at u = 1 with full multiplicity;
        // along v, a 10 mm extrusion. `rational`: two quadrants of a rational circle (smooth
        // across u = 1); else two parabolic arcs meeting at a corner (a crease).
        let surface = |rational: bool| {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            let ring = if rational {
                [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (-1.0, 1.0), (-1.0, 0.0)]
            } else {
                // The tangent turns at (0, 1), from -x to -x + y.
                [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (-1.0, 2.0), (-2.0, 2.0)]
            };
            let pts: Vec<Vec<DVec3>> = ring
                .iter()
                .map(|&(x, y)| (0..2).map(|j| DVec3::new(x, y, 10.0 * j as f64)).collect())
                .collect();
            let w: Vec<Vec<f64>> = if rational {
                [1.0, h, 1.0, h, 1.0].iter().map(|&w| vec![w, w]).collect()
            } else {
                vec![]
            };
            let ku = vec![0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 2.0];
            let kv = vec![0.0, 0.0, 1.0, 1.0];
            Surface::Nurbs(BSplineFace::new(
                NurbsSurface::new(2, 1, ku, kv, &pts, &w).unwrap(),
            ))
        };
        let none: [Vec<f64>; 2] = [vec![], vec![]];
        assert_eq!(surface(true).crease_lines(), none);
        assert_eq!(surface(false).crease_lines(), [vec![1.0], vec![]]);
    }

    #[test]
    fn c0_knots_are_interior_knots_repeated_degree_times() {
        let k = [
            0.0, 0.0, 0.0, 0.0, 0.3, 0.3, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0,
        ];
        assert_eq!(c0_knots(&k, 3), vec![0.5]);
        assert_eq!(c0_knots(&k, 2), vec![0.3, 0.5]);
        assert!(c0_knots(&[], 3).is_empty());
    }

    pub(crate) fn skew_frame() -> Frame {
        Frame::from_axis_ref(
            DVec3::new(1.0, -2.0, 0.5),
            Some(DVec3::new(0.2, 0.3, 1.0)),
            Some(DVec3::new(1.0, 0.1, 0.0)),
        )
    }

    /// One surface of every kind, each with a few interior sample points.
    pub(crate) fn all_kinds() -> Vec<(Surface, Vec<(f64, f64)>)> {
        let f = skew_frame();
        let profile = Curve::Nurbs(
            NurbsCurve::new(
                2,
                vec![0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0],
                &[
                    DVec3::new(3.0, 0.0, 0.0),
                    DVec3::new(4.0, 0.0, 1.0),
                    DVec3::new(3.5, 0.0, 2.0),
                    DVec3::new(5.0, 0.0, 3.0),
                ],
                &[],
            )
            .unwrap(),
        );
        let nurbs = crate::geom::nurbs::tests::test_surface(true, 3);
        let interior = vec![(0.3, 0.4), (1.2, 0.7), (2.5, 0.2), (4.0, 0.9)];
        let unit = vec![(0.15, 0.3), (0.45, 0.7), (0.8, 0.55), (0.62, 0.12)];
        vec![
            (Surface::Plane { frame: f }, interior.clone()),
            (
                Surface::Cylinder {
                    frame: f,
                    radius: 2.0,
                },
                interior.clone(),
            ),
            (
                Surface::Cone {
                    frame: f,
                    radius: 2.0,
                    semi_angle: 0.4,
                },
                interior.clone(),
            ),
            (
                Surface::Sphere {
                    frame: f,
                    radius: 3.0,
                },
                vec![(0.3, 0.4), (1.2, -0.7), (2.5, 1.2), (4.0, -0.2)],
            ),
            (
                Surface::Torus {
                    frame: f,
                    major: 5.0,
                    minor: 1.5,
                },
                interior.clone(),
            ),
            (Surface::Nurbs(BSplineFace::new(nurbs)), unit.clone()),
            (
                Surface::revolution(
                    profile.clone(),
                    DVec3::new(0.0, 0.5, 0.0),
                    DVec3::new(0.0, 0.0, 1.0),
                ),
                unit.iter().map(|&(u, v)| (u * 6.0, v)).collect(),
            ),
            (
                Surface::extrusion(profile, DVec3::new(0.2, 1.0, 0.3)),
                unit.clone(),
            ),
            (
                Surface::Offset {
                    basis: Box::new(Surface::Torus {
                        frame: f,
                        major: 5.0,
                        minor: 1.5,
                    }),
                    distance: 0.3,
                },
                interior.clone(),
            ),
        ]
    }

    #[test]
    fn every_surface_kind_has_derivatives_matching_finite_differences() {
        for (s, pts) in all_kinds() {
            let h = 1e-5;
            for (u, v) in pts {
                let d = s.derivs(u, v);
                let (a, b) = (s.derivs(u + h, v), s.derivs(u - h, v));
                let (c, e) = (s.derivs(u, v + h), s.derivs(u, v - h));
                let tol = |x: DVec3| 1e-4 * (1.0 + x.length());
                let k = s.kind().name();
                assert!(
                    (s.point(u, v) - d.p).length() < 1e-12 * (1.0 + d.p.length()),
                    "{k} point"
                );
                assert!(
                    (d.su - (a.p - b.p) / (2.0 * h)).length() < tol(d.su),
                    "{k} S_u"
                );
                assert!(
                    (d.sv - (c.p - e.p) / (2.0 * h)).length() < tol(d.sv),
                    "{k} S_v"
                );
                assert!(
                    (d.suu - (a.su - b.su) / (2.0 * h)).length() < tol(d.suu),
                    "{k} S_uu"
                );
                assert!(
                    (d.svv - (c.sv - e.sv) / (2.0 * h)).length() < tol(d.svv),
                    "{k} S_vv"
                );
                assert!(
                    (d.suv - (a.sv - b.sv) / (2.0 * h)).length() < tol(d.suv),
                    "{k} S_uv"
                );
                assert!(
                    (d.suv - (c.su - e.su) / (2.0 * h)).length() < tol(d.suv),
                    "{k} S_vu"
                );
            }
        }
    }

    #[test]
    fn every_surface_kind_inverts_its_own_points() {
        for (s, pts) in all_kinds() {
            for (u, v) in pts {
                let p = s.point(u, v);
                for hint in [None, Some(DVec2::new(u + 0.05, v - 0.03))] {
                    let q = s.project(p, hint);
                    let err = s.point(q.x, q.y).distance(p);
                    assert!(
                        err < 1e-8,
                        "{} at ({u},{v}) hint {hint:?}: {err}",
                        s.kind().name()
                    );
                }
            }
        }
    }

    #[test]
    fn normals_are_finite_at_sphere_poles_and_cone_apex() {
        let f = Frame::WORLD;
        let sphere = Surface::Sphere {
            frame: f,
            radius: 2.0,
        };
        assert!((sphere.normal(0.3, FRAC_PI_2) - DVec3::Z).length() < 1e-4);
        assert!((sphere.normal(1.3, -FRAC_PI_2) + DVec3::Z).length() < 1e-4);
        assert_eq!(sphere.degenerate_direction(0.3, FRAC_PI_2), Some(0));
        let cone = Surface::Cone {
            frame: f,
            radius: 1.0,
            semi_angle: std::f64::consts::FRAC_PI_4,
        };
        let apex_v = -1.0; // r + v tan(a) = 0
        assert!(cone.normal(0.7, apex_v).is_finite());
        assert_eq!(cone.degenerate_direction(0.7, apex_v), Some(0));
    }
}
