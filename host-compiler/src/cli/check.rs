//! `shieldc check`: re-verify a table against its model and formula.
//!
//! Exit code 0 when the table certifies safety (closure, initial state
//! allowed and, with `--maximal`, maximal permissiveness), 1 when it does
//! not, 2 for bad input.

use std::path::PathBuf;
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, Report, WrapErr};
use shield_core::Table;

use host_compiler::synth::check::check;

use super::compile::{load_inputs_with, parse_consts, Inputs, LtlArgs};

/// Arguments of `shieldc check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The table file.
    pub table: PathBuf,
    #[command(flatten)]
    pub inputs: Inputs,
    #[command(flatten)]
    pub ltl: LtlArgs,
    /// Also check that the table is maximally permissive.
    #[arg(long)]
    pub maximal: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shieldc check`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let bytes = std::fs::read(&args.table)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {}", args.table.display()))?;
    let table = Table::from_bytes(&bytes)
        .map_err(|e| miette!("{} is not a valid shield table: {e}", args.table.display()))?;
    let loaded = load_inputs_with(
        args.inputs.model.as_deref(),
        parse_consts(&args.inputs.consts)?,
        args.inputs.formula.as_deref(),
        args.inputs.fix_deadlocks,
        &args.ltl.options(),
    )?;
    let report = check(&table, &loaded.mdp, &loaded.dfa, args.maximal).map_err(Report::new)?;
    let file_index = |s: u32| loaded.mdp.file_index.as_ref().map_or(s, |f| f[s as usize]);
    if args.json {
        let mut v = serde_json::to_value(&report).into_diagnostic()?;
        v["ok"] = report.ok().into();
        println!("{v}");
    } else {
        println!(
            "explored         {} reachable (state, DFA state) pairs",
            report.explored
        );
        println!("allowed cells    {}", report.allowed_cells);
        println!("initial allowed  {}", report.initial_allowed);
        for v in &report.violations {
            println!(
                "violation: state {} (DFA state {}): {}",
                file_index(v.state),
                v.dfa_state,
                v.what
            );
        }
        if report.violation_count > report.violations.len() as u64 {
            println!("... {} violations in all", report.violation_count);
        }
        if report.ok() {
            println!(
                "OK: the table is closed{}",
                if args.maximal {
                    " and maximally permissive"
                } else {
                    ""
                }
            );
        } else {
            println!("FAILED: {} violation(s)", report.violation_count);
        }
    }
    Ok(if report.ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
