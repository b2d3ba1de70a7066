//! Model front end: labelled MDPs from PRISM, Storm DRN and JSON files.

pub mod mdp;

pub use mdp::{Label, Mdp, Valuations};

use std::path::Path;

/// Options for loading a model.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Values for undefined constants (`--const N=2,K=4`), as `(name, text)`.
    pub consts: Vec<(String, String)>,
    /// Refuse models with more states than this.
    pub max_states: Option<u64>,
    /// Add a self-loop to deadlock states instead of reporting them.
    pub fix_deadlocks: bool,
}

/// Why a model could not be loaded.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum ModelError {
    /// Placeholder until the front end lands.
    #[error("the model front end is not implemented yet")]
    Unimplemented,
}

/// Loads a model, choosing the reader from the file extension (`.prism`,
/// `.nm`, `.pm`: PRISM; `.drn`: DRN; `.json`: JSON).
pub fn load(path: &Path, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let _ = (path, options);
    Err(ModelError::Unimplemented)
}
