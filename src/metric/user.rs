//! User-defined metric fields (paper Mesh 3 and Mesh 5): given in a patch's `metric` or a
//! `--metric FILE`, as JSON.
//!
//! Contract: `UserField::parse` accepts one of
//! - `{"type": "constant", "tensor": [[3x3]]}` (mm^-2, model axes) or `"tensor_uv": [[2x2]]`
//!   (parameter units^-2), checked symmetric positive-definite;
//! - `{"type": "expression", "d1": EXPR, "d2": EXPR, "direction": [EXPR, EXPR(, EXPR)],
//!   "space": "xyz" | "uv"}`: diameters d1 along the direction (projected onto the tangent
//!   plane) and d2 across it; expressions of x, y, z (mm) and u, v, with min, max, abs, sqrt,
//!   exp, sin, cos, ..., and dist(x1, y1, x2, y2), dist3(x1, y1, z1, x2, y2, z2) (the fasteval
//!   crate parses them);
//! - `{"type": "sources", "points": [{"at": [x,y,z], "size": s, "growth": g}], "curves":
//!   [{"polyline": [[x,y,z], ...], "size": s, "growth": g}], "background": D}`: isotropic size
//!   min(D, min_i s_i + g_i dist(x, source_i));
//!
//! and evaluates it at a surface point to a tangent-plane metric, or fails with a message
//! naming what is wrong. Values that are not positive and finite at a point are an error there.

use super::tensor::{check_spd2, check_spd3};
use crate::model::field::{CurveSource, FieldSpec as Spec, PointSource};
use glam::{DMat2, DMat3, DVec2, DVec3};

/// One compiled expression (fasteval keeps instructions in a slab it owns).
struct Expr {
    text: String,
    slab: fasteval::Slab,
    compiled: fasteval::Instruction,
}

impl std::fmt::Debug for Expr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Expr({:?})", self.text)
    }
}

impl Expr {
    fn new(text: &str, what: &str) -> Result<Self, String> {
        use fasteval::Compiler;
        let mut slab = fasteval::Slab::new();
        let parser = fasteval::Parser::new();
        let compiled = parser
            .parse(text, &mut slab.ps)
            .map_err(|e| format!("{what}: cannot parse {text:?}: {e}"))?
            .from(&slab.ps)
            .compile(&slab.ps, &mut slab.cs);
        let me = Expr {
            text: text.to_string(),
            slab,
            compiled,
        };
        // Evaluate once to catch unknown names now rather than at the first bubble.
        me.eval(DVec3::ZERO, DVec2::ZERO)
            .map_err(|e| format!("{what}: {e}"))?;
        Ok(me)
    }

    fn eval(&self, p: DVec3, uv: DVec2) -> Result<f64, String> {
        use fasteval::Evaler;
        let mut unknown = None;
        let mut ns = |name: &str, args: Vec<f64>| -> Option<f64> {
            let r = match (name, args.as_slice()) {
                ("x", []) => p.x,
                ("y", []) => p.y,
                ("z", []) => p.z,
                ("u", []) => uv.x,
                ("v", []) => uv.y,
                ("sqrt", [a]) => a.sqrt(),
                ("exp", [a]) => a.exp(),
                ("ln", [a]) => a.ln(),
                ("dist", [a, b, c, d]) => (a - c).hypot(b - d),
                ("dist3", [a, b, c, d, e, f]) => {
                    DVec3::new(*a, *b, *c).distance(DVec3::new(*d, *e, *f))
                }
                _ => {
                    unknown = Some(format!("{name}/{}", args.len()));
                    return None;
                }
            };
            Some(r)
        };
        let v = self.compiled.eval(&self.slab, &mut ns);
        match (v, unknown) {
            (Ok(v), _) => Ok(v),
            (Err(_), Some(u)) => Err(format!("unknown name or function {u} in {:?}", self.text)),
            (Err(e), None) => Err(format!("cannot evaluate {:?}: {e}", self.text)),
        }
    }
}

/// What a user field gives at a point.
#[derive(Debug, Clone, Copy)]
pub enum UserValue {
    /// A 3D tensor (mm^-2).
    Xyz(DMat3),
    /// A parameter-space tensor.
    Uv(DMat2),
    /// Diameters along a 3D direction (tangent part used) and across it, mm.
    Diameters {
        /// Along `dir`.
        d1: f64,
        /// Across it.
        d2: f64,
        /// The direction of d1.
        dir: DVec3,
    },
    /// Diameters along a (u, v) direction and across it, in parameter units.
    DiametersUv {
        /// Along `dir`.
        d1: f64,
        /// Across it.
        d2: f64,
        /// The direction of d1, in (u, v).
        dir: DVec2,
    },
}

