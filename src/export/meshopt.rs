//! `--compress meshopt`: glTF buffer views quantized (KHR_mesh_quantization) and compressed
//! (EXT_meshopt_compression), with the meshoptimizer library (Kapoulkine, meshoptimizer; the
//! bitstreams of the EXT_meshopt_compression specification, Appendix A).
//!
//! Contract:
//! - positions go on a uniform grid per mesh, 16-bit unsigned, origin at the mesh's lowest
//!   corner, with one step for all three axes (so the dequantization is a uniform scale and a
//!   translation, which leaves normals as they are); the grid is used only where its step is at
//!   most a quarter of the tolerance *and* a vertex moved by half a step along each axis stays
//!   within what is left of every face's tolerance (`max_step`): the decoded mesh still meets
//!   the tolerance; and only where no two nodes fall on one grid point and no triangle
//!   flattens or turns over on it ([`Grid::keeps`]). Otherwise positions stay f32 (still
//!   compressed, losslessly);
//! - normals become 8-bit signed normalized (about half a degree), padded to 4 bytes;
//! - each face's triangles are reordered for the vertex cache and its vertices for fetch
//!   order (Forsyth-style cache optimization, then first use), which is what makes the index
//!   codec small; a face keeps its triangles and its place, so triangle ranges stay valid;
//! - views are encoded whole: vertex data in ATTRIBUTES mode with the vertex codec's version 0
//!   (the only one EXT_meshopt_compression reads), triangle lists in TRIANGLES mode, line
//!   pairs in INDICES mode (the triangle codec may rotate a triangle's corners, which a line
//!   pair must not have).

/// A uniform 16-bit grid: a point is `origin + step * q`, in the file's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// The lowest corner of the points (the file's frame and unit).
    pub origin: [f32; 3],
    /// The grid step, the same on all three axes.
    pub step: f32,
}

/// The largest grid coordinate.
const GRID_MAX: f64 = 65535.0;

impl Grid {
    /// The grid over `points` with the finest step 16 bits give, if that step is at most
    /// `max_step`; None when the points need a finer one (or there are none).
    pub fn fit(points: &[[f32; 3]], max_step: f64) -> Option<Grid> {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] as f64);
                hi[k] = hi[k].max(p[k] as f64);
            }
        }
        if points.is_empty() || !(max_step > 0.0) {
            return None;
        }
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        // A step a little above extent / 65535, rounded to f32, so that the highest point
        // still rounds to at most 65535.
        let step = ((extent / GRID_MAX) * (1.0 + 1e-6)).max(f32::MIN_POSITIVE as f64) as f32;
        if step as f64 > max_step || !step.is_finite() {
            return None;
        }
        Some(Grid {
            origin: lo.map(|v| v as f32),
            step,
        })
    }

    /// A point's grid coordinates, padded to 4 components (8 bytes: vertex attributes are
    /// aligned to 4).
    pub fn quantize(&self, p: [f32; 3]) -> [u16; 4] {
        let q = |k: usize| {
            let t = (p[k] as f64 - self.origin[k] as f64) / self.step as f64;
            t.round().clamp(0.0, GRID_MAX) as u16
        };
        [q(0), q(1), q(2), 0]
    }

    /// Whether the mesh of `points` and `triangles` keeps its shape on the grid: distinct
    /// points stay distinct and every triangle keeps a non-zero area turned the same way
    /// (nodes can stand a hundredth of the tolerance apart, closer than a step may be).
    pub fn keeps(&self, points: &[[f32; 3]], triangles: &[[u32; 3]]) -> bool {
        let distinct = |keys: &mut Vec<[u32; 3]>| {
            keys.sort_unstable();
            keys.dedup();
            keys.len()
        };
        let grid: Vec<[u32; 3]> = points
            .iter()
            .map(|&p| {
                let q = self.quantize(p);
                [q[0] as u32, q[1] as u32, q[2] as u32]
            })
            .collect();
        let mut before: Vec<[u32; 3]> = points.iter().map(|p| p.map(f32::to_bits)).collect();
        if distinct(&mut before) != distinct(&mut grid.clone()) {
            return false;
        }
        let normal = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
            let (u, v) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ]
        };
        triangles.iter().all(|t| {
            let [a, b, c] = t.map(|i| points[i as usize].map(|x| x as f64));
            let [qa, qb, qc] = t.map(|i| grid[i as usize].map(|c| c as f64));
            let (n, m) = (normal(a, b, c), normal(qa, qb, qc));
            n[0] * m[0] + n[1] * m[1] + n[2] * m[2] > 0.0
        })
    }

    /// Back to the file's frame, as a viewer computes it (f32, through the node matrix).
    pub fn dequantize(&self, q: [u16; 4]) -> [f32; 3] {
        [0, 1, 2].map(|k| self.origin[k] + self.step * q[k] as f32)
    }

    /// The column-major node matrix that dequantizes.
    pub fn matrix(&self) -> [f32; 16] {
        let (s, o) = (self.step, self.origin);
        [
            s, 0.0, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, 0.0, s, 0.0, o[0], o[1], o[2], 1.0,
        ]
    }
}

