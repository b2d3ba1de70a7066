//! PRISM-games `csg` reader (in progress).

/// Why a PRISM-games file was refused.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(shieldc::multi::csg))]
pub struct CsgError {
    /// What is wrong.
    pub message: String,
}
