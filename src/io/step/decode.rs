//! STEP entities -> [`Model`].
//!
//! Contract: every face the file's shape representations reach becomes a face of the model,
//! or, when its geometry or boundary cannot be read, a face with an `error` plus an entry in
//! `Model::errors` naming the entity (#id TYPE) and the reason. Nothing is dropped silently:
//! faces of the file that no shape reaches are counted in a warning. Lengths are converted to
//! millimetres per representation context; assemblies are expanded into one body per placed
//! instance (NEXT_ASSEMBLY_USAGE_OCCURRENCE + CONTEXT_DEPENDENT_SHAPE_REPRESENTATION with
//! ITEM_DEFINED_TRANSFORMATION), each named after its PRODUCT.

use super::parse::{Param, RawEntity, StepFile};
use crate::geom::curve::CompositeSegment;
use crate::geom::surface::BSplineFace;
use crate::geom::{Curve, Frame, NurbsCurve, NurbsSurface, Surface, nurbs::expand_knots};
use crate::model::loops::{RawLoop, build_face_loops};
use crate::model::*;
use glam::{DAffine3, DVec3};
use std::borrow::Cow;
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

type R<T> = Result<T, Diagnostic>;

fn diag(e: &RawEntity, msg: impl Into<String>) -> Diagnostic {
    Diagnostic {
        entity: Some(e.id),
        entity_type: Some(e.type_name()),
        message: msg.into(),
    }
}

/// Types counted as faces in the file text (for the never-drop accounting).
const FACE_TYPES: [&str; 3] = ["ADVANCED_FACE", "FACE_SURFACE", "CURVE_BOUNDED_SURFACE"];

/// Whether an entity is a bounded surface that can stand as a face on its own, on its natural
/// bounds: a B-spline or Bezier surface, or a rectangular trim of a surface.
fn is_bare_bounded_surface(e: &RawEntity) -> bool {
    e.parts.iter().any(|(n, _)| {
        n.starts_with("B_SPLINE_SURFACE")
            || n == "BEZIER_SURFACE"
            || n == "RECTANGULAR_TRIMMED_SURFACE"
    })
}

/// How the file refers to each entity: how many references it gets in all, and whether any
/// comes from an entity that is neither a set nor a representation (one walk over the
/// parameters, serving [`free_closed_edges`] and [`bare_surface_items`]).
#[derive(Default)]
struct RefUses {
    count: HashMap<u64, u32>,
    by_other: HashSet<u64>,
}

impl RefUses {
    fn of(f: &StepFile) -> RefUses {
        fn walk(p: &Param, other: bool, out: &mut RefUses) {
            match p {
                Param::Ref(r) => {
                    *out.count.entry(*r).or_default() += 1;
                    if other {
                        out.by_other.insert(*r);
                    }
                }
                Param::List(l) | Param::Typed(_, l) => l.iter().for_each(|q| walk(q, other, out)),
                _ => {}
            }
        }
        let mut out = RefUses::default();
        for e in &f.entities {
            let holder = e.has("GEOMETRIC_SET")
                || e.parts.iter().any(|(n, _)| n.ends_with("REPRESENTATION"));
            for (_, params) in &e.parts {
                params.iter().for_each(|p| walk(p, !holder, &mut out));
            }
        }
        out
    }
}

/// Bounded surfaces written as items of a GEOMETRIC_SET or a shape representation, with no
/// face around them (an aircraft tool's fuselage: eight B-spline patches in a geometric
/// set). OpenCASCADE transfers each as a face on its natural bounds; so does bubblemesh. One
/// that anything but a set or representation refers to (a face's or a bounded curve's basis,
/// which Alias's spaceship lists as items too) is not bare.
fn bare_surface_items(f: &StepFile, uses: &RefUses) -> HashSet<u64> {
    let mut out = HashSet::new();
    for e in &f.entities {
        let items = e.part("GEOMETRIC_SET").or_else(|| {
            e.parts
                .iter()
                .find(|(n, _)| n.ends_with("SHAPE_REPRESENTATION"))
                .map(|(_, a)| a.as_slice())
        });
        let Some(list) = items.and_then(|a| a.get(1)).and_then(|p| p.as_list()) else {
            continue;
        };
        for r in list.iter().filter_map(|p| p.as_ref()) {
            if !uses.by_other.contains(&r) && f.get(r).is_some_and(is_bare_bounded_surface) {
                out.insert(r);
            }
        }
    }
    out
}

struct Decoder<'f> {
    f: &'f StepFile,
    m: Model,
    /// Length unit of the current representation context, in mm.
    scale: f64,
    /// Plane angle unit of the current context, in radians.
    angle: f64,
    curves: HashMap<u64, CurveId>,
    surfaces: HashMap<u64, SurfaceId>,
    vertices: HashMap<u64, VertexId>,
    edges: HashMap<u64, EdgeId>,
    /// Faces by (entity, flipped by an ORIENTED_CLOSED_SHELL).
    faces: HashMap<(u64, bool), FaceId>,
    colors: HashMap<u64, [f32; 4]>,
    reached_faces: HashSet<u64>,
    /// Nesting of curve, surface and shell definitions being decoded: a reference cycle in a
    /// broken file must end in an error, not a stack overflow.
    nesting: std::cell::Cell<u32>,
    /// Warnings found while decoding geometry (which borrows the decoder shared), moved into
    /// the model's warnings at the end, once each.
    notes: std::cell::RefCell<Vec<Diagnostic>>,
    /// Bounded surfaces that stand as faces of their own (`bare_surface_items`).
    bare: HashSet<u64>,
    /// The loops (as edge uses) and sense of the last face whose loop builder failed, taken
    /// by `face` into `unbuilt`.
    failed_loops: Option<(bool, Vec<RawLoop>)>,
    /// Faces whose loops could not be built, with their loops as read: split at their seam
    /// after reading (`model::split`).
    unbuilt: Vec<(FaceId, bool, Vec<RawLoop>)>,
}

/// Holds one level of [`Decoder::nesting`] while alive.
struct Nest<'a>(&'a std::cell::Cell<u32>);
impl Drop for Nest<'_> {
    fn drop(&mut self) {
        self.0.set(self.0.get() - 1);
    }
}

