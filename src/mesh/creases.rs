//! Creases of B-spline faces: where a surface is only C0 along a knot line (an interior knot
//! repeated degree times), the deviation of a triangle straddling it grows with the first
//! power of its size across the ridge, so neither the metric (built from curvature, which is
//! undefined there) nor sampled refinement converges well. The ridge becomes a chain of face
//! nodes joined by constraint segments, spaced by the metric, so the mesh has edges along it.
//!
//! Contract: [`crease_chain`] returns nodes exactly on the crease lines (one coordinate equal
//! to the knot), inside the face's region and kept clear of its boundary by `keep`, and
//! segments joining consecutive nodes whose whole segment lies inside the region and whose
//! chord `chord_within` accepts (down to a millionth of the line); nothing for a surface
//! without creases. [`near_crease`] tells the packed bubbles to drop because they
//! would make slivers against the chain.

use glam::{DMat2, DVec2};
use std::collections::HashMap;

/// Nodes along the creases `lines` (`Surface::crease_lines`) and the segments joining them,
/// as indices from `first`; `chord_within(p, q)` tells whether the chord between the
/// surface's points at two (u, v) of a line lies within the chord target.
pub fn crease_chain(
    lines: &[Vec<f64>; 2],
    (lo, hi): (DVec2, DVec2),
    m_uv: impl Fn(DVec2) -> DMat2,
    inside: impl Fn(DVec2) -> bool,
    keep: impl Fn(DVec2) -> bool,
    chord_within: impl Fn(DVec2, DVec2) -> bool,
    first: u32,
) -> (Vec<DVec2>, Vec<[u32; 2]>) {
    let mut nodes: Vec<DVec2> = Vec::new();
    let mut segments = Vec::new();
    // Where a u crease crosses a v crease both chains stop at the crossing and share its
    // node, so their segments never cross.
    let mut index: HashMap<(u64, u64), u32> = HashMap::new();
    for (dir, knots) in lines.iter().enumerate() {
        let other = 1 - dir;
        let (a, b) = (lo[other], hi[other]);
        if b <= a {
            continue;
        }
        let crossings: Vec<f64> = lines[other]
            .iter()
            .copied()
            .filter(|&x| x > a && x < b)
            .collect();
        for &k in knots.iter().filter(|&&k| k > lo[dir] && k < hi[dir]) {
            let at = |t: f64| {
                let mut q = DVec2::ZERO;
                q[dir] = k;
                q[other] = t;
                q
            };
            let mut along = DVec2::ZERO;
            along[other] = 1.0;
            let mut t = a;
            let mut previous: Option<(u32, DVec2)> = None;
            // Bounded whatever the metric says: at most 100,000 steps per line.
            for _ in 0..100_000 {
                let q = at(t);
                if inside(q) && keep(q) {
                    let id = *index
                        .entry((q.x.to_bits(), q.y.to_bits()))
                        .or_insert_with(|| {
                            nodes.push(q);
                            first + nodes.len() as u32 - 1
                        });
                    if let Some((p, pq)) = previous {
                        let joined = [0.25, 0.5, 0.75].iter().all(|&f| inside(pq.lerp(q, f)));
                        if joined && p != id {
                            segments.push([p, id]);
                        }
                    }
                    previous = Some((id, q));
                } else {
                    previous = None;
                }
                // One bubble diameter of the metric along the line, stopping at crossings,
                // halved until the chord to the next node is within the target: the chain's
                // segments are constraints refinement cannot split, and on a line whose
                // kink is slight (surf114_unknown's fitted patches: 0.01 degrees) the
                // metric's diameter left them 12% over the tolerance.
                let unit = crate::metric::metric_length(m_uv(q), along);
                let least = (b - a) * 1e-6;
                let mut step = if unit > 0.0 && unit.is_finite() {
                    (1.0 / unit).clamp(least, (b - a) / 4.0)
                } else {
                    (b - a) / 4.0
                };
                while step > least && !chord_within(q, at((t + step).min(b))) {
                    step = (0.5 * step).max(least);
                }
                let next = crossings
                    .iter()
                    .copied()
                    .filter(|&x| x > t)
                    .fold(t + step, f64::min);
                // A regular stop just short of a crossing would make a sliver: skip to it.
                t = match crossings.iter().copied().find(|&x| x > next) {
                    Some(x) if x - next < 0.3 * step && chord_within(q, at(x)) => x,
                    _ => next,
                };
                if t >= b {
                    break;
                }
            }
        }
    }
    (nodes, segments)
}

