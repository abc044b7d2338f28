//! IGES entities into the [`Model`]: faces of trimmed (144) and bounded (143) surfaces, bare
//! surfaces, the B-rep of 186 / 514 / 510 / 508 / 504 / 502, subfigures (308 placed by 408)
//! as parts and placed bodies, colours (314 and the eight standard numbers), names (406 form
//! 15, else the entity label); then the loose faces sewn ([`crate::model::sew`]) and every
//! face's loops built in (u, v).
//!
//! Contract: the entities meshed are the independent ones (the subordinate switch not
//! physically dependent, so nothing that belongs to another entity is meshed twice); a face
//! whose geometry cannot be read is kept with its error naming the entity, never dropped.
//! Loose faces of one part are grouped by sewing into shells, one part and body per shell,
//! closed where no free edge is left. Boundary curves: the parameter-space curve (142's B, as
//! a curve on the surface) where the surface's parametrisation is this reader's and the
//! writer did not prefer the model-space one, else the model-space curve.

use super::geometry::{Geometry, Params, Piece, Space, SurfaceDef, UvMap, about, type_name};
use super::parse::{Entity, IgesFile};
use crate::geom::{Curve, Surface};
use crate::model::loops::{RawLoop, build_face_loops, reverse_loop};
use crate::model::sew;
use crate::model::*;
use glam::{DAffine3, DVec2, DVec3};
use std::collections::HashMap;

/// Whether loose faces are sewn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sew {
    /// Wherever faces share no edge.
    #[default]
    Auto,
    /// Never.
    Off,
}

/// A face before its loops are built.
#[derive(Clone)]
struct Pending {
    de: u32,
    surface: SurfaceId,
    same_sense: bool,
    loops: Vec<RawLoop>,
    /// Loose faces' loops are oriented by area (outer counter-clockwise), as IGES 144 and
    /// 143 do not orient them. B-rep faces (false) follow their loops' flags, but a face
    /// turned over by its shell may have them about its surface's normal (writers differ),
    /// so the face's flag, not its loops, says which way it faces.
    by_area: bool,
    name: String,
    color: Option<[f32; 4]>,
    error: Option<String>,
}

/// What one definition (the file's top level, or a subfigure) holds.
#[derive(Default, Clone)]
struct Group {
    name: String,
    /// Loose faces, to be sewn together.
    loose: Vec<Pending>,
    /// B-rep shells: (faces, declared closed, entity).
    shells: Vec<(Vec<Pending>, bool, u32)>,
    /// Solids: (name, shells as indices into `shells`).
    solids: Vec<(String, Vec<usize>, u32)>,
    /// Subfigure instances: (definition, transform in mm, name).
    instances: Vec<(u32, DAffine3, String)>,
}

/// A surface as a face uses it: its id, how parameter-space curves map onto it, the bounds
/// the entity states.
type ReadSurface = (SurfaceId, UvMap, Option<[(f64, f64); 2]>);

/// What one placement of a definition has copied: old id -> new id.
#[derive(Default)]
struct Copies {
    surfaces: HashMap<SurfaceId, SurfaceId>,
    edges: HashMap<EdgeId, EdgeId>,
    vertices: HashMap<VertexId, VertexId>,
}

/// A part shown by a group: where, and under which instance name.
type Placed = (PartId, DAffine3, Option<String>);

struct Reader<'f> {
    g: Geometry<'f>,
    m: Model,
    surfaces: HashMap<u32, ReadSurface>,
    brep_vertices: HashMap<(u32, usize), VertexId>,
    /// B-rep vertices by their exact coordinates.
    vertex_at: HashMap<[u64; 3], VertexId>,
    brep_edges: HashMap<(u32, usize), (EdgeId, Option<String>)>,
    names: HashMap<u32, String>,
    sew: Sew,
    /// Subfigure definitions read, before they are finished.
    def_groups: HashMap<u32, Group>,
}

/// Reads a parsed IGES file into a model.
pub fn decode(file: &IgesFile, sew: Sew) -> Result<Model, String> {
    let unit = match file.global.millimetres_per_unit() {
        Some(u) => u,
        None => {
            return Err(format!(
                "the Global section's unit flag {} ({:?}) names no length unit",
                file.global.unit_flag, file.global.unit_name
            ));
        }
    };
    let mut r = Reader {
        g: Geometry { file, unit },
        m: Model::default(),
        surfaces: HashMap::new(),
        brep_vertices: HashMap::new(),
        vertex_at: HashMap::new(),
        brep_edges: HashMap::new(),
        names: names(file),
        sew,
        def_groups: HashMap::new(),
    };
    r.provenance();
    let mut top = Group {
        name: if file.global.product.trim().is_empty() {
            "iges".into()
        } else {
            file.global.product.trim().to_string()
        },
        ..Default::default()
    };
    // A subfigure's members are shown only through its instances, whatever their status
    // says (C3D and CATIA V5 mark them independent).
    let members: std::collections::HashSet<u32> = file
        .entities
        .iter()
        .filter(|e| e.kind == 308)
        .flat_map(|e| {
            let p = Params::of(e);
            let n = p.count(2, p.len()).unwrap_or(0);
            (0..n).filter_map(move |i| p.int(3 + i).ok().map(|d| d.unsigned_abs() as u32))
        })
        .collect();
    for e in &file.entities {
        if e.status.subordinate & 1 != 0 || members.contains(&e.de) {
            continue;
        }
        r.entity(e, &mut top);
    }
    let mut defs: HashMap<u32, Vec<Placed>> = HashMap::new();
    for (part, placement, instance) in r.finish_group(top, &mut defs) {
        let name = r.m.parts[part.index()].name.clone();
        r.m.bodies.push(Body {
            name,
            instance,
            part,
            placement,
            occurrence: None,
        });
    }
    // The faces the file's entities make (each once, however often a subfigure is placed).
    r.m.provenance.faces_in_file = r.m.faces.len();
    Ok(r.m)
}

/// Names from 406 form 15 properties, by the entity that points to them (the properties
/// pointers after an entity's own parameters), and the entity label otherwise.
fn names(file: &IgesFile) -> HashMap<u32, String> {
    let mut out = HashMap::new();
    let name_of = |de: i64| {
        file.entity(de)
            .filter(|p| p.kind == 406 && p.form == 15)
            .map(|p| Params::of(p).string(1))
            .filter(|s| !s.trim().is_empty())
    };
    for e in &file.entities {
        // Pointers at the end of the parameters: any that is a name property names e.
        for p in e.params.iter().rev().take(8) {
            if let Some(de) = p.int().filter(|d| *d > 0 && *d as u32 != e.de)
                && let Some(n) = name_of(de)
            {
                out.entry(e.de).or_insert(n);
            }
        }
    }
    out
}

/// The standard colours of IGES 5.3 table 2 (1-8), linear RGBA.
fn standard_colour(n: i64) -> Option<[f32; 4]> {
    let c = match n {
        1 => [0.0, 0.0, 0.0],
        2 => [1.0, 0.0, 0.0],
        3 => [0.0, 1.0, 0.0],
        4 => [0.0, 0.0, 1.0],
        5 => [1.0, 1.0, 0.0],
        6 => [1.0, 0.0, 1.0],
        7 => [0.0, 1.0, 1.0],
        8 => [1.0, 1.0, 1.0],
        _ => return None,
    };
    Some([c[0], c[1], c[2], 1.0])
}

