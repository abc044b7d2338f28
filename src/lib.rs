//! bubblemesh: anisotropic triangulation of CAD models by close packing of ellipsoidal
//! bubbles (Shimada, Yamada & Itoh, IJCGA 2000).
//!
//! Pipeline (each module owns one stage and the type it hands on):
//! `io` (STEP / patch JSON -> [`model::Model`]) -> metric -> packing -> triangulation -> export.

// `!(x > 0.0)` is how this code rejects NaN along with the out-of-range values; and numeric
// kernels index several arrays by one loop variable.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod batch;
pub mod error;
pub mod export;
pub mod geom;
pub mod info;
pub mod io;
pub mod mesh;
pub mod metric;
pub mod model;
pub mod svg;
