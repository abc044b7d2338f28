//! Coinciding chords: each face is triangulated on its own, so two faces can both join the
//! same two boundary nodes by an interior edge (a chord), or one face can join two nodes that
//! another face's boundary joins directly. A straight segment between the same two points is
//! the same segment in 3D: the mesh then has an edge of four triangles instead of two (non-
//! manifold), although every face is right on its own. It happens where a face touches its
//! neighbour's edge at two nodes (stress models 1:133 and 1:184 of scripts/stress_models.py:
//! a cone and a torus meeting along two close curves; a cone touching the line where two
//! planes meet).
//!
//! Contract: [`split_coinciding_chords`] runs after every face is meshed. A chord that some
//! face's boundary also joins is split in every face that has it; a chord that several faces
//! have is split in all but the first. Splitting inserts the surface point at the chord's
//! midpoint in (u, v) and replaces its two triangles by four, so nothing else of the face
//! changes and the output stays deterministic. Returns the faces changed, in order.

use super::delaunay::TriMesh;
use crate::geom::Surface;
use glam::DVec3;
use std::collections::{HashMap, HashSet};

/// What the pass reads and changes of one meshed face.
pub struct ChordFace<'a> {
    /// Global node ids of its fixed (boundary) nodes, which come first.
    pub global: &'a [u32],
    /// Its (u, v) triangulation, counter-clockwise.
    pub uv_mesh: &'a mut TriMesh,
    /// Its nodes in 3D.
    pub points: &'a mut Vec<DVec3>,
    /// Its triangles turned to the face's sense (`TriMesh::oriented_triangles`).
    pub triangles: &'a mut Vec<[u32; 3]>,
    /// Nodes added to it (a split adds one).
    pub added: &'a mut usize,
    /// Its surface.
    pub surface: &'a Surface,
    /// Whether the face's normal is its surface's.
    pub same_sense: bool,
}

/// A chord of one face: the face's index and the local (low, high) nodes it joins.
type ChordUse = (usize, u32, u32);

/// Splits the chords that coincide with another face's edge (module contract). `segments`
/// holds every face's boundary segments as (low, high) global node pairs.
pub fn split_coinciding_chords(
    faces: &mut [ChordFace],
    segments: &HashSet<(u32, u32)>,
) -> Vec<usize> {
    // Global pair -> the faces and local nodes of the chords that join it, in face order.
    let mut chords: HashMap<(u32, u32), Vec<ChordUse>> = HashMap::new();
    for (fi, fm) in faces.iter().enumerate() {
        for (pair, i, j) in face_chords(fm) {
            chords.entry(pair).or_default().push((fi, i, j));
        }
    }
    let mut todo: Vec<ChordUse> = Vec::new();
    for (pair, users) in &chords {
        let skip = usize::from(!segments.contains(pair));
        if skip == 0 || users.len() > 1 {
            todo.extend(users.iter().skip(skip).copied());
        }
    }
    todo.sort_unstable();
    for &(fi, i, j) in &todo {
        split_chord(&mut faces[fi], i, j);
    }
    let mut changed: Vec<usize> = todo.iter().map(|t| t.0).collect();
    changed.dedup();
    changed
}

/// A face's chords: node pairs of two triangles of the face (after those collapsed at a pole
/// are dropped) that are both boundary nodes of different global ids and not a segment of the
/// face's own boundary (a seam's are used on both sides too). As (low, high) global pairs,
/// with the local (low, high) edge of the (u, v) triangulation that joins them.
fn face_chords(fm: &ChordFace) -> Vec<((u32, u32), u32, u32)> {
    let fixed = fm.global.len() as u32;
    let global = |i: u32| fm.global[i as usize];
    let own: HashSet<(u32, u32)> = fm
        .uv_mesh
        .edges()
        .into_iter()
        .filter(|&(i, j, constrained)| constrained && i < fixed && j < fixed)
        .map(|(i, j, _)| (global(i).min(global(j)), global(i).max(global(j))))
        .collect();
    let mut sides: HashMap<(u32, u32), Vec<(u32, u32)>> = HashMap::new();
    for t in fm.triangles.iter() {
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            if i < fixed && j < fixed && global(i) != global(j) {
                let pair = (global(i).min(global(j)), global(i).max(global(j)));
                sides.entry(pair).or_default().push((i.min(j), i.max(j)));
            }
        }
    }
    let mut out: Vec<((u32, u32), u32, u32)> = sides
        .into_iter()
        .filter(|(pair, locals)| locals.len() == 2 && locals[0] == locals[1] && !own.contains(pair))
        .map(|(pair, locals)| (pair, locals[0].0, locals[0].1))
        .collect();
    out.sort_unstable();
    out
}

