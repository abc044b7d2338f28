//! The bubble-packing kernel shared by edge (1D) and face (2D) packing (paper Section 5):
//! the proximity force (eq. 14), the stable distance between two ellipsoids (eqs. 15-16) and
//! the damped equation of motion m x'' + c x' = f (eq. 18) integrated with the classical
//! fourth-order Runge-Kutta method (the paper's choice).
//!
//! Contract: `force` is the signed magnitude along the line of centres (positive repels),
//! continuous, zero for w >= 1.5; `stable_distance` is finite and positive for SPD tensors;
//! `rk4_step` advances any state whose acceleration a caller computes, without allocating
//! beyond the buffers it is given.

use glam::DVec3;

/// Eq. 14: f(w) = (k0 / l0)(1.25 w^3 - 2.375 w^2 + 1.125) for 0 <= w <= 1.5, else 0, with
/// w = l / l0. Repels below w = 1, attracts between 1 and 1.5, saturates at w = 0 (no
/// singularity when two bubbles coincide).
pub fn force(l: f64, l0: f64, k0: f64) -> f64 {
    let w = l / l0;
    if !(w >= 0.0) || w > 1.5 {
        return 0.0;
    }
    k0 / l0 * force_shape(w)
}

/// The shape of eq. 14 without its scale k0 / l0: 1.25 w^3 - 2.375 w^2 + 1.125 on
/// [0, 1.5], zero elsewhere. For callers that carry the scale in other units.
pub fn force_shape(w: f64) -> f64 {
    if !(w >= 0.0) || w > 1.5 {
        return 0.0;
    }
    1.25 * w * w * w - 2.375 * w * w + 1.125
}

/// Distance from an ellipsoid's centre to its boundary along unit direction `u`: the t with
/// (t u)^T M (t u) = 1 (the bubble is M's unit ball).
pub fn radius_along(m: &glam::DMat3, u: DVec3) -> f64 {
    let q = u.dot(*m * u);
    if q > 0.0 {
        1.0 / q.sqrt()
    } else {
        f64::INFINITY
    }
}

/// Eq. 16: l0 = l_ij + l_ji, each centre-to-boundary length along the line of centres. For
/// spheres it is eq. 15, the sum of the radii.
pub fn stable_distance(xi: DVec3, mi: &glam::DMat3, xj: DVec3, mj: &glam::DMat3) -> f64 {
    let d = xj - xi;
    let len = d.length();
    if !(len > 0.0) {
        // Coincident centres: no line of centres; use the smaller of the largest radii.
        let r = |m: &glam::DMat3| 1.0 / crate::metric::tensor::eigen3(*m).0[2].sqrt();
        return r(mi) + r(mj);
    }
    let u = d / len;
    radius_along(mi, u) + radius_along(mj, -u)
}

