//! Readers: STEP, IGES and native trimmed-patch JSON files, each into a [`Model`].

pub mod iges;
pub mod patch;
pub mod step;

use crate::error::ImportError;
use crate::model::Model;
use std::path::Path;

/// Input formats, chosen by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFormat {
    /// STEP (.step, .stp).
    Step,
    /// A patch file (.json).
    Patch,
    /// IGES (.igs, .iges).
    Iges,
}

impl InputFormat {
    /// The format a path's extension names.
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "step" | "stp" | "p21" => Some(InputFormat::Step),
            "json" => Some(InputFormat::Patch),
            "igs" | "iges" => Some(InputFormat::Iges),
            _ => None,
        }
    }
}

/// Reads one input file into a model, heals it (`model::heal`) and checks it. Check violations
/// become warnings (the model is still usable face by face); a file that cannot be read at
/// all is an error.
pub fn read_model(path: &Path) -> Result<Model, ImportError> {
    read_model_with(path, &ReadOptions::default())
}

/// How files are read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Sew loose faces (IGES) where they share no edge (default: auto).
    pub sew: iges::Sew,
}

/// [`read_model`] with options.
pub fn read_model_with(path: &Path, options: &ReadOptions) -> Result<Model, ImportError> {
    let err = |message: String| ImportError {
        file: path.display().to_string(),
        message,
    };
    let format = InputFormat::of(path).ok_or_else(|| {
        err("unknown input format (expected .step, .stp, .igs, .iges or .json)".into())
    })?;
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let mut model = match format {
        InputFormat::Step => step::read(&bytes),
        InputFormat::Patch => patch::read(&bytes),
        InputFormat::Iges => iges::read(&bytes, options.sew),
    }
    .map_err(err)?;
    if model.bodies.is_empty() && model.errors.is_empty() {
        return Err(err(
            "the file holds no surface geometry (no solid, shell or face)".into(),
        ));
    }
    crate::model::heal::heal(&mut model);
    for v in model.check() {
        model.warnings.push(crate::model::Diagnostic {
            entity: None,
            entity_type: Some("check".into()),
            message: v,
        });
    }
    Ok(model)
}
