//! The table row that a compiled binding makes the target observe for each
//! model state: what `shieldc check --binding` certifies.
//!
//! On the target the binding turns signal values into one value per
//! variable, in the order of the table's state encoder, and the encoder
//! maps that valuation to a row (`Table::row_of`, the one path from
//! variables to rows). Here the values are each model state's own (the
//! variables looked up by the names in the binding *file*, since the
//! compiled section stores only ranges) and go through the same encoder of
//! the table being checked. The result is the model-to-table map under
//! which `synth::check::check_mapped` re-verifies the table, so a quotient
//! table (rows are classes of model states) is checked through exactly the
//! map the gateway uses.

use shield_core::binding::{BindingSpec, NO_STATE};
use shield_core::Table;

use crate::model::Valuations;

use super::{BindingFileError, LoadedBinding};

/// The table row of every model state under `table`'s encoder and its
/// compiled binding section `spec`, with the variables named by `binding`
/// (the binding file it was compiled from) and read from `valuations`.
///
/// A model state whose valuation the encoder maps to no row gets
/// [`NO_STATE`]. Errors: the file, the section and the table's encoder
/// disagree on the variables (names, count or ranges), a bound variable is
/// not a model variable, or a model state has a value outside its
/// variable's binding range (the gateway could never report it).
pub fn table_states_of_model(
    binding: &LoadedBinding,
    table: &Table<'_>,
    spec: &BindingSpec<'_>,
    valuations: &Valuations,
) -> Result<Vec<u32>, BindingFileError> {
    let decls = &binding.file.variable;
    let encoder: Vec<(&str, i32, i32)> = table.encoder().variables().collect();
    if decls.len() != spec.variables.len() || spec.variables.len() != encoder.len() {
        return Err(BindingFileError::Table(format!(
            "the binding file declares {} variables, the table's binding section {} and its \
             state encoder {} ({})",
            decls.len(),
            spec.variables.len(),
            encoder.len(),
            encoder.iter().map(|v| v.0).collect::<Vec<_>>().join(", ")
        )));
    }
    let n = valuations.names.len();
    let states = valuations.values.len().checked_div(n).unwrap_or(0);
    if n == 0 || valuations.values.len() != n * states {
        return Err(BindingFileError::Table(
            "the model's valuations are empty or ragged".into(),
        ));
    }
    // Model column of encoder variable `i` (the section's variable `i`).
    let mut cols = Vec::with_capacity(encoder.len());
    for ((name, _, _), v) in encoder.iter().zip(&spec.variables) {
        let Some(d) = decls.iter().find(|d| d.name.get_ref() == name) else {
            return Err(BindingFileError::Table(format!(
                "the table's state encoder has variable `{name}`, which the binding file does \
                 not bind"
            )));
        };
        let [lo, hi] = *d.range.get_ref();
        if (lo, hi) != (v.lo, v.hi) {
            return Err(BindingFileError::Table(format!(
                "variable `{name}` has range [{lo}, {hi}] in the binding file but [{}, {}] in \
                 the table's binding section",
                v.lo, v.hi
            )));
        }
        let Some(c) = valuations.names.iter().position(|x| x == name) else {
            return Err(BindingFileError::Table(format!(
                "the model has no variable `{name}` (its variables: {})",
                valuations.names.join(", ")
            )));
        };
        cols.push(c);
    }
    let mut out = Vec::with_capacity(states);
    let mut values = vec![0i32; cols.len()];
    for s in 0..states {
        let row = &valuations.values[s * n..(s + 1) * n];
        for (j, (&c, v)) in cols.iter().zip(&spec.variables).enumerate() {
            let x = row[c];
            if x < v.lo || x > v.hi {
                return Err(BindingFileError::Table(format!(
                    "model state {s} has {} = {x}, outside the binding's range [{}, {}]",
                    valuations.names[c], v.lo, v.hi
                )));
            }
            values[j] = x;
        }
        out.push(table.row_of(&values).unwrap_or(NO_STATE));
    }
    Ok(out)
}
