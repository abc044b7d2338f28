//! Meshing by bubble packing (paper Sections 5-6), in dimension order: vertices, edges, faces.
//! This module holds the stages as they land; `bubble` is the kernel they share.

pub mod bubble;
pub mod edges;
