//! IGES 5.3 files into a [`Model`]: the records (`parse`), the curves and surfaces
//! (`geometry`), and the faces, B-rep, subfigures, colours and names, with loose faces sewn
//! (`decode`).

pub mod decode;
pub mod geometry;
pub mod parse;

pub use decode::Sew;
pub use parse::{Entity, Global, IgesError, IgesFile, Param, Status, parse};

use crate::model::Model;

/// Reads an IGES file's bytes into a model, sewing loose faces unless `sew` is off.
pub fn read(bytes: &[u8], sew: Sew) -> Result<Model, String> {
    let file = parse(bytes).map_err(|e| e.to_string())?;
    decode::decode(&file, sew)
}

#[cfg(test)]
pub(crate) mod testing;