impl<'f> Reader<'f> {
    fn provenance(&mut self) {
        let gl = &self.g.file.global;
        let p = &mut self.m.provenance;
        p.format = "iges".into();
        p.schema = "IGES 5.3".into();
        p.originating_system = gl.system.clone();
        p.preprocessor = gl.preprocessor.clone();
        p.unit_name = gl.unit_name.clone();
        p.unit_mm = self.g.unit;
        self.m.tolerance = (gl.resolution * self.g.unit).max(0.0);
        for e in &self.g.file.entities {
            *p.entities
                .entry(format!("{} {}", e.kind, type_name(e.kind)))
                .or_default() += 1;
        }
    }

    /// An entity's colour: its own, else none.
    fn colour(&self, e: &Entity) -> Option<[f32; 4]> {
        if e.color < 0 {
            let c = self.g.file.entity(-e.color)?;
            if c.kind != 314 {
                return None;
            }
            let p = Params::of(c);
            let f = |i| {
                p.real_or(i, 0.0)
                    .ok()
                    .map(|x| (x / 100.0).clamp(0.0, 1.0) as f32)
            };
            Some([f(0)?, f(1)?, f(2)?, 1.0])
        } else {
            standard_colour(e.color)
        }
    }

    fn name(&self, e: &Entity) -> String {
        self.names.get(&e.de).cloned().unwrap_or_else(|| {
            let l = e.label.trim();
            if l.is_empty() {
                String::new()
            } else if e.subscript != 0 {
                format!("{l}{}", e.subscript)
            } else {
                l.to_string()
            }
        })
    }

    /// One independent entity into `group`.
    fn entity(&mut self, e: &'f Entity, group: &mut Group) {
        match e.kind {
            144 | 143 => {
                let f = self.loose_face(e);
                group.loose.push(f);
            }
            128 | 114 | 118 | 120 | 122 | 140 => {
                let f = self.bare_face(e);
                group.loose.push(f);
            }
            108 if e.form != 0 => {
                let f = self.bounded_plane(e);
                group.loose.push(f);
            }
            510 => {
                let f = self.brep_face(e, true);
                group.loose.push(f);
            }
            514 => match self.brep_shell(e, true) {
                Ok((faces, closed)) => group.shells.push((faces, closed, e.de)),
                Err(m) => self.m.errors.push(diag(e, m)),
            },
            186 => {
                if let Err(m) = self.solid(e, group) {
                    self.m.errors.push(diag(e, m));
                }
            }
            408 => {
                if let Err(m) = self.instance(e, group) {
                    self.m.errors.push(diag(e, m));
                }
            }
            _ => {}
        }
    }

    /// A surface, read once per entity.
    fn surface(&mut self, de: i64) -> Result<ReadSurface, String> {
        let key = de.unsigned_abs() as u32;
        if let Some(s) = self.surfaces.get(&key) {
            return Ok(*s);
        }
        let SurfaceDef {
            surface,
            uv,
            bounds,
        } = self.g.surface(de, 0)?;
        let sid = self.m.add_surface(surface);
        self.surfaces.insert(key, (sid, uv, bounds));
        Ok((sid, uv, bounds))
    }

    fn pending(&self, e: &Entity, surface: SurfaceId) -> Pending {
        Pending {
            de: e.de,
            surface,
            same_sense: true,
            loops: vec![],
            by_area: true,
            name: self.name(e),
            color: self.colour(e),
            error: None,
        }
    }

    /// A face kept with its error (on a placeholder plane when its surface failed).
    fn failed(&mut self, e: &Entity, surface: Option<SurfaceId>, message: String) -> Pending {
        let sid = surface.unwrap_or_else(|| {
            self.m.add_surface(Surface::Plane {
                frame: crate::geom::Frame::WORLD,
            })
        });
        let mut p = self.pending(e, sid);
        p.error = Some(message);
        p
    }

    /// A trimmed (144) or bounded (143) surface.
    fn loose_face(&mut self, e: &'f Entity) -> Pending {
        let p = Params::of(e);
        let sptr = if e.kind == 144 { p.int(0) } else { p.int(1) };
        let surface = match sptr.map_err(|m| about(e, m)).and_then(|s| self.surface(s)) {
            Ok(s) => s,
            Err(m) => return self.failed(e, None, m),
        };
        match self.loose_loops(e, surface) {
            Ok(loops) => {
                let mut f = self.pending(e, surface.0);
                f.loops = loops;
                f
            }
            Err(m) => self.failed(e, Some(surface.0), m),
        }
    }

    fn loose_loops(
        &mut self,
        e: &'f Entity,
        (sid, uv, bounds): ReadSurface,
    ) -> Result<Vec<RawLoop>, String> {
        let p = Params::of(e);
        let err = |m: String| about(e, m);
        let mut loops = Vec::new();
        if e.kind == 144 {
            let n1 = p.int(1).map_err(err)?;
            let n2 = p.count(2, p.len()).map_err(err)?;
            let outer = p.int_or(3, 0).map_err(err)?;
            if n1 != 0 && outer != 0 {
                loops.push(self.curve_on_surface(e, outer, sid, uv)?);
            } else if n2 > 0 || bounds.is_some() {
                loops.push(self.rectangle(sid, bounds)?);
            }
            for i in 0..n2 {
                let b = p.int(4 + i).map_err(err)?;
                loops.push(self.curve_on_surface(e, b, sid, uv)?);
            }
        } else {
            let n = p.count(2, p.len()).map_err(err)?;
            for i in 0..n {
                let b = p.int(3 + i).map_err(err)?;
                loops.push(self.boundary(e, b, sid, uv)?);
            }
        }
        Ok(loops)
    }

    /// A face on a surface entity by itself: its natural bounds (or the rectangle the entity
    /// states, a partial revolution's).
    fn bare_face(&mut self, e: &'f Entity) -> Pending {
        match self.surface(e.de as i64) {
            Ok((sid, _, bounds)) => {
                let mut f = self.pending(e, sid);
                // The rectangle's sides are edges, so that bare surfaces sew to each other;
                // where the surface is unbounded, or a side collapses to a point (a pole, which
                // the loop builder's natural bounds make a pole segment), the natural bounds.
                if bounds.is_none() && self.has_pole_side(sid) {
                    return f;
                }
                match self.rectangle(sid, bounds) {
                    Ok(l) => f.loops = vec![l],
                    Err(m) if bounds.is_some() => f.error = Some(about(e, m)),
                    Err(_) => {}
                }
                f
            }
            Err(m) => self.failed(e, None, m),
        }
    }

    /// A bounded plane (108 form 1): the plane inside its bounding curve.
    fn bounded_plane(&mut self, e: &'f Entity) -> Pending {
        let p = Params::of(e);
        let (sid, uv, _) = match self.surface(e.de as i64) {
            Ok(s) => s,
            Err(m) => return self.failed(e, None, m),
        };
        let ptr = p.int_or(4, 0).unwrap_or(0);
        if ptr == 0 {
            return self.failed(e, Some(sid), about(e, "a bounded plane without its curve"));
        }
        let result = if self.g.file.entity(ptr).is_some_and(|c| c.kind == 142) {
            self.curve_on_surface(e, ptr, sid, uv)
        } else {
            self.g
                .pieces(ptr, Space::Model, 0)
                .and_then(|pieces| self.chain(pieces))
        };
        match result {
            Ok(l) => {
                let mut f = self.pending(e, sid);
                f.loops = vec![l];
                f
            }
            Err(m) => self.failed(e, Some(sid), m),
        }
    }

