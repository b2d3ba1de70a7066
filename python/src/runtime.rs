//! `shield.Shield` and `shield.VectorShield`: `shield_core::Shield` run
//! from Python.
//!
//! Each Python object owns an `Arc` of the validated table and the
//! `shield_core::Shield`(s) borrowing it (a self-referential pair, built
//! with `self_cell`). Every decision is `shield_core`'s own `observe`,
//! `allowed` and `filter`: nothing of the step is re-implemented here.

use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::table::{OwnedTable, PyTable};
use shield_core::{Mode, Verdict};

/// The verdict names, indexed by the codes the batched calls return.
pub const VERDICTS: [&str; 3] = ["safe", "violated", "out-of-model"];

/// The code of a verdict in [`VERDICTS`].
fn verdict_code(v: Verdict) -> u8 {
    match v {
        Verdict::Safe => 0,
        Verdict::Violated => 1,
        // `Verdict` is non-exhaustive: anything else is "do not know".
        _ => 2,
    }
}

/// The name of a verdict.
fn verdict_name(v: Verdict) -> &'static str {
    VERDICTS[verdict_code(v) as usize]
}

/// A Python integer as an abstract state: values that are not a `u32`
/// (negative or too large) are unknown states, exactly like an index `>= S`
/// (the shield is out of model until `reset`).
fn state_of(s: i64) -> u32 {
    u32::try_from(s).unwrap_or(u32::MAX)
}

/// Python integers as a valuation. A value outside `i32` is outside every
/// variable's range, so the whole valuation has no row: it becomes the
/// empty slice, which no encoder accepts (every encoder has at least one
/// variable), and the shield is out of model exactly as for any other
/// valuation without a row.
pub(crate) fn valuation_of(values: &[i64]) -> Vec<i32> {
    values
        .iter()
        .map(|&v| i32::try_from(v).ok())
        .collect::<Option<Vec<i32>>>()
        .unwrap_or_default()
}

/// A valuation given from Python: a sequence of integers in the order of
/// the table's variables, or a dict `{name: value}` naming every variable
/// once (a missing or unknown name is a `ValueError`: the caller's mistake,
/// not a state of the system).
pub(crate) fn valuation_arg(
    table: &shield_core::Table<'_>,
    values: &Bound<'_, PyAny>,
) -> PyResult<Vec<i32>> {
    let Ok(dict) = values.cast::<pyo3::types::PyDict>() else {
        let seq: Vec<i64> = values.extract()?;
        return Ok(valuation_of(&seq));
    };
    let names: Vec<&str> = table.encoder().variables().map(|(n, _, _)| n).collect();
    let mut out = Vec::with_capacity(names.len());
    for name in &names {
        let Some(v) = dict.get_item(name)? else {
            return Err(PyValueError::new_err(format!(
                "the valuation has no value for `{name}` (the table's variables: {})",
                names.join(", ")
            )));
        };
        out.push(v.extract::<i64>()?);
    }
    if dict.len() != names.len() {
        let unknown: Vec<String> = dict
            .keys()
            .iter()
            .filter_map(|k| k.extract::<String>().ok())
            .filter(|k| !names.contains(&k.as_str()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "the valuation names variables the table does not have: {} (its variables: {})",
            unknown.join(", "),
            names.join(", ")
        )));
    }
    Ok(valuation_of(&out))
}

/// A Python integer as a proposal: values that are not a `u32` are not
/// actions, like any proposal `>= K` (refused, replaced).
fn proposal_of(a: i64) -> u32 {
    u32::try_from(a).unwrap_or(u32::MAX)
}

/// The bits of an action set as a bool mask of length `k`.
fn push_mask(out: &mut Vec<bool>, bits: u32, k: usize) {
    out.extend((0..k).map(|a| (bits >> a) & 1 == 1));
}

/// A 1-D integer array-like as `i64`s, converted by numpy (under the GIL:
/// once copied, nothing in Python can change what the shields read while
/// the GIL is released).
fn int_vector(py: Python<'_>, values: &Bound<'_, PyAny>) -> PyResult<Vec<i64>> {
    let np = py.import("numpy")?;
    let arr = np.call_method1("ascontiguousarray", (values, "int64"))?;
    let arr = arr
        .cast_into::<PyArray1<i64>>()
        .map_err(|_| PyValueError::new_err("expected a one-dimensional array of integers"))?;
    Ok(arr.readonly().as_slice()?.to_vec())
}

/// The `shield_core::Shield` type self_cell stores (one lifetime).
type CoreShield<'a> = shield_core::Shield<'a, 'a>;
/// A vector of them.
type CoreShields<'a> = Vec<shield_core::Shield<'a, 'a>>;

self_cell::self_cell!(
    /// A running shield and the table it borrows.
    struct ShieldCell {
        owner: Arc<OwnedTable>,
        #[covariant]
        dependent: CoreShield,
    }
);

