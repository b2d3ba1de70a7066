//! Safety LTL front end: formulas to minimal bad-prefix DFAs.

pub mod dfa;

pub use dfa::Dfa;

/// Why a formula could not be turned into a DFA.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum LtlError {
    /// Placeholder until the front end lands.
    #[error("the LTL front end is not implemented yet")]
    Unimplemented,
}

/// Parses `formula`, checks that it is a safety property and builds its
/// minimal bad-prefix DFA.
pub fn compile(formula: &str) -> Result<Dfa, LtlError> {
    let _ = formula;
    Err(LtlError::Unimplemented)
}
