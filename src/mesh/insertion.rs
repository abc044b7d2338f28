//! Incremental insertion of nodes into a face's triangulation (Lawson, "Software for C1
//! surface interpolation", 1977; the split-and-flip form): a node inside a triangle splits it
//! in three, a node on an edge splits the two triangles beside it in four, and eq. 19's flips
//! from the edges facing the new node ([`delaunay::flip_from`]) restore the metric Delaunay
//! property, which only those edges can have lost. Refinement adds a few nodes per round to a
//! face of many: a new triangulation of every node per round was a quarter of meshing the
//! 100k-triangle torus.
//!
//! Contract: [`insert`] adds the node at `uv` to `mesh` (pushed to `mesh.uv`) when it lies
//! inside the triangulated region, strictly inside a triangle or on an edge that is not a
//! constraint, and every new triangle is counter-clockwise; otherwise the mesh is left as it
//! was and the reason returned. A constraint is never split (boundary segments are shared
//! with the neighbouring faces' meshes), never flipped, and adjacency stays symmetric.
//! Deterministic: the walk that finds the triangle depends only on the mesh and the hint.
//!
//! [`delaunay::flip_from`]: super::delaunay::flip_from

use super::delaunay::{FlipTensor, NONE, TriMesh, flip_from, orient, proper};
use glam::{DMat2, DVec2};

/// Why a node was not inserted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Outside every triangle (the walk left the region, or found no triangle).
    Outside,
    /// On a constraint, or so near an edge or a corner that a new triangle would be flat.
    Degenerate,
}

/// Where a point is relative to triangle t: inside, or on its edge opposite corner k.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Place {
    Inside(usize),
    OnEdge(usize, usize),
}

/// Twice the area below which a point counts as on an edge, relative to the edge's squared
/// length: a node placed on an edge in (u, v) (refinement's edge samples, `lerp` of its ends)
/// is off it by rounding only.
const ON_EDGE: f64 = 1e-12;