    /// Whether a side of the surface's natural range maps to one point.
    fn has_pole_side(&self, sid: SurfaceId) -> bool {
        let s = &self.m.surfaces[sid.index()];
        let [(u0, u1), (v0, v1)] = s.natural_range();
        if ![u0, u1, v0, v1].iter().all(|x| x.is_finite()) {
            return false;
        }
        let side = |a: DVec2, b: DVec2| -> f64 {
            let pts: Vec<DVec3> = (0..=8)
                .map(|i| {
                    let q = a.lerp(b, i as f64 / 8.0);
                    s.point(q.x, q.y)
                })
                .collect();
            pts.windows(2).map(|w| w[0].distance(w[1])).sum()
        };
        let c = [
            DVec2::new(u0, v0),
            DVec2::new(u1, v0),
            DVec2::new(u1, v1),
            DVec2::new(u0, v1),
        ];
        let lengths: Vec<f64> = (0..4).map(|i| side(c[i], c[(i + 1) % 4])).collect();
        let longest = lengths.iter().copied().fold(0.0, f64::max);
        lengths.iter().any(|l| *l <= 1e-9 * longest)
    }

    /// The loop of a (u, v) rectangle on a surface, as edges along its iso-lines.
    fn rectangle(
        &mut self,
        sid: SurfaceId,
        bounds: Option<[(f64, f64); 2]>,
    ) -> Result<RawLoop, String> {
        let s = self.m.surfaces[sid.index()].clone();
        let [(u0, u1), (v0, v1)] = bounds.unwrap_or_else(|| s.natural_range());
        if ![u0, u1, v0, v1].iter().all(|x| x.is_finite()) {
            return Err("the surface is unbounded and the face states no bounds".into());
        }
        let corners = [
            DVec2::new(u0, v0),
            DVec2::new(u1, v0),
            DVec2::new(u1, v1),
            DVec2::new(u0, v1),
        ];
        let pieces = (0..4)
            .map(|i| {
                let (a, b) = (corners[i], corners[(i + 1) % 4]);
                Piece {
                    curve: Curve::OnSurface {
                        surface: s.clone(),
                        pcurve: Box::new(Curve::Line {
                            origin: a.extend(0.0),
                            dir: (b - a).extend(0.0),
                        }),
                    },
                    t0: 0.0,
                    t1: 1.0,
                }
            })
            .collect();
        self.chain(pieces)
    }

    /// A curve on a parametric surface (142) as one loop.
    fn curve_on_surface(
        &mut self,
        face: &Entity,
        de: i64,
        sid: SurfaceId,
        uv: UvMap,
    ) -> Result<RawLoop, String> {
        let c = self.g.entity(face, de)?;
        if c.kind != 142 {
            return Err(about(
                face,
                format!(
                    "its boundary {de} is a {} ({}), not a 142",
                    c.kind,
                    type_name(c.kind)
                ),
            ));
        }
        let p = Params::of(c);
        let err = |m: String| about(c, m);
        let b = p.int_or(2, 0).map_err(err)?;
        let cm = p.int_or(3, 0).map_err(err)?;
        let pref = p.int_or(4, 0).map_err(err)?;
        let use_uv = b != 0 && uv != UvMap::Unknown && (pref != 2 || cm == 0);
        let pieces = if use_uv {
            self.uv_pieces(b, sid, uv)?
        } else if cm != 0 {
            self.g.pieces(cm, Space::Model, 0)?
        } else if b != 0 {
            let kind = self.m.surfaces[sid.index()].kind();
            return Err(about(
                c,
                format!(
                    "only a parameter-space curve is given, on a {} surface whose \
                     parametrisation this reader does not share with the writer",
                    kind.name()
                ),
            ));
        } else {
            return Err(about(
                c,
                "neither a parameter-space nor a model-space curve",
            ));
        };
        self.chain(pieces)
    }

    /// A parameter-space curve's pieces as curves on the surface.
    fn uv_pieces(&self, de: i64, sid: SurfaceId, uv: UvMap) -> Result<Vec<Piece>, String> {
        let s = self.m.surfaces[sid.index()].clone();
        let map = match uv {
            UvMap::Affine { scale, offset } => DAffine3::from_scale_rotation_translation(
                scale.extend(1.0),
                glam::DQuat::IDENTITY,
                offset.extend(0.0),
            ),
            _ => DAffine3::IDENTITY,
        };
        self.g
            .pieces(de, Space::Parameter, 0)?
            .into_iter()
            .map(|p| {
                Ok(Piece {
                    curve: Curve::OnSurface {
                        surface: s.clone(),
                        pcurve: Box::new(super::geometry::moved_curve(p.curve, &map)?),
                    },
                    ..p
                })
            })
            .collect()
    }

    /// A boundary entity (141) of a bounded surface as one loop, each curve run the way its
    /// sense says (its parameter-space curves where those are preferred and map onto the
    /// surface, else its model-space curves).
    fn boundary(
        &mut self,
        face: &Entity,
        de: i64,
        sid: SurfaceId,
        uv: UvMap,
    ) -> Result<RawLoop, String> {
        let b = self.g.entity(face, de)?;
        if b.kind != 141 {
            return Err(about(face, format!("its boundary {de} is not a 141")));
        }
        let p = Params::of(b);
        let err = |m: String| about(b, m);
        let kind = p.int_or(0, 0).map_err(err)?;
        // 141's preference numbers run the other way from 142's: 1 model space, 2 parameter
        // space, 3 either. The parameter-space curves only where they are preferred: where
        // both are given as equal, they can disagree (Rhino 2001's VZ-387: by 100 mm), and the
        // model-space curves are what neighbours share.
        let pref = p.int_or(1, 0).map_err(err)?;
        let use_uv = kind == 1 && uv != UvMap::Unknown && pref == 2;
        let n = p.count(3, p.len()).map_err(err)?;
        let mut pieces = Vec::new();
        let mut at = 4;
        for _ in 0..n {
            let crv = p.int(at).map_err(err)?;
            let sense = p.int_or(at + 1, 1).map_err(err)?;
            let k = p.count(at + 2, p.len()).map_err(err)?;
            let mut list = Vec::new();
            if use_uv && k > 0 {
                for i in 0..k {
                    let c = p.int(at + 3 + i).map_err(err)?;
                    list.extend(self.uv_pieces(c, sid, uv)?);
                }
            } else {
                list = self.g.pieces(crv, Space::Model, 0)?;
            }
            at += 3 + k;
            if sense == 2 {
                list.reverse();
                for q in &mut list {
                    std::mem::swap(&mut q.t0, &mut q.t1);
                }
            }
            pieces.extend(list);
        }
        self.chain(pieces)
    }

