//! `shield._native`: the Rust half of the Python package `shield`.
//!
//! * [`compile`] runs the host compiler's library (`host_compiler`) with
//!   the options of `shieldc compile` and returns a [`table::PyTable`].
//! * [`table::PyTable`] owns a table's bytes, validated once by
//!   `shield_core::Table::from_bytes`; it pickles as its bytes.
//! * [`runtime::PyShield`] and [`runtime::PyVectorShield`] run
//!   `shield_core::Shield` itself: the decisions are those of the
//!   controller that loads the same bytes.
//!
//! The Gymnasium and PettingZoo wrappers are Python (`shield/gym.py`,
//! `shield/pettingzoo.py`) on top of these.

use pyo3::prelude::*;

mod compile;
mod errors;
mod model;
mod runtime;
mod table;

/// The module `shield._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<table::PyTable>()?;
    m.add_class::<runtime::PyShield>()?;
    m.add_class::<runtime::PyVectorShield>()?;
    m.add_class::<model::PyModel>()?;
    m.add_function(wrap_pyfunction!(compile::compile, m)?)?;
    m.add_function(wrap_pyfunction!(model::load_model, m)?)?;
    m.add("CompileError", py.get_type::<errors::CompileError>())?;
    m.add("TableError", py.get_type::<errors::TableError>())?;
    m.add("VERDICTS", runtime::VERDICTS)?;
    Ok(())
}