/// The largest grid step (mm) that keeps every face of a mesh within its tolerance, from its
/// faces' `(tolerance, max_chord_error)`: at most a quarter of the smallest tolerance, and a
/// vertex moved by half a step on each axis (at most sqrt(3)/2 step) moves every point of its
/// triangles by no more, so that must fit in the smallest slack `tolerance - chord`. Zero (no
/// quantization) when a face has no slack or its figures are not finite.
pub fn max_step(faces: impl IntoIterator<Item = (f64, f64)>) -> f64 {
    let mut step = f64::INFINITY;
    for (tolerance, chord) in faces {
        let slack = tolerance - chord;
        if !(tolerance > 0.0 && slack > 0.0 && slack.is_finite()) {
            return 0.0;
        }
        step = step.min(tolerance / 4.0).min(slack * 2.0 / 3f64.sqrt());
    }
    if step.is_finite() { step } else { 0.0 }
}

/// A unit normal as 8-bit signed normalized components, padded to 4 bytes.
pub fn quantize_normal(n: [f32; 3]) -> [i8; 4] {
    let q = |v: f32| (v.clamp(-1.0, 1.0) * 127.0).round() as i8;
    [q(n[0]), q(n[1]), q(n[2]), 0]
}

/// One face's triangles (over its `vertex_count` own vertices) reordered for the vertex
/// cache, and the order of its vertices by first use in that order: `order[new] = old`.
/// Returns the triangles over the new numbering.
pub fn optimize_face(triangles: &[[u32; 3]], vertex_count: usize) -> (Vec<[u32; 3]>, Vec<u32>) {
    let cached = meshopt::optimize_vertex_cache(triangles.as_flattened(), vertex_count);
    let remap = meshopt::optimize_vertex_fetch_remap(&cached, vertex_count);
    let mut order = vec![u32::MAX; remap.len()];
    for (old, &new) in remap.iter().enumerate() {
        if (new as usize) < order.len() {
            order[new as usize] = old as u32;
        }
    }
    let tris = cached
        .chunks_exact(3)
        .map(|t| {
            [
                remap[t[0] as usize],
                remap[t[1] as usize],
                remap[t[2] as usize],
            ]
        })
        .collect();
    (tris, order)
}

/// Triangles over a shared vertex set reordered for the vertex cache (vertices stay).
pub fn optimize_triangles(triangles: &[[u32; 3]], vertex_count: usize) -> Vec<[u32; 3]> {
    meshopt::optimize_vertex_cache(triangles.as_flattened(), vertex_count)
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect()
}

/// How a buffer view is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Vertex data of a fixed stride (ATTRIBUTES).
    Attributes {
        /// The element size, bytes.
        stride: usize,
    },
    /// A u32 triangle list (TRIANGLES).
    Triangles,
    /// Any other u32 index list, here line pairs (INDICES).
    Indices,
}

impl Mode {
    /// The extension's name of the mode.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Attributes { .. } => "ATTRIBUTES",
            Mode::Triangles => "TRIANGLES",
            Mode::Indices => "INDICES",
        }
    }

    /// The element size the extension's `byteStride` names.
    pub fn stride(self) -> usize {
        match self {
            Mode::Attributes { stride } => stride,
            Mode::Triangles | Mode::Indices => 4,
        }
    }
}

