//! `shieldc check`: re-verify a table against its model and formula.
//!
//! Exit code 0 when the table certifies safety (closure, initial state
//! allowed and, with `--maximal`, maximal permissiveness) and, for a table
//! with a CAN binding, the binding's command certificate holds (every
//! action the shield emits reads back as itself through the gateway's
//! decoder, `host_compiler::binding::certify`); 1 when either does not; 2
//! for bad input.
//!
//! Every table is checked through the map the system uses to find its row:
//! by default the table's own state encoder (each model state's valuation
//! goes through `Table::row_of`, the target's code, so a quotient table is
//! certified together with its class indexing); `--quotient-map FILE`
//! (written by `compile --quotient-map`) or `--binding FILE` (the CAN
//! binding the table carries: each model state's values of the bound
//! variables, in the encoder's order, go through the table's encoder, as
//! on the gateway) instead.

use std::path::PathBuf;
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, Report, WrapErr};
use shield_core::Table;

use host_compiler::binding::certify::{certify_command, CommandCertificate};
use host_compiler::binding::states::table_states_of_model;
use host_compiler::binding::BindingTarget;
use host_compiler::model::Mdp;
use host_compiler::synth::check::check_mapped;
use host_compiler::synth::quotient::QuotientMap;

use super::synth_inputs::{Inputs, LtlArgs};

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
    /// The table is indexed by quotient classes: read each model state's
    /// class from this map (`compile --quotient-map`).
    #[arg(long, value_name = "FILE", conflicts_with = "binding")]
    pub quotient_map: Option<PathBuf>,
    /// Find each model state's table row through the table's CAN binding,
    /// compiled from this binding file: the bound variables' values, in
    /// the encoder's order, through the table's encoder, as the gateway
    /// does (certifies that the binding's variables and ranges fit).
    #[arg(long, value_name = "FILE")]
    pub binding: Option<PathBuf>,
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
    let loaded = args.inputs.load(&args.ltl.options())?;
    let map = table_state_map(&args, &table, &loaded.mdp)?;
    let report = check_mapped(
        &table,
        &loaded.mdp,
        &loaded.dfa,
        args.maximal,
        map.as_deref(),
    )
    .map_err(Report::new)?;
    let command = certify_binding_command(&table)?;
    let ok = report.ok() && command.as_ref().is_none_or(|c| c.is_ok());
    let file_index = |s: u32| loaded.mdp.file_index.as_ref().map_or(s, |f| f[s as usize]);
    if args.json {
        let mut v = serde_json::to_value(&report).into_diagnostic()?;
        if let Some(c) = &command {
            v["binding_command"] = match c {
                Ok(cert) => serde_json::json!({
                    "ok": true,
                    "bins": cert.bins,
                    "actions": cert.actions.iter().map(|r| serde_json::json!({"action": r.action, "raw": r.raw})).collect::<Vec<_>>(),
                }),
                Err(why) => serde_json::json!({ "ok": false, "error": why }),
            };
        }
        v["ok"] = ok.into();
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
        match &command {
            Some(Ok(cert)) => println!(
                "binding command  {} emitted action(s) read back as themselves ({} bins, one action each)",
                cert.actions.len(),
                cert.bins
            ),
            Some(Err(why)) => println!("binding command  FAILED: {why}"),
            None => {}
        }
        if ok {
            println!(
                "OK: the table is closed{}{}",
                if args.maximal {
                    " and maximally permissive"
                } else {
                    ""
                },
                if command.is_some() {
                    "; its binding reads every emitted command back as itself"
                } else {
                    ""
                }
            );
        } else if !report.ok() {
            println!("FAILED: {} violation(s)", report.violation_count);
        } else {
            println!("FAILED: the binding's command decoding does not certify");
        }
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The table row of every model state (see the module docs).
fn table_state_map(args: &Args, table: &Table<'_>, mdp: &Mdp) -> miette::Result<Option<Vec<u32>>> {
    if let Some(path) = &args.quotient_map {
        let text = std::fs::read_to_string(path)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot read {}", path.display()))?;
        let map = QuotientMap::parse(&text)
            .map_err(|e| miette!("{} is not a quotient map: {e}", path.display()))?;
        if map.blocks != table.num_states() {
            return Err(miette!(
                "{} has {} classes but the table has {} rows",
                path.display(),
                map.blocks,
                table.num_states()
            ));
        }
        return Ok(Some(map.map));
    }
    if let Some(path) = &args.binding {
        let section = table
            .body()
            .binding
            .ok_or_else(|| miette!("{} has no binding section", args.table.display()))?;
        let spec = shield_core::binding::BindingSpec::from_bytes(section)
            .map_err(|e| miette!("the table's binding section is invalid: {e}"))?;
        let valuations = mdp.valuations.as_ref().ok_or_else(|| {
            miette!("the model has no variable valuations to evaluate the binding on")
        })?;
        let binding = host_compiler::binding::load(path)?;
        return Ok(Some(table_states_of_model(
            &binding, table, &spec, valuations,
        )?));
    }
    // Every table carries its encoder: each model state's valuation goes
    // through it (the target's own `Table::row_of`) to its row.
    let rows = host_compiler::encoder::rows_of_model(table, mdp)
        .map_err(|e| miette!("cannot evaluate the table's state encoder on the model: {e}"))?;
    Ok(Some(rows))
}

/// The command certificate of the table's binding section, when it has
/// one (`host_compiler::binding::certify`): `Err` holds why it fails.
/// A binding section that does not decode is bad input (exit 2).
fn certify_binding_command(
    table: &Table<'_>,
) -> miette::Result<Option<Result<CommandCertificate, String>>> {
    let Some(section) = table.body().binding else {
        return Ok(None);
    };
    let spec = shield_core::binding::BindingSpec::from_bytes(section)
        .map_err(|e| miette!("the table's binding section is invalid: {e}"))?;
    let target = BindingTarget::from_table(table);
    Ok(Some(
        certify_command(&spec, &target).map_err(|e| e.to_string()),
    ))
}