/// Splits the edge (i, j) of the face's (u, v) triangulation at its midpoint: the two
/// triangles on it become four.
fn split_chord(fm: &mut ChordFace, i: u32, j: u32) {
    let mesh = &mut *fm.uv_mesh;
    let on: Vec<usize> = (0..mesh.tri.len())
        .filter(|&t| mesh.tri[t].contains(&i) && mesh.tri[t].contains(&j))
        .collect();
    if on.len() != 2 {
        return;
    }
    let mid = mesh.uv[i as usize].lerp(mesh.uv[j as usize], 0.5);
    let m = mesh.uv.len() as u32;
    mesh.uv.push(mid);
    fm.points.push(fm.surface.point(mid.x, mid.y));
    for &t in &on {
        let tri = mesh.tri[t];
        // Rotate so the split edge is (tri[0], tri[1]), counter-clockwise as before.
        let r = (0..3)
            .find(|&r| {
                let (a, b) = (tri[r], tri[(r + 1) % 3]);
                (a == i && b == j) || (a == j && b == i)
            })
            .expect("the triangle has the edge");
        let (a, b, c) = (tri[r], tri[(r + 1) % 3], tri[(r + 2) % 3]);
        // Constraint bits by the opposite corner: b-c is opposite a, c-a opposite b.
        let bit = |x: u32, y: u32| {
            (0..3).any(|k| {
                let (p, q) = mesh.edge(t, k);
                ((p == x && q == y) || (p == y && q == x)) && mesh.fixed[t] & (1 << k) != 0
            })
        };
        let (bc, ca) = (bit(b, c), bit(c, a));
        mesh.tri[t] = [a, m, c];
        mesh.fixed[t] = if ca { 1 << 1 } else { 0 };
        mesh.tri.push([m, b, c]);
        mesh.fixed.push(if bc { 1 } else { 0 });
    }
    mesh.link();
    *fm.triangles = mesh.oriented_triangles(fm.global, fm.same_sense).0;
    *fm.added += 1;
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    /// A unit square in z = 0 of four boundary nodes with global ids `global`, cut by its
    /// diagonal 0-2, sides 1-2 and 3-0 marked as constraints: its (u, v) mesh, points and
    /// oriented triangles.
    fn square(global: &[u32; 4]) -> (TriMesh, Vec<DVec3>, Vec<[u32; 3]>) {
        let uv = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        let mut mesh = TriMesh {
            uv: uv.clone(),
            tri: vec![[0, 1, 2], [0, 2, 3]],
            nbr: vec![],
            fixed: vec![0b001, 0b010],
        };
        mesh.link();
        let points = uv.iter().map(|q| q.extend(0.0)).collect();
        let triangles = mesh.oriented_triangles(global, true).0;
        (mesh, points, triangles)
    }

    const PLANE: Surface = Surface::Plane {
        frame: crate::geom::Frame::WORLD,
    };

    /// The diagonal is the square's one chord; splitting it leaves four triangles around a
    /// new centre node, each with one boundary edge, still counter-clockwise and covering the
    /// square.
    #[test]
    fn a_square_split_along_its_diagonal() {
        let global = [10, 11, 12, 13];
        let (mut mesh, mut points, mut triangles) = square(&global);
        let mut added = 0;
        let mut face = ChordFace {
            global: &global,
            uv_mesh: &mut mesh,
            points: &mut points,
            triangles: &mut triangles,
            added: &mut added,
            surface: &PLANE,
            same_sense: true,
        };
        assert_eq!(face_chords(&face), vec![((10, 12), 0, 2)]);
        split_chord(&mut face, 0, 2);
        assert!(face_chords(&face).is_empty(), "no chord is left");
        assert_eq!(face.triangles.len(), 4);
        assert_eq!(face.points[4], DVec3::new(0.5, 0.5, 0.0));
        let area: f64 = face
            .uv_mesh
            .tri
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| face.uv_mesh.uv[k as usize]);
                0.5 * (b - a).perp_dot(c - a)
            })
            .inspect(|&a| assert!(a > 0.0, "counter-clockwise"))
            .sum();
        assert!((area - 1.0).abs() < 1e-12);
        // The two sides marked as constraints stay marked; the new edges are not.
        let fixed_edges = face.uv_mesh.edges().iter().filter(|e| e.2).count();
        assert_eq!(fixed_edges, 2);
        assert_eq!(added, 1);
    }

    /// Two faces whose only chords join the same two global nodes: the chord is split in the
    /// second face only; a chord that another face's boundary joins is split wherever it is.
    #[test]
    fn which_faces_split_a_shared_chord() {
        let run = |segments: HashSet<(u32, u32)>| {
            let globals = [[1, 2, 3, 4], [1, 5, 3, 6]];
            let mut squares: Vec<_> = globals.iter().map(|g| (square(g), 0usize)).collect();
            let mut faces: Vec<ChordFace> = squares
                .iter_mut()
                .zip(&globals)
                .map(|(((mesh, points, triangles), added), global)| ChordFace {
                    global,
                    uv_mesh: mesh,
                    points,
                    triangles,
                    added,
                    surface: &PLANE,
                    same_sense: true,
                })
                .collect();
            split_coinciding_chords(&mut faces, &segments)
        };
        assert_eq!(
            run(HashSet::new()),
            vec![1],
            "the first face keeps its chord"
        );
        assert_eq!(
            run(HashSet::from([(1, 3)])),
            vec![0, 1],
            "an edge elsewhere: both split"
        );
    }
}
