//! Chord-error sizing (paper eq. 11, eq. 22): the bubble diameter that keeps the mesh within a
//! chord tolerance e of a surface whose radius of curvature is rho.
//!
//! Contract: `chord_size` is finite and within [d_min, d_max] for every input, NaN included.
//! Eq. 11 as printed bounds the sagitta of one chord of length d on a circle of radius rho:
//! e = rho - sqrt(rho^2 - d^2/4), i.e. d = 2 sqrt(2 e rho - e^2) (`ChordRule::Edge`). A
//! metric-equilateral triangle of side d deviates d^2 / (6 rho) at its centroid, 4/3 of that,
//! so the default rule (`ChordRule::Face`) scales eq. 11 by sqrt(3)/2 to bound the deviation
//! over whole triangles (and is also the density that makes metric-equilateral triangles
//! optimal in elliptic regions).

use serde::Serialize;

/// Which deviation the tolerance bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ChordRule {
    /// The paper's eq. 11: the sagitta of each edge is at most e.
    Edge,
    /// Eq. 11 times sqrt(3)/2: the deviation at triangle centroids is at most e.
    Face,
}

impl ChordRule {
    /// Eq. 11's diameter times this gives the rule's diameter.
    pub fn factor(self) -> f64 {
        match self {
            ChordRule::Edge => 1.0,
            ChordRule::Face => 0.75f64.sqrt(),
        }
    }
}

/// Eq. 11: d = min(2 sqrt(2 e rho - e^2), D_max), scaled by the rule, floored at `d_min`;
/// D_max where rho is infinite (flat) or rho <= e. (The issue asks for D_max where 2 rho < e;
/// but for e/2 < rho < e eq. 11 solves rho - sqrt(rho^2 - d^2/4) = e with the wrong root, and
/// no chord of such a circle's minor arc deviates by more than rho <= e, so D_max is right
/// for all rho <= e.)
pub fn chord_size(rho: f64, e: f64, rule: ChordRule, d_min: f64, d_max: f64) -> f64 {
    if !(rho.is_finite()) || !(rho > e) {
        return d_max;
    }
    let d = rule.factor() * 2.0 * (2.0 * e * rho - e * e).max(0.0).sqrt();
    d.max(d_min).min(d_max)
}

/// The longest chord whose end normals differ by at most `angle` (radians) on a circle of
/// radius rho: d = 2 rho sin(angle / 2). Infinite when the angle is not limited (infinite or
/// at least pi) or the circle is flat.
pub fn angle_size(rho: f64, angle: f64) -> f64 {
    if !(angle < std::f64::consts::PI) || !rho.is_finite() {
        return f64::INFINITY;
    }
    2.0 * rho.abs() * (0.5 * angle.max(0.0)).sin()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test the issue asks for: a chord of the eq. 11 length on a circle of radius rho has
    /// sagitta exactly e.
    #[test]
    fn eq11_chord_has_sagitta_e() {
        for (rho, e) in [(10.0, 0.01), (1.0, 0.1), (250.0, 0.05), (0.11, 0.1)] {
            let d = chord_size(rho, e, ChordRule::Edge, 0.0, f64::INFINITY);
            let sagitta = rho - (rho * rho - 0.25 * d * d).sqrt();
            assert!(
                (sagitta - e).abs() < 1e-12 * rho,
                "rho {rho} e {e}: sagitta {sagitta}"
            );
        }
    }

    /// The face rule bounds the centroid deviation of an equilateral triangle on a sphere.
    #[test]
    fn face_rule_bounds_triangle_centroid_deviation() {
        let (rho, e) = (20.0, 0.05);
        let d = chord_size(rho, e, ChordRule::Face, 0.0, f64::INFINITY);
        // Equilateral triangle of side d inscribed in the sphere: its circumradius is d / sqrt 3
        // and the centroid sits rho - sqrt(rho^2 - R^2) below the surface.
        let r = d / 3f64.sqrt();
        let dev = rho - (rho * rho - r * r).sqrt();
        assert!(dev <= e * (1.0 + 1e-9) && dev > 0.99 * e, "{dev} vs {e}");
    }

    /// A chord of the angle size on a circle turns the normal by exactly that angle.
    #[test]
    fn angle_size_turns_the_normal_by_the_angle() {
        let (rho, angle) = (7.0, 0.3);
        let d = angle_size(rho, angle);
        assert!((2.0 * (0.5 * d / rho).asin() - angle).abs() < 1e-12);
        assert_eq!(angle_size(rho, f64::INFINITY), f64::INFINITY);
        assert_eq!(angle_size(f64::INFINITY, 0.1), f64::INFINITY);
    }

    #[test]
    fn flat_tiny_and_nan_radii_are_bounded() {
        assert_eq!(
            chord_size(f64::INFINITY, 0.1, ChordRule::Face, 0.1, 5.0),
            5.0
        );
        assert_eq!(chord_size(0.04, 0.1, ChordRule::Face, 0.1, 5.0), 5.0);
        assert_eq!(chord_size(f64::NAN, 0.1, ChordRule::Face, 0.1, 5.0), 5.0);
        // Between e/2 and e no minor-arc chord deviates by more than e.
        assert_eq!(chord_size(0.07, 0.1, ChordRule::Face, 0.1, 5.0), 5.0);
        // Just above rho = e eq. 11 gives about e: the floor holds.
        assert_eq!(chord_size(0.1000001, 0.1, ChordRule::Face, 0.2, 5.0), 0.2);
        assert_eq!(chord_size(1e9, 0.1, ChordRule::Face, 0.1, 5.0), 5.0);
    }
}
