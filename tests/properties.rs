//! Property tests (proptest): random trimmed B-spline/NURBS patches (random control nets and
//! weights, a random star-shaped outer loop or the natural bounds, up to two holes, an inside
//! curve and an inside vertex) under random metric fields (curvature-based, or a user field
//! of random anisotropy, direction and grading) always mesh with
//! - the patch's boundary as the mesh's only boundary, every other edge shared by two
//!   triangles with opposite orientations (watertight within the boundary);
//! - every node on the surface, every edge node on its curve, the inside curve's nodes joined
//!   by mesh edges and the inside vertex a node;
//! - the chord tolerance met on dense samples;
//! - no inverted triangle: positive area in (u, v) and a normal along the surface's.
//!
//! PROPTEST_CASES sets the number of cases (default 24, so `cargo test` stays quick).

mod common;
use bubblemesh::mesh::tessellate::{FaceStatus, MeshOptions, tessellate};
use bubblemesh::model::CoedgeKind;
use glam::{DVec2, DVec3};
use proptest::prelude::*;
use serde_json::{Value, json};
use std::collections::HashMap;

const TOLERANCE: f64 = 0.02;

#[derive(Debug, Clone)]
struct Case {
    /// Control-net heights (n x n, n = 4..6) on a 20 mm square, and weights (NURBS) if any.
    heights: Vec<Vec<f64>>,
    weights: Option<Vec<Vec<f64>>>,
    /// Radii of a star-shaped outer loop about (0.5, 0.5), or None: the natural bounds (no
    /// trims, or written out as a loop when there are holes).
    star: Option<Vec<f64>>,
    /// Hole radii in their slots (0 = no hole).
    holes: [f64; 2],
    /// Offset of the inside curve and inside vertex from their slots.
    wiggle: [f64; 2],
    /// None: curvature metric; Some((d1, d2, angle, grading)): a user field.
    field: Option<(f64, f64, f64, f64)>,
}

fn case() -> impl Strategy<Value = Case> {
    (4usize..=6)
        .prop_flat_map(|n| {
            (
                prop::collection::vec(prop::collection::vec(-4.0f64..4.0, n), n),
                prop::option::weighted(
                    0.4,
                    prop::collection::vec(prop::collection::vec(0.5f64..2.0, n), n),
                ),
                prop::option::weighted(0.7, prop::collection::vec(0.3f64..0.46, 5..10)),
                [
                    prop_oneof![Just(0.0), 0.02f64..0.06],
                    prop_oneof![Just(0.0), 0.02f64..0.06],
                ],
                [-0.02f64..0.02, -0.02f64..0.02],
                prop::option::weighted(
                    0.5,
                    (
                        1.0f64..3.0,
                        0.3f64..1.0,
                        0.0f64..std::f64::consts::PI,
                        0.0f64..0.05,
                    ),
                ),
            )
        })
        .prop_map(|(heights, weights, star, holes, wiggle, field)| Case {
            heights,
            weights,
            star,
            holes,
            wiggle,
            field,
        })
}

fn line(a: [f64; 2], b: [f64; 2]) -> Value {
    json!({"uv": {"type": "line", "points": [a, b]}})
}

/// The patch file of a case.
fn patch_json(c: &Case) -> Value {
    let n = c.heights.len();
    let knots: Vec<f64> = [0.0; 4]
        .into_iter()
        .chain((1..n - 3).map(|i| i as f64 / (n - 3) as f64))
        .chain([1.0; 4])
        .collect();
    let points: Vec<Vec<[f64; 3]>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let s = 20.0 / (n - 1) as f64;
                    [i as f64 * s, j as f64 * s, c.heights[i][j]]
                })
                .collect()
        })
        .collect();
    let mut surface = json!({"type": "bspline", "degree": [3, 3], "knots_u": knots,
        "knots_v": knots, "points": points});
    if let Some(w) = &c.weights {
        surface["weights"] = json!(w);
    }
    let mut trims = vec![];
    let has_holes = c.holes.iter().any(|r| *r > 0.0);
    if c.star.is_none() && has_holes {
        // The natural bounds written out: a lone hole would be taken for the outer loop.
        let p = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        trims.push(Value::Array(
            (0..4).map(|i| line(p[i], p[(i + 1) % 4])).collect(),
        ));
    }
    if let Some(radii) = &c.star {
        let k = radii.len();
        let p: Vec<[f64; 2]> = (0..k)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / k as f64;
                [0.5 + radii[i] * a.cos(), 0.5 + radii[i] * a.sin()]
            })
            .collect();
        trims.push(Value::Array(
            (0..k).map(|i| line(p[i], p[(i + 1) % k])).collect(),
        ));
    }
    // Hole slots left of the centre and below it; the inside curve and vertex to the right
    // and above, clear of them whatever the radii (the star reaches 0.3 at least).
    for (r, centre) in c.holes.iter().zip([[0.36, 0.5], [0.5, 0.36]]) {
        if *r > 0.0 {
            trims.push(
                json!([{"uv": {"type": "circle", "center": centre, "radius": r,
                "start": 0.0, "end": std::f64::consts::TAU}}]),
            );
        }
    }
    let [dx, dy] = c.wiggle;
    let mut patch = json!({
        "name": "random patch",
        "surface": surface,
        "trims": trims,
        "inside_curves": [line([0.62 + dx, 0.45], [0.64, 0.62 + dy])],
        "inside_vertices": [[0.45 + dy, 0.64 + dx]],
    });
    if let Some((d1, d2, angle, grading)) = c.field {
        let (s, co) = angle.sin_cos();
        patch["metric"] = json!({"type": "expression", "space": "xyz",
            "d1": format!("{d1} * (1 + {grading} * x)"), "d2": format!("{d2} * (1 + {grading} * x)"),
            "direction": [co.to_string(), s.to_string(), "0"]});
    }
    json!({"name": "property case", "units": "mm", "patches": [patch]})
}

