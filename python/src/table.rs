//! `shield.Table`: a table's bytes and their validated view.

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use crate::errors::TableError;

self_cell::self_cell!(
    /// A table's bytes together with the `shield_core::Table` that borrows
    /// from them. `Table::from_bytes` validates the whole table once, here;
    /// every shield built on it then steps without checks, exactly as on
    /// the controller.
    pub struct OwnedTable {
        owner: Vec<u8>,
        #[covariant]
        dependent: Table,
    }
    impl {Debug}
);

/// The dependent of [`OwnedTable`] (self_cell wants a one-lifetime name).
type Table<'a> = shield_core::Table<'a>;

impl OwnedTable {
    /// Validates `bytes` as a table.
    pub fn load(bytes: Vec<u8>) -> Result<Self, shield_core::TableError> {
        OwnedTable::try_new(bytes, |b| shield_core::Table::from_bytes(b))
    }

    /// The validated table.
    pub fn table(&self) -> &shield_core::Table<'_> {
        self.borrow_dependent()
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        self.borrow_owner()
    }
}

/// A compiled shield table (immutable). Build it with `shield.compile(...)`,
/// `Table.from_bytes(b)` or `Table.load(path)`; it pickles as its bytes.
#[pyclass(name = "Table", module = "shield", frozen, from_py_object)]
#[derive(Debug, Clone)]
pub struct PyTable {
    /// Shared with every shield running the table.
    pub inner: Arc<OwnedTable>,
}

impl PyTable {
    /// Validates `bytes` into a table, as a Python `TableError` on failure.
    pub fn new(bytes: Vec<u8>) -> PyResult<Self> {
        let inner = OwnedTable::load(bytes)
            .map_err(|e| TableError::new_err(format!("invalid shield table: {e}")))?;
        Ok(PyTable {
            inner: Arc::new(inner),
        })
    }

    fn table(&self) -> &shield_core::Table<'_> {
        self.inner.table()
    }
}

#[pymethods]
impl PyTable {
    /// The table encoded in `data` (what `shieldc compile` writes); raises
    /// `shield.TableError` when `shield_core` refuses it.
    #[staticmethod]
    fn from_bytes(data: Vec<u8>) -> PyResult<Self> {
        PyTable::new(data)
    }

