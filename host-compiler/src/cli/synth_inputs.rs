//! What the synthesis subcommands (`compile`, `solve`, `check`,
//! `explain`, `render`) share: the model and formula flags, the limits of
//! the DFA construction, the probabilistic flags, the terminal
//! [`Observer`] (progress bars or lines, phases for the memory budget,
//! notes) and the loading of the inputs through the library pipeline.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use miette::{miette, Report};

use host_compiler::ltl;
use host_compiler::model::error::approx_count;
use host_compiler::model::LoadOptions;
use host_compiler::pipeline::{self, ModelInput, Observer, Phase};
use host_compiler::synth::{Progress, QuantOptions};

use super::model_options::{ModelOptions, PROGRESS_INTERVAL};

/// Model and formula options shared by the synthesis subcommands.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Inputs {
    /// The model file (`.prism`/`.nm`/`.pm`, `.drn`, `.json` or `.umb`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub load: ModelOptions,
    /// The safety LTL formula; propositions are model label names (or,
    /// quoted, PRISM expressions over a PRISM model's variables).
    #[arg(long)]
    pub formula: Option<String>,
}

impl Inputs {
    /// Loads the `--model` and the `--formula` with these flags' model
    /// options and the given limits of the DFA construction.
    pub fn load(&self, ltl_options: &ltl::CompileOptions) -> miette::Result<Loaded> {
        load_inputs_with(
            self.model.as_deref(),
            &self.load.load_options(Vec::new())?,
            self.formula.as_deref(),
            ltl_options,
        )
    }
}

/// Limits of the formula-to-DFA construction, shared by the subcommands
/// that compile a formula.
#[derive(Debug, Clone, clap::Args)]
pub struct LtlArgs {
    /// Work budget of the DFA construction, in formula operations (about
    /// 10^7 per second); past it the formula is rejected with
    /// `ltl::work_limit`.
    #[arg(long, value_name = "N", default_value_t = ltl::DEFAULT_MAX_WORK)]
    pub ltl_budget: u64,
    /// Heap the DFA construction may use on top of what is in use when it
    /// starts: a size such as `2GiB`, or `off` (then only `--max-memory`
    /// applies); past it the formula is rejected with `limits::ltl_memory`
    /// (exit code 2).
    #[arg(long, value_name = "SIZE", default_value = "2GiB")]
    pub ltl_memory: crate::limits::MemoryLimit,
}

impl LtlArgs {
    /// The construction options these flags select. Also sets the
    /// formula's heap budget (`--ltl-memory`), which the allocator applies
    /// while the phase is `Formula`.
    pub fn options(&self) -> ltl::CompileOptions {
        crate::limits::set_formula_budget(self.ltl_memory.bytes());
        ltl::CompileOptions {
            max_work: self.ltl_budget,
            ..ltl::CompileOptions::default()
        }
    }
}

/// Probabilistic options shared by `compile` and `solve`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct QuantArgs {
    /// Probabilistic shield: allow the actions whose safety probability is
    /// at least `1 - EPS`.
    #[arg(long, value_name = "EPS", conflicts_with = "relative")]
    pub risk: Option<f64>,
    /// Probabilistic shield: allow the actions whose safety probability is
    /// at least `DELTA` times the best action's (always the best one).
    #[arg(long, value_name = "DELTA")]
    pub relative: Option<f64>,
    /// Finite horizon `H` (`Pmax[G<=H !bad]`) instead of `G !bad`.
    #[arg(long, value_name = "H")]
    pub horizon: Option<u32>,
    /// Precision (absolute) of interval iteration.
    #[arg(long, value_name = "P")]
    pub precision: Option<f64>,
    /// Most work units of a `--horizon` iteration (steps times the states a
    /// step updates and their transitions; default 2·10^9, about 14 s); the iteration
    /// stops early by itself once its values stop changing.
    #[arg(long, value_name = "N")]
    pub horizon_budget: Option<u64>,
}

