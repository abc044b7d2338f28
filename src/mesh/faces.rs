//! Face packing (paper Section 3.1 step 3, Sections 2.3 and 5): mobile bubbles inside a
//! trimmed face, between the fixed bubbles of its boundary, moved in (u, v) by the proximity
//! force of eq. 14 with the stable distance of eq. 16, under m x'' + c x' = f (eq. 18)
//! integrated by semi-implicit Euler steps with settled bubbles frozen ([`Relaxation::Euler`])
//! or by the paper's fourth-order Runge-Kutta ([`Relaxation::Dynamics`]), with adjacency from
//! a Delaunay triangulation refreshed every few iterations and population control by metric
//! edge length.
//!
//! Forces in the tangent plane. For bubbles i, j at (u, v) offset D = x_i - x_j, the 3D
//! ellipsoid of eq. 12 met along the line of centres S_u D_u + S_v D_v has centre-to-boundary
//! length |J D| / sqrt(D^T M_uv D) (M_uv = J^T M_xyz J, the pull-back), so eq. 16 gives
//! l0 = |J D| (1/rho_i + 1/rho_j) with rho = sqrt(D^T M_uv D) at each centre, and
//! w = l / l0 = 1 / (1/rho_i + 1/rho_j) with the chord l ~ |J D|. The 3D force of eq. 14,
//! projected on the tangent vectors and mapped back to (u, v) (paper Section 5.2), is then
//! f(w) l0 D / |D|: no surface evaluation in the inner loop. The chord differs from |J D| by
//! (d / R)^2 / 24 for bubbles of diameter d on curvature radius R, under 0.5% for any
//! bubble the chord tolerance allows (tested against the 3D formula on a cylinder).
//! With k0 = l0^2 every spring has unit stiffness, so one time step suits every face.
//!
//! Contract: [`pack_face`] returns the (u, v) of the mobile bubbles, every one strictly inside
//! the trimmed region (checked against the constrained triangulation of the fixed nodes after
//! every step; a bubble that would leave stays where it was). Deterministic: no randomness,
//! no dependence on threads.

use super::boundary::FaceBoundary;
use super::bubble::{Rk4Scratch, force_shape, rk4_step};
use super::delaunay::{Cdt, FlipTensor, PlaneMap, anisotropic_flips_after};
use super::insertion::insert;
use crate::metric::{FaceMetric, metric_length};
use glam::{DMat2, DVec2};
use rayon::prelude::*;

/// Options of face packing. Defaults in `DEFAULT`.
#[derive(Debug, Clone, Copy)]
pub struct FacePacking {
    /// Largest number of relaxation iterations (RK4 steps). Default: 60 (the paper: 30 give a
    /// reasonable mesh, 100 a better one).
    pub max_iterations: usize,
    /// Iterations between adjacency refreshes (Delaunay of all bubbles). Default: 5.
    pub adjacency_every: usize,
    /// Stop when population control changes nothing and no bubble moved more than this many
    /// bubble diameters in the last iteration. Default: 0.01.
    pub settle: f64,
    /// Time step (springs have unit stiffness and mass). Default: 0.5.
    pub dt: f64,
    /// Viscous damping c of eq. 18. Default: 1.5.
    pub damping: f64,
    /// Population control: a mesh edge longer than this many diameters (the metric length
    /// at its midpoint) gets a bubble at its middle. Default: 1.6.
    pub split_above: f64,
    /// Population control: of an edge shorter than this many diameters, a mobile end bubble
    /// is deleted. Default: 0.55.
    pub merge_below: f64,
    /// Largest number of bubbles in one face, so a metric far too fine for the face fails
    /// with a message instead of exhausting memory. Default: 20 million.
    pub max_bubbles: usize,
    /// The tensor of eq. 19's circumcircle test, for the packing's adjacency and the face's
    /// final triangulation. Default: [`FlipTensor::Barycentre`].
    pub flip_tensor: FlipTensor,
    /// How bubbles move to the packing. Default: [`Relaxation::Euler`].
    pub relaxation: Relaxation,
}

/// How bubbles move towards the close packing: both integrate eq. 18.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Relaxation {
    /// Faces: semi-implicit Euler steps, one force sum per step, settled bubbles frozen
    /// (see `EulerSteps`); edges: the chain's equilibrium by re-spacing
    /// ([`super::edges::EdgeRelaxation::Respacing`]).
    #[default]
    Euler,
    /// The paper's fourth-order Runge-Kutta steps, four force sums per step, every bubble,
    /// on faces and on edges.
    Dynamics,
}

impl FacePacking {
    /// Defaults, each documented on its field.
    pub const DEFAULT: FacePacking = FacePacking {
        max_iterations: 60,
        adjacency_every: 5,
        settle: 0.01,
        dt: 0.5,
        damping: 1.5,
        split_above: 1.6,
        merge_below: 0.55,
        max_bubbles: 20_000_000,
        flip_tensor: FlipTensor::Barycentre,
        relaxation: Relaxation::Euler,
    };
}

