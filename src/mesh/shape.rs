//! Shape refinement of a face meshed from its boundary nodes alone: Delaunay refinement
//! (Ruppert, "A Delaunay refinement algorithm for quality 2-dimensional mesh generation",
//! J. Algorithms 18, 1995) in the face's metric, with the boundary fixed and a node budget.
//!
//! Where a face's boundary nodes alone meet the chord tolerance (a plane, a cylinder whose
//! rulings the metric lets run the face's length), packing bubbles at the largest size only
//! adds triangles. What such a face needs is shape: every triangle's smallest angle, measured
//! in the metric at its centroid, at least a floor. A triangle below it gets a node at its
//! circumcentre, the worst triangles first, or where that cannot go (outside the region, or
//! against the fixed boundary) at the off-centre of its shortest side (Üngör, "Off-centers",
//! LATIN 2004). Under a budget the circumcentre comes first, though off-centres need fewer
//! nodes for a full refinement: the worst
//! triangles of a face with holes are fans of long slivers from one hole's nodes to a far
//! node, and the circumcentre of such a sliver lies midway, where one node splits the whole
//! fan (fixtures/holed_plate.step's plates: smallest angle 0.57 degrees with off-centres,
//! 0.69 with circumcentres, for the same 12 nodes; fixtures/cone.step's cap 2.4 and 4.9).
//!
//! Contract: [`shape_nodes`] returns nodes to add, every one inside the face's region and in
//! no constrained segment's diametral circle (the boundary is shared with the neighbouring
//! faces and cannot be split here, so a node that would need a split is dropped, and the
//! triangle beside the segment stays as the boundary made it). Deterministic: triangles are
//! visited worst first, ties in index order. Where the budget runs out, it returns the
//! fewest of the nodes placed, in placement order, that give the face the smallest angle all
//! of them give (so a node costs its two triangles only where it raises the worst angle). Terminates: at most
//! `MAX_ROUNDS` retriangulations and at most `max_nodes` nodes, then log2 of them more.

use super::delaunay::{NONE, TriMesh, metric_root};
use glam::{DMat2, DVec2};

/// Rounds of insertion and retriangulation at most.
const MAX_ROUNDS: usize = 24;

/// The smallest angle (radians) of the triangle a, b, c.
pub fn smallest_angle(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let angle = |p: DVec2, q: DVec2, r: DVec2| {
        let (u, v) = (q - p, r - p);
        u.perp_dot(v).abs().atan2(u.dot(v))
    };
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}

/// The triangle of `mesh` holding `q`, walking from triangle `start` across unconstrained
/// edges only: None when `q` is beyond a constraint or outside the region (a node there
/// would not be visible from the bad triangle, or not in the face at all).
fn locate(mesh: &TriMesh, start: usize, q: DVec2) -> Option<usize> {
    let mut t = start;
    for _ in 0..4 * mesh.tri.len() + 8 {
        let tri = mesh.tri[t];
        let mut crossed = false;
        for k in 0..3 {
            let (a, b) = (
                mesh.uv[tri[(k + 1) % 3] as usize],
                mesh.uv[tri[(k + 2) % 3] as usize],
            );
            if (b - a).perp_dot(q - a) < 0.0 {
                if mesh.fixed[t] & (1 << k) != 0 || mesh.nbr[t][k] == NONE {
                    return None;
                }
                t = mesh.nbr[t][k] as usize;
                crossed = true;
                break;
            }
        }
        if !crossed {
            return Some(t);
        }
    }
    None
}

/// Whether `q` (mapped by `l`) lies inside the diametral circle of a constrained edge of
/// triangle `t` or of its neighbours, or so near such an edge of length s that the triangle
/// it would make with it has an angle under `floor` (nearer than s tan(floor) / 2): the
/// segment cannot be split to mend that.
fn encroaches(mesh: &TriMesh, t: usize, q: DVec2, l: DMat2, floor: f64) -> bool {
    let around =
        std::iter::once(t as u32).chain(mesh.nbr[t].iter().copied().filter(|&n| n != NONE));
    for s in around {
        let s = s as usize;
        for k in 0..3 {
            if mesh.fixed[s] & (1 << k) == 0 {
                continue;
            }
            let (a, b) = (
                l * mesh.uv[mesh.tri[s][(k + 1) % 3] as usize],
                l * mesh.uv[mesh.tri[s][(k + 2) % 3] as usize],
            );
            let (m, x) = ((a + b) * 0.5, l * q);
            if x.distance_squared(m) < 0.25 * a.distance_squared(b) * (1.0 - 1e-9)
                || crate::geom::point_segment_distance2(x, a, b) < 0.5 * a.distance(b) * floor.tan()
            {
                return true;
            }
        }
    }
    false
}