impl<'f> Decoder<'f> {
    fn nest(&self, id: u64) -> R<Nest<'_>> {
        if self.nesting.get() > 48 {
            return Err(Diagnostic {
                entity: Some(id),
                entity_type: None,
                message: "definitions nest too deeply (a reference cycle?)".into(),
            });
        }
        self.nesting.set(self.nesting.get() + 1);
        Ok(Nest(&self.nesting))
    }

    fn ent(&self, id: u64) -> R<&'f RawEntity> {
        self.f.get(id).ok_or_else(|| Diagnostic {
            entity: Some(id),
            entity_type: None,
            message: "dangling reference: the entity is not in the file".into(),
        })
    }

    /// Parameters of the (first matching) part `name`, or of a simple instance.
    fn args(&self, e: &'f RawEntity, name: &str) -> R<&'f [Param]> {
        e.part(name)
            .ok_or_else(|| diag(e, format!("expected {name}")))
    }

    /// Parameters of part `name` laid out as in a simple instance: in a complex instance a
    /// geometric part lacks the inherited name (it sits in REPRESENTATION_ITEM), so it is put
    /// back in front.
    fn geo_args(&self, e: &'f RawEntity, name: &str) -> R<Cow<'f, [Param]>> {
        let a = self.args(e, name)?;
        if e.parts.len() > 1 && e.has("REPRESENTATION_ITEM") {
            let label = e
                .part("REPRESENTATION_ITEM")
                .and_then(|r| r.first())
                .cloned()
                .unwrap_or(Param::Str(String::new()));
            let mut v = Vec::with_capacity(a.len() + 1);
            v.push(label);
            v.extend_from_slice(a);
            return Ok(Cow::Owned(v));
        }
        Ok(Cow::Borrowed(a))
    }

    fn arg<'a>(&self, e: &RawEntity, a: &'a [Param], i: usize) -> R<&'a Param> {
        a.get(i)
            .ok_or_else(|| diag(e, format!("too few parameters (wanted #{})", i + 1)))
    }

    fn real(&self, e: &RawEntity, a: &[Param], i: usize) -> R<f64> {
        let p = self.arg(e, a, i)?;
        p.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| diag(e, format!("parameter {} is not a number", i + 1)))
    }

    fn int(&self, e: &RawEntity, a: &[Param], i: usize) -> R<i64> {
        match self.arg(e, a, i)? {
            Param::Int(k) => Ok(*k),
            Param::Real(x) if x.fract() == 0.0 => Ok(*x as i64),
            _ => Err(diag(e, format!("parameter {} is not an integer", i + 1))),
        }
    }

    fn rf(&self, e: &RawEntity, a: &[Param], i: usize) -> R<u64> {
        self.arg(e, a, i)?
            .as_ref()
            .ok_or_else(|| diag(e, format!("parameter {} is not a reference", i + 1)))
    }

    fn list<'a>(&self, e: &RawEntity, a: &'a [Param], i: usize) -> R<&'a [Param]> {
        self.arg(e, a, i)?
            .as_list()
            .ok_or_else(|| diag(e, format!("parameter {} is not a list", i + 1)))
    }

    fn refs(&self, e: &RawEntity, a: &[Param], i: usize) -> R<Vec<u64>> {
        self.list(e, a, i)?
            .iter()
            .map(|p| {
                p.as_ref()
                    .ok_or_else(|| diag(e, format!("parameter {} holds a non-reference", i + 1)))
            })
            .collect()
    }

    fn boolean(&self, e: &RawEntity, a: &[Param], i: usize) -> R<bool> {
        self.arg(e, a, i)?
            .as_bool()
            .ok_or_else(|| diag(e, format!("parameter {} is not .T. or .F.", i + 1)))
    }

    // ---- points, directions, placements -------------------------------------------------

    /// A CARTESIAN_POINT; `length` scales it to mm (false for parameter-space points).
    fn point(&self, id: u64, length: bool) -> R<DVec3> {
        let e = self.ent(id)?;
        let a = self.args(e, "CARTESIAN_POINT")?;
        let c = self.list(e, a, 1)?;
        let mut v = [0.0; 3];
        if c.is_empty() || c.len() > 3 {
            return Err(diag(e, "a point needs 1 to 3 coordinates"));
        }
        for (k, x) in c.iter().enumerate() {
            v[k] = x
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| diag(e, "coordinate is not a number"))?;
        }
        let p = DVec3::from(v);
        Ok(if length { p * self.scale } else { p })
    }

    fn direction(&self, id: u64) -> R<DVec3> {
        let e = self.ent(id)?;
        let a = self.args(e, "DIRECTION")?;
        let c = self.list(e, a, 1)?;
        let mut v = [0.0; 3];
        for (k, x) in c.iter().take(3).enumerate() {
            v[k] = x
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| diag(e, "ratio is not a number"))?;
        }
        let d = DVec3::from(v);
        if d.length() < 1e-300 {
            return Err(diag(e, "zero direction"));
        }
        Ok(d.normalize())
    }

    fn vector(&self, id: u64) -> R<DVec3> {
        let e = self.ent(id)?;
        if e.has("DIRECTION") {
            return self.direction(id);
        }
        let a = self.args(e, "VECTOR")?;
        let d = self.direction(self.rf(e, a, 1)?)?;
        Ok(d * self.real(e, a, 2)? * self.scale)
    }

    /// AXIS2_PLACEMENT_3D or AXIS2_PLACEMENT_2D; `length` as for points.
    fn frame(&self, id: u64, length: bool) -> R<Frame> {
        let e = self.ent(id)?;
        if let Some(a) = e.part("AXIS2_PLACEMENT_3D") {
            let o = self.point(self.rf(e, a, 1)?, length)?;
            let z = match a.get(2) {
                Some(Param::Ref(r)) => Some(self.direction(*r)?),
                _ => None,
            };
            let x = match a.get(3) {
                Some(Param::Ref(r)) => Some(self.direction(*r)?),
                _ => None,
            };
            Ok(Frame::from_axis_ref(o, z, x))
        } else if let Some(a) = e.part("AXIS2_PLACEMENT_2D") {
            let o = self.point(self.rf(e, a, 1)?, length)?;
            let x = match a.get(2) {
                Some(Param::Ref(r)) => Some(self.direction(*r)?),
                _ => None,
            };
            Ok(Frame::from_axis_ref(o, Some(DVec3::Z), x))
        } else {
            Err(diag(e, "expected AXIS2_PLACEMENT_3D or AXIS2_PLACEMENT_2D"))
        }
    }

    // ---- curves ---------------------------------------------------------------------------

    fn bspline_curve(&self, e: &'f RawEntity, length: bool) -> R<Curve> {
        let (base, knots_part) = if let Some(a) = e.part("B_SPLINE_CURVE") {
            (a, e.part("B_SPLINE_CURVE_WITH_KNOTS").map(|k| (k, 0usize)))
        } else if let Some(a) = e.part("B_SPLINE_CURVE_WITH_KNOTS") {
            (&a[1..], Some((a, 6usize)))
        } else if let Some(a) = e
            .parts
            .iter()
            .find(|(n, _)| {
                matches!(
                    n.as_str(),
                    "QUASI_UNIFORM_CURVE" | "UNIFORM_CURVE" | "BEZIER_CURVE"
                )
            })
            .map(|p| p.1.as_slice())
        {
            (&a[1..], None)
        } else {
            return Err(diag(e, "not a B-spline curve"));
        };
        // base = (degree, control points, form, closed, self_intersect)
        let degree = self.int(e, base, 0)?;
        if !(1..=crate::geom::nurbs::MAX_DEGREE as i64).contains(&degree) {
            return Err(diag(e, format!("degree {degree} is out of range")));
        }
        let degree = degree as usize;
        let pts: Vec<DVec3> = self
            .refs(e, base, 1)?
            .iter()
            .map(|&r| self.point(r, length))
            .collect::<R<_>>()?;
        let n = pts.len();
        let knots = match knots_part {
            Some((k, off)) => {
                let mults: Vec<i64> = self
                    .list(e, k, off)?
                    .iter()
                    .map(|m| {
                        m.as_f64()
                            .map(|x| x as i64)
                            .ok_or_else(|| diag(e, "bad multiplicity"))
                    })
                    .collect::<R<_>>()?;
                let vals: Vec<f64> = self
                    .list(e, k, off + 1)?
                    .iter()
                    .map(|m| m.as_f64().ok_or_else(|| diag(e, "bad knot")))
                    .collect::<R<_>>()?;
                if mults.len() != vals.len() {
                    return Err(diag(e, "knot and multiplicity lists differ in length"));
                }
                expand_knots(&vals, &mults)
            }
            None => implicit_knots(e, degree, n)?,
        };
        let weights: Vec<f64> = match e.part("RATIONAL_B_SPLINE_CURVE") {
            Some(w) => self
                .list(e, w, 0)?
                .iter()
                .map(|x| x.as_f64().ok_or_else(|| diag(e, "bad weight")))
                .collect::<R<_>>()?,
            None => vec![],
        };
        NurbsCurve::new(degree, knots, &pts, &weights)
            .map(Curve::Nurbs)
            .map_err(|m| diag(e, m))
    }

    /// Any curve, in mm (`length`) or in parameter space.
    fn curve(&self, id: u64, length: bool, depth: u32) -> R<Curve> {
        let _nest = self.nest(id)?;
        let e = self.ent(id)?;
        if depth > 16 {
            return Err(diag(e, "curve definitions nest too deeply"));
        }
        let name = e
            .parts
            .iter()
            .map(|p| p.0.as_str())
            .find(|n| {
                *n != "BOUNDED_CURVE"
                    && *n != "CURVE"
                    && *n != "GEOMETRIC_REPRESENTATION_ITEM"
                    && *n != "REPRESENTATION_ITEM"
            })
            .unwrap_or("");
        let s = if length { self.scale } else { 1.0 };
        let owned = if name.is_empty()
            || name.starts_with("B_SPLINE")
            || name.ends_with("UNIFORM_CURVE")
            || name == "BEZIER_CURVE"
            || name == "RATIONAL_B_SPLINE_CURVE"
        {
            Cow::Borrowed(&[][..])
        } else {
            self.geo_args(e, name)?
        };
        let a: &[Param] = &owned;
        match name {
            "LINE" => {
                let o = self.point(self.rf(e, a, 1)?, length)?;
                let v = self.ent(self.rf(e, a, 2)?)?;
                let dir = if let Some(va) = v.part("VECTOR") {
                    self.direction(self.rf(v, va, 1)?)? * self.real(v, va, 2)? * s
                } else {
                    self.direction(v.id)?
                };
                if dir.length() < 1e-300 {
                    return Err(diag(e, "zero-length direction vector"));
                }
                Ok(Curve::Line { origin: o, dir })
            }
            "CIRCLE" => {
                let r = self.real(e, a, 2)? * s;
                if r <= 0.0 {
                    return Err(diag(e, "radius is not positive"));
                }
                Ok(Curve::Circle {
                    frame: self.frame(self.rf(e, a, 1)?, length)?,
                    radius: r,
                })
            }
            "ELLIPSE" => {
                let (ra, rb) = (self.real(e, a, 2)? * s, self.real(e, a, 3)? * s);
                if ra <= 0.0 || rb <= 0.0 {
                    return Err(diag(e, "semi-axis is not positive"));
                }
                Ok(Curve::Ellipse {
                    frame: self.frame(self.rf(e, a, 1)?, length)?,
                    a: ra,
                    b: rb,
                })
            }
            "HYPERBOLA" => Ok(Curve::Hyperbola {
                frame: self.frame(self.rf(e, a, 1)?, length)?,
                a: self.real(e, a, 2)? * s,
                b: self.real(e, a, 3)? * s,
            }),
            "PARABOLA" => Ok(Curve::Parabola {
                frame: self.frame(self.rf(e, a, 1)?, length)?,
                focal: self.real(e, a, 2)? * s,
            }),
            "B_SPLINE_CURVE"
            | "B_SPLINE_CURVE_WITH_KNOTS"
            | "QUASI_UNIFORM_CURVE"
            | "UNIFORM_CURVE"
            | "BEZIER_CURVE"
            | "RATIONAL_B_SPLINE_CURVE" => self.bspline_curve(e, length),
            "POLYLINE" => {
                let pts: Vec<DVec3> = self
                    .refs(e, a, 1)?
                    .iter()
                    .map(|&r| self.point(r, length))
                    .collect::<R<_>>()?;
                if pts.len() < 2 {
                    return Err(diag(e, "a polyline needs two points"));
                }
                Ok(Curve::Polyline(pts))
            }
            "TRIMMED_CURVE" => {
                let basis = self.curve(self.rf(e, a, 1)?, length, depth + 1)?;
                let master = a.get(5).and_then(|p| p.as_enum()).unwrap_or("UNSPECIFIED");
                let t1 = self.trim_param(e, &basis, self.list(e, a, 2)?, length, master)?;
                let t2 = self.trim_param(e, &basis, self.list(e, a, 3)?, length, master)?;
                let (Some(t1), Some(t2)) = (t1, t2) else {
                    // ISO 10303-42 gives a trim as a parameter, a point or both; with neither,
                    // the edge's own vertices bound its part of the basis curve.
                    self.note(
                        e,
                        "a trim has neither a parameter nor a point: the edge's vertices bound the curve",
                    );
                    return Ok(basis);
                };
                let sense = self.boolean(e, a, 4)?;
                let (t1, mut t2) = closure_by_sense(&basis, t1, t2, sense);
                if let Some(p) = basis.period() {
                    // A trimmed circle runs from t1 to t2 in its sense, wrapping at most once.
                    t2 = if sense {
                        t1 + (t2 - t1).rem_euclid(p)
                    } else {
                        t1 - (t1 - t2).rem_euclid(p)
                    };
                    if (t2 - t1).abs() < 1e-12 {
                        t2 = t1 + if sense { p } else { -p };
                    }
                }
                // The trimmed curve runs from t1 to t2.
                let (lo, hi, fwd) = (t1.min(t2), t1.max(t2), t1 <= t2);
                Ok(Curve::Composite(vec![CompositeSegment {
                    curve: basis,
                    t0: lo,
                    t1: hi,
                    forward: fwd,
                }]))
            }
            "COMPOSITE_CURVE"
            | "BOUNDARY_CURVE"
            | "OUTER_BOUNDARY_CURVE"
            | "COMPOSITE_CURVE_ON_SURFACE" => {
                let mut segs = Vec::new();
                for sid in self.refs(e, a, 1)? {
                    let se = self.ent(sid)?;
                    let sa = self.args(se, "COMPOSITE_CURVE_SEGMENT")?;
                    let same = self.boolean(se, sa, 1)?;
                    let c = self.curve(self.rf(se, sa, 2)?, length, depth + 1)?;
                    let (t0, t1) =
                        bounded_range(&c).ok_or_else(|| diag(se, "segment curve is unbounded"))?;
                    segs.push(CompositeSegment {
                        curve: c,
                        t0,
                        t1,
                        forward: same,
                    });
                }
                if segs.is_empty() {
                    return Err(diag(e, "composite curve without segments"));
                }
                Ok(Curve::Composite(segs))
            }
            "SURFACE_CURVE" | "SEAM_CURVE" | "INTERSECTION_CURVE" => {
                self.curve(self.rf(e, a, 1)?, length, depth + 1)
            }
            "PCURVE" => {
                let surf = self.surface_arc(self.rf(e, a, 1)?)?;
                let pc = self.pcurve_2d(self.rf(e, a, 2)?)?;
                Ok(Curve::OnSurface {
                    surface: surf,
                    pcurve: Box::new(pc),
                })
            }
            "" => Err(diag(e, "entity is not a curve")),
            other => Err(diag(e, format!("unsupported curve type {other}"))),
        }
    }

    /// One trim of a TRIMMED_CURVE (ISO 10303-42, trimming_select): a parameter value
    /// (PARAMETER_VALUE, or a bare number as some writers put it), a point, or both. Where
    /// both are given, the master representation decides (`.CARTESIAN.` the point, otherwise
    /// the parameter), and a note says when they disagree. None when the trim has neither.
    fn trim_param(
        &self,
        e: &RawEntity,
        basis: &Curve,
        sel: &[Param],
        length: bool,
        master: &str,
    ) -> R<Option<f64>> {
        let mut param = None;
        for p in sel {
            let x = match p {
                Param::Typed(n, v) if n == "PARAMETER_VALUE" => Some(
                    v.first()
                        .and_then(|x| x.as_f64())
                        .ok_or_else(|| diag(e, "bad PARAMETER_VALUE"))?,
                ),
                Param::Real(x) => Some(*x),
                Param::Int(i) => Some(*i as f64),
                _ => None,
            };
            if let Some(x) = x {
                // Circle and ellipse parameters are angles, in the context's angle unit.
                param = Some(if basis.period().is_some() {
                    x * self.angle
                } else {
                    x
                });
                break;
            }
        }
        let point = sel
            .iter()
            .find_map(|p| p.as_ref())
            .map(|r| self.point(r, length))
            .transpose()?;
        Ok(match (param, point) {
            (Some(t), Some(q)) => {
                let by_point = basis.project(q, None);
                let apart = basis.point(t).distance(q);
                let tol = (100.0 * self.m.tolerance).max(1e-6 * self.scale).max(1e-4);
                let use_point = master == "CARTESIAN";
                if apart > tol {
                    let kept = if use_point { "point" } else { "parameter" };
                    self.note(
                        e,
                        format!("a trim's parameter and point are {apart:.3e} mm apart: the {kept} is used (master representation {master})"),
                    );
                }
                Some(if use_point { by_point } else { t })
            }
            (Some(t), None) => Some(t),
            (None, Some(q)) => Some(basis.project(q, None)),
            (None, None) => None,
        })
    }

    /// A warning about entity `e`, kept for the model (geometry is decoded through `&self`).
    fn note(&self, e: &RawEntity, message: impl Into<String>) {
        self.notes.borrow_mut().push(diag(e, message));
    }

    /// The 2D curve of a DEFINITIONAL_REPRESENTATION (a pcurve), in parameter space.
    fn pcurve_2d(&self, rep: u64) -> R<Curve> {
        let e = self.ent(rep)?;
        let a = self
            .args(e, "REPRESENTATION")
            .or_else(|_| self.args(e, "DEFINITIONAL_REPRESENTATION"))?;
        let items = self.refs(e, a, 1)?;
        let first = *items
            .first()
            .ok_or_else(|| diag(e, "empty pcurve representation"))?;
        self.curve(first, false, 1)
    }

    /// The 3D curve of an edge and the pcurves that come with it (SURFACE_CURVE, SEAM_CURVE).
    fn edge_geometry(&mut self, id: u64) -> R<(CurveId, Vec<(u64, Curve)>)> {
        let e = self.ent(id)?;
        let mut pcurves = Vec::new();
        let mut cid = id;
        if let Some(kind) = ["SURFACE_CURVE", "SEAM_CURVE", "INTERSECTION_CURVE"]
            .into_iter()
            .find(|k| e.has(k))
        {
            let a = &*self.geo_args(e, kind)?;
            cid = self.rf(e, a, 1)?;
            if let Ok(assoc) = self.list(e, a, 2) {
                for p in assoc {
                    let Some(r) = p.as_ref() else { continue };
                    let Ok(pe) = self.ent(r) else { continue };
                    if let Some(pa) = pe.part("PCURVE") {
                        if let (Ok(s), Ok(rep)) = (self.rf(pe, pa, 1), self.rf(pe, pa, 2)) {
                            if let Ok(c) = self.pcurve_2d(rep) {
                                pcurves.push((s, c));
                            }
                        }
                    }
                }
            }
        }
        if let Some(c) = self.curves.get(&cid) {
            return Ok((*c, pcurves));
        }
        let ce = self.ent(cid)?;
        // A trimmed curve as edge geometry: the vertices bound the edge, so use the basis
        // (keeping a circle's closed-form inverse and period).
        let curve = if let Some(a) = ce.part("TRIMMED_CURVE") {
            self.curve(self.rf(ce, a, 1)?, true, 1)?
        } else {
            self.curve(cid, true, 0)?
        };
        let c = self.m.add_curve(curve);
        self.curves.insert(cid, c);
        Ok((c, pcurves))
    }

    // ---- surfaces -------------------------------------------------------------------------

    fn surface_arc(&self, id: u64) -> R<Arc<Surface>> {
        if let Some(s) = self.surfaces.get(&id) {
            return Ok(self.m.surfaces[s.index()].clone());
        }
        Ok(Arc::new(self.surface(id, 0)?))
    }

    fn surface_id(&mut self, id: u64) -> R<SurfaceId> {
        if let Some(s) = self.surfaces.get(&id) {
            return Ok(*s);
        }
        let s = self.surface(id, 0)?;
        let sid = self.m.add_surface(s);
        self.surfaces.insert(id, sid);
        Ok(sid)
    }

    fn bspline_surface(&self, e: &'f RawEntity) -> R<Surface> {
        let (base, knots_part) = if let Some(a) = e.part("B_SPLINE_SURFACE") {
            (
                a,
                e.part("B_SPLINE_SURFACE_WITH_KNOTS").map(|k| (k, 0usize)),
            )
        } else if let Some(a) = e.part("B_SPLINE_SURFACE_WITH_KNOTS") {
            (&a[1..], Some((a, 8usize)))
        } else if let Some(a) = e
            .parts
            .iter()
            .find(|(n, _)| {
                matches!(
                    n.as_str(),
                    "QUASI_UNIFORM_SURFACE" | "UNIFORM_SURFACE" | "BEZIER_SURFACE"
                )
            })
            .map(|p| p.1.as_slice())
        {
            (&a[1..], None)
        } else {
            return Err(diag(e, "not a B-spline surface"));
        };
        let (du, dv) = (self.int(e, base, 0)?, self.int(e, base, 1)?);
        if !(1..=crate::geom::nurbs::MAX_DEGREE as i64).contains(&du)
            || !(1..=crate::geom::nurbs::MAX_DEGREE as i64).contains(&dv)
        {
            return Err(diag(e, "degree out of range"));
        }
        let (du, dv) = (du as usize, dv as usize);
        let rows = self.list(e, base, 2)?;
        let mut pts: Vec<Vec<DVec3>> = Vec::with_capacity(rows.len());
        for row in rows {
            let row = row
                .as_list()
                .ok_or_else(|| diag(e, "control net row is not a list"))?;
            pts.push(
                row.iter()
                    .map(|p| {
                        p.as_ref()
                            .ok_or_else(|| diag(e, "bad control point"))
                            .and_then(|r| self.point(r, true))
                    })
                    .collect::<R<_>>()?,
            );
        }
        let nu = pts.len();
        let nv = pts.first().map_or(0, |r| r.len());
        let (ku, kv) = match knots_part {
            Some((k, off)) => {
                let nums = |i: usize| -> R<Vec<f64>> {
                    self.list(e, k, off + i)?
                        .iter()
                        .map(|x| x.as_f64().ok_or_else(|| diag(e, "bad knot data")))
                        .collect()
                };
                let (um, vm, uk, vk) = (nums(0)?, nums(1)?, nums(2)?, nums(3)?);
                if um.len() != uk.len() || vm.len() != vk.len() {
                    return Err(diag(e, "knot and multiplicity lists differ in length"));
                }
                let to_i = |v: Vec<f64>| v.into_iter().map(|x| x as i64).collect::<Vec<_>>();
                (expand_knots(&uk, &to_i(um)), expand_knots(&vk, &to_i(vm)))
            }
            None => (implicit_knots(e, du, nu)?, implicit_knots(e, dv, nv)?),
        };
        let weights: Vec<Vec<f64>> = match e.part("RATIONAL_B_SPLINE_SURFACE") {
            Some(w) => self
                .list(e, w, 0)?
                .iter()
                .map(|row| {
                    row.as_list()
                        .ok_or_else(|| diag(e, "bad weights"))
                        .and_then(|r| {
                            r.iter()
                                .map(|x| x.as_f64().ok_or_else(|| diag(e, "bad weight")))
                                .collect()
                        })
                })
                .collect::<R<_>>()?,
            None => vec![],
        };
        let n = NurbsSurface::new(du, dv, ku, kv, &pts, &weights).map_err(|m| diag(e, m))?;
        Ok(Surface::Nurbs(BSplineFace::new(n)))
    }

    fn surface(&self, id: u64, depth: u32) -> R<Surface> {
        let _nest = self.nest(id)?;
        let e = self.ent(id)?;
        if depth > 8 {
            return Err(diag(e, "surface definitions nest too deeply"));
        }
        let skip = [
            "BOUNDED_SURFACE",
            "SURFACE",
            "GEOMETRIC_REPRESENTATION_ITEM",
            "REPRESENTATION_ITEM",
        ];
        let name = e
            .parts
            .iter()
            .map(|p| p.0.as_str())
            .find(|n| !skip.contains(n))
            .unwrap_or("");
        let s = self.scale;
        let positive = |x: f64, what: &str| {
            if x > 0.0 {
                Ok(x)
            } else {
                Err(diag(e, format!("{what} is not positive")))
            }
        };
        let owned = if name.is_empty()
            || name.contains("B_SPLINE")
            || name.ends_with("UNIFORM_SURFACE")
            || name == "BEZIER_SURFACE"
        {
            Cow::Borrowed(&[][..])
        } else {
            self.geo_args(e, name)?
        };
        let a: &[Param] = &owned;
        match name {
            "PLANE" => Ok(Surface::Plane {
                frame: self.frame(self.rf(e, a, 1)?, true)?,
            }),
            "CYLINDRICAL_SURFACE" => Ok(Surface::Cylinder {
                frame: self.frame(self.rf(e, a, 1)?, true)?,
                radius: positive(self.real(e, a, 2)? * s, "radius")?,
            }),
            "CONICAL_SURFACE" => {
                let mut semi = self.real(e, a, 3)? * self.angle;
                let mut frame = self.frame(self.rf(e, a, 1)?, true)?;
                if semi < 0.0 && semi > -std::f64::consts::FRAC_PI_2 {
                    // Outside the standard (a positive angle) but written: the same surface is
                    // the cone of angle -semi about the reversed axis, with u and v reversed
                    // (S_u x S_v, hence the face's sense, unchanged).
                    self.note(
                        e,
                        "negative semi-angle: read as the cone about the reversed axis",
                    );
                    semi = -semi;
                    frame.y = -frame.y;
                    frame.z = -frame.z;
                }
                if !(semi > 0.0 && semi < std::f64::consts::FRAC_PI_2) {
                    return Err(diag(
                        e,
                        format!("semi-angle {semi} rad is not in (0, pi/2)"),
                    ));
                }
                let r = self.real(e, a, 2)? * s;
                if r < 0.0 {
                    return Err(diag(e, "radius is negative"));
                }
                Ok(Surface::Cone {
                    frame,
                    radius: r,
                    semi_angle: semi,
                })
            }
            "SPHERICAL_SURFACE" => Ok(Surface::Sphere {
                frame: self.frame(self.rf(e, a, 1)?, true)?,
                radius: positive(self.real(e, a, 2)? * s, "radius")?,
            }),
            "TOROIDAL_SURFACE" | "DEGENERATE_TOROIDAL_SURFACE" => Ok(Surface::Torus {
                frame: self.frame(self.rf(e, a, 1)?, true)?,
                major: self.real(e, a, 2)? * s,
                minor: positive(self.real(e, a, 3)? * s, "minor radius")?,
            }),
            "B_SPLINE_SURFACE"
            | "B_SPLINE_SURFACE_WITH_KNOTS"
            | "QUASI_UNIFORM_SURFACE"
            | "UNIFORM_SURFACE"
            | "BEZIER_SURFACE"
            | "RATIONAL_B_SPLINE_SURFACE" => self.bspline_surface(e),
            "SURFACE_OF_REVOLUTION" => {
                let curve = self.curve(self.rf(e, a, 1)?, true, 1)?;
                let ax = self.ent(self.rf(e, a, 2)?)?;
                let aa = self.args(ax, "AXIS1_PLACEMENT")?;
                let origin = self.point(self.rf(ax, aa, 1)?, true)?;
                let axis = match aa.get(2) {
                    Some(Param::Ref(r)) => self.direction(*r)?,
                    _ => DVec3::Z,
                };
                Ok(Surface::revolution(curve, origin, axis))
            }
            "SURFACE_OF_LINEAR_EXTRUSION" => {
                let curve = self.curve(self.rf(e, a, 1)?, true, 1)?;
                let dir = self.vector(self.rf(e, a, 2)?)?;
                Ok(Surface::extrusion(curve, dir))
            }
            "OFFSET_SURFACE" => {
                let basis = self.surface(self.rf(e, a, 1)?, depth + 1)?;
                Ok(Surface::Offset {
                    basis: Box::new(basis),
                    distance: self.real(e, a, 2)? * s,
                })
            }
            "RECTANGULAR_TRIMMED_SURFACE" => self.surface(self.rf(e, a, 1)?, depth + 1),
            "" => Err(diag(e, "entity is not a surface")),
            other => Err(diag(e, format!("unsupported surface type {other}"))),
        }
    }

    // ---- topology -------------------------------------------------------------------------

    fn vertex(&mut self, id: u64) -> R<VertexId> {
        if let Some(v) = self.vertices.get(&id) {
            return Ok(*v);
        }
        let e = self.ent(id)?;
        let a = self.args(e, "VERTEX_POINT")?;
        let p = self.point(self.rf(e, a, 1)?, true)?;
        let v = self.m.add_vertex(p, Some(id));
        self.vertices.insert(id, v);
        Ok(v)
    }

    fn edge(&mut self, id: u64) -> R<EdgeId> {
        if let Some(x) = self.edges.get(&id) {
            return Ok(*x);
        }
        let e = self.ent(id)?;
        let a = self.args(e, "EDGE_CURVE")?;
        let v1 = self.vertex(self.rf(e, a, 1)?)?;
        let v2 = self.vertex(self.rf(e, a, 2)?)?;
        let (curve, pcurves) = self.edge_geometry(self.rf(e, a, 3)?)?;
        let same_sense = self.boolean(e, a, 4)?;
        let c = self.m.curves[curve.index()].clone();
        let (p1, p2) = (
            self.m.vertices[v1.index()].point,
            self.m.vertices[v2.index()].point,
        );
        let (mut t1, mut t2) = edge_params(&c, p1, p2, v1 == v2, same_sense);
        if let Some(&at) = self.m.seats.requests.get(&id) {
            if v1 == v2 && c.period().is_some() && self.m.seats.free.is_empty() {
                // Re-seated (`Seats`): the same closed curve from the vertex's new place.
                (t1, t2) = (at, t2 + (at - t1));
                self.m.vertices[v1.index()].point = c.point(at);
            }
        }
        let mut pcs = Vec::new();
        for (s, pc) in pcurves {
            if let Ok(sid) = self.surface_id(s) {
                pcs.push((sid, Arc::new(pc)));
            }
        }
        let gap = c.point(t1).distance(p1).max(c.point(t2).distance(p2));
        let tol = (100.0 * self.m.tolerance).max(1e-6 * self.scale).max(1e-4);
        let (mut curve, mut t1, mut t2) = (curve, t1, t2);
        if gap > tol {
            let chord = p2 - p1;
            if matches!(*c, Curve::Line { .. }) && chord.length() > tol {
                // A line that misses its vertices (header_pcblib's lie 0.56 to 3 mm off,
                // parallel to the segment between them): the vertices are what the faces
                // share, so the edge is the line through them (OpenCASCADE's reader shifts
                // such a line too).
                curve = self.m.add_curve(Curve::Line {
                    origin: p1,
                    dir: chord.normalize(),
                });
                (t1, t2) = (0.0, chord.length());
                self.m.warnings.push(diag(
                    e,
                    format!(
                        "line misses its vertices by {gap:.3e} mm: the line through them is used"
                    ),
                ));
            } else {
                self.m.warnings.push(diag(
                    e,
                    format!("edge curve misses its vertices by {gap:.3e} mm"),
                ));
            }
        }
        let x = self.m.add_edge(Edge {
            curve,
            t_start: t1,
            t_end: t2,
            start: v1,
            end: v2,
            step_id: Some(id),
            pcurves: pcs,
        });
        self.edges.insert(id, x);
        Ok(x)
    }

    /// Raw loops of a face bound; `flip` reverses them.
    fn bound(&mut self, id: u64, flip: bool) -> R<RawLoop> {
        let e = self.ent(id)?;
        let a = self
            .args(e, "FACE_BOUND")
            .or_else(|_| self.args(e, "FACE_OUTER_BOUND"))?;
        let orientation = self.boolean(e, a, 2)? ^ flip;
        let le = self.ent(self.rf(e, a, 1)?)?;
        if let Some(la) = le.part("EDGE_LOOP") {
            let mut uses = Vec::new();
            for oe in self.refs(le, la, 1)? {
                let oe_e = self.ent(oe)?;
                let oa = self.args(oe_e, "ORIENTED_EDGE")?;
                let edge = self.edge(self.rf(oe_e, oa, 3)?)?;
                uses.push((edge, self.boolean(oe_e, oa, 4)?));
            }
            if !orientation {
                uses.reverse();
                for u in &mut uses {
                    u.1 = !u.1;
                }
            }
            Ok(RawLoop::Edges(uses))
        } else if let Some(la) = le.part("VERTEX_LOOP") {
            Ok(RawLoop::Vertex(self.vertex(self.rf(le, la, 1)?)?))
        } else if let Some(la) = le.part("POLY_LOOP") {
            let pts: Vec<DVec3> = self
                .refs(le, la, 1)?
                .iter()
                .map(|&r| self.point(r, true))
                .collect::<R<_>>()?;
            let vs: Vec<VertexId> = pts.iter().map(|p| self.m.add_vertex(*p, None)).collect();
            let mut uses = Vec::new();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                let c = self.m.add_curve(Curve::Line {
                    origin: a,
                    dir: b - a,
                });
                let x = self.m.add_edge(Edge {
                    curve: c,
                    t_start: 0.0,
                    t_end: 1.0,
                    start: vs[i],
                    end: vs[(i + 1) % pts.len()],
                    step_id: Some(le.id),
                    pcurves: vec![],
                });
                uses.push((x, true));
            }
            if !orientation {
                uses.reverse();
                for u in &mut uses {
                    u.1 = !u.1;
                }
            }
            Ok(RawLoop::Edges(uses))
        } else {
            Err(diag(le, "unsupported loop type"))
        }
    }

    /// A face (ADVANCED_FACE, FACE_SURFACE or CURVE_BOUNDED_SURFACE). Never fails: a face that
    /// cannot be built is kept with its error.
    fn face(&mut self, id: u64, flip: bool) -> FaceId {
        if let Some(f) = self.faces.get(&(id, flip)) {
            return *f;
        }
        self.reached_faces.insert(id);
        let color = self.colors.get(&id).copied();
        let mut surface = None;
        let (name, result) = match self.ent(id) {
            Ok(e) => {
                let name = e
                    .parts
                    .iter()
                    .flat_map(|p| p.1.first())
                    .find_map(|p| p.as_str())
                    .unwrap_or("")
                    .to_string();
                self.failed_loops = None;
                (name, self.face_inner(e, flip, &mut surface))
            }
            Err(d) => (String::new(), Err(d)),
        };
        let face = match result {
            Ok((surface, fl)) => {
                for w in fl.warnings {
                    self.m.warnings.push(Diagnostic {
                        entity: Some(id),
                        entity_type: Some("face".into()),
                        message: w,
                    });
                }
                Face {
                    surface,
                    same_sense: fl.same_sense,
                    loops: fl.loops,
                    inside_curves: fl.inside_curves,
                    inside_vertices: vec![],
                    step_id: Some(id),
                    name,
                    color,
                    error: None,
                    metric: None,
                    piece_of: None,
                }
            }
            Err(d) => {
                let type_name = self.f.get(id).map(|e| e.type_name()).unwrap_or_default();
                let msg = if d.entity == Some(id) {
                    d.message.clone()
                } else {
                    d.to_string()
                };
                self.m.errors.push(Diagnostic {
                    entity: Some(id),
                    entity_type: Some(type_name),
                    message: msg.clone(),
                });
                // Keep the face (never drop it), with the error for the mesher to report; on
                // a placeholder plane when not even its surface could be read.
                let surface = surface.unwrap_or_else(|| {
                    self.m.add_surface(Surface::Plane {
                        frame: Frame::WORLD,
                    })
                });
                Face {
                    surface,
                    same_sense: true,
                    loops: vec![],
                    inside_curves: vec![],
                    inside_vertices: vec![],
                    step_id: Some(id),
                    name,
                    color,
                    error: Some(msg),
                    metric: None,
                    piece_of: None,
                }
            }
        };
        self.m.faces.push(face);
        let fid = FaceId(self.m.faces.len() as u32 - 1);
        self.faces.insert((id, flip), fid);
        if let Some((same_sense, raw)) = self.failed_loops.take() {
            self.unbuilt.push((fid, same_sense, raw));
        }
        fid
    }

    /// The face's surface (read first, so a face whose boundary fails keeps its real
    /// surface) and then its boundary.
    #[allow(clippy::type_complexity)]
    fn face_inner(
        &mut self,
        e: &'f RawEntity,
        flip: bool,
        surface: &mut Option<SurfaceId>,
    ) -> R<(SurfaceId, crate::model::loops::FaceLoops)> {
        if let Some(a) = e.part("CURVE_BOUNDED_SURFACE") {
            *surface = Some(self.surface_id(self.rf(e, a, 1)?)?);
            return self.curve_bounded_surface(e, a, flip);
        }
        if is_bare_bounded_surface(e) {
            let sid = self.surface_id(e.id)?;
            *surface = Some(sid);
            let fl = build_face_loops(&mut self.m, sid, !flip, &[]).map_err(|m| diag(e, m))?;
            return Ok((sid, fl));
        }
        let a = self
            .args(e, "ADVANCED_FACE")
            .or_else(|_| self.args(e, "FACE_SURFACE"))?;
        let sid = self.surface_id(self.rf(e, a, 2)?)?;
        *surface = Some(sid);
        let same_sense = self.boolean(e, a, 3)? ^ flip;
        let mut raw = Vec::new();
        for b in self.refs(e, a, 1)? {
            raw.push(self.bound(b, flip)?);
        }
        match build_face_loops(&mut self.m, sid, same_sense, &raw) {
            Ok(fl) => {
                // Loops that do not close in (u, v) (intersection curves ending on a seam
                // that the builder could not place: stress 20261224:459) are split at the
                // seam after reading, as loops that fail are.
                if fl.loops.iter().any(|l| !l.closed_in_uv()) {
                    self.failed_loops = Some((same_sense, raw));
                }
                Ok((sid, fl))
            }
            Err(m) => {
                self.failed_loops = Some((same_sense, raw));
                Err(diag(e, m))
            }
        }
    }

    /// A loose trimmed surface: each boundary curve's segments become edges of this face only.
    #[allow(clippy::type_complexity)]
    fn curve_bounded_surface(
        &mut self,
        e: &'f RawEntity,
        a: &'f [Param],
        flip: bool,
    ) -> R<(SurfaceId, crate::model::loops::FaceLoops)> {
        let surface = self.surface_id(self.rf(e, a, 1)?)?;
        let implicit_outer = self.boolean(e, a, 3).unwrap_or(false);
        let mut raw = Vec::new();
        let mut made: Vec<VertexId> = Vec::new();
        for b in self.refs(e, a, 2)? {
            let c = self.curve(b, true, 0)?;
            let Curve::Composite(segs) = c else {
                return Err(diag(self.ent(b)?, "boundary is not a composite curve"));
            };
            let mut uses = Vec::new();
            for seg in segs {
                let (t0, t1) = if seg.forward {
                    (seg.t0, seg.t1)
                } else {
                    (seg.t1, seg.t0)
                };
                let (p0, p1) = (seg.curve.point(t0), seg.curve.point(t1));
                let tol = (100.0 * self.m.tolerance).max(1e-6);
                let mut vertex_at = |m: &mut Model, p: DVec3| {
                    if let Some(v) = made
                        .iter()
                        .find(|v| m.vertices[v.index()].point.distance(p) < tol)
                    {
                        *v
                    } else {
                        let v = m.add_vertex(p, None);
                        made.push(v);
                        v
                    }
                };
                let v0 = vertex_at(&mut self.m, p0);
                let v1 = vertex_at(&mut self.m, p1);
                let cid = self.m.add_curve(seg.curve);
                let x = self.m.add_edge(Edge {
                    curve: cid,
                    t_start: t0,
                    t_end: t1,
                    start: v0,
                    end: v1,
                    step_id: Some(b),
                    pcurves: vec![],
                });
                uses.push((x, true));
            }
            raw.push(RawLoop::Edges(uses));
        }
        if implicit_outer {
            return Err(diag(e, "implicit outer boundary is not supported"));
        }
        // STEP does not orient these boundaries about a normal: the loops decide the sense.
        let mut fl = build_face_loops(&mut self.m, surface, !flip, &raw).map_err(|m| diag(e, m))?;
        fl.warnings
            .retain(|w| !w.contains("disagrees with its loops"));
        Ok((surface, fl))
    }

    fn shell(&mut self, id: u64, flip: bool) -> R<ShellId> {
        if self.nesting.get() > 48 {
            return Err(Diagnostic {
                entity: Some(id),
                entity_type: None,
                message: "shells nest too deeply (a reference cycle?)".into(),
            });
        }
        self.nesting.set(self.nesting.get() + 1);
        let r = self.shell_inner(id, flip);
        self.nesting.set(self.nesting.get() - 1);
        r
    }

    fn shell_inner(&mut self, id: u64, flip: bool) -> R<ShellId> {
        let e = self.ent(id)?;
        let (faces_ids, closed, flip) = if let Some(a) = e.part("CLOSED_SHELL") {
            (self.refs(e, a, 1)?, true, flip)
        } else if let Some(a) = e.part("OPEN_SHELL") {
            (self.refs(e, a, 1)?, false, flip)
        } else if let Some(a) = e.part("CONNECTED_FACE_SET") {
            (self.refs(e, a, 1)?, false, flip)
        } else if let Some(a) = e
            .part("ORIENTED_CLOSED_SHELL")
            .or_else(|| e.part("ORIENTED_OPEN_SHELL"))
        {
            let inner = self.rf(e, a, 2)?;
            let orientation = self.boolean(e, a, 3)?;
            return self.shell(inner, flip ^ !orientation);
        } else {
            return Err(diag(e, "not a shell"));
        };
        let faces = faces_ids.iter().map(|&f| self.face(f, flip)).collect();
        self.m.shells.push(Shell {
            faces,
            closed,
            step_id: Some(id),
        });
        Ok(ShellId(self.m.shells.len() as u32 - 1))
    }

    /// The shells of a representation item, if it is geometry we mesh.
    fn item_shells(&mut self, id: u64) -> R<Option<Vec<ShellId>>> {
        let e = self.ent(id)?;
        let ty = e.parts[0].0.as_str();
        let shells = match ty {
            "MANIFOLD_SOLID_BREP" | "FACETED_BREP" => {
                let a = self.args(e, ty)?;
                vec![self.shell(self.rf(e, a, 1)?, false)?]
            }
            "BREP_WITH_VOIDS" => {
                let a = self.args(e, ty)?;
                let mut v = vec![self.shell(self.rf(e, a, 1)?, false)?];
                for s in self.refs(e, a, 2)? {
                    v.push(self.shell(s, false)?);
                }
                v
            }
            "SHELL_BASED_SURFACE_MODEL" => {
                let a = self.args(e, ty)?;
                self.refs(e, a, 1)?
                    .iter()
                    .map(|&s| self.shell(s, false))
                    .collect::<R<_>>()?
            }
            "FACE_BASED_SURFACE_MODEL" => {
                let a = self.args(e, ty)?;
                self.refs(e, a, 1)?
                    .iter()
                    .map(|&s| self.shell(s, false))
                    .collect::<R<_>>()?
            }
            "CLOSED_SHELL" | "OPEN_SHELL" | "ORIENTED_CLOSED_SHELL" => vec![self.shell(id, false)?],
            "GEOMETRIC_SET" | "GEOMETRIC_CURVE_SET" => {
                let a = self.args(e, ty)?;
                let mut faces = Vec::new();
                for el in self.refs(e, a, 1)? {
                    let ee = self.ent(el)?;
                    if FACE_TYPES.iter().any(|t| ee.has(t)) || self.bare.contains(&el) {
                        faces.push(self.face(el, false));
                    }
                }
                if faces.is_empty() {
                    return Ok(None);
                }
                self.m.shells.push(Shell {
                    faces,
                    closed: false,
                    step_id: Some(id),
                });
                vec![ShellId(self.m.shells.len() as u32 - 1)]
            }
            _ if FACE_TYPES.iter().any(|t| e.has(t)) || self.bare.contains(&id) => {
                let f = self.face(id, false);
                self.m.shells.push(Shell {
                    faces: vec![f],
                    closed: false,
                    step_id: Some(id),
                });
                vec![ShellId(self.m.shells.len() as u32 - 1)]
            }
            _ => return Ok(None),
        };
        Ok(Some(shells))
    }
}