    /// Pieces head to tail as one loop of new edges; the joints are the loop's vertices
    /// (one vertex where pieces meet at the same point).
    fn chain(&mut self, pieces: Vec<Piece>) -> Result<RawLoop, String> {
        if pieces.is_empty() {
            return Err("an empty boundary".into());
        }
        let size = pieces
            .iter()
            .flat_map(|p| [p.curve.point(p.t0), p.curve.point(p.t1)])
            .collect::<Vec<_>>();
        let tol = (1e-7 * crate::geom::bbox_diagonal(size.iter().copied())).max(1e-9);
        let mut made: Vec<VertexId> = Vec::new();
        let mut uses = Vec::new();
        let n = pieces.len();
        let starts: Vec<DVec3> = pieces.iter().map(|p| p.curve.point(p.t0)).collect();
        let mut vertex_at = |m: &mut Model, p: DVec3| {
            if let Some(v) = made
                .iter()
                .find(|v| m.vertices[v.index()].point.distance(p) <= tol)
            {
                *v
            } else {
                let v = m.add_vertex(p, None);
                made.push(v);
                v
            }
        };
        let joints: Vec<VertexId> = starts.iter().map(|p| vertex_at(&mut self.m, *p)).collect();
        for (i, piece) in pieces.into_iter().enumerate() {
            let start = joints[i];
            let end = joints[(i + 1) % n];
            if start == end
                && piece
                    .curve
                    .point(piece.t0)
                    .distance(piece.curve.point(0.5 * (piece.t0 + piece.t1)))
                    <= tol
            {
                // A piece of no length (a pole's side of a rectangle, a writer's dot).
                continue;
            }
            let cid = self.m.add_curve(piece.curve);
            let eid = self.m.add_edge(Edge {
                curve: cid,
                t_start: piece.t0,
                t_end: piece.t1,
                start,
                end,
                step_id: None,
                pcurves: vec![],
            });
            uses.push((eid, true));
        }
        if uses.is_empty() {
            return Err("the boundary has no length".into());
        }
        Ok(RawLoop::Edges(uses))
    }

    // ---- B-rep --------------------------------------------------------------------------

    fn vertex(&mut self, from: &Entity, list: i64, index: i64) -> Result<VertexId, String> {
        let key = (list.unsigned_abs() as u32, index as usize);
        if let Some(v) = self.brep_vertices.get(&key) {
            return Ok(*v);
        }
        let l = self.g.entity(from, list)?;
        if l.kind != 502 {
            return Err(about(from, format!("{list} is not a vertex list (502)")));
        }
        let p = Params::of(l);
        let n = p.count(0, p.len()).map_err(|m| about(l, m))?;
        if index < 1 || index as usize > n {
            return Err(about(l, format!("vertex {index} of {n}")));
        }
        let q = p
            .vec3(1 + 3 * (index as usize - 1))
            .map_err(|m| about(l, m))?;
        let q = self.g.placement(l, Space::Model)?.transform_point3(q);
        // One vertex per point: writers list a point again in each shell's or edge list's
        // vertex list (CATIA V5), where the loops still meet there.
        let bits = [q.x.to_bits(), q.y.to_bits(), q.z.to_bits()];
        let v = match self.vertex_at.get(&bits) {
            Some(v) => *v,
            None => {
                let v = self.m.add_vertex(q, None);
                self.vertex_at.insert(bits, v);
                v
            }
        };
        self.brep_vertices.insert(key, v);
        Ok(v)
    }

    fn edge(&mut self, from: &Entity, list: i64, index: i64) -> Result<EdgeId, String> {
        let key = (list.unsigned_abs() as u32, index as usize);
        if let Some((e, err)) = self.brep_edges.get(&key) {
            return match err {
                None => Ok(*e),
                Some(m) => Err(m.clone()),
            };
        }
        let result = self.edge_inner(from, list, index);
        match &result {
            Ok(e) => self.brep_edges.insert(key, (*e, None)),
            Err(m) => self.brep_edges.insert(key, (EdgeId(0), Some(m.clone()))),
        };
        result
    }

    fn edge_inner(&mut self, from: &Entity, list: i64, index: i64) -> Result<EdgeId, String> {
        let l = self.g.entity(from, list)?;
        if l.kind != 504 {
            return Err(about(from, format!("{list} is not an edge list (504)")));
        }
        let p = Params::of(l);
        let err = |m: String| about(l, m);
        let n = p.count(0, p.len()).map_err(err)?;
        if index < 1 || index as usize > n {
            return Err(about(l, format!("edge {index} of {n}")));
        }
        let at = 1 + 5 * (index as usize - 1);
        let crv = p.int(at).map_err(err)?;
        let start = self.vertex(l, p.int(at + 1).map_err(err)?, p.int(at + 2).map_err(err)?)?;
        let end = self.vertex(l, p.int(at + 3).map_err(err)?, p.int(at + 4).map_err(err)?)?;
        let piece = self.g.curve(crv, Space::Model)?;
        let (ps, pe) = (
            self.m.vertices[start.index()].point,
            self.m.vertices[end.index()].point,
        );
        let (t0, t1) = vertex_params(&piece, ps, pe, start == end);
        let cid = self.m.add_curve(piece.curve);
        Ok(self.m.add_edge(Edge {
            curve: cid,
            t_start: t0,
            t_end: t1,
            start,
            end,
            step_id: Some(l.de as u64),
            pcurves: vec![],
        }))
    }

    /// A loop (508): edge uses run the way their flags say, or one vertex.
    fn brep_loop(&mut self, face: &Entity, de: i64) -> Result<RawLoop, String> {
        let l = self.g.entity(face, de)?;
        if l.kind != 508 {
            return Err(about(face, format!("its loop {de} is not a 508")));
        }
        let p = Params::of(l);
        let err = |m: String| about(l, m);
        let n = p.count(0, p.len()).map_err(err)?;
        let mut at = 1;
        let mut uses = Vec::new();
        let mut vertex = None;
        for _ in 0..n {
            let kind = p.int(at).map_err(err)?;
            let list = p.int(at + 1).map_err(err)?;
            let index = p.int(at + 2).map_err(err)?;
            let agrees = p.int_or(at + 3, 1).map_err(err)? != 0;
            let k = p.count(at + 4, p.len()).map_err(err)?;
            at += 5 + 2 * k;
            if kind == 1 {
                vertex = Some(self.vertex(l, list, index)?);
            } else {
                uses.push((self.edge(l, list, index)?, agrees));
            }
        }
        match (uses.is_empty(), vertex) {
            (true, Some(v)) => Ok(RawLoop::Vertex(v)),
            (true, None) => Err(about(l, "an empty loop")),
            _ => Ok(RawLoop::Edges(uses)),
        }
    }

    /// A B-rep face (510), its sense `agrees` with its surface's normal or not.
    fn brep_face(&mut self, e: &'f Entity, agrees: bool) -> Pending {
        let p = Params::of(e);
        let surface = match p
            .int(0)
            .map_err(|m| about(e, m))
            .and_then(|s| self.surface(s))
        {
            Ok(s) => s,
            Err(m) => return self.failed(e, None, m),
        };
        let mut f = self.pending(e, surface.0);
        f.same_sense = agrees;
        f.by_area = false;
        let n = match p.count(1, p.len()) {
            Ok(n) => n,
            Err(m) => return self.failed(e, Some(surface.0), about(e, m)),
        };
        for i in 0..n {
            match p
                .int(3 + i)
                .map_err(|m| about(e, m))
                .and_then(|l| self.brep_loop(e, l))
            {
                Ok(l) => f.loops.push(l),
                Err(m) => return self.failed(e, Some(surface.0), m),
            }
        }
        f
    }

    /// A shell (514): its faces with their orientation flags (flipped all when `agrees` is
    /// false), and whether it is declared closed (form 1).
    fn brep_shell(&mut self, e: &'f Entity, agrees: bool) -> Result<(Vec<Pending>, bool), String> {
        let p = Params::of(e);
        let err = |m: String| about(e, m);
        let n = p.count(0, p.len()).map_err(err)?;
        let mut faces = Vec::new();
        for i in 0..n {
            let fde = p.int(1 + 2 * i).map_err(err)?;
            let of = p.int_or(2 + 2 * i, 1).map_err(err)? != 0;
            let fe = self.g.entity(e, fde)?;
            if fe.kind != 510 {
                return Err(about(e, format!("its face {fde} is not a 510")));
            }
            faces.push(self.brep_face(fe, of == agrees));
        }
        Ok((faces, e.form == 1))
    }

