//! Curves: C(t), C'(t), C''(t), natural range, period and point inversion.
//!
//! Parametrisations are those of ISO 10303-42 (circle: angle in radians from the frame's x
//! axis; line: t times the direction vector, magnitude included). The same type also carries
//! 2D parameter-space curves (pcurves), with z = 0.

use super::nurbs::NurbsCurve;
use super::{Frame, wrap};
use glam::{DVec2, DVec3};
use std::f64::consts::TAU;
use std::sync::Arc;

/// Every curve kind the model holds, with its parametrisation.
#[derive(Debug, Clone)]
pub enum Curve {
    /// C(t) = origin + t dir.
    Line {
        /// A point of the line.
        origin: DVec3,
        /// Its direction (t is the distance along it when unit).
        dir: DVec3,
    },
    /// C(t) = o + r (cos t x + sin t y).
    Circle {
        /// Centre and plane.
        frame: Frame,
        /// Radius, mm.
        radius: f64,
    },
    /// C(t) = o + a cos t x + b sin t y.
    Ellipse {
        /// Centre and axes.
        frame: Frame,
        /// Semi-axis along x.
        a: f64,
        /// Semi-axis along y.
        b: f64,
    },
    /// C(t) = o + a cosh t x + b sinh t y.
    Hyperbola {
        /// Centre and axes.
        frame: Frame,
        /// Semi-axis along x.
        a: f64,
        /// Semi-axis along y.
        b: f64,
    },
    /// C(t) = o + f t^2 x + 2 f t y.
    Parabola {
        /// Vertex and axes.
        frame: Frame,
        /// Focal distance.
        focal: f64,
    },
    /// A (rational) B-spline.
    Nurbs(NurbsCurve),
    /// Piecewise linear, `C(i) = points[i]`, t in `[0, n - 1]`.
    Polyline(Vec<DVec3>),
    /// Segments joined end to end; segment i covers t in [i, i + 1].
    Composite(Vec<CompositeSegment>),
    /// A curve given in a surface's parameter space: C(t) = S(pcurve(t)).
    OnSurface {
        /// The surface.
        surface: Arc<super::Surface>,
        /// The curve in its (u, v).
        pcurve: Box<Curve>,
    },
}

/// One piece of a composite curve: `curve` on `[t0, t1]`, reversed when `!forward`.
#[derive(Debug, Clone)]
pub struct CompositeSegment {
    /// The piece's curve.
    pub curve: Curve,
    /// Where the piece starts on it.
    pub t0: f64,
    /// Where it ends.
    pub t1: f64,
    /// Run from t0 to t1 (else backwards).
    pub forward: bool,
}

impl CompositeSegment {
    /// The piece of a non-empty composite that holds its parameter `t` (piece i runs over
    /// [i, i + 1]), with the piece curve's own parameter there and its rate d(local)/dt.
    fn at(segs: &[CompositeSegment], t: f64) -> (&CompositeSegment, f64, f64) {
        let t = t.clamp(0.0, segs.len() as f64);
        let i = (t.floor() as usize).min(segs.len() - 1);
        let seg = &segs[i];
        let (lt, scale) = seg.local(t - i as f64);
        (seg, lt, scale)
    }

    fn local(&self, s: f64) -> (f64, f64) {
        let dt = self.t1 - self.t0;
        if self.forward {
            (self.t0 + s * dt, dt)
        } else {
            (self.t1 - s * dt, -dt)
        }
    }
}

