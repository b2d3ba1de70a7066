//! The library pipeline every front end calls: model + formula + options →
//! shield table bytes and a report.
//!
//! `shieldc compile`, the Python package's `shield.compile` and any other
//! front end call [`compile`] with a [`CompileRequest`]; the commands that
//! need only the loaded inputs (`check`, `solve`, `explain`, `render`)
//! call [`load_inputs`]. The steps, each also a public function:
//! 1. [`load_inputs`]: the model ([`load_model`]), the formula's
//!    propositions resolved against it, the formula's DFA;
//! 2. [`synth::synthesize`]: product, winning region, values;
//! 3. [`emit_table`]: body, quotient choice, binding, fingerprint,
//!    encoding, security section, signature.
//!
//! The pipeline prints nothing: progress, phases and notes go to an
//! [`Observer`] the front end supplies.

mod inputs;
mod table;

pub use inputs::{load_inputs, load_model, Inputs, LoadedModel, ModelInput};
pub use table::{emit_table, EmittedTable, TableRequest};

use std::path::Path;
use std::time::{Duration, Instant};

use crate::emit::{EmitError, EmitOptions};
use crate::ltl;
use crate::model::LoadOptions;
use crate::synth::{self, quotient, QuantOptions, Synthesis, Threshold};

/// When `shieldc compile` indexes the table by quotient classes of model
/// states (row classes, [`quotient::table_rows`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QuotientMode {
    /// Whenever there are fewer classes than model states (or with
    /// `--quotient-map`): the table's encoder leads from the variables
    /// (a binding's too) to the classes.
    #[default]
    Auto,
    /// Never: the table is indexed by model states.
    Off,
}

/// The engine options of the probabilistic settings (`--risk`, `--relative`,
/// `--horizon`, `--precision`); `None` (qualitative shield) when no
/// threshold and no horizon is given, unless `force` (run-time values need
/// the values computed).
pub fn quant_options(
    risk: Option<f64>,
    relative: Option<f64>,
    horizon: Option<u32>,
    precision: Option<f64>,
    force: bool,
) -> Option<QuantOptions> {
    let threshold = match (risk, relative) {
        (Some(e), _) => Threshold::Absolute(e),
        (None, Some(d)) => Threshold::Relative(d),
        (None, None) => Threshold::None,
    };
    if threshold == Threshold::None && !force && horizon.is_none() {
        return None;
    }
    let mut o = QuantOptions {
        threshold,
        horizon,
        ..Default::default()
    };
    if let Some(p) = precision {
        o.precision = p;
    }
    Some(o)
}

/// A stage of [`compile`], for an [`Observer`] that, e.g., applies a
/// memory budget per stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Phase {
    /// Reading and exploring the model.
    Model,
    /// Building the formula's DFA.
    Formula,
    /// Product, winning region, values.
    Synthesis,
    /// Building and encoding the table.
    Output,
}

/// What a front end hears from the pipeline while it runs: the engine's
/// progress ([`synth::Progress`]), the phases and notes (facts worth a
/// line on a terminal, never errors). Every method has a do-nothing
/// default; [`synth::NoProgress`] is the silent observer.
pub trait Observer: synth::Progress {
    /// A phase starts.
    fn phase(&mut self, _phase: Phase) {}
    /// A note for the user (no trailing newline, no `note:` prefix).
    fn note(&mut self, _text: &str) {}
}

impl Observer for synth::NoProgress {}

/// Why the pipeline stopped.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[non_exhaustive]
pub enum PipelineError {
    /// The model could not be read or explored.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A formula proposition names nothing in the model.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Proposition(#[from] crate::propositions::PropositionError),
    /// The formula is not a safety formula, or too large.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Formula(#[from] crate::ltl::LtlError),
    /// Synthesis failed.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Synthesis(#[from] crate::synth::SynthError),
    /// Building or encoding the table failed.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Emit(#[from] EmitError),
    /// The CAN binding file is wrong.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Binding(#[from] crate::binding::BindingFileError),
    /// The signing key could not be read or used.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Signing(#[from] crate::signing::SigningError),
    /// A multi-agent game, coalition or table was refused.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Multi(#[from] crate::multi::MultiError),
    /// Options that exclude each other or a value out of range.
    #[error("{0}")]
    #[diagnostic(code(shieldc::options))]
    Options(String),
}

/// Everything [`compile`] needs: the same settings as `shieldc compile`'s
/// flags (`docs/shieldc.md`).
#[derive(Debug, Clone)]
pub struct CompileRequest<'a> {
    /// The model.
    pub model: ModelInput<'a>,
    /// Constants, state cap, deadlock fixing.
    pub load: LoadOptions,
    /// The safety LTL formula.
    pub formula: &'a str,
    /// Limits of the DFA construction.
    pub ltl: ltl::CompileOptions,
    /// The probabilistic settings ([`quant_options`]); `None`: the
    /// qualitative (almost-sure) shield.
    pub quant: Option<QuantOptions>,
    /// Fail-safe, fallback order, run-time values.
    pub emit: EmitOptions,
    /// When to index by quotient classes.
    pub quotient: QuotientMode,
    /// Whether the system reports quotient classes (`--quotient-map`):
    /// the table is then indexed by them and [`Compiled::rows`] is the map.
    pub quotient_map: bool,
    /// A CAN binding file to compile into the table.
    pub binding: Option<&'a Path>,
    /// A secret key to sign the table with.
    pub sign: Option<&'a Path>,
    /// The signed security section; `None`: no section.
    pub security: Option<shield_core::Security>,
    /// Also compute the bisimulation quotient of the product (its size is
    /// reported).
    pub bisimulation: bool,
}

