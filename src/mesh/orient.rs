//! Consistent face orientation of a body mesh, as OpenCASCADE's ShapeFix_Shell does for the
//! B-rep: two faces that share a mesh edge must run along it in opposite directions. A file
//! whose face senses and loop directions disagree (turbine_euclid's cone) can leave one face
//! against its neighbours; its triangles are then turned over instead of meeting them the
//! same way, which no viewer or solid check accepts.
//!
//! Contract: [`orient_faces`] returns, per face (a range of triangles), whether to turn it
//! over. Faces linked by shared edges (edges used by exactly two faces) form components; in
//! each, a breadth-first walk from the first face decides every face by the majority of its
//! shared edges with faces already decided, then the whole component is turned over if that
//! keeps more faces as they were (fewer changes of what the file said). A closed body (every
//! edge shared) is then turned over as a whole if it encloses a negative volume. A mesh that
//! is already consistent is left alone.

use glam::DVec3;
use std::collections::HashMap;

/// Which faces to turn over (module contract). `faces` are ranges into `triangles`.
pub fn orient_faces(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    faces: &[std::ops::Range<usize>],
    closed: bool,
) -> Vec<bool> {
    let n = faces.len();
    // Edge -> (face, runs from the lower vertex id to the higher) of each use.
    let mut uses: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    for (f, range) in faces.iter().enumerate() {
        for t in &triangles[range.clone()] {
            for k in 0..3 {
                let (p, q) = (t[k], t[(k + 1) % 3]);
                uses.entry((p.min(q), p.max(q)))
                    .or_default()
                    .push((f, p < q));
            }
        }
    }
    // Face pairs: votes for "same orientation" (+1: opposite runs) and "one is turned" (-1).
    let mut votes: HashMap<(usize, usize), i64> = HashMap::new();
    for u in uses.values() {
        if let [(a, da), (b, db)] = u[..] {
            if a != b {
                let key = (a.min(b), a.max(b));
                *votes.entry(key).or_default() += if da != db { 1 } else { -1 };
            }
        }
    }
    let mut links: Vec<Vec<(usize, i64)>> = vec![vec![]; n];
    let mut pairs: Vec<_> = votes.into_iter().collect();
    pairs.sort_unstable();
    for ((a, b), v) in pairs {
        links[a].push((b, v));
        links[b].push((a, v));
    }
    let mut flip: Vec<Option<bool>> = vec![None; n];
    for start in 0..n {
        if flip[start].is_some() {
            continue;
        }
        flip[start] = Some(false);
        let mut component = vec![start];
        let mut head = 0;
        while head < component.len() {
            let f = component[head];
            head += 1;
            for &(g, _) in &links[f] {
                if flip[g].is_some() {
                    continue;
                }
                // The majority over g's shared edges with decided faces.
                let score: i64 = links[g]
                    .iter()
                    .filter_map(|&(h, v)| flip[h].map(|fh| if fh { -v } else { v }))
                    .sum();
                flip[g] = Some(score < 0);
                component.push(g);
            }
        }
        let turned = component.iter().filter(|&&f| flip[f] == Some(true)).count();
        if 2 * turned > component.len() {
            for &f in &component {
                flip[f] = flip[f].map(|x| !x);
            }
        }
    }
    let mut flip: Vec<bool> = flip.into_iter().map(|x| x.unwrap_or(false)).collect();
    if closed {
        let volume: f64 = faces
            .iter()
            .zip(&flip)
            .flat_map(|(r, &fl)| {
                triangles[r.clone()].iter().map(move |t| {
                    let [a, b, c] = t.map(|i| positions[i as usize]);
                    let v = a.dot(b.cross(c));
                    if fl { -v } else { v }
                })
            })
            .sum();
        if volume < 0.0 {
            for x in &mut flip {
                *x = !*x;
            }
        }
    }
    flip
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetrahedron() -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        (p, vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    }

    fn ranges(n: usize) -> Vec<std::ops::Range<usize>> {
        (0..n).map(|i| i..i + 1).collect()
    }

    /// A consistent, outward tetrahedron (one face per triangle) is left alone.
    #[test]
    fn consistent_mesh_is_left_alone() {
        let (p, t) = tetrahedron();
        assert_eq!(orient_faces(&p, &t, &ranges(4), true), vec![false; 4]);
    }

    /// One face turned against its three neighbours is the one turned back (the majority
    /// keeps its orientation).
    #[test]
    fn the_odd_face_out_is_turned() {
        let (p, mut t) = tetrahedron();
        t[2].swap(1, 2);
        assert_eq!(
            orient_faces(&p, &t, &ranges(4), true),
            vec![false, false, true, false]
        );
    }

    /// A closed mesh that is consistent but inside out is turned over as a whole.
    #[test]
    fn inside_out_closed_mesh_is_turned_over() {
        let (p, mut t) = tetrahedron();
        for x in &mut t {
            x.swap(1, 2);
        }
        assert_eq!(orient_faces(&p, &t, &ranges(4), true), vec![true; 4]);
        // Open: no inside, so consistency is all that is asked.
        assert_eq!(orient_faces(&p, &t[..3], &ranges(3), false), vec![false; 3]);
    }
}
