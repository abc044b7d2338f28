//! Exact geometry: curves and surfaces with first and second derivatives and inverse maps.
//!
//! Every kind the STEP reader and the patch reader produce lives here; later stages (metric,
//! packing, triangulation) only ever see [`Curve`] and [`Surface`]. Parametrisations follow
//! ISO 10303-42, so that pcurves written by CAD systems can be checked against them.

pub mod curve;
pub mod nurbs;
pub mod surface;

pub use curve::Curve;
pub use nurbs::{NurbsCurve, NurbsSurface, SurfaceDerivs};
pub use surface::{Surface, SurfaceKind};

use glam::{DAffine3, DMat3, DVec2, DVec3};
use serde::Serialize;

/// A right-handed orthonormal frame (AXIS2_PLACEMENT_3D).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Frame {
    /// The origin.
    pub origin: DVec3,
    /// The first axis.
    pub x: DVec3,
    /// The second axis.
    pub y: DVec3,
    /// The third axis (the normal of a plane, the axis of a solid of revolution).
    pub z: DVec3,
}

impl Frame {
    /// The model's own axes.
    pub const WORLD: Frame = Frame {
        origin: DVec3::ZERO,
        x: DVec3::X,
        y: DVec3::Y,
        z: DVec3::Z,
    };

    /// Builds a frame the way ISO 10303-42 does: z from `axis` (default +Z), x from the part of
    /// `ref_direction` orthogonal to z (default: any orthogonal direction).
    pub fn from_axis_ref(origin: DVec3, axis: Option<DVec3>, ref_dir: Option<DVec3>) -> Self {
        let z = axis
            .filter(|a| a.length() > 1e-12)
            .map_or(DVec3::Z, |a| a.normalize());
        let mut x = ref_dir
            .map(|r| r - z * r.dot(z))
            .filter(|r| r.length() > 1e-9)
            .map(|r| r.normalize())
            .unwrap_or_else(|| {
                // ISO 10303-42 first_proj_axis default: +X unless parallel to z.
                let guess = if z.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
                (guess - z * guess.dot(z)).normalize()
            });
        if !x.is_finite() {
            x = z.any_orthonormal_vector();
        }
        let y = z.cross(x);
        Frame { origin, x, y, z }
    }

    /// World point of local coordinates.
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.origin + self.x * local.x + self.y * local.y + self.z * local.z
    }

    /// Local coordinates of a world point.
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        DVec3::new(d.dot(self.x), d.dot(self.y), d.dot(self.z))
    }

    /// The affine map taking local coordinates of this frame to world coordinates.
    pub fn affine(&self) -> DAffine3 {
        DAffine3::from_mat3_translation(DMat3::from_cols(self.x, self.y, self.z), self.origin)
    }

    /// The frame moved by `t`.
    pub fn transformed(&self, t: &DAffine3) -> Frame {
        Frame {
            origin: t.transform_point3(self.origin),
            x: t.transform_vector3(self.x).normalize(),
            y: t.transform_vector3(self.y).normalize(),
            z: t.transform_vector3(self.z).normalize(),
        }
    }
}

/// The (u, v) box (lower and upper corners) of `points`; None for none.
pub fn uv_bounds<'a>(points: impl IntoIterator<Item = &'a DVec2>) -> Option<(DVec2, DVec2)> {
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for q in points {
        lo = lo.min(*q);
        hi = hi.max(*q);
    }
    (lo.x <= hi.x).then_some((lo, hi))
}

/// Diagonal of the axis-aligned bounding box of `points` (0 for none).
pub fn bbox_diagonal(points: impl Iterator<Item = DVec3>) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    if lo.x.is_finite() {
        (hi - lo).length()
    } else {
        0.0
    }
}

/// Distance from p to the segment a-b.
pub fn point_segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let len2 = d.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + d * t)
}

/// Distance from p to the segment a-b, in the plane (in (u, v)): the 3D one at z = 0 (the
/// zero terms change no bit).
pub fn point_segment_distance2(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    point_segment_distance(p.extend(0.0), a.extend(0.0), b.extend(0.0))
}

/// True when the segments a-b and c-d (in the plane) cross at a point inside both: touching
/// at an end or running along each other is not crossing.
pub fn segments_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let side = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
    let (d1, d2) = (side(a, b, c), side(a, b, d));
    let (d3, d4) = (side(c, d, a), side(c, d, b));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Wraps `x` into `[lo, lo + period)`.
pub fn wrap(x: f64, lo: f64, period: f64) -> f64 {
    let r = (x - lo).rem_euclid(period);
    lo + if r >= period { 0.0 } else { r }
}

/// The representative of `x` modulo `period` closest to `near`.
pub fn unwrap_near(x: f64, near: f64, period: f64) -> f64 {
    x + ((near - x) / period).round() * period
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_even_with_skew_ref_direction() {
        let f = Frame::from_axis_ref(
            DVec3::ONE,
            Some(DVec3::new(0.0, 0.0, 2.0)),
            Some(DVec3::new(1.0, 0.0, 0.5)),
        );
        assert!((f.x - DVec3::X).length() < 1e-12);
        assert!((f.y - DVec3::Y).length() < 1e-12);
        let g = Frame::from_axis_ref(DVec3::ZERO, Some(DVec3::X), None);
        assert!(g.x.dot(g.z).abs() < 1e-12 && (g.x.cross(g.y) - g.z).length() < 1e-12);
    }

    #[test]
    fn unwrap_picks_nearest_representative() {
        let tau = std::f64::consts::TAU;
        assert!((unwrap_near(0.1, tau - 0.1, tau) - (tau + 0.1)).abs() < 1e-12);
        assert!((wrap(-0.5, 0.0, tau) - (tau - 0.5)).abs() < 1e-12);
    }
}