    /// The table in the file `path`.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("cannot read {}: {e}", path.display()))
        })?;
        PyTable::new(bytes)
    }

    /// The encoded table, byte for byte what the controller loads.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.inner.bytes())
    }

    /// Writes the encoded table to `path`.
    fn save(&self, path: std::path::PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.bytes()).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("cannot write {}: {e}", path.display()))
        })
    }

    /// Number of abstract states `S` (valid states are `0..S`).
    #[getter]
    fn num_states(&self) -> u32 {
        self.table().num_states()
    }

    /// Number of actions `K`.
    #[getter]
    fn num_actions(&self) -> u32 {
        self.table().num_actions()
    }

    /// Number of DFA states `Q`.
    #[getter]
    fn dfa_states(&self) -> u32 {
        self.table().dfa_states()
    }

    /// The fail-safe action.
    #[getter]
    fn fail_safe(&self) -> u8 {
        self.table().fail_safe()
    }

    /// The action names, indexed by action.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        let t = self.table();
        t.body()
            .action_names
            .iter()
            .map(|n| n.to_string())
            .collect()
    }

    /// The index of the action called `name`, or None.
    fn action_index(&self, name: &str) -> Option<u8> {
        self.table().action_by_name(name)
    }

    /// For a per-agent table of `shieldc multi`: `(agent, num_agents,
    /// name)`; None for a single-agent table.
    #[getter]
    fn agent(&self) -> Option<(u32, u32, String)> {
        let a = self.table().body().agent.as_ref()?;
        Some((a.agent, a.num_agents, a.name.to_string()))
    }

    /// The state variables the table's encoder reads, in order, as
    /// `(name, lo, hi)` (one variable `state` over `0..S-1` for a model
    /// without variables).
    #[getter]
    fn variables(&self) -> Vec<(String, i32, i32)> {
        self.table()
            .encoder()
            .variables()
            .map(|(n, lo, hi)| (n.to_string(), lo, hi))
            .collect()
    }

    /// The table row of a valuation of `variables` (a sequence in their
    /// order or a dict by name; what `Shield.observe_valuation` observes),
    /// or None when the valuation is out of range, of the wrong length or
    /// not a reachable state.
    fn row_of(&self, values: &Bound<'_, PyAny>) -> PyResult<Option<u32>> {
        let values = crate::runtime::valuation_arg(self.table(), values)?;
        Ok(self.table().row_of(&values))
    }

    /// Whether the table stores per-action safety values.
    #[getter]
    fn has_values(&self) -> bool {
        self.table().body().quant.is_some()
    }

    /// Whether the table carries a signature.
    #[getter]
    fn signed(&self) -> bool {
        self.table().signature().is_some()
    }

    /// The table's arrays as numpy arrays (little-endian entries decoded),
    /// for tools that inspect a table: `state_class` (S), `delta` (Q × C,
    /// targets without the bad bit), `dfa_bad` (Q), `product_mask` (S × Q,
    /// mask ids), `masks` (M, action bit sets), `fallback_order` (K × K),
    /// and `dfa_initial`. The shield itself never reads these: it runs the
    /// precomputed step records through `shield_core`.
    fn arrays<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<std::collections::BTreeMap<&'static str, Bound<'py, PyAny>>> {
        use numpy::{PyArray1, PyArrayMethods};
        let b = self.table().body();
        let u16s = |bytes: &[u8]| -> Vec<i64> {
            bytes
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]) as i64)
                .collect()
        };
        let (s, q, c, k) = (
            b.num_states as usize,
            b.dfa_states as usize,
            b.num_classes as usize,
            b.num_actions as usize,
        );
        let delta: Vec<i64> = u16s(b.delta).into_iter().map(|d| d & 0x7fff).collect();
        let masks: Vec<i64> = b
            .masks
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as i64)
            .collect();
        let fallback: Vec<i64> = b.fallback_order.iter().map(|&x| x as i64).collect();
        let bad: Vec<bool> = b.dfa_bad.iter().map(|&x| x == 1).collect();
        let mut out = std::collections::BTreeMap::new();
        out.insert(
            "state_class",
            PyArray1::from_vec(py, u16s(b.state_class)).into_any(),
        );
        out.insert(
            "delta",
            PyArray1::from_vec(py, delta).reshape([q, c])?.into_any(),
        );
        out.insert("dfa_bad", PyArray1::from_vec(py, bad).into_any());
        out.insert(
            "product_mask",
            PyArray1::from_vec(py, u16s(b.product_mask))
                .reshape([s, q])?
                .into_any(),
        );
        out.insert("masks", PyArray1::from_vec(py, masks).into_any());
        out.insert(
            "fallback_order",
            PyArray1::from_vec(py, fallback).reshape([k, k])?.into_any(),
        );
        out.insert(
            "dfa_initial",
            (b.dfa_initial as i64).into_pyobject(py)?.into_any(),
        );
        Ok(out)
    }

    /// The number of encoded bytes.
    fn __len__(&self) -> usize {
        self.inner.bytes().len()
    }

    /// Tables are equal when their bytes are.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyTable>() {
            Ok(o) => o.get().inner.bytes() == self.inner.bytes(),
            Err(_) => false,
        }
    }

    /// Pickles as `Table.from_bytes(bytes)`: a worker process rebuilds and
    /// revalidates the same table, without a shared file.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let ctor = py.get_type::<PyTable>().getattr("from_bytes")?;
        let args = PyTuple::new(py, [PyBytes::new(py, self.inner.bytes())])?;
        PyTuple::new(py, [ctor.into_any(), args.into_any()])
    }

    fn __repr__(&self) -> String {
        let t = self.table();
        format!(
            "Table(states={}, dfa_states={}, actions={}, bytes={})",
            t.num_states(),
            t.dfa_states(),
            t.num_actions(),
            self.inner.bytes().len()
        )
    }
}
