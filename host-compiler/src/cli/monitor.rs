//! `shieldc monitor`: build the minimal bad-prefix DFA of a formula and
//! export it.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use miette::{IntoDiagnostic, WrapErr};

use host_compiler::ltl::{self, export, CompileOptions};

/// Output formats of `shieldc monitor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// `{"aps", "states", "initial", "bad", "delta"}` with `delta[q][letter]`.
    Json,
    /// Hanoi Omega-Automata (readable by Spot); Büchi on the non-bad states.
    Hoa,
    /// Graphviz DOT.
    Dot,
}

/// Arguments of `shieldc monitor`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The safety LTL formula, e.g. 'G(request -> X[2] grant)'.
    pub formula: String,
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    pub format: Format,
    /// Write to this file instead of standard output.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Give up when the unminimised automaton exceeds this many states.
    #[arg(long, default_value_t = CompileOptions::default().max_states)]
    pub max_states: usize,
    #[command(flatten)]
    pub ltl: super::synth_inputs::LtlArgs,
    /// Do not print the statistics (states, classes, time) to standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `shieldc monitor`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let opts = CompileOptions {
        max_states: args.max_states,
        ..args.ltl.options()
    };
    crate::limits::set_phase(crate::limits::Phase::Formula);
    let (dfa, stats) = ltl::compile_with(&args.formula, &opts)?;
    crate::limits::set_phase(crate::limits::Phase::Output);
    let text = match args.format {
        Format::Json => export::to_json(&dfa)?,
        Format::Hoa => export::to_hoa(&dfa, &args.formula),
        Format::Dot => export::to_dot(&dfa, &args.formula),
    };
    match &args.output {
        Some(path) => std::fs::write(path, text)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write {}", path.display()))?,
        None => std::io::stdout()
            .write_all(text.as_bytes())
            .into_diagnostic()
            .wrap_err("cannot write to standard output")?,
    }
    if !args.quiet {
        eprintln!(
            "monitor: {} states ({} explored), {} letter classes over {} propositions, {} safety{}, {} work units, {:.3} ms (exploration {:.3} ms, safety decision {:.3} ms)",
            stats.states,
            stats.explored_states,
            stats.classes,
            stats.aps,
            match stats.safety {
                ltl::Safety::Syntactic => "syntactic",
                ltl::Safety::Semantic => "semantic",
            },
            if stats.tableau_states > 0 {
                format!(
                    " ({} tableau states, {} product states)",
                    stats.tableau_states, stats.product_states
                )
            } else {
                String::new()
            },
            stats.work,
            stats.elapsed.as_secs_f64() * 1e3,
            stats.explore_time.as_secs_f64() * 1e3,
            stats.safety_time.as_secs_f64() * 1e3,
        );
    }
    Ok(ExitCode::SUCCESS)
}