/// Inserts `uv` (module contract), starting the search at triangle `hint` (updated to a
/// triangle next to the new node), and restores eq. 19 around it with `metric` and `tensor`.
/// Returns the flips made.
pub fn insert(
    mesh: &mut TriMesh,
    uv: DVec2,
    hint: &mut u32,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> Result<usize, Refused> {
    insert_node(mesh, mesh.uv.len() as u32, uv, hint, metric, tensor)
}

/// [`insert`] of node `p`: a new one (`mesh.uv.len()`) or one in no triangle, which a
/// removal left (`mesh::removal`), given its new place `uv`.
pub fn insert_node(
    mesh: &mut TriMesh,
    p: u32,
    uv: DVec2,
    hint: &mut u32,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> Result<usize, Refused> {
    let place = locate(mesh, uv, *hint as usize).ok_or(Refused::Outside)?;
    let queue = match place {
        Place::Inside(t) => split_triangle(mesh, t, p, uv)?,
        Place::OnEdge(t, k) => split_edge(mesh, t, k, p, uv)?,
    };
    *hint = queue[0].0;
    Ok(flip_from(mesh, metric, tensor, queue))
}

/// The triangle holding `p`, by a walk from `start` across the edges `p` lies beyond (their
/// first edge tried in turn, so the walk cannot circle in a non-Delaunay mesh), then a scan
/// of every triangle if the walk runs long.
fn locate(mesh: &TriMesh, p: DVec2, start: usize) -> Option<Place> {
    if mesh.tri.is_empty() {
        return None;
    }
    let mut t = start.min(mesh.tri.len() - 1);
    if mesh.is_dead(t) {
        t = (0..mesh.tri.len()).find(|&t| !mesh.is_dead(t))?;
    }
    let limit = 64 + 4 * (mesh.tri.len() as f64).sqrt() as usize;
    for step in 0..limit {
        let mut next = None;
        for j in 0..3 {
            let k = (j + step) % 3;
            let (a, b) = mesh.edge(t, k);
            let (a, b) = (mesh.uv[a as usize], mesh.uv[b as usize]);
            if orient(a, b, p) < -ON_EDGE * a.distance_squared(b) {
                next = Some(mesh.nbr[t][k]);
                break;
            }
        }
        match next {
            None => return Some(place_in(mesh, t, p)),
            Some(NONE) => break,
            Some(n) => t = n as usize,
        }
    }
    // Across a boundary or a long walk: any triangle that holds it (a face may have holes).
    (0..mesh.tri.len())
        .find(|&t| {
            !mesh.is_dead(t)
                && (0..3).all(|k| {
                    let (a, b) = mesh.edge(t, k);
                    let (a, b) = (mesh.uv[a as usize], mesh.uv[b as usize]);
                    orient(a, b, p) >= -ON_EDGE * a.distance_squared(b)
                })
        })
        .map(|t| place_in(mesh, t, p))
}

/// Inside t or on one of its edges (`p` is on the inner side of all three).
fn place_in(mesh: &TriMesh, t: usize, p: DVec2) -> Place {
    for k in 0..3 {
        let (a, b) = mesh.edge(t, k);
        let (a, b) = (mesh.uv[a as usize], mesh.uv[b as usize]);
        if orient(a, b, p).abs() <= ON_EDGE * a.distance_squared(b) {
            return Place::OnEdge(t, k);
        }
    }
    Place::Inside(t)
}

/// Node p at `uv`: a new node pushed, or a removed one given its new place.
fn set_node(mesh: &mut TriMesh, p: u32, uv: DVec2) {
    if p as usize == mesh.uv.len() {
        mesh.uv.push(uv);
    } else {
        mesh.uv[p as usize] = uv;
    }
}

/// t = (a0, a1, a2) into (p, a1, a2), (p, a2, a0), (p, a0, a1): the first in t's slot.
fn split_triangle(
    mesh: &mut TriMesh,
    t: usize,
    p: u32,
    uv: DVec2,
) -> Result<Vec<(u32, u8)>, Refused> {
    let [a0, a1, a2] = mesh.tri[t];
    let at = |i: u32| mesh.uv[i as usize];
    if !(proper(uv, at(a1), at(a2)) && proper(uv, at(a2), at(a0)) && proper(uv, at(a0), at(a1))) {
        return Err(Refused::Degenerate);
    }
    let n = mesh.nbr[t];
    let f = mesh.fixed[t];
    let (s1, s2) = (mesh.tri.len(), mesh.tri.len() + 1);
    set_node(mesh, p, uv);
    mesh.tri[t] = [p, a1, a2];
    mesh.nbr[t] = [n[0], s1 as u32, s2 as u32];
    mesh.fixed[t] = f & 1;
    mesh.tri.push([p, a2, a0]);
    mesh.nbr.push([n[1], s2 as u32, t as u32]);
    mesh.fixed.push(f >> 1 & 1);
    mesh.tri.push([p, a0, a1]);
    mesh.nbr.push([n[2], t as u32, s1 as u32]);
    mesh.fixed.push(f >> 2 & 1);
    mesh.relink(n[1], t, s1);
    mesh.relink(n[2], t, s2);
    Ok(vec![(t as u32, 0), (s1 as u32, 0), (s2 as u32, 0)])
}

/// Edge k of t = (c, a, b), shared with o = (d, b, a), into (p, c, a), (p, b, c) in t's
/// side and (p, d, b), (p, a, d) in o's: the first of each side in its old slot.
fn split_edge(
    mesh: &mut TriMesh,
    t: usize,
    k: usize,
    p: u32,
    uv: DVec2,
) -> Result<Vec<(u32, u8)>, Refused> {
    if mesh.fixed[t] >> k & 1 != 0 {
        return Err(Refused::Degenerate);
    }
    let Some((o, ko)) = mesh.across(t, k) else {
        return Err(Refused::Degenerate);
    };
    let c = mesh.tri[t][k];
    let a = mesh.tri[t][(k + 1) % 3];
    let b = mesh.tri[t][(k + 2) % 3];
    let d = mesh.tri[o][ko];
    let at = |i: u32| mesh.uv[i as usize];
    if !(proper(uv, at(c), at(a))
        && proper(uv, at(b), at(c))
        && proper(uv, at(d), at(b))
        && proper(uv, at(a), at(d)))
    {
        return Err(Refused::Degenerate);
    }
    let side = |tri: usize, j: usize| (mesh.nbr[tri][j], mesh.fixed[tri] >> j & 1);
    let (n_bc, f_bc) = side(t, (k + 1) % 3);
    let (n_ca, f_ca) = side(t, (k + 2) % 3);
    let (n_ad, f_ad) = side(o, (ko + 1) % 3);
    let (n_db, f_db) = side(o, (ko + 2) % 3);
    let (t2, t4) = (mesh.tri.len(), mesh.tri.len() + 1);
    set_node(mesh, p, uv);
    mesh.tri[t] = [p, c, a];
    mesh.nbr[t] = [n_ca, t4 as u32, t2 as u32];
    mesh.fixed[t] = f_ca;
    mesh.tri[o] = [p, d, b];
    mesh.nbr[o] = [n_db, t2 as u32, t4 as u32];
    mesh.fixed[o] = f_db;
    mesh.tri.push([p, b, c]);
    mesh.nbr.push([n_bc, t as u32, o as u32]);
    mesh.fixed.push(f_bc);
    mesh.tri.push([p, a, d]);
    mesh.nbr.push([n_ad, o as u32, t as u32]);
    mesh.fixed.push(f_ad);
    mesh.relink(n_bc, t, t2);
    mesh.relink(n_ad, o, t4);
    Ok(vec![
        (t as u32, 0),
        (t2 as u32, 0),
        (o as u32, 0),
        (t4 as u32, 0),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::delaunay::{PlaneMap, anisotropic_flips, tests::check, triangulate};

    fn square() -> TriMesh {
        let uv = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)].map(DVec2::from);
        let segments = [[0, 1], [1, 2], [2, 3], [3, 0]];
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        };
        triangulate(&uv, &segments, &[], &map).unwrap()
    }

    fn iso(_: DVec2) -> DMat2 {
        DMat2::IDENTITY
    }

    /// A node inside a triangle splits it in three, one on the diagonal splits both
    /// triangles in four; the mesh stays valid and covers the same area.
    #[test]
    fn splits_a_triangle_and_an_edge() {
        let area = |m: &TriMesh| -> f64 {
            m.tri
                .iter()
                .map(|t| {
                    orient(
                        m.uv[t[0] as usize],
                        m.uv[t[1] as usize],
                        m.uv[t[2] as usize],
                    )
                })
                .sum::<f64>()
                / 2.0
        };
        let mut m = square();
        let mut hint = 0;
        let t = FlipTensor::Barycentre;
        // The square's diagonal, whichever it is: its middle is (1, 1).
        insert(&mut m, DVec2::new(1.0, 1.0), &mut hint, &iso, t).unwrap();
        check(&m);
        assert_eq!(m.tri.len(), 4);
        assert!(
            m.tri.iter().all(|t| t.contains(&4)),
            "the centre joins every corner"
        );
        insert(&mut m, DVec2::new(1.0, 0.4), &mut hint, &iso, t).unwrap();
        check(&m);
        assert_eq!(m.tri.len(), 6);
        assert!((area(&m) - 4.0).abs() < 1e-12);
        assert_eq!(m.uv.len(), 6);
    }

    /// Nodes on the boundary, outside, or on a corner are refused and change nothing.
    #[test]
    fn refuses_constraints_outside_and_corners() {
        let mut m = square();
        let before = m.clone();
        let mut hint = 0;
        let t = FlipTensor::Barycentre;
        for (q, why) in [
            (DVec2::new(1.0, 0.0), Refused::Degenerate),
            (DVec2::new(3.0, 1.0), Refused::Outside),
            (DVec2::new(2.0, 2.0), Refused::Degenerate),
        ] {
            assert_eq!(insert(&mut m, q, &mut hint, &iso, t), Err(why), "{q}");
            assert_eq!((&m.tri, &m.nbr, m.uv.len()), (&before.tri, &before.nbr, 4));
        }
    }

    /// Inserted one by one, a grid's nodes give a mesh in which no flip is left to make:
    /// the flips from each new node's facing edges restored eq. 19 everywhere.
    #[test]
    fn leaves_no_flip_to_make() {
        let mut m = square();
        let mut hint = 0;
        let stretched = |_: DVec2| DMat2::from_diagonal(DVec2::new(1.0, 9.0));
        let t = FlipTensor::Barycentre;
        for i in 1..10 {
            for j in 1..10 {
                let q = DVec2::new(0.2 * i as f64 + 0.01 * j as f64, 0.2 * j as f64);
                insert(&mut m, q, &mut hint, &stretched, t).unwrap();
                check(&m);
            }
        }
        assert_eq!(m.uv.len(), 85);
        assert_eq!(anisotropic_flips(&mut m, stretched, t), 0);
    }
}
