//! Removal of a node from a face's triangulation: the triangles around it give way to a
//! triangulation of the polygon they leave, by ears (Meisters, "Polygons have ears", 1975), and
//! eq. 19's flips from the polygon's edges restore the metric Delaunay property, which only
//! they can have lost (Devillers, "On deletion in Delaunay triangulations", 2002, removes by
//! the same hole, its ears chosen by the empty circle; here the flips choose). A packing whose
//! bubbles crossed an edge between two adjacency refreshes, or whose population control
//! removed a few, rebuilt the whole face's triangulation: a sixth of packing the 100k torus.
//!
//! Contract: [`remove`] takes an interior node (every triangle around it present, none of its
//! edges a constraint) out of the triangles: its d triangles become the polygon's d - 2 in
//! their first slots, the last two are left dead (`tri` of [`NONE`]) for [`compact`] to drop,
//! and the node keeps its index and its (u, v), in no triangle. Anything
//! else (a node on the region's boundary or a constraint, a polygon no ear can be cut from)
//! leaves the mesh as it was and says why. Adjacency stays symmetric, every live triangle
//! counter-clockwise. Deterministic: the ears are taken in the polygon's order.

use super::delaunay::{FlipTensor, NONE, TriMesh, flip_from, orient, proper};
use super::insertion::Refused;
use glam::{DMat2, DVec2};

/// For each node, a live triangle it is a corner of (NONE for a node in none).
pub fn corner_triangles(mesh: &TriMesh) -> Vec<u32> {
    let mut at = vec![NONE; mesh.uv.len()];
    for (t, tri) in mesh.tri.iter().enumerate() {
        if tri[0] != NONE {
            for &i in tri {
                at[i as usize] = t as u32;
            }
        }
    }
    at
}

/// One side of the polygon left by a removal, from its vertex to the next: what lies across
/// it (the triangle and its corner opposite the side, or a constraint bit with it).
#[derive(Clone, Copy)]
struct Side {
    vertex: u32,
    across: u32,
    fixed: u8,
}