impl Default for FacePacking {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The packed bubbles of a face.
#[derive(Debug, Clone, Default)]
pub struct PackedFace {
    /// Mobile bubble centres in (u, v).
    pub uv: Vec<DVec2>,
    /// Bubbles placed by the initial subdivision.
    pub seeded: usize,
    /// Relaxation iterations run.
    pub iterations: usize,
    /// Bubbles added by population control.
    pub added: usize,
    /// Bubbles removed by population control.
    pub removed: usize,
    /// Largest motion in the last iteration, in bubble diameters.
    pub last_motion: f64,
    /// Force evaluations: one per bubble and force sum (a bubble's forces from all its
    /// neighbours), frozen bubbles not counted.
    pub force_sums: usize,
    /// The last adjacency: the triangulation of the boundary nodes and `uv` (in that order),
    /// flipped to eq. 19 where the bubbles ended (None when packing stopped early).
    pub mesh: Option<super::delaunay::TriMesh>,
}

/// Mobile bubbles from which a face's forces, metric lookups and containment checks run on
/// all cores: below it
/// the cost of handing work to threads outweighs what it saves (each RK4 stage is a few
/// hundred microseconds at this size).
const PARALLEL_BUBBLES: usize = 4096;

/// Bubbles per unit of metric area (diameter units) in a hexagonal close packing.
const HEX_DENSITY: f64 = 1.154_700_538_379_251_5; // 2 / sqrt(3)

/// Initial placement by hierarchical subdivision of the (u, v) box (paper Section 2.3): a cell
/// is halved across its metrically longer side while it would hold more than `LEAF_BUBBLES`
/// bubbles, or more than one where the metric varies across it by more than `LEAF_VARIATION`
/// in size. Each leaf is then filled with the points of a hexagonal lattice of unit metric
/// spacing under the metric at its centre, all leaves anchored at the box corner, so where the
/// metric is uniform the seed is already the close packing and relaxation only polishes it.
/// Points outside the region, or closer than half a diameter to a fixed node of the triangle
/// holding them, are left out.
pub fn seed(
    domain: &Cdt,
    fixed: &[DVec2],
    metric: &FaceMetric,
    lo: DVec2,
    hi: DVec2,
    max_bubbles: usize,
) -> Result<Vec<DVec2>, String> {
    const LEAF_BUBBLES: f64 = 32.0;
    const LEAF_VARIATION: f64 = 1.2;
    let mut out = Vec::new();
    let mut stack = vec![(lo, hi, 0u32)];
    let size_of = |m: DMat2| m.determinant().max(1e-300).powf(-0.25);
    while let Some((a, b, depth)) = stack.pop() {
        let c = (a + b) * 0.5;
        let m = metric.m_uv(c);
        let size = b - a;
        let (lu, lv) = (
            metric_length(m, DVec2::new(size.x, 0.0)),
            metric_length(m, DVec2::new(0.0, size.y)),
        );
        let count = 0.25 * m.determinant().max(0.0).sqrt() * size.x * size.y * HEX_DENSITY;
        let varies = || {
            let s0 = size_of(m);
            [a, b, DVec2::new(a.x, b.y), DVec2::new(b.x, a.y)]
                .iter()
                .any(|q| {
                    let r = size_of(metric.m_uv(*q)) / s0;
                    !(1.0 / LEAF_VARIATION..=LEAF_VARIATION).contains(&r)
                })
        };
        if depth < 60 && (count > LEAF_BUBBLES || (count > 1.0 && varies())) {
            let (first, second) = if lu >= lv {
                ((a, DVec2::new(c.x, b.y)), (DVec2::new(c.x, a.y), b))
            } else {
                ((a, DVec2::new(b.x, c.y)), (DVec2::new(a.x, c.y), b))
            };
            stack.push((second.0, second.1, depth + 1));
            stack.push((first.0, first.1, depth + 1));
            continue;
        }
        // Lattice (radius units: neighbours 2 apart) p = lo + L^-1 (i e1 + j e2).
        let l = super::delaunay::metric_root(m);
        if l.determinant().abs() < 1e-300 {
            continue;
        }
        let li = l.inverse();
        let h = 3f64.sqrt();
        let (mut imin, mut imax, mut jmin, mut jmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for q in [a, b, DVec2::new(a.x, b.y), DVec2::new(b.x, a.y)] {
            let p = l * (q - lo);
            let j = p.y / h;
            let i = (p.x - j) / 2.0;
            imin = imin.min(i);
            imax = imax.max(i);
            jmin = jmin.min(j);
            jmax = jmax.max(j);
        }
        if (imax - imin) * (jmax - jmin) > 16.0 * max_bubbles as f64 {
            return Err(format!(
                "the metric asks for more than {max_bubbles} bubbles in this face"
            ));
        }
        for j in (jmin.floor() as i64)..=(jmax.ceil() as i64) {
            for i in (imin.floor() as i64)..=(imax.ceil() as i64) {
                let p = lo + li * DVec2::new(2.0 * i as f64 + j as f64, h * j as f64);
                if !(p.x >= a.x && p.x < b.x && p.y >= a.y && p.y < b.y) {
                    continue;
                }
                let Some(t) = domain.triangle_at(p) else {
                    continue;
                };
                let mp = metric.m_uv(p);
                if t.iter()
                    .any(|&k| metric_length(mp, p - fixed[k as usize]) < 0.5)
                {
                    continue;
                }
                out.push(p);
                if out.len() > max_bubbles {
                    return Err(format!(
                        "the metric asks for more than {max_bubbles} bubbles in this face"
                    ));
                }
            }
        }
    }
    Ok(out)
}

/// Where a packing starts: the seed of [`seed`], or the bubbles of an earlier packing of the
/// face, for a repack in a metric shrunk where that one missed the tolerance. Away from the
/// misses its bubbles are already in place; population control runs first, and there splits
/// every edge the shrink lengthened to over [`SHRUNK_SPLIT`] diameters (the usual
/// `split_above` would leave a region shrunk by 0.8 as it was: its edges grow from about 1
/// to 1.25); a few iterations relax the rest.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// The initial placement of [`seed`].
    Seed,
    /// These bubbles (each strictly inside the face), relaxed for at most this many
    /// iterations, in a metric shrunk from this one.
    From(&'a [DVec2], usize, &'a FaceMetric),
}

/// A repack's first population control splits edges longer than this many diameters that
/// its shrink lengthened by more than [`SHRUNK_BY`]. Measured on both corpora and the
/// fixtures at --relative 1e-3 (105 files) against fresh repacks from a new seed: 1.2 gave
/// 1.2% fewer triangles in all (1.1: more; 1.6, the usual threshold, with a bubble added at
/// each miss instead: +39% on pinched_loft), eps_t and eps_g lower on every doubly curved
/// model of the benchmark, and one file with over 3% more triangles (pinched_loft, +7.6%).
pub const SHRUNK_SPLIT: f64 = 1.2;

/// The lengthening that marks an edge as in the shrunk region (against rounding elsewhere).
pub const SHRUNK_BY: f64 = 1.02;

/// Packs one face (module contract). `domain` is the constrained triangulation of the fixed
/// nodes; `map` the plane transform used for the adjacency triangulations.
pub fn pack_face(
    boundary: &FaceBoundary,
    domain: &Cdt,
    metric: &FaceMetric,
    map: &PlaneMap,
    opts: &FacePacking,
    start: Start,
    stop: &dyn Fn() -> bool,
) -> Result<PackedFace, String> {
    let (lo, hi) = crate::geom::uv_bounds(&boundary.uv).ok_or("the face has no boundary nodes")?;
    let (mut mobile, max_iterations) = match start {
        Start::Seed => (
            seed(domain, &boundary.uv, metric, lo, hi, opts.max_bubbles)?,
            opts.max_iterations,
        ),
        Start::From(bubbles, iterations, _) => (bubbles.to_vec(), iterations),
    };
    let mut result = PackedFace {
        seeded: mobile.len(),
        ..Default::default()
    };
    let nf = boundary.uv.len();
    let fixed_m: Vec<DMat2> = boundary.uv.iter().map(|q| metric.m_uv(*q)).collect();
    let mut vel: Vec<DVec2> = vec![DVec2::ZERO; mobile.len()];
    let mut scratch = Rk4Scratch::default();
    let mut x: Vec<f64> = Vec::new();
    let mut v: Vec<f64> = Vec::new();
    let mut mob_m: Vec<DMat2> = Vec::new();
    let mut before: Vec<f64> = Vec::new();
    let mut pushes: Vec<DVec2> = Vec::new();
    let mut since_population = 0;
    let mut just_controlled = false;
    // Each bubble's domain triangle from the last step: its inside test walks from there.
    let mut hints: Vec<u32> = Vec::new();
    // The last adjacency, while the population is unchanged since it was made.
    let mut previous: Option<super::delaunay::TriMesh> = None;
    // The nodes where the last flips left them: every edge among them passed eq. 19 then.
    let mut flipped_at: Vec<DVec2> = Vec::new();
    // Euler steps' per-bubble state, begun again whenever population control changes the
    // bubbles (their indices shift).
    let mut euler = EulerSteps::new(0);
    let mut just_changed = true;
    loop {
        // A mobile bubble on another node stops the triangulation: it goes, as population
        // control would remove it. Where the metric collapses along a pole's line, nothing
        // keeps two bubbles apart (cornetta_stdev: two met after 45 steps).
        let before_dropping = mobile.len();
        drop_coincident(&boundary.uv, &mut mobile, &mut vel, map);
        if mobile.len() < before_dropping {
            result.removed += before_dropping - mobile.len();
            previous = None;
            just_changed = true;
        }
        // Adjacency: the Delaunay triangulation of all bubbles; pairs with a mobile end.
        let all: Vec<DVec2> = boundary.uv.iter().chain(&mobile).copied().collect();
        // Flipped to the local metric (eq. 19): the face-wide transform alone leaves edges
        // that are long in a rotating or growing field, which population control would split.
        // Bubbles move little between refreshes, so the last triangulation with the bubbles
        // moved is valid (those that crossed an edge were relocated, below): flips alone
        // restore the metric Delaunay property (Lawson's flip algorithm), and only around the
        // nodes moved or inserted since the last flips can an edge have lost eq. 19.
        let moved = previous.take().and_then(|mut m| {
            let shifted: Vec<bool> = (0..all.len())
                .map(|i| {
                    flipped_at
                        .get(i)
                        .is_none_or(|a| a.to_array() != all[i].to_array())
                })
                .collect();
            m.uv.copy_from_slice(&all);
            let valid = (m.tri.iter()).all(|t| {
                let [a, b, c] = t.map(|i| m.uv[i as usize]);
                super::delaunay::proper(a, b, c)
            });
            valid.then_some((m, shifted))
        });
        let (mut tri, shifted) = match moved {
            Some((m, shifted)) => (m, Some(shifted)),
            None => {
                let cdt = Cdt::new(&all, &boundary.loop_segments, &boundary.inner_segments, map)?;
                (cdt.mesh, None)
            }
        };
        let m_uv = |q| metric.m_uv(q);
        anisotropic_flips_after(&mut tri, m_uv, opts.flip_tensor, shifted.as_deref());
        flipped_at.clone_from(&tri.uv);
        let edges = tri.edges();
        if result.iterations >= max_iterations || stop() {
            result.mesh = Some(tri);
            break;
        }
        let settled = result.last_motion < 0.1 || since_population >= 4;
        // A repack controls its population first (`Start`).
        let warm = matches!(start, Start::From(..)) && result.iterations == 0;
        if (warm || (settled && result.iterations > 0)) && !just_controlled {
            since_population = 0;
            just_controlled = true;
            // A repack's first pass: edges the shrink lengthened are split from SHRUNK_SPLIT.
            let shrunk = |mid: DVec2, d: DVec2, len: f64| match start {
                Start::From(_, _, before) if warm => {
                    len > SHRUNK_SPLIT && len > SHRUNK_BY * metric_length(before.m_uv(mid), d)
                }
                _ => false,
            };
            let changed = control_population(
                &all,
                nf,
                &edges,
                |q| metric.m_uv(q),
                shrunk,
                opts,
                &mut mobile,
                &mut vel,
                &mut result,
            );
            if let Some((removed, added)) = changed {
                just_changed = true;
                // Bubbles removed and added (at edge middles) in this adjacency
                // (`mesh::removal`, `mesh::insertion`) instead of a new triangulation of all;
                // where one is refused, the next round triangulates anew.
                let m_uv = |q: DVec2| metric.m_uv(q);
                let tensor = opts.flip_tensor;
                let mut hint = 0;
                let changed_in_place =
                    super::removal::remove_nodes(&mut tri, &removed, &m_uv, tensor)
                        && mobile[mobile.len() - added..]
                            .iter()
                            .all(|&q| insert(&mut tri, q, &mut hint, &m_uv, tensor).is_ok());
                if changed_in_place {
                    // The nodes where the flips left them, renumbered as the mesh was.
                    super::removal::drop_listed(&mut flipped_at, &removed);
                    previous = Some(tri);
                }
                continue;
            }
            if result.last_motion < opts.settle {
                result.mesh = Some(tri);
                break;
            }
        }
        just_controlled = false;
        since_population += 1;
        let pairs: Vec<(u32, u32)> = edges
            .iter()
            .filter(|e| e.0 as usize >= nf || e.1 as usize >= nf)
            .map(|e| (e.0, e.1))
            .collect();
        let n = mobile.len();
        if n == 0 {
            result.mesh = Some(tri);
            break;
        }
        // After population control indices shift; a stale hint only makes a longer walk.
        hints.resize(n, 0);
        x.clear();
        v.clear();
        for (p, q) in mobile.iter().zip(&vel) {
            x.extend([p.x, p.y]);
            v.extend([q.x, q.y]);
        }
        let parallel = n >= PARALLEL_BUBBLES;
        if opts.relaxation == Relaxation::Euler {
            if euler.quiet.len() != n || just_changed {
                euler = EulerSteps::new(n);
            }
            just_changed = false;
            let (steps, motion) = euler.relax(
                &pairs,
                nf,
                &boundary.uv,
                &fixed_m,
                (&mut x, &mut v),
                &mut hints,
                |q| metric.m_uv(q),
                |p, hint| domain.contains_near(p, hint),
                opts,
                max_iterations - result.iterations,
                parallel,
                stop,
            );
            result.iterations += steps;
            result.last_motion = motion;
            result.force_sums += std::mem::take(&mut euler.force_sums);
        }
        // The paper's RK4 steps (Euler steps ran above).
        let rk4_steps = match opts.relaxation {
            Relaxation::Dynamics => opts.adjacency_every,
            Relaxation::Euler => 0,
        };
        for _ in 0..rk4_steps {
            before.clear();
            before.extend_from_slice(&x);
            // The metric at each bubble, held for the step's four stages: a bubble moves a
            // small part of its size per step, and at rest (what packing seeks) the stages
            // coincide, so the equilibrium is the same; it quarters the metric evaluations.
            mob_m.clear();
            let metric_at = |i: usize| metric.m_uv(DVec2::new(x[2 * i], x[2 * i + 1]));
            if parallel {
                mob_m.par_extend((0..n).into_par_iter().map(metric_at));
            } else {
                mob_m.extend((0..n).map(metric_at));
            }
            result.force_sums += 4 * n;
            rk4_step(&mut x, &mut v, opts.dt, &mut scratch, |x, v, acc| {
                for i in 0..2 * n {
                    acc[i] = -opts.damping * v[i];
                }
                let pos = |k: usize| -> (DVec2, &DMat2) {
                    if k < nf {
                        (boundary.uv[k], &fixed_m[k])
                    } else {
                        let i = k - nf;
                        (DVec2::new(x[2 * i], x[2 * i + 1]), &mob_m[i])
                    }
                };
                let push_of = |&(a, b): &(u32, u32)| -> DVec2 {
                    let ((pa, ma), (pb, mb)) = (pos(a as usize), pos(b as usize));
                    pair_push(pa - pb, ma, mb)
                };
                sum_pushes(&pairs, nf, parallel, &mut pushes, push_of, |i, push| {
                    acc[2 * i] += push.x;
                    acc[2 * i + 1] += push.y;
                });
            });
            // Keep every bubble inside the trimmed region; the largest motion (a maximum: the
            // same in any order).
            type Bubble<'b> = (
                ((&'b mut [f64], &'b mut [f64]), &'b mut u32),
                (&'b [f64], &'b DMat2),
            );
            let keep = |(((xi, vi), hint), (old, m)): Bubble| -> f64 {
                let p = DVec2::new(xi[0], xi[1]);
                let old = DVec2::new(old[0], old[1]);
                if !domain.contains_near(p, hint) {
                    xi.copy_from_slice(&[old.x, old.y]);
                    vi.copy_from_slice(&[0.0, 0.0]);
                    return 0.0;
                }
                // In the metric the step began with (`mob_m`): a bubble moves a small part of
                // its size per step, and this is only the measure of settling.
                metric_length(*m, p - old)
            };
            let motion = if parallel {
                (x.par_chunks_mut(2)
                    .zip(v.par_chunks_mut(2))
                    .zip(hints.par_iter_mut()))
                .zip(before.par_chunks(2).zip(mob_m.par_iter()))
                .map(keep)
                .reduce(|| 0.0, f64::max)
            } else {
                (x.chunks_mut(2).zip(v.chunks_mut(2)).zip(hints.iter_mut()))
                    .zip(before.chunks(2).zip(mob_m.iter()))
                    .map(keep)
                    .fold(0.0, f64::max)
            };
            result.iterations += 1;
            result.last_motion = motion;
            if result.iterations >= max_iterations || stop() {
                break;
            }
        }
        for i in 0..n {
            mobile[i] = DVec2::new(x[2 * i], x[2 * i + 1]);
            vel[i] = DVec2::new(v[2 * i], v[2 * i + 1]);
        }
        // The adjacency carried to the next round; a bubble that crossed an edge is taken out
        // and put in again (`mesh::removal`), the face triangulated anew only where that fails.
        let to: Vec<DVec2> = boundary.uv.iter().chain(&mobile).copied().collect();
        let m_uv = |q| metric.m_uv(q);
        previous =
            super::removal::move_nodes(&mut tri, &to, nf, &m_uv, opts.flip_tensor).then_some(tri);
    }
    result.uv = mobile;
    Ok(result)
}

/// Steps a bubble, and each of its neighbours, must have moved less than [`QUIET_MOTION`]
/// of the settle measure to be frozen.
const QUIET_STEPS: u8 = 2;

/// A quiet bubble's step, as a fraction of the settle measure. A bubble at its terminal
/// speed moves dt / c of its force a step, and near the packing the force is the spring's
/// strain |w - 1| (l0 units): freezing below the settle measure itself left strains up to
/// 3% (a chain stopped at 1.017, 2.023, 3.018; a sphere's worst triangle 4 degrees instead of
/// 22); a quarter of it leaves under 1%.
const QUIET_MOTION: f64 = 0.25;

/// Relaxation by eq. 18 with one force sum per step (issue 34): semi-implicit Euler,
/// v += dt (f - c v), x += dt v, on unit masses. The same motion as RK4 integrates, so the
/// same equilibria, at a quarter of the force sums per step; symplectic, so the damping, not
/// the integrator, takes the energy out (explicit Euler would add it).
///
/// A bubble that moved less than [`QUIET_MOTION`] of the settle measure for [`QUIET_STEPS`]
/// steps, as did each of its neighbours, is frozen: its forces are not summed and it is not moved or looked up,
/// until a neighbour moves again. Most of a face settles long before its last bubbles do.
struct EulerSteps {
    /// Consecutive steps each bubble moved less than [`QUIET_MOTION`] of the settle measure.
    quiet: Vec<u8>,
    /// The metric at each bubble's place.
    m: Vec<DMat2>,
    /// Force evaluations (bubbles moved times steps) since the caller last took them.
    force_sums: usize,
}

impl EulerSteps {
    fn new(n: usize) -> EulerSteps {
        EulerSteps {
            quiet: vec![0; n],
            m: vec![],
            force_sums: 0,
        }
    }

