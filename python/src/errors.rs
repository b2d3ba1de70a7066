//! The Python exceptions of the package and their construction from the
//! host compiler's `miette` diagnostics.

use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _native,
    CompileError,
    PyException,
    "A model, formula or option that `shieldc compile` rejects. `str(e)` is \
     the rendered diagnostic (as shieldc prints it, without colours); the \
     attributes `message`, `code`, `span` ((offset, length) into the source \
     or None), `line` and `column` (1-based or None), `source_name` and \
     `labels` give its parts."
);

create_exception!(
    _native,
    TableError,
    PyValueError,
    "Bytes that `shield_core::Table::from_bytes` refuses (bad header, CRC, \
     version or index)."
);

/// The diagnostic rendered as `shieldc` prints it, without colours.
fn render(diag: &dyn Diagnostic) -> String {
    let mut out = String::new();
    let handler = GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor());
    if handler.render_report(&mut out, diag).is_err() {
        // Rendering only fails if the source cannot be read back; the
        // message alone is still the diagnostic.
        out = diag.to_string();
    }
    out
}

/// A `CompileError` carrying the diagnostic's message, code and first span
/// (with its line and column when the source text is attached).
pub fn compile_error(py: Python<'_>, diag: &dyn Diagnostic) -> PyErr {
    let err = CompileError::new_err(render(diag));
    let value = err.value(py);
    let labels: Vec<_> = diag.labels().into_iter().flatten().collect();
    let first = labels.first();
    let span = first.map(|l| (l.offset(), l.len()));
    let location = first.and_then(|l| {
        let src = diag.source_code()?;
        let contents = src.read_span(l.inner(), 0, 0).ok()?;
        Some((
            contents.line() + 1,
            contents.column() + 1,
            contents.name().map(str::to_owned),
        ))
    });
    let label_list: Vec<(Option<String>, usize, usize)> = labels
        .iter()
        .map(|l| (l.label().map(str::to_owned), l.offset(), l.len()))
        .collect();
    // Setting attributes on a fresh exception instance cannot fail short of
    // memory exhaustion; ignoring a failure keeps the error itself.
    let _ = value.setattr("message", diag.to_string());
    let _ = value.setattr("code", diag.code().map(|c| c.to_string()));
    let _ = value.setattr("span", span);
    let _ = value.setattr("line", location.as_ref().map(|l| l.0));
    let _ = value.setattr("column", location.as_ref().map(|l| l.1));
    let _ = value.setattr("source_name", location.and_then(|l| l.2));
    let _ = value.setattr("labels", label_list);
    err
}

/// A `CompileError` for an option error found by the binding itself (no
/// source span).
pub fn option_error(py: Python<'_>, message: String) -> PyErr {
    let diag = miette::miette!("{message}");
    compile_error(py, diag.as_ref())
}
