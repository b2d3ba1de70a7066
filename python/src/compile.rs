//! `shield.compile(...)`: `shieldc compile` as a function, through the host
//! compiler's library pipeline (`pipeline::compile`, the function `shieldc
//! compile` calls; `pipeline::load_model` for `shield.load_model`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use host_compiler::emit::EmitOptions;
use host_compiler::model::{Format, LoadOptions};
use host_compiler::pipeline::{self, CompileRequest, QuotientMode};
use host_compiler::{ltl, synth};
use pyo3::prelude::*;

use crate::errors::{compile_error, option_error};
use crate::table::PyTable;

/// Where the model comes from: a file (format from its extension, as
/// `shieldc`) or text (format given or guessed).
enum ModelInput {
    File(PathBuf),
    Text(String),
}

impl ModelInput {
    /// A `str`/`os.PathLike` naming an existing file is a file; any other
    /// `str` is model text.
    fn of(model: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(text) = model.extract::<String>() {
            let looks_like_path = !text.contains('\n') && Path::new(&text).is_file();
            return Ok(if looks_like_path {
                ModelInput::File(PathBuf::from(text))
            } else {
                ModelInput::Text(text)
            });
        }
        Ok(ModelInput::File(model.extract::<PathBuf>()?))
    }
}

/// The format of model text: `format` when given, else JSON for text that
/// starts with `{`, DRN when it has an `@type` line, PRISM otherwise.
fn text_format(py: Python<'_>, text: &str, format: Option<&str>) -> PyResult<Format> {
    match format.map(str::to_ascii_lowercase).as_deref() {
        Some("prism") => Ok(Format::Prism),
        Some("drn") => Ok(Format::Drn),
        Some("json") => Ok(Format::Json),
        Some(other) => Err(option_error(
            py,
            format!("unknown model format `{other}`: expected prism, drn or json"),
        )),
        None if text.trim_start().starts_with('{') => Ok(Format::Json),
        None if text.lines().any(|l| l.trim_start().starts_with("@type")) => Ok(Format::Drn),
        None => Ok(Format::Prism),
    }
}

/// A constant's value as `shieldc`'s `--const` text.
fn const_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(b) = value.extract::<bool>() {
        return Ok(b.to_string());
    }
    Ok(value.str()?.to_string())
}

/// A loaded model: the MDP, the bytes that are fingerprinted, and the
/// constants as `(name, text)`.
pub type LoadedModel = (host_compiler::model::Mdp, Vec<u8>, Vec<(String, String)>);

/// The constants as `(name, text)`, each checked as `shieldc` checks a
/// `--const` item.
fn const_pairs(
    py: Python<'_>,
    consts: Option<BTreeMap<String, Bound<'_, PyAny>>>,
) -> PyResult<Vec<(String, String)>> {
    let mut out = Vec::new();
    for (k, v) in consts.unwrap_or_default() {
        out.push(LoadOptions::const_pair(&k, &const_text(&v)?).map_err(|e| option_error(py, e))?);
    }
    Ok(out)
}

/// The library's view of a model input.
fn pipeline_input<'a>(
    py: Python<'_>,
    input: &'a ModelInput,
    format: Option<&str>,
) -> PyResult<pipeline::ModelInput<'a>> {
    Ok(match input {
        ModelInput::File(path) => pipeline::ModelInput::File(path),
        ModelInput::Text(text) => pipeline::ModelInput::Text {
            format: text_format(py, text, format)?,
            name: "<model>",
            text,
        },
    })
}

/// Loads a model as `shieldc` does (see [`LoadedModel`]).
pub fn load(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    consts: Option<BTreeMap<String, Bound<'_, PyAny>>>,
    format: Option<&str>,
    fix_deadlocks: bool,
) -> PyResult<LoadedModel> {
    let const_pairs = const_pairs(py, consts)?;
    let input = ModelInput::of(model)?;
    let load_options = LoadOptions {
        consts: const_pairs.clone(),
        fix_deadlocks,
        ..Default::default()
    };
    let loaded = pipeline::load_model(
        pipeline_input(py, &input, format)?,
        &load_options,
        &mut synth::NoProgress,
    )
    .map_err(|e| compile_error(py, &e))?;
    Ok((loaded.mdp, loaded.bytes, const_pairs))
}

