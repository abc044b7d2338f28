//! Metric tensors (paper Section 3.2 and 4): 2x2 and 3x3 symmetric positive-definite matrices
//! whose unit ball is the bubble: x^T M x = 1 on an ellipsoid with diameters d_i along the
//! eigenvectors, eigenvalues (d_i / 2)^-2 (eq. 4).
//!
//! Contract: constructors take diameters and directions and return SPD matrices; `eigen2` and
//! `eigen3` return eigenvalues in ascending order with orthonormal eigenvectors; `pull_back`
//! maps a tangent-plane metric to parameter space. On the pull-back, eqs. 7-8 of the paper
//! write M_uv = A M A^T with A taking (x', y') to (u, v), but the A they print takes (u, v) to
//! (x', y'); with that A the correct pull-back is M_uv = A^T M_x'y' A, which equals the direct
//! J^T M_xyz J with J = [S_u S_v]. We use the latter; `tests::pull_back_matches_direct_form`
//! checks both against a metric length measured in 3D.

use glam::{DMat2, DMat3, DVec2, DVec3};

/// Eigenvalues (ascending) and unit eigenvectors of a symmetric 2x2 matrix.
pub fn eigen2(m: DMat2) -> ([f64; 2], [DVec2; 2]) {
    let (a, b, c) = (m.x_axis.x, 0.5 * (m.y_axis.x + m.x_axis.y), m.y_axis.y);
    let mean = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l0, l1) = (mean - r, mean + r);
    // Eigenvector of the larger eigenvalue, robustly from the larger of two formulas.
    let v1 = if b.abs() > 1e-300 * (a.abs() + c.abs()) {
        let p = DVec2::new(l1 - c, b);
        let q = DVec2::new(b, l1 - a);
        if p.length_squared() > q.length_squared() {
            p.normalize()
        } else {
            q.normalize()
        }
    } else if a >= c {
        DVec2::X
    } else {
        DVec2::Y
    };
    let v0 = DVec2::new(-v1.y, v1.x);
    ([l0, l1], [v0, v1])
}

/// Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric 3x3 matrix (cyclic
/// Jacobi rotations; converges to machine precision in a handful of sweeps).
pub fn eigen3(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            a[i][j] = 0.5 * (m.col(j)[i] + m.col(i)[j]);
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0, 1, 2];
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let vals = [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]];
    let vecs = idx.map(|k| DVec3::new(v[0][k], v[1][k], v[2][k]).normalize());
    (vals, vecs)
}

/// Eq. 4 / eq. 6: the metric of an ellipse with diameters `d1` along unit `e1` and `d2` along
/// the orthogonal direction (2D).
pub fn from_diameters2(d1: f64, d2: f64, e1: DVec2) -> DMat2 {
    let e2 = DVec2::new(-e1.y, e1.x);
    let (l1, l2) = ((0.5 * d1).powi(-2), (0.5 * d2).powi(-2));
    outer2(e1, e1) * l1 + outer2(e2, e2) * l2
}

/// Eq. 4 / eq. 12: the metric of an ellipsoid with diameters d_i along orthonormal e_i (3D).
pub fn from_diameters3(d: [f64; 3], e: [DVec3; 3]) -> DMat3 {
    (0..3)
        .map(|i| outer3(e[i], e[i]) * (0.5 * d[i]).powi(-2))
        .fold(DMat3::ZERO, |a, b| a + b)
}

/// a b^T.
pub fn outer2(a: DVec2, b: DVec2) -> DMat2 {
    DMat2::from_cols(a * b.x, a * b.y)
}

