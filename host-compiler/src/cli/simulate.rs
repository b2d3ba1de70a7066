//! `shieldc simulate`: run a table's CAN binding over a candump log with
//! the same `shield-core` gateway code as the firmware, as the two-bus
//! interposer it is: a log of two interfaces (`can0`, `can1`) is a trace of
//! both buses and every frame's output goes out on the other interface; a
//! log of one interface is a single-bus trace (output on the same one).

use std::path::PathBuf;
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, WrapErr};

use host_compiler::binding::simulate::{simulate_buses, Buses, SimError};
use host_compiler::binding::{self, BindingTarget};
use host_compiler::candump;
use shield_core::binding::Event;
use shield_core::{Mode, Table, Verdict};

/// Arguments of `shieldc simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The shield table.
    pub table: PathBuf,
    /// A binding file to use instead of the table's own binding section. It
    /// must bind the variables of the table's state encoder (by name); the
    /// gateway's values then go through the table's own encoder, as on the
    /// firmware, so no model is needed.
    #[arg(long)]
    pub binding: Option<PathBuf>,
    /// The candump log to replay. Its interface column is the bus of each
    /// frame: with two interfaces, the frames of one go out on the other
    /// (the gateway between the controller bus and the vehicle bus); with
    /// one, on the same interface (a single-bus trace).
    #[arg(long)]
    pub trace: PathBuf,
    /// The two buses, as `CONTROLLER,VEHICLE` interface names (e.g.
    /// `can0,can1`); a frame of another interface is an error. Default: the
    /// interfaces the log names (at most two).
    #[arg(long, value_name = "CONTROLLER,VEHICLE")]
    pub buses: Option<String>,
    /// Write the emitted frames here as a candump log.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only watch: pass every proposal, report verdicts.
    #[arg(long)]
    pub monitor: bool,
    /// Print only the summary.
    #[arg(long, short)]
    pub quiet: bool,
}

fn verdict_text(v: Verdict) -> &'static str {
    match v {
        Verdict::Safe => "safe",
        Verdict::Violated => "violated",
        _ => "out-of-model",
    }
}

/// Runs `shieldc simulate`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let bytes = std::fs::read(&args.table)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read table {}", args.table.display()))?;
    let original =
        Table::from_bytes(&bytes).map_err(|e| miette!("{}: {e}", args.table.display()))?;
    let with_binding = match &args.binding {
        Some(path) => {
            let target = BindingTarget::from_table(&original);
            let section = binding::compile_binding(path, &target)?;
            Some(binding::attach_binding(&bytes, &section)?)
        }
        None => None,
    };
    let table = match &with_binding {
        Some(b) => Table::from_bytes(b).map_err(|e| miette!("{e}"))?,
        None => original,
    };
    let trace_text = std::fs::read_to_string(&args.trace)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read trace {}", args.trace.display()))?;
    let trace = candump::parse(&args.trace.display().to_string(), &trace_text)?;
    let mode = if args.monitor {
        Mode::MonitorOnly
    } else {
        Mode::Enforce
    };
    let buses = match &args.buses {
        None => Buses::FromLog,
        Some(text) => match text.split_once(',') {
            Some((a, b)) if !a.is_empty() && !b.is_empty() && a != b && !b.contains(',') => {
                Buses::Pair(a.to_string(), b.to_string())
            }
            _ => {
                return Err(miette!(
                    "--buses {text}: expected two different interface names, `CONTROLLER,VEHICLE`"
                ))
            }
        },
    };
    let report = simulate_buses(&table, &trace, mode, &buses).map_err(|e| match e {
        SimError::Binding(_) => miette!("{e}").wrap_err(if args.binding.is_none() {
            "the table has no usable binding section (give one with --binding)"
        } else {
            "the binding does not fit the table"
        }),
        _ => miette!("{}: {e}", args.trace.display()),
    })?;

    let name = |a: u8| match table.action_name(a) {
        Some(n) => n.to_string(),
        None => "(unreadable)".to_string(),
    };
    let mut safe = 0u32;
    let mut violated = 0u32;
    let mut out_of_model = 0u32;
    let mut observations = 0u32;
    for step in &report.steps {
        match step.event {
            Event::Command(c) => {
                match c.verdict {
                    Verdict::Safe => safe += 1,
                    Verdict::Violated => violated += 1,
                    _ => out_of_model += 1,
                }
                if !args.quiet {
                    let state = if c.state == shield_core::binding::NO_STATE {
                        "-".to_string()
                    } else {
                        c.state.to_string()
                    };
                    println!(
                        "{}.{:06} {:>8X} proposed={:<12} emitted={:<12} {:<10} verdict={}{} state={}",
                        step.time_us / 1_000_000,
                        step.time_us % 1_000_000,
                        step.input.id(),
                        name(c.proposed),
                        name(c.action),
                        if c.intervened { "INTERVENED" } else { "kept" },
                        verdict_text(c.verdict),
                        if c.fresh { "" } else { " (stale)" },
                        state,
                    );
                }
            }
            Event::Observation { .. } => observations += 1,
            _ => {}
        }
    }
    let s = report.stats;
    println!(
        "summary: {} frames: {} command, {} observation, {} unknown ({}), {} rejected",
        s.frames,
        s.commands,
        observations,
        s.unknown,
        if table
            .body()
            .binding
            .and_then(|b| shield_core::binding::BindingSpec::from_bytes(b).ok())
            .is_some_and(|b| b.options & shield_core::binding::OPT_PASS_UNKNOWN != 0)
        {
            "passed"
        } else {
            "dropped"
        },
        s.rejected
    );
    let pct = if s.commands == 0 {
        0.0
    } else {
        100.0 * s.interventions as f64 / s.commands as f64
    };
    println!(
        "summary: {} interventions in {} command frames ({pct:.1}%); verdicts: {safe} safe, {violated} violated, {out_of_model} out of model ({} with stale signals)",
        s.interventions, s.commands, s.stale
    );
    if report.buses.len() == 2 {
        let on = |bus: &str| report.emitted.iter().filter(|e| e.interface == bus).count();
        let (a, b) = (&report.buses[0], &report.buses[1]);
        println!(
            "summary: two buses: {} frames sent on {b} (from {a}), {} on {a} (from {b})",
            on(b),
            on(a)
        );
    }
    if let Some(out) = &args.out {
        std::fs::write(out, candump::format(&report.emitted))
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write {}", out.display()))?;
        println!(
            "summary: {} emitted frames written to {}",
            report.emitted.len(),
            out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
