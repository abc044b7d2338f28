//! IGES curves and surfaces into [`Curve`]s and [`Surface`]s (IGES 5.3, chapter 4), with the
//! directory entry's transformation (entity 124, chained) and the file's unit applied.
//!
//! Contract: every entity is read in its definition space and moved by its own transformation
//! chain, then scaled to millimetres (model space) or left as it is (parameter space: a
//! trimming curve in a surface's (u, v), entity 142's B). Polynomial splines (112, 114) become
//! B-splines of the same degree with the break points as knots of full multiplicity (exact).
//! A transformation that is not a similarity moves only B-splines, polylines and lines
//! (anything else is an error naming the entity). Each surface says how IGES parameter-space
//! curves on it map to its own (u, v) ([`UvMap`]): directly for B-spline and spline surfaces,
//! affinely for the tabulated cylinder, not at all where this reader's parametrisation differs
//! from the writer's (planes, revolutions, the analytic 190-198), whose model-space curves are
//! used instead.

use super::parse::{Entity, IgesFile, Param};
use crate::geom::curve::CompositeSegment;
use crate::geom::surface::BSplineFace;
use crate::geom::{Curve, Frame, NurbsCurve, NurbsSurface, Surface};
use glam::{DAffine3, DMat3, DVec2, DVec3};
use std::f64::consts::TAU;

/// Where an entity's coordinates live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    /// Model space: transformed, then scaled to millimetres.
    Model,
    /// A surface's parameter space (z dropped, no unit).
    Parameter,
}

/// One piece of a boundary: `curve` from `t0` to `t1`.
#[derive(Debug, Clone)]
pub struct Piece {
    /// Its curve.
    pub curve: Curve,
    /// Where it starts.
    pub t0: f64,
    /// Where it ends (may be below `t0`).
    pub t1: f64,
}

/// How a trimming curve given in an IGES surface's parameter space maps to the (u, v) of the
/// [`Surface`] this reader made of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UvMap {
    /// The same (u, v).
    Direct,
    /// (u, v) = offset + scale * (u_iges, v_iges).
    Affine {
        /// Per-axis scale.
        scale: DVec2,
        /// Offset.
        offset: DVec2,
    },
    /// Not known: use the model-space curve.
    Unknown,
}

/// A surface as read, with what a face on it needs.
#[derive(Debug)]
pub struct SurfaceDef {
    /// The surface.
    pub surface: Surface,
    /// How IGES parameter-space curves map onto it.
    pub uv: UvMap,
    /// The (u, v) rectangle the entity itself bounds, when it is not the surface's natural
    /// range (a partial revolution, a tabulated cylinder's [0, 1] in v).
    pub bounds: Option<[(f64, f64); 2]>,
}

/// Nesting beyond this is a reference cycle or a broken file.
const MAX_DEPTH: u32 = 24;

/// Reads geometry from one parsed file.
pub struct Geometry<'f> {
    /// The file.
    pub file: &'f IgesFile,
    /// Millimetres per model unit.
    pub unit: f64,
}

/// The parameters of an entity, read by index with the entity named in every error.
pub struct Params<'e> {
    e: &'e Entity,
}

impl<'e> Params<'e> {
    /// The parameters of `e`.
    pub fn of(e: &'e Entity) -> Self {
        Params { e }
    }

    fn get(&self, i: usize) -> Option<&Param> {
        self.e.params.get(i)
    }

    /// Parameter `i` as a real; `default` when empty.
    pub fn real_or(&self, i: usize, default: f64) -> Result<f64, String> {
        match self.get(i) {
            None | Some(Param::Default) => Ok(default),
            Some(p) => p
                .real()
                .filter(|r| r.is_finite())
                .ok_or_else(|| format!("parameter {} is not a number", i + 1)),
        }
    }

    /// Parameter `i` as a real, required.
    pub fn real(&self, i: usize) -> Result<f64, String> {
        match self.get(i) {
            None => Err(format!(
                "parameter {} is missing ({} given)",
                i + 1,
                self.e.params.len()
            )),
            _ => self.real_or(i, 0.0),
        }
    }

    /// Parameter `i` as an integer; `default` when empty.
    pub fn int_or(&self, i: usize, default: i64) -> Result<i64, String> {
        match self.get(i) {
            None | Some(Param::Default) => Ok(default),
            Some(Param::Int(n)) => Ok(*n),
            // Some writers put integers as reals ("3.").
            Some(Param::Real(r)) if r.fract() == 0.0 && r.abs() < 1e15 => Ok(*r as i64),
            Some(_) => Err(format!("parameter {} is not an integer", i + 1)),
        }
    }

    /// Parameter `i` as an integer, required.
    pub fn int(&self, i: usize) -> Result<i64, String> {
        match self.get(i) {
            None => Err(format!(
                "parameter {} is missing ({} given)",
                i + 1,
                self.e.params.len()
            )),
            _ => self.int_or(i, 0),
        }
    }

    /// A count at `i`: an integer in `0..=limit`.
    pub fn count(&self, i: usize, limit: usize) -> Result<usize, String> {
        let n = self.int(i)?;
        usize::try_from(n)
            .ok()
            .filter(|n| *n <= limit)
            .ok_or_else(|| format!("parameter {} is not a count: {n}", i + 1))
    }

    /// Parameter `i` as a string (empty when defaulted).
    pub fn string(&self, i: usize) -> String {
        match self.get(i) {
            Some(Param::Str(s)) => s.clone(),
            _ => String::new(),
        }
    }

    /// Three reals from `i`.
    pub fn vec3(&self, i: usize) -> Result<DVec3, String> {
        Ok(DVec3::new(
            self.real(i)?,
            self.real(i + 1)?,
            self.real(i + 2)?,
        ))
    }

    /// How many parameters there are.
    pub fn len(&self) -> usize {
        self.e.params.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.e.params.is_empty()
    }
}

/// The entity type's name, for messages.
pub fn type_name(kind: u32) -> &'static str {
    match kind {
        100 => "circular arc",
        102 => "composite curve",
        104 => "conic arc",
        106 => "copious data",
        108 => "plane",
        110 => "line",
        112 => "parametric spline curve",
        114 => "parametric spline surface",
        116 => "point",
        118 => "ruled surface",
        120 => "surface of revolution",
        122 => "tabulated cylinder",
        123 => "direction",
        124 => "transformation matrix",
        126 => "rational B-spline curve",
        128 => "rational B-spline surface",
        130 => "offset curve",
        140 => "offset surface",
        141 => "boundary",
        142 => "curve on a parametric surface",
        143 => "bounded surface",
        144 => "trimmed surface",
        186 => "manifold solid B-rep object",
        190 => "plane surface",
        192 => "right circular cylindrical surface",
        194 => "right circular conical surface",
        196 => "spherical surface",
        198 => "toroidal surface",
        308 => "subfigure definition",
        314 => "colour definition",
        402 => "associativity instance",
        406 => "property",
        408 => "singular subfigure instance",
        502 => "vertex list",
        504 => "edge list",
        508 => "loop",
        510 => "face",
        514 => "shell",
        _ => "entity",
    }
}

/// `message` about entity `e`, as the reader reports it.
pub fn about(e: &Entity, message: impl std::fmt::Display) -> String {
    format!(
        "entity {} ({} {}): {message}",
        e.de,
        e.kind,
        type_name(e.kind)
    )
}