/// Removes node `p` (module contract); `near` is a triangle with `p` as a corner (as
/// [`corner_triangles`] gives). Returns the flips made, or why nothing changed.
pub fn remove(
    mesh: &mut TriMesh,
    p: u32,
    near: u32,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> Result<usize, Refused> {
    let ring = ring_around(mesh, p, near).ok_or(Refused::Degenerate)?;
    // The polygon: triangle (p, x, y) of the ring gives the side x -> y across from p.
    let mut sides: Vec<Side> = ring
        .iter()
        .map(|&(t, j)| Side {
            vertex: mesh.tri[t][(j + 1) % 3],
            across: mesh.nbr[t][j],
            fixed: mesh.fixed[t] >> j & 1,
        })
        .collect();
    let ears = cut_ears(mesh, &sides).ok_or(Refused::Degenerate)?;
    // The outer triangles' sides that pointed at the ring, found before any slot is reused.
    let back: Vec<Option<usize>> = ring
        .iter()
        .map(|&(t, j)| {
            let o = mesh.nbr[t][j];
            (o != NONE).then(|| (0..3).find(|&k| mesh.nbr[o as usize][k] == t as u32))?
        })
        .collect();
    let outer_slot: Vec<(u32, Option<usize>)> = sides
        .iter()
        .zip(&back)
        .map(|(s, b)| (s.across, *b))
        .collect();
    // Ear k of the polygon (a, b, c at its positions) goes into the ring's k-th slot.
    let slots: Vec<usize> = ring.iter().map(|&(t, _)| t).collect();
    let mut queue: Vec<(u32, u8)> = Vec::new();
    // Which original side (index into `outer_slot`) each polygon side is, or None for a
    // diagonal made by an earlier ear.
    let mut origin: Vec<Option<usize>> = (0..sides.len()).map(Some).collect();
    for (k, &at) in ears.iter().enumerate() {
        let t = slots[k];
        let n = sides.len();
        let (ia, ic) = ((at + n - 1) % n, (at + 1) % n);
        let (a, b, c) = (sides[ia].vertex, sides[at].vertex, sides[ic].vertex);
        // t = (a, b, c): opposite a is b -> c (side at), opposite c is a -> b (side ia),
        // opposite b is c -> a, the new side a -> c.
        let last = n == 3;
        mesh.tri[t] = [a, b, c];
        mesh.nbr[t] = [sides[at].across, NONE, sides[ia].across];
        mesh.fixed[t] = sides[at].fixed | sides[ia].fixed << 2;
        // The last ear closes the polygon: its third side c -> a is the polygon's too.
        let mut linked = vec![(at, 0usize), (ia, 2)];
        if last {
            mesh.nbr[t][1] = sides[ic].across;
            mesh.fixed[t] |= sides[ic].fixed << 1;
            linked.push((ic, 1));
        }
        for (s, corner) in linked {
            let side = sides[s];
            match origin[s] {
                // An original side: its outer triangle now looks at t.
                Some(o) => {
                    if let (outer, Some(back)) = outer_slot[o]
                        && outer != NONE
                    {
                        mesh.nbr[outer as usize][back] = t as u32;
                    }
                }
                // The diagonal an earlier ear left, at that ear's corner 1.
                None => mesh.nbr[side.across as usize][1] = t as u32,
            }
            if side.fixed == 0 && side.across != NONE {
                queue.push((t as u32, corner as u8));
            }
        }
        if last {
            break;
        }
        // The polygon loses b; side a now runs a -> c, across from t's corner 1.
        sides[ia] = Side {
            vertex: a,
            across: t as u32,
            fixed: 0,
        };
        origin[ia] = None;
        sides.remove(at);
        origin.remove(at);
    }
    for &t in &slots[ears.len()..] {
        mesh.tri[t] = [NONE; 3];
        mesh.nbr[t] = [NONE; 3];
        mesh.fixed[t] = 0;
    }
    Ok(flip_from(mesh, metric, tensor, queue))
}

/// The triangles around `p` in counter-clockwise order, each with `p`'s corner in it, from
/// `near`; None unless `p` is an interior node none of whose edges is a constraint.
fn ring_around(mesh: &TriMesh, p: u32, near: u32) -> Option<Vec<(usize, usize)>> {
    let start = near as usize;
    let corner = |t: usize| mesh.tri[t].iter().position(|&i| i == p);
    let mut ring = Vec::new();
    let mut t = start;
    loop {
        let j = corner(t)?;
        // The edges p -> x and y -> p (x, y the next corners): none may be a constraint.
        if mesh.fixed[t] & !(1 << j) != 0 {
            return None;
        }
        ring.push((t, j));
        // Across p -> y (opposite x, corner j + 1) is the next triangle counter-clockwise.
        let next = mesh.nbr[t][(j + 1) % 3];
        if next == NONE || ring.len() > 64 {
            return None;
        }
        t = next as usize;
        if t == start {
            return (ring.len() >= 3).then_some(ring);
        }
    }
}

/// The order in which ears are cut from the polygon (each an index into the polygon as it is
/// when that ear is cut): an ear is a counter-clockwise corner whose triangle holds no other
/// vertex of the polygon. None when the polygon runs out of ears (a degenerate star).
fn cut_ears(mesh: &TriMesh, sides: &[Side]) -> Option<Vec<usize>> {
    let uv = |i: u32| mesh.uv[i as usize];
    let mut polygon: Vec<u32> = sides.iter().map(|s| s.vertex).collect();
    let mut ears = Vec::new();
    while polygon.len() > 3 {
        let n = polygon.len();
        let ear = (0..n).find(|&i| {
            let (a, b, c) = (polygon[(i + n - 1) % n], polygon[i], polygon[(i + 1) % n]);
            let (pa, pb, pc) = (uv(a), uv(b), uv(c));
            proper(pa, pb, pc)
                && polygon.iter().all(|&v| {
                    v == a
                        || v == b
                        || v == c
                        || !(orient(pa, pb, uv(v)) >= 0.0
                            && orient(pb, pc, uv(v)) >= 0.0
                            && orient(pc, pa, uv(v)) >= 0.0)
                })
        })?;
        ears.push(ear);
        polygon.remove(ear);
    }
    if !proper(uv(polygon[0]), uv(polygon[1]), uv(polygon[2])) {
        return None;
    }
    // The last triangle: its corner 1 is the polygon's second vertex.
    ears.push(1);
    Some(ears)
}

/// Drops the dead triangles, renumbering the others' adjacency (their order kept).
pub fn compact(mesh: &mut TriMesh) {
    let mut new_index = vec![NONE; mesh.tri.len()];
    let mut live = 0u32;
    for (t, slot) in new_index.iter_mut().enumerate() {
        if !mesh.is_dead(t) {
            *slot = live;
            live += 1;
        }
    }
    if live as usize == mesh.tri.len() {
        return;
    }
    let mut w = 0;
    for t in 0..mesh.tri.len() {
        if new_index[t] == NONE {
            continue;
        }
        mesh.tri[w] = mesh.tri[t];
        mesh.nbr[w] = mesh.nbr[t].map(|o| {
            if o == NONE {
                NONE
            } else {
                new_index[o as usize]
            }
        });
        mesh.fixed[w] = mesh.fixed[t];
        w += 1;
    }
    mesh.tri.truncate(w);
    mesh.nbr.truncate(w);
    mesh.fixed.truncate(w);
}

/// Removes `nodes` (ascending) from `mesh` and from its nodes, the others renumbered in
/// order (as a packing's population control drops bubbles). False when a removal is refused:
/// the mesh is then in no useful state and the caller triangulates anew.
pub fn remove_nodes(
    mesh: &mut TriMesh,
    nodes: &[u32],
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> bool {
    if nodes.is_empty() {
        return true;
    }
    if nodes.len() > MAX_RELOCATIONS {
        return false;
    }
    if !remove_each(mesh, nodes, metric, tensor) {
        return false;
    }
    compact(mesh);
    let mut new_index = vec![NONE; mesh.uv.len()];
    let mut gone = nodes.iter().peekable();
    let mut next = 0u32;
    for (i, slot) in new_index.iter_mut().enumerate() {
        if gone.next_if_eq(&&(i as u32)).is_none() {
            *slot = next;
            next += 1;
        }
    }
    for t in &mut mesh.tri {
        *t = t.map(|i| new_index[i as usize]);
    }
    drop_listed(&mut mesh.uv, nodes);
    true
}

/// Removes each of `nodes` in turn (the triangles around each found from a table of
/// corners, made again where a removal changed them); false at the first refused.
fn remove_each(
    mesh: &mut TriMesh,
    nodes: &[u32],
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> bool {
    let mut corners = corner_triangles(mesh);
    for &p in nodes {
        let near = corners[p as usize];
        if near == NONE || !mesh.tri[near as usize].contains(&p) {
            corners = corner_triangles(mesh);
        }
        if remove(mesh, p, corners[p as usize], metric, tensor).is_err() {
            return false;
        }
    }
    true
}

/// Drops the items at `listed` (ascending indices) from `items`, the others kept in order:
/// per-node data renumbered as [`remove_nodes`] renumbers the nodes.
pub fn drop_listed<T>(items: &mut Vec<T>, listed: &[u32]) {
    let mut gone = listed.iter().peekable();
    let mut i = 0u32;
    items.retain(|_| {
        let keep = gone.next_if_eq(&&i).is_none();
        i += 1;
        keep
    });
}

/// Bubbles at most that [`move_nodes`] relocates one by one: beyond, a new triangulation.
const MAX_RELOCATIONS: usize = 256;

/// Moves the nodes of `mesh` (valid where they are) to `to`: those whose moves would turn a
/// triangle over are removed where they were and inserted where they went (flips mending
/// each), the others moved in place. False when that cannot be done (too many such nodes, a
/// removal or insertion refused, a triangle turned over by nodes that stay in place): the
/// mesh is then in no useful state and the caller triangulates anew. The fixed nodes
/// (`mesh.uv[..fixed]`) must not move.
pub fn move_nodes(
    mesh: &mut TriMesh,
    to: &[DVec2],
    fixed: usize,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> bool {
    let turned_over = |mesh: &TriMesh, at: &dyn Fn(u32) -> DVec2, t: usize| {
        if mesh.is_dead(t) {
            return false;
        }
        let [a, b, c] = mesh.tri[t].map(at);
        !proper(a, b, c)
    };
    let moved = |i: u32| mesh.uv[i as usize] != to[i as usize];
    let mut crossing: Vec<u32> = (0..mesh.tri.len())
        .filter(|&t| turned_over(mesh, &|i| to[i as usize], t))
        .flat_map(|t| mesh.tri[t])
        .filter(|&i| i as usize >= fixed && moved(i))
        .collect();
    crossing.sort_unstable();
    crossing.dedup();
    if crossing.len() > MAX_RELOCATIONS {
        return false;
    }
    if !remove_each(mesh, &crossing, metric, tensor) {
        return false;
    }
    let mut placed = vec![true; mesh.uv.len()];
    for &p in &crossing {
        placed[p as usize] = false;
    }
    for (i, q) in to.iter().enumerate() {
        if placed[i] {
            mesh.uv[i] = *q;
        }
    }
    if (0..mesh.tri.len()).any(|t| turned_over(mesh, &|i| mesh.uv[i as usize], t)) {
        return false;
    }
    let mut hint = 0;
    for &p in &crossing {
        let q = to[p as usize];
        if super::insertion::insert_node(mesh, p, q, &mut hint, metric, tensor).is_err() {
            return false;
        }
    }
    compact(mesh);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::delaunay::{PlaneMap, anisotropic_flips, tests::check, triangulate};

    fn iso(_: DVec2) -> DMat2 {
        DMat2::IDENTITY
    }

    const T: FlipTensor = FlipTensor::Barycentre;

    /// A square's corners, its boundary constrained, and interior nodes.
    fn square_with(interior: &[(f64, f64)]) -> TriMesh {
        let corners = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)];
        let uv: Vec<DVec2> = corners.iter().chain(interior).map(|&p| p.into()).collect();
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        };
        triangulate(&uv, &[[0, 1], [1, 2], [2, 3], [3, 0]], &[], &map).unwrap()
    }

    fn area(m: &TriMesh) -> f64 {
        (0..m.tri.len())
            .filter(|&t| !m.is_dead(t))
            .map(|t| {
                let [a, b, c] = m.tri[t].map(|i| m.uv[i as usize]);
                orient(a, b, c) / 2.0
            })
            .sum()
    }

    /// The centre of a hexagon leaves a hole of six sides, filled by four triangles: two
    /// fewer, the same area, the node in none of them, the mesh valid once compacted.
    #[test]
    fn removes_the_centre_of_a_fan() {
        let ring: Vec<(f64, f64)> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_3;
                (2.0 + a.cos(), 2.0 + a.sin())
            })
            .collect();
        let mut m = square_with(&[ring.as_slice(), &[(2.0, 2.0)]].concat());
        let centre = 10;
        let before = (m.tri.len(), area(&m));
        let near = corner_triangles(&m)[centre];
        remove(&mut m, centre as u32, near, &iso, T).unwrap();
        compact(&mut m);
        check(&m);
        assert_eq!(m.tri.len(), before.0 - 2);
        assert!((area(&m) - before.1).abs() < 1e-12);
        assert!(m.tri.iter().all(|t| !t.contains(&(centre as u32))));
        assert_eq!(
            anisotropic_flips(&mut m, iso, T),
            0,
            "the flips ran to their end"
        );
    }

    /// A node whose polygon is not convex (a reflex vertex pointing at it): an ear may not be
    /// cut across the reflex vertex, and the hole is still filled exactly.
    #[test]
    fn fills_a_polygon_that_is_not_convex() {
        let mut m = square_with(&[(2.0, 2.0), (2.0, 2.6), (1.0, 3.0), (3.0, 3.0), (2.0, 1.0)]);
        let p = 4;
        let before = area(&m);
        let near = corner_triangles(&m)[p];
        let ring = ring_around(&m, p as u32, near).unwrap();
        let polygon: Vec<DVec2> = ring
            .iter()
            .map(|&(t, j)| m.uv[m.tri[t][(j + 1) % 3] as usize])
            .collect();
        let n = polygon.len();
        let reflex = (0..n)
            .any(|i| orient(polygon[(i + n - 1) % n], polygon[i], polygon[(i + 1) % n]) < 0.0);
        assert!(
            reflex,
            "the polygon must have a reflex vertex to test anything"
        );
        remove(&mut m, p as u32, near, &iso, T).unwrap();
        compact(&mut m);
        check(&m);
        assert!((area(&m) - before).abs() < 1e-12);
    }

    /// A node on the region's boundary (a corner of the square) or at the end of a
    /// constraint is refused, and nothing changes.
    #[test]
    fn refuses_a_node_on_the_boundary() {
        let mut m = square_with(&[(2.0, 2.0)]);
        let before = m.clone();
        let near = corner_triangles(&m)[0];
        assert_eq!(remove(&mut m, 0, near, &iso, T), Err(Refused::Degenerate));
        assert_eq!(
            (&m.tri, &m.nbr, &m.fixed),
            (&before.tri, &before.nbr, &before.fixed)
        );
    }

    /// A node moved across an edge (into the triangle beyond its neighbour) turns a triangle
    /// over, which no flip mends: it is taken out and put in again, and the mesh is valid
    /// with every node where it was sent and no flip left to make.
    #[test]
    fn move_nodes_relocates_a_node_that_crossed_an_edge() {
        let interior = [
            (1.0, 1.0),
            (2.0, 1.2),
            (3.0, 1.0),
            (1.5, 2.5),
            (2.6, 2.7),
            (2.0, 3.4),
        ];
        let mut m = square_with(&interior);
        let mut to = m.uv.clone();
        to[4] = DVec2::new(2.4, 2.9); // (1, 1) past (2, 1.2), (1.5, 2.5) and (2.6, 2.7)
        let turned = m.tri.iter().any(|t| {
            let [a, b, c] = t.map(|i| to[i as usize]);
            orient(a, b, c) <= 0.0
        });
        assert!(
            turned,
            "the move must turn a triangle over to test anything"
        );
        assert!(move_nodes(&mut m, &to, 4, &iso, T));
        check(&m);
        assert_eq!(m.uv, to);
        assert!((area(&m) - 16.0).abs() < 1e-12);
        assert_eq!(
            m.tri.len(),
            2 * m.uv.len() - 4 - 2,
            "every node in the triangulation"
        );
        assert_eq!(anisotropic_flips(&mut m, iso, T), 0);
    }
}