/// Clamped uniform (quasi-uniform) knots for QUASI_UNIFORM_* and Bezier entities, integer
/// uniform knots for UNIFORM_*.
fn implicit_knots(e: &RawEntity, degree: usize, n: usize) -> R<Vec<f64>> {
    if n < degree + 1 {
        return Err(diag(e, "too few control points for the degree"));
    }
    if e.has("UNIFORM_CURVE") || e.has("UNIFORM_SURFACE") {
        return Ok((0..n + degree + 1)
            .map(|i| i as f64 - degree as f64)
            .collect());
    }
    let spans = n - degree;
    let mut k = vec![0.0; degree + 1];
    for i in 1..spans {
        k.push(i as f64);
    }
    k.extend(std::iter::repeat_n(spans as f64, degree + 1));
    Ok(k)
}

fn bounded_range(c: &Curve) -> Option<(f64, f64)> {
    let (a, b) = c.range();
    (a.is_finite() && b.is_finite()).then_some((a, b))
}

/// The parameters at which an edge's curve starts and ends, from its vertices.
pub fn edge_params(c: &Curve, p1: DVec3, p2: DVec3, closed: bool, same_sense: bool) -> (f64, f64) {
    if let Some(per) = c.period() {
        let t1 = c.project(p1, None);
        let t2 = c.project(p2, None);
        let d = if same_sense {
            (t2 - t1).rem_euclid(per)
        } else {
            -(t1 - t2).rem_euclid(per)
        };
        let d = if closed || d.abs() < 1e-9 * per {
            if same_sense { per } else { -per }
        } else {
            d
        };
        return (t1, t1 + d);
    }
    let (a, b) = c.range();
    if closed
        && a.is_finite()
        && b.is_finite()
        && c.point(a).distance(c.point(b)) < 1e-6 * (1.0 + c.point(a).length())
    {
        return if same_sense { (a, b) } else { (b, a) };
    }
    closure_by_sense(c, c.project(p1, None), c.project(p2, None), same_sense)
}

