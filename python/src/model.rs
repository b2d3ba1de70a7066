//! `shield.Model`: a loaded model's states, labels and transitions, for
//! building environments and label functions that match a table.

use std::collections::BTreeMap;

use numpy::PyArray1;
use numpy::PyArrayMethods;
use pyo3::prelude::*;

use host_compiler::model::Mdp;

/// A labelled MDP as the host compiler reads it (same state numbering as
/// the tables compiled from it without quotient). Transitions are in
/// compressed sparse rows: the choices of state `s` are
/// `state_choices[s]:state_choices[s+1]`, choice `c` has action
/// `action_names[choice_action[c]]` and successors
/// `succ[choice_trans[c]:choice_trans[c+1]]` with probabilities `prob[...]`.
#[pyclass(name = "Model", module = "shield", frozen)]
pub struct PyModel {
    mdp: Mdp,
}

#[pymethods]
impl PyModel {
    /// Number of states.
    #[getter]
    fn num_states(&self) -> u32 {
        self.mdp.num_states
    }

    /// The initial states.
    #[getter]
    fn initial(&self) -> Vec<u32> {
        self.mdp.initial.clone()
    }

    /// The model's action names (PRISM's unlabelled commands: "").
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.mdp.action_names.clone()
    }

    /// The label names.
    #[getter]
    fn label_names(&self) -> Vec<String> {
        self.mdp.labels.iter().map(|l| l.name.clone()).collect()
    }

    /// Membership of label `name`, a bool array over states.
    fn label<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let l = self.mdp.label(name).ok_or_else(|| {
            pyo3::exceptions::PyKeyError::new_err(format!("the model has no label `{name}`"))
        })?;
        let v: Vec<bool> = (0..self.mdp.num_states).map(|s| l.contains(s)).collect();
        Ok(PyArray1::from_vec(py, v))
    }

    /// The variable names (PRISM models; empty otherwise).
    #[getter]
    fn variables(&self) -> Vec<String> {
        self.mdp
            .valuations
            .as_ref()
            .map(|v| v.names.clone())
            .unwrap_or_default()
    }

    /// The variable values, a `(num_states, len(variables))` int32 array,
    /// or None when the model has no valuations.
    #[getter]
    fn valuations<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, numpy::PyArray2<i32>>>> {
        let Some(v) = &self.mdp.valuations else {
            return Ok(None);
        };
        let n = v.names.len();
        let arr =
            PyArray1::from_vec(py, v.values.clone()).reshape([self.mdp.num_states as usize, n])?;
        Ok(Some(arr))
    }

    /// The CSR arrays: `state_choices`, `choice_action`, `choice_trans`,
    /// `succ` (int64) and `prob` (float64).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<BTreeMap<&'static str, Bound<'py, PyAny>>> {
        let m = &self.mdp;
        let ints =
            |v: &[u32]| PyArray1::from_vec(py, v.iter().map(|&x| x as i64).collect()).into_any();
        let probs: Vec<f64> = (0..m.num_transitions())
            .map(|t| m.prob.get(t).unwrap_or(0.0))
            .collect();
        let mut out = BTreeMap::new();
        out.insert("state_choices", ints(&m.state_choices));
        out.insert("choice_action", ints(&m.choice_action));
        out.insert("choice_trans", ints(&m.choice_trans));
        out.insert("succ", ints(&m.succ));
        out.insert("prob", PyArray1::from_vec(py, probs).into_any());
        Ok(out)
    }
}

/// Loads a model with the reader of `shieldc` (`model` a path or the model
/// text, as for `shield.compile`).
#[pyfunction]
#[pyo3(signature = (model, *, consts = None, format = None, fix_deadlocks = false))]
pub fn load_model(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    consts: Option<BTreeMap<String, Bound<'_, PyAny>>>,
    format: Option<&str>,
    fix_deadlocks: bool,
) -> PyResult<PyModel> {
    let (mdp, _, _) = crate::compile::load(py, model, consts, format, fix_deadlocks)?;
    Ok(PyModel { mdp })
}
