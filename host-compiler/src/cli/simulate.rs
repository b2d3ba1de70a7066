//! `shieldc simulate`: run a table's binding over a recorded trace with
//! the same `shield-core` gateway code as the firmware.
//!
//! * CAN and DroneCAN bindings read a candump log, as the two-bus
//!   interposer they are: a log of two interfaces (`can0`, `can1`) is a
//!   trace of both buses and every frame's output goes out on the other
//!   interface; a log of one interface is a single-bus trace (output on
//!   the same one).
//! * MAVLink bindings read a telemetry log (`.tlog`); `--controller`
//!   says which sender is the companion computer.

use std::path::PathBuf;
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, WrapErr};

use host_compiler::binding::simulate::{simulate_buses, Buses, SimError};
use host_compiler::binding::simulate_drone::{
    simulate_dronecan, simulate_mavlink, ControllerId, DroneCanReport,
};
use host_compiler::binding::{self, BindingTarget};
use host_compiler::candump;
use host_compiler::candump::LogEntry;
use host_compiler::tlog;
use shield_core::binding::{
    BindingSpec, CommandEvent, DroneCanEvent, Event, Forward, MavlinkEvent, Side, Stats, Transport,
};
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
    /// MAVLink: which sender is the controller (the companion computer):
    /// `SYS`, `SYS:COMP` or `:COMP`. Its frames come from the controller
    /// side, all others from the vehicle (the autopilot). Default `:191`
    /// (component MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long, value_name = "SYS:COMP")]
    pub controller: Option<String>,
    /// Write the emitted frames here: a candump log (CAN, DroneCAN) or a
    /// `.tlog` (MAVLink: both directions, each frame with its input's time).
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
    let mode = if args.monitor {
        Mode::MonitorOnly
    } else {
        Mode::Enforce
    };
    let transport = table
        .body()
        .binding
        .and_then(|b| BindingSpec::from_bytes(b).ok())
        .map(|b| b.transport);
    if transport == Some(Transport::Mavlink) {
        return run_mavlink(&args, &table, mode);
    }
    let trace_text = std::fs::read_to_string(&args.trace)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read trace {}", args.trace.display()))?;
    let trace = candump::parse(&args.trace.display().to_string(), &trace_text)?;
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
    if transport == Some(Transport::DroneCan) {
        return run_dronecan(&args, &table, mode, &trace, &buses);
    }
    let report = simulate_buses(&table, &trace, mode, &buses).map_err(|e| match e {
        SimError::Binding(_) => miette!("{e}").wrap_err(if args.binding.is_none() {
            "the table has no usable binding section (give one with --binding)"
        } else {
            "the binding does not fit the table"
        }),
        _ => miette!("{}: {e}", args.trace.display()),
    })?;

    let mut tally = Tally::default();
    let mut observations = 0u32;
    for step in &report.steps {
        match step.event {
            Event::Command(c) => {
                tally.add(c.verdict);
                if !args.quiet {
                    print_command(&table, step.time_us, &format!("{:X}", step.input.id()), &c);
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
    print_summary(&s, &tally, "frames");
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
        write_emitted(
            out,
            candump::format(&report.emitted).as_bytes(),
            report.emitted.len(),
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes the emitted frames (`bytes`, `n` frames) to `out` for `--out`.
fn write_emitted(out: &std::path::Path, bytes: &[u8], n: usize) -> miette::Result<()> {
    std::fs::write(out, bytes)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write {}", out.display()))?;
    println!("summary: {n} emitted frames written to {}", out.display());
    Ok(())
}

/// The verdict counts of a run.
#[derive(Default)]
struct Tally {
    safe: u32,
    violated: u32,
    out_of_model: u32,
}

impl Tally {
    fn add(&mut self, v: Verdict) {
        match v {
            Verdict::Safe => self.safe += 1,
            Verdict::Violated => self.violated += 1,
            _ => self.out_of_model += 1,
        }
    }
}

/// One command line of the report (`what` names the frame or message).
fn print_command(table: &Table<'_>, time_us: u64, what: &str, c: &CommandEvent) {
    let name = |a: u8| match table.action_name(a) {
        Some(n) => n.to_string(),
        None => "(unreadable)".to_string(),
    };
    let state = if c.state == shield_core::binding::NO_STATE {
        "-".to_string()
    } else {
        c.state.to_string()
    };
    println!(
        "{}.{:06} {what:>8} proposed={:<12} emitted={:<12} {:<10} verdict={}{} state={}",
        time_us / 1_000_000,
        time_us % 1_000_000,
        name(c.proposed),
        name(c.action),
        if c.intervened { "INTERVENED" } else { "kept" },
        verdict_text(c.verdict),
        if c.fresh { "" } else { " (stale)" },
        state,
    );
}

fn print_summary(s: &Stats, tally: &Tally, what: &str) {
    let pct = if s.commands == 0 {
        0.0
    } else {
        100.0 * s.interventions as f64 / s.commands as f64
    };
    println!(
        "summary: {} interventions in {} command {what} ({pct:.1}%); verdicts: {} safe, {} violated, {} out of model ({} with stale signals)",
        s.interventions, s.commands, tally.safe, tally.violated, tally.out_of_model, s.stale
    );
}

/// `shieldc simulate` for a MAVLink binding.
fn run_mavlink(args: &Args, table: &Table<'_>, mode: Mode) -> miette::Result<ExitCode> {
    let bytes = std::fs::read(&args.trace)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read trace {}", args.trace.display()))?;
    let trace = tlog::parse(&args.trace.display().to_string(), &bytes)?;
    let controller = match &args.controller {
        None => ControllerId::default(),
        Some(text) => ControllerId::parse(text).ok_or_else(|| {
            miette!("--controller {text}: expected SYS, SYS:COMP or :COMP (numbers 0 to 255)")
        })?,
    };
    let report = simulate_mavlink(table, &trace, mode, controller)
        .map_err(|e| miette!("{e}").wrap_err("the table has no usable binding section"))?;
    let mut tally = Tally::default();
    let (mut observations, mut refused) = (0u32, 0u32);
    for step in &report.steps {
        for ev in &step.events {
            match ev {
                MavlinkEvent::Message {
                    event: Event::Command(c),
                    message_id,
                    ..
                }
                | MavlinkEvent::SignedDropped {
                    event: Event::Command(c),
                    message_id,
                    ..
                } => {
                    tally.add(c.verdict);
                    if !args.quiet {
                        print_command(table, step.time_us, &format!("msg {message_id}"), c);
                    }
                }
                MavlinkEvent::Message {
                    event: Event::Observation { .. },
                    ..
                } => observations += 1,
                MavlinkEvent::BadCrc { .. } | MavlinkEvent::UnsupportedFlags { .. } => refused += 1,
                _ => {}
            }
        }
    }
    let s = report.stats;
    let l = report.link;
    println!(
        "summary: {} entries, {} messages: {} command, {observations} observation, {} unknown, {} rejected; link: {} bad CRC, {} unsupported flags, {} unchecked, {} blocked, {} signed commands dropped",
        report.steps.len(),
        s.frames,
        s.commands,
        s.unknown,
        s.rejected,
        l.bad_crc,
        l.unsupported,
        l.unchecked,
        l.blocked,
        l.signed_dropped
    );
    debug_assert!(refused == l.bad_crc + l.unsupported);
    print_summary(&s, &tally, "messages");
    let to = |side: Side| report.emitted.iter().filter(|(s, _)| *s == side).count();
    println!(
        "summary: {} frames sent to the vehicle (autopilot), {} to the controller (companion)",
        to(Side::Vehicle),
        to(Side::Controller)
    );
    if let Some(out) = &args.out {
        let entries: Vec<_> = report.emitted.iter().map(|(_, e)| e.clone()).collect();
        write_emitted(out, &tlog::format(&entries), entries.len())?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `shieldc simulate` for a DroneCAN binding.
fn run_dronecan(
    args: &Args,
    table: &Table<'_>,
    mode: Mode,
    trace: &[LogEntry],
    buses: &Buses,
) -> miette::Result<ExitCode> {
    let report: DroneCanReport = simulate_dronecan(table, trace, mode, buses)
        .map_err(|e| miette!("{}: {e}", args.trace.display()))?;
    let mut tally = Tally::default();
    let (mut observations, mut refused, mut blocked) = (0u32, 0u32, 0u32);
    for step in &report.steps {
        for ev in &step.events {
            match ev {
                DroneCanEvent::Transfer {
                    event: Event::Command(c),
                    data_type,
                    forward,
                    ..
                } => {
                    tally.add(c.verdict);
                    if !args.quiet {
                        let what = format!("dt {data_type}");
                        print_command(table, step.time_us, &what, c);
                        if *forward == Forward::Rewritten {
                            println!(
                                "{:>26} rewritten transfer: {} frame(s)",
                                "",
                                step.outputs.len()
                            );
                        }
                    }
                }
                DroneCanEvent::Transfer { .. } => observations += 1,
                DroneCanEvent::Refused { .. } => refused += 1,
                DroneCanEvent::Blocked { .. } => blocked += 1,
                _ => {}
            }
        }
    }
    let s = report.stats;
    println!(
        "summary: {} frames; {} transfers: {} command, {observations} observation; {refused} frames refused by the reassembly; {blocked} blocked frames; {} unknown frames, {} rejected transfers",
        report.steps.len(),
        s.commands + observations,
        s.commands,
        s.unknown,
        s.rejected
    );
    print_summary(&s, &tally, "transfers");
    if let Some(out) = &args.out {
        write_emitted(
            out,
            candump::format(&report.emitted).as_bytes(),
            report.emitted.len(),
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