/// On a closed curve that is not periodic (a clamped B-spline whose ends meet: an
/// intersection loop), the closure point is at both ends of the range, and a trim or a
/// vertex there projects to either. The sense says which: the part from `t1` to `t2` runs up
/// the curve when `forward`. (Stress model 1:15: an edge from t = 0.596 to the closure was
/// read as running down to t = 0, over the other part of the loop, where another edge of its
/// face lies: a slit of no width that crossed itself all along.)
fn closure_by_sense(c: &Curve, t1: f64, t2: f64, forward: bool) -> (f64, f64) {
    let (a, b) = c.range();
    if c.period().is_some() || !a.is_finite() || !b.is_finite() {
        return (t1, t2);
    }
    let (pa, pb) = (c.point(a), c.point(b));
    let near = 1e-6 * (1.0 + pa.length());
    if pa.distance(pb) >= near {
        return (t1, t2);
    }
    let at_closure = |t: f64| c.point(t).distance(pa) < near;
    let (low, high) = if forward { (a, b) } else { (b, a) };
    (
        if at_closure(t1) { low } else { t1 },
        if at_closure(t2) { high } else { t2 },
    )
}

// ---- units, contexts, products, colours --------------------------------------------------

const SI_PREFIX: [(&str, f64); 16] = [
    ("EXA", 1e18),
    ("PETA", 1e15),
    ("TERA", 1e12),
    ("GIGA", 1e9),
    ("MEGA", 1e6),
    ("KILO", 1e3),
    ("HECTO", 1e2),
    ("DECA", 1e1),
    ("DECI", 1e-1),
    ("CENTI", 1e-2),
    ("MILLI", 1e-3),
    ("MICRO", 1e-6),
    ("NANO", 1e-9),
    ("PICO", 1e-12),
    ("FEMTO", 1e-15),
    ("ATTO", 1e-18),
];