    /// A solid (186): its outer shell and voids.
    fn solid(&mut self, e: &'f Entity, group: &mut Group) -> Result<(), String> {
        let p = Params::of(e);
        let err = |m: String| about(e, m);
        let mut shells = Vec::new();
        let outer = p.int(0).map_err(err)?;
        let sof = p.int_or(1, 1).map_err(err)? != 0;
        let n = p.count(2, p.len()).map_err(err)?;
        let mut list = vec![(outer, sof)];
        for i in 0..n {
            list.push((
                p.int(3 + 2 * i).map_err(err)?,
                p.int_or(4 + 2 * i, 1).map_err(err)? != 0,
            ));
        }
        for (de, agrees) in list {
            let s = self.g.entity(e, de)?;
            if s.kind != 514 {
                return Err(about(e, format!("its shell {de} is not a 514")));
            }
            let (faces, _) = self.brep_shell(s, agrees)?;
            group.shells.push((faces, true, s.de));
            shells.push(group.shells.len() - 1);
        }
        group.solids.push((self.name(e), shells, e.de));
        Ok(())
    }

    /// A subfigure instance (408): its definition (308) read once, placed.
    fn instance(&mut self, e: &'f Entity, group: &mut Group) -> Result<(), String> {
        let p = Params::of(e);
        let err = |m: String| about(e, m);
        let def = p.int(0).map_err(err)?;
        let d = self.g.entity(e, def)?;
        if d.kind != 308 {
            return Err(about(e, format!("its definition {def} is not a 308")));
        }
        let t = p.vec3(1).map_err(err).unwrap_or(DVec3::ZERO);
        let s = p.real_or(4, 1.0).map_err(err)?;
        let s = if s == 0.0 { 1.0 } else { s };
        // x -> s x + t in file units, then the instance's own transformation, in mm.
        let local = DAffine3::from_scale(DVec3::splat(s));
        let local = DAffine3::from_translation(t) * local;
        let own = self.g.own_transform(e)?;
        let u = DAffine3::from_scale(DVec3::splat(self.g.unit));
        let placement = u * own * local * u.inverse();
        let name = {
            let n = self.name(e);
            if n.is_empty() {
                Params::of(d).string(1)
            } else {
                n
            }
        };
        group.instances.push((d.de, placement, name));
        Ok(())
    }

    /// A subfigure definition's entities as a group.
    fn definition(&mut self, d: &'f Entity) -> Group {
        let p = Params::of(d);
        let mut g = Group {
            name: {
                let n = p.string(1);
                if n.trim().is_empty() {
                    format!("subfigure {}", d.de)
                } else {
                    n
                }
            },
            ..Default::default()
        };
        let n = p.count(2, p.len()).unwrap_or(0);
        for i in 0..n {
            let Ok(de) = p.int(3 + i) else { continue };
            match self.g.entity(d, de) {
                Ok(e) => self.entity(e, &mut g),
                Err(m) => self.m.errors.push(diag(d, m)),
            }
        }
        g
    }

    // ---- assembling ---------------------------------------------------------------------

    /// A group's faces built into parts (one per solid, per B-rep shell, per sewn shell of
    /// loose faces) and its instances' parts placed: every part the group shows, with its
    /// placement in the group's frame and the instance's name.
    fn finish_group(&mut self, g: Group, defs: &mut HashMap<u32, Vec<Placed>>) -> Vec<Placed> {
        let mut parts = Vec::new();
        let at_origin = |p: PartId| (p, DAffine3::IDENTITY, None);
        let mut g = g;
        // Instances of definitions whose B-rep is not closed by itself (C3D writes each face
        // as a solid, in two subfigures placed together) are copied into this group, placed,
        // to be sewn with its faces; every other definition stays instanced.
        if self.sew == Sew::Auto {
            let instances = std::mem::take(&mut g.instances);
            for (def, placement, name) in instances {
                let dg = self.def_group(def);
                let mut flat = Vec::new();
                if self.is_open(&dg, 0) && self.flatten(&dg, placement, 0, &mut flat).is_ok() {
                    g.loose.append(&mut flat);
                } else {
                    g.instances.push((def, placement, name));
                }
            }
        }
        // B-rep whose shells have free edges (C3D writes each face as a solid of its own) is
        // sewn with the loose faces: its faces may close only together with others.
        if self.sew == Sew::Auto {
            let open: Vec<bool> = g
                .shells
                .iter()
                .map(|(faces, _, _)| {
                    let loops: Vec<Vec<RawLoop>> = faces.iter().map(|f| f.loops.clone()).collect();
                    sew::has_free_edges(&self.m, &loops)
                })
                .collect();
            let solids = std::mem::take(&mut g.solids);
            let mut moved = vec![false; g.shells.len()];
            for (name, shells, de) in solids {
                if shells.iter().any(|s| open[*s]) {
                    for s in shells {
                        moved[s] = true;
                    }
                } else {
                    g.solids.push((name, shells, de));
                }
            }
            for (s, faces) in g.shells.iter_mut().enumerate() {
                if moved[s] || (open[s] && !g.solids.iter().any(|x| x.1.contains(&s))) {
                    moved[s] = true;
                    g.loose.append(&mut faces.0);
                }
            }
            // Shells left empty are dropped; the solids' indices are remapped.
            let keep: Vec<usize> = (0..g.shells.len()).filter(|s| !moved[*s]).collect();
            let index: HashMap<usize, usize> = keep
                .iter()
                .enumerate()
                .map(|(new, old)| (*old, new))
                .collect();
            let shells = std::mem::take(&mut g.shells);
            g.shells = shells
                .into_iter()
                .enumerate()
                .filter(|(s, _)| !moved[*s])
                .map(|(_, x)| x)
                .collect();
            for solid in &mut g.solids {
                for s in &mut solid.1 {
                    *s = index[s];
                }
            }
        }
        // Solids first, then loose B-rep shells.
        let mut shell_faces: Vec<Option<(Vec<Pending>, bool, u32)>> =
            g.shells.into_iter().map(Some).collect();
        for (name, shells, de) in g.solids {
            let mut ids = Vec::new();
            for s in shells {
                let (faces, closed, sde) = shell_faces[s].take().expect("a shell in one solid");
                let (faces, tight) = self.build_shell(faces);
                ids.push(self.add_shell(faces, closed && tight, sde));
            }
            let name = if name.is_empty() {
                g.name.clone()
            } else {
                name
            };
            parts.push(at_origin(self.add_part(name, ids, de)));
        }
        for (faces, closed, sde) in shell_faces.into_iter().flatten() {
            let (faces, tight) = self.build_shell(faces);
            let id = self.add_shell(faces, closed && tight, sde);
            parts.push(at_origin(self.add_part(g.name.clone(), vec![id], sde)));
        }
        if !g.loose.is_empty() {
            let groups = self.sew_loose(g.loose);
            let many = groups.len() > 1;
            for (k, (faces, closed)) in groups.into_iter().enumerate() {
                let id = self.add_shell(faces, closed, 0);
                let name = if many {
                    format!("{} shell {}", g.name, k + 1)
                } else {
                    g.name.clone()
                };
                parts.push(at_origin(self.add_part(name, vec![id], 0)));
            }
        }
        for (def, placement, name) in g.instances {
            let placed = match defs.get(&def) {
                Some(p) => p.clone(),
                None => {
                    let group = self.def_group(def);
                    // A definition that holds an instance of itself shows nothing the second
                    // time (no endless nesting).
                    defs.insert(def, Vec::new());
                    let p = self.finish_group(group, defs);
                    defs.insert(def, p.clone());
                    p
                }
            };
            for (part, inner, inner_name) in placed {
                let label = match (&inner_name, name.is_empty()) {
                    (Some(i), false) => Some(format!("{name}/{i}")),
                    (Some(i), true) => Some(i.clone()),
                    (None, false) => Some(name.clone()),
                    (None, true) => None,
                };
                parts.push((part, placement * inner, label));
            }
        }
        parts
    }