/// One RK4 step of x' = v, v' = (f(x) - c v) / m for a system of `n` coordinates.
/// `accel(x, v, out)` writes f(x)/m - (c/m) v; the scratch buffers hold 8 vectors of length n.
pub fn rk4_step(
    x: &mut [f64],
    v: &mut [f64],
    dt: f64,
    scratch: &mut Rk4Scratch,
    mut accel: impl FnMut(&[f64], &[f64], &mut [f64]),
) {
    let n = x.len();
    scratch.resize(n);
    let Rk4Scratch {
        xt,
        vt,
        k1x,
        k1v,
        k2x,
        k2v,
        k3x,
        k3v,
        k4x,
        k4v,
    } = scratch;
    k1x.copy_from_slice(v);
    accel(x, v, k1v);
    for i in 0..n {
        xt[i] = x[i] + 0.5 * dt * k1x[i];
        vt[i] = v[i] + 0.5 * dt * k1v[i];
    }
    k2x.copy_from_slice(vt);
    accel(xt, vt, k2v);
    for i in 0..n {
        xt[i] = x[i] + 0.5 * dt * k2x[i];
        vt[i] = v[i] + 0.5 * dt * k2v[i];
    }
    k3x.copy_from_slice(vt);
    accel(xt, vt, k3v);
    for i in 0..n {
        xt[i] = x[i] + dt * k3x[i];
        vt[i] = v[i] + dt * k3v[i];
    }
    k4x.copy_from_slice(vt);
    accel(xt, vt, k4v);
    for i in 0..n {
        x[i] += dt / 6.0 * (k1x[i] + 2.0 * k2x[i] + 2.0 * k3x[i] + k4x[i]);
        v[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
    }
}

/// Reused buffers for [`rk4_step`] (one per thread).
#[derive(Debug, Default)]
pub struct Rk4Scratch {
    xt: Vec<f64>,
    vt: Vec<f64>,
    k1x: Vec<f64>,
    k1v: Vec<f64>,
    k2x: Vec<f64>,
    k2v: Vec<f64>,
    k3x: Vec<f64>,
    k3v: Vec<f64>,
    k4x: Vec<f64>,
    k4v: Vec<f64>,
}

impl Rk4Scratch {
    fn resize(&mut self, n: usize) {
        for b in [
            &mut self.xt,
            &mut self.vt,
            &mut self.k1x,
            &mut self.k1v,
            &mut self.k2x,
            &mut self.k2v,
            &mut self.k3x,
            &mut self.k3v,
            &mut self.k4x,
            &mut self.k4v,
        ] {
            b.resize(n, 0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::tensor::from_diameters3;
    use glam::DMat3;

    /// Eq. 14 at the points the paper names: saturated repulsion 1.125 k0/l0 at w = 0, balance
    /// at w = 1, and zero at w = 1.5 from both sides (continuity where it switches off).
    #[test]
    fn force_values_and_continuity() {
        let (l0, k0) = (2.0, 3.0);
        assert!((force(0.0, l0, k0) - 1.125 * k0 / l0).abs() < 1e-15);
        assert!(force(l0, l0, k0).abs() < 1e-15);
        assert!(force(1.5 * l0, l0, k0).abs() < 1e-14);
        assert!(force(1.5 * l0 * (1.0 - 1e-9), l0, k0).abs() < 1e-8);
        assert_eq!(force(1.5 * l0 * (1.0 + 1e-9), l0, k0), 0.0);
        assert!(force(0.5 * l0, l0, k0) > 0.0, "repels when too close");
        assert!(
            force(1.25 * l0, l0, k0) < 0.0,
            "attracts when a little apart"
        );
        // The linearised spring constant at w = 1 is k0 / l0^2 (df/dl = -k0 / l0^2).
        let h = 1e-6;
        let slope = (force(l0 + h, l0, k0) - force(l0 - h, l0, k0)) / (2.0 * h);
        assert!((slope + k0 / (l0 * l0)).abs() < 1e-6);
    }

    /// Eq. 16 on two spheres reduces to eq. 15 (sum of radii); on two ellipsoids it adds the
    /// semi-axes met along the line of centres.
    #[test]
    fn stable_distance_spheres_and_ellipsoids() {
        let sphere = |d: f64| DMat3::IDENTITY * (0.5 * d).powi(-2);
        let l0 = stable_distance(
            DVec3::ZERO,
            &sphere(2.0),
            DVec3::new(5.0, 1.0, -2.0),
            &sphere(6.0),
        );
        assert!((l0 - 4.0).abs() < 1e-12, "eq. 15: 1 + 3");
        let e = [DVec3::X, DVec3::Y, DVec3::Z];
        let a = from_diameters3([8.0, 2.0, 2.0], e); // long along x
        let b = from_diameters3([2.0, 6.0, 2.0], e); // long along y
        // Along x: a's semi-axis 4, b's 1.
        assert!(
            (stable_distance(DVec3::ZERO, &a, DVec3::new(10.0, 0.0, 0.0), &b) - 5.0).abs() < 1e-12
        );
        // Along y: a's 1, b's 3.
        assert!(
            (stable_distance(DVec3::ZERO, &a, DVec3::new(0.0, 10.0, 0.0), &b) - 4.0).abs() < 1e-12
        );
        // At 45 degrees in the xy plane: 1/sqrt(u^T M u) for each.
        let u = DVec3::new(1.0, 1.0, 0.0).normalize();
        let want = 1.0 / u.dot(a * u).sqrt() + 1.0 / u.dot(b * u).sqrt();
        assert!((stable_distance(DVec3::ZERO, &a, u * 7.0, &b) - want).abs() < 1e-12);
    }

    /// RK4 on one damped spring m x'' + c x' + k x = 0 (underdamped) against the closed form
    /// x(t) = e^{-zeta w t} (x0 cos(wd t) + (zeta w x0 / wd) sin(wd t)), v0 = 0; fourth order:
    /// halving the step divides the error by about 16.
    #[test]
    fn rk4_matches_damped_spring_closed_form() {
        let (m, c, k, x0): (f64, f64, f64, f64) = (1.0, 0.4, 4.0, 1.0);
        let w = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let exact = |t: f64| {
            (-zeta * w * t).exp() * (x0 * (wd * t).cos() + zeta * w * x0 / wd * (wd * t).sin())
        };
        let run = |dt: f64| {
            let (mut x, mut v) = (vec![x0], vec![0.0]);
            let mut s = Rk4Scratch::default();
            let steps = (5.0 / dt).round() as usize;
            for _ in 0..steps {
                rk4_step(&mut x, &mut v, dt, &mut s, |x, v, a| {
                    a[0] = (-k * x[0] - c * v[0]) / m
                });
            }
            (x[0] - exact(steps as f64 * dt)).abs()
        };
        let (e1, e2) = (run(0.05), run(0.025));
        assert!(e1 < 1e-5, "{e1}");
        let order = (e1 / e2).log2();
        assert!((3.7..4.3).contains(&order), "observed order {order}");
    }
}
