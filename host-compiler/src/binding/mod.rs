//! Binding files (TOML) and DBC signal definitions: what connects a
//! model's variables and actions to CAN signals.
//!
//! * [`dbc`]: DBC files read with `can-dbc`.
//! * [`file`]: the TOML format (documented in `docs/binding-format.md`).
//! * [`compile_binding`]: a binding file compiled into the table's binding
//!   section (`shield_core::binding::BindingSpec`, postcard).
//! * [`attach_binding`] / [`attach_to_body`]: that section put into a table.
//! * [`certify`]: proof that every command the shield emits reads back as
//!   itself through the gateway's decoder (compile and `shieldc check`).
//! * [`states`]: the table state a compiled binding reports for each model
//!   state (for `shieldc check --binding`).

pub mod catalog;
pub mod certify;
pub mod compile;
pub mod dbc;
pub mod error;
pub mod file;
pub mod simulate;
pub mod simulate_drone;
pub mod states;

pub use compile::{compile_binding, load, parse, BindingTarget, LoadedBinding};
pub use error::BindingFileError;

use shield_core::header::flags;
use shield_core::writer::{OwnedBody, Provenance};
use shield_core::Table;

/// Sets the binding section of a body that is being built (the
/// `shieldc compile --binding` path).
pub fn attach_to_body(body: &mut OwnedBody, binding: Vec<u8>) {
    body.binding = Some(binding);
}

/// Re-encodes an existing table with `binding` as its binding section
/// (replacing any), keeping every other array, the fingerprint and the
/// compiler version. The result is loaded back and a
/// [`Gateway`](shield_core::binding::Gateway) is built on it, so a binding
/// that does not fit the table is refused here. Signed tables are refused:
/// sign after attaching.
pub fn attach_binding(table: &[u8], binding: &[u8]) -> Result<Vec<u8>, BindingFileError> {
    let t = Table::from_bytes(table).map_err(|e| BindingFileError::Table(e.to_string()))?;
    if t.header().flags & flags::SIGNED != 0 {
        return Err(BindingFileError::Table(
            "the table is signed; attach the binding before signing".into(),
        ));
    }
    let mut body = t.body().clone();
    body.binding = Some(binding);
    let provenance = Provenance {
        fingerprint: t.header().fingerprint,
        compiler_version: t.header().compiler_version,
    };
    let out = shield_core::writer::encode(&body, provenance)
        .map_err(|e| BindingFileError::Table(e.to_string()))?;
    {
        let loaded = Table::from_bytes(&out).map_err(|e| BindingFileError::Table(e.to_string()))?;
        shield_core::binding::Gateway::new(&loaded).map_err(BindingFileError::Section)?;
    }
    Ok(out)
}