    /// A subfigure definition's entities, read once.
    fn def_group(&mut self, def: u32) -> Group {
        if let Some(g) = self.def_groups.get(&def) {
            return g.clone();
        }
        let d = self.g.file.entity(def as i64).expect("checked when read");
        // Marked first: a definition that holds an instance of itself reads as empty there.
        self.def_groups.insert(def, Group::default());
        let g = self.definition(d);
        self.def_groups.insert(def, g.clone());
        g
    }

    /// Whether a definition holds B-rep shells that leave free edges by themselves (solids
    /// written in pieces), or an instance of such a definition. Loose faces are sewn within
    /// their definition and stay instanced (a part of trimmed surfaces placed many times).
    fn is_open(&mut self, g: &Group, depth: u32) -> bool {
        if depth > 16 {
            return false;
        }
        for (faces, _, _) in &g.shells {
            let loops: Vec<Vec<RawLoop>> = faces.iter().map(|f| f.loops.clone()).collect();
            if sew::has_free_edges(&self.m, &loops) {
                return true;
            }
        }
        for (def, _, _) in &g.instances {
            let dg = self.def_group(*def);
            if self.is_open(&dg, depth + 1) {
                return true;
            }
        }
        false
    }

    /// A definition's faces (and its instances', placed), copied into model space by `t`.
    fn flatten(
        &mut self,
        g: &Group,
        t: DAffine3,
        depth: u32,
        out: &mut Vec<Pending>,
    ) -> Result<(), String> {
        if depth > 16 {
            return Err("subfigures nest too deeply".into());
        }
        let mut copies = Copies::default();
        for p in g
            .loose
            .iter()
            .chain(g.shells.iter().flat_map(|s| s.0.iter()))
        {
            out.push(self.moved_pending(p, &t, &mut copies)?);
        }
        for (def, placement, _) in &g.instances {
            let dg = self.def_group(*def);
            self.flatten(&dg, t * *placement, depth + 1, out)?;
        }
        Ok(())
    }

    /// A pending face with its surface, edges and vertices copied, moved by `t` (each copied
    /// once per placement: `copies`).
    fn moved_pending(
        &mut self,
        p: &Pending,
        t: &DAffine3,
        copies: &mut Copies,
    ) -> Result<Pending, String> {
        let surface = match copies.surfaces.get(&p.surface) {
            Some(s) => *s,
            None => {
                let s = super::geometry::moved_surface(
                    (*self.m.surfaces[p.surface.index()]).clone(),
                    t,
                )?;
                let id = self.m.add_surface(s);
                copies.surfaces.insert(p.surface, id);
                id
            }
        };
        let mut vertex = |m: &mut Model, v: VertexId| {
            *copies.vertices.entry(v).or_insert_with(|| {
                m.add_vertex(t.transform_point3(m.vertices[v.index()].point), None)
            })
        };
        let mut loops = Vec::with_capacity(p.loops.len());
        for l in &p.loops {
            loops.push(match l {
                RawLoop::Vertex(v) => RawLoop::Vertex(vertex(&mut self.m, *v)),
                RawLoop::Edges(list) => {
                    let mut uses = Vec::with_capacity(list.len());
                    for (e, fwd) in list {
                        let id = match copies.edges.get(e) {
                            Some(id) => *id,
                            None => {
                                let old = self.m.edges[e.index()].clone();
                                let c = super::geometry::moved_curve(
                                    (*self.m.curves[old.curve.index()]).clone(),
                                    t,
                                )?;
                                let curve = self.m.add_curve(c);
                                let (start, end) =
                                    (vertex(&mut self.m, old.start), vertex(&mut self.m, old.end));
                                let id = self.m.add_edge(Edge {
                                    curve,
                                    start,
                                    end,
                                    pcurves: vec![],
                                    ..old
                                });
                                copies.edges.insert(*e, id);
                                id
                            }
                        };
                        uses.push((id, *fwd));
                    }
                    RawLoop::Edges(uses)
                }
            });
        }
        Ok(Pending {
            surface,
            loops,
            ..p.clone()
        })
    }

    fn add_shell(&mut self, faces: Vec<FaceId>, closed: bool, de: u32) -> ShellId {
        self.m.shells.push(Shell {
            faces,
            closed,
            step_id: (de != 0).then_some(de as u64),
        });
        ShellId(self.m.shells.len() as u32 - 1)
    }

    fn add_part(&mut self, name: String, shells: Vec<ShellId>, de: u32) -> PartId {
        self.m.parts.push(Part {
            name,
            shells,
            step_id: (de != 0).then_some(de as u64),
        });
        PartId(self.m.parts.len() as u32 - 1)
    }

    /// Loose faces sewn, grouped into shells by the edges they now share.
    fn sew_loose(&mut self, faces: Vec<Pending>) -> Vec<(Vec<FaceId>, bool)> {
        let mut faces = faces;
        let mut loops: Vec<Vec<RawLoop>> = faces
            .iter_mut()
            .map(|f| std::mem::take(&mut f.loops))
            .collect();
        if self.sew == Sew::Auto {
            self.sew_raw(&mut loops);
        }
        let groups = sew::shells(&self.m, &loops);
        if let Some(r) = &mut self.m.sewing {
            r.shells += groups.len();
            r.closed_shells += groups.iter().filter(|g| g.1).count();
        }
        for (f, l) in faces.iter_mut().zip(loops) {
            f.loops = l;
        }
        let ids: Vec<FaceId> = faces.into_iter().map(|f| self.build(f)).collect();
        groups
            .into_iter()
            .map(|(members, closed)| {
                let shell: Vec<FaceId> = members.into_iter().map(|i| ids[i]).collect();
                sew::orient(&mut self.m, &shell);
                (shell, closed)
            })
            .collect()
    }

    fn sew_raw(&mut self, loops: &mut [Vec<RawLoop>]) {
        let pts = loops
            .iter()
            .flatten()
            .filter_map(|l| match l {
                RawLoop::Edges(v) => Some(v),
                _ => None,
            })
            .flatten()
            .map(|(e, _)| self.m.vertices[self.m.edges[e.index()].start.index()].point);
        let diag = crate::geom::bbox_diagonal(pts);
        let (d, capped) = sew::distance_for(self.m.tolerance, diag);
        let r = sew::sew(&mut self.m, loops, d);
        let total = self.m.sewing.get_or_insert_with(|| sew::SewReport {
            distance: d,
            capped,
            ..Default::default()
        });
        total.distance = total.distance.max(d);
        total.capped |= capped;
        total.free_edges_before += r.free_edges_before;
        total.vertices_joined += r.vertices_joined;
        total.edges_split += r.edges_split;
        total.edges_joined += r.edges_joined;
        total.free_edges += r.free_edges;
        total.free_length += r.free_length;
    }