/// Checks every property of the module doc on one case; Err names the broken one.
fn check(c: &Case) -> Result<(), String> {
    let text = patch_json(c).to_string();
    let model = bubblemesh::io::patch::read(text.as_bytes()).map_err(|e| format!("read: {e}"))?;
    let opts = MeshOptions::with_tolerance(TOLERANCE);
    let tess = tessellate(&model, &opts, None);
    let fm = &tess.faces[0];
    if fm.status != FaceStatus::Ok {
        return Err(format!("face status {:?}", fm.status));
    }
    let face = &model.faces[0];
    let surface = model.surface(face);
    let size = 20.0;

    // Nodes on the surface; edge nodes on their curves.
    for (i, q) in fm.uv().iter().enumerate() {
        let d = fm.points[i].distance(surface.point(q.x, q.y));
        if d > 1e-6 * size {
            return Err(format!("node {i} is {d:.3e} mm off the surface"));
        }
    }
    let mut edge_nodes: HashMap<u32, Vec<u32>> = HashMap::new();
    for en in &tess.edges {
        let e = &model.edges[en.edge.index()];
        let curve = &model.curves[e.curve.index()];
        let ids: Vec<u32> = (0..en.t.len())
            .map(|k| tess.nodes.edge_node(&model, en.edge, k))
            .collect();
        for (t, id) in en.t.iter().zip(&ids) {
            let d = tess.nodes.points[*id as usize].distance(curve.point(*t));
            if d > 1e-9 * size {
                return Err(format!("edge node {id} is {d:.3e} mm off its curve"));
            }
        }
        edge_nodes.insert(en.edge.0, ids);
    }

    // Watertight within the boundary: directed edges used once, reverses present except
    // along the loops, whose intervals are exactly the free edges.
    let local_of: HashMap<u32, u32> = fm
        .global
        .iter()
        .enumerate()
        .map(|(i, g)| (*g, i as u32))
        .collect();
    let key = |a: u32, b: u32| (a.min(b), a.max(b));
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &fm.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    if let Some((e, n)) = directed.iter().find(|(_, n)| **n > 1) {
        return Err(format!("directed edge {e:?} used {n} times"));
    }
    let mut free: Vec<(u32, u32)> = directed
        .keys()
        .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
        .map(|(a, b)| key(*a, *b))
        .collect();
    free.sort_unstable();
    let mut expected: Vec<(u32, u32)> = vec![];
    for l in &face.loops {
        for ce in &l.coedges {
            if let CoedgeKind::Edge { edge: e, .. } = ce.kind {
                let ids = &edge_nodes[&e.0];
                for w in ids.windows(2) {
                    if w[0] != w[1] {
                        expected.push(key(local_of[&w[0]], local_of[&w[1]]));
                    }
                }
            }
        }
    }
    expected.sort_unstable();
    expected.dedup();
    if free != expected {
        return Err(format!(
            "free edges {} differ from the {} loop intervals",
            free.len(),
            expected.len()
        ));
    }

    // The inside curve's intervals are mesh edges; the inside vertex is a node.
    for ce in &face.inside_curves {
        let CoedgeKind::Edge { edge: e, .. } = ce.kind else {
            return Err("an inside curve without an edge".into());
        };
        for w in edge_nodes[&e.0].windows(2) {
            let (a, b) = (local_of[&w[0]], local_of[&w[1]]);
            if !directed.contains_key(&(a, b)) || !directed.contains_key(&(b, a)) {
                return Err(format!(
                    "inside-curve interval {a}-{b} (nodes {:?} of edge {}) is not a mesh edge",
                    w, e.0
                ));
            }
        }
    }
    for (v, _) in &face.inside_vertices {
        let p = model.vertices[v.index()].point;
        if !fm.points.iter().any(|q| q.distance(p) < 1e-9 * size) {
            return Err("the inside vertex is not a node".into());
        }
    }

    // No inverted triangle: positive in (u, v), normal along the surface's (the patch is
    // not reversed, so the face normal is S_u x S_v).
    for t in &fm.triangles {
        let [a, b, c] = t.map(|i| i as usize);
        let (qa, qb, qc) = (fm.uv()[a], fm.uv()[b], fm.uv()[c]);
        let area = (qb - qa).perp_dot(qc - qa);
        if area <= 0.0 {
            return Err(format!("triangle {t:?} is inverted in (u, v): {area:.3e}"));
        }
        let n = (fm.points[b] - fm.points[a]).cross(fm.points[c] - fm.points[a]);
        let q: DVec2 = (qa + qb + qc) / 3.0;
        let d = surface.derivs(q.x, q.y);
        let s: DVec3 = d.su.cross(d.sv);
        if n.dot(s) <= 0.0 {
            return Err(format!("triangle {t:?} faces away from the surface"));
        }
    }

    // The tolerance, on dense samples.
    let (status, ratio) = common::dense_face_ratios(&model, &opts)[0].clone();
    if status != FaceStatus::Ok || ratio > 1.0 {
        return Err(format!("dense chord ratio {ratio:.3}"));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(24),
        failure_persistence: None,
        // Deterministic: the same cases on every run and machine (PROPTEST_RNG_SEED overrides).
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(9),
        ),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_trimmed_patches_mesh_soundly(c in case()) {
        if let Err(why) = check(&c) {
            return Err(TestCaseError::fail(format!("{why}\n{}", patch_json(&c))));
        }
    }
}
