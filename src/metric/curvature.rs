//! Principal curvatures and directions of a surface from its first and second fundamental
//! forms (paper Section 4.1, "a particularly useful 2x2 metric tensor is one based on the
//! curvature").
//!
//! Contract: at any (u, v) of any surface kind, returns k1 <= k2 (signed, about the unit
//! normal S_u x S_v) with orthonormal tangent directions, never NaN: at a pole (S_u or S_v
//! nil) the values are those of a point a little way into the domain (the limit).

use super::tensor::eigen2;
use crate::geom::{Surface, SurfaceDerivs};
use glam::{DMat2, DVec2, DVec3};

/// Principal curvatures and directions at a surface point.
#[derive(Debug, Clone, Copy)]
pub struct Curvature {
    /// Principal curvatures, `k[0] <= k[1]`.
    pub k: [f64; 2],
    /// Unit tangent directions of `k[0]` and `k[1]`, orthogonal.
    pub dir: [DVec3; 2],
    /// The unit normal.
    pub normal: DVec3,
}

/// Principal curvatures at (u, v).
pub fn principal(s: &Surface, u: f64, v: f64) -> Curvature {
    principal_from(s, u, v, &s.derivs(u, v))
}

/// [`principal`] from the derivatives at (u, v), which the caller already has (evaluated
/// again only a little way off a pole).
pub fn principal_from(s: &Surface, u: f64, v: f64, at: &SurfaceDerivs) -> Curvature {
    let mut uv = DVec2::new(u, v);
    let mut moved = false;
    if Surface::degenerate_from(at).is_some() {
        // Step towards the middle of the natural range (or by a small fixed amount).
        let [ru, rv] = s.natural_range();
        let mid = |r: (f64, f64), x: f64| {
            if r.0.is_finite() && r.1.is_finite() {
                0.5 * (r.0 + r.1)
            } else {
                x + 1.0
            }
        };
        let target = DVec2::new(mid(ru, u), mid(rv, v));
        for k in 1..8 {
            let q = uv + (target - uv) * (1e-6 * 10f64.powi(k));
            if s.degenerate_direction(q.x, q.y).is_none() {
                uv = q;
                moved = true;
                break;
            }
        }
    }
    let d = if moved { s.derivs(uv.x, uv.y) } else { *at };
    let n = s.normal_from(&d, uv.x, uv.y);
    // Orthonormal tangent frame t1 along S_u (S_v when S_u vanishes), t2 = n x t1.
    let t1 = if d.su.length() > 1e-300 {
        d.su.normalize()
    } else {
        d.sv.normalize_or(DVec3::X)
    };
    let t2 = n.cross(t1);
    // Map (u, v) -> tangent coordinates, and the second fundamental form in (u, v).
    let a = DMat2::from_cols(
        DVec2::new(d.su.dot(t1), d.su.dot(t2)),
        DVec2::new(d.sv.dot(t1), d.sv.dot(t2)),
    );
    let ii = DMat2::from_cols(
        DVec2::new(d.suu.dot(n), d.suv.dot(n)),
        DVec2::new(d.suv.dot(n), d.svv.dot(n)),
    );
    // Shape operator in the orthonormal frame: H = A^-T II A^-1 (symmetric).
    let det = a.determinant();
    if !(det.abs() > 1e-300) || !det.is_finite() {
        return Curvature {
            k: [0.0, 0.0],
            dir: [t1, t2],
            normal: n,
        };
    }
    let ai = a.inverse();
    let h = ai.transpose() * ii * ai;
    let (k, e) = eigen2(h);
    let dir = e.map(|q| (t1 * q.x + t2 * q.y).normalize());
    let k = k.map(|x| if x.is_finite() { x } else { 0.0 });
    Curvature { k, dir, normal: n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{Frame, NurbsSurface, surface::BSplineFace};

    #[test]
    fn sphere_cylinder_torus_plane_match_closed_forms() {
        let f = Frame::WORLD;
        let sphere = Surface::Sphere {
            frame: f,
            radius: 4.0,
        };
        let c = principal(&sphere, 0.7, 0.3);
        // Normal points outward, the surface bends away from it: both curvatures -1/R.
        assert!((c.k[0] + 0.25).abs() < 1e-12 && (c.k[1] + 0.25).abs() < 1e-12);
        let pole = principal(&sphere, 0.7, std::f64::consts::FRAC_PI_2);
        assert!((pole.k[0] + 0.25).abs() < 1e-6 && pole.k[1].is_finite());

        let cyl = Surface::Cylinder {
            frame: f,
            radius: 2.0,
        };
        let c = principal(&cyl, 1.1, 5.0);
        assert!((c.k[0] + 0.5).abs() < 1e-12 && c.k[1].abs() < 1e-12);
        // Zero curvature along the axis.
        assert!(c.dir[1].cross(DVec3::Z).length() < 1e-9);

        let (rr, r) = (5.0, 1.5);
        let torus = Surface::Torus {
            frame: f,
            major: rr,
            minor: r,
        };
        for v in [0.0, 1.0, 2.5, std::f64::consts::PI] {
            let c = principal(&torus, 0.4, v);
            let mut want = [-1.0 / r, -v.cos() / (rr + r * v.cos())];
            want.sort_by(f64::total_cmp);
            assert!(
                (c.k[0] - want[0]).abs() < 1e-10 && (c.k[1] - want[1]).abs() < 1e-10,
                "v {v}: {:?} vs {want:?}",
                c.k
            );
        }
        let plane = Surface::Plane { frame: f };
        assert_eq!(principal(&plane, 3.0, -2.0).k, [0.0, 0.0]);

        let cone = Surface::Cone {
            frame: f,
            radius: 1.0,
            semi_angle: 0.5,
        };
        let apex = principal(&cone, 0.2, -1.0 / 0.5f64.tan());
        assert!(apex.k[0].is_finite() && apex.k[1].is_finite());
    }

    /// A bilinear saddle z = xy (as a degree-1 B-spline): at the origin the principal
    /// curvatures are -1 and +1 along the diagonals.
    #[test]
    fn saddle_bspline_has_opposite_curvatures_along_diagonals() {
        let pts: Vec<Vec<DVec3>> = [-1.0, 1.0]
            .iter()
            .map(|&x| {
                [-1.0, 1.0]
                    .iter()
                    .map(|&y| DVec3::new(x, y, x * y))
                    .collect()
            })
            .collect();
        let n = NurbsSurface::new(
            1,
            1,
            vec![-1.0, -1.0, 1.0, 1.0],
            vec![-1.0, -1.0, 1.0, 1.0],
            &pts,
            &[],
        )
        .unwrap();
        // This patch is S(u, v) = (u, v, uv) exactly.
        let s = Surface::Nurbs(BSplineFace::new(n));
        let c = principal(&s, 0.0, 0.0);
        assert!(
            (c.k[0] + 1.0).abs() < 1e-12 && (c.k[1] - 1.0).abs() < 1e-12,
            "{:?}",
            c.k
        );
        let diag = DVec3::new(1.0, 1.0, 0.0).normalize();
        assert!(c.dir[0].dot(diag).abs() > 1.0 - 1e-9 || c.dir[1].dot(diag).abs() > 1.0 - 1e-9);
    }
}