/// Compiles a shield table from a model and a safety LTL formula, with the
/// options and the diagnostics of `shieldc compile` (see
/// `docs/shieldc.md`; a flag `--x-y` is the keyword `x_y`).
///
/// `model` is a path (`str` or `os.PathLike`; the format from the
/// extension) or the model text (`format` = "prism", "drn" or "json",
/// guessed when omitted). `consts` maps undefined constants to values.
/// Raises `shield.CompileError` with the diagnostic text and span; warns
/// (`RuntimeWarning`) when the initial state is not safe, and raises with
/// `require_safe_init=True`.
#[pyfunction]
#[pyo3(signature = (
    model, formula, *, consts = None, format = None, fix_deadlocks = false,
    risk = None, relative = None, horizon = None, precision = None,
    runtime_threshold = false, fallback = None, fail_safe = None,
    quotient = "auto", binding = None, sign = None, require_safe_init = false,
    ltl_budget = None, security_version = None, product_id = None,
))]
#[allow(clippy::too_many_arguments)]
pub fn compile(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    formula: &str,
    consts: Option<BTreeMap<String, Bound<'_, PyAny>>>,
    format: Option<&str>,
    fix_deadlocks: bool,
    risk: Option<f64>,
    relative: Option<f64>,
    horizon: Option<u32>,
    precision: Option<f64>,
    runtime_threshold: bool,
    fallback: Option<Vec<String>>,
    fail_safe: Option<String>,
    quotient: &str,
    binding: Option<PathBuf>,
    sign: Option<PathBuf>,
    require_safe_init: bool,
    ltl_budget: Option<u64>,
    security_version: Option<u32>,
    product_id: Option<u32>,
) -> PyResult<PyTable> {
    if product_id == Some(0) {
        return Err(option_error(
            py,
            "`product_id = 0` means any product: leave it out instead".into(),
        ));
    }
    // The signed security section, as `--security-version` / `--product-id`.
    let security =
        (security_version.is_some() || product_id.is_some()).then(|| shield_core::Security {
            version: security_version.unwrap_or(0),
            key_id: 0,
            product_id: product_id.unwrap_or(0),
        });
    if risk.is_some() && relative.is_some() {
        return Err(option_error(
            py,
            "`risk` and `relative` exclude each other".into(),
        ));
    }
    let quotient = match quotient {
        "auto" => QuotientMode::Auto,
        "off" => QuotientMode::Off,
        other => {
            return Err(option_error(
                py,
                format!("quotient must be \"auto\" or \"off\", not `{other}`"),
            ))
        }
    };
    let input = ModelInput::of(model)?;
    let request = CompileRequest {
        load: LoadOptions {
            consts: const_pairs(py, consts)?,
            fix_deadlocks,
            ..Default::default()
        },
        ltl: ltl::CompileOptions {
            max_work: ltl_budget.unwrap_or(ltl::DEFAULT_MAX_WORK),
            ..ltl::CompileOptions::default()
        },
        quant: pipeline::quant_options(risk, relative, horizon, precision, runtime_threshold),
        emit: EmitOptions {
            fail_safe,
            fallback: fallback.unwrap_or_default(),
            runtime_values: runtime_threshold,
        },
        quotient,
        binding: binding.as_deref(),
        sign: sign.as_deref(),
        security,
        ..CompileRequest::new(pipeline_input(py, &input, format)?, formula)
    };
    // The pipeline holds no Python object: let other threads run.
    let result = py.detach(|| {
        pipeline::compile(&request, &mut synth::NoProgress)
            .map(|c| (c.bytes, c.summary.initial_winning))
    });
    let (bytes, safe_init) = result.map_err(|e| compile_error(py, &e))?;
    if !safe_init {
        let text = "the initial state is not safe: no strategy avoids the violation from it";
        if require_safe_init {
            return Err(option_error(
                py,
                format!("{text}; no table (require_safe_init=True)"),
            ));
        }
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyRuntimeWarning>()
                .into_any(),
            &std::ffi::CString::new(format!(
                "{text}; its shield emits the fail-safe action from the start"
            ))?,
            1,
        )?;
    }
    PyTable::new(bytes)
}