    /// A B-rep shell's faces built, sewn first where some of their edges are free (a seam
    /// written as two edges, a shell whose faces list their own edges).
    /// Returns the faces and whether every edge is used twice (a shell declared closed with
    /// free edges left is not closed, whatever the file says).
    fn build_shell(&mut self, faces: Vec<Pending>) -> (Vec<FaceId>, bool) {
        let mut faces = faces;
        let mut loops: Vec<Vec<RawLoop>> = faces
            .iter_mut()
            .map(|f| std::mem::take(&mut f.loops))
            .collect();
        if self.sew == Sew::Auto && sew::has_free_edges(&self.m, &loops) {
            self.sew_raw(&mut loops);
        }
        let tight = !sew::has_free_edges(&self.m, &loops);
        let ids = faces
            .into_iter()
            .zip(loops)
            .map(|(mut f, l)| {
                f.loops = l;
                self.build(f)
            })
            .collect();
        (ids, tight)
    }

    /// A pending face's loops built in (u, v), the face added.
    fn build(&mut self, f: Pending) -> FaceId {
        let mut error = f.error.clone();
        let mut loops = Vec::new();
        let mut inside = Vec::new();
        let mut same_sense = f.same_sense;
        if error.is_none() {
            match self.face_loops(&f) {
                Ok((fl, sense)) => {
                    for w in fl.warnings {
                        if f.by_area
                            && (w.contains("disagrees with its loops")
                                || w.contains("runs the same way"))
                        {
                            continue;
                        }
                        self.m.warnings.push(Diagnostic {
                            entity: Some(f.de as u64),
                            entity_type: Some(self.type_of(f.de)),
                            message: w,
                        });
                    }
                    loops = fl.loops;
                    inside = fl.inside_curves;
                    same_sense = sense;
                    if f.by_area {
                        for (li, l) in loops.iter_mut().enumerate() {
                            if (l.uv_area > 0.0) != (li == 0) {
                                *l = reverse_loop(l);
                            }
                        }
                        same_sense = true;
                    }
                }
                Err(m) => error = Some(format!("entity {}: {m}", f.de)),
            }
        }
        if let Some(m) = &error {
            self.m.errors.push(Diagnostic {
                entity: Some(f.de as u64),
                entity_type: Some(self.type_of(f.de)),
                message: m.clone(),
            });
        }
        self.m.faces.push(Face {
            surface: f.surface,
            same_sense,
            loops,
            inside_curves: inside,
            inside_vertices: vec![],
            step_id: Some(f.de as u64),
            name: f.name,
            color: f.color,
            error,
            metric: None,
            piece_of: None,
        });
        FaceId(self.m.faces.len() as u32 - 1)
    }

    /// A face's loops built in (u, v), with its sense. A B-rep face turned over by its
    /// shell's flag may have its loops written about its own normal (CATIA V5) or about its
    /// surface's (OpenCASCADE's writer): the first is tried, and where the builder finds the
    /// loops against the flag the second, whose loops are then turned with the face; the
    /// flag decides the sense either way.
    fn face_loops(
        &mut self,
        f: &Pending,
    ) -> Result<(crate::model::loops::FaceLoops, bool), String> {
        let odd = |fl: &crate::model::loops::FaceLoops| {
            fl.warnings
                .iter()
                .any(|w| w.contains("disagrees with its loops") || w.contains("runs the same way"))
        };
        let sizes = (
            self.m.vertices.len(),
            self.m.curves.len(),
            self.m.edges.len(),
        );
        let first = build_face_loops(&mut self.m, f.surface, f.same_sense, &f.loops);
        let retry = !f.by_area && !f.same_sense;
        match first {
            Ok(fl) if !(retry && odd(&fl)) => {
                let sense = fl.same_sense;
                Ok((fl, sense))
            }
            first => {
                if !retry {
                    return first.map(|fl| {
                        let sense = fl.same_sense;
                        (fl, sense)
                    });
                }
                // What the first attempt added (cuts, seams) is taken back.
                self.m.vertices.truncate(sizes.0);
                self.m.curves.truncate(sizes.1);
                self.m.edges.truncate(sizes.2);
                let mut second = build_face_loops(&mut self.m, f.surface, true, &f.loops)?;
                for l in second.loops.iter_mut() {
                    *l = reverse_loop(l);
                }
                second
                    .warnings
                    .retain(|w| !w.contains("disagrees with its loops"));
                Ok((second, false))
            }
        }
    }

    fn type_of(&self, de: u32) -> String {
        self.g
            .file
            .entity(de as i64)
            .map(|e| format!("{} {}", e.kind, type_name(e.kind)))
            .unwrap_or_default()
    }
}

/// Where on `piece` an edge between vertices at `ps` and `pe` runs: the piece's own ends
/// where the vertices sit there (or the other way round), else the vertices projected, near
/// the ends they stand for (a periodic curve's projection is taken in the copy of its period
/// next to the piece's end, so an arc from angle 0 that a vertex just below 0 ends is not
/// read as the other half of the circle).
fn vertex_params(piece: &Piece, ps: DVec3, pe: DVec3, closed: bool) -> (f64, f64) {
    let c = &piece.curve;
    let (a, b) = (c.point(piece.t0), c.point(piece.t1));
    let size = a
        .distance(b)
        .max(c.point(0.5 * (piece.t0 + piece.t1)).distance(a));
    let near = 1e-7 * size.max(1e-9);
    let forward = ps.distance(a) + pe.distance(b) <= ps.distance(b) + pe.distance(a);
    if closed {
        return if forward {
            (piece.t0, piece.t1)
        } else {
            (piece.t1, piece.t0)
        };
    }
    let ends = if forward {
        (piece.t0, piece.t1)
    } else {
        (piece.t1, piece.t0)
    };
    let range = (piece.t0.min(piece.t1), piece.t0.max(piece.t1));
    let at = |p: DVec3, end: f64| {
        if c.point(end).distance(p) <= near {
            return end;
        }
        let t = c.project(p, Some(range));
        match c.period() {
            Some(per) => crate::geom::unwrap_near(t, end, per),
            None => t,
        }
    };
    (at(ps, ends.0), at(pe, ends.1))
}