    /// Up to `opts.adjacency_every` steps (at most `budget`) on one adjacency. `x` and `v`
    /// hold the mobile bubbles' (u, v) and velocities as pairs; a bubble whose step would
    /// leave the face (`inside`) stays, its velocity zeroed. Returns the steps taken and the
    /// largest motion (bubble diameters) in the last.
    #[allow(clippy::too_many_arguments)]
    fn relax(
        &mut self,
        pairs: &[(u32, u32)],
        nf: usize,
        fixed_uv: &[DVec2],
        fixed_m: &[DMat2],
        (x, v): (&mut [f64], &mut [f64]),
        hints: &mut [u32],
        metric: impl Fn(DVec2) -> DMat2 + Sync,
        inside: impl Fn(DVec2, &mut u32) -> bool + Sync,
        opts: &FacePacking,
        budget: usize,
        parallel: bool,
        stop: &dyn Fn() -> bool,
    ) -> (usize, f64) {
        let n = self.quiet.len();
        let at = |x: &[f64], i: usize| DVec2::new(x[2 * i], x[2 * i + 1]);
        // Each move looks the metric up at the bubble's new place, so from the second round
        // on a population's metrics are where its bubbles are; a new population (or the
        // first) looks them up here.
        if self.m.len() != n {
            self.m.clear();
            let x = &*x;
            if parallel {
                self.m
                    .par_extend((0..n).into_par_iter().map(|i| metric(at(x, i))));
            } else {
                self.m.extend((0..n).map(|i| metric(at(x, i))));
            }
        }
        // Each bubble's pairs, in pair order: its force is their pushes summed in that order,
        // as one pass over the pairs would add them, so the sums are the same to the bit
        // whichever bubble's sum a thread takes.
        let (start, incident) = incidence(pairs, nf, n);
        let incident_to = |i: usize| &incident[start[i] as usize..start[i + 1] as usize];
        let other_end = |e: u32, i: usize| {
            let (a, b) = pairs[e as usize];
            if a as usize == i + nf { b } else { a }
        };
        let mut frozen: Vec<bool> = vec![false; n];
        let mut pushes: Vec<DVec2> = vec![DVec2::ZERO; pairs.len()];
        let mut proposal: Vec<Option<DVec2>> = vec![None; n];
        let mut moves: Vec<Option<f64>> = Vec::with_capacity(n);
        let (mut steps, mut motion) = (0, 0.0);
        for _ in 0..opts.adjacency_every.min(budget) {
            // Frozen: quiet itself and every mobile neighbour quiet.
            let quiet = &self.quiet;
            let is_frozen = |(i, f): (usize, &mut bool)| {
                *f = quiet[i] >= QUIET_STEPS
                    && incident_to(i).iter().all(|&e| {
                        let j = other_end(e, i) as usize;
                        j < nf || quiet[j - nf] >= QUIET_STEPS
                    });
            };
            if parallel {
                frozen.par_iter_mut().enumerate().for_each(is_frozen);
            } else {
                frozen.iter_mut().enumerate().for_each(is_frozen);
            }
            if frozen.iter().all(|f| *f) {
                motion = 0.0;
                break;
            }
            {
                let (m, x, frozen) = (&self.m, &*x, &frozen);
                let moving = |k: u32| k as usize >= nf && !frozen[k as usize - nf];
                let pos = |k: usize| -> (DVec2, &DMat2) {
                    if k < nf {
                        (fixed_uv[k], &fixed_m[k])
                    } else {
                        (at(x, k - nf), &m[k - nf])
                    }
                };
                // Only pairs with a moving end are needed.
                let push_of = |(&(a, b), push): (&(u32, u32), &mut DVec2)| {
                    if moving(a) || moving(b) {
                        let ((pa, ma), (pb, mb)) = (pos(a as usize), pos(b as usize));
                        *push = pair_push(pa - pb, ma, mb);
                    }
                };
                if parallel {
                    pairs
                        .par_iter()
                        .zip(pushes.par_iter_mut())
                        .for_each(push_of);
                } else {
                    pairs.iter().zip(pushes.iter_mut()).for_each(push_of);
                }
            }
            // Eq. 18's step for each bubble that is not frozen.
            let step = |((i, p), vi): ((usize, &mut Option<DVec2>), &mut [f64])| {
                *p = None;
                if frozen[i] {
                    return;
                }
                let mut force = DVec2::ZERO;
                for &e in incident_to(i) {
                    let push = pushes[e as usize];
                    force += if pairs[e as usize].0 as usize == i + nf {
                        push
                    } else {
                        -push
                    };
                }
                let vel = DVec2::new(vi[0], vi[1]);
                let vel = vel + (force - vel * opts.damping) * opts.dt;
                vi.copy_from_slice(&[vel.x, vel.y]);
                *p = Some(at(x, i) + vel * opts.dt);
            };
            if parallel {
                (proposal.par_iter_mut().enumerate())
                    .zip(v.par_chunks_mut(2))
                    .for_each(step);
            } else {
                (proposal.iter_mut().enumerate())
                    .zip(v.chunks_mut(2))
                    .for_each(step);
            }
            self.force_sums += frozen.iter().filter(|f| !**f).count();
            // Kept inside the trimmed region; the motion measured in the metric the step
            // began with, the metric then looked up at the new place.
            type Move<'b> = (
                ((&'b mut [f64], &'b mut u32), &'b mut DMat2),
                &'b Option<DVec2>,
            );
            let keep = |(((xi, hint), m), p): Move| -> Option<f64> {
                let p = (*p)?;
                let old = DVec2::new(xi[0], xi[1]);
                if !inside(p, hint) {
                    return Some(-1.0);
                }
                let moved = metric_length(*m, p - old);
                xi.copy_from_slice(&[p.x, p.y]);
                *m = metric(p);
                Some(moved)
            };
            if parallel {
                x.par_chunks_mut(2)
                    .zip(hints.par_iter_mut())
                    .zip(self.m.par_iter_mut())
                    .zip(proposal.par_iter())
                    .map(keep)
                    .collect_into_vec(&mut moves);
            } else {
                moves.clear();
                moves.extend(
                    x.chunks_mut(2)
                        .zip(hints.iter_mut())
                        .zip(self.m.iter_mut())
                        .zip(proposal.iter())
                        .map(keep),
                );
            }
            // The largest motion: a maximum, the same in any order.
            let settle = QUIET_MOTION * opts.settle;
            let count = |((vi, quiet), moved): ((&mut [f64], &mut u8), &Option<f64>)| {
                let Some(d) = *moved else { return 0.0 };
                if d < 0.0 {
                    // Against the boundary: stays, at rest (as RK4's bubbles do).
                    vi.copy_from_slice(&[0.0, 0.0]);
                }
                *quiet = if d < settle {
                    quiet.saturating_add(1)
                } else {
                    0
                };
                f64::max(d, 0.0)
            };
            motion = if parallel {
                (v.par_chunks_mut(2).zip(self.quiet.par_iter_mut()))
                    .zip(moves.par_iter())
                    .map(count)
                    .reduce(|| 0.0, f64::max)
            } else {
                (v.chunks_mut(2).zip(self.quiet.iter_mut()))
                    .zip(moves.iter())
                    .map(count)
                    .fold(0.0, f64::max)
            };
            steps += 1;
            if stop() {
                break;
            }
        }
        (steps, motion)
    }
}

/// Each mobile bubble's pairs (indices into `pairs`, in order) as compressed rows: bubble i's
/// are `incident[start[i]..start[i + 1]]`.
fn incidence(pairs: &[(u32, u32)], nf: usize, n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n + 1];
    for &(a, b) in pairs {
        for k in [a as usize, b as usize] {
            if k >= nf {
                start[k - nf + 1] += 1;
            }
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut next = start.clone();
    let mut incident = vec![0u32; start[n] as usize];
    for (e, &(a, b)) in pairs.iter().enumerate() {
        for k in [a as usize, b as usize] {
            if k >= nf {
                incident[next[k - nf] as usize] = e as u32;
                next[k - nf] += 1;
            }
        }
    }
    (start, incident)
}

/// Eq. 14's push between two bubbles `d` apart in (u, v) (on the first, against the second)
/// with the metrics `ma`, `mb` at them: with k0 = l0^2, f = l0 shape(w), along d.
fn pair_push(d: DVec2, ma: &DMat2, mb: &DMat2) -> DVec2 {
    let (ra, rb) = (d.dot(*ma * d).sqrt(), d.dot(*mb * d).sqrt());
    if !(ra > 0.0 && rb > 0.0) {
        return DVec2::ZERO;
    }
    let s = 1.0 / ra + 1.0 / rb; // l0 / |D|
    d * (force_shape(1.0 / s) * s)
}

/// Adds each pair's push (`push_of`, on its first bubble) to its mobile bubbles through
/// `add(mobile index, push)`, the second taking the push negated (x + -p is x - p, to the bit).
/// A large face's pushes are computed on all cores and summed in pair order afterwards: the
/// same sums as one thread's, to the bit.
fn sum_pushes(
    pairs: &[(u32, u32)],
    nf: usize,
    parallel: bool,
    pushes: &mut Vec<DVec2>,
    push_of: impl Fn(&(u32, u32)) -> DVec2 + Sync,
    mut add: impl FnMut(usize, DVec2),
) {
    if parallel {
        pushes.clear();
        pushes.par_extend(pairs.par_iter().map(&push_of));
    }
    for (e, pair) in pairs.iter().enumerate() {
        let push = if parallel { pushes[e] } else { push_of(pair) };
        let (a, b) = (pair.0 as usize, pair.1 as usize);
        if a >= nf {
            add(a - nf, push);
        }
        if b >= nf {
            add(b - nf, -push);
        }
    }
}

/// Removes each mobile bubble (with its velocity) that the triangulation would take for a
/// node before it, fixed or mobile.
fn drop_coincident(fixed: &[DVec2], mobile: &mut Vec<DVec2>, vel: &mut Vec<DVec2>, map: &PlaneMap) {
    let mut seen: rustc_hash::FxHashSet<(u64, u64)> = fixed.iter().map(|q| map.key(*q)).collect();
    let keep: Vec<bool> = mobile.iter().map(|q| seen.insert(map.key(*q))).collect();
    if keep.iter().all(|k| *k) {
        return;
    }
    let mut k = keep.iter();
    mobile.retain(|_| *k.next().unwrap());
    let mut k = keep.iter();
    vel.retain(|_| *k.next().unwrap());
}

/// Population control (paper Section 5.2): on the triangulation's edges, a bubble at the
/// middle of an edge longer than `split_above` diameters, and the removal of a mobile end of
/// an edge shorter than `merge_below`; each bubble takes part in at most one change per pass.
/// Returns whether anything changed.
#[allow(clippy::too_many_arguments)]
fn control_population(
    all: &[DVec2],
    nf: usize,
    edges: &[(u32, u32, bool)],
    metric: impl Fn(DVec2) -> DMat2 + Sync,
    split_shorter: impl Fn(DVec2, DVec2, f64) -> bool,
    opts: &FacePacking,
    mobile: &mut Vec<DVec2>,
    vel: &mut Vec<DVec2>,
    result: &mut PackedFace,
) -> Option<(Vec<u32>, usize)> {
    let mut touched = vec![false; all.len()];
    let mut remove = vec![false; all.len()];
    let mut add = Vec::new();
    // Every edge's length in the metric at its middle, on all cores for a large face: the
    // lookups are most of the work, and the pass below takes them in edge order.
    let length = |&(a, b, _): &(u32, u32, bool)| {
        let (pa, pb) = (all[a as usize], all[b as usize]);
        metric_length(metric((pa + pb) * 0.5), pb - pa)
    };
    let lengths: Vec<f64> = if edges.len() >= 3 * PARALLEL_BUBBLES {
        edges.par_iter().map(length).collect()
    } else {
        edges.iter().map(length).collect()
    };
    for (&(a, b, constrained), &len) in edges.iter().zip(&lengths) {
        let (a, b) = (a as usize, b as usize);
        if touched[a] || touched[b] {
            continue;
        }
        let mid = (all[a] + all[b]) * 0.5;
        let d = all[b] - all[a];
        // A boundary segment is the edges' business: its middle is not inside the face.
        if (len > opts.split_above || split_shorter(mid, d, len)) && !constrained {
            add.push(mid);
            touched[a] = true;
            touched[b] = true;
        } else if len < opts.merge_below {
            let victim = if b >= nf {
                b
            } else if a >= nf {
                a
            } else {
                continue;
            };
            remove[victim] = true;
            touched[a] = true;
            touched[b] = true;
        }
    }
    if add.is_empty() && !remove.iter().any(|r| *r) {
        return None;
    }
    let removed: Vec<u32> = (0..all.len() as u32)
        .filter(|&i| remove[i as usize])
        .collect();
    let mut kept = Vec::with_capacity(mobile.len() + add.len());
    let mut kept_v = Vec::with_capacity(mobile.len() + add.len());
    for i in 0..mobile.len() {
        if remove[nf + i] {
            result.removed += 1;
        } else {
            kept.push(mobile[i]);
            kept_v.push(vel[i]);
        }
    }
    result.added += add.len();
    let added = add.len();
    kept_v.extend(std::iter::repeat_n(DVec2::ZERO, add.len()));
    kept.extend(add);
    *mobile = kept;
    *vel = kept_v;
    Some((removed, added))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of bubbles between two fixed ones, in a metric of diameter 1: `relax` called
    /// round after round, as the packer calls it between adjacency refreshes. Returns the
    /// mobile bubbles' x and the force sums taken.
    fn chain(start: &[f64], rounds: usize) -> (Vec<f64>, usize) {
        let m = DMat2::from_diagonal(DVec2::splat(4.0));
        let n = start.len();
        let fixed = [DVec2::ZERO, DVec2::new((n + 1) as f64, 0.0)];
        // Fixed 0 - mobile 2 - ... - mobile n + 1 - fixed 1.
        let mut pairs = vec![(0u32, 2u32), (1, (n + 1) as u32)];
        pairs.extend((2..n + 1).map(|k| (k as u32, k as u32 + 1)));
        let mut x: Vec<f64> = start.iter().flat_map(|&a| [a, 0.0]).collect();
        let mut v = vec![0.0; 2 * n];
        let mut hints = vec![0; n];
        let mut euler = EulerSteps::new(n);
        let mut sums = 0;
        for _ in 0..rounds {
            euler.relax(
                &pairs,
                2,
                &fixed,
                &[m, m],
                (&mut x, &mut v),
                &mut hints,
                |_| m,
                |_, _| true,
                &FacePacking::DEFAULT,
                usize::MAX,
                false,
                &|| false,
            );
            sums += std::mem::take(&mut euler.force_sums);
        }
        (x.chunks(2).map(|p| p[0]).collect(), sums)
    }

    /// Euler steps move bubbles to where eq. 14's forces balance, as RK4 does: on a chain
    /// between fixed ends that is every spring at its stable distance.
    #[test]
    fn euler_steps_reach_the_forces_balance() {
        let (x, _) = chain(&[0.7, 2.3, 3.1], 40);
        for (k, a) in x.iter().enumerate() {
            assert!((a - (k + 1) as f64).abs() < 0.01, "{x:?}");
        }
    }

    /// Settled bubbles leave the work: a long chain at rest but for its first bubble sums
    /// the forces of the bubbles near the disturbance, not of all, and still settles (every
    /// spring within 2% of its stable distance); a chain at rest takes no force sums after
    /// its first steps.
    #[test]
    fn settled_bubbles_are_frozen_until_a_neighbour_moves() {
        let n = 40;
        let at_rest: Vec<f64> = (1..=n).map(|k| k as f64).collect();
        let (x, sums) = chain(&at_rest, 8);
        assert_eq!(x, at_rest, "nothing moves a packing at rest");
        assert_eq!(
            sums,
            QUIET_STEPS as usize * n,
            "every bubble, until it is quiet"
        );
        let mut disturbed = at_rest.clone();
        disturbed[0] = 1.4;
        let (x, sums) = chain(&disturbed, 40);
        // Every spring within 2% of its stable distance: a frozen bubble holds the strain
        // whose force moves it less than the quiet measure, and against frozen neighbours a
        // strain shared by the springs on both sides pushes nothing (1.3% here).
        let ends: Vec<f64> = [0.0].into_iter().chain(x.clone()).chain([41.0]).collect();
        assert!(
            ends.windows(2).all(|w| (w[1] - w[0] - 1.0).abs() < 0.02),
            "{x:?}"
        );
        let all = 40 * FacePacking::DEFAULT.adjacency_every * n;
        assert!(sums < all / 4, "{sums} force sums of {all}");
    }

    /// A mobile bubble the triangulation would take for an earlier node goes, with its
    /// velocity; the rest keep their order.
    #[test]
    fn coinciding_bubbles_are_dropped_before_triangulating() {
        let map = PlaneMap {
            origin: DVec2::ZERO,
            to_plane: DMat2::IDENTITY,
        };
        let fixed = [DVec2::ZERO, DVec2::X];
        let mut mobile = vec![
            DVec2::new(0.5, 0.5),
            DVec2::X,
            DVec2::new(0.5, 0.5),
            DVec2::new(0.2, 0.1),
        ];
        let mut vel: Vec<DVec2> = (0..4).map(|k| DVec2::splat(k as f64)).collect();
        drop_coincident(&fixed, &mut mobile, &mut vel, &map);
        assert_eq!(mobile, vec![DVec2::new(0.5, 0.5), DVec2::new(0.2, 0.1)]);
        assert_eq!(vel, vec![DVec2::ZERO, DVec2::splat(3.0)]);
    }

    /// Population control adds a bubble in the middle of an edge far longer than its metric
    /// length, never on a boundary segment, and removes the mobile end of an edge far
    /// shorter; a bubble takes part in one change per pass.
    #[test]
    fn population_control_adds_and_removes_where_it_should() {
        // Metric of diameter 1 everywhere (unit ball of radius 1/2).
        let m = |_: DVec2| DMat2::from_diagonal(DVec2::splat(4.0));
        let all = vec![
            DVec2::new(0.0, 0.0),  // fixed 0
            DVec2::new(10.0, 0.0), // fixed 1
            DVec2::new(5.0, 3.0),  // mobile 2
            DVec2::new(5.2, 3.0),  // mobile 3: 0.2 diameters from 2
            DVec2::new(9.0, 4.0),  // mobile 4
        ];
        let edges = vec![
            (0, 1, true),  // boundary segment, 10 diameters: left alone
            (2, 3, false), // 0.2 diameters: 3 goes
            (1, 4, false), // 4.1 diameters: a bubble at (9.5, 2)
            (0, 2, false), // long, but 2 already took part
        ];
        let nf = 2;
        let mut mobile = all[nf..].to_vec();
        let mut vel = vec![DVec2::ZERO; mobile.len()];
        let mut r = PackedFace::default();
        let opts = FacePacking::DEFAULT;
        let changed = control_population(
            &all,
            nf,
            &edges,
            m,
            |_, _, _| false,
            &opts,
            &mut mobile,
            &mut vel,
            &mut r,
        );
        assert_eq!(
            changed,
            Some((vec![3], 1)),
            "node 3 removed, one bubble added"
        );
        assert_eq!((r.added, r.removed), (1, 1));
        assert_eq!(
            mobile,
            vec![
                DVec2::new(5.0, 3.0),
                DVec2::new(9.0, 4.0),
                DVec2::new(9.5, 2.0)
            ]
        );
        assert_eq!(vel.len(), mobile.len());
        // A settled population (every edge within bounds) is left as it is.
        let calm = vec![DVec2::ZERO, DVec2::new(1.0, 0.0), DVec2::new(0.5, 0.9)];
        let mut mob = calm[2..].to_vec();
        let mut v = vec![DVec2::ZERO];
        let e = vec![(0, 1, true), (1, 2, false), (2, 0, false)];
        assert!(
            control_population(
                &calm,
                2,
                &e,
                m,
                |_, _, _| false,
                &opts,
                &mut mob,
                &mut v,
                &mut r
            )
            .is_none()
        );
    }

    /// The tangent-plane force of this module against eq. 16 evaluated in 3D on a cylinder
    /// of radius 10 with bubbles of diameter 1 (d / R = 0.1, what a chord tolerance of about
    /// 0.017 mm gives there): the two w agree within 0.5%.
    #[test]
    fn tangent_plane_w_matches_3d_on_a_cylinder() {
        let r = 10.0;
        // u is the angle, v the height; bubbles of diameter 1 mm: M_uv = J^T (4 I) J.
        let m_uv = DMat2::from_diagonal(DVec2::new(4.0 * r * r, 4.0));
        let m3 = glam::DMat3::IDENTITY * 4.0;
        for dir in [
            DVec2::new(1.0 / r, 0.0),
            DVec2::new(0.7 / r, 0.7),
            DVec2::new(0.0, 1.0),
        ] {
            let d = dir * 0.9; // about one diameter apart
            let rho = d.dot(m_uv * d).sqrt();
            let w_plane = 1.0 / (2.0 / rho);
            let p = |q: DVec2| glam::DVec3::new(r * q.x.cos(), r * q.x.sin(), q.y);
            let (a, b) = (p(DVec2::ZERO), p(d));
            let l0 = super::super::bubble::stable_distance(a, &m3, b, &m3);
            let w_3d = a.distance(b) / l0;
            assert!((w_plane / w_3d - 1.0).abs() < 5e-3, "{w_plane} vs {w_3d}");
        }
    }
}
