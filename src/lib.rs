//! bubblemesh: anisotropic triangulation of CAD models by close packing of ellipsoidal
//! bubbles (Shimada, Yamada & Itoh, IJCGA 2000).
//!
//! Pipeline (each module owns one stage and the type it hands on):
//! `io` (STEP / patch JSON -> [`model::Model`]) -> metric -> packing -> triangulation -> export.

pub mod error;
pub mod geom;
pub mod info;
pub mod io;
pub mod model;
