//! Host simulation: the same `shield_core::binding::Gateway` the firmware
//! runs, driven by a candump log.
//!
//! The gateway is an interposer between two buses, the controller bus and
//! the vehicle bus: every frame received on one goes through
//! `Gateway::process` and what comes out (the frame unchanged, a rewritten
//! command, or nothing) is sent on the other. A candump log names the bus
//! of every frame (its interface column, `can0`, `can1`), so a log of
//! both buses is a two-bus trace as it is: frames of one interface come
//! out on the other interface, in the order of the log. A log of one
//! interface is the single-bus trace of earlier versions: its frames come
//! out on the same interface (as if the other bus were not logged).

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
    /// The emitted frames as a log: the input's time stamps, each frame on
    /// the other bus than the one it came from (on a single-bus trace, the
    /// same interface).
    pub emitted: Vec<LogEntry>,
    /// The buses: the interface names, one or two, in the order of
    /// [`Buses`] (or of their first appearance in the log).
    pub buses: Vec<String>,
    /// The gateway's counters at the end.
    pub stats: Stats,
}

/// Which interfaces of a log are the two buses.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Buses {
    /// The interfaces the log names: one (a single-bus trace: frames go
    /// out on the interface they came from) or two (frames go out on the
    /// other one). More than two is an error.
    #[default]
    FromLog,
    /// These two interfaces (controller bus, vehicle bus); a frame of any
    /// other interface is an error.
    Pair(String, String),
}

/// Why a trace cannot be simulated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// The table's binding is unusable.
    #[error(transparent)]
    Binding(#[from] BindingError),
    /// A frame of an interface that is not one of the two buses.
    #[error("line {index}: interface `{interface}` is not one of the buses {buses:?}")]
    UnknownInterface {
        /// 1-based position of the frame in the trace.
        index: usize,
        /// Its interface.
        interface: String,
        /// The buses.
        buses: Vec<String>,
    },
    /// The log names more than two interfaces.
    #[error("the trace names {0:?}: a gateway has two buses (give them with --buses)")]
    TooManyInterfaces(Vec<String>),
}

/// The bus names of `trace` under `buses`.
pub(crate) fn bus_names(trace: &[LogEntry], buses: &Buses) -> Result<Vec<String>, SimError> {
    match buses {
        Buses::Pair(a, b) => {
            let names = vec![a.clone(), b.clone()];
            for (i, e) in trace.iter().enumerate() {
                if !names.contains(&e.interface) {
                    return Err(SimError::UnknownInterface {
                        index: i + 1,
                        interface: e.interface.clone(),
                        buses: names,
                    });
                }
            }
            Ok(names)
        }
        Buses::FromLog => {
            let mut names: Vec<String> = Vec::new();
            for e in trace {
                if !names.contains(&e.interface) {
                    names.push(e.interface.clone());
                }
            }
            if names.len() > 2 {
                return Err(SimError::TooManyInterfaces(names));
            }
            Ok(names)
        }
    }
}

/// Runs the table's binding over `trace`, a single- or two-bus log
/// ([`Buses::FromLog`]); see [`simulate_buses`].
pub fn simulate(table: &Table<'_>, trace: &[LogEntry], mode: Mode) -> Result<SimReport, SimError> {
    simulate_buses(table, trace, mode, &Buses::FromLog)
}

