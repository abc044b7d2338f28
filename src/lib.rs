//! bubblemesh: anisotropic triangle meshes of CAD models by close packing of ellipsoidal
//! bubbles (Shimada, Yamada & Itoh, *Anisotropic triangulation of parametric surfaces via
//! close packing of ellipsoids*, IJCGA 2000).
//!
//! The pipeline, one module per stage, each handing one type to the next:
//!
//! | stage | module | hands on |
//! |---|---|---|
//! | read STEP or patch files | [`io`] | [`Model`] (the B-rep arena of [`model`]) |
//! | metric per face (eqs. 6-12) | [`metric`] | [`metric::FaceMetric`] |
//! | edges, conforming, faces: packing (eqs. 13-18), Delaunay (eq. 19), refinement | [`mesh`] | [`Tessellation`] |
//! | assembly: one watertight vertex array per body | [`mesh::assemble()`] | [`BodyMesh`] |
//! | export | [`export`] | GLB, glTF, OBJ, SVG |
//! | the `mesh` command: a parallel batch with a report per file | [`batch`] | [`MeshReport`] |
//!
//! The root re-exports what a caller of the library needs:
//!
//! ```
//! use bubblemesh::{MeshOptions, assemble, read_model, tessellate};
//!
//! let model = read_model("fixtures/holed_plate.step".as_ref()).expect("a readable file");
//! let tess = tessellate(&model, &MeshOptions::with_tolerance(0.05), None);
//! let bodies = assemble(&model, &tess);
//! assert!(bodies.iter().all(|b| b.watertight()));
//! ```
//!
//! `docs/architecture.md` in the repository draws the module graph and says why it is so.

// `!(x > 0.0)` is how this code rejects NaN along with the out-of-range values; and numeric
// kernels index several arrays by one loop variable.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod batch;
// The command line's arguments and their one conversion to the library's options: the binary
// parses them, and the Python module parses its keyword arguments with the very same parser,
// so both take the same options with the same defaults. clap's doc comments are the help.
#[allow(missing_docs)]
pub mod cli;
pub mod error;
pub mod export;
pub mod geom;
pub mod info;
pub mod io;
pub mod mesh;
pub mod metric;
pub mod model;

pub use batch::{BatchOptions, FileStatus, Format, MeshReport, mesh_file, mesh_files};
pub use error::ImportError;
pub use export::gltf::{GltfOptions, write_gltf};
pub use export::obj::write_obj;
pub use io::read_model;
pub use mesh::budget::{Budget, Stop};
pub use mesh::{
    BodyMesh, FaceMesh, FaceStatus, MeshOptions, StageSeconds, Tessellation, assemble, tessellate,
    tessellate_within,
};
pub use metric::{FieldChoice, MetricOptions, UserField};
pub use model::Model;

/// The README's code blocks, compiled and run as doctests so the README stays true.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