impl<'f> Geometry<'f> {
    /// The entity a pointer names, or an error saying which pointer of which entity failed.
    pub fn entity(&self, from: &Entity, de: i64) -> Result<&'f Entity, String> {
        self.file
            .entity(de.abs())
            .ok_or_else(|| about(from, format!("points to {de}, which is no entity")))
    }

    /// The transformation of entity `e` in its own units: its matrix (124) and the matrices
    /// that one refers to, applied in turn.
    pub fn own_transform(&self, e: &Entity) -> Result<DAffine3, String> {
        let mut total = DAffine3::IDENTITY;
        let mut next = e.transform;
        for _ in 0..MAX_DEPTH {
            if next == 0 {
                return Ok(total);
            }
            let m = self.entity(e, next as i64)?;
            if m.kind != 124 {
                return Err(about(
                    e,
                    format!(
                        "its transformation points to entity {next}, a {} ({})",
                        m.kind,
                        type_name(m.kind)
                    ),
                ));
            }
            let p = Params::of(m);
            let r = |i: usize| p.real(i).map_err(|x| about(m, x));
            let mat = DMat3::from_cols(
                DVec3::new(r(0)?, r(4)?, r(8)?),
                DVec3::new(r(1)?, r(5)?, r(9)?),
                DVec3::new(r(2)?, r(6)?, r(10)?),
            );
            let t = DVec3::new(r(3)?, r(7)?, r(11)?);
            // This matrix first, then the one it refers to.
            total = DAffine3::from_mat3_translation(mat, t) * total;
            next = m.transform;
        }
        Err(about(
            e,
            "its transformations refer to each other in a cycle",
        ))
    }

    /// The map from entity `e`'s definition space to model space (mm), or to its surface's
    /// parameter space.
    pub fn placement(&self, e: &Entity, space: Space) -> Result<DAffine3, String> {
        let t = self.own_transform(e)?;
        Ok(match space {
            Space::Model => DAffine3::from_scale(DVec3::splat(self.unit)) * t,
            Space::Parameter => t,
        })
    }

    /// The map that applies entity `e`'s own transformation to geometry already in `space`
    /// (its members, read in model space: the unit taken off, the matrix applied, put back).
    pub fn members_placement(&self, e: &Entity, space: Space) -> Result<DAffine3, String> {
        let t = self.own_transform(e)?;
        Ok(match space {
            Space::Model => {
                let u = DAffine3::from_scale(DVec3::splat(self.unit));
                u * t * u.inverse()
            }
            Space::Parameter => t,
        })
    }

    /// A point entity (116), in model space.
    pub fn point(&self, from: &Entity, de: i64) -> Result<DVec3, String> {
        let e = self.entity(from, de)?;
        if e.kind != 116 {
            return Err(about(from, format!("entity {de} is not a point (116)")));
        }
        let p = Params::of(e).vec3(0).map_err(|m| about(e, m))?;
        Ok(self.placement(e, Space::Model)?.transform_point3(p))
    }

    /// A direction entity (123), in model space, unit length.
    pub fn direction(&self, from: &Entity, de: i64) -> Result<DVec3, String> {
        let e = self.entity(from, de)?;
        if e.kind != 123 {
            return Err(about(from, format!("entity {de} is not a direction (123)")));
        }
        let d = Params::of(e).vec3(0).map_err(|m| about(e, m))?;
        let d = self.own_transform(e)?.transform_vector3(d);
        if !(d.length() > 0.0) {
            return Err(about(e, "the direction has no length"));
        }
        Ok(d.normalize())
    }

    /// A curve entity as pieces head to tail (a composite curve's members in order).
    pub fn pieces(&self, de: i64, space: Space, depth: u32) -> Result<Vec<Piece>, String> {
        let e = self
            .file
            .entity(de)
            .ok_or_else(|| format!("a curve pointer {de} names no entity"))?;
        if depth > MAX_DEPTH {
            return Err(about(e, "curves nest too deeply (a reference cycle?)"));
        }
        if e.kind == 102 {
            // The members are in model space already: only this entity's own transformation.
            let place = self.members_placement(e, space)?;
            let p = Params::of(e);
            let n = p.count(0, p.len()).map_err(|m| about(e, m))?;
            let mut out = Vec::new();
            for i in 0..n {
                let member = p.int(1 + i).map_err(|m| about(e, m))?;
                for mut piece in self.pieces(member, space, depth + 1)? {
                    piece.curve = moved_curve(piece.curve, &place).map_err(|m| about(e, m))?;
                    out.push(piece);
                }
            }
            if out.is_empty() {
                return Err(about(e, "the composite curve has no members"));
            }
            return Ok(out);
        }
        let (curve, t0, t1) = self.simple_curve(e, space).map_err(|m| about(e, m))?;
        let curve = moved_curve(curve, &self.placement(e, space)?).map_err(|m| about(e, m))?;
        Ok(vec![Piece { curve, t0, t1 }])
    }

    /// One curve for the whole entity (a composite curve as a [`Curve::Composite`] over
    /// [0, n]), with its range.
    pub fn curve(&self, de: i64, space: Space) -> Result<Piece, String> {
        let mut pieces = self.pieces(de, space, 0)?;
        if pieces.len() == 1 {
            return Ok(pieces.pop().expect("one piece"));
        }
        let n = pieces.len() as f64;
        let segments = pieces
            .into_iter()
            .map(|p| CompositeSegment {
                curve: p.curve,
                t0: p.t0.min(p.t1),
                t1: p.t0.max(p.t1),
                forward: p.t1 >= p.t0,
            })
            .collect();
        Ok(Piece {
            curve: Curve::Composite(segments),
            t0: 0.0,
            t1: n,
        })
    }

    /// A curve that is not a composite, in its definition space, with its range.
    fn simple_curve(&self, e: &Entity, space: Space) -> Result<(Curve, f64, f64), String> {
        let p = Params::of(e);
        let flat = |v: DVec3| match space {
            Space::Model => v,
            Space::Parameter => DVec3::new(v.x, v.y, 0.0),
        };
        match e.kind {
            100 => {
                let z = if space == Space::Model {
                    p.real(0)?
                } else {
                    0.0
                };
                let c = DVec3::new(p.real(1)?, p.real(2)?, z);
                let s = DVec3::new(p.real(3)?, p.real(4)?, z);
                let f = DVec3::new(p.real(5)?, p.real(6)?, z);
                let radius = c.distance(s);
                if !(radius > 0.0) {
                    return Err("the arc has no radius".into());
                }
                let a0 = (s.y - c.y).atan2(s.x - c.x);
                let mut a1 = (f.y - c.y).atan2(f.x - c.x);
                // Counter-clockwise from start to end; the same point twice is a whole circle.
                while a1 <= a0 + 1e-12 {
                    a1 += TAU;
                }
                if a1 - a0 > TAU {
                    a1 -= TAU;
                }
                let frame = Frame {
                    origin: c,
                    x: DVec3::X,
                    y: DVec3::Y,
                    z: DVec3::Z,
                };
                Ok((Curve::Circle { frame, radius }, a0, a1))
            }
            104 => conic_arc(&p, e.form, space),
            106 => {
                let ip = p.int(0)?;
                let n = p.count(1, p.len())?;
                let mut pts = Vec::with_capacity(n);
                match ip {
                    1 => {
                        let z = p.real(2)?;
                        for i in 0..n {
                            pts.push(flat(DVec3::new(p.real(3 + 2 * i)?, p.real(4 + 2 * i)?, z)));
                        }
                    }
                    2 | 3 => {
                        let stride = if ip == 2 { 3 } else { 6 };
                        for i in 0..n {
                            pts.push(flat(p.vec3(2 + stride * i)?));
                        }
                    }
                    _ => return Err(format!("copious data interpretation {ip} is not 1, 2 or 3")),
                }
                if e.form == 63 && pts.first() != pts.last() {
                    pts.push(pts[0]);
                }
                pts.dedup();
                if pts.len() < 2 {
                    return Err("the polyline has fewer than two distinct points".into());
                }
                let last = (pts.len() - 1) as f64;
                Ok((Curve::Polyline(pts), 0.0, last))
            }
            110 => {
                let a = flat(p.vec3(0)?);
                let b = flat(p.vec3(3)?);
                if a == b {
                    return Err("the line's two points are the same".into());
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
            112 => spline_curve(&p, space),
            126 => {
                let (c, t0, t1) = bspline_curve(&p)?;
                let c = if space == Space::Parameter {
                    flatten_nurbs(c)
                } else {
                    c
                };
                Ok((Curve::Nurbs(c), t0, t1))
            }
            k => Err(format!(
                "a {} ({k}) is not a curve this reader reads",
                type_name(k)
            )),
        }
    }

    /// A surface entity, in model space.
    pub fn surface(&self, de: i64, depth: u32) -> Result<SurfaceDef, String> {
        let e = self
            .file
            .entity(de)
            .ok_or_else(|| format!("a surface pointer {de} names no entity"))?;
        if depth > MAX_DEPTH {
            return Err(about(e, "surfaces nest too deeply (a reference cycle?)"));
        }
        let place = self.placement(e, Space::Model)?;
        let p = Params::of(e);
        let def = |surface, uv| SurfaceDef {
            surface,
            uv,
            bounds: None,
        };
        let mut out = match e.kind {
            108 => {
                let n = DVec3::new(p.real(0)?, p.real(1)?, p.real(2)?);
                let d = p.real(3)?;
                if !(n.length() > 0.0) {
                    return Err(about(e, "the plane's normal has no length"));
                }
                let at = DVec3::new(p.real_or(5, 0.0)?, p.real_or(6, 0.0)?, p.real_or(7, 0.0)?);
                let origin = at - n * ((n.dot(at) - d) / n.length_squared());
                let frame = Frame::from_axis_ref(origin, Some(n), None);
                def(Surface::Plane { frame }, UvMap::Unknown)
            }
            114 => def(spline_surface(&p).map_err(|m| about(e, m))?, UvMap::Direct),
            120 => {
                let axis = self.curve(p.int(0).map_err(|m| about(e, m))?, Space::Model)?;
                let Curve::Line { origin, dir } = axis.curve else {
                    return Err(about(e, "the axis of revolution is not a line"));
                };
                let (a0, a1) = (
                    p.real(2).map_err(|m| about(e, m))?,
                    p.real(3).map_err(|m| about(e, m))?,
                );
                let g = self.curve(p.int(1).map_err(|m| about(e, m))?, Space::Model)?;
                let (g0, g1) = (g.t0.min(g.t1), g.t0.max(g.t1));
                // Already in model space: place only by this entity's own transformation.
                let (s, v) = match canonical_revolution(origin, dir.normalize(), &g) {
                    Some(c) => c,
                    None => (
                        Surface::revolution(g.curve, origin, dir.normalize()),
                        (g0, g1),
                    ),
                };
                let s = moved_surface(s, &self.members_placement(e, Space::Model)?)
                    .map_err(|m| about(e, m))?;
                return Ok(SurfaceDef {
                    surface: s,
                    uv: UvMap::Unknown,
                    // The profile's own range bounds v (a line's natural range is endless).
                    bounds: Some([(a0, a1), v]),
                });
            }
            118 => {
                let c1 = self.curve(p.int(0).map_err(|m| about(e, m))?, Space::Model)?;
                let c2 = self.curve(p.int(1).map_err(|m| about(e, m))?, Space::Model)?;
                let reversed = p.int_or(2, 0).map_err(|m| about(e, m))? == 1;
                let s = ruled_surface(&c1, &c2, reversed).map_err(|m| about(e, m))?;
                let s = moved_surface(s, &self.members_placement(e, Space::Model)?)
                    .map_err(|m| about(e, m))?;
                return Ok(def(s, UvMap::Direct));
            }
            122 => {
                let d = self.curve(p.int(0).map_err(|m| about(e, m))?, Space::Model)?;
                let end = p.vec3(1).map_err(|m| about(e, m))? * self.unit;
                let start = d.curve.point(d.t0);
                let dir = end - start;
                if !(dir.length() > 0.0) {
                    return Err(about(e, "the tabulated cylinder has no length"));
                }
                let s = Surface::extrusion(d.curve, dir);
                let s = moved_surface(s, &self.members_placement(e, Space::Model)?)
                    .map_err(|m| about(e, m))?;
                return Ok(SurfaceDef {
                    surface: s,
                    uv: UvMap::Affine {
                        scale: DVec2::new(d.t1 - d.t0, 1.0),
                        offset: DVec2::new(d.t0, 0.0),
                    },
                    bounds: Some([(d.t0.min(d.t1), d.t0.max(d.t1)), (0.0, 1.0)]),
                });
            }
            128 => {
                let (s, range) = bspline_surface(&p).map_err(|m| about(e, m))?;
                let natural = [s.range_u(), s.range_v()];
                let mut out = def(Surface::Nurbs(BSplineFace::new(s)), UvMap::Direct);
                if range != natural {
                    out.bounds = Some(range);
                }
                out
            }
            140 => {
                let basis = self.surface(p.int(4).map_err(|m| about(e, m))?, depth + 1)?;
                let d = p.real(3).map_err(|m| about(e, m))? * self.unit;
                let s = Surface::Offset {
                    basis: Box::new(basis.surface),
                    distance: d,
                };
                let s = moved_surface(s, &self.members_placement(e, Space::Model)?)
                    .map_err(|m| about(e, m))?;
                return Ok(SurfaceDef {
                    surface: s,
                    uv: basis.uv,
                    bounds: basis.bounds,
                });
            }
            190..=198 => {
                let s = self.analytic_surface(e)?;
                let s = moved_surface(s, &self.members_placement(e, Space::Model)?)
                    .map_err(|m| about(e, m))?;
                return Ok(def(s, UvMap::Unknown));
            }
            k => {
                return Err(about(
                    e,
                    format!(
                        "a {} ({k}) is not a surface this reader reads",
                        type_name(k)
                    ),
                ));
            }
        };
        out.surface = moved_surface(out.surface, &place).map_err(|m| about(e, m))?;
        Ok(out)
    }

    /// The analytic surfaces of IGES 5.3's solid chapter (190-198), in model space before the
    /// entity's own transformation (their points and directions are entities of their own).
    fn analytic_surface(&self, e: &Entity) -> Result<Surface, String> {
        let p = Params::of(e);
        let ptr = |i: usize| p.int(i).map_err(|m| about(e, m));
        let opt = |i: usize| -> Result<Option<i64>, String> {
            Ok(p.int_or(i, 0).map_err(|m| about(e, m))?).map(|v| (v != 0).then_some(v))
        };
        let real = |i: usize| p.real(i).map_err(|m| about(e, m));
        let positive = |r: f64, what: &str| {
            if r > 0.0 {
                Ok(r * self.unit)
            } else {
                Err(about(e, format!("the {what} is not positive: {r}")))
            }
        };
        let dir = |v: Option<i64>| v.map(|d| self.direction(e, d)).transpose();
        Ok(match e.kind {
            190 => {
                let at = self.point(e, ptr(0)?)?;
                let n = self.direction(e, ptr(1)?)?;
                let r = if e.form == 1 { dir(opt(2)?)? } else { None };
                Surface::Plane {
                    frame: Frame::from_axis_ref(at, Some(n), r),
                }
            }
            192 => {
                let at = self.point(e, ptr(0)?)?;
                let a = self.direction(e, ptr(1)?)?;
                let radius = positive(real(2)?, "radius")?;
                let r = if e.form == 1 { dir(opt(3)?)? } else { None };
                Surface::Cylinder {
                    frame: Frame::from_axis_ref(at, Some(a), r),
                    radius,
                }
            }
            194 => {
                let at = self.point(e, ptr(0)?)?;
                let a = self.direction(e, ptr(1)?)?;
                let radius = real(2)? * self.unit;
                let semi_angle = real(3)?.to_radians();
                if !(semi_angle > 0.0 && semi_angle < std::f64::consts::FRAC_PI_2) {
                    return Err(about(e, "the cone's semi-angle is not in (0, 90) degrees"));
                }
                let r = if e.form == 1 { dir(opt(4)?)? } else { None };
                Surface::Cone {
                    frame: Frame::from_axis_ref(at, Some(a), r),
                    radius,
                    semi_angle,
                }
            }
            196 => {
                let at = self.point(e, ptr(0)?)?;
                let radius = positive(real(1)?, "radius")?;
                let (a, r) = if e.form == 1 {
                    (dir(opt(2)?)?, dir(opt(3)?)?)
                } else {
                    (None, None)
                };
                Surface::Sphere {
                    frame: Frame::from_axis_ref(at, a, r),
                    radius,
                }
            }
            198 => {
                let at = self.point(e, ptr(0)?)?;
                let a = self.direction(e, ptr(1)?)?;
                let major = positive(real(2)?, "major radius")?;
                let minor = positive(real(3)?, "minor radius")?;
                let r = if e.form == 1 { dir(opt(4)?)? } else { None };
                Surface::Torus {
                    frame: Frame::from_axis_ref(at, Some(a), r),
                    major,
                    minor,
                }
            }
            k => return Err(about(e, format!("{k} is not an analytic surface"))),
        })
    }
}

/// A surface of revolution that is a cylinder, cone, sphere or torus (a line or circle turned
/// about an axis in its plane), as that surface, with its u (the angle) starting at the
/// profile (so the entity's angles bound it as they are) and the profile's range in its v.
/// OpenCASCADE's IGES writer writes every such face as a 120; the analytic surfaces have
/// closed-form inverses and explicit poles, which the loop builder and mesher rely on.
/// None for any other profile (it stays a surface of revolution).
fn canonical_revolution(o: DVec3, a: DVec3, g: &Piece) -> Option<(Surface, (f64, f64))> {
    let radial = |p: DVec3| {
        let d = p - o;
        d - a * d.dot(a)
    };
    let span = |v0: f64, v1: f64| (v0.min(v1), v0.max(v1));
    match &g.curve {
        Curve::Line { origin: p, dir: d } => {
            let (p0, p1) = (g.curve.point(g.t0), g.curve.point(g.t1));
            let r0 = radial(p0);
            let scale = d.length();
            let x = r0.normalize_or_zero();
            // Coplanar with the axis, and not through it at its start.
            if r0.length() <= 1e-9 * scale || (*p - o).dot(d.cross(a)).abs() > 1e-9 * scale * scale
            {
                return None;
            }
            let along = |q: DVec3| (q - o).dot(a);
            let slope = d.dot(x) / d.dot(a);
            if d.cross(a).length() <= 1e-12 * scale {
                let frame = Frame {
                    origin: o,
                    x,
                    y: a.cross(x),
                    z: a,
                };
                let cyl = Surface::Cylinder {
                    frame,
                    radius: r0.length(),
                };
                return Some((cyl, span(along(p0), along(p1))));
            }
            if !(slope.is_finite() && slope > 1e-9) {
                return None;
            }
            // Widening along the axis: a cone whose v = 0 circle is the profile's start.
            let base = o + a * along(p0);
            let frame = Frame {
                origin: base,
                x,
                y: a.cross(x),
                z: a,
            };
            let cone = Surface::Cone {
                frame,
                radius: r0.length(),
                semi_angle: slope.atan(),
            };
            Some((cone, span(0.0, along(p1) - along(p0))))
        }
        Curve::Circle { frame: f, radius } => {
            // The circle's plane must hold the axis.
            if f.z.dot(a).abs() > 1e-9 || (f.origin - o).dot(f.z).abs() > 1e-9 * radius {
                return None;
            }
            let rho = radial(f.origin);
            let (p0, p1) = (g.curve.point(g.t0), g.curve.point(g.t1));
            if rho.length() <= 1e-9 * radius {
                // A sphere; u = 0 where the profile starts (a start at a pole: where it goes).
                let mut x = radial(p0).normalize_or_zero();
                if x == DVec3::ZERO {
                    x = radial(g.curve.point(0.5 * (g.t0 + g.t1))).normalize_or_zero();
                }
                if x == DVec3::ZERO {
                    return None;
                }
                let frame = Frame {
                    origin: f.origin,
                    x,
                    y: a.cross(x),
                    z: a,
                };
                let lat = |q: DVec3| ((q - f.origin).dot(a) / radius).clamp(-1.0, 1.0).asin();
                let sphere = Surface::Sphere {
                    frame,
                    radius: *radius,
                };
                return Some((sphere, span(lat(p0), lat(p1))));
            }
            let x = rho.normalize();
            let centre = o + a * (f.origin - o).dot(a);
            let frame = Frame {
                origin: centre,
                x,
                y: a.cross(x),
                z: a,
            };
            // The minor angle, continuous along the profile from its start.
            let angle = |q: DVec3| {
                let d = q - f.origin;
                d.dot(a).atan2(d.dot(x))
            };
            let v0 = angle(p0);
            let sweep = (g.t1 - g.t0).abs();
            let mid = angle(g.curve.point(0.5 * (g.t0 + g.t1)));
            // Which way the profile turns in (x, a): the mid point says.
            let ahead = crate::geom::unwrap_near(mid, v0 + 0.5 * sweep, TAU);
            let v1 = if (ahead - (v0 + 0.5 * sweep)).abs() < 1e-6 {
                v0 + sweep
            } else {
                v0 - sweep
            };
            let torus = Surface::Torus {
                frame,
                major: rho.length(),
                minor: *radius,
            };
            Some((torus, span(v0, v1)))
        }
        _ => None,
    }
}

/// A B-spline over [0, 1]: degree, knots, control points (cartesian), weights.
type UnitSpline = (usize, Vec<f64>, Vec<DVec3>, Vec<f64>);

/// A curve piece as a B-spline over [0, 1]. Lines and whole B-splines only.
fn spline_over_unit(c: &Piece) -> Result<UnitSpline, String> {
    match &c.curve {
        Curve::Line { .. } => Ok((
            1,
            vec![0.0, 0.0, 1.0, 1.0],
            vec![c.curve.point(c.t0), c.curve.point(c.t1)],
            vec![1.0, 1.0],
        )),
        Curve::Nurbs(n) => {
            let (a, b) = n.range();
            let (lo, hi) = (c.t0.min(c.t1), c.t0.max(c.t1));
            if (lo - a).abs() > 1e-9 * (b - a) || (hi - b).abs() > 1e-9 * (b - a) {
                return Err("a ruling curve used on part of its range is not read yet".into());
            }
            let mut knots: Vec<f64> = n.knots.iter().map(|k| (k - a) / (b - a)).collect();
            let mut pts: Vec<DVec3> = n.ctrl.iter().map(|q| q.truncate() / q.w).collect();
            let mut w: Vec<f64> = n.ctrl.iter().map(|q| q.w).collect();
            if c.t1 < c.t0 {
                knots = knots.iter().rev().map(|k| 1.0 - k).collect();
                pts.reverse();
                w.reverse();
            }
            Ok((n.degree, knots, pts, w))
        }
        other => Err(format!(
            "a ruled surface between {} curves is not read yet (lines and B-splines are)",
            other.kind()
        )),
    }
}

/// A ruled surface (118, form 1: points of equal parameter joined; form 0's equal arc
/// length is the same for lines and for splines of one structure) as the B-spline
/// S(u, v) = (1 - v) C1(u) + v C2(u), u and v in [0, 1], C2 run backwards when `reversed`.
/// A line against a spline is raised to the spline's degree and knots (exact: a line lies
/// in every spline space, its control points at the Greville abscissae).
fn ruled_surface(c1: &Piece, c2: &Piece, reversed: bool) -> Result<Surface, String> {
    let mut c2 = c2.clone();
    if reversed {
        std::mem::swap(&mut c2.t0, &mut c2.t1);
    }
    let mut a = spline_over_unit(c1)?;
    let mut b = spline_over_unit(&c2)?;
    let raise = |line: &mut UnitSpline, like: &UnitSpline| {
        let (p0, p1) = (line.2[0], line.2[1]);
        let p = like.0;
        let n = like.2.len();
        line.2 = (0..n)
            .map(|i| {
                let g = like.1[i + 1..=i + p].iter().sum::<f64>() / p as f64;
                p0.lerp(p1, g)
            })
            .collect();
        line.3 = vec![1.0; n];
        line.0 = p;
        line.1 = like.1.clone();
    };
    if a.0 == 1 && a.2.len() == 2 && (b.0 != 1 || b.2.len() != 2) {
        raise(&mut a, &b);
    } else if b.0 == 1 && b.2.len() == 2 && (a.0 != 1 || a.2.len() != 2) {
        raise(&mut b, &a);
    }
    if a.0 != b.0
        || a.1.len() != b.1.len()
        || a.1.iter().zip(&b.1).any(|(x, y)| (x - y).abs() > 1e-9)
    {
        return Err("a ruled surface between splines of different knots is not read yet".into());
    }
    let points: Vec<Vec<DVec3>> = a.2.iter().zip(&b.2).map(|(p, q)| vec![*p, *q]).collect();
    let weights: Vec<Vec<f64>> = a.3.iter().zip(&b.3).map(|(p, q)| vec![*p, *q]).collect();
    let rational = weights.iter().flatten().any(|w| (w - 1.0).abs() > 0.0);
    let s = NurbsSurface::new(
        a.0,
        1,
        a.1,
        vec![0.0, 0.0, 1.0, 1.0],
        &points,
        if rational { &weights } else { &[] },
    )?;
    Ok(Surface::Nurbs(BSplineFace::new(s)))
}

/// The similarity ratio of a linear map (Some(s) when M^T M = s^2 I, a rotation or
/// reflection times s).
fn similarity(m: &DMat3) -> Option<f64> {
    let mtm = m.transpose() * *m;
    let s2 = (mtm.x_axis.x + mtm.y_axis.y + mtm.z_axis.z) / 3.0;
    let off = (mtm - DMat3::from_diagonal(DVec3::splat(s2))).to_cols_array();
    (s2 > 0.0 && off.iter().all(|x| x.abs() <= 1e-6 * s2)).then(|| s2.sqrt())
}

/// A B-spline moved by an affine map (exact: homogeneous control points).
fn moved_nurbs(mut n: NurbsCurve, t: &DAffine3) -> NurbsCurve {
    for c in &mut n.ctrl {
        let p = t.transform_point3(c.truncate() / c.w);
        *c = (p * c.w).extend(c.w);
    }
    n
}

/// `c` moved by `t`.
pub fn moved_curve(c: Curve, t: &DAffine3) -> Result<Curve, String> {
    if *t == DAffine3::IDENTITY {
        return Ok(c);
    }
    let m = t.matrix3;
    let s = similarity(&m);
    let frame = |f: Frame| f.transformed(t);
    let need = |what: &str| {
        s.ok_or_else(|| {
            format!("its transformation is not a similarity, which a {what} cannot take")
        })
    };
    Ok(match c {
        Curve::Line { origin, dir } => Curve::Line {
            origin: t.transform_point3(origin),
            dir: m * dir,
        },
        Curve::Circle { frame: f, radius } => Curve::Circle {
            radius: radius * need("circle")?,
            frame: frame(f),
        },
        Curve::Ellipse { frame: f, a, b } => {
            let s = need("ellipse")?;
            Curve::Ellipse {
                frame: frame(f),
                a: a * s,
                b: b * s,
            }
        }
        Curve::Hyperbola { frame: f, a, b } => {
            let s = need("hyperbola")?;
            Curve::Hyperbola {
                frame: frame(f),
                a: a * s,
                b: b * s,
            }
        }
        Curve::Parabola { frame: f, focal } => Curve::Parabola {
            focal: focal * need("parabola")?,
            frame: frame(f),
        },
        Curve::Nurbs(n) => Curve::Nurbs(moved_nurbs(n, t)),
        Curve::Polyline(p) => Curve::Polyline(p.iter().map(|q| t.transform_point3(*q)).collect()),
        Curve::Composite(segs) => Curve::Composite(
            segs.into_iter()
                .map(|s| {
                    Ok(CompositeSegment {
                        curve: moved_curve(s.curve, t)?,
                        ..s
                    })
                })
                .collect::<Result<_, String>>()?,
        ),
        Curve::OnSurface { surface, pcurve } => {
            let moved = moved_surface(std::sync::Arc::unwrap_or_clone(surface), t)?;
            Curve::OnSurface {
                surface: std::sync::Arc::new(moved),
                pcurve,
            }
        }
    })
}

/// `s` moved by `t`.
pub fn moved_surface(s: Surface, t: &DAffine3) -> Result<Surface, String> {
    if *t == DAffine3::IDENTITY {
        return Ok(s);
    }
    let m = t.matrix3;
    let sim = similarity(&m);
    let need = |what: &str| {
        sim.ok_or_else(|| {
            format!("its transformation is not a similarity, which a {what} cannot take")
        })
    };
    let frame = |f: Frame| f.transformed(t);
    Ok(match s {
        Surface::Plane { frame: f } => {
            need("plane")?;
            Surface::Plane { frame: frame(f) }
        }
        Surface::Cylinder { frame: f, radius } => Surface::Cylinder {
            radius: radius * need("cylinder")?,
            frame: frame(f),
        },
        Surface::Cone {
            frame: f,
            radius,
            semi_angle,
        } => Surface::Cone {
            radius: radius * need("cone")?,
            frame: frame(f),
            semi_angle,
        },
        Surface::Sphere { frame: f, radius } => Surface::Sphere {
            radius: radius * need("sphere")?,
            frame: frame(f),
        },
        Surface::Torus {
            frame: f,
            major,
            minor,
        } => {
            let s = need("torus")?;
            Surface::Torus {
                frame: frame(f),
                major: major * s,
                minor: minor * s,
            }
        }
        Surface::Nurbs(b) => {
            let mut n = b.nurbs;
            for row in &mut n.ctrl {
                for c in row.iter_mut() {
                    let p = t.transform_point3(c.truncate() / c.w);
                    *c = (p * c.w).extend(c.w);
                }
            }
            Surface::Nurbs(BSplineFace::new(n))
        }
        Surface::Revolution {
            curve,
            origin,
            axis,
            ..
        } => {
            need("surface of revolution")?;
            let c = moved_curve(*curve, t)?;
            Surface::revolution(c, t.transform_point3(origin), (m * axis).normalize())
        }
        Surface::Extrusion { curve, dir, .. } => {
            Surface::extrusion(moved_curve(*curve, t)?, m * dir)
        }
        Surface::Offset { basis, distance } => Surface::Offset {
            distance: distance * need("offset surface")?,
            basis: Box::new(moved_surface(*basis, t)?),
        },
    })
}

/// A B-spline curve (126) in its definition space, with the range it is used on.
fn bspline_curve(p: &Params) -> Result<(NurbsCurve, f64, f64), String> {
    let k = p.count(0, p.len())?;
    let m = p.count(1, 64)?;
    if m == 0 {
        return Err("degree 0".into());
    }
    let n_knots = k + m + 2;
    let at = 6;
    let knots = (0..n_knots)
        .map(|i| p.real(at + i))
        .collect::<Result<Vec<_>, _>>()?;
    let wat = at + n_knots;
    let weights = (0..=k)
        .map(|i| p.real(wat + i))
        .collect::<Result<Vec<_>, _>>()?;
    let cat = wat + k + 1;
    let points = (0..=k)
        .map(|i| p.vec3(cat + 3 * i))
        .collect::<Result<Vec<_>, _>>()?;
    let vat = cat + 3 * (k + 1);
    let (v0, v1) = (p.real(vat)?, p.real(vat + 1)?);
    let polynomial = p.int_or(4, 0)? == 1 || weights.iter().all(|w| (w - weights[0]).abs() == 0.0);
    let w: &[f64] = if polynomial { &[] } else { &weights };
    let c = NurbsCurve::new(m, knots, &points, w)?;
    let (a, b) = c.range();
    let (v0, v1) = (v0.clamp(a, b), v1.clamp(a, b));
    if !(v1 > v0) {
        return Err(format!("the curve's range [{v0}, {v1}] is empty"));
    }
    Ok((c, v0, v1))
}

/// A B-spline in the plane z = 0 (a parameter-space curve's z is meaningless).
fn flatten_nurbs(mut c: NurbsCurve) -> NurbsCurve {
    for q in &mut c.ctrl {
        q.z = 0.0;
    }
    c
}

/// A B-spline surface (128) in its definition space, with the (u, v) range it is used on.
fn bspline_surface(p: &Params) -> Result<(NurbsSurface, [(f64, f64); 2]), String> {
    let k1 = p.count(0, p.len())?;
    let k2 = p.count(1, p.len())?;
    let m1 = p.count(2, 64)?;
    let m2 = p.count(3, 64)?;
    if m1 == 0 || m2 == 0 {
        return Err("degree 0".into());
    }
    let (nu, nv) = (k1 + 1, k2 + 1);
    if nu.saturating_mul(nv) > p.len() {
        return Err(format!(
            "{nu} x {nv} control points, {} parameters",
            p.len()
        ));
    }
    let at = 9;
    let ku = (0..k1 + m1 + 2)
        .map(|i| p.real(at + i))
        .collect::<Result<Vec<_>, _>>()?;
    let at = at + ku.len();
    let kv = (0..k2 + m2 + 2)
        .map(|i| p.real(at + i))
        .collect::<Result<Vec<_>, _>>()?;
    let wat = at + kv.len();
    let cat = wat + nu * nv;
    let mut weights = vec![vec![0.0; nv]; nu];
    let mut points = vec![vec![DVec3::ZERO; nv]; nu];
    for j in 0..nv {
        for i in 0..nu {
            let idx = j * nu + i;
            weights[i][j] = p.real(wat + idx)?;
            points[i][j] = p.vec3(cat + 3 * idx)?;
        }
    }
    let rat = cat + 3 * nu * nv;
    let range = [
        (p.real(rat)?, p.real(rat + 1)?),
        (p.real(rat + 2)?, p.real(rat + 3)?),
    ];
    let flat: Vec<f64> = weights.iter().flatten().copied().collect();
    let polynomial = p.int_or(6, 0)? == 1 || flat.iter().all(|w| (w - flat[0]).abs() == 0.0);
    let w: &[Vec<f64>] = if polynomial { &[] } else { &weights };
    let s = NurbsSurface::new(m1, m2, ku, kv, &points, w)?;
    // The range the entity states, within the knots' (a range that is empty there, as some
    // writers leave it, means the knots' own).
    let knots = [s.range_u(), s.range_v()];
    let range = std::array::from_fn(|k| {
        let (lo, hi) = (range[k].0.max(knots[k].0), range[k].1.min(knots[k].1));
        if hi > lo { (lo, hi) } else { knots[k] }
    });
    Ok((s, range))
}

/// Binomial coefficient for small n.
fn choose(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Bernstein coefficients of a cubic given by its power coefficients on [0, h].
fn cubic_to_bezier<T>(c: [T; 4], h: f64) -> [T; 4]
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
{
    let scaled = [c[0], c[1] * h, c[2] * (h * h), c[3] * (h * h * h)];
    std::array::from_fn(|i| {
        let mut acc = scaled[0];
        for (a, s) in scaled.iter().enumerate().take(i + 1).skip(1) {
            acc = acc + *s * (choose(i, a) / choose(3, a));
        }
        acc
    })
}

/// A parametric spline curve (112) as a cubic B-spline with its break points as knots of
/// multiplicity 3.
fn spline_curve(p: &Params, space: Space) -> Result<(Curve, f64, f64), String> {
    let n = p.count(3, p.len())?;
    if n == 0 {
        return Err("no segments".into());
    }
    let t: Vec<f64> = (0..=n).map(|i| p.real(4 + i)).collect::<Result<_, _>>()?;
    if t.windows(2).any(|w| !(w[1] > w[0])) {
        return Err("break points do not increase".into());
    }
    let at = 5 + n;
    let mut ctrl = Vec::with_capacity(3 * n + 1);
    for i in 0..n {
        let base = at + 12 * i;
        let coef = |k: usize| -> Result<DVec3, String> {
            let z = if space == Space::Model {
                p.real(base + 8 + k)?
            } else {
                0.0
            };
            Ok(DVec3::new(p.real(base + k)?, p.real(base + 4 + k)?, z))
        };
        let b = cubic_to_bezier([coef(0)?, coef(1)?, coef(2)?, coef(3)?], t[i + 1] - t[i]);
        if i == 0 {
            ctrl.push(b[0]);
        }
        ctrl.extend_from_slice(&b[1..]);
    }
    let mut knots = vec![t[0]; 4];
    for x in &t[1..n] {
        knots.extend([*x; 3]);
    }
    knots.extend([t[n]; 4]);
    let c = NurbsCurve::new(3, knots, &ctrl, &[])?;
    Ok((Curve::Nurbs(c), t[0], t[n]))
}

/// A parametric spline surface (114) as a bicubic B-spline, its break points knots of
/// multiplicity 3 (patches in u-major order, 48 coefficients each, IGES 5.3 section 4.15).
fn spline_surface(p: &Params) -> Result<Surface, String> {
    let m = p.count(2, p.len())?;
    let n = p.count(3, p.len())?;
    if m == 0 || n == 0 {
        return Err("no patches".into());
    }
    let tu: Vec<f64> = (0..=m).map(|i| p.real(4 + i)).collect::<Result<_, _>>()?;
    let tv: Vec<f64> = (0..=n)
        .map(|i| p.real(5 + m + i))
        .collect::<Result<_, _>>()?;
    if tu.windows(2).chain(tv.windows(2)).any(|w| !(w[1] > w[0])) {
        return Err("break points do not increase".into());
    }
    let at = 6 + m + n;
    let mut net = vec![vec![DVec3::ZERO; 3 * n + 1]; 3 * m + 1];
    for i in 0..m {
        for j in 0..n {
            // Each row of patches is followed by 48 arbitrary values (IGES 5.3).
            let base = at + 48 * (i * (n + 1) + j);
            let mut c = [[DVec3::ZERO; 4]; 4]; // c[a][b]: s^a t^b
            for b in 0..4 {
                for a in 0..4 {
                    let k = 4 * b + a;
                    c[a][b] = DVec3::new(
                        p.real(base + k)?,
                        p.real(base + 16 + k)?,
                        p.real(base + 32 + k)?,
                    );
                }
            }
            let (hu, hv) = (tu[i + 1] - tu[i], tv[j + 1] - tv[j]);
            // In s for each power of t, then in t for each Bezier row.
            let rows: [[DVec3; 4]; 4] =
                std::array::from_fn(|b| cubic_to_bezier([c[0][b], c[1][b], c[2][b], c[3][b]], hu));
            for ii in 0..4 {
                let col = cubic_to_bezier([rows[0][ii], rows[1][ii], rows[2][ii], rows[3][ii]], hv);
                for (jj, q) in col.iter().enumerate() {
                    net[3 * i + ii][3 * j + jj] = *q;
                }
            }
        }
    }
    let knots = |t: &[f64]| {
        let k = t.len() - 1;
        let mut out = vec![t[0]; 4];
        for x in &t[1..k] {
            out.extend([*x; 3]);
        }
        out.extend([t[k]; 4]);
        out
    };
    let s = NurbsSurface::new(3, 3, knots(&tu), knots(&tv), &net, &[])?;
    Ok(Surface::Nurbs(BSplineFace::new(s)))
}

/// A conic arc (104): ellipse (form 1), hyperbola (2) or parabola (3) from the coefficients
/// of A x^2 + B x y + C y^2 + D x + E y + F = 0 in the plane z = ZT, run from its start
/// point to its end point (counter-clockwise for an ellipse).
fn conic_arc(p: &Params, form: i32, space: Space) -> Result<(Curve, f64, f64), String> {
    let [a, b, c, d, e, f] = [
        p.real(0)?,
        p.real(1)?,
        p.real(2)?,
        p.real(3)?,
        p.real(4)?,
        p.real(5)?,
    ];
    let z = if space == Space::Model {
        p.real(6)?
    } else {
        0.0
    };
    let start = DVec2::new(p.real(7)?, p.real(8)?);
    let end = DVec2::new(p.real(9)?, p.real(10)?);
    // Principal axes of the quadratic part.
    let theta = 0.5 * b.atan2(a - c);
    let (e1, e2) = (
        DVec2::new(theta.cos(), theta.sin()),
        DVec2::new(-theta.sin(), theta.cos()),
    );
    let l1 = a * e1.x * e1.x + b * e1.x * e1.y + c * e1.y * e1.y;
    let l2 = a * e2.x * e2.x + b * e2.x * e2.y + c * e2.y * e2.y;
    let (d1, d2) = (d * e1.x + e * e1.y, d * e2.x + e * e2.y);
    let scale = l1.abs().max(l2.abs());
    let frame3 = |o: DVec2, x: DVec2, y: DVec2| Frame {
        origin: DVec3::new(o.x, o.y, z),
        x: x.extend(0.0),
        y: y.extend(0.0),
        z: x.extend(0.0).cross(y.extend(0.0)),
    };
    if form == 3 || l1.abs() < 1e-12 * scale || l2.abs() < 1e-12 * scale {
        // Parabola: the zero eigenvalue's axis is the parabola's.
        let (dz, ax, lq, dq, aq) = if l1.abs() < l2.abs() {
            (d1, e1, l2, d2, e2)
        } else {
            (d2, e2, l1, d1, e1)
        };
        if dz.abs() < 1e-300 || lq.abs() < 1e-300 {
            return Err("the conic is not a parabola".into());
        }
        // lq (y' - y0)^2 + dz (x' - x0) = 0.
        let y0 = -dq / (2.0 * lq);
        let x0 = (dq * dq / (4.0 * lq) - f) / dz;
        let opening = if -lq / dz > 0.0 { ax } else { -ax };
        let focal = dz.abs() / (4.0 * lq.abs());
        let origin = ax * x0 + aq * y0;
        let fr = frame3(origin, opening, aq);
        let t_of = |q: DVec2| (q - origin).dot(aq) / (2.0 * focal);
        return Ok((Curve::Parabola { frame: fr, focal }, t_of(start), t_of(end)));
    }
    // Central conic: centre, then lambda1 x'^2 + lambda2 y'^2 = k.
    let cx = -d1 / (2.0 * l1);
    let cy = -d2 / (2.0 * l2);
    let k = l1 * cx * cx + l2 * cy * cy - f;
    let centre = e1 * cx + e2 * cy;
    if l1 * l2 > 0.0 {
        if !(k / l1 > 0.0) {
            return Err("the conic is an empty ellipse".into());
        }
        let (ra, rb) = ((k / l1).sqrt(), (k / l2).sqrt());
        let fr = frame3(centre, e1, e2);
        let angle = |q: DVec2| {
            let l = q - centre;
            (l.dot(e2) / rb).atan2(l.dot(e1) / ra)
        };
        let a0 = angle(start);
        let mut a1 = angle(end);
        while a1 <= a0 + 1e-12 {
            a1 += TAU;
        }
        if a1 - a0 > TAU {
            a1 -= TAU;
        }
        return Ok((
            Curve::Ellipse {
                frame: fr,
                a: ra,
                b: rb,
            },
            a0,
            a1,
        ));
    }
    // Hyperbola: the transverse axis is the one with k / lambda > 0.
    let (ta, tl, ca, cl) = if k / l1 > 0.0 {
        (e1, l1, e2, l2)
    } else {
        (e2, l2, e1, l1)
    };
    let (ra, rb) = ((k / tl).sqrt(), (-k / cl).sqrt());
    let side = if (start - centre).dot(ta) >= 0.0 {
        ta
    } else {
        -ta
    };
    let fr = frame3(centre, side, ca);
    let t_of = |q: DVec2| ((q - centre).dot(ca) / rb).asinh();
    Ok((
        Curve::Hyperbola {
            frame: fr,
            a: ra,
            b: rb,
        },
        t_of(start),
        t_of(end),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::iges::parse;
    use crate::io::iges::testing::Writer;

    fn read(w: &Writer) -> IgesFile {
        parse(&w.bytes(1e-6)).expect("the test file parses")
    }

    #[test]
    fn transformations_chain_this_matrix_first() {
        // A line from (0,0,0) to (1,0,0), moved by T1 (x + 1), which refers to T2 (a quarter
        // turn about z): T2(T1(p)), so the line runs from (0,1,0) to (0,2,0).
        let mut w = Writer::default();
        let t2 = w.add_sub(124, 0, "0.,-1.,0.,0.,1.,0.,0.,0.,0.,0.,1.,0.");
        let t1 = w.add_sub(124, 0, "1.,0.,0.,1.,0.,1.,0.,0.,0.,0.,1.,0.");
        w.spec(t1).transform = t2;
        let l = w.add(110, 0, "0.,0.,0.,1.,0.,0.");
        w.spec(l).transform = t1;
        let f = read(&w);
        let g = Geometry {
            file: &f,
            unit: 1.0,
        };
        let p = g.curve(l, Space::Model).unwrap();
        assert!(p.curve.point(p.t0).distance(DVec3::new(0.0, 1.0, 0.0)) < 1e-12);
        assert!(p.curve.point(p.t1).distance(DVec3::new(0.0, 2.0, 0.0)) < 1e-12);
        // A shear cannot move a circle: the error names the arc.
        let mut w = Writer::default();
        let t = w.add_sub(124, 0, "1.,0.5,0.,0.,0.,1.,0.,0.,0.,0.,1.,0.");
        let a = w.add(100, 0, "0.,0.,0.,1.,0.,1.,0.");
        w.spec(a).transform = t;
        let f = read(&w);
        let g = Geometry {
            file: &f,
            unit: 1.0,
        };
        let e = g.curve(a, Space::Model).unwrap_err();
        assert!(
            e.contains("entity 3 (100 circular arc)") && e.contains("similarity"),
            "{e}"
        );
    }

    #[test]
    fn spline_curve_is_its_polynomials_exactly() {
        // Two cubic segments on [0, 1] and [1, 3]: x = t^3 then 1 + 3s + 3s^2 - s^3 (s = t - 1),
        // y = 2t, z = 0.
        let mut w = Writer::default();
        let c = w.add(
            112,
            0,
            "3,1,3,2,0.,1.,3.,\
             0.,0.,0.,1.,0.,2.,0.,0.,0.,0.,0.,0.,\
             1.,3.,3.,-1.,2.,2.,0.,0.,0.,0.,0.,0.,\
             0.,0.,0.,0.,0.,0.,0.,0.,0.,0.,0.,0.",
        );
        let f = read(&w);
        let g = Geometry {
            file: &f,
            unit: 1.0,
        };
        let p = g.curve(c, Space::Model).unwrap();
        assert_eq!((p.t0, p.t1), (0.0, 3.0));
        for k in 0..=12 {
            let t = 3.0 * k as f64 / 12.0;
            let want = if t <= 1.0 {
                DVec3::new(t * t * t, 2.0 * t, 0.0)
            } else {
                let s = t - 1.0;
                DVec3::new(1.0 + 3.0 * s + 3.0 * s * s - s * s * s, 2.0 + 2.0 * s, 0.0)
            };
            assert!(p.curve.point(t).distance(want) < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn spline_surface_is_its_patches_exactly() {
        // Two patches in u on [0, 1] and [1, 2], one in v on [0, 2]: x = u, y = v,
        // z = u^2 v (patch 1), z = (1 + s)^2 v = v + 2 s v + s^2 v (patch 2, s = u - 1).
        let mut p = vec!["3,1,2,1,0.,1.,2.,0.,2.".to_string()];
        let coef = |c: &[(usize, f64)]| {
            let mut v = [0.0; 16];
            for (k, x) in c {
                v[*k] = *x;
            }
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        // Index 4 b + a multiplies s^a t^b.
        for (x, z) in [
            (coef(&[(1, 1.0)]), coef(&[(6, 1.0)])),
            (
                coef(&[(0, 1.0), (1, 1.0)]),
                coef(&[(4, 1.0), (5, 2.0), (6, 1.0)]),
            ),
        ] {
            p.push(format!("{x},{},{z}", coef(&[(4, 1.0)])));
            // The arbitrary values after each row of patches.
            p.push(vec!["0."; 48].join(","));
        }
        p.push(vec!["0."; 96].join(","));
        let mut w = Writer::default();
        let s = w.add(114, 0, &p.join(","));
        let f = read(&w);
        let g = Geometry {
            file: &f,
            unit: 1.0,
        };
        let def = g.surface(s, 0).unwrap();
        assert_eq!(def.uv, UvMap::Direct);
        for i in 0..=8 {
            for j in 0..=4 {
                let (u, v) = (2.0 * i as f64 / 8.0, 2.0 * j as f64 / 4.0);
                let want = DVec3::new(u, v, u * u * v);
                assert!(def.surface.point(u, v).distance(want) < 1e-12, "({u}, {v})");
            }
        }
    }

    #[test]
    fn ruled_surface_joins_points_of_equal_parameter() {
        // Between a line and a quadratic B-spline run the other way (DIRFLG 1): S(u, 0) is
        // the line, S(u, 1) the spline from its end, S(u, 1/2) their mean.
        let mut w = Writer::default();
        let l = w.add_sub(110, 0, "0.,0.,0.,2.,0.,0.");
        let c = w.add_sub(
            126,
            0,
            "2,2,1,0,1,0,0.,0.,0.,1.,1.,1.,1.,1.,1.,0.,1.,0.,1.,2.,0.,2.,1.,0.,0.,1.,0.,0.,1.",
        );
        let r = w.add(118, 1, &format!("{l},{c},1,0"));
        let f = read(&w);
        let g = Geometry {
            file: &f,
            unit: 1.0,
        };
        let def = g.surface(r, 0).unwrap();
        let spline = g.curve(c, Space::Model).unwrap();
        for k in 0..=8 {
            let u = k as f64 / 8.0;
            let on_line = DVec3::new(2.0 * u, 0.0, 0.0);
            let on_spline = spline.curve.point(1.0 - u);
            assert!(
                def.surface.point(u, 0.0).distance(on_line) < 1e-12,
                "u = {u}"
            );
            assert!(
                def.surface.point(u, 1.0).distance(on_spline) < 1e-12,
                "u = {u}"
            );
            let mid = def.surface.point(u, 0.5);
            assert!(mid.distance((on_line + on_spline) * 0.5) < 1e-12, "u = {u}");
        }
    }

    #[test]
    fn conic_arcs_end_at_their_points_and_lie_on_their_conic() {
        // Ellipse x^2 / 4 + y^2 = 1 from (2, 0) to (0, 1); hyperbola x^2 - y^2 = 1 from (1, 0)
        // to (sqrt 2, 1); parabola y = x^2 from (-1, 1) to (1, 1).
        let s2 = 2f64.sqrt();
        let cases: [(i32, [f64; 6], [f64; 4]); 3] = [
            (1, [0.25, 0.0, 1.0, 0.0, 0.0, -1.0], [2.0, 0.0, 0.0, 1.0]),
            (2, [1.0, 0.0, -1.0, 0.0, 0.0, -1.0], [1.0, 0.0, s2, 1.0]),
            (3, [1.0, 0.0, 0.0, 0.0, -1.0, 0.0], [-1.0, 1.0, 1.0, 1.0]),
        ];
        for (form, q, ends) in cases {
            let mut w = Writer::default();
            let params = q
                .iter()
                .chain([0.0].iter())
                .chain(ends.iter())
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",");
            let c = w.add(104, form, &params);
            let f = read(&w);
            let g = Geometry {
                file: &f,
                unit: 1.0,
            };
            let p = g.curve(c, Space::Model).unwrap();
            let (a, b) = (p.curve.point(p.t0), p.curve.point(p.t1));
            assert!(
                a.distance(DVec3::new(ends[0], ends[1], 0.0)) < 1e-9,
                "form {form}: {a}"
            );
            assert!(
                b.distance(DVec3::new(ends[2], ends[3], 0.0)) < 1e-9,
                "form {form}: {b}"
            );
            for k in 0..=8 {
                let x = p.curve.point(p.t0 + (p.t1 - p.t0) * k as f64 / 8.0);
                let r = q[0] * x.x * x.x
                    + q[1] * x.x * x.y
                    + q[2] * x.y * x.y
                    + q[3] * x.x
                    + q[4] * x.y
                    + q[5];
                assert!(r.abs() < 1e-9, "form {form}: {x} off the conic by {r}");
            }
        }
    }
}