self_cell::self_cell!(
    /// Running shields over one table, one per environment.
    struct ShieldsCell {
        owner: Arc<OwnedTable>,
        #[covariant]
        dependent: CoreShields,
    }
);

fn mode_of(monitor: bool) -> Mode {
    if monitor {
        Mode::MonitorOnly
    } else {
        Mode::Enforce
    }
}

/// A running shield (`shield_core::Shield`): `observe(state)` the abstract
/// state just entered, then `allowed()` (pre-shield mask) or
/// `filter(action)` (post-shield). `monitor=True` only watches: every
/// proposal that is an action passes, verdicts are still computed.
#[pyclass(name = "Shield", module = "shield")]
pub struct PyShield {
    cell: ShieldCell,
    table: PyTable,
}

impl PyShield {
    fn core(&self) -> &shield_core::Shield<'_, '_> {
        self.cell.borrow_dependent()
    }

    fn k(&self) -> usize {
        self.core().table().num_actions() as usize
    }
}

#[pymethods]
impl PyShield {
    #[new]
    #[pyo3(signature = (table, monitor = false))]
    fn new(table: PyTable, monitor: bool) -> Self {
        let cell = ShieldCell::new(table.inner.clone(), |t| {
            shield_core::Shield::with_mode(t.table(), mode_of(monitor))
        });
        PyShield { cell, table }
    }

    /// The table this shield runs.
    #[getter]
    fn table(&self) -> PyTable {
        self.table.clone()
    }

    /// Whether the shield only monitors.
    #[getter]
    fn monitor(&self) -> bool {
        self.core().mode() == Mode::MonitorOnly
    }

    #[setter]
    fn set_monitor(&mut self, monitor: bool) {
        self.cell
            .with_dependent_mut(|_, s| s.set_mode(mode_of(monitor)));
    }

    /// The system entered abstract state `state` (the DFA reads its label).
    /// A state the table does not have (`>= num_states`, or negative) makes
    /// the shield out of model until `reset()`.
    fn observe(&mut self, state: i64) {
        let s = state_of(state);
        self.cell.with_dependent_mut(|_, sh| sh.observe(s));
    }

    /// The system entered the state with these values of the table's
    /// variables (`Table.variables` order), e.g. `observe_valuation([x, y])`:
    /// the table's own state encoder finds its row, as on the target. A
    /// valuation out of range, not reachable when the table was compiled, or
    /// of the wrong length makes the shield out of model until `reset()`.
    fn observe_valuation(&mut self, values: &Bound<'_, PyAny>) -> PyResult<()> {
        let values = valuation_arg(self.core().table(), values)?;
        self.cell
            .with_dependent_mut(|_, sh| sh.observe_valuation(&values));
        Ok(())
    }

    /// The allowed actions now, a bool array of length `num_actions`
    /// (all false when the state is unknown or losing).
    fn allowed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let mut out = Vec::with_capacity(self.k());
        push_mask(&mut out, self.core().allowed().bits(), self.k());
        PyArray1::from_vec(py, out)
    }

    /// The allowed actions now as a bit set (bit `a` = action `a`).
    fn allowed_bits(&self) -> u32 {
        self.core().allowed().bits()
    }

    /// Post-shield: `(action, intervened, verdict)`; `action` is `proposal`
    /// when allowed, else its first allowed replacement, else the fail-safe.
    fn filter(&self, proposal: i64) -> (u8, bool, &'static str) {
        let d = self.core().filter(proposal_of(proposal));
        (d.action, d.intervened, verdict_name(d.verdict()))
    }

    /// The verdict for the current state: "safe", "violated" or
    /// "out-of-model".
    fn verdict(&self) -> &'static str {
        verdict_name(self.core().verdict())
    }

    /// The current DFA state (`dfa_states` once lost).
    #[getter]
    fn dfa_state(&self) -> u32 {
        self.core().dfa_state()
    }

    /// Whether the DFA has read a bad prefix.
    fn bad_prefix_seen(&self) -> bool {
        self.core().bad_prefix_seen()
    }

    /// Back to the initial DFA state with nothing observed.
    fn reset(&mut self) {
        self.cell.with_dependent_mut(|_, s| s.reset());
    }

    /// Observes the states of `states` in order and returns the mask after
    /// each, a `(len(states), num_actions)` bool array. The shield ends in
    /// the state after the last one. Runs without the GIL.
    fn observe_many<'py>(
        &mut self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let states = int_vector(py, states)?;
        let k = self.k();
        let cell = &mut self.cell;
        let out = py.detach(|| {
            let mut out = Vec::with_capacity(states.len() * k);
            cell.with_dependent_mut(|_, sh| {
                for &s in &states {
                    sh.observe(state_of(s));
                    push_mask(&mut out, sh.allowed().bits(), k);
                }
            });
            out
        });
        PyArray1::from_vec(py, out).reshape([states.len(), k])
    }

    fn __getstate__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "a running Shield does not pickle; pickle its Table and build a new Shield",
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Shield(dfa_state={}, verdict={:?}, monitor={})",
            self.dfa_state(),
            self.verdict(),
            self.monitor()
        )
    }
}

