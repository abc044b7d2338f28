//! STEP (ISO 10303-21) import: [`parse`] is the syntax, [`decode`] the entities -> B-rep.

pub mod decode;
pub mod parse;

use crate::model::Model;

/// Reads a STEP file's bytes into a model; the error names the line or entity.
pub fn read(bytes: &[u8]) -> Result<Model, String> {
    let file = parse::parse(bytes).map_err(|e| e.to_string())?;
    if file.entities.is_empty() {
        return Err("the DATA section holds no entities".into());
    }
    decode::decode(&file).map_err(|d| d.to_string())
}