/// A whole view's bytes encoded in `mode`.
pub fn encode(data: &[u8], mode: Mode) -> Vec<u8> {
    let stride = mode.stride();
    assert!(
        data.len().is_multiple_of(stride),
        "a view holds whole elements"
    );
    match mode {
        Mode::Attributes { stride } => {
            let count = data.len() / stride;
            let bound = unsafe { meshopt::ffi::meshopt_encodeVertexBufferBound(count, stride) };
            let mut out = vec![0u8; bound];
            // Version 0 explicitly, per call (the library's default is 1, which only
            // KHR_meshopt_compression reads; setting the default is not thread-safe).
            let size = unsafe {
                meshopt::ffi::meshopt_encodeVertexBufferLevel(
                    out.as_mut_ptr(),
                    out.len(),
                    data.as_ptr().cast(),
                    count,
                    stride,
                    2,
                    0,
                )
            };
            assert!(size > 0, "the vertex encoder had room");
            out.truncate(size);
            out
        }
        Mode::Triangles | Mode::Indices => {
            let indices: Vec<u32> = data
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            let vertices = indices.iter().max().map_or(0, |&m| m as usize + 1);
            let encoded = if mode == Mode::Triangles {
                meshopt::encode_index_buffer(&indices, vertices)
            } else {
                meshopt::encode_index_sequence(&indices, vertices)
            };
            encoded.expect("the index encoder had room")
        }
    }
}

