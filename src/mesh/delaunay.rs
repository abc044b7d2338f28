//! Constrained Delaunay triangulation of a face's nodes in (u, v), then the anisotropic
//! circumcircle test of the paper's Section 6 (eq. 19). The only user of spade.
//!
//! Contract: [`triangulate`] takes nodes in (u, v), constraint segments (boundary loops and
//! inside curves) and a linear map `to_plane` under which spade works (a face-wide metric
//! transform, so spade's Euclidean Delaunay is already close to the metric one). It returns
//! the triangles inside the trimmed region (even-odd over the loop segments), counter-clockwise
//! in (u, v), with their neighbours, every constraint kept as a triangle edge. Crossing
//! constraints and coincident nodes are errors, never panics. [`anisotropic_flips`] then flips
//! non-constrained edges of convex quadrilaterals whose fourth node lies inside the
//! circumcircle after the four nodes are mapped by the metric at their barycentre (eq. 19;
//! or by the mean of the four nodes' tensors, the paper's footnote c, [`FlipTensor`]), until
//! none is left; it never flips a constraint and never makes a triangle inverted.

use glam::{DMat2, DVec2};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation as _};

/// No neighbour (a boundary of the triangulated region).
pub const NONE: u32 = u32::MAX;

/// Triangles over nodes in (u, v), with adjacency: `nbr[t][k]` is the triangle across the edge
/// opposite vertex k (from `tri[t][(k+1)%3]` to `tri[t][(k+2)%3]`), `fixed[t]` bit k marks that
/// edge as a constraint.
#[derive(Debug, Clone, Default)]
pub struct TriMesh {
    /// Nodes in (u, v).
    pub uv: Vec<DVec2>,
    /// Triangles, counter-clockwise in (u, v).
    pub tri: Vec<[u32; 3]>,
    /// Per triangle and edge k (opposite corner k), the neighbour across it, or NONE.
    pub nbr: Vec<[u32; 3]>,
    /// Per triangle, bit k set when edge k is a constraint.
    pub fixed: Vec<u8>,
}

/// (u, v) into the plane spade triangulates: `to_plane * (uv - origin)`.
#[derive(Debug, Clone, Copy)]
pub struct PlaneMap {
    /// The (u, v) point mapped to the origin.
    pub origin: DVec2,
    /// The linear map after the shift.
    pub to_plane: DMat2,
}

impl PlaneMap {
    /// `uv` in the plane.
    pub fn apply(&self, uv: DVec2) -> DVec2 {
        self.to_plane * (uv - self.origin)
    }
    /// The bits of `uv`'s point in the plane: two nodes with the same key are one node to the
    /// triangulation, which refuses them.
    pub fn key(&self, uv: DVec2) -> (u64, u64) {
        let p = self.point(uv);
        (p.x.to_bits(), p.y.to_bits())
    }

    fn point(&self, uv: DVec2) -> Point2<f64> {
        // spade refuses subnormal coordinates; such values are zero for any purpose here.
        let q = self.apply(uv);
        let clean = |x: f64| if x.abs() < 1e-30 { 0.0 } else { x };
        Point2::new(clean(q.x), clean(q.y))
    }
}

/// Upper-triangular L with L^T L = M, so |L x| is the metric length of x (Cholesky).
pub fn metric_root(m: DMat2) -> DMat2 {
    let a = m.x_axis.x.max(1e-300);
    let b = m.y_axis.x;
    let c = (m.y_axis.y - b * b / a).max(1e-300 * m.y_axis.y.abs().max(1e-300));
    let ra = a.sqrt();
    DMat2::from_cols(DVec2::new(ra, 0.0), DVec2::new(b / ra, c.sqrt()))
}

pub(crate) fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

/// Counter-clockwise by more than rounding: twice the area over 1e-12 of the longer side
/// from `a`, squared.
pub(crate) fn proper(a: DVec2, b: DVec2, c: DVec2) -> bool {
    let scale = (b - a).length_squared().max((c - a).length_squared());
    orient(a, b, c) > 1e-12 * scale
}