#[derive(Debug)]
enum Field {
    Xyz(DMat3),
    Uv(DMat2),
    Expression {
        d1: Box<Expr>,
        d2: Box<Expr>,
        dir: Vec<Expr>,
        uv_space: bool,
    },
    Sources {
        points: Vec<PointSource>,
        curves: Vec<CurveSource>,
        background: f64,
    },
}

/// A compiled user metric field (module contract).
#[derive(Debug)]
pub struct UserField(Field);

impl UserField {
    /// Reads and compiles a field given as JSON (a `--metric FILE`).
    pub fn parse(value: &serde_json::Value) -> Result<Self, String> {
        let spec: Spec =
            serde_json::from_value(value.clone()).map_err(|e| format!("metric: {e}"))?;
        Self::compile(&spec)
    }

    /// Compiles a field the input stated: expressions parsed, tensors and sizes checked.
    pub fn compile(spec: &Spec) -> Result<Self, String> {
        let field = match spec.clone() {
            Spec::Constant {
                tensor: Some(t),
                tensor_uv: None,
            } => {
                let m = DMat3::from_cols_array_2d(&t).transpose();
                check_spd3(m).map_err(|e| format!("metric: constant tensor: {e}"))?;
                Field::Xyz(m)
            }
            Spec::Constant {
                tensor: None,
                tensor_uv: Some(t),
            } => {
                let m = DMat2::from_cols_array_2d(&t).transpose();
                check_spd2(m).map_err(|e| format!("metric: constant tensor_uv: {e}"))?;
                Field::Uv(m)
            }
            Spec::Constant { .. } => {
                return Err(
                    "metric: a constant field needs exactly one of tensor or tensor_uv".into(),
                );
            }
            Spec::Expression {
                d1,
                d2,
                direction,
                space,
            } => {
                let uv_space = match space.as_deref() {
                    None | Some("xyz") => false,
                    Some("uv") => true,
                    Some(o) => {
                        return Err(format!("metric: space {o:?} is neither \"xyz\" nor \"uv\""));
                    }
                };
                let want = if uv_space { 2..=2 } else { 2..=3 };
                if !want.contains(&direction.len()) {
                    return Err(format!(
                        "metric: direction has {} components",
                        direction.len()
                    ));
                }
                Field::Expression {
                    d1: Box::new(Expr::new(&d1, "metric d1")?),
                    d2: Box::new(Expr::new(&d2, "metric d2")?),
                    dir: direction
                        .iter()
                        .map(|t| Expr::new(t, "metric direction"))
                        .collect::<Result<_, _>>()?,
                    uv_space,
                }
            }
            Spec::Sources {
                points,
                curves,
                background,
            } => {
                if !(background > 0.0) || !background.is_finite() {
                    return Err("metric: background size must be positive".into());
                }
                for s in points
                    .iter()
                    .map(|p| (p.size, p.growth))
                    .chain(curves.iter().map(|c| (c.size, c.growth)))
                {
                    if !(s.0 > 0.0) || !(s.1 >= 0.0) {
                        return Err(
                            "metric: a source needs a positive size and a growth >= 0".into()
                        );
                    }
                }
                if curves.iter().any(|c| c.polyline.len() < 2) {
                    return Err("metric: a curve source needs two points".into());
                }
                Field::Sources {
                    points,
                    curves,
                    background,
                }
            }
        };
        Ok(UserField(field))
    }