/// Size of a unit entity: (is length, is plane angle, in mm or rad, display name).
fn unit_size(f: &StepFile, id: u64, depth: u32) -> Option<(bool, bool, f64, String)> {
    let e = f.get(id)?;
    if depth > 4 {
        return None;
    }
    let length = e.has("LENGTH_UNIT");
    let angle = e.has("PLANE_ANGLE_UNIT");
    if let Some(si) = e.part("SI_UNIT") {
        let prefix = si.first().and_then(|p| p.as_enum()).unwrap_or("");
        let p = SI_PREFIX
            .iter()
            .find(|(n, _)| *n == prefix)
            .map_or(1.0, |x| x.1);
        let name = si.get(1).and_then(|p| p.as_enum()).unwrap_or("");
        let base = match name {
            "METRE" => 1000.0,
            _ => 1.0,
        };
        let display = match (prefix, name) {
            ("MILLI", "METRE") => "mm".to_string(),
            ("CENTI", "METRE") => "cm".to_string(),
            ("", "METRE") => "m".to_string(),
            ("MICRO", "METRE") => "um".to_string(),
            _ => format!("{}{}", prefix.to_lowercase(), name.to_lowercase()),
        };
        return Some((length, angle, p * base, display));
    }
    if let Some(cb) = e.part("CONVERSION_BASED_UNIT") {
        let name = cb
            .first()
            .and_then(|p| p.as_str())
            .unwrap_or("")
            .to_lowercase();
        let m = f.get(cb.get(1)?.as_ref()?)?;
        // Simple, or complex as (LENGTH_MEASURE_WITH_UNIT() MEASURE_WITH_UNIT(value, unit)).
        let ma = m
            .parts
            .iter()
            .find(|(n, a)| n.ends_with("MEASURE_WITH_UNIT") && a.len() >= 2)
            .map(|p| &p.1)?;
        let value = ma.first()?.as_f64()?;
        let (_, _, base, _) = unit_size(f, ma.get(1)?.as_ref()?, depth + 1)?;
        return Some((length, angle, value * base, name));
    }
    None
}

/// (length unit mm, its name, angle unit rad, length tolerance in mm) of a representation
/// context.
fn context_units(f: &StepFile, ctx: u64) -> (f64, String, f64, Option<f64>) {
    let mut out = (1.0, "mm".to_string(), 1.0, None);
    let Some(e) = f.get(ctx) else { return out };
    if let Some(units) = e
        .part("GLOBAL_UNIT_ASSIGNED_CONTEXT")
        .and_then(|a| a.first())
        .and_then(|p| p.as_list())
    {
        for u in units {
            if let Some((len, ang, size, name)) = u.as_ref().and_then(|r| unit_size(f, r, 0)) {
                if len {
                    out.0 = size;
                    out.1 = name;
                } else if ang {
                    out.2 = size;
                }
            }
        }
    }
    if let Some(unc) = e
        .part("GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT")
        .and_then(|a| a.first())
        .and_then(|p| p.as_list())
    {
        for u in unc {
            if let Some(ue) = u.as_ref().and_then(|r| f.get(r)) {
                if let Some(a) = ue.part("UNCERTAINTY_MEASURE_WITH_UNIT") {
                    if let Some(v) = a.first().and_then(|p| p.as_f64()) {
                        let scale = a
                            .get(1)
                            .and_then(|p| p.as_ref())
                            .and_then(|r| unit_size(f, r, 0))
                            .map_or(out.0, |x| x.2);
                        out.3 = Some(v * scale);
                    }
                }
            }
        }
    }
    out
}