/// The nodes that could mend triangle `t` (module contract), in order of preference: its
/// circumcentre in the metric `l`, then the off-centre of its shortest side (on that side's
/// perpendicular bisector, where the side subtends `floor`, when nearer than the
/// circumcentre); each in (u, v), with the triangle's shortest side in the metric. Empty for
/// a flat triangle.
fn candidates(mesh: &TriMesh, t: usize, l: DMat2, floor: f64) -> Vec<(DVec2, f64)> {
    let p = mesh.tri[t].map(|i| l * mesh.uv[i as usize]);
    let side = |k: usize| p[k].distance_squared(p[(k + 1) % 3]);
    let k = (0..3)
        .min_by(|&i, &j| side(i).total_cmp(&side(j)))
        .unwrap_or(0);
    let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
    let (ab, ac) = (b - a, c - a);
    let cross = ab.perp_dot(ac);
    if cross.abs() <= 1e-300 {
        return vec![];
    }
    let cc =
        a + (ac.length_squared() * ab.perp() - ab.length_squared() * ac.perp()) * (0.5 / cross);
    let shortest = ab.length();
    let back = l.inverse();
    let mut out = vec![(back * cc, shortest)];
    let mid = (a + b) * 0.5;
    let off = mid + (cc - mid).normalize_or_zero() * (0.5 * shortest / (0.5 * floor).tan());
    if off.distance_squared(mid) < cc.distance_squared(mid) {
        out.push((back * off, shortest));
    }
    out
}