/// The inverse of [`encode`]: `len` bytes decoded from `encoded` in `mode` (meshoptimizer's
/// decoders; for readers of our files and our tests). None when the data does not decode.
pub fn decode(encoded: &[u8], mode: Mode, len: usize) -> Option<Vec<u8>> {
    let stride = mode.stride();
    let mut out = vec![0u8; len];
    // The three decoders take the same arguments: destination, count, element size, source.
    let decoder = match mode {
        Mode::Attributes { .. } => meshopt::ffi::meshopt_decodeVertexBuffer,
        Mode::Triangles => meshopt::ffi::meshopt_decodeIndexBuffer,
        Mode::Indices => meshopt::ffi::meshopt_decodeIndexSequence,
    };
    let rc = unsafe {
        decoder(
            out.as_mut_ptr().cast(),
            len / stride,
            stride,
            encoded.as_ptr(),
            encoded.len(),
        )
    };
    (rc == 0).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(encoded: &[u8], mode: Mode, len: usize) -> Vec<u8> {
        super::decode(encoded, mode, len).expect("decodes")
    }

    /// The grid spans the points' largest extent in 65535 steps; the highest point lands on
    /// at most 65535 and the round trip moves no coordinate by more than half a step.
    #[test]
    fn grid_round_trip_within_half_a_step() {
        let points = [[-1.0, 2.0, 0.5], [3.0, 2.5, 0.25], [0.1, 2.2, 0.4]];
        let g = Grid::fit(&points, 1.0).expect("a grid");
        assert_eq!(g.origin, [-1.0, 2.0, 0.25]);
        assert!((g.step as f64 - 4.0 / 65535.0).abs() < 1e-9);
        for p in points {
            let q = g.quantize(p);
            let back = g.dequantize(q);
            for k in 0..3 {
                assert!(
                    (back[k] - p[k]).abs() <= g.step * 0.5 + 1e-6,
                    "{p:?} {back:?}"
                );
            }
        }
        assert_eq!(g.quantize([3.0, 2.0, 0.25])[0], 65535);
    }

    /// A step finer than 16 bits give over the extent refuses the grid: positions then stay
    /// f32.
    #[test]
    fn grid_refused_when_too_coarse() {
        let points = [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]];
        assert!(Grid::fit(&points, 100.0 / 65535.0 * 0.99).is_none());
        assert!(Grid::fit(&points, 100.0 / 65535.0 * 1.01).is_some());
        assert!(Grid::fit(&[], 1.0).is_none());
    }

    /// Two nodes closer than a step would become one point, and a sliver thinner than a step
    /// can turn over: the grid refuses both meshes; a plain triangle keeps.
    #[test]
    fn grid_keeps_distinct_points_and_orientation() {
        let g = Grid {
            origin: [0.0; 3],
            step: 1.0,
        };
        let fat = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
        assert!(g.keeps(&fat, &[[0, 1, 2]]));
        let twins = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [0.0, 10.0, 0.0],
            [0.1, 0.0, 0.0],
        ];
        assert!(!g.keeps(&twins, &[[0, 1, 2]]));
        // Apex 0.4 above the base, on the wrong side of a grid line: flattened to zero area.
        let sliver = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [5.0, 0.4, 0.0]];
        assert!(!g.keeps(&sliver, &[[0, 1, 2]]));
    }

    /// A quarter of the tolerance, unless the slack left by the chord error is smaller; no
    /// slack, no quantization.
    #[test]
    fn step_from_tolerance_and_slack() {
        assert_eq!(max_step([(0.01, 0.0)]), 0.0025);
        let tight = max_step([(0.01, 0.0), (0.01, 0.009)]);
        assert!((tight - 0.001 * 2.0 / 3f64.sqrt()).abs() < 1e-15);
        assert_eq!(max_step([(0.01, 0.01)]), 0.0);
        assert_eq!(max_step([(0.01, f64::NAN)]), 0.0);
        assert_eq!(max_step([]), 0.0);
    }

    #[test]
    fn normals_to_bytes() {
        assert_eq!(quantize_normal([0.0, 0.0, 1.0]), [0, 0, 127, 0]);
        assert_eq!(quantize_normal([-1.0, 0.5, 0.0]), [-127, 64, 0, 0]);
    }

    /// Each mode decodes to the bytes it encoded (triangles up to a rotation of their corners,
    /// which keeps the winding), and the vertex codec writes version 0 (header 0xa0).
    #[test]
    fn views_round_trip() {
        let vertices: Vec<u8> = (0..40u32)
            .flat_map(|i| [i as u16, (i * 7) as u16, 3, 0])
            .flat_map(|c| c.to_le_bytes())
            .collect();
        let mode = Mode::Attributes { stride: 8 };
        let encoded = encode(&vertices, mode);
        assert_eq!(encoded[0], 0xa0);
        assert_eq!(decode(&encoded, mode, vertices.len()), vertices);

        let tris: Vec<[u32; 3]> = (0..20u32).map(|i| [i, i + 1, i + 2]).collect();
        let bytes: Vec<u8> = tris
            .as_flattened()
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let back = decode(
            &encode(&bytes, Mode::Triangles),
            Mode::Triangles,
            bytes.len(),
        );
        let back: Vec<u32> = back
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        for (t, b) in tris.iter().zip(back.chunks_exact(3)) {
            let rotations = [[t[0], t[1], t[2]], [t[1], t[2], t[0]], [t[2], t[0], t[1]]];
            assert!(rotations.contains(&[b[0], b[1], b[2]]), "{t:?} {b:?}");
        }

        let lines: Vec<u8> = [0u32, 1, 1, 2, 2, 3, 7, 8]
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let back = decode(&encode(&lines, Mode::Indices), Mode::Indices, lines.len());
        assert_eq!(back, lines);
    }

    /// Optimizing a face keeps its triangles (the same corner sets, each the same way round)
    /// and numbers its vertices by first use.
    #[test]
    fn optimized_face_keeps_its_triangles() {
        let tris = [[0u32, 1, 2], [2, 1, 3], [3, 4, 2], [5, 4, 3]];
        let (new, order) = optimize_face(&tris, 6);
        assert_eq!(new.len(), tris.len());
        let mut first_use = Vec::new();
        for i in new.as_flattened() {
            if !first_use.contains(i) {
                first_use.push(*i);
            }
        }
        assert_eq!(first_use, (0..6).collect::<Vec<_>>());
        let canonical = |t: [u32; 3]| {
            let k = (0..3).min_by_key(|&k| t[k]).unwrap();
            [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
        };
        let mut before: Vec<_> = tris.iter().map(|&t| canonical(t)).collect();
        let mut after: Vec<_> = new
            .iter()
            .map(|t| canonical(t.map(|i| order[i as usize])))
            .collect();
        before.sort();
        after.sort();
        assert_eq!(before, after);
    }
}
