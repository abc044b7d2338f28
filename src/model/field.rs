//! A user metric field as the input states it (paper Mesh 3 and Mesh 5): pure data, read by
//! `io` with the rest of the model and compiled into an evaluable field by
//! `metric::UserField::compile`, so a face's field travels as a type, not as raw JSON.
//!
//! Contract: deserializing checks the shape (one of the kinds below, no unknown keys); the
//! values (expressions that parse, tensors that are positive-definite, positive sizes) are
//! checked when the field is compiled.

use serde::Deserialize;

/// One metric field, by kind (see `docs/inputs.md`, "Metric fields").
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum FieldSpec {
    /// One tensor everywhere: `tensor` (3x3, mm^-2, model axes) or `tensor_uv` (2x2,
    /// parameter units^-2); exactly one of the two.
    Constant {
        /// M_xyz.
        #[serde(default)]
        tensor: Option<[[f64; 3]; 3]>,
        /// M_uv.
        #[serde(default)]
        tensor_uv: Option<[[f64; 2]; 2]>,
    },
    /// Diameters `d1` along `direction` and `d2` across it, as expressions of x, y, z, u, v.
    Expression {
        /// Major diameter expression.
        d1: String,
        /// Minor diameter expression.
        d2: String,
        /// Two or three component expressions.
        direction: Vec<String>,
        /// `xyz` (default) or `uv`: the space of the direction and the diameters.
        #[serde(default)]
        space: Option<String>,
    },
    /// Isotropic size min(background, size_i + growth_i x distance to source i).
    Sources {
        /// Point sources.
        #[serde(default)]
        points: Vec<PointSource>,
        /// Polyline sources.
        #[serde(default)]
        curves: Vec<CurveSource>,
        /// The size away from every source, mm.
        background: f64,
    },
}

/// A point of a `sources` field.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSource {
    /// Where, mm.
    pub at: [f64; 3],
    /// The size there, mm.
    pub size: f64,
    /// Size added per mm of distance.
    #[serde(default)]
    pub growth: f64,
}

/// A polyline of a `sources` field.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSource {
    /// Its points, mm.
    pub polyline: Vec<[f64; 3]>,
    /// The size on it, mm.
    pub size: f64,
    /// Size added per mm of distance.
    #[serde(default)]
    pub growth: f64,
}