/// Finds the colour in a style tree (bounded search).
fn find_colour(f: &StepFile, id: u64, depth: u32) -> Option<[f32; 4]> {
    if depth > 10 {
        return None;
    }
    let e = f.get(id)?;
    if let Some(a) = e.part("COLOUR_RGB") {
        let c = |i: usize| a.get(i).and_then(|p| p.as_f64()).unwrap_or(0.8) as f32;
        return Some([c(1), c(2), c(3), 1.0]);
    }
    if let Some(a) = e.part("DRAUGHTING_PRE_DEFINED_COLOUR") {
        let rgb = match a.first().and_then(|p| p.as_str()).unwrap_or("") {
            "red" => [1.0, 0.0, 0.0],
            "green" => [0.0, 1.0, 0.0],
            "blue" => [0.0, 0.0, 1.0],
            "yellow" => [1.0, 1.0, 0.0],
            "magenta" => [1.0, 0.0, 1.0],
            "cyan" => [0.0, 1.0, 1.0],
            "black" => [0.0, 0.0, 0.0],
            "white" => [1.0, 1.0, 1.0],
            _ => return None,
        };
        return Some([rgb[0], rgb[1], rgb[2], 1.0]);
    }
    if e.has("CURVE_STYLE") || e.has("POINT_STYLE") {
        return None; // colours of edges and points are not face colours
    }
    for (_, args) in &e.parts {
        let mut stack: Vec<&Param> = args.iter().collect();
        while let Some(p) = stack.pop() {
            match p {
                Param::Ref(r) => {
                    if let Some(c) = find_colour(f, *r, depth + 1) {
                        return Some(c);
                    }
                }
                Param::List(l) => stack.extend(l.iter()),
                Param::Typed(_, l) => stack.extend(l.iter()),
                _ => {}
            }
        }
    }
    None
}

// ---- the whole file -------------------------------------------------------------------------

fn header_string(f: &StepFile, entry: &str, index: usize) -> String {
    let Some(a) = f.header_entry(entry) else {
        return String::new();
    };
    match a.get(index) {
        Some(Param::Str(s)) => s.clone(),
        Some(Param::List(l)) => l
            .iter()
            .filter_map(|p| p.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        _ => String::new(),
    }
}

struct Product {
    name: String,
    reps: Vec<u64>,
}

/// A representation's items and its context.
type RepItems = HashMap<u64, (Vec<u64>, u64)>;

/// One child product placed in a parent: (child, placement, instance name).
type Placement = (u64, DAffine3, Option<String>);

/// The file's product structure, gathered before any geometry is decoded.
#[derive(Default)]
struct Structure {
    /// Every shape representation's items and context.
    rep_items: RepItems,
    /// Products by PRODUCT_DEFINITION id.
    products: HashMap<u64, Product>,
    /// Representations joined by plain representation relationships (one space).
    same_space: HashMap<u64, Vec<u64>>,
    /// Relationships with a transformation: (relationship, rep1, rep2, transformation).
    transformed: Vec<(u64, u64, u64, u64)>,
    /// Assembly links: the children placed in each parent product.
    children: HashMap<u64, Vec<Placement>>,
    /// Products placed in another.
    is_child: HashSet<u64>,
    /// Representations an assembly transformation places (not orphans).
    placed_by_transform: HashSet<u64>,
}

impl Structure {
    /// `rep` and every representation in the same space as it.
    fn group(&self, rep: u64) -> Vec<u64> {
        let mut seen = vec![rep];
        let mut i = 0;
        while i < seen.len() {
            for n in self.same_space.get(&seen[i]).into_iter().flatten() {
                if !seen.contains(n) {
                    seen.push(*n);
                }
            }
            i += 1;
        }
        seen
    }

    /// The representations of product `pd`, with those in the same space.
    fn product_reps(&self, pd: u64) -> Vec<u64> {
        self.products
            .get(&pd)
            .map(|p| p.reps.iter().flat_map(|r| self.group(*r)).collect())
            .unwrap_or_default()
    }
}

/// What a PRODUCT_DEFINITION_SHAPE defines (a product definition or an assembly usage); a
/// PROPERTY_DEFINITION of a SHAPE_ASPECT (AutoCAD's loose faces) leads to the aspect's shape.
fn pds_def(f: &StepFile, pds: u64) -> Option<u64> {
    let mut id = pds;
    for _ in 0..4 {
        let e = f.get(id)?;
        if let Some(a) = e.part("PRODUCT_DEFINITION_SHAPE") {
            return a.get(2)?.as_ref();
        }
        if let Some(a) = e.part("PROPERTY_DEFINITION") {
            id = a.get(2)?.as_ref()?;
        } else if let Some(a) = e.part("SHAPE_ASPECT") {
            id = a.get(2)?.as_ref()?;
        } else {
            return None;
        }
    }
    None
}

/// The name of a PRODUCT_DEFINITION's product (its name, else its id).
fn product_name(f: &StepFile, pd: &RawEntity) -> String {
    let form = pd
        .part("PRODUCT_DEFINITION")
        .and_then(|a| a.get(2))
        .and_then(|p| p.as_ref())
        .and_then(|r| f.get(r));
    let prod = form
        .and_then(|fe| fe.parts[0].1.get(2))
        .and_then(|p| p.as_ref())
        .and_then(|r| f.get(r));
    prod.and_then(|p| p.part("PRODUCT"))
        .map(|a| {
            let id = a.first().and_then(|x| x.as_str()).unwrap_or("");
            let name = a.get(1).and_then(|x| x.as_str()).unwrap_or("");
            if name.is_empty() {
                id.to_string()
            } else {
                name.to_string()
            }
        })
        .unwrap_or_default()
}

/// Decodes a parsed STEP file into a model: the header, colours, the product structure
/// (representations, products, relationships, assemblies), then one body per geometric item
/// per placed product, then the representations no product reaches.
pub fn decode(f: &StepFile) -> Result<Model, Diagnostic> {
    let uses = RefUses::of(f);
    let bare = bare_surface_items(f, &uses);
    let seats = Seats {
        free: free_closed_edges(f, &uses),
        ..Seats::default()
    };
    let first = decode_seated(f, seats, bare.clone())?;
    if first.seats.requests.is_empty() {
        return Ok(first);
    }
    // The loop builder asked for closed edges' vertices elsewhere (`Seats`): read the file
    // again with them there, so that every face of each edge is built from where it sits.
    let mut seats = first.seats;
    seats.free.clear();
    let mut second = decode_seated(f, seats, bare)?;
    second.seats.samples.clear();
    Ok(second)
}

/// The EDGE_CURVEs that start and end at one VERTEX_POINT which nothing else in the file
/// refers to (`Seats::free`).
fn free_closed_edges(f: &StepFile, uses: &RefUses) -> HashSet<u64> {
    f.entities
        .iter()
        .filter_map(|e| {
            let a = e.part("EDGE_CURVE")?;
            let (v1, v2) = (a.get(1)?.as_ref()?, a.get(2)?.as_ref()?);
            (v1 == v2 && uses.count.get(&v1) == Some(&2)).then_some(e.id)
        })
        .collect()
}

/// [`decode`] with closed edges' vertices where `seats.requests` puts them, and `bare` the
/// surfaces that stand as faces (`bare_surface_items`).
fn decode_seated(f: &StepFile, seats: Seats, bare: HashSet<u64>) -> Result<Model, Diagnostic> {
    let mut d = Decoder {
        f,
        m: Model::default(),
        scale: 1.0,
        angle: 1.0,
        curves: HashMap::new(),
        surfaces: HashMap::new(),
        vertices: HashMap::new(),
        edges: HashMap::new(),
        faces: HashMap::new(),
        colors: HashMap::new(),
        reached_faces: HashSet::new(),
        nesting: std::cell::Cell::new(0),
        notes: Default::default(),
        bare,
        failed_loops: None,
        unbuilt: Vec::new(),
    };
    d.m.seats = seats;
    d.provenance();
    d.colours();
    let mut s = Structure {
        rep_items: d.representations(),
        products: d.products(),
        ..Structure::default()
    };
    d.relationships(&mut s);
    d.assemblies(&mut s);
    let mut geometry = Geometry::default();
    d.place_products(&s, &mut geometry);
    d.orphans(&s, &mut geometry);
    d.m.provenance.unit_name = if geometry.unit_name.is_empty() {
        "mm".into()
    } else {
        geometry.unit_name
    };
    d.m.provenance.unit_mm = d.scale;
    d.unreached_faces();
    split_unbuilt_faces(&mut d.m, std::mem::take(&mut d.unbuilt));
    for note in d.notes.take() {
        if !d.m.warnings.contains(&note) {
            d.m.warnings.push(note);
        }
    }
    Ok(d.m)
}

/// Faces on a periodic surface whose loops could not be built are split at their seam into
/// pieces the loop builder can build (`model::split`): the face closes its body instead of
/// leaving a hole. The error becomes a warning saying so; where the split fails too, the
/// error stands, with why the split did not help.
fn split_unbuilt_faces(m: &mut Model, unbuilt: Vec<(FaceId, bool, Vec<RawLoop>)>) {
    for (face, same_sense, raw) in unbuilt {
        let step_id = m.faces[face.index()].step_id;
        if !crate::model::split::on_periodic_surface(m, face) {
            continue;
        }
        let error = m.faces[face.index()].error.clone();
        let why = error
            .clone()
            .unwrap_or_else(|| "its loops do not close in (u, v)".into());
        let at = m
            .errors
            .iter()
            .position(|d| d.entity == step_id && d.entity.is_some());
        match crate::model::split::split_face(m, face, same_sense, &raw) {
            Ok(split) => {
                // The pieces' loops close: what the builder said of the whole face's is moot.
                m.warnings.retain(|w| {
                    w.entity != step_id || !w.message.starts_with("loop does not close in (u,v)")
                });
                let entity_type = match (error.is_some(), at) {
                    (true, Some(i)) => m.errors.remove(i).entity_type,
                    _ => Some("face".into()),
                };
                m.warnings.push(Diagnostic {
                    entity: step_id,
                    entity_type,
                    message: format!(
                        "{why}; split at {}, each meshed as a face",
                        split.describe()
                    ),
                });
            }
            // A face whose loops only failed to close keeps them (the mesher meshes it
            // leniently); one whose loops failed keeps its error, with the split's.
            Err(e) if error.is_some() => {
                let message = format!("{why}; splitting it at its seam: {e}");
                if let Some(i) = at {
                    m.errors[i].message = message.clone();
                }
                m.faces[face.index()].error = Some(message);
            }
            Err(_) => {}
        }
    }
}

/// What placing products builds up: the parts made of each geometric item, the
/// representations used, the length unit's name.
#[derive(Default)]
struct Geometry {
    part_of_item: HashMap<u64, Vec<PartId>>,
    used_reps: HashSet<u64>,
    unit_name: String,
}

impl Decoder<'_> {
    /// The header's schema and systems, and the count of face entities.
    fn provenance(&mut self) {
        let f = self.f;
        self.m.provenance.format = "step".into();
        self.m.provenance.schema = header_string(f, "FILE_SCHEMA", 0);
        self.m.provenance.originating_system = header_string(f, "FILE_NAME", 5);
        self.m.provenance.preprocessor = header_string(f, "FILE_NAME", 4);
        self.m.provenance.faces_in_file = f
            .entities
            .iter()
            .filter(|e| FACE_TYPES.iter().any(|t| e.has(t)))
            .count()
            + self.bare.len();
    }

    /// Colours: STYLED_ITEM (and OVER_RIDING_STYLED_ITEM) -> item.
    fn colours(&mut self) {
        let f = self.f;
        for e in &f.entities {
            if let Some(a) = e
                .part("STYLED_ITEM")
                .or_else(|| e.part("OVER_RIDING_STYLED_ITEM"))
            {
                if let (Some(styles), Some(Param::Ref(item))) = (a.get(1), a.get(2)) {
                    let mut colour = None;
                    for s in styles.as_list().unwrap_or(&[]) {
                        if let Some(r) = s.as_ref() {
                            colour = find_colour(f, r, 0);
                            if colour.is_some() {
                                break;
                            }
                        }
                    }
                    if let Some(c) = colour {
                        self.colors.entry(*item).or_insert(c);
                    }
                }
            }
        }
    }

    /// Representations: items and context.
    fn representations(&self) -> RepItems {
        let mut rep_items = RepItems::new();
        for e in &self.f.entities {
            let rep = e
                .parts
                .iter()
                .find(|(n, _)| n.ends_with("SHAPE_REPRESENTATION") || n == "REPRESENTATION");
            if let Some((_, a)) = rep {
                if e.has("DEFINITIONAL_REPRESENTATION") {
                    continue;
                }
                let args = e.part("REPRESENTATION").unwrap_or(a);
                let items: Vec<u64> = args
                    .get(1)
                    .and_then(|p| p.as_list())
                    .map(|l| l.iter().filter_map(|p| p.as_ref()).collect())
                    .unwrap_or_default();
                let ctx = args.get(2).and_then(|p| p.as_ref()).unwrap_or(0);
                rep_items.insert(e.id, (items, ctx));
            }
        }
        rep_items
    }

    /// Products: PRODUCT_DEFINITION -> name; SHAPE_DEFINITION_REPRESENTATION -> reps.
    fn products(&self) -> HashMap<u64, Product> {
        let f = self.f;
        let mut products: HashMap<u64, Product> = HashMap::new();
        for e in &f.entities {
            if e.has("PRODUCT_DEFINITION") {
                let name = product_name(f, e);
                products.insert(e.id, Product { name, reps: vec![] });
            }
        }
        // Representations of the product's own shape come before those of its shape aspects,
        // so that a face in both (AutoCAD writes each face again per aspect) is placed once.
        let mut aspect_reps: Vec<(u64, u64)> = Vec::new();
        for e in &f.entities {
            if let Some(a) = e.part("SHAPE_DEFINITION_REPRESENTATION") {
                let (Some(pds), Some(rep)) = (
                    a.first().and_then(|p| p.as_ref()),
                    a.get(1).and_then(|p| p.as_ref()),
                ) else {
                    continue;
                };
                let direct = f
                    .get(pds)
                    .is_some_and(|x| x.has("PRODUCT_DEFINITION_SHAPE"));
                if let Some(def) = pds_def(f, pds) {
                    if direct {
                        if let Some(p) = products.get_mut(&def) {
                            p.reps.push(rep);
                        }
                    } else {
                        aspect_reps.push((def, rep));
                    }
                }
            }
        }
        for (def, rep) in aspect_reps {
            if let Some(p) = products.get_mut(&def) {
                p.reps.push(rep);
            }
        }
        products
    }

    /// Plain SHAPE_REPRESENTATION_RELATIONSHIPs join representations of one product; those
    /// with a transformation are kept for the assembly links.
    fn relationships(&self, s: &mut Structure) {
        for e in &self.f.entities {
            if let Some(a) = e
                .part("REPRESENTATION_RELATIONSHIP")
                .or_else(|| e.part("SHAPE_REPRESENTATION_RELATIONSHIP"))
            {
                let (Some(r1), Some(r2)) = (
                    a.get(2).and_then(|p| p.as_ref()),
                    a.get(3).and_then(|p| p.as_ref()),
                ) else {
                    continue;
                };
                if let Some(t) = e
                    .part("REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION")
                    .and_then(|t| t.first())
                    .and_then(|p| p.as_ref())
                {
                    s.transformed.push((e.id, r1, r2, t));
                } else {
                    s.same_space.entry(r1).or_default().push(r2);
                    s.same_space.entry(r2).or_default().push(r1);
                }
            }
        }
    }

    /// Assembly links: child product definitions placed in parent ones.
    fn assemblies(&mut self, s: &mut Structure) {
        let f = self.f;
        // Links that give the assembly as rep_1 and the component as rep_2 (the first, and
        // how many): said once per file.
        let mut swapped: Option<(&RawEntity, usize)> = None;
        for e in &f.entities {
            let Some(a) = e.part("CONTEXT_DEPENDENT_SHAPE_REPRESENTATION") else {
                continue;
            };
            let (Some(rel), Some(pds)) = (
                a.first().and_then(|p| p.as_ref()),
                a.get(1).and_then(|p| p.as_ref()),
            ) else {
                continue;
            };
            let Some(nauo) = pds_def(f, pds).and_then(|n| f.get(n)) else {
                continue;
            };
            let Some(na) = nauo
                .part("NEXT_ASSEMBLY_USAGE_OCCURRENCE")
                .or_else(|| nauo.part("PRODUCT_DEFINITION_USAGE"))
            else {
                continue;
            };
            let (Some(parent), Some(child)) = (
                na.get(3).and_then(|p| p.as_ref()),
                na.get(4).and_then(|p| p.as_ref()),
            ) else {
                continue;
            };
            // The occurrence's name (else its id), as CAD systems show instances.
            let instance = [na.get(1), na.first()]
                .into_iter()
                .flatten()
                .filter_map(|p| p.as_str())
                .find(|s| !s.is_empty())
                .map(str::to_string);
            let Some(&(_, r1, r2, t)) = s.transformed.iter().find(|x| x.0 == rel) else {
                self.m.warnings.push(diag(
                    e,
                    "assembly link without a transformation: placed at the origin",
                ));
                s.children
                    .entry(parent)
                    .or_default()
                    .push((child, DAffine3::IDENTITY, instance));
                s.is_child.insert(child);
                continue;
            };
            let child_reps = s.product_reps(child);
            let (child_rep, parent_rep) = if child_reps.contains(&r2) && !child_reps.contains(&r1) {
                let first = swapped.map_or(e, |(first, _)| first);
                swapped = Some((first, swapped.map_or(1, |(_, n)| n + 1)));
                (r2, r1)
            } else {
                (r1, r2)
            };
            s.placed_by_transform.insert(child_rep);
            let xf = match transform_of(self, &s.rep_items, t, child_rep, parent_rep) {
                Ok(x) => x,
                Err(diag) => {
                    self.m.warnings.push(diag);
                    DAffine3::IDENTITY
                }
            };
            s.children
                .entry(parent)
                .or_default()
                .push((child, xf, instance));
            s.is_child.insert(child);
        }
        if let Some((first, n)) = swapped {
            self.m.warnings.push(diag(
                first,
                format!(
                    "{n} assembly links give the assembly's representation as rep_1 and the component's as \
                     rep_2 (the recommended practice has them the other way round): each is placed \
                     by the representation that belongs to its component (a reader that takes \
                     rep_1 for the component places none of them)"
                ),
            ));
        }
    }

    /// Walks from the root products, making one body per geometric item per placed product.
    fn place_products(&mut self, s: &Structure, g: &mut Geometry) {
        let mut roots: Vec<u64> = s
            .products
            .keys()
            .copied()
            .filter(|p| !s.is_child.contains(p))
            .collect();
        roots.sort();
        // (product, world placement, depth, usage name, parent occurrence, local transform)
        type Visit = (u64, DAffine3, u32, Option<String>, Option<usize>, DAffine3);
        let mut stack: Vec<Visit> = roots
            .iter()
            .rev()
            .map(|r| (*r, DAffine3::IDENTITY, 0, None, None, DAffine3::IDENTITY))
            .collect();
        while let Some((pd, xf, depth, instance, parent, local)) = stack.pop() {
            if depth > 32 {
                self.m.warnings.push(Diagnostic {
                    entity: Some(pd),
                    entity_type: Some("PRODUCT_DEFINITION".into()),
                    message: "assembly nests too deeply (a cycle?)".into(),
                });
                continue;
            }
            let name = s
                .products
                .get(&pd)
                .map(|p| p.name.clone())
                .unwrap_or_default();
            let occurrence = self.m.occurrences.len();
            self.m.occurrences.push(crate::model::Occurrence {
                name: name.clone(),
                instance: instance.clone(),
                parent,
                transform: local,
            });
            let mut reps_ordered: Vec<u64> = Vec::new();
            for r in s.product_reps(pd) {
                if !reps_ordered.contains(&r) {
                    reps_ordered.push(r);
                }
            }
            // One body per part per placement, however many representations reach the part,
            // and none for a part whose faces this placement already has.
            let mut placed: Vec<PartId> = Vec::new();
            let mut placed_faces: HashSet<FaceId> = HashSet::new();
            for rep in reps_ordered {
                g.used_reps.insert(rep);
                let parts = make_parts(
                    self,
                    &s.rep_items,
                    rep,
                    &mut g.part_of_item,
                    &name,
                    &mut g.unit_name,
                );
                for p in parts {
                    let faces: Vec<FaceId> = self.m.part_faces(p).collect();
                    if placed.contains(&p)
                        || (!faces.is_empty() && faces.iter().all(|f| placed_faces.contains(f)))
                    {
                        continue;
                    }
                    placed.push(p);
                    placed_faces.extend(faces);
                    self.m.bodies.push(Body {
                        name: self.m.parts[p.index()].name.clone(),
                        instance: instance.clone(),
                        part: p,
                        placement: xf,
                        occurrence: Some(occurrence),
                    });
                }
            }
            let mut kids = s.children.get(&pd).cloned().unwrap_or_default();
            kids.reverse();
            for (c, t, inst) in kids {
                stack.push((c, xf * t, depth + 1, inst, Some(occurrence), t));
            }
        }
    }

    /// Shape representations no product reaches: still meshed, at the origin, with a warning.
    fn orphans(&mut self, s: &Structure, g: &mut Geometry) {
        let mut orphan_reps: Vec<u64> = s
            .rep_items
            .keys()
            .copied()
            .filter(|r| !g.used_reps.contains(r) && !s.placed_by_transform.contains(r))
            .collect();
        orphan_reps.sort();
        for rep in orphan_reps {
            let before = self.m.bodies.len();
            let parts = make_parts(
                self,
                &s.rep_items,
                rep,
                &mut g.part_of_item,
                "",
                &mut g.unit_name,
            );
            let fresh: Vec<PartId> = parts
                .into_iter()
                .filter(|p| self.m.bodies.iter().all(|b| b.part != *p))
                .collect();
            for p in fresh {
                self.m.bodies.push(Body {
                    name: self.m.parts[p.index()].name.clone(),
                    instance: None,
                    part: p,
                    placement: DAffine3::IDENTITY,
                    occurrence: None,
                });
            }
            if self.m.bodies.len() > before {
                self.m.warnings.push(Diagnostic {
                    entity: Some(rep),
                    entity_type: Some("SHAPE_REPRESENTATION".into()),
                    message: "geometry not attached to any product: placed at the origin".into(),
                });
            }
        }
    }

    /// Face entities no shape reaches: counted in a warning (never silently dropped).
    fn unreached_faces(&mut self) {
        let unreached = self
            .f
            .entities
            .iter()
            .filter(|e| FACE_TYPES.iter().any(|t| e.has(t)) && !self.reached_faces.contains(&e.id))
            .count();
        if unreached > 0 {
            self.m.warnings.push(Diagnostic {
                entity: None,
                entity_type: None,
                message: format!("{unreached} face entities of the file belong to no shape representation and are not in the model"),
            });
        }
    }
}