/// An edge's key whatever its direction: (lower node, higher node).
pub(crate) fn undirected(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

/// A constrained Delaunay triangulation with every triangle classified inside or outside the
/// trimmed region; answers point-in-region queries for packing.
pub struct Cdt {
    cdt: ConstrainedDelaunayTriangulation<Point2<f64>>,
    map: PlaneMap,
    /// Per spade face index, its triangle in `mesh`, or NONE outside the region (the outer
    /// face, index 0, is outside).
    inside_face: Vec<u32>,
    /// The inside triangles, with adjacency and constraint bits.
    pub mesh: TriMesh,
}

impl Cdt {
    /// Whether `uv` lies strictly inside a triangle of the region (a point on an edge or node
    /// counts as outside: bubbles stay off the boundary).
    pub fn contains(&self, uv: DVec2) -> bool {
        self.inside_triangle(uv).is_some()
    }

    /// The `mesh` triangle strictly holding `uv` by spade's exact location, if it is inside
    /// the region.
    fn inside_triangle(&self, uv: DVec2) -> Option<u32> {
        if !uv.is_finite() {
            return None;
        }
        match self.cdt.locate(self.map.point(uv)) {
            spade::PositionInTriangulation::OnFace(f) => self
                .inside_face
                .get(f.index())
                .copied()
                .filter(|&t| t != NONE),
            _ => None,
        }
    }

    /// [`Cdt::contains`] for a point near the one asked before: walks `mesh` from the
    /// triangle `hint` (updated to the triangle found), which for a bubble that moved a little
    /// is a step or two instead of spade's walk from its last vertex. Where the walk meets the
    /// region's border, takes too long, or the point is within rounding of an edge, the answer
    /// is spade's (exact predicates), so both always agree.
    pub fn contains_near(&self, uv: DVec2, hint: &mut u32) -> bool {
        let m = &self.mesh;
        if !uv.is_finite() || m.tri.is_empty() {
            return false;
        }
        let mut t = if (*hint as usize) < m.tri.len() {
            *hint as usize
        } else {
            0
        };
        for _ in 0..32 {
            let q = m.tri[t].map(|i| m.uv[i as usize]);
            let mut exit = None;
            let mut ambiguous = false;
            for k in 0..3 {
                let (a, b) = (q[(k + 1) % 3], q[(k + 2) % 3]);
                let side = orient(a, b, uv);
                let e = b - a;
                let slack = 1e-9 * e.length() * (e.length() + (uv - a).length());
                if side.abs() <= slack {
                    ambiguous = true;
                } else if side < 0.0 && exit.is_none() {
                    exit = Some(k);
                }
            }
            match exit {
                Some(k) if m.nbr[t][k] != NONE => t = m.nbr[t][k] as usize,
                None if !ambiguous => {
                    *hint = t as u32;
                    return true;
                }
                _ => break,
            }
        }
        match self.inside_triangle(uv) {
            Some(i) => {
                *hint = i;
                true
            }
            None => false,
        }
    }

    /// The node indices of the inside triangle holding `uv`, if any.
    pub fn triangle_at(&self, uv: DVec2) -> Option<[u32; 3]> {
        if !uv.is_finite() {
            return None;
        }
        match self.cdt.locate(self.map.point(uv)) {
            spade::PositionInTriangulation::OnFace(f) if self.inside_face[f.index()] != NONE => {
                Some(self.cdt.face(f).vertices().map(|v| v.fix().index() as u32))
            }
            _ => None,
        }
    }
}

/// The constrained Delaunay triangulation of a face (module contract). `loop_segments` bound
/// the region (even-odd; none: the convex hull); `inner_segments` (inside curves) are kept as
/// edges but do not bound.
pub fn triangulate(
    uv: &[DVec2],
    loop_segments: &[[u32; 2]],
    inner_segments: &[[u32; 2]],
    map: &PlaneMap,
) -> Result<TriMesh, String> {
    Ok(Cdt::new(uv, loop_segments, inner_segments, map)?.mesh)
}

impl Cdt {
    /// The constrained Delaunay triangulation of `uv` with the loop and inner segments as constraints, the triangles outside the loops removed; an error names what makes the boundary unusable.
    pub fn new(
        uv: &[DVec2],
        loop_segments: &[[u32; 2]],
        inner_segments: &[[u32; 2]],
        map: &PlaneMap,
    ) -> Result<Cdt, String> {
        if uv.len() < 3 {
            return Err(format!("{} nodes cannot make a triangle", uv.len()));
        }
        if let Some(i) = uv.iter().position(|q| !q.is_finite()) {
            return Err(format!("node {i} has a non-finite (u, v)"));
        }
        let points: Vec<Point2<f64>> = uv.iter().map(|q| map.point(*q)).collect();
        let mut seen =
            rustc_hash::FxHashMap::with_capacity_and_hasher(points.len(), Default::default());
        for (i, p) in points.iter().enumerate() {
            if let Some(j) = seen.insert((p.x.to_bits(), p.y.to_bits()), i) {
                return Err(format!(
                    "nodes {j} and {i} coincide at (u, v) = ({:.9}, {:.9})",
                    uv[i].x, uv[i].y
                ));
            }
        }
        let mut edges: Vec<[usize; 2]> = loop_segments
            .iter()
            .chain(inner_segments)
            .filter(|s| s[0] != s[1])
            .map(|s| [s[0] as usize, s[1] as usize])
            .collect();
        edges.sort_unstable_by_key(|e| (e[0].min(e[1]), e[0].max(e[1])));
        edges.dedup_by_key(|e| (e[0].min(e[1]), e[0].max(e[1])));
        if let Some(bad) = edges.iter().find(|e| e[0] >= uv.len() || e[1] >= uv.len()) {
            return Err(format!("constraint {bad:?} names a missing node"));
        }
        let mut conflicts = Vec::new();
        let cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(
            points,
            edges.clone(),
            |e| conflicts.push(e),
        )
        .map_err(|e| format!("triangulation refused the nodes: {e:?}"))?;
        if let Some(e) = conflicts.first() {
            return Err(format!(
                "boundary segments cross: segment ({:.6}, {:.6})-({:.6}, {:.6}) meets another ({} crossing)",
                uv[e[0]].x,
                uv[e[0]].y,
                uv[e[1]].x,
                uv[e[1]].y,
                conflicts.len()
            ));
        }
        if cdt.num_vertices() != uv.len() {
            return Err("nodes were merged by the triangulation".into());
        }
        // A node lying on a constraint splits it; then the constraint is not an edge.
        let mut face_index = Vec::new();
        let mut tri: Vec<[u32; 3]> = Vec::new();
        for f in cdt.inner_faces() {
            face_index.push(f.fix().index());
            tri.push(f.vertices().map(|v| v.fix().index() as u32));
        }
        for t in &mut tri {
            if orient(uv[t[0] as usize], uv[t[1] as usize], uv[t[2] as usize]) < 0.0 {
                t.swap(1, 2);
            }
        }
        let loop_set: rustc_hash::FxHashSet<(u32, u32)> = loop_segments
            .iter()
            .map(|s| undirected(s[0], s[1]))
            .collect();
        let all_set: rustc_hash::FxHashSet<(u32, u32)> = loop_segments
            .iter()
            .chain(inner_segments)
            .map(|s| undirected(s[0], s[1]))
            .collect();
        let mut mesh = TriMesh {
            uv: uv.to_vec(),
            nbr: vec![[NONE; 3]; tri.len()],
            fixed: vec![0; tri.len()],
            tri,
        };
        mesh.link();
        let mut present = rustc_hash::FxHashSet::default();
        for t in 0..mesh.tri.len() {
            for k in 0..3 {
                let (a, b) = mesh.edge(t, k);
                present.insert(undirected(a, b));
            }
        }
        if let Some(s) = all_set.iter().find(|s| !present.contains(s)) {
            return Err(format!(
                "a node lies on the boundary segment between nodes {} and {}",
                s.0, s.1
            ));
        }
        // Even-odd flood fill from the convex hull: crossing a loop segment toggles inside.
        let n = mesh.tri.len();
        let mut state = vec![u8::MAX; n];
        let mut stack = Vec::new();
        for t in 0..n {
            for k in 0..3 {
                if mesh.nbr[t][k] == NONE && state[t] == u8::MAX {
                    let (a, b) = mesh.edge(t, k);
                    // Without loops the region is the convex hull.
                    state[t] = (loop_set.is_empty() || loop_set.contains(&undirected(a, b))) as u8;
                    stack.push(t);
                }
            }
        }
        while let Some(t) = stack.pop() {
            for k in 0..3 {
                let o = mesh.nbr[t][k];
                if o == NONE || state[o as usize] != u8::MAX {
                    continue;
                }
                let (a, b) = mesh.edge(t, k);
                state[o as usize] = state[t] ^ loop_set.contains(&undirected(a, b)) as u8;
                stack.push(o as usize);
            }
        }
        let keep: Vec<usize> = (0..n).filter(|&t| state[t] == 1).collect();
        let mut inside_face = vec![NONE; cdt.num_all_faces()];
        for (i, &t) in keep.iter().enumerate() {
            inside_face[face_index[t]] = i as u32;
        }
        let out = TriMesh::linked(
            mesh.uv,
            keep.iter().map(|&t| mesh.tri[t]).collect(),
            &all_set,
        );
        Ok(Cdt {
            cdt,
            map: *map,
            inside_face,
            mesh: out,
        })
    }
}

/// A triangulation for nodes whose segments cannot all be constraints (an invalid B-rep:
/// loops that cross, nodes that coincide, a node on another's segment): coincident nodes share
/// the first one's vertex, a segment crossing one already inserted is left out, and each
/// triangle is kept by the even-odd rule of its centroid against the loop segments (all of
/// the convex hull without loops). None when fewer than three distinct nodes remain or no
/// triangle is inside. Segments that are edges of the result are marked fixed.
pub fn lenient_triangulation(
    uv: &[DVec2],
    loop_segments: &[[u32; 2]],
    inner_segments: &[[u32; 2]],
    map: &PlaneMap,
) -> Option<TriMesh> {
    if uv.iter().any(|q| !q.is_finite()) {
        return None;
    }
    // One spade vertex per distinct position: `first[v]` is its node, `vertex[i]` node i's.
    let mut first: Vec<usize> = Vec::new();
    let mut vertex: Vec<usize> = Vec::with_capacity(uv.len());
    let mut seen = rustc_hash::FxHashMap::default();
    let mut points = Vec::new();
    for (i, q) in uv.iter().enumerate() {
        let p = map.point(*q);
        let v = *seen
            .entry((p.x.to_bits(), p.y.to_bits()))
            .or_insert_with(|| {
                first.push(i);
                points.push(p);
                first.len() - 1
            });
        vertex.push(v);
    }
    if first.len() < 3 {
        return None;
    }
    let valid = |s: &&[u32; 2]| (s[0] as usize) < uv.len() && (s[1] as usize) < uv.len();
    let mut edges: Vec<[usize; 2]> = loop_segments
        .iter()
        .chain(inner_segments)
        .filter(valid)
        .map(|s| [vertex[s[0] as usize], vertex[s[1] as usize]])
        .filter(|e| e[0] != e[1])
        .collect();
    edges.sort_unstable_by_key(|e| (e[0].min(e[1]), e[0].max(e[1])));
    edges.dedup_by_key(|e| (e[0].min(e[1]), e[0].max(e[1])));
    let cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(
        points,
        edges.clone(),
        |_| {},
    )
    .ok()?;
    if cdt.num_vertices() != first.len() {
        return None;
    }
    let node = |v: usize| first[v] as u32;
    let loops: Vec<[DVec2; 2]> = loop_segments
        .iter()
        .filter(valid)
        .map(|s| [uv[s[0] as usize], uv[s[1] as usize]])
        .collect();
    let inside = |c: DVec2| {
        loops.is_empty()
            || loops
                .iter()
                .filter(|[a, b]| {
                    (a.y > c.y) != (b.y > c.y)
                        && c.x < a.x + (c.y - a.y) / (b.y - a.y) * (b.x - a.x)
                })
                .count()
                % 2
                == 1
    };
    let mut tri: Vec<[u32; 3]> = Vec::new();
    for f in cdt.inner_faces() {
        let mut t = f.vertices().map(|v| node(v.fix().index()));
        let [a, b, c] = t.map(|i| uv[i as usize]);
        if orient(a, b, c) < 0.0 {
            t.swap(1, 2);
        }
        if inside((a + b + c) / 3.0) {
            tri.push(t);
        }
    }
    if tri.is_empty() {
        return None;
    }
    let constrained: rustc_hash::FxHashSet<(u32, u32)> = edges
        .iter()
        .map(|e| undirected(node(e[0]), node(e[1])))
        .collect();
    Some(TriMesh::linked(uv.to_vec(), tri, &constrained))
}

/// The segments (indices into `segments`) that spade could not insert because they cross
/// another; empty when the segments are compatible (or the nodes are unusable).
pub fn crossing_segments(uv: &[DVec2], segments: &[[u32; 2]], map: &PlaneMap) -> Vec<usize> {
    let points: Vec<Point2<f64>> = uv.iter().map(|q| map.point(*q)).collect();
    if uv.iter().any(|q| !q.is_finite()) {
        return vec![];
    }
    let index: rustc_hash::FxHashMap<(u32, u32), usize> = segments
        .iter()
        .enumerate()
        .map(|(i, s)| (undirected(s[0], s[1]), i))
        .collect();
    let edges: Vec<[usize; 2]> = segments
        .iter()
        .filter(|s| s[0] != s[1] && (s[0] as usize) < uv.len() && (s[1] as usize) < uv.len())
        .map(|s| [s[0] as usize, s[1] as usize])
        .collect();
    let mut conflicts = Vec::new();
    let built =
        ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(points, edges, |e| {
            conflicts.push(e)
        });
    match built {
        Ok(cdt) if cdt.num_vertices() == uv.len() => conflicts
            .iter()
            .filter_map(|e| index.get(&undirected(e[0] as u32, e[1] as u32)).copied())
            .collect(),
        _ => vec![],
    }
}

impl TriMesh {
    /// The mesh of `tri` over `uv`, linked, with the edges in `constrained` (undirected)
    /// marked fixed.
    fn linked(
        uv: Vec<DVec2>,
        tri: Vec<[u32; 3]>,
        constrained: &rustc_hash::FxHashSet<(u32, u32)>,
    ) -> TriMesh {
        let mut mesh = TriMesh {
            uv,
            nbr: vec![],
            fixed: vec![0; tri.len()],
            tri,
        };
        mesh.link();
        for t in 0..mesh.tri.len() {
            for k in 0..3 {
                let (a, b) = mesh.edge(t, k);
                if constrained.contains(&undirected(a, b)) {
                    mesh.fixed[t] |= 1 << k;
                }
            }
        }
        mesh
    }

    /// Whether triangle t was removed (`mesh::removal`) and waits to be compacted away.
    pub fn is_dead(&self, t: usize) -> bool {
        self.tri[t][0] == NONE
    }

    /// The edge of triangle t opposite its vertex k.
    pub fn edge(&self, t: usize, k: usize) -> (u32, u32) {
        (self.tri[t][(k + 1) % 3], self.tri[t][(k + 2) % 3])
    }

    /// The triangle across edge k of t and its corner opposite that edge; None on the
    /// region's boundary.
    pub(crate) fn across(&self, t: usize, k: usize) -> Option<(usize, usize)> {
        let o = self.nbr[t][k];
        if o == NONE {
            return None;
        }
        let o = o as usize;
        (0..3)
            .find(|&j| self.nbr[o][j] == t as u32)
            .map(|ko| (o, ko))
    }

    /// Points neighbour `n` (NONE: nothing) at `to` where it pointed at `from`, after a flip
    /// or a split gave their shared edge to `to` (two triangles share one edge).
    pub(crate) fn relink(&mut self, n: u32, from: usize, to: usize) {
        if n != NONE {
            for j in 0..3 {
                if self.nbr[n as usize][j] == from as u32 {
                    self.nbr[n as usize][j] = to as u32;
                }
            }
        }
    }

    /// Fills `nbr` from `tri` (shared edges, by sorting).
    pub fn link(&mut self) {
        // Half-edges bucketed by their lower node (a counting sort), then each small bucket
        // sorted: the order of one global sort of (low, high, t, k), in linear time.
        let nv = self.uv.len().max(
            self.tri
                .iter()
                .flatten()
                .map(|&i| i as usize + 1)
                .max()
                .unwrap_or(0),
        );
        let mut start = vec![0u32; nv + 1];
        for t in 0..self.tri.len() {
            for k in 0..3 {
                let (a, b) = self.edge(t, k);
                start[a.min(b) as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut half: Vec<(u32, u32, u8)> = vec![(0, 0, 0); self.tri.len() * 3];
        for t in 0..self.tri.len() {
            for k in 0..3 {
                let (a, b) = self.edge(t, k);
                let slot = &mut fill[a.min(b) as usize];
                half[*slot as usize] = (a.max(b), t as u32, k as u8);
                *slot += 1;
            }
        }
        self.nbr = vec![[NONE; 3]; self.tri.len()];
        for v in 0..nv {
            let bucket = &mut half[start[v] as usize..start[v + 1] as usize];
            bucket.sort_unstable();
            let mut i = 0;
            while i < bucket.len() {
                let mut j = i + 1;
                while j < bucket.len() && bucket[j].0 == bucket[i].0 {
                    j += 1;
                }
                if j - i == 2 {
                    let (p, q) = (bucket[i], bucket[i + 1]);
                    self.nbr[p.1 as usize][p.2 as usize] = q.1;
                    self.nbr[q.1 as usize][q.2 as usize] = p.1;
                }
                i = j;
            }
        }
    }

    /// Its triangles turned to a face's sense, without those collapsed at a pole (two
    /// corners of one global node, `global` giving the fixed nodes' ids); and how many were
    /// collapsed.
    pub fn oriented_triangles(&self, global: &[u32], same_sense: bool) -> (Vec<[u32; 3]>, usize) {
        let gid = |i: u32| -> Option<u32> { global.get(i as usize).copied() };
        let same =
            |x: u32, y: u32| x == y || matches!((gid(x), gid(y)), (Some(a), Some(b)) if a == b);
        let mut out = Vec::with_capacity(self.tri.len());
        let mut collapsed = 0;
        for &[p, q, r] in &self.tri {
            if same(p, q) || same(q, r) || same(r, p) {
                collapsed += 1;
                continue;
            }
            out.push(if same_sense { [p, q, r] } else { [p, r, q] });
        }
        // Two triangles on the same three nodes, facing opposite ways: a fin of no thickness
        // (stress 4:218: beside a pole, the seam's last two nodes and the pole made one
        // triangle on each side of the seam; their edges were used four times). Both go;
        // the surface around them stays closed.
        // Each corner as one node: its global id, or (interior nodes) a number no global takes.
        let nodes = |t: &[u32; 3]| t.map(|i| gid(i).unwrap_or(u32::MAX - i));
        let mut seen: rustc_hash::FxHashMap<[u32; 3], usize> = Default::default();
        let mut fins = Vec::new();
        for (k, t) in out.iter().enumerate() {
            let mut key = nodes(t);
            key.sort_unstable();
            match seen.entry(key) {
                std::collections::hash_map::Entry::Occupied(o) => fins.push((*o.get(), k)),
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert(k);
                }
            }
        }
        if !fins.is_empty() {
            let mut drop = vec![false; out.len()];
            for (a, b) in fins {
                let (x, y) = (nodes(&out[a]), nodes(&out[b]));
                // Opposite orientation: y is a rotation of x reversed.
                let reversed = [x[0], x[2], x[1]];
                let opposite = (0..3).any(|r| [y[r], y[(r + 1) % 3], y[(r + 2) % 3]] == reversed);
                if opposite && !drop[a] && !drop[b] {
                    drop[a] = true;
                    drop[b] = true;
                    collapsed += 2;
                }
            }
            let mut k = 0;
            out.retain(|_| {
                k += 1;
                !drop[k - 1]
            });
        }
        (out, collapsed)
    }

    /// Undirected edges, each once, as (a, b, constrained).
    pub fn edges(&self) -> Vec<(u32, u32, bool)> {
        let mut out = Vec::new();
        for t in 0..self.tri.len() {
            for k in 0..3 {
                let o = self.nbr[t][k];
                if o == NONE || (o as usize) > t {
                    let (a, b) = self.edge(t, k);
                    out.push((a, b, self.fixed[t] & (1 << k) != 0));
                }
            }
        }
        out
    }

    /// Number of edges at each node.
    pub fn degrees(&self) -> Vec<u32> {
        let mut d = vec![0u32; self.uv.len()];
        for (a, b, _) in self.edges() {
            d[a as usize] += 1;
            d[b as usize] += 1;
        }
        d
    }
}

/// In-circle predicate after mapping by L: > 0 when d lies inside the circle through a, b, c
/// (counter-clockwise). Scaled by the squared size so the tie threshold is relative.
fn incircle(l: DMat2, a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> f64 {
    let (a, b, c) = (l * (a - d), l * (b - d), l * (c - d));
    let det = (a.length_squared()) * b.perp_dot(c) - (b.length_squared()) * a.perp_dot(c)
        + (c.length_squared()) * a.perp_dot(b);
    let s = a
        .length_squared()
        .max(b.length_squared())
        .max(c.length_squared());
    det / (s * s).max(1e-300)
}

/// Which tensor maps a quadrilateral's four nodes for the circumcircle test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FlipTensor {
    /// M_uv at the barycentre of the four nodes (the paper's Section 6). The default.
    #[default]
    Barycentre,
    /// The mean of M_uv at the four nodes (the paper's footnote c): four metric evaluations
    /// instead of one, and a quadrilateral straddling a sharp change of the field sees both
    /// sides of it instead of the value at one point.
    Average,
}

impl FlipTensor {
    /// The tensor of the quadrilateral a, b, c, d.
    fn of(self, metric: &impl Fn(DVec2) -> DMat2, quad: [DVec2; 4]) -> DMat2 {
        match self {
            FlipTensor::Barycentre => metric((quad[0] + quad[1] + quad[2] + quad[3]) * 0.25),
            FlipTensor::Average => {
                (metric(quad[0]) + metric(quad[1]) + metric(quad[2]) + metric(quad[3])) * 0.25
            }
        }
    }
}

/// Eq. 19 edge flipping (module contract); `metric(uv)` is M_uv, `tensor` says where it is
/// taken for each quadrilateral. Returns the flips made.
pub fn anisotropic_flips(
    mesh: &mut TriMesh,
    metric: impl Fn(DVec2) -> DMat2 + Sync,
    tensor: FlipTensor,
) -> usize {
    anisotropic_flips_after(mesh, metric, tensor, None)
}

/// Edges a mesh must have for their first tests to run on all cores.
const PARALLEL_FLIP_EDGES: usize = 8192;

/// [`anisotropic_flips`] of a mesh whose every edge passed eq. 19's test before the nodes
/// flagged in `moved` moved (its last flips ran to their end; a packing between two of its
/// steps): an edge whose quadrilateral has none of them passes again and is not tested.
/// Every edge is first tested against the mesh as it is (on all cores for a large mesh, the
/// metric lookups being most of the work), and Lawson's flips start from those that fail,
/// in their order; each flip queues the four edges it changes, so when the queue is empty
/// every edge passes (unless the flip budget ran out).
pub fn anisotropic_flips_after(
    mesh: &mut TriMesh,
    metric: impl Fn(DVec2) -> DMat2 + Sync,
    tensor: FlipTensor,
    moved: Option<&[bool]>,
) -> usize {
    // Each flippable edge once, from its lower-numbered triangle: checked from the other
    // side too, it gave the same answer unless a flip nearby changed it, and a flip queues
    // the edges it changes (the metric lookups were a third of a packing's flip time).
    let (metric_ref, mesh_ref) = (&metric, &*mesh);
    let failing = |t: usize| {
        let (mesh, metric) = (mesh_ref, metric_ref);
        (0..3).filter_map(move |k| {
            let o = mesh.nbr[t][k];
            if o == NONE || (o as usize) <= t || mesh.fixed[t] & (1 << k) != 0 {
                return None;
            }
            let quad_moved = moved.is_none_or(|moved| {
                let far = mesh.across(t, k).map(|(o, ko)| mesh.tri[o][ko]);
                mesh.tri[t]
                    .iter()
                    .copied()
                    .chain(far)
                    .any(|i| moved[i as usize])
            });
            (quad_moved && flip_test(mesh, t, k, metric, tensor).is_some())
                .then_some((t as u32, k as u8))
        })
    };
    let queue: Vec<(u32, u8)> = if 3 * mesh.tri.len() >= PARALLEL_FLIP_EDGES {
        use rayon::prelude::*;
        (0..mesh.tri.len())
            .into_par_iter()
            .flat_map_iter(failing)
            .collect()
    } else {
        (0..mesh.tri.len()).flat_map(failing).collect()
    };
    flip_from(mesh, &metric, tensor, queue)
}

/// Flips of a varying metric need not reach a fixed point in theory: the work is bounded.
fn flip_budget(mesh: &TriMesh) -> usize {
    20 * mesh.tri.len() + 100
}

/// [`anisotropic_flips`] from the edges in `queue` (triangle, corner opposite) alone: where
/// only they can break eq. 19 (the edges facing a node just inserted, `mesh::insertion`).
pub fn flip_from(
    mesh: &mut TriMesh,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
    mut queue: Vec<(u32, u8)>,
) -> usize {
    let mut flips = 0;
    let budget = flip_budget(mesh);
    while let Some((t, k)) = queue.pop() {
        if flips >= budget {
            break;
        }
        if let Some(new) = try_flip(mesh, t as usize, k as usize, metric, tensor) {
            flips += 1;
            for (tt, kk) in new {
                queue.push((tt, kk));
            }
        }
    }
    flips
}

/// The quadrilateral of edge k of t when eq. 19 asks for its flip: (o, ko) across it and its
/// nodes [c, a, b, d] with t = (c, a, b), o = (d, b, a).
fn flip_test(
    mesh: &TriMesh,
    t: usize,
    k: usize,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> Option<(usize, usize, [u32; 4])> {
    if mesh.fixed[t] & (1 << k) != 0 {
        return None;
    }
    let (o, ko) = mesh.across(t, k)?;
    let c = mesh.tri[t][k];
    let a = mesh.tri[t][(k + 1) % 3];
    let b = mesh.tri[t][(k + 2) % 3];
    let d = mesh.tri[o][ko];
    if mesh.tri[o][(ko + 1) % 3] != b || mesh.tri[o][(ko + 2) % 3] != a {
        return None;
    }
    let p = |i: u32| mesh.uv[i as usize];
    let (pa, pb, pc, pd) = (p(a), p(b), p(c), p(d));
    // Convex quadrilateral: the new triangles (c, a, d) and (c, d, b) both counter-clockwise.
    let scale = (pa - pb).length_squared().max((pc - pd).length_squared());
    if !(orient(pc, pa, pd) > 1e-12 * scale && orient(pc, pd, pb) > 1e-12 * scale) {
        return None;
    }
    let l = metric_root(tensor.of(metric, [pa, pb, pc, pd]));
    (incircle(l, pc, pa, pb, pd) > 1e-10).then_some((o, ko, [c, a, b, d]))
}

/// Flips the edge of t opposite k when eq. 19 asks; returns the four outer edges to recheck
/// (the first two of the new t, the last two of the new o).
fn try_flip(
    mesh: &mut TriMesh,
    t: usize,
    k: usize,
    metric: &impl Fn(DVec2) -> DMat2,
    tensor: FlipTensor,
) -> Option<[(u32, u8); 4]> {
    let (o, ko, [c, a, b, d]) = flip_test(mesh, t, k, metric, tensor)?;
    // Outer neighbours and constraint bits before the flip.
    let t_ca = (mesh.nbr[t][(k + 2) % 3], mesh.fixed[t] >> ((k + 2) % 3) & 1); // edge c-a
    let t_bc = (mesh.nbr[t][(k + 1) % 3], mesh.fixed[t] >> ((k + 1) % 3) & 1); // edge b-c
    let o_ad = (
        mesh.nbr[o][(ko + 1) % 3],
        mesh.fixed[o] >> ((ko + 1) % 3) & 1,
    ); // edge a-d
    let o_db = (
        mesh.nbr[o][(ko + 2) % 3],
        mesh.fixed[o] >> ((ko + 2) % 3) & 1,
    ); // edge d-b
    // New t = (c, a, d): opposite c is a-d, opposite a is d-c (shared), opposite d is c-a.
    mesh.tri[t] = [c, a, d];
    mesh.nbr[t] = [o_ad.0, o as u32, t_ca.0];
    mesh.fixed[t] = o_ad.1 | t_ca.1 << 2;
    // New o = (c, d, b): opposite c is d-b, opposite d is b-c, opposite b is c-d (shared).
    mesh.tri[o] = [c, d, b];
    mesh.nbr[o] = [o_db.0, t_bc.0, t as u32];
    mesh.fixed[o] = o_db.1 | t_bc.1 << 1;
    // The outer triangles that changed sides now point at their new neighbour.
    mesh.relink(o_ad.0, o, t);
    mesh.relink(t_bc.0, t, o);
    Some([(t as u32, 0), (t as u32, 2), (o as u32, 0), (o as u32, 1)])
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A square whose loop crosses itself (a bow-tie: segments 1-2 and 3-0 cross) with a
    /// doubled corner node: Cdt::new refuses it, the lenient triangulation covers the part
    /// the even-odd rule calls inside, using the first of the coincident nodes.
    #[test]
    fn lenient_triangulation_covers_a_crossed_loop() {
        let uv = [
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(0.0, 2.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(0.0, 0.0),
        ];
        let segs = [[0, 1], [1, 2], [2, 3], [3, 4]];
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        };
        assert!(Cdt::new(&uv, &segs, &[], &map).is_err());
        let m = lenient_triangulation(&uv, &segs, &[], &map).unwrap();
        assert!(!m.tri.is_empty());
        assert!(
            m.tri.iter().all(|t| !t.contains(&4)),
            "node 4 is node 0's duplicate"
        );
        let area: f64 = m
            .tri
            .iter()
            .map(|t| orient(uv[t[0] as usize], uv[t[1] as usize], uv[t[2] as usize]) / 2.0)
            .sum();
        // The bow-tie's two triangles, of area 1 each.
        assert!((area - 2.0).abs() < 1e-12, "area {area}");
    }

    fn identity() -> PlaneMap {
        PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        }
    }

    /// The one invariant checker of a triangulation: counter-clockwise non-degenerate
    /// triangles, symmetric adjacency over shared edges, constraint bits equal on both sides.
    pub fn check(mesh: &TriMesh) {
        for t in 0..mesh.tri.len() {
            let [a, b, c] = mesh.tri[t].map(|i| mesh.uv[i as usize]);
            assert!(orient(a, b, c) > 0.0, "triangle {t} not counter-clockwise");
            for k in 0..3 {
                let o = mesh.nbr[t][k];
                if o == NONE {
                    continue;
                }
                let (p, q) = mesh.edge(t, k);
                let ko = (0..3)
                    .find(|&j| mesh.nbr[o as usize][j] == t as u32)
                    .expect("adjacency is symmetric");
                assert_eq!(mesh.edge(o as usize, ko), (q, p), "shared edge reversed");
                assert_eq!(
                    mesh.fixed[t] >> k & 1,
                    mesh.fixed[o as usize] >> ko & 1,
                    "constraint bit on both sides"
                );
            }
        }
    }

    /// The two triangles of Fig. 6's rhombus, long in u, split along its short (v) diagonal.
    fn fig6_rhombus() -> TriMesh {
        let uv = [(-1.5, 0.0), (0.0, -1.0), (1.5, 0.0), (0.0, 1.0)].map(|(u, v)| DVec2::new(u, v));
        triangulate(&uv, &[], &[], &identity()).unwrap()
    }

    /// Paper Fig. 6: four nodes where the isotropic test picks one diagonal and the
    /// anisotropic test with M_uv = diag(1, 4) picks the other.
    #[test]
    fn fig6_metric_changes_the_diagonal() {
        // A rhombus long in u: isotropic Delaunay joins the short (v) diagonal x2-x4; with
        // M = diag(1, 4) v-lengths double, so the u diagonal x1-x3 becomes the shorter one.
        let mut mesh = fig6_rhombus();
        assert_eq!(mesh.tri.len(), 2);
        let has = |m: &TriMesh, a: u32, b: u32| {
            m.edges()
                .iter()
                .any(|e| undirected(e.0, e.1) == undirected(a, b))
        };
        assert!(has(&mesh, 1, 3), "isotropic Delaunay: the short diagonal");
        let mut iso = mesh.clone();
        assert_eq!(
            anisotropic_flips(&mut iso, |_| DMat2::IDENTITY, FlipTensor::Barycentre),
            0
        );
        let flips = anisotropic_flips(
            &mut mesh,
            |_| DMat2::from_diagonal(DVec2::new(1.0, 4.0)),
            FlipTensor::Barycentre,
        );
        assert_eq!(flips, 1);
        assert!(has(&mesh, 0, 2), "anisotropic: the other diagonal");
        check(&mesh);
    }

    /// Footnote c's tensor, the mean of the four nodes' tensors: on the Fig. 6 rhombus it agrees
    /// with the barycentre's in a constant field, and differs where the field changes between
    /// the nodes and the barycentre (isotropic within 0.5 of the centre, diag(1, 4) beyond,
    /// where the nodes are): the barycentre sees no anisotropy and keeps the short diagonal,
    /// the mean is diag(1, 4) and flips as Fig. 6 does.
    #[test]
    fn footnote_c_averages_the_four_tensors() {
        let mesh = fig6_rhombus();
        let stretched = DMat2::from_diagonal(DVec2::new(1.0, 4.0));
        for tensor in [FlipTensor::Barycentre, FlipTensor::Average] {
            let mut m = mesh.clone();
            assert_eq!(
                anisotropic_flips(&mut m, |_| stretched, tensor),
                1,
                "{tensor:?}"
            );
        }
        let field = |q: DVec2| {
            if q.length() < 0.5 {
                DMat2::IDENTITY
            } else {
                stretched
            }
        };
        let mut at_barycentre = mesh.clone();
        assert_eq!(
            anisotropic_flips(&mut at_barycentre, field, FlipTensor::Barycentre),
            0
        );
        let mut averaged = mesh.clone();
        assert_eq!(
            anisotropic_flips(&mut averaged, field, FlipTensor::Average),
            1
        );
        assert_eq!(at_barycentre.tri.len(), 2);
        check(&at_barycentre);
        check(&averaged);
    }

    /// Paper Fig. 7: a regular triangular grid flipped under a tensor field stretched along
    /// one direction gives triangles whose longest edges follow the major eigenvector.
    #[test]
    fn fig7_regular_grid_stretches_along_major_eigenvector() {
        let n = 12;
        let mut uv = vec![];
        for j in 0..n {
            for i in 0..n {
                let x = i as f64 + if j % 2 == 1 { 0.5 } else { 0.0 };
                uv.push(DVec2::new(x, j as f64 * 0.75f64.sqrt()));
            }
        }
        let mut mesh = triangulate(&uv, &[], &[], &identity()).unwrap();
        // Major axis along (1, 1)/sqrt2 with diameters ratio 3: small eigenvalue along it.
        let e1 = DVec2::new(1.0, 1.0).normalize();
        let m = crate::metric::tensor::from_diameters2(3.0, 1.0, e1);
        let flips = anisotropic_flips(&mut mesh, |_| m, FlipTensor::Barycentre);
        assert!(flips > 0);
        check(&mesh);
        // Count interior edges by direction: those within 25 degrees of e1 must dominate the
        // ones within 25 degrees of the minor direction.
        let (mut along, mut across) = (0, 0);
        for (a, b, _) in mesh.edges() {
            let d = (mesh.uv[b as usize] - mesh.uv[a as usize]).normalize();
            let c = d.dot(e1).abs();
            if c > 25f64.to_radians().cos() {
                along += 1;
            } else if c < 65f64.to_radians().cos() {
                across += 1;
            }
        }
        assert!(along > 2 * across.max(1), "along {along}, across {across}");
        // The flipped triangulation is Delaunay in the metric: no edge wants to flip again.
        assert_eq!(
            anisotropic_flips(&mut mesh, |_| m, FlipTensor::Barycentre),
            0
        );
    }

    /// A square with a square hole: the hole's triangles are removed, constraints kept; a
    /// crossing pair of constraints is an error, not a panic; so are coincident nodes.
    #[test]
    fn holes_are_removed_and_bad_constraints_reported() {
        let outer = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)];
        let hole = [(1.0, 1.0), (1.0, 3.0), (3.0, 3.0), (3.0, 1.0)];
        let uv: Vec<DVec2> = outer
            .iter()
            .chain(&hole)
            .map(|p| DVec2::new(p.0, p.1))
            .collect();
        let seg = |base: u32| (0..4).map(move |i| [base + i, base + (i + 1) % 4]);
        let loops: Vec<[u32; 2]> = seg(0).chain(seg(4)).collect();
        let mesh = triangulate(&uv, &loops, &[], &identity()).unwrap();
        check(&mesh);
        let area: f64 = mesh
            .tri
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.uv[i as usize]);
                0.5 * orient(a, b, c)
            })
            .sum();
        assert!((area - 12.0).abs() < 1e-12, "16 - 4 = {area}");
        let constrained = mesh.edges().iter().filter(|e| e.2).count();
        assert_eq!(constrained, 8);
        let crossing = triangulate(&uv, &[[0, 2], [1, 3]], &[], &identity());
        assert!(crossing.unwrap_err().contains("cross"));
        let mut dup = uv.clone();
        dup.push(dup[0]);
        assert!(
            triangulate(&dup, &loops, &[], &identity())
                .unwrap_err()
                .contains("coincide")
        );
    }

    /// The walk from a hint answers as spade's exact location does, inside the region, in the
    /// hole, outside, and on interior edges and nodes (which count as outside), from hints
    /// near, far and stale.
    #[test]
    fn contains_near_agrees_with_contains() {
        let outer = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)];
        let hole = [(1.0, 1.0), (1.0, 3.0), (3.0, 3.0), (3.0, 1.0)];
        let mut uv: Vec<DVec2> = outer
            .iter()
            .chain(&hole)
            .map(|p| DVec2::new(p.0, p.1))
            .collect();
        uv.extend([
            DVec2::new(0.5, 2.0),
            DVec2::new(3.5, 0.5),
            DVec2::new(2.0, 3.6),
        ]);
        let seg = |base: u32| (0..4).map(move |i| [base + i, base + (i + 1) % 4]);
        let loops: Vec<[u32; 2]> = seg(0).chain(seg(4)).collect();
        let cdt = Cdt::new(&uv, &loops, &[], &identity()).unwrap();
        let mut hint = 0u32;
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut probes: Vec<DVec2> = (0..2000)
            .map(|_| DVec2::new(next() * 5.0 - 0.5, next() * 5.0 - 0.5))
            .collect();
        // On a node, and on an interior edge's midpoint.
        probes.push(uv[8]);
        let t = &cdt.mesh;
        let (a, b) = (0..t.tri.len())
            .flat_map(|i| (0..3).map(move |k| (i, k)))
            .find(|&(i, k)| t.nbr[i][k] != NONE && t.fixed[i] & (1 << k) == 0)
            .map(|(i, k)| t.edge(i, k))
            .unwrap();
        probes.push((uv[a as usize] + uv[b as usize]) * 0.5);
        for (n, q) in probes.iter().enumerate() {
            if n % 7 == 0 {
                hint = 1_000_000; // stale
            }
            assert_eq!(cdt.contains_near(*q, &mut hint), cdt.contains(*q), "{q:?}");
        }
    }
}