impl<'a> CompileRequest<'a> {
    /// A request with `shieldc compile`'s defaults: qualitative shield,
    /// quotient `auto`, no binding, no signature.
    pub fn new(model: ModelInput<'a>, formula: &'a str) -> Self {
        CompileRequest {
            model,
            load: LoadOptions::default(),
            formula,
            ltl: ltl::CompileOptions::default(),
            quant: None,
            emit: EmitOptions::default(),
            quotient: QuotientMode::Auto,
            quotient_map: false,
            binding: None,
            sign: None,
            security: None,
            bisimulation: false,
        }
    }
}

/// A compiled table and what the pipeline found on the way.
pub struct Compiled {
    /// The table bytes (encoded, with security section and signature if
    /// asked).
    pub bytes: Vec<u8>,
    /// The loaded inputs (model, DFA, timings of loading).
    pub inputs: Inputs,
    /// The synthesis (product, winning region, values, timings).
    pub synthesis: Synthesis,
    /// The counts `shieldc compile` prints.
    pub summary: synth::Summary,
    /// The row classes of the model states; with `quotient_map` the
    /// state → class map the system must report.
    pub rows: quotient::Partition,
    /// Whether the table is indexed by the classes.
    pub use_quotient: bool,
    /// Encoded size of the table by model states and by classes, both
    /// without binding and signature, when they differ.
    pub sizes: Option<(usize, usize)>,
    /// The name of the table's fail-safe action (as displayed).
    pub fail_safe: String,
    /// The table's state encoder and the sizes of the forms considered.
    pub encoder: crate::encoder::EncoderChoice,
    /// Blocks of the product's bisimulation quotient, when asked.
    pub bisimulation_blocks: Option<u32>,
    /// Time to build and encode the table.
    pub emit_time: Duration,
}

/// Runs the whole pipeline: loads the model and the formula, synthesises
/// the shield and writes its table.
///
/// ```
/// use host_compiler::model::Format;
/// use host_compiler::pipeline::{compile, CompileRequest, ModelInput};
///
/// let text = "mdp\nmodule m x : [0..1] init 0; [go] x=0 -> (x'=1); [stay] true -> true; endmodule\n";
/// let request = CompileRequest::new(
///     ModelInput::Text { format: Format::Prism, name: "m.prism", text },
///     "G !\"x=1\"",
/// );
/// let compiled = compile(&request, &mut host_compiler::synth::NoProgress)?;
/// let table = shield_core::Table::from_bytes(&compiled.bytes).expect("a valid table");
/// assert_eq!(table.num_states(), 2);
/// assert!(compiled.summary.initial_allowed);
/// # Ok::<(), host_compiler::pipeline::PipelineError>(())
/// ```
pub fn compile(
    request: &CompileRequest<'_>,
    observer: &mut dyn Observer,
) -> Result<Compiled, PipelineError> {
    if request.quotient == QuotientMode::Off && request.quotient_map {
        return Err(PipelineError::Options(
            "`quotient = off` and `quotient-map` exclude each other".into(),
        ));
    }
    let inputs = load_inputs(
        request.model,
        &request.load,
        request.formula,
        &request.ltl,
        observer,
    )?;
    let options = synth::Options {
        quant: request.quant.clone(),
    };
    let synthesis = synth::synthesize(&inputs.mdp, &inputs.dfa, &options, observer)?;
    observer.phase(Phase::Output);
    let t = Instant::now();
    let emitted = emit_table(
        &inputs.mdp,
        &inputs.dfa,
        &synthesis,
        &TableRequest {
            model_bytes: &inputs.model_bytes,
            formula: &inputs.formula,
            consts: &request.load.consts,
            quant: &options.quant,
            emit: &request.emit,
            quotient: request.quotient,
            quotient_map: request.quotient_map,
            binding: request.binding,
            sign: request.sign,
            security: request.security,
        },
    )?;
    let emit_time = t.elapsed();
    let bisimulation_blocks = request
        .bisimulation
        .then(|| quotient::bisimulation(&inputs.mdp, &synthesis.groups, &synthesis).blocks);
    let summary = synthesis.summary(&inputs.mdp, &inputs.dfa);
    Ok(Compiled {
        bytes: emitted.bytes,
        summary,
        rows: emitted.rows,
        use_quotient: emitted.use_quotient,
        sizes: emitted.sizes,
        fail_safe: emitted.fail_safe,
        encoder: emitted.encoder,
        bisimulation_blocks,
        emit_time,
        inputs,
        synthesis,
    })
}