/// The placement (child rep coordinates -> parent rep coordinates) of an
/// ITEM_DEFINED_TRANSFORMATION, in mm.
fn transform_of(
    d: &mut Decoder,
    reps: &RepItems,
    t: u64,
    child_rep: u64,
    parent_rep: u64,
) -> R<DAffine3> {
    let te = d.ent(t)?;
    let a = d.args(te, "ITEM_DEFINED_TRANSFORMATION")?;
    let (i1, i2) = (d.rf(te, a, 2)?, d.rf(te, a, 3)?);
    let in_rep = |rep: u64, item: u64| {
        reps.get(&rep)
            .is_some_and(|(items, _)| items.contains(&item))
    };
    // item 1 belongs to rep 1 by the standard; some writers swap them.
    let (from, to) = if in_rep(parent_rep, i1) && !in_rep(parent_rep, i2) {
        (i2, i1)
    } else {
        (i1, i2)
    };
    let scale_of = |rep: u64| {
        reps.get(&rep)
            .map_or(1.0, |(_, ctx)| context_units(d.f, *ctx).0)
    };
    let old = d.scale;
    d.scale = scale_of(child_rep);
    let f1 = d.frame(from, true);
    d.scale = scale_of(parent_rep);
    let f2 = d.frame(to, true);
    d.scale = old;
    Ok(f2?.affine() * f1?.affine().inverse())
}