/// a b^T.
pub fn outer3(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Pulls a 3D metric back to parameter space: M_uv = J^T M J with J = [S_u S_v].
pub fn pull_back(m: DMat3, su: DVec3, sv: DVec3) -> DMat2 {
    let (msu, msv) = (m * su, m * sv);
    let off = su.dot(msv);
    DMat2::from_cols(DVec2::new(su.dot(msu), off), DVec2::new(off, sv.dot(msv)))
}

/// The paper's eq. 7 matrix A, taking (u, v) to tangent-plane coordinates (x', y') with x'
/// along S_u: [[|S_u|, |S_v| cos t], [0, |S_v| sin t]], t the angle from S_u to S_v.
pub fn tangent_map(su: DVec3, sv: DVec3) -> DMat2 {
    let (a, b) = (su.length(), sv.length());
    let n = su.cross(sv);
    let cos = su.dot(sv) / (a * b);
    let sin = n.length() / (a * b);
    DMat2::from_cols(DVec2::new(a, 0.0), DVec2::new(b * cos, b * sin))
}

/// Checks that a user tensor is symmetric positive-definite; the error says how it is not.
pub fn check_spd3(m: DMat3) -> Result<(), String> {
    let asym = (m.col(0)[1] - m.col(1)[0]).abs()
        + (m.col(0)[2] - m.col(2)[0]).abs()
        + (m.col(1)[2] - m.col(2)[1]).abs();
    let scale = m.col(0)[0].abs() + m.col(1)[1].abs() + m.col(2)[2].abs();
    if !m.is_finite() {
        return Err("the tensor has a non-finite entry".into());
    }
    if asym > 1e-9 * scale {
        return Err(format!(
            "the tensor is not symmetric (asymmetry {asym:.3e})"
        ));
    }
    let (vals, _) = eigen3(m);
    if !(vals[0] > 0.0) {
        return Err(format!(
            "the tensor is not positive-definite (eigenvalues {:.3e}, {:.3e}, {:.3e})",
            vals[0], vals[1], vals[2]
        ));
    }
    Ok(())
}

/// Ok when `m` is symmetric positive-definite, else why not.
pub fn check_spd2(m: DMat2) -> Result<(), String> {
    if !m.is_finite() {
        return Err("the tensor has a non-finite entry".into());
    }
    let asym = (m.x_axis.y - m.y_axis.x).abs();
    if asym > 1e-9 * (m.x_axis.x.abs() + m.y_axis.y.abs()) {
        return Err(format!(
            "the tensor is not symmetric (asymmetry {asym:.3e})"
        ));
    }
    let (vals, _) = eigen2(m);
    if !(vals[0] > 0.0) {
        return Err(format!(
            "the tensor is not positive-definite (eigenvalues {:.3e}, {:.3e})",
            vals[0], vals[1]
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_decompositions_reconstruct_the_matrix() {
        let m2 = DMat2::from_cols(DVec2::new(3.0, 1.2), DVec2::new(1.2, 0.5));
        let (l, v) = eigen2(m2);
        let back = outer2(v[0], v[0]) * l[0] + outer2(v[1], v[1]) * l[1];
        assert!((back - m2).abs().to_cols_array().iter().all(|x| *x < 1e-12));
        let e = [
            DVec3::new(1.0, 2.0, 2.0) / 3.0,
            DVec3::new(2.0, 1.0, -2.0) / 3.0,
            DVec3::new(2.0, -2.0, 1.0) / 3.0,
        ];
        let m3 = from_diameters3([4.0, 2.0, 1.0], e);
        let (l3, v3) = eigen3(m3);
        assert!(
            (l3[0] - 0.25).abs() < 1e-12
                && (l3[1] - 1.0).abs() < 1e-12
                && (l3[2] - 4.0).abs() < 1e-12
        );
        assert!(v3[0].dot(e[0]).abs() > 1.0 - 1e-12);
    }

    /// The ellipsoid's boundary lies at half a diameter along each axis (eq. 4).
    #[test]
    fn diameters_are_where_the_unit_ball_ends() {
        let e1 = DVec2::new(0.6, 0.8);
        let m = from_diameters2(10.0, 4.0, e1);
        let r1 = e1 * 5.0;
        let r2 = DVec2::new(-0.8, 0.6) * 2.0;
        assert!((r1.dot(m * r1) - 1.0).abs() < 1e-12);
        assert!((r2.dot(m * r2) - 1.0).abs() < 1e-12);
    }

    /// Eqs. 7-8 against the direct pull-back: a step (du, dv) has the metric length in (u, v)
    /// that its image S_u du + S_v dv has in 3D. A^T M A agrees; the printed A M A^T does not.
    #[test]
    fn pull_back_matches_direct_form() {
        let su = DVec3::new(2.0, 0.3, 0.1);
        let sv = DVec3::new(0.7, 1.5, -0.2);
        let n = su.cross(sv).normalize();
        let x1 = su.normalize();
        let y1 = n.cross(x1);
        let m_t = from_diameters2(3.0, 1.0, DVec2::new(0.8, 0.6));
        // The same metric in 3D (with some normal component, which the pull-back ignores).
        let e1 = x1 * 0.8 + y1 * 0.6;
        let e2 = n.cross(e1);
        let m3 = from_diameters3([3.0, 1.0, 1.0], [e1, e2, n]);
        let direct = pull_back(m3, su, sv);
        let a = tangent_map(su, sv);
        let paper_corrected = a.transpose() * m_t * a;
        let paper_as_printed = a * m_t * a.transpose();
        let step = DVec2::new(0.3, -0.4);
        let x = su * step.x + sv * step.y;
        let len3 = x.dot(m3 * x);
        assert!((step.dot(direct * step) - len3).abs() < 1e-12 * len3);
        assert!((step.dot(paper_corrected * step) - len3).abs() < 1e-12 * len3);
        assert!((step.dot(paper_as_printed * step) - len3).abs() > 1e-3 * len3);
    }

    #[test]
    fn non_spd_tensors_are_refused_with_a_reason() {
        let sym_indef = DMat3::from_cols(
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        );
        assert!(
            check_spd3(sym_indef)
                .unwrap_err()
                .contains("positive-definite")
        );
        let asym = DMat3::from_cols(
            DVec3::new(1.0, 0.5, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::Z,
        );
        assert!(check_spd3(asym).unwrap_err().contains("symmetric"));
        assert!(check_spd2(DMat2::from_cols(DVec2::new(1.0, 2.0), DVec2::new(2.0, 1.0))).is_err());
        assert!(check_spd3(DMat3::IDENTITY).is_ok());
    }
}