impl Curve {
    /// Human-readable kind, as used in reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Curve::Line { .. } => "line",
            Curve::Circle { .. } => "circle",
            Curve::Ellipse { .. } => "ellipse",
            Curve::Hyperbola { .. } => "hyperbola",
            Curve::Parabola { .. } => "parabola",
            Curve::Nurbs(_) => "bspline",
            Curve::Polyline(_) => "polyline",
            Curve::Composite(_) => "composite",
            Curve::OnSurface { .. } => "pcurve",
        }
    }

    /// The natural parameter range (infinite for unbounded conics and lines).
    pub fn range(&self) -> (f64, f64) {
        match self {
            Curve::Line { .. } | Curve::Hyperbola { .. } | Curve::Parabola { .. } => {
                (f64::NEG_INFINITY, f64::INFINITY)
            }
            Curve::Circle { .. } | Curve::Ellipse { .. } => (0.0, TAU),
            Curve::Nurbs(n) => n.range(),
            Curve::Polyline(p) => (0.0, (p.len().max(1) - 1) as f64),
            Curve::Composite(s) => (0.0, s.len() as f64),
            Curve::OnSurface { pcurve, .. } => pcurve.range(),
        }
    }

    /// The period of a periodic parametrisation (circles and ellipses).
    pub fn period(&self) -> Option<f64> {
        match self {
            Curve::Circle { .. } | Curve::Ellipse { .. } => Some(TAU),
            _ => None,
        }
    }

    /// The period of a closed curve: a periodic one's, or the length of the parameter range
    /// of a bounded curve that ends where it starts (a closed B-spline profile, a trimmed
    /// full circle), within a millionth of its size. A surface swept along such a curve is
    /// periodic in that direction.
    pub fn closed_period(&self) -> Option<f64> {
        if let Some(p) = self.period() {
            return Some(p);
        }
        let (a, b) = self.range();
        if !(a.is_finite() && b.is_finite() && b > a) {
            return None;
        }
        let (start, end) = (self.point(a), self.point(b));
        let size = [0.25, 0.5, 0.75]
            .iter()
            .map(|f| self.point(a + (b - a) * f).distance(start))
            .fold(0.0, f64::max);
        (size > 0.0 && start.distance(end) <= 1e-6 * size).then_some(b - a)
    }

    /// `t` brought into the parameter range of a closed bounded curve whose `closed_period`
    /// is `period` (past its end is the same point one period back); periodic curves and
    /// open ones take `t` as it is.
    pub fn wrapped(&self, t: f64, period: Option<f64>) -> f64 {
        if self.period().is_some() {
            return t;
        }
        let (a, b) = self.range();
        match period {
            Some(p) if t < a || t > b => super::wrap(t, a, p),
            _ => t,
        }
    }

    /// C(t), C'(t), C''(t).
    pub fn eval2(&self, t: f64) -> [DVec3; 3] {
        match self {
            Curve::Line { origin, dir } => [*origin + *dir * t, *dir, DVec3::ZERO],
            Curve::Circle { frame, radius } => {
                let (s, c) = t.sin_cos();
                let (x, y) = (frame.x * *radius, frame.y * *radius);
                [frame.origin + x * c + y * s, -x * s + y * c, -x * c - y * s]
            }
            Curve::Ellipse { frame, a, b } => {
                let (s, c) = t.sin_cos();
                let (x, y) = (frame.x * *a, frame.y * *b);
                [frame.origin + x * c + y * s, -x * s + y * c, -x * c - y * s]
            }
            Curve::Hyperbola { frame, a, b } => {
                let (ch, sh) = (t.cosh(), t.sinh());
                let (x, y) = (frame.x * *a, frame.y * *b);
                [
                    frame.origin + x * ch + y * sh,
                    x * sh + y * ch,
                    x * ch + y * sh,
                ]
            }
            Curve::Parabola { frame, focal } => {
                let (x, y) = (frame.x * *focal, frame.y * *focal);
                [
                    frame.origin + x * t * t + y * 2.0 * t,
                    x * 2.0 * t + y * 2.0,
                    x * 2.0,
                ]
            }
            Curve::Nurbs(n) => n.eval2(t),
            Curve::Polyline(p) => {
                if p.len() < 2 {
                    return [
                        p.first().copied().unwrap_or(DVec3::ZERO),
                        DVec3::ZERO,
                        DVec3::ZERO,
                    ];
                }
                let t = t.clamp(0.0, (p.len() - 1) as f64);
                let i = (t.floor() as usize).min(p.len() - 2);
                let s = t - i as f64;
                let d = p[i + 1] - p[i];
                [p[i] + d * s, d, DVec3::ZERO]
            }
            Curve::Composite(segs) => {
                if segs.is_empty() {
                    return [DVec3::ZERO; 3];
                }
                let (seg, lt, scale) = CompositeSegment::at(segs, t);
                let [p, d1, d2] = seg.curve.eval2(lt);
                [p, d1 * scale, d2 * scale * scale]
            }
            Curve::OnSurface { surface, pcurve } => {
                let [q, q1, q2] = pcurve.eval2(t);
                let d = surface.derivs(q.x, q.y);
                let c1 = d.su * q1.x + d.sv * q1.y;
                let c2 = d.suu * q1.x * q1.x
                    + d.suv * 2.0 * q1.x * q1.y
                    + d.svv * q1.y * q1.y
                    + d.su * q2.x
                    + d.sv * q2.y;
                [d.p, c1, c2]
            }
        }
    }

    /// C(t).
    pub fn point(&self, t: f64) -> DVec3 {
        match self {
            Curve::Nurbs(n) => n.point(t),
            Curve::Composite(segs) if !segs.is_empty() => {
                let (seg, lt, _) = CompositeSegment::at(segs, t);
                seg.curve.point(lt)
            }
            Curve::OnSurface { surface, pcurve } => {
                let q = pcurve.point(t);
                surface.point(q.x, q.y)
            }
            _ => self.eval2(t)[0],
        }
    }

    /// Uniform samples of the parameter interval used to seed point inversion and to draw
    /// boundaries; more for curves that bend more.
    pub fn sample_count(&self, t0: f64, t1: f64) -> usize {
        let dt = (t1 - t0).abs();
        match self {
            Curve::Line { .. } => 1,
            Curve::Polyline(p) => p.len().saturating_sub(1).max(1),
            Curve::Circle { .. } | Curve::Ellipse { .. } => {
                ((dt / (TAU / 32.0)).ceil() as usize).max(2)
            }
            Curve::Nurbs(n) => {
                let (a, b) = n.range();
                let frac = (dt / (b - a)).min(1.0);
                ((n.span_count() * (n.degree + 1)) as f64 * frac)
                    .ceil()
                    .clamp(4.0, 400.0) as usize
            }
            Curve::Composite(s) => (s.len() * 8).min(800),
            _ => 16,
        }
    }

    /// Parameter of the point of the curve closest to `p`, searched in `[t0, t1]` (or the
    /// natural range when `None`), starting from the best of uniform samples.
    pub fn project(&self, p: DVec3, range: Option<(f64, f64)>) -> f64 {
        if let (Some(period), Curve::Circle { frame, .. } | Curve::Ellipse { frame, .. }) =
            (self.period(), self)
        {
            let l = frame.to_local(p);
            let mut t = match self {
                Curve::Ellipse { a, b, .. } => (l.y / b).atan2(l.x / a),
                _ => l.y.atan2(l.x),
            };
            t = wrap(t, 0.0, period);
            if matches!(self, Curve::Ellipse { .. }) {
                t = self.newton(p, t, (f64::NEG_INFINITY, f64::INFINITY));
            }
            if let Some((a, _)) = range {
                t = wrap(t, a - 1e-9, period);
            }
            return t;
        }
        // Hyperbolas and parabolas from their own coordinates (the foot of a point on the
        // curve exactly, else a start Newton refines): a search over uniform samples of an
        // unbounded range found only t = 0 on a hyperbola, where Newton's step is a hundred
        // times too long, and a vertex at t = 0.605 was taken to be at 0 (stress 2:603).
        if let Curve::Hyperbola { frame, b, .. } | Curve::Parabola { frame, focal: b } = self {
            let l = frame.to_local(p);
            let t = match self {
                Curve::Hyperbola { .. } => (l.y / b).asinh(),
                _ => l.y / (2.0 * b),
            };
            let (a, z) = match range {
                Some((a, z)) => (a.min(z), a.max(z)),
                None => (f64::NEG_INFINITY, f64::INFINITY),
            };
            return self.newton(p, t.clamp(a, z), (a, z));
        }
        if let Curve::Line { origin, dir } = self {
            let t = (p - *origin).dot(*dir) / dir.length_squared();
            return match range {
                Some((a, b)) => t.clamp(a.min(b), a.max(b)),
                None => t,
            };
        }
        let (a, b) = match range {
            Some((a, b)) => (a.min(b), a.max(b)),
            None => self.range(),
        };
        let (a, b) = if a.is_finite() && b.is_finite() {
            (a, b)
        } else {
            (-1e3, 1e3)
        };
        let n = (self.sample_count(a, b) * 4).clamp(16, 2000);
        let mut best = (f64::INFINITY, a);
        for i in 0..=n {
            let t = a + (b - a) * i as f64 / n as f64;
            let d = self.point(t).distance_squared(p);
            if d < best.0 {
                best = (d, t);
            }
        }
        self.newton(p, best.1, (a, b))
    }

    /// Newton iterations on (C(t) - p) . C'(t) = 0, kept inside `[a, b]`.
    fn newton(&self, p: DVec3, mut t: f64, (a, b): (f64, f64)) -> f64 {
        let mut best = (self.point(t).distance_squared(p), t);
        for _ in 0..40 {
            let [c, d1, d2] = self.eval2(t);
            let r = c - p;
            let g = r.dot(d1);
            let h = d1.length_squared() + r.dot(d2);
            if !(h.abs() > 1e-300) {
                break;
            }
            let mut step = -g
                / if h > 0.0 {
                    h
                } else {
                    d1.length_squared().max(1e-300)
                };
            let mut improved = false;
            for _ in 0..8 {
                let tn = (t + step).clamp(a, b);
                let dn = self.point(tn).distance_squared(p);
                if dn <= best.0 {
                    best = (dn, tn);
                    improved = true;
                    t = tn;
                    break;
                }
                step *= 0.5;
            }
            if !improved || step.abs() < 1e-15 * (1.0 + t.abs()) {
                break;
            }
        }
        best.1
    }

    /// The curve as a 2D parameter-space curve value (pcurves only use x and y).
    pub fn point2(&self, t: f64) -> DVec2 {
        self.point(t).truncate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(c: &Curve, ts: &[f64]) {
        let h = 1e-6;
        for &t in ts {
            let [p, d1, d2] = c.eval2(t);
            // `point`'s own path (no derivatives) gives eval2's point.
            assert!(
                (c.point(t) - p).length() < 1e-12 * (1.0 + p.length()),
                "{} point",
                c.kind()
            );
            let [p1, e1, _] = c.eval2(t + h);
            let [p0, e0, _] = c.eval2(t - h);
            assert!(
                (d1 - (p1 - p0) / (2.0 * h)).length() < 1e-5 * (1.0 + d1.length()),
                "{} C'",
                c.kind()
            );
            assert!(
                (d2 - (e1 - e0) / (2.0 * h)).length() < 1e-4 * (1.0 + d2.length()),
                "{} C''",
                c.kind()
            );
        }
    }

    fn skew_frame() -> Frame {
        Frame::from_axis_ref(
            DVec3::new(1.0, 2.0, 3.0),
            Some(DVec3::new(0.3, -0.2, 1.0)),
            Some(DVec3::X),
        )
    }

    /// The inverse over a wide range of an unbounded conic, from no range and from a range
    /// around the point: stress 2:603's hyperbola (a = 7.34, b = 3.21) took its end vertex at
    /// t = 0.605 to be at t = 0, where a search over uniform samples of (-1e3, 1e3) started.
    #[test]
    fn hyperbola_and_parabola_inverse_far_from_their_vertex() {
        let f = skew_frame();
        for c in [
            Curve::Hyperbola {
                frame: f,
                a: 7.342442033427,
                b: 3.209957286937,
            },
            Curve::Parabola {
                frame: f,
                focal: 0.7,
            },
        ] {
            for k in -12..=12 {
                let t = 0.25 * k as f64 + 0.105;
                let p = c.point(t);
                for range in [None, Some((t - 1.0, t + 2.0))] {
                    let back = c.project(p, range);
                    assert!((back - t).abs() < 1e-9, "{} at {t}: {back}", c.kind());
                }
            }
        }
    }

    #[test]
    fn every_curve_kind_has_consistent_derivatives_and_inverse() {
        let f = skew_frame();
        let curves = [
            Curve::Line {
                origin: DVec3::ONE,
                dir: DVec3::new(2.0, -1.0, 0.5),
            },
            Curve::Circle {
                frame: f,
                radius: 3.0,
            },
            Curve::Ellipse {
                frame: f,
                a: 4.0,
                b: 1.5,
            },
            Curve::Hyperbola {
                frame: f,
                a: 2.0,
                b: 1.0,
            },
            Curve::Parabola {
                frame: f,
                focal: 0.7,
            },
            Curve::Nurbs(
                NurbsCurve::new(
                    3,
                    vec![0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0],
                    &[
                        DVec3::ZERO,
                        DVec3::X,
                        DVec3::new(2.0, 1.0, 0.0),
                        DVec3::new(3.0, 0.0, 1.0),
                        DVec3::new(4.0, 2.0, 0.0),
                    ],
                    &[1.0, 2.0, 0.5, 1.0, 1.0],
                )
                .unwrap(),
            ),
        ];
        // A curve on a sphere (its pcurve the last one, flattened) and a composite of three
        // (the samples, at eighths of its range of 3, miss its joints).
        let flat = |c: &Curve| match c {
            Curve::Nurbs(n) => {
                let mut n = n.clone();
                for p in n.ctrl.iter_mut() {
                    *p = glam::DVec4::new(0.3 * p.x, 0.2 * p.y, 0.0, p.w);
                }
                Curve::Nurbs(n)
            }
            _ => unreachable!(),
        };
        let on_sphere = Curve::OnSurface {
            surface: std::sync::Arc::new(crate::geom::Surface::Sphere {
                frame: f,
                radius: 2.0,
            }),
            pcurve: Box::new(flat(&curves[5])),
        };
        let composite = Curve::Composite(vec![
            CompositeSegment {
                curve: curves[1].clone(),
                t0: 0.0,
                t1: 1.0,
                forward: true,
            },
            CompositeSegment {
                curve: curves[5].clone(),
                t0: 0.2,
                t1: 0.9,
                forward: false,
            },
            CompositeSegment {
                curve: curves[0].clone(),
                t0: -1.0,
                t1: 2.0,
                forward: true,
            },
        ]);
        let curves = [curves.to_vec(), vec![on_sphere, composite]].concat();
        for c in &curves {
            let ts: Vec<f64> = match c.range() {
                (a, b) if a.is_finite() => (1..8).map(|i| a + (b - a) * i as f64 / 8.0).collect(),
                _ => vec![-0.8, -0.1, 0.3, 0.9],
            };
            fd_check(c, &ts);
            for &t in &ts {
                let back = c.project(c.point(t), None);
                assert!(
                    c.point(back).distance(c.point(t)) < 1e-9,
                    "{} inverse at {t}",
                    c.kind()
                );
            }
        }
    }

    #[test]
    fn composite_is_continuous_and_reversal_flips_tangent() {
        let a = Curve::Line {
            origin: DVec3::ZERO,
            dir: DVec3::X,
        };
        let b = Curve::Line {
            origin: DVec3::new(1.0, 1.0, 0.0),
            dir: DVec3::NEG_Y,
        };
        let c = Curve::Composite(vec![
            CompositeSegment {
                curve: a,
                t0: 0.0,
                t1: 1.0,
                forward: true,
            },
            CompositeSegment {
                curve: b,
                t0: 0.0,
                t1: 1.0,
                forward: false,
            },
        ]);
        assert!(c.point(1.0).distance(DVec3::new(1.0, 0.0, 0.0)) < 1e-12);
        assert!(c.point(2.0).distance(DVec3::new(1.0, 1.0, 0.0)) < 1e-12);
        assert!((c.eval2(1.5)[1] - DVec3::Y).length() < 1e-12);
    }
}