fn diag(e: &Entity, message: String) -> Diagnostic {
    Diagnostic {
        entity: Some(e.de as u64),
        entity_type: Some(format!("{} {}", e.kind, type_name(e.kind))),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::iges::parse;
    use crate::io::iges::testing::Writer;

    fn model(w: &Writer, sew: Sew) -> Model {
        decode(&parse(&w.bytes(1e-6)).expect("the test file parses"), sew).expect("decodes")
    }

    /// A trimmed plane z = 0 over the polygon `pts`, its boundary a composite of lines.
    fn trimmed_square(w: &mut Writer, pts: &[(f64, f64)]) -> i64 {
        let plane = w.add_sub(108, 0, "0.,0.,1.,0.,0,0.,0.,0.,0.");
        let lines: Vec<String> = (0..pts.len())
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                w.add_sub(
                    110,
                    0,
                    &format!("{:?},{:?},0.,{:?},{:?},0.", a.0, a.1, b.0, b.1),
                )
                .to_string()
            })
            .collect();
        let c = w.add_sub(102, 0, &format!("{},{}", lines.len(), lines.join(",")));
        let on = w.add_sub(142, 0, &format!("0,{plane},0,{c},2"));
        w.add(144, 0, &format!("{plane},1,0,{on}"))
    }

    #[test]
    fn trimmed_surfaces_sharing_a_side_by_position_are_sewn_into_one_shell() {
        let mut w = Writer::default();
        trimmed_square(&mut w, &[(0., 0.), (1., 0.), (1., 1.), (0., 1.)]);
        // The right square's left side stands 1e-5 off, and has a vertex in its middle.
        let g = 1e-5;
        trimmed_square(
            &mut w,
            &[
                (1. + g, 0.),
                (2., 0.),
                (2., 1.),
                (1. + g, 1.),
                (1. + g, 0.5),
            ],
        );
        let m = model(&w, Sew::Auto);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert_eq!((m.faces.len(), m.shells.len(), m.bodies.len()), (2, 1, 1));
        let r = m.sewing.clone().unwrap();
        assert_eq!(
            (r.edges_split, r.edges_joined, r.free_edges),
            (1, 2, 6),
            "{r:?}"
        );
        assert_eq!((r.shells, r.closed_shells), (1, 0));
        // Not sewn: two shells, each face its own.
        let m = model(&w, Sew::Off);
        assert_eq!((m.shells.len(), m.bodies.len()), (2, 2));
        assert!(m.sewing.is_none());
    }

    #[test]
    fn a_subfigure_is_one_part_placed_by_each_instance_with_names_and_colours() {
        let mut w = Writer::default();
        let face = trimmed_square(&mut w, &[(0., 0.), (1., 0.), (1., 1.), (0., 1.)]);
        let name = w.add_sub(406, 15, "1,4HLeft");
        let colour = w.add_sub(314, 0, "50.,25.,100.,6Hviolet");
        // The face's own parameters, then no associativity and one property: its name.
        let params = w.spec(face).params.clone();
        w.spec(face).params = format!("{params},0,1,{name}");
        w.spec(face).status = "00010000";
        w.spec(face).color = -colour;
        let def = w.add(308, 0, &format!("0,4Hpart,1,{face}"));
        w.spec(def).status = "00000200";
        w.add(408, 0, &format!("{def},10.,0.,0.,1."));
        w.add(408, 0, &format!("{def},20.,0.,0.,2."));
        let m = model(&w, Sew::Auto);
        assert_eq!(m.faces.len(), 1, "the definition's face is read once");
        assert_eq!(m.bodies.len(), 2);
        assert_eq!(m.faces[0].name, "Left");
        assert_eq!(m.faces[0].color, Some([0.5, 0.25, 1.0, 1.0]));
        let t: Vec<DVec3> = m.bodies.iter().map(|b| b.placement.translation).collect();
        assert_eq!(
            t,
            vec![DVec3::new(10.0, 0.0, 0.0), DVec3::new(20.0, 0.0, 0.0)]
        );
        // The second instance doubles the size.
        let p = m.bodies[1].placement.transform_point3(DVec3::X);
        assert_eq!(p, DVec3::new(22.0, 0.0, 0.0));
    }

    #[test]
    fn a_brep_cube_is_one_closed_shell_whatever_list_repeats_its_points() {
        // Eight corners written twice (two vertex lists, as CATIA does), twelve edges, six
        // faces on planes, one shell, one solid.
        let c = |i: usize| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64];
        let mut w = Writer::default();
        let corners: Vec<String> = (0..8)
            .map(|i| format!("{:?},{:?},{:?}", c(i)[0], c(i)[1], c(i)[2]))
            .collect();
        let va = w.add_sub(502, 1, &format!("8,{}", corners.join(",")));
        let vb = w.add_sub(502, 1, &format!("8,{}", corners.join(",")));
        let edges: Vec<(usize, usize)> = (0..8)
            .flat_map(|a| [1, 2, 4].map(|bit| (a, a | bit)))
            .filter(|(a, b)| a != b)
            .collect();
        let mut list = Vec::new();
        for (k, (a, b)) in edges.iter().enumerate() {
            let (pa, pb) = (c(*a), c(*b));
            let line = w.add_sub(
                110,
                0,
                &format!(
                    "{:?},{:?},{:?},{:?},{:?},{:?}",
                    pa[0], pa[1], pa[2], pb[0], pb[1], pb[2]
                ),
            );
            // Starts in one vertex list, ends in the other.
            let (sl, el) = if k % 2 == 0 { (va, vb) } else { (vb, va) };
            list.push(format!("{line},{sl},{},{el},{}", a + 1, b + 1));
        }
        let el = w.add_sub(504, 1, &format!("{},{}", edges.len(), list.join(",")));
        // Faces: the corners of each side in order, counter-clockwise seen from outside.
        let sides: [([usize; 4], [f64; 4]); 6] = [
            ([0, 2, 3, 1], [0., 0., -1., 0.]),
            ([4, 5, 7, 6], [0., 0., 1., 1.]),
            ([0, 1, 5, 4], [0., -1., 0., 0.]),
            ([2, 6, 7, 3], [0., 1., 0., 1.]),
            ([0, 4, 6, 2], [-1., 0., 0., 0.]),
            ([1, 3, 7, 5], [1., 0., 0., 1.]),
        ];
        let mut faces = Vec::new();
        for (corners, plane) in sides {
            let s = w.add_sub(
                108,
                0,
                &format!(
                    "{:?},{:?},{:?},{:?},0,0.,0.,0.,0.",
                    plane[0], plane[1], plane[2], plane[3]
                ),
            );
            let mut uses = Vec::new();
            for i in 0..4 {
                let (a, b) = (corners[i], corners[(i + 1) % 4]);
                let k = edges
                    .iter()
                    .position(|e| *e == (a.min(b), a.max(b)))
                    .unwrap();
                let forward = edges[k].0 == a;
                uses.push(format!("0,{el},{},{},0", k + 1, forward as i32));
            }
            let l = w.add_sub(508, 1, &format!("4,{}", uses.join(",")));
            faces.push(w.add_sub(510, 1, &format!("{s},1,1,{l}")));
        }
        let pairs: Vec<String> = faces.iter().map(|f| format!("{f},1")).collect();
        let shell = w.add_sub(514, 1, &format!("6,{}", pairs.join(",")));
        w.add(186, 0, &format!("{shell},1,0"));
        let m = model(&w, Sew::Auto);
        assert!(m.errors.is_empty(), "{:?}", m.errors);
        assert!(m.check().is_empty(), "{:?}", m.check());
        assert_eq!((m.faces.len(), m.edges.len(), m.vertices.len()), (6, 12, 8));
        assert_eq!(m.shells.len(), 1);
        assert!(m.shells[0].closed);
        assert!(m.sewing.is_none(), "a closed B-rep needs no sewing");
    }

    #[test]
    fn what_cannot_be_read_fails_its_face_only_naming_the_entity() {
        let mut w = Writer::default();
        trimmed_square(&mut w, &[(0., 0.), (1., 0.), (1., 1.), (0., 1.)]);
        // A trimmed surface whose surface pointer names nothing.
        w.add(144, 0, "999,1,0,0");
        // A B-spline surface that belongs to another entity is not a face of its own.
        w.add_sub(
            128,
            0,
            "1,1,1,1,0,0,1,0,0,0.,0.,1.,1.,0.,0.,1.,1.,1.,1.,1.,1.,\
             0.,0.,0.,1.,0.,0.,0.,1.,0.,1.,1.,0.,0.,1.,0.,1.",
        );
        let m = model(&w, Sew::Auto);
        assert_eq!(m.faces.len(), 2);
        let bad = &m.faces[1];
        assert!(
            bad.error.as_deref().unwrap().contains("999"),
            "{:?}",
            bad.error
        );
        assert_eq!(m.errors.len(), 1);
        assert_eq!(m.errors[0].entity, Some(bad.step_id.unwrap()));
    }
}
