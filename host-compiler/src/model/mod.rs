//! Model front end: labelled MDPs from PRISM, Storm DRN, JSON and UMB
//! files.
//!
//! All four formats produce the same [`Mdp`] (compressed sparse rows:
//! states → choices → successors) with action names and state labels;
//! PRISM models also keep each state's variable valuation. Every model has
//! the labels `"init"` and `"deadlock"` (states that had no choice and got
//! a self-loop from `--fix-deadlocks`), as in Storm. See
//! `docs/model-formats.md` for the formats.

pub mod builder;
pub mod distribution;
pub mod drn;
pub mod error;
pub mod interval;
pub mod json;
pub mod mdp;
pub mod number;
pub mod prism;
pub mod probs;
pub mod umb;

pub use builder::MdpBuilder;
pub use error::ModelError;
pub use interval::Intervals;
pub use mdp::{Label, Mdp, Valuations};
pub use probs::{InternCache, ProbView, Probabilities};

use std::path::Path;
use std::sync::Arc;

/// The state cap `shieldc` applies when `--max-states` is not given.
///
/// A shield table stores a 2-byte mask id per (model state, DFA state)
/// pair, so a model past 2·10^6 states gives a table of megabytes,
/// beyond the flash of the controllers the tables are made for (a CAN
/// binding bounds a model to 2^20 states); the explorer needs roughly
/// 100 bytes per state of such a model (states, choices, transitions,
/// labels, valuations), so the cap also keeps a mistaken constant within
/// a few seconds and a few hundred megabytes. `--max-states off` lifts it.
pub const DEFAULT_MAX_STATES: u64 = 2_000_000;

/// How far a model exploration has got, for [`ProgressHook`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExploreProgress {
    /// States whose choices have been computed.
    pub expanded: u64,
    /// States found (expanded or waiting).
    pub found: u64,
}

/// A callback the PRISM explorer calls every [`ProgressHook::EVERY`]
/// expanded states (never in the per-transition loop), e.g. to print a
/// progress line every few seconds; the callback does its own time check.
#[derive(Clone, Default)]
pub struct ProgressHook(pub Option<Arc<dyn Fn(ExploreProgress) + Send + Sync>>);

impl ProgressHook {
    /// Expanded states between two calls.
    pub const EVERY: u32 = 1 << 16;

    /// Calls the callback, if any.
    pub fn report(&self, progress: ExploreProgress) {
        if let Some(f) = &self.0 {
            f(progress);
        }
    }
}

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "ProgressHook(set)"
        } else {
            "ProgressHook(none)"
        })
    }
}

/// Options for loading a model.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Values for undefined constants (`--const N=2,K=4`), as `(name, text)`.
    pub consts: Vec<(String, String)>,
    /// Refuse models with more states than this.
    pub max_states: Option<u64>,
    /// Add a self-loop to deadlock states instead of reporting them.
    pub fix_deadlocks: bool,
    /// Called now and then during a long exploration (PRISM models).
    pub progress: ProgressHook,
}

impl LoadOptions {
    /// Parses a `--const` argument `N=2,K=4` into `(name, value)` pairs
    /// (each checked by [`LoadOptions::const_pair`]).
    ///
    /// ```
    /// use host_compiler::model::LoadOptions;
    ///
    /// let pairs = LoadOptions::parse_consts("N=2, K=4").unwrap();
    /// assert_eq!(pairs, [("N".to_string(), "2".to_string()), ("K".into(), "4".into())]);
    /// assert!(LoadOptions::parse_consts("N").is_err());
    /// ```
    pub fn parse_consts(text: &str) -> Result<Vec<(String, String)>, String> {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((k, v)) = part.split_once('=') else {
                return Err(format!("`{part}` is not of the form NAME=VALUE"));
            };
            out.push(Self::const_pair(k, v)?);
        }
        Ok(out)
    }

    /// Checks one constant given as a name and a value text (a `--const`
    /// item, a `shield.toml` `[const]` entry, a Python keyword): both are
    /// trimmed, neither may be empty, and the name must be an identifier
    /// (letters, digits, `_`, not starting with a digit), so that every
    /// front end accepts the same constants.
    pub fn const_pair(name: &str, value: &str) -> Result<(String, String), String> {
        let (name, value) = (name.trim(), value.trim());
        if name.is_empty() || value.is_empty() {
            return Err(format!("`{name}={value}` is not of the form NAME=VALUE"));
        }
        let mut chars = name.chars();
        let identifier = chars
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !identifier {
            return Err(format!(
                "`{}` is not a constant name (letters, digits and `_`, not starting with a digit)",
                crate::names::display(name)
            ));
        }
        Ok((name.to_string(), value.to_string()))
    }
}

/// The model file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The PRISM language.
    Prism,
    /// Storm's explicit DRN format.
    Drn,
    /// The JSON format of `docs/model-formats.md`.
    Json,
    /// UMB, the unified Markov binary format (a tar archive; see [`umb`]).
    Umb,
}

impl Format {
    /// The format of a file, from its extension.
    pub fn of_path(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "prism" | "nm" | "pm" => Some(Format::Prism),
            "drn" => Some(Format::Drn),
            "json" => Some(Format::Json),
            "umb" => Some(Format::Umb),
            _ => None,
        }
    }
}

/// Loads a model, choosing the reader from the file extension (`.prism`,
/// `.nm`, `.pm`: PRISM; `.drn`: DRN; `.json`: JSON; `.umb`: UMB).
pub fn load(path: &Path, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let (format, bytes) = read_bytes(path)?;
    load_bytes(format, &path.display().to_string(), &bytes, options)
}

/// Reads a model file: its format from the extension, and its text. A
/// UMB file is binary: read it with [`read_bytes`].
pub fn read(path: &Path) -> Result<(Format, String), ModelError> {
    let (format, bytes) = read_bytes(path)?;
    let text = text_of(path, bytes)?;
    Ok((format, text))
}

/// Reads a model file: its format from the extension, and its bytes.
pub fn read_bytes(path: &Path) -> Result<(Format, Vec<u8>), ModelError> {
    let format = Format::of_path(path).ok_or_else(|| ModelError::UnknownFormat {
        path: path.display().to_string(),
    })?;
    let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok((format, bytes))
}

/// The text of a model file's bytes (an I/O error when not UTF-8, as
/// `read_to_string` gives).
fn text_of(path: &Path, bytes: Vec<u8>) -> Result<String, ModelError> {
    String::from_utf8(bytes).map_err(|_| not_utf8(path))
}

/// The error of a text model file that is not UTF-8.
pub fn not_utf8(path: &Path) -> ModelError {
    ModelError::Io {
        path: path.display().to_string(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ),
    }
}

/// Loads a model from a file's bytes in the given format (UMB reads the
/// bytes; the text formats need UTF-8); `name` names the source in
/// diagnostics.
pub fn load_bytes(
    format: Format,
    name: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Mdp, ModelError> {
    if format == Format::Umb {
        return umb::load_bytes(name, bytes, options);
    }
    let text = std::str::from_utf8(bytes).map_err(|_| not_utf8(Path::new(name)))?;
    load_str(format, name, text, options)
}

/// Loads a model from text in the given format; `name` names the source in
/// diagnostics.
pub fn load_str(
    format: Format,
    name: &str,
    text: &str,
    options: &LoadOptions,
) -> Result<Mdp, ModelError> {
    match format {
        Format::Prism => prism::load_str(name, text, options),
        Format::Drn => drn::load_str(name, text, options),
        Format::Json => json::load_str(name, text, options),
        Format::Umb => umb::load_bytes(name, text.as_bytes(), options),
    }
}