/// True when `q` lies within 0.3 bubble diameters (in the metric) of a crease line.
pub fn near_crease(lines: &[Vec<f64>; 2], q: DVec2, m_uv: DMat2) -> bool {
    lines.iter().enumerate().any(|(dir, knots)| {
        knots.iter().any(|&k| {
            let mut d = DVec2::ZERO;
            d[dir] = k - q[dir];
            crate::metric::metric_length(m_uv, d) < 0.3
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Surface;
    use crate::geom::nurbs::NurbsSurface;
    use crate::geom::surface::BSplineFace;
    use glam::DVec4;

    /// A bilinear-in-v, piecewise-linear-in-u surface with a C0 knot at u = 0.5.
    fn creased() -> Surface {
        let ctrl: Vec<Vec<DVec4>> = (0..3)
            .map(|i| {
                (0..2)
                    .map(|j| DVec4::new(i as f64, j as f64, if i == 1 { 1.0 } else { 0.0 }, 1.0))
                    .collect()
            })
            .collect();
        Surface::Nurbs(BSplineFace::new(NurbsSurface {
            degree_u: 1,
            degree_v: 1,
            knots_u: vec![0.0, 0.0, 0.5, 1.0, 1.0],
            knots_v: vec![0.0, 0.0, 1.0, 1.0],
            ctrl,
            rational: false,
        }))
    }

    /// Nodes on u = 0.5 spaced by the metric (diameter 0.1 in v: about 11 over [0, 1]), all
    /// joined; a hole over v in (0.4, 0.6) cuts the chain in two; no creases, no nodes.
    #[test]
    fn chain_follows_the_crease_and_stops_at_holes() {
        let s = creased().crease_lines();
        let m = |_q: DVec2| DMat2::from_diagonal(DVec2::splat(400.0));
        let (lo, hi) = (DVec2::ZERO, DVec2::ONE);
        let any = |_: DVec2, _: DVec2| true;
        let (nodes, segs) = crease_chain(&s, (lo, hi), m, |_| true, |_| true, any, 7);
        assert!(nodes.iter().all(|q| q.x == 0.5));
        assert!((10..=12).contains(&nodes.len()), "{}", nodes.len());
        assert_eq!(segs.len(), nodes.len() - 1);
        assert_eq!(segs[0], [7, 8]);
        let hole = |q: DVec2| !(q.y > 0.4 && q.y < 0.6);
        let (nodes, segs) = crease_chain(&s, (lo, hi), m, hole, |_| true, any, 0);
        assert!(nodes.iter().all(|q| hole(*q)));
        assert_eq!(segs.len(), nodes.len() - 2, "one gap");
        assert!(near_crease(&s, DVec2::new(0.51, 0.3), m(DVec2::ZERO)));
        assert!(!near_crease(&s, DVec2::new(0.6, 0.3), m(DVec2::ZERO)));
        let plane = Surface::Plane {
            frame: crate::geom::Frame::from_axis_ref(glam::DVec3::ZERO, None, None),
        };
        assert!(
            crease_chain(
                &plane.crease_lines(),
                (lo, hi),
                m,
                |_| true,
                |_| true,
                any,
                0
            )
            .0
            .is_empty()
        );
    }

    /// The metric asks 11 nodes along the crease, but where the chord test accepts only
    /// steps under 0.04 in v (a line curved more than the metric saw) the chain is spaced by
    /// the test: every segment passes it, about 26 of them; each step is at least half the
    /// longest accepted one.
    #[test]
    fn chain_segments_pass_the_chord_test() {
        let s = creased().crease_lines();
        let m = |_q: DVec2| DMat2::from_diagonal(DVec2::splat(400.0));
        let short = |p: DVec2, q: DVec2| p.distance(q) < 0.04;
        let (nodes, segs) = crease_chain(
            &s,
            (DVec2::ZERO, DVec2::ONE),
            m,
            |_| true,
            |_| true,
            short,
            0,
        );
        assert_eq!(segs.len(), nodes.len() - 1);
        assert!(
            segs.iter()
                .all(|[i, j]| short(nodes[*i as usize], nodes[*j as usize]))
        );
        assert!((26..=52).contains(&segs.len()), "{}", segs.len());
    }
}
