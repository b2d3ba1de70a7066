//! The input half of the pipeline: a model (a file, or text in a named
//! format) and a formula, loaded as every front end loads them.
//!
//! The formula's propositions are resolved against the model before the
//! DFA is built ([`propositions::resolve`]): a quoted proposition that is
//! not a label of a PRISM model becomes a label from its expression, so
//! `shieldc`, the Python package and the C interface accept the same
//! formulas.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::ltl::{self, Dfa};
use crate::model::error::approx_count;
use crate::model::{self, prism, Format, LoadOptions, Mdp};
use crate::propositions;

use super::{Observer, Phase, PipelineError};

/// Where a model comes from.
#[derive(Debug, Clone, Copy)]
pub enum ModelInput<'a> {
    /// A file; the format from its extension (`.prism`/`.nm`/`.pm`,
    /// `.drn`, `.json`, `.umb`).
    File(&'a Path),
    /// Model text in `format`; `name` names it in diagnostics.
    Text {
        /// The format of the text.
        format: Format,
        /// The name diagnostics show for the text.
        name: &'a str,
        /// The model.
        text: &'a str,
    },
}

/// A loaded model, with its PRISM program when it is a PRISM model (the
/// program evaluates quoted propositions as expressions).
pub struct LoadedModel {
    /// The explored model.
    pub mdp: Mdp,
    /// The compiled PRISM program, for PRISM models.
    pub program: Option<prism::Program>,
    /// The model's bytes, as fingerprinted in the table.
    pub bytes: Vec<u8>,
}

/// Loads a model. For a PRISM model whose variables' ranges allow more
/// valuations than the state cap, `observer` gets a note before the
/// exploration starts (the reachable states may still be few).
///
/// ```
/// use host_compiler::model::{Format, LoadOptions};
/// use host_compiler::pipeline::{load_model, ModelInput};
///
/// let text = "mdp\nmodule m x : [0..1] init 0; [go] x=0 -> (x'=1); [stay] true -> true; endmodule\n";
/// let input = ModelInput::Text { format: Format::Prism, name: "m.prism", text };
/// let model = load_model(input, &LoadOptions::default(), &mut host_compiler::synth::NoProgress)?;
/// assert_eq!(model.mdp.num_states, 2);
/// # Ok::<(), host_compiler::pipeline::PipelineError>(())
/// ```
pub fn load_model(
    input: ModelInput<'_>,
    options: &LoadOptions,
    observer: &mut dyn Observer,
) -> Result<LoadedModel, PipelineError> {
    observer.phase(Phase::Model);
    let (format, name, bytes) = match input {
        ModelInput::File(path) => {
            let (format, bytes) = model::read_bytes(path)?;
            (format, path.display().to_string(), bytes)
        }
        ModelInput::Text { format, name, text } => (format, name.to_string(), text.into()),
    };
    if format != Format::Prism {
        let mdp = model::load_bytes(format, &name, &bytes, options)?;
        return Ok(LoadedModel {
            mdp,
            program: None,
            bytes,
        });
    }
    let text =
        String::from_utf8(bytes).map_err(|_| model::not_utf8(std::path::Path::new(&name)))?;
    let program = prism::compile_str(&name, &text, &options.consts)?;
    let declared = program.declared_valuations();
    if let Some(cap) = options.max_states {
        if declared > cap as f64 {
            observer.note(&format!(
                "this model declares up to {} valuations of its variables; \
                 the exploration stops past --max-states {cap}",
                approx_count(declared)
            ));
        }
    }
    let mdp = program.explore(options)?;
    Ok(LoadedModel {
        mdp,
        program: Some(program),
        bytes: text.into_bytes(),
    })
}

/// A model and a formula, loaded.
pub struct Inputs {
    /// The model (with labels for the formula's quoted propositions).
    pub mdp: Mdp,
    /// The formula's minimal bad-prefix DFA.
    pub dfa: Dfa,
    /// The formula text.
    pub formula: String,
    /// The model's bytes (for the fingerprint).
    pub model_bytes: Vec<u8>,
    /// Time to load the model.
    pub model_time: Duration,
    /// Time to build the DFA.
    pub dfa_time: Duration,
}

/// Loads the model, resolves the formula's propositions against it and
/// builds the formula's DFA with `ltl_options`.
///
/// ```
/// use host_compiler::model::{Format, LoadOptions};
/// use host_compiler::pipeline::{load_inputs, ModelInput};
///
/// let text = "mdp\nmodule m x : [0..1] init 0; [go] x=0 -> (x'=1); [stay] true -> true; endmodule\n";
/// let input = ModelInput::Text { format: Format::Prism, name: "m.prism", text };
/// let inputs = load_inputs(
///     input,
///     &LoadOptions::default(),
///     "G !\"x=1\"",
///     &host_compiler::ltl::CompileOptions::default(),
///     &mut host_compiler::synth::NoProgress,
/// )?;
/// assert_eq!(inputs.mdp.num_states, 2);
/// assert!(inputs.dfa.num_states >= 2);
/// # Ok::<(), host_compiler::pipeline::PipelineError>(())
/// ```
pub fn load_inputs(
    model: ModelInput<'_>,
    options: &LoadOptions,
    formula: &str,
    ltl_options: &ltl::CompileOptions,
    observer: &mut dyn Observer,
) -> Result<Inputs, PipelineError> {
    let t = Instant::now();
    let LoadedModel {
        mut mdp,
        program,
        bytes,
    } = load_model(model, options, observer)?;
    let model_time = t.elapsed();
    let t = Instant::now();
    observer.phase(Phase::Formula);
    // A formula that does not parse is reported as such, not as an
    // unknown proposition of its broken text.
    ltl::parser::parse_with_depth(formula, ltl_options.max_depth)?;
    propositions::resolve(formula, &mut mdp, program.as_ref())?;
    let (dfa, _) = ltl::compile_with(formula, ltl_options)?;
    let dfa_time = t.elapsed();
    // Whatever the caller does next works on the product.
    observer.phase(Phase::Synthesis);
    Ok(Inputs {
        mdp,
        dfa,
        formula: formula.to_string(),
        model_bytes: bytes,
        model_time,
        dfa_time,
    })
}
