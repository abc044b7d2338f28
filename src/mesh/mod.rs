//! Meshing by bubble packing (paper Sections 5-6), in dimension order: vertices (fixed nodes,
//! `boundary`), edges (`edges`), faces (`faces`), then triangulation (`delaunay`), chord
//! control (`refine`), shape of faces meshed from their boundary (`shape`), chords two faces share split (`pinches`), quality (`quality`) and
//! watertight assembly (`assemble`);
//! `tessellate` runs them. `bubble` is the kernel the packing stages share.

pub mod assemble;
pub mod boundary;
pub mod bubble;
pub mod budget;
pub mod creases;
pub mod delaunay;
pub mod edges;
pub mod faces;
pub mod insertion;
pub mod orient;
pub mod pinches;
pub mod pins;
pub mod quality;
pub mod refine;
pub mod removal;
pub mod shape;
pub mod tessellate;

pub use assemble::{BodyMesh, assemble};
pub use tessellate::{
    FaceMesh, FaceStatus, MeshOptions, StageSeconds, Tessellation, tessellate, tessellate_within,
};
