//! Native trimmed-patch files (JSON): B-spline/NURBS (or planar) patches with trimming
//! loops, inside curves and inside vertices, as in the paper's problem statement (Section 1).
//!
//! Contract: a file that parses gives a model with one body holding every patch as a face of
//! one open shell (a patch whose loops do not close or bound nothing is kept as a face with
//! its error, as a STEP face would be); curves named in `curves` and used by several patches are one model edge, so
//! patches sharing a boundary share its mesh nodes. Loop ends are joined into vertices within
//! the file's `tolerance`. Every error names the patch, loop and segment. The format is
//! documented in the README (section "Patch files").

use crate::geom::surface::BSplineFace;
use crate::geom::{Curve, Frame, NurbsCurve, NurbsSurface, Surface};
use crate::model::loops::{RawLoop, build_face_loops, reverse_loop};
use crate::model::*;
use glam::{DAffine3, DVec2, DVec3};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatchFile {
    #[serde(default)]
    name: Option<String>,
    /// "mm" (default), "cm", "m", "inch", or millimetres per file unit.
    #[serde(default)]
    units: Option<serde_json::Value>,
    /// Distance below which loop ends are one vertex (file units). Default: 1e-6 x model size.
    #[serde(default)]
    tolerance: Option<f64>,
    #[serde(default)]
    curves: BTreeMap<String, CurveSpec>,
    patches: Vec<PatchSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatchSpec {
    #[serde(default)]
    name: Option<String>,
    surface: SurfaceSpec,
    /// True when the face's normal is opposite to S_u x S_v.
    #[serde(default)]
    reversed: bool,
    /// Trimming loops (outer and holes, told apart by area). Empty: the natural bounds.
    #[serde(default)]
    trims: Vec<Vec<SegmentSpec>>,
    #[serde(default)]
    inside_curves: Vec<SegmentSpec>,
    #[serde(default)]
    inside_vertices: Vec<PointSpec>,
    /// A metric specification for this patch, read by the metric stage.
    #[serde(default)]
    metric: Option<crate::model::field::FieldSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum SurfaceSpec {
    Bspline {
        degree: [usize; 2],
        knots_u: Vec<f64>,
        knots_v: Vec<f64>,
        /// points[i][j]: u index i, v index j.
        points: Vec<Vec<[f64; 3]>>,
        #[serde(default)]
        weights: Vec<Vec<f64>>,
    },
    Plane {
        #[serde(default)]
        origin: Option<[f64; 3]>,
        #[serde(default)]
        normal: Option<[f64; 3]>,
        #[serde(default)]
        x_axis: Option<[f64; 3]>,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentSpec {
    /// A curve in the patch's (u, v).
    #[serde(default)]
    uv: Option<CurveSpec>,
    /// A curve in 3D (projected onto the patch).
    #[serde(default)]
    xyz: Option<CurveSpec>,
    /// The name of a shared 3D curve from `curves`.
    #[serde(default)]
    curve: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum CurveSpec {
    Line {
        points: [Vec<f64>; 2],
    },
    Polyline {
        points: Vec<Vec<f64>>,
    },
    Bspline {
        degree: usize,
        knots: Vec<f64>,
        points: Vec<Vec<f64>>,
        #[serde(default)]
        weights: Vec<f64>,
    },
    /// An arc from angle `start` to `end` (radians, counter-clockwise about `normal`).
    Circle {
        center: Vec<f64>,
        radius: f64,
        #[serde(default)]
        normal: Option<[f64; 3]>,
        #[serde(default)]
        x_axis: Option<[f64; 3]>,
        #[serde(default)]
        start: Option<f64>,
        #[serde(default)]
        end: Option<f64>,
    },
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum PointSpec {
    Uv([f64; 2]),
    Tagged {
        #[serde(default)]
        uv: Option<[f64; 2]>,
        #[serde(default)]
        xyz: Option<[f64; 3]>,
    },
}

fn vec3(v: &[f64], scale: f64, what: &str) -> Result<DVec3, String> {
    match v.len() {
        2 => Ok(DVec3::new(v[0], v[1], 0.0) * scale),
        3 => Ok(DVec3::new(v[0], v[1], v[2]) * scale),
        n => Err(format!(
            "{what}: a point has {n} coordinates (expected 2 or 3)"
        )),
    }
    .and_then(|p| {
        if p.is_finite() {
            Ok(p)
        } else {
            Err(format!("{what}: a coordinate is not finite"))
        }
    })
}

/// The curve and its parameter interval (start, end) in running order.
fn make_curve(spec: &CurveSpec, scale: f64, what: &str) -> Result<(Curve, f64, f64), String> {
    match spec {
        CurveSpec::Line { points } => {
            let (a, b) = (
                vec3(&points[0], scale, what)?,
                vec3(&points[1], scale, what)?,
            );
            if a.distance(b) == 0.0 {
                return Err(format!("{what}: the line's two points coincide"));
            }
            Ok((
                Curve::Line {
                    origin: a,
                    dir: b - a,
                },
                0.0,
                1.0,
            ))
        }
        CurveSpec::Polyline { points } => {
            let pts: Vec<DVec3> = points
                .iter()
                .map(|p| vec3(p, scale, what))
                .collect::<Result<_, _>>()?;
            if pts.len() < 2 {
                return Err(format!("{what}: a polyline needs two points"));
            }
            let n = (pts.len() - 1) as f64;
            Ok((Curve::Polyline(pts), 0.0, n))
        }
        CurveSpec::Bspline {
            degree,
            knots,
            points,
            weights,
        } => {
            let pts: Vec<DVec3> = points
                .iter()
                .map(|p| vec3(p, scale, what))
                .collect::<Result<_, _>>()?;
            let c = NurbsCurve::new(*degree, knots.clone(), &pts, weights)
                .map_err(|e| format!("{what}: {e}"))?;
            let (a, b) = c.range();
            Ok((Curve::Nurbs(c), a, b))
        }
        CurveSpec::Circle {
            center,
            radius,
            normal,
            x_axis,
            start,
            end,
        } => {
            if !(*radius > 0.0) {
                return Err(format!("{what}: the radius is not positive"));
            }
            let o = vec3(center, scale, what)?;
            let frame = Frame::from_axis_ref(o, normal.map(DVec3::from), x_axis.map(DVec3::from));
            let a = start.unwrap_or(0.0);
            let b = end.unwrap_or(a + std::f64::consts::TAU);
            Ok((
                Curve::Circle {
                    frame,
                    radius: radius * scale,
                },
                a,
                b,
            ))
        }
    }
}

fn unit_scale(v: &Option<serde_json::Value>) -> Result<f64, String> {
    match v {
        None => Ok(1.0),
        Some(serde_json::Value::Number(n)) => n
            .as_f64()
            .filter(|x| *x > 0.0)
            .ok_or_else(|| "units: not a positive number".into()),
        Some(serde_json::Value::String(s)) => match s.as_str() {
            "mm" => Ok(1.0),
            "cm" => Ok(10.0),
            "m" => Ok(1000.0),
            "inch" | "in" => Ok(25.4),
            other => Err(format!(
                "units: unknown unit '{other}' (mm, cm, m, inch or a number)"
            )),
        },
        Some(_) => Err("units: expected a string or a number".into()),
    }
}

/// Reads a patch file: the surfaces first (they set the model size, which sets the vertex
/// tolerance), the shared curves, then per patch its loops, inside curves and inside
/// vertices, and one open shell, part and body holding every face.
pub fn read(bytes: &[u8]) -> Result<Model, String> {
    let file: PatchFile =
        serde_json::from_slice(bytes).map_err(|e| format!("not a valid patch file: {e}"))?;
    if file.patches.is_empty() {
        return Err("the file holds no patches".into());
    }
    let scale = unit_scale(&file.units)?;
    let mut m = Model::default();
    m.provenance.format = "patch-json".into();
    m.provenance.schema = "bubblemesh-patches".into();
    m.provenance.unit_name = match &file.units {
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(v) => format!("{v} mm"),
        None => "mm".into(),
    };
    m.provenance.unit_mm = scale;
    m.provenance.faces_in_file = file.patches.len();
    let surfaces = read_surfaces(&mut m, &file, scale)?;
    let size = m.size().max(1.0);
    m.vertices.clear();
    let tol = file.tolerance.map(|t| t * scale).unwrap_or(1e-6 * size);
    m.tolerance = tol;
    let mut r = PatchReader {
        m,
        scale,
        tol,
        shared: HashMap::new(),
        shared_edges: HashMap::new(),
    };
    for (name, spec) in &file.curves {
        let (c, a, b) = make_curve(spec, scale, &format!("curve '{name}'"))?;
        let id = r.m.add_curve(c);
        r.shared.insert(name.clone(), (id, a, b));
    }
    let mut faces = Vec::new();
    for (pi, p) in file.patches.iter().enumerate() {
        let (sid, what) = surfaces[pi].clone();
        faces.push(r.face(pi, p, sid, &what)?);
    }
    let mut m = r.m;
    m.shells.push(Shell {
        faces,
        closed: false,
        step_id: None,
    });
    let name = file.name.unwrap_or_else(|| "patches".into());
    m.parts.push(Part {
        name: name.clone(),
        shells: vec![ShellId(0)],
        step_id: None,
    });
    m.bodies.push(Body {
        name,
        instance: None,
        part: PartId(0),
        placement: DAffine3::IDENTITY,
        occurrence: None,
    });
    Ok(m)
}

/// Every patch's surface, with the name errors give the patch. A B-spline's control points
/// are added as vertices for the while (they size the model) and cleared by the caller.
fn read_surfaces(
    m: &mut Model,
    file: &PatchFile,
    scale: f64,
) -> Result<Vec<(SurfaceId, String)>, String> {
    let mut surfaces = Vec::new();
    for (pi, p) in file.patches.iter().enumerate() {
        let what = format!(
            "patch {pi}{}",
            p.name
                .as_ref()
                .map(|n| format!(" '{n}'"))
                .unwrap_or_default()
        );
        let s = match &p.surface {
            SurfaceSpec::Bspline {
                degree,
                knots_u,
                knots_v,
                points,
                weights,
            } => {
                let pts: Vec<Vec<DVec3>> = points
                    .iter()
                    .map(|r| r.iter().map(|q| DVec3::from(*q) * scale).collect())
                    .collect();
                let n = NurbsSurface::new(
                    degree[0],
                    degree[1],
                    knots_u.clone(),
                    knots_v.clone(),
                    &pts,
                    weights,
                )
                .map_err(|e| format!("{what}: surface: {e}"))?;
                for q in pts.iter().flatten() {
                    m.vertices.push(Vertex {
                        point: *q,
                        step_id: None,
                    });
                }
                Surface::Nurbs(BSplineFace::new(n))
            }
            SurfaceSpec::Plane {
                origin,
                normal,
                x_axis,
            } => {
                let o = origin.map(DVec3::from).unwrap_or(DVec3::ZERO) * scale;
                Surface::Plane {
                    frame: Frame::from_axis_ref(
                        o,
                        normal.map(DVec3::from),
                        x_axis.map(DVec3::from),
                    ),
                }
            }
        };
        surfaces.push((m.add_surface(s), what));
    }
    Ok(surfaces)
}

/// The model as the patches are read into it.
struct PatchReader {
    m: Model,
    /// mm per file unit.
    scale: f64,
    /// Loop ends closer than this are one vertex, mm.
    tol: f64,
    /// The file's named curves: (curve, t_start, t_end).
    shared: HashMap<String, (CurveId, f64, f64)>,
    /// The edge each named curve became (one for all patches that use it).
    shared_edges: HashMap<String, EdgeId>,
}

impl PatchReader {
    /// The vertex at `p`: an existing one within the tolerance, or a new one.
    fn vertex_at(&mut self, p: DVec3) -> VertexId {
        let tol = self.tol;
        if let Some(i) = self
            .m
            .vertices
            .iter()
            .position(|v| v.point.distance(p) <= tol)
        {
            return VertexId(i as u32);
        }
        self.m.add_vertex(p, None)
    }

    /// An edge on curve `cid` from t = a to t = b, its ends joined to the file's vertices.
    fn new_edge(&mut self, cid: CurveId, a: f64, b: f64) -> EdgeId {
        let c = self.m.curves[cid.index()].clone();
        let (start, end) = (self.vertex_at(c.point(a)), self.vertex_at(c.point(b)));
        self.m.add_edge(Edge {
            curve: cid,
            t_start: a,
            t_end: b,
            start,
            end,
            step_id: None,
            pcurves: vec![],
        })
    }

    /// One edge per segment (shared curves: one edge for all patches).
    fn segment_edge(
        &mut self,
        seg: &SegmentSpec,
        where_: &str,
        surface: &Arc<Surface>,
    ) -> Result<(EdgeId, bool), String> {
        let given = [seg.uv.is_some(), seg.xyz.is_some(), seg.curve.is_some()]
            .iter()
            .filter(|x| **x)
            .count();
        if given != 1 {
            return Err(format!("{where_}: give exactly one of uv, xyz or curve"));
        }
        if let Some(name) = &seg.curve {
            let &(cid, a, b) = self
                .shared
                .get(name)
                .ok_or_else(|| format!("{where_}: no curve named '{name}' in curves"))?;
            if let Some(e) = self.shared_edges.get(name) {
                return Ok((*e, true));
            }
            let e = self.new_edge(cid, a, b);
            self.shared_edges.insert(name.clone(), e);
            return Ok((e, true));
        }
        let (curve, a, b) = if let Some(uv) = &seg.uv {
            let (pc, a, b) = make_curve(uv, 1.0, where_)?;
            (
                Curve::OnSurface {
                    surface: surface.clone(),
                    pcurve: Box::new(pc),
                },
                a,
                b,
            )
        } else {
            make_curve(seg.xyz.as_ref().unwrap(), self.scale, where_)?
        };
        let cid = self.m.add_curve(curve);
        Ok((self.new_edge(cid, a, b), true))
    }

    /// Patch `pi` as a face of the model.
    fn face(
        &mut self,
        pi: usize,
        p: &PatchSpec,
        sid: SurfaceId,
        what: &str,
    ) -> Result<FaceId, String> {
        let surface = self.m.surfaces[sid.index()].clone();
        let (loops, error) = self.loops(pi, p, sid, what, &surface)?;
        let inside_curves = self.inside_curves(p, what, &surface)?;
        let inside_vertices = self.inside_vertices(p, what, &surface)?;
        self.m.faces.push(Face {
            surface: sid,
            same_sense: !p.reversed,
            loops,
            inside_curves,
            inside_vertices,
            step_id: None,
            name: p.name.clone().unwrap_or_else(|| format!("patch {pi}")),
            color: None,
            error,
            metric: p.metric.clone(),
            piece_of: None,
        });
        Ok(FaceId(self.m.faces.len() as u32 - 1))
    }

    /// The patch's loops, outer counter-clockwise in (u, v) and holes clockwise, then all
    /// turned over when the patch is `reversed`; or the error that fails this face only.
    fn loops(
        &mut self,
        pi: usize,
        p: &PatchSpec,
        sid: SurfaceId,
        what: &str,
        surface: &Arc<Surface>,
    ) -> Result<(Vec<Loop>, Option<String>), String> {
        let mut raw = Vec::new();
        // A malformed segment fails the file; loops that do not close or cannot bound a
        // face fail this face only (kept with its error, as a STEP face would be).
        let mut loop_error = None;
        for (li, l) in p.trims.iter().enumerate() {
            let mut uses = Vec::new();
            for (si, seg) in l.iter().enumerate() {
                let where_ = format!("{what} trim {li} segment {si}");
                uses.push(self.segment_edge(seg, &where_, surface)?);
            }
            if let Err(e) = orient_chain(&self.m, &mut uses) {
                loop_error.get_or_insert(format!("trim {li}: {e}"));
            }
            raw.push(RawLoop::Edges(uses));
        }
        let built = match loop_error {
            Some(e) => Err(e),
            None => build_face_loops(&mut self.m, sid, true, &raw),
        };
        // Orientation is normalised below, so warnings about it do not apply.
        let (mut loops, warnings, error) = match built {
            Ok(fl) => (
                fl.loops,
                fl.warnings
                    .into_iter()
                    .filter(|w| {
                        !w.contains("disagrees with its loops") && !w.contains("runs the same way")
                    })
                    .collect::<Vec<_>>(),
                None,
            ),
            Err(e) => (vec![], vec![], Some(format!("{what}: {e}"))),
        };
        for (li, l) in loops.iter_mut().enumerate() {
            if (l.uv_area > 0.0) != (li == 0) {
                *l = reverse_loop(l);
            }
        }
        if p.reversed {
            for l in &mut loops {
                *l = reverse_loop(l);
            }
        }
        for w in warnings {
            self.m.warnings.push(Diagnostic {
                entity: Some(pi as u64),
                entity_type: Some("patch".into()),
                message: w,
            });
        }
        Ok((loops, error))
    }

    /// Inside curves: edges sampled into (u, v), not part of any loop.
    fn inside_curves(
        &mut self,
        p: &PatchSpec,
        what: &str,
        surface: &Arc<Surface>,
    ) -> Result<Vec<Coedge>, String> {
        let mut inside_curves = Vec::new();
        for (ci, seg) in p.inside_curves.iter().enumerate() {
            let where_ = format!("{what} inside curve {ci}");
            let (e, fwd) = self.segment_edge(seg, &where_, surface)?;
            let ed = self.m.edges[e.index()].clone();
            let curve = self.m.curves[ed.curve.index()].clone();
            let n = curve.sample_count(ed.t_start, ed.t_end).max(16);
            let mut ts: Vec<f64> = (0..=n)
                .map(|i| ed.t_start + (ed.t_end - ed.t_start) * i as f64 / n as f64)
                .collect();
            if !fwd {
                ts.reverse();
            }
            let mut uv = Vec::new();
            let mut hint: Option<DVec2> = None;
            for &t in &ts {
                let q = surface.project(curve.point(t), hint);
                hint = Some(q);
                uv.push(q);
            }
            let off = uv
                .iter()
                .zip(&ts)
                .map(|(q, t)| surface.point(q.x, q.y).distance(curve.point(*t)))
                .fold(0.0, f64::max);
            if off > 1e3 * self.tol {
                return Err(format!(
                    "{where_}: the curve is {off:.3e} mm off the patch surface"
                ));
            }
            inside_curves.push(Coedge {
                kind: CoedgeKind::Edge {
                    edge: e,
                    forward: fwd,
                },
                uv,
                t: ts,
            });
        }
        Ok(inside_curves)
    }

    /// Inside vertices: points that must be mesh nodes, as (vertex, (u, v)).
    fn inside_vertices(
        &mut self,
        p: &PatchSpec,
        what: &str,
        surface: &Arc<Surface>,
    ) -> Result<Vec<(VertexId, DVec2)>, String> {
        let mut inside_vertices = Vec::new();
        for (vi, v) in p.inside_vertices.iter().enumerate() {
            let where_ = format!("{what} inside vertex {vi}");
            let (uv, p3) = match v {
                PointSpec::Uv(q)
                | PointSpec::Tagged {
                    uv: Some(q),
                    xyz: None,
                } => {
                    let q = DVec2::from(*q);
                    (q, surface.point(q.x, q.y))
                }
                PointSpec::Tagged {
                    uv: None,
                    xyz: Some(x),
                } => {
                    let p3 = DVec3::from(*x) * self.scale;
                    (surface.project(p3, None), p3)
                }
                _ => return Err(format!("{where_}: give uv or xyz")),
            };
            if !uv.is_finite() {
                return Err(format!("{where_}: not finite"));
            }
            let vid = self.vertex_at(p3);
            inside_vertices.push((vid, uv));
        }
        Ok(inside_vertices)
    }
}

/// Runs a loop's segments head to tail whatever direction each was given in: segment i runs
/// from where segment i - 1 ended, and the last ends where the first starts.
fn orient_chain(m: &Model, uses: &mut [(EdgeId, bool)]) -> Result<(), String> {
    let ends = |u: (EdgeId, bool)| {
        let e = &m.edges[u.0.index()];
        if u.1 {
            (e.start, e.end)
        } else {
            (e.end, e.start)
        }
    };
    for first in [true, false] {
        uses[0].1 = first;
        let mut ok = true;
        for i in 1..uses.len() {
            let prev_end = ends(uses[i - 1]).1;
            if ends(uses[i]).0 != prev_end {
                uses[i].1 = !uses[i].1;
                if ends(uses[i]).0 != prev_end {
                    if !first {
                        return Err(format!(
                            "segment {i} does not start or end where segment {} ends",
                            i - 1
                        ));
                    }
                    ok = false;
                    break;
                }
            }
        }
        if ok && ends(uses[uses.len() - 1]).1 == ends(uses[0]).0 {
            return Ok(());
        }
    }
    Err("the loop is not closed: its last segment does not end where the first starts".into())
}

/// A square plane patch of `side` mm in z = 0 with the given metric field: the flat face the
/// packing tests and benchmarks use.
pub fn square_plane(side: f64, metric: serde_json::Value) -> Model {
    let json = serde_json::json!({
        "units": "mm",
        "patches": [{
            "surface": {"type": "plane", "origin": [0, 0, 0], "normal": [0, 0, 1], "x_axis": [1, 0, 0]},
            "trims": [[
                {"uv": {"type": "line", "points": [[0, 0], [side, 0]]}},
                {"uv": {"type": "line", "points": [[side, 0], [side, side]]}},
                {"uv": {"type": "line", "points": [[side, side], [0, side]]}},
                {"uv": {"type": "line", "points": [[0, side], [0, 0]]}}
            ]],
            "metric": metric
        }]
    });
    read(json.to_string().as_bytes()).expect("a square patch is valid")
}
