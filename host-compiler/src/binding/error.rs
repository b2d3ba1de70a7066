//! Diagnostics of binding files.

use std::path::PathBuf;
use std::sync::Arc;

use miette::{NamedSource, SourceSpan};

use super::dbc::DbcError;

/// Why a binding file could not be compiled, or a binding attached.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum BindingFileError {
    /// The file could not be read.
    #[error("cannot read binding file {path}")]
    #[diagnostic(code(shieldc::binding::io))]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or a value is wrong or inconsistent.
    #[error("{message}")]
    #[diagnostic(code(shieldc::binding::invalid))]
    Invalid {
        /// What is wrong.
        message: String,
        /// The binding file.
        #[source_code]
        src: Arc<NamedSource<String>>,
        /// Where.
        #[label("{label}")]
        span: Option<SourceSpan>,
        /// The label text at `span`.
        label: String,
        /// How to fix it.
        #[help]
        help: Option<String>,
    },
    /// The DBC file named by the binding could not be read.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Dbc(#[from] DbcError),
    /// The compiled section does not pass the runtime's own validation
    /// (a bug in the compiler, or a binding that does not fit the table).
    #[error("the binding does not fit the table: {0}")]
    #[diagnostic(code(shieldc::binding::section))]
    Section(shield_core::binding::BindingError),
    /// The table to attach to is invalid, or signed.
    #[error("cannot attach the binding to the table: {0}")]
    #[diagnostic(code(shieldc::binding::table))]
    Table(String),
}

impl BindingFileError {
    /// The message of an [`Invalid`](BindingFileError::Invalid) error (for tests
    /// and logs), or the display text of any other.
    pub fn message(&self) -> String {
        match self {
            BindingFileError::Invalid { message, .. } => message.clone(),
            other => other.to_string(),
        }
    }

    /// The source span of an [`Invalid`](BindingFileError::Invalid) error.
    pub fn span(&self) -> Option<std::ops::Range<usize>> {
        match self {
            BindingFileError::Invalid { span: Some(s), .. } => {
                Some(s.offset()..s.offset() + s.len())
            }
            _ => None,
        }
    }
}