    /// The field at surface point `p` with parameters `uv`; lengths in mm.
    pub fn eval(&self, p: DVec3, uv: DVec2) -> Result<UserValue, String> {
        let positive = |x: f64, what: &str| {
            if x > 0.0 && x.is_finite() {
                Ok(x)
            } else {
                Err(format!(
                    "metric {what} is {x} at ({:.4}, {:.4}, {:.4})",
                    p.x, p.y, p.z
                ))
            }
        };
        match &self.0 {
            Field::Xyz(m) => Ok(UserValue::Xyz(*m)),
            Field::Uv(m) => Ok(UserValue::Uv(*m)),
            Field::Expression {
                d1,
                d2,
                dir,
                uv_space,
            } => {
                let d1 = positive(d1.eval(p, uv)?, "d1")?;
                let d2 = positive(d2.eval(p, uv)?, "d2")?;
                let c: Vec<f64> = dir
                    .iter()
                    .map(|e| e.eval(p, uv))
                    .collect::<Result<_, _>>()?;
                if *uv_space {
                    let d = DVec2::new(c[0], c[1]);
                    if !(d.length() > 0.0) {
                        return Err("metric direction vanishes".into());
                    }
                    Ok(UserValue::DiametersUv {
                        d1,
                        d2,
                        dir: d.normalize(),
                    })
                } else {
                    let d = DVec3::new(c[0], c[1], c.get(2).copied().unwrap_or(0.0));
                    if !(d.length() > 0.0) {
                        return Err("metric direction vanishes".into());
                    }
                    Ok(UserValue::Diameters {
                        d1,
                        d2,
                        dir: d.normalize(),
                    })
                }
            }
            Field::Sources {
                points,
                curves,
                background,
            } => {
                let mut d = *background;
                for s in points {
                    d = d.min(s.size + s.growth * p.distance(DVec3::from(s.at)));
                }
                for c in curves {
                    let dist = c
                        .polyline
                        .windows(2)
                        .map(|w| {
                            crate::geom::point_segment_distance(
                                p,
                                DVec3::from(w[0]),
                                DVec3::from(w[1]),
                            )
                        })
                        .fold(f64::INFINITY, f64::min);
                    d = d.min(c.size + c.growth * dist);
                }
                Ok(UserValue::Diameters {
                    d1: d,
                    d2: d,
                    dir: DVec3::X,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn expressions_see_coordinates_and_helper_functions() {
        let f = UserField::parse(&json!({"type": "expression", "d1": "2 + 0.1 * dist(x, y, 3, 4)", "d2": "min(1, sqrt(u))", "direction": ["1", "y"]})).unwrap();
        let UserValue::Diameters { d1, d2, dir } =
            f.eval(DVec3::ZERO, DVec2::new(0.25, 0.0)).unwrap()
        else {
            panic!()
        };
        assert!(
            (d1 - 2.5).abs() < 1e-12
                && (d2 - 0.5).abs() < 1e-12
                && (dir - DVec3::X).length() < 1e-12
        );
    }

    #[test]
    fn bad_fields_are_refused_with_what_is_wrong() {
        let e = UserField::parse(
            &json!({"type": "expression", "d1": "2 +", "d2": "1", "direction": ["1", "0"]}),
        )
        .unwrap_err();
        assert!(e.contains("d1") && e.contains("parse"), "{e}");
        let e = UserField::parse(
            &json!({"type": "expression", "d1": "frob(x)", "d2": "1", "direction": ["1", "0"]}),
        )
        .unwrap_err();
        assert!(e.contains("frob"), "{e}");
        let e = UserField::parse(
            &json!({"type": "constant", "tensor": [[1, 0, 0], [0, -2, 0], [0, 0, 1]]}),
        )
        .unwrap_err();
        assert!(e.contains("positive-definite"), "{e}");
        let e = UserField::parse(&json!({"type": "constant", "tensor_uv": [[1, 0.5], [0, 1]]}))
            .unwrap_err();
        assert!(e.contains("symmetric"), "{e}");
        let f = UserField::parse(
            &json!({"type": "expression", "d1": "x", "d2": "1", "direction": ["1", "0"]}),
        )
        .unwrap();
        assert!(
            f.eval(DVec3::new(-1.0, 0.0, 0.0), DVec2::ZERO)
                .unwrap_err()
                .contains("d1")
        );
    }

    /// Sizes grow linearly away from point and curve sources, up to the background.
    #[test]
    fn sources_grow_with_distance() {
        let f = UserField::parse(&json!({"type": "sources", "points": [{"at": [0, 0, 0], "size": 1, "growth": 0.5}],
            "curves": [{"polyline": [[10, -5, 0], [10, 5, 0]], "size": 2, "growth": 0.1}], "background": 4})).unwrap();
        let d = |x: f64| match f.eval(DVec3::new(x, 0.0, 0.0), DVec2::ZERO).unwrap() {
            UserValue::Diameters { d1, .. } => d1,
            _ => panic!(),
        };
        assert!((d(0.0) - 1.0).abs() < 1e-12);
        assert!((d(2.0) - 2.0).abs() < 1e-12);
        assert!((d(10.0) - 2.0).abs() < 1e-12);
        assert!((d(5.0) - 2.5).abs() < 1e-12);
        assert!((d(100.0) - 4.0).abs() < 1e-12);
    }
}