/// Progress on stderr: bars when stderr is a terminal, otherwise (a log,
/// a CI job) one line every [`PROGRESS_INTERVAL`] during a long phase.
/// The engine calls [`Progress::update`] once per 65536 items, so the time
/// check here is rare.
pub struct Bars {
    enabled: bool,
    bar: Option<indicatif::ProgressBar>,
    /// The running phase, its total, when it started and when the last
    /// line was printed (lines mode).
    phase: &'static str,
    total: Option<u64>,
    started: Instant,
    last_line: Instant,
}

impl Bars {
    /// Bars that draw iff stderr is a terminal (progress lines otherwise).
    pub fn new() -> Self {
        let now = Instant::now();
        Bars {
            enabled: std::io::stderr().is_terminal(),
            bar: None,
            phase: "",
            total: None,
            started: now,
            last_line: now,
        }
    }
}

impl Default for Bars {
    fn default() -> Self {
        Self::new()
    }
}

impl Observer for Bars {
    fn phase(&mut self, phase: Phase) {
        use crate::limits::{set_phase, Phase as Limits};
        set_phase(match phase {
            Phase::Model => Limits::Model,
            Phase::Formula => Limits::Formula,
            Phase::Synthesis => Limits::Synthesis,
            _ => Limits::Output,
        });
    }
    fn note(&mut self, text: &str) {
        eprintln!("note: {text}");
    }
}

impl Progress for Bars {
    fn start(&mut self, phase: &'static str, total: Option<u64>) {
        let now = Instant::now();
        (self.phase, self.total, self.started, self.last_line) = (phase, total, now, now);
        if !self.enabled {
            return;
        }
        let bar = match total {
            Some(n) => indicatif::ProgressBar::new(n),
            None => indicatif::ProgressBar::new_spinner(),
        };
        bar.set_message(phase);
        let style = match total {
            Some(_) => {
                indicatif::ProgressStyle::with_template("{msg:24} {bar:40} {pos}/{len} {elapsed}")
            }
            None => indicatif::ProgressStyle::with_template("{spinner} {msg:24} {pos} {elapsed}"),
        };
        if let Ok(style) = style {
            bar.set_style(style);
        }
        self.bar = Some(bar);
    }
    fn update(&mut self, done: u64) {
        if let Some(b) = &self.bar {
            b.set_position(done);
            return;
        }
        let now = Instant::now();
        if self.enabled || now.duration_since(self.last_line) < PROGRESS_INTERVAL {
            return;
        }
        self.last_line = now;
        let secs = now.duration_since(self.started).as_secs_f64().max(1e-9);
        let of = self.total.map_or(String::new(), |t| format!(" of {t}"));
        eprintln!(
            "{}: {done}{of} ({}/s, {secs:.0} s)",
            self.phase,
            approx_count(done as f64 / secs)
        );
    }
    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// The parsed inputs of a synthesis subcommand.
pub type Loaded = pipeline::Inputs;

/// Loads the model and compiles the formula with explicit limits of the
/// DFA construction: the library's [`pipeline::load_inputs`] on the `--model` file.
pub fn load_inputs_with(
    model_path: Option<&Path>,
    options: &LoadOptions,
    formula: Option<&str>,
    ltl_options: &ltl::CompileOptions,
) -> miette::Result<Loaded> {
    let model_path = model_path.ok_or_else(|| miette!("no model given (--model FILE)"))?;
    let formula = formula.ok_or_else(|| miette!("no formula given (--formula F)"))?;
    pipeline::load_inputs(
        ModelInput::File(model_path),
        options,
        formula,
        ltl_options,
        &mut Bars::new(),
    )
    .map_err(Report::new)
}

/// Turns the probabilistic flags into engine options.
pub fn quant_options(q: &QuantArgs, force: bool) -> Option<QuantOptions> {
    pipeline::quant_options(q.risk, q.relative, q.horizon, q.precision, force).map(|mut o| {
        if let Some(budget) = q.horizon_budget {
            o.max_horizon_work = budget;
        }
        o
    })
}
