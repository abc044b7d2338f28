//! Mesh quality in the metric (paper Section 7): topological irregularity eps_t (eq. 20), the
//! mean |degree - 6| over interior nodes, and geometric irregularity eps_g (eq. 21), the mean
//! of 0.5 - r/R over triangles, each triangle mapped by the metric at its barycentre so its
//! ellipse becomes a circle; plus the smallest metric angle and the histograms of the paper's
//! Figs. 10, 12 and 14.
//!
//! Contract: `measure` reads the triangulation only; an empty mesh gives zeros (and counts
//! that say so), never NaN.

use super::delaunay::{TriMesh, metric_root};
use glam::{DMat2, DVec2};
use serde::Serialize;

/// Quality figures of one face or of several faces combined.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Quality {
    /// Eq. 20 over `interior_nodes`.
    pub eps_t: f64,
    /// Eq. 21 over `triangles`.
    pub eps_g: f64,
    /// Smallest triangle angle after the metric transform, degrees.
    pub min_angle_metric_deg: f64,
    /// Interior (mobile) nodes measured.
    pub interior_nodes: usize,
    /// Triangles measured.
    pub triangles: usize,
    /// Interior nodes by degree: index d counts degree d (the last bin: d >= 12).
    pub degree_histogram: Vec<usize>,
    /// Triangles by r / R in ten bins over [0, 0.5].
    pub radius_ratio_histogram: Vec<usize>,
}

/// r / R of a triangle and its smallest angle (radians).
pub fn shape(a: DVec2, b: DVec2, c: DVec2) -> (f64, f64) {
    let (la, lb, lc) = (b.distance(c), c.distance(a), a.distance(b));
    let area = 0.5 * (b - a).perp_dot(c - a).abs();
    if !(area > 0.0) {
        return (0.0, 0.0);
    }
    let r = 2.0 * area / (la + lb + lc);
    let big_r = la * lb * lc / (4.0 * area);
    let angle = |opp: f64, s1: f64, s2: f64| {
        ((s1 * s1 + s2 * s2 - opp * opp) / (2.0 * s1 * s2))
            .clamp(-1.0, 1.0)
            .acos()
    };
    let min_angle = angle(la, lb, lc)
        .min(angle(lb, lc, la))
        .min(angle(lc, la, lb));
    (r / big_r, min_angle)
}

/// Quality of a triangulation whose first `fixed` nodes are boundary nodes.
pub fn measure(mesh: &TriMesh, fixed: usize, metric: impl Fn(DVec2) -> DMat2) -> Quality {
    let mut q = Quality {
        degree_histogram: vec![0; 13],
        radius_ratio_histogram: vec![0; 10],
        min_angle_metric_deg: 0.0,
        ..Default::default()
    };
    let degrees = mesh.degrees();
    let mut sum_t = 0.0;
    for (i, d) in degrees.iter().enumerate().skip(fixed) {
        if *d == 0 {
            continue; // not in the mesh (cannot happen after a successful triangulation)
        }
        q.interior_nodes += 1;
        sum_t += (*d as f64 - 6.0).abs();
        q.degree_histogram[(*d as usize).min(12)] += 1;
        let _ = i;
    }
    let mut sum_g = 0.0;
    let mut min_angle = f64::INFINITY;
    for t in &mesh.tri {
        let [a, b, c] = t.map(|i| mesh.uv[i as usize]);
        let l = metric_root(metric((a + b + c) / 3.0));
        let (ratio, angle) = shape(l * a, l * b, l * c);
        sum_g += 0.5 - ratio;
        min_angle = min_angle.min(angle);
        q.radius_ratio_histogram[((ratio / 0.05) as usize).min(9)] += 1;
        q.triangles += 1;
    }
    if q.interior_nodes > 0 {
        q.eps_t = sum_t / q.interior_nodes as f64;
    }
    if q.triangles > 0 {
        q.eps_g = sum_g / q.triangles as f64;
        q.min_angle_metric_deg = min_angle.to_degrees();
    }
    q
}

/// Combines the figures of several faces (weighted by their node and triangle counts).
pub fn combine<'a>(parts: impl Iterator<Item = &'a Quality>) -> Quality {
    let mut q = Quality {
        degree_histogram: vec![0; 13],
        radius_ratio_histogram: vec![0; 10],
        min_angle_metric_deg: f64::INFINITY,
        ..Default::default()
    };
    let (mut st, mut sg) = (0.0, 0.0);
    for p in parts {
        st += p.eps_t * p.interior_nodes as f64;
        sg += p.eps_g * p.triangles as f64;
        q.interior_nodes += p.interior_nodes;
        q.triangles += p.triangles;
        if p.triangles > 0 {
            q.min_angle_metric_deg = q.min_angle_metric_deg.min(p.min_angle_metric_deg);
        }
        for (a, b) in q.degree_histogram.iter_mut().zip(&p.degree_histogram) {
            *a += b;
        }
        for (a, b) in q
            .radius_ratio_histogram
            .iter_mut()
            .zip(&p.radius_ratio_histogram)
        {
            *a += b;
        }
    }
    if q.interior_nodes > 0 {
        q.eps_t = st / q.interior_nodes as f64;
    }
    if q.triangles > 0 {
        q.eps_g = sg / q.triangles as f64;
    } else {
        q.min_angle_metric_deg = 0.0;
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An equilateral triangle has r / R = 1/2 and angles of 60 degrees; a right isosceles one
    /// r / R = sqrt(2) - 1; a degenerate one 0 (no NaN).
    #[test]
    fn shape_of_known_triangles() {
        let (r, a) = shape(DVec2::ZERO, DVec2::X, DVec2::new(0.5, 0.75f64.sqrt()));
        assert!((r - 0.5).abs() < 1e-12 && (a.to_degrees() - 60.0).abs() < 1e-9);
        let (r, a) = shape(DVec2::ZERO, DVec2::X, DVec2::Y);
        assert!((r - (2f64.sqrt() - 1.0)).abs() < 1e-12 && (a.to_degrees() - 45.0).abs() < 1e-9);
        assert_eq!(
            shape(DVec2::ZERO, DVec2::X, DVec2::new(2.0, 0.0)),
            (0.0, 0.0)
        );
    }

    /// A triangle equilateral in the metric diag(1, 4) (squashed by 2 in v in (u, v)) has
    /// eps_g = 0 in the metric though it is far from equilateral in (u, v).
    #[test]
    fn eps_g_is_measured_in_the_metric() {
        let h = 0.75f64.sqrt() / 2.0;
        let mesh = super::super::delaunay::triangulate(
            &[DVec2::ZERO, DVec2::X, DVec2::new(0.5, h)],
            &[],
            &[],
            &super::super::delaunay::PlaneMap {
                origin: DVec2::ZERO,
                to_plane: DMat2::IDENTITY,
            },
        )
        .unwrap();
        let q = measure(&mesh, 3, |_| DMat2::from_diagonal(DVec2::new(1.0, 4.0)));
        assert!(q.eps_g.abs() < 1e-12, "{}", q.eps_g);
        let iso = measure(&mesh, 3, |_| DMat2::IDENTITY);
        assert!(iso.eps_g > 0.05);
        assert_eq!(q.interior_nodes, 0);
    }
}