/// Nodes to add to the triangulation `mesh` of a face's boundary nodes so that its triangles'
/// smallest angles in the metric reach `floor` (radians) where the fixed boundary allows
/// (module contract). `retriangulate` triangulates the boundary nodes with the nodes given
/// (the face's constrained Delaunay with eq. 19's flips); `metric` is M_uv.
pub fn shape_nodes(
    mesh: &TriMesh,
    metric: impl Fn(DVec2) -> DMat2,
    floor: f64,
    max_nodes: usize,
    mut retriangulate: impl FnMut(&[DVec2]) -> Option<TriMesh>,
) -> Vec<DVec2> {
    let mut added: Vec<DVec2> = Vec::new();
    let mut current = mesh.clone();
    for _ in 0..MAX_ROUNDS {
        // This round's nodes, each with its metric root and the spacing it keeps.
        let mut round: Vec<(DVec2, DMat2, f64)> = Vec::new();
        // The triangles below the floor, worst first (ties by index: deterministic).
        let mut bad: Vec<(f64, usize, DMat2)> = (0..current.tri.len())
            .filter_map(|t| {
                let (angle, l) = metric_angle(&current, t, &metric);
                (angle < floor).then_some((angle, t, l))
            })
            .collect();
        bad.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        // Circumcentres first, over all the bad triangles; off-centres only in a round that
        // found no circumcentre to insert (spent on the worst triangles first, they took the
        // budget the fan-splitting circumcentres of the next needed: holed_plate's plates
        // 0.69 -> 0.57 degrees).
        for (pass, &(_, t, l)) in [0, 1]
            .into_iter()
            .flat_map(|pass| bad.iter().map(move |b| (pass, b)))
        {
            if added.len() + round.len() >= max_nodes || (pass == 1 && !round.is_empty()) {
                break;
            }
            let usable = |&(q, shortest): &(DVec2, f64)| {
                let Some(at) = locate(&current, t, q) else {
                    return false;
                };
                if encroaches(&current, at, q, l, floor) {
                    return false;
                }
                // Not at a node, nor beside another of this round's (one triangle's fix must
                // not be made twice by its neighbour's).
                let near = |x: DVec2, m: DMat2, r: f64| (m * (x - q)).length() < 0.5 * r;
                !(current.tri[at]
                    .iter()
                    .any(|&i| near(current.uv[i as usize], l, shortest))
                    || round
                        .iter()
                        .any(|&(x, m, r)| near(x, m, r) || near(x, l, shortest)))
            };
            let found = candidates(&current, t, l, floor)
                .into_iter()
                .skip(pass)
                .take(1)
                .find(usable);
            if let Some((q, shortest)) = found {
                round.push((q, l, shortest));
            }
        }
        if round.is_empty() {
            break;
        }
        let before = added.len();
        added.extend(round.iter().map(|r| r.0));
        match retriangulate(&added) {
            Some(m) => current = m,
            None => {
                added.truncate(before);
                break;
            }
        }
    }
    // Where the budget ran out, the face's smallest angle is what the nodes bought (a full
    // refinement keeps them all: it lifts every triangle it can): keep the fewest, in
    // the order they were placed (worst triangles first), that already give it. Later nodes
    // fix triangles better than the worst, two triangles each (holed_plate's plates: the
    // first 2 of 6 give the same 0.74 degrees). Bisected: the worst angle rises with the
    // nodes placed, so the shortest prefix reaching the final one is found in log2 steps.
    // Reaching it within rounding: a disc's fan around its centre node has one angle in every
    // triangle, and a later node that leaves some of them is no gain (fixtures/assembly.step's
    // caps kept a second node for 1e-16 radians).
    if added.len() > 1 && added.len() >= max_nodes {
        let goal = worst_angle(&current, &metric) * (1.0 - 1e-9);
        let (mut lo, mut hi) = (0, added.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            let reaches =
                retriangulate(&added[..mid]).is_some_and(|m| worst_angle(&m, &metric) >= goal);
            if reaches {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        added.truncate(lo);
    }
    added
}

/// Triangle `t`'s smallest angle (radians) in the metric at its centroid, and that metric's
/// root.
fn metric_angle(mesh: &TriMesh, t: usize, metric: &impl Fn(DVec2) -> DMat2) -> (f64, DMat2) {
    let [a, b, c] = mesh.tri[t].map(|i| mesh.uv[i as usize]);
    let l = metric_root(metric((a + b + c) / 3.0));
    (smallest_angle(l * a, l * b, l * c), l)
}

/// The smallest angle (radians) of the triangles of `mesh`, each in the metric at its
/// centroid.
fn worst_angle(mesh: &TriMesh, metric: &impl Fn(DVec2) -> DMat2) -> f64 {
    (0..mesh.tri.len())
        .map(|t| metric_angle(mesh, t, metric).0)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::delaunay::{PlaneMap, triangulate};

    fn square_map() -> PlaneMap {
        PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        }
    }

    /// A square's boundary with many nodes on one side and one node on the others: the fan
    /// from the far corners is all slivers. Unbounded, refinement adds nodes until nine in ten
    /// triangles reach the floor (the rest stand against the three long sides, which cannot be
    /// split here), every node inside; with a budget of four, the worst triangle still gains.
    #[test]
    fn slivers_of_a_fan_are_mended_inside_the_region() {
        let mut uv: Vec<DVec2> = (0..=20).map(|i| DVec2::new(i as f64 / 20.0, 0.0)).collect();
        uv.push(DVec2::new(1.0, 1.0));
        uv.push(DVec2::new(0.0, 1.0));
        let n = uv.len() as u32;
        let segments: Vec<[u32; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
        let map = square_map();
        let mesh = triangulate(&uv, &segments, &[], &map).unwrap();
        let floor = 20f64.to_radians();
        let angles = |m: &TriMesh| -> Vec<f64> {
            m.tri
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| m.uv[i as usize]);
                    smallest_angle(a, b, c)
                })
                .collect()
        };
        let worst = |m: &TriMesh| angles(m).into_iter().fold(f64::INFINITY, f64::min);
        let worst_before = worst(&mesh);
        assert!(worst_before < 5f64.to_radians());
        let refined = |budget: usize| {
            let nodes = shape_nodes(
                &mesh,
                |_| DMat2::IDENTITY,
                floor,
                budget,
                |extra| {
                    let all: Vec<DVec2> = uv.iter().chain(extra).copied().collect();
                    triangulate(&all, &segments, &[], &map).ok()
                },
            );
            assert!(!nodes.is_empty() && nodes.len() <= budget.min(200));
            assert!(
                nodes
                    .iter()
                    .all(|q| q.x > 0.0 && q.x < 1.0 && q.y > 0.0 && q.y < 1.0)
            );
            let all: Vec<DVec2> = uv.iter().chain(&nodes).copied().collect();
            triangulate(&all, &segments, &[], &map).unwrap()
        };
        let full = refined(1000);
        let good = angles(&full).iter().filter(|a| **a >= floor).count();
        assert!(
            good * 10 >= full.tri.len() * 9,
            "{good} of {}",
            full.tri.len()
        );
        let budgeted = refined(4);
        assert!(
            worst(&budgeted) > worst_before,
            "{} -> {} degrees",
            worst_before.to_degrees(),
            worst(&budgeted).to_degrees()
        );
    }

    /// An equilateral triangle needs nothing.
    #[test]
    fn a_good_triangle_is_left_alone() {
        let uv = vec![DVec2::ZERO, DVec2::X, DVec2::new(0.5, 0.75f64.sqrt())];
        let segments = [[0, 1], [1, 2], [2, 0]];
        let mesh = triangulate(&uv, &segments, &[], &square_map()).unwrap();
        let nodes = shape_nodes(&mesh, |_| DMat2::IDENTITY, 0.5, 10, |_| None);
        assert!(nodes.is_empty());
    }

    /// In a metric that stretches x by 10, a triangle long in x is equilateral: the angle is
    /// the metric's, and no node is asked for.
    #[test]
    fn angles_are_measured_in_the_metric() {
        let uv = vec![
            DVec2::ZERO,
            DVec2::new(10.0, 0.0),
            DVec2::new(5.0, 0.75f64.sqrt()),
        ];
        let segments = [[0, 1], [1, 2], [2, 0]];
        let mesh = triangulate(&uv, &segments, &[], &square_map()).unwrap();
        let m = DMat2::from_diagonal(DVec2::new(0.01, 1.0));
        let nodes = shape_nodes(&mesh, |_| m, 50f64.to_radians(), 10, |_| None);
        assert!(nodes.is_empty());
        assert!(
            smallest_angle(uv[0], uv[1], uv[2]) < 0.2,
            "in (u, v) the triangle is a sliver"
        );
    }
}