/// Runs the table's binding over `trace` as the two-bus gateway does:
/// every frame in log order through one gateway, its output on the other
/// bus (module documentation). Time stamps are taken relative to the
/// first entry (the gateway needs only differences).
pub fn simulate_buses(
    table: &Table<'_>,
    trace: &[LogEntry],
    mode: Mode,
    buses: &Buses,
) -> Result<SimReport, SimError> {
    let names = bus_names(trace, buses)?;
    let other = |iface: &str| -> String {
        match names.iter().position(|n| n == iface) {
            Some(i) if names.len() == 2 => names[1 - i].clone(),
            _ => iface.to_string(),
        }
    };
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
                interface: other(&e.interface),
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
        buses: names,
        stats: gw.stats(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example table of `shield_core::binding::example` with its
    /// binding section attached.
    fn table() -> Vec<u8> {
        let (table, binding) = shield_core::binding::example();
        crate::binding::attach_binding(&table, &binding).expect("attach the example binding")
    }

    fn entry(t: u64, interface: &str, frame: Frame) -> LogEntry {
        LogEntry {
            time_us: t,
            interface: interface.into(),
            frame,
        }
    }

    /// Frames of the example binding: SPEED (0xB4) with `raw`, or
    /// ACC_CONTROL (835) proposing `raw`, Toyota checksum applied.
    fn frame(id: u32, raw: i64) -> Frame {
        let (table, binding) = shield_core::binding::example();
        let _ = table;
        let spec = shield_core::binding::BindingSpec::from_bytes(&binding).expect("spec");
        let (layout, m) = if id == 0xB4 {
            (spec.signals[0].layout, spec.signals[0].message as usize)
        } else {
            (spec.command.layout, spec.command.message as usize)
        };
        let msg = spec.messages[m];
        let mut data = [0u8; 8];
        layout.insert(&mut data, raw as u64);
        if let Some(cs) = msg.checksum {
            cs.apply(msg.key, &mut data, msg.len);
        }
        Frame::new(msg.key, false, &data[..msg.len as usize]).expect("frame")
    }

    fn two_bus_trace() -> Vec<LogEntry> {
        let unknown = Frame::new(0x123, false, &[1, 2, 3]).expect("frame");
        vec![
            entry(0, "can1", frame(0xB4, 500)),
            entry(1_000, "can0", frame(835, 1000)),
            entry(2_000, "can0", unknown),
            entry(3_000, "can1", unknown),
            entry(4_000, "can1", frame(0xB4, 6000)),
            entry(5_000, "can0", frame(835, 1000)),
        ]
    }

    #[test]
    fn two_buses_send_every_output_on_the_other_bus() {
        let bytes = table();
        let table = Table::from_bytes(&bytes).expect("table");
        let trace = two_bus_trace();
        let report = simulate(&table, &trace, Mode::Enforce).expect("simulate");
        assert_eq!(report.buses, ["can1", "can0"]);
        assert_eq!(report.emitted.len(), trace.len());
        for (input, out) in trace.iter().zip(&report.emitted) {
            assert_ne!(input.interface, out.interface, "{input:?} -> {out:?}");
            assert_eq!(input.time_us, out.time_us);
        }
        // The same frames as one gateway over the log (the bus only decides
        // where the output goes), and the second command is rewritten
        // (fast: `accel` is not allowed).
        let mut gw = Gateway::new(&table).expect("gateway");
        for (input, out) in trace.iter().zip(&report.emitted) {
            assert_eq!(
                gw.process(&input.frame, input.time_us).frame,
                Some(out.frame)
            );
        }
        assert_ne!(report.emitted[5].frame, trace[5].frame);
        assert_eq!(report.emitted[1].frame, trace[1].frame);
    }

    #[test]
    fn a_single_bus_trace_keeps_its_interface() {
        let bytes = table();
        let table = Table::from_bytes(&bytes).expect("table");
        let trace: Vec<LogEntry> = two_bus_trace()
            .into_iter()
            .map(|mut e| {
                e.interface = "can0".into();
                e
            })
            .collect();
        let report = simulate(&table, &trace, Mode::Enforce).expect("simulate");
        assert_eq!(report.buses, ["can0"]);
        assert!(report.emitted.iter().all(|e| e.interface == "can0"));
    }

    #[test]
    fn interfaces_outside_the_two_buses_are_refused() {
        let bytes = table();
        let table = Table::from_bytes(&bytes).expect("table");
        let mut trace = two_bus_trace();
        trace.push(entry(6_000, "vcan9", frame(835, 0)));
        assert!(matches!(
            simulate(&table, &trace, Mode::Enforce),
            Err(SimError::TooManyInterfaces(_))
        ));
        let pair = Buses::Pair("can0".into(), "can1".into());
        assert!(matches!(
            simulate_buses(&table, &trace, Mode::Enforce, &pair),
            Err(SimError::UnknownInterface { index: 7, .. })
        ));
        // Given explicitly, the pair's order does not change the routing.
        let trace = two_bus_trace();
        let report = simulate_buses(&table, &trace, Mode::Enforce, &pair).expect("simulate");
        assert_eq!(report.buses, ["can0", "can1"]);
        assert_eq!(report.emitted[0].interface, "can0");
        assert_eq!(report.emitted[1].interface, "can1");
    }
}