/// Parts (one per geometric item) of a representation, made once per item.
fn make_parts(
    d: &mut Decoder,
    reps: &RepItems,
    rep: u64,
    part_of_item: &mut HashMap<u64, Vec<PartId>>,
    product: &str,
    unit_name: &mut String,
) -> Vec<PartId> {
    let Some((items, ctx)) = reps.get(&rep) else {
        return vec![];
    };
    let (scale, uname, angle, tol) = context_units(d.f, *ctx);
    let mut out = Vec::new();
    let mut geometric: Vec<u64> = Vec::new();
    for &it in items {
        if let Some(p) = part_of_item.get(&it) {
            out.extend(p.iter().copied());
            continue;
        }
        geometric.push(it);
    }
    if geometric.is_empty() {
        return out;
    }
    if scale != d.scale || angle != d.angle {
        // Geometry caches hold values in the previous unit.
        d.curves.clear();
        d.surfaces.clear();
        d.vertices.clear();
        d.edges.clear();
        d.faces.clear();
        d.scale = scale;
        d.angle = angle;
    }
    if let Some(t) = tol {
        d.m.tolerance = d.m.tolerance.max(t);
    }
    let mut made = 0usize;
    for it in geometric {
        match d.item_shells(it) {
            Ok(Some(shells)) => {
                let name = match (product.is_empty(), made) {
                    (true, _) => {
                        d.f.get(it)
                            .and_then(|e| e.parts[0].1.first())
                            .and_then(|p| p.as_str())
                            .unwrap_or("")
                            .to_string()
                    }
                    (false, 0) => product.to_string(),
                    (false, k) => format!("{product} ({})", k + 1),
                };
                // Colour of a whole solid/shell applies to faces without their own.
                if let Some(c) = d.colors.get(&it).copied() {
                    for s in &shells {
                        for fi in d.m.shells[s.index()].faces.clone() {
                            d.m.faces[fi.index()].color.get_or_insert(c);
                        }
                    }
                }
                d.m.parts.push(Part {
                    name,
                    shells,
                    step_id: Some(it),
                });
                let pid = PartId(d.m.parts.len() as u32 - 1);
                part_of_item.insert(it, vec![pid]);
                out.push(pid);
                made += 1;
                if unit_name.is_empty() {
                    *unit_name = uname.clone();
                }
            }
            Ok(None) => {}
            Err(diag) => d.m.errors.push(diag),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use crate::model::FaceId;
    use glam::DVec3;

    /// A planar face bounded by one closed edge on `curve` (entity #10) through vertex #20, in
    /// a representation with millimetre units.
    fn one_face_file(curve: &str, points: &[DVec3], vertex: DVec3) -> String {
        let mut d = String::new();
        for (i, p) in points.iter().enumerate() {
            d += &format!(
                "#{}=CARTESIAN_POINT('',({:.17e},{:.17e},{:.17e}));\n",
                100 + i,
                p.x,
                p.y,
                p.z
            );
        }
        d += &format!("#10={curve};\n");
        d += &format!(
            "#21=CARTESIAN_POINT('',({:.17e},{:.17e},{:.17e}));\n#20=VERTEX_POINT('',#21);\n",
            vertex.x, vertex.y, vertex.z
        );
        d += "#30=EDGE_CURVE('',#20,#20,#10,.T.);\n#31=ORIENTED_EDGE('',*,*,#30,.T.);\n#32=EDGE_LOOP('',(#31));\n\
              #33=FACE_OUTER_BOUND('',#32,.T.);\n#40=CARTESIAN_POINT('',(0.,0.,0.));\n#41=DIRECTION('',(0.,0.,1.));\n\
              #42=DIRECTION('',(1.,0.,0.));\n#43=AXIS2_PLACEMENT_3D('',#40,#41,#42);\n#44=PLANE('',#43);\n\
              #45=ADVANCED_FACE('',(#33),#44,.T.);\n#46=OPEN_SHELL('',(#45));\n#47=SHELL_BASED_SURFACE_MODEL('',(#46));\n\
              #50=( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );\n\
              #51=( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNIT_ASSIGNED_CONTEXT((#50)) REPRESENTATION_CONTEXT('','') );\n\
              #52=MANIFOLD_SURFACE_SHAPE_REPRESENTATION('',(#47),#51);\n";
        format!(
            "ISO-10303-21;\nHEADER;\nFILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n{d}ENDSEC;\nEND-ISO-10303-21;\n"
        )
    }

    /// A closed polyline square (range 0 to 4, its closure at the origin): an edge's end at
    /// the closure is 0 or 4 as its sense says, so each edge covers its own half (stress 1:15:
    /// read as the other half, over another edge of its face).
    #[test]
    fn edges_ending_at_a_closure_take_the_end_their_sense_says() {
        use super::edge_params;
        let c = crate::geom::Curve::Polyline(vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::Y,
            DVec3::ZERO,
        ]);
        let (o, far) = (DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0));
        assert_eq!(edge_params(&c, o, far, false, true), (0.0, 2.0));
        assert_eq!(edge_params(&c, far, o, false, true), (2.0, 4.0));
        assert_eq!(edge_params(&c, o, far, false, false), (4.0, 2.0));
        assert_eq!(edge_params(&c, far, o, false, false), (2.0, 0.0));
    }

    fn refs(n: usize) -> String {
        (0..n)
            .map(|i| format!("#{}", 100 + i))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// A full circle as a rational quadratic B-spline (complex instance, nine points): the
    /// face it bounds is a disc of area pi r^2, which only holds if the weights are read.
    #[test]
    fn rational_bspline_edge_bounds_a_disc() {
        let r = 10.0;
        let pts: Vec<DVec3> = [
            (1., 0.),
            (1., 1.),
            (0., 1.),
            (-1., 1.),
            (-1., 0.),
            (-1., -1.),
            (0., -1.),
            (1., -1.),
            (1., 0.),
        ]
        .iter()
        .map(|&(x, y)| DVec3::new(x * r, y * r, 0.0))
        .collect();
        let w = std::f64::consts::FRAC_1_SQRT_2;
        let weights = (0..9)
            .map(|i| {
                if i % 2 == 1 {
                    format!("{w:.17}")
                } else {
                    "1.".into()
                }
            })
            .collect::<Vec<_>>()
            .join(",");
        let curve = format!(
            "( BOUNDED_CURVE() B_SPLINE_CURVE(2,({}),.CIRCULAR_ARC.,.T.,.F.) B_SPLINE_CURVE_WITH_KNOTS((3,2,2,2,3),(0.,0.25,0.5,0.75,1.),.UNSPECIFIED.) CURVE() GEOMETRIC_REPRESENTATION_ITEM() RATIONAL_B_SPLINE_CURVE(({weights})) REPRESENTATION_ITEM('') )",
            refs(9)
        );
        let m =
            crate::io::step::read(one_face_file(&curve, &pts, DVec3::new(r, 0.0, 0.0)).as_bytes())
                .unwrap();
        assert!(m.check().is_empty(), "{:?}", m.check());
        let area = m.approximate_area(FaceId(0), 400);
        let exact = std::f64::consts::PI * r * r;
        assert!((area - exact).abs() < 5e-3 * exact, "{area} vs {exact}");
    }

    /// An unclamped ("periodic") uniform cubic B-spline with a wrapped control net: valid only
    /// on [t_3, t_11]; its face's area equals the area enclosed by the curve itself.
    #[test]
    fn unclamped_bspline_edge_bounds_its_enclosed_area() {
        let base: Vec<DVec3> = (0..8)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 8.0;
                DVec3::new(12.0 * a.cos(), 8.0 * a.sin(), 0.0)
            })
            .collect();
        let pts: Vec<DVec3> = (0..11).map(|i| base[i % 8]).collect();
        let knots = (0..15)
            .map(|i| format!("{i}."))
            .collect::<Vec<_>>()
            .join(",");
        let mults = vec!["1"; 15].join(",");
        let curve = format!(
            "B_SPLINE_CURVE_WITH_KNOTS('',3,({}),.UNSPECIFIED.,.T.,.F.,({mults}),({knots}),.UNSPECIFIED.)",
            refs(11)
        );
        let start = (pts[0] + 4.0 * pts[1] + pts[2]) / 6.0;
        let m = crate::io::step::read(one_face_file(&curve, &pts, start).as_bytes()).unwrap();
        assert!(m.check().is_empty(), "{:?}", m.check());
        let e = &m.edges[0];
        assert_eq!(
            (e.t_start, e.t_end),
            (3.0, 11.0),
            "the valid span of the unclamped knots"
        );
        let c = &m.curves[e.curve.index()];
        let n = 4000;
        let poly: Vec<DVec3> = (0..n)
            .map(|i| c.point(3.0 + 8.0 * i as f64 / n as f64))
            .collect();
        let enclosed: f64 = (0..n)
            .map(|i| poly[i].truncate().perp_dot(poly[(i + 1) % n].truncate()))
            .sum::<f64>()
            / 2.0;
        let area = m.approximate_area(FaceId(0), 400);
        assert!(
            (area - enclosed).abs() < 5e-3 * enclosed,
            "{area} vs {enclosed}"
        );
    }

    /// Units: the same disc in a file whose unit is the inch is 25.4 times larger.
    #[test]
    fn conversion_based_units_scale_geometry() {
        let pts = vec![DVec3::ZERO];
        let text = one_face_file("CIRCLE('',#43,2.)", &pts, DVec3::new(2.0, 0.0, 0.0)).replace(
            "#50=( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );",
            "#50=( CONVERSION_BASED_UNIT('INCH',#53) LENGTH_UNIT() NAMED_UNIT(#55) );\n#53=LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#54);\n#54=( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );\n#55=DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);",
        );
        let m = crate::io::step::read(text.as_bytes()).unwrap();
        assert!((m.vertices[0].point.x - 50.8).abs() < 1e-9);
        assert_eq!(m.provenance.unit_name, "inch");
        let area = m.approximate_area(FaceId(0), 400);
        let exact = std::f64::consts::PI * 50.8 * 50.8;
        assert!((area - exact).abs() < 5e-3 * exact);
    }

    /// Reference cycles (a curve trimmed from itself, a shell oriented from itself) end in an
    /// error naming the entity, not a stack overflow (found by tests/mutation_smoke.rs).
    #[test]
    fn reference_cycles_are_errors() {
        let text = one_face_file(
            "TRIMMED_CURVE('',#10,(PARAMETER_VALUE(0.)),(PARAMETER_VALUE(1.)),.T.,.PARAMETER.)",
            &[DVec3::ZERO],
            DVec3::new(2.0, 0.0, 0.0),
        );
        let m = crate::io::step::read(text.as_bytes()).unwrap();
        assert!(
            m.errors
                .iter()
                .any(|e| e.to_string().contains("nest too deeply")),
            "{:?}",
            m.errors
        );
        let text = one_face_file(
            "CIRCLE('',#43,2.)",
            &[DVec3::ZERO],
            DVec3::new(2.0, 0.0, 0.0),
        )
        .replace(
            "#46=OPEN_SHELL('',(#45));",
            "#46=ORIENTED_CLOSED_SHELL('',*,#46,.F.);",
        );
        let m = crate::io::step::read(text.as_bytes()).unwrap();
        assert!(
            m.errors
                .iter()
                .any(|e| e.to_string().contains("nest too deeply")),
            "{:?}",
            m.errors
        );
    }

    /// A dangling reference in a face names the face and the missing entity.
    #[test]
    fn dangling_reference_fails_the_face_with_its_id() {
        let text = one_face_file(
            "CIRCLE('',#43,2.)",
            &[DVec3::ZERO],
            DVec3::new(2.0, 0.0, 0.0),
        )
        .replace(
            "#45=ADVANCED_FACE('',(#33),#44,.T.);",
            "#45=ADVANCED_FACE('',(#33),#999,.T.);",
        );
        let m = crate::io::step::read(text.as_bytes()).unwrap();
        assert_eq!(m.faces.len(), 1, "kept, not dropped");
        let e = m.errors[0].to_string();
        assert!(
            e.contains("#45") && e.contains("#999") && e.contains("dangling"),
            "{e}"
        );
    }
}