/// `n` running shields over one table, one per environment of a vector
/// env: `observe_many(states)` advances shield `i` by `states[i]` and
/// returns the `(n, num_actions)` masks; `filter_many(actions)` filters
/// one proposal per shield. Both run without the GIL.
#[pyclass(name = "VectorShield", module = "shield")]
pub struct PyVectorShield {
    cell: ShieldsCell,
    table: PyTable,
}

impl PyVectorShield {
    fn n(&self) -> usize {
        self.cell.borrow_dependent().len()
    }

    fn k(&self) -> usize {
        self.cell.borrow_owner().table().num_actions() as usize
    }

    fn check_len(&self, got: usize) -> PyResult<()> {
        if got != self.n() {
            return Err(PyValueError::new_err(format!(
                "expected {} values (one per shield), got {got}",
                self.n()
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl PyVectorShield {
    #[new]
    #[pyo3(signature = (table, num_envs, monitor = false))]
    fn new(table: PyTable, num_envs: usize, monitor: bool) -> Self {
        let cell = ShieldsCell::new(table.inner.clone(), |t| {
            vec![shield_core::Shield::with_mode(t.table(), mode_of(monitor)); num_envs]
        });
        PyVectorShield { cell, table }
    }

    /// The table the shields run.
    #[getter]
    fn table(&self) -> PyTable {
        self.table.clone()
    }

    /// The number of shields.
    fn __len__(&self) -> usize {
        self.n()
    }

    /// Shield `i` observes `states[i]`; returns the masks after it, a
    /// `(n, num_actions)` bool array.
    fn observe_many<'py>(
        &mut self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let states = int_vector(py, states)?;
        self.check_len(states.len())?;
        let (n, k) = (self.n(), self.k());
        let cell = &mut self.cell;
        let out = py.detach(|| {
            let mut out = Vec::with_capacity(n * k);
            cell.with_dependent_mut(|_, shields| {
                for (sh, &s) in shields.iter_mut().zip(&states) {
                    sh.observe(state_of(s));
                    push_mask(&mut out, sh.allowed().bits(), k);
                }
            });
            out
        });
        PyArray1::from_vec(py, out).reshape([n, k])
    }

    /// The current masks, `(n, num_actions)`.
    fn allowed_many<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let (n, k) = (self.n(), self.k());
        let mut out = Vec::with_capacity(n * k);
        for sh in self.cell.borrow_dependent() {
            push_mask(&mut out, sh.allowed().bits(), k);
        }
        PyArray1::from_vec(py, out).reshape([n, k])
    }

    /// Shield `i` filters `proposals[i]`; returns `(actions, intervened,
    /// verdicts)` arrays (verdict codes index `shield.VERDICTS`).
    #[allow(clippy::type_complexity)]
    fn filter_many<'py>(
        &self,
        py: Python<'py>,
        proposals: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<u8>>,
    )> {
        let proposals = int_vector(py, proposals)?;
        self.check_len(proposals.len())?;
        let shields = self.cell.borrow_dependent();
        let (actions, intervened, verdicts) = py.detach(|| {
            let mut actions = Vec::with_capacity(shields.len());
            let mut intervened = Vec::with_capacity(shields.len());
            let mut verdicts = Vec::with_capacity(shields.len());
            for (sh, &p) in shields.iter().zip(&proposals) {
                let d = sh.filter(proposal_of(p));
                actions.push(d.action as i64);
                intervened.push(d.intervened);
                verdicts.push(verdict_code(d.verdict()));
            }
            (actions, intervened, verdicts)
        });
        Ok((
            PyArray1::from_vec(py, actions),
            PyArray1::from_vec(py, intervened),
            PyArray1::from_vec(py, verdicts),
        ))
    }

    /// Resets shield `index`, or all of them when `index` is None.
    #[pyo3(signature = (index = None))]
    fn reset(&mut self, index: Option<usize>) -> PyResult<()> {
        let n = self.n();
        if let Some(i) = index {
            if i >= n {
                return Err(PyValueError::new_err(format!(
                    "shield index {i} out of range (0..{n})"
                )));
            }
        }
        self.cell.with_dependent_mut(|_, shields| {
            for (i, sh) in shields.iter_mut().enumerate() {
                if index.is_none_or(|j| j == i) {
                    sh.reset();
                }
            }
        });
        Ok(())
    }

    /// The verdict codes of the current states (index `shield.VERDICTS`).
    fn verdicts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        let v: Vec<u8> = self
            .cell
            .borrow_dependent()
            .iter()
            .map(|s| verdict_code(s.verdict()))
            .collect();
        PyArray1::from_vec(py, v)
    }
}
