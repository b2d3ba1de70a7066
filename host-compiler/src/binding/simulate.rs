//! Host simulation: the same `shield_core::binding::Gateway` the firmware
//! runs, driven by a candump log.

use shield_core::binding::{BindingError, Event, Frame, Gateway, Stats};
use shield_core::{Mode, Table};

use crate::candump::LogEntry;

/// One processed frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimStep {
    /// The input's time stamp (µs).
    pub time_us: u64,
    /// The input frame.
    pub input: Frame,
    /// The frame the gateway emitted, if any.
    pub output: Option<Frame>,
    /// What happened.
    pub event: Event,
}

/// The result of a simulation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimReport {
    /// Every input frame in order.
    pub steps: Vec<SimStep>,
    /// The emitted frames as a log (same time stamps and interfaces).
    pub emitted: Vec<LogEntry>,
    /// The gateway's counters at the end.
    pub stats: Stats,
}

/// Runs the table's binding over `trace`. Time stamps are taken relative
/// to the first entry (the gateway needs only differences).
pub fn simulate(
    table: &Table<'_>,
    trace: &[LogEntry],
    mode: Mode,
) -> Result<SimReport, BindingError> {
    let mut gw = Gateway::new(table)?;
    gw.set_mode(mode);
    let t0 = trace.first().map_or(0, |e| e.time_us);
    let mut steps = Vec::with_capacity(trace.len());
    let mut emitted = Vec::with_capacity(trace.len());
    for e in trace {
        let out = gw.process(&e.frame, e.time_us.saturating_sub(t0));
        if let Some(f) = out.frame {
            emitted.push(LogEntry {
                time_us: e.time_us,
                interface: e.interface.clone(),
                frame: f,
            });
        }
        steps.push(SimStep {
            time_us: e.time_us,
            input: e.frame,
            output: out.frame,
            event: out.event,
        });
    }
    Ok(SimReport {
        steps,
        emitted,
        stats: gw.stats(),
    })
}
