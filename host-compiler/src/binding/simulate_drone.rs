//! Host simulation of the drone gateways: the same `shield-core` links the
//! firmware runs ([`MavlinkLink`], [`DroneCanLink`]), driven by a MAVLink
//! telemetry log or a DroneCAN candump log.
//!
//! * **MAVLink** ([`simulate_mavlink`]): every entry of the `.tlog` is
//!   bytes received from one side of the gateway: from the controller (the
//!   companion computer) when its sender matches [`ControllerId`], from the
//!   vehicle (the autopilot) otherwise. What the link sends on goes to the
//!   other side, with the entry's time stamp.
//! * **DroneCAN** ([`simulate_dronecan`]): as `simulate_buses` for CAN: the
//!   log's first interface is the controller's bus (the autopilot), the
//!   second the vehicle's (ESCs and sensors); a frame's outputs go out on
//!   the other interface (the same one on a single-bus log).

use shield_core::binding::{
    DroneCanEvent, DroneCanLink, Frame, Gateway, LinkStats, MavlinkEvent, MavlinkLink, Side, Stats,
};
use shield_core::{Mode, Table};

use super::simulate::{bus_names, Buses, SimError};
use crate::candump::LogEntry;
use crate::tlog::TlogEntry;

/// Which MAVLink sender is the controller: frames from it come from the
/// controller side, all others from the vehicle side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerId {
    /// Every sender with this component ID (default: 191,
    /// `MAV_COMP_ID_ONBOARD_COMPUTER`).
    Component(u8),
    /// Every component of this system ID.
    System(u8),
    /// This system and component.
    Exact(u8, u8),
}

impl Default for ControllerId {
    fn default() -> Self {
        ControllerId::Component(191)
    }
}

impl ControllerId {
    /// The side a frame from `(system, component)` comes from.
    pub fn side(self, sender: Option<(u8, u8)>) -> Side {
        let controller = match (self, sender) {
            (_, None) => false,
            (ControllerId::Component(c), Some((_, comp))) => comp == c,
            (ControllerId::System(s), Some((sys, _))) => sys == s,
            (ControllerId::Exact(s, c), Some(id)) => id == (s, c),
        };
        if controller {
            Side::Controller
        } else {
            Side::Vehicle
        }
    }

    /// Parses `SYS`, `SYS:COMP` or `:COMP`.
    pub fn parse(text: &str) -> Option<ControllerId> {
        let num = |s: &str| s.parse::<u8>().ok();
        match text.split_once(':') {
            None => num(text).map(ControllerId::System),
            Some(("", c)) => num(c).map(ControllerId::Component),
            Some((s, c)) => Some(ControllerId::Exact(num(s)?, num(c)?)),
        }
    }
}

/// One replayed `.tlog` entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MavlinkStep {
    /// Its time stamp (µs).
    pub time_us: u64,
    /// The side it came from.
    pub from: Side,
    /// What the link did with the frames it completed.
    pub events: Vec<MavlinkEvent>,
    /// What went out (to the other side).
    pub outputs: Vec<Vec<u8>>,
}

/// The result of a MAVLink simulation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MavlinkReport {
    /// Every entry in order.
    pub steps: Vec<MavlinkStep>,
    /// Everything sent, with the side it went to and the input's time.
    pub emitted: Vec<(Side, TlogEntry)>,
    /// The gateway's counters at the end.
    pub stats: Stats,
    /// The link's counters at the end.
    pub link: LinkStats,
}

/// Replays a `.tlog` through the table's MAVLink binding (module
/// documentation). Time stamps are taken relative to the first entry.
pub fn simulate_mavlink(
    table: &Table<'_>,
    trace: &[TlogEntry],
    mode: Mode,
    controller: ControllerId,
) -> Result<MavlinkReport, SimError> {
    let mut gw = Gateway::new(table)?;
    gw.set_mode(mode);
    let mut link = MavlinkLink::new();
    let t0 = trace.first().map_or(0, |e| e.time_us);
    let mut steps = Vec::with_capacity(trace.len());
    let mut emitted = Vec::new();
    for e in trace {
        let from = controller.side(e.sender());
        let mut outputs = Vec::new();
        let mut events = Vec::new();
        link.push(
            &mut gw,
            from,
            &e.frame,
            e.time_us.saturating_sub(t0),
            |to, bytes| {
                outputs.push(bytes.to_vec());
                emitted.push((
                    to,
                    TlogEntry {
                        time_us: e.time_us,
                        frame: bytes.to_vec(),
                    },
                ));
            },
            |ev| events.push(ev),
        );
        steps.push(MavlinkStep {
            time_us: e.time_us,
            from,
            events,
            outputs,
        });
    }
    Ok(MavlinkReport {
        steps,
        emitted,
        stats: gw.stats(),
        link: link.stats(),
    })
}

/// One replayed DroneCAN frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DroneCanStep {
    /// Its time stamp (µs).
    pub time_us: u64,
    /// The side it came from.
    pub from: Side,
    /// The frame.
    pub input: Frame,
    /// What the link did.
    pub events: Vec<DroneCanEvent>,
    /// The frames that went out (held command frames come out with the
    /// frame that completes their transfer).
    pub outputs: Vec<Frame>,
}

/// The result of a DroneCAN simulation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DroneCanReport {
    /// Every frame in order.
    pub steps: Vec<DroneCanStep>,
    /// The emitted frames as a log (the other interface of two).
    pub emitted: Vec<LogEntry>,
    /// The interfaces: controller bus, vehicle bus (one on a single-bus log).
    pub buses: Vec<String>,
    /// The gateway's counters at the end.
    pub stats: Stats,
}

/// Replays a candump log through the table's DroneCAN binding (module
/// documentation).
pub fn simulate_dronecan(
    table: &Table<'_>,
    trace: &[LogEntry],
    mode: Mode,
    buses: &Buses,
) -> Result<DroneCanReport, SimError> {
    let names = bus_names(trace, buses)?;
    let mut gw = Gateway::new(table)?;
    gw.set_mode(mode);
    let mut link = DroneCanLink::new(&gw);
    let t0 = trace.first().map_or(0, |e| e.time_us);
    let mut steps = Vec::with_capacity(trace.len());
    let mut emitted = Vec::with_capacity(trace.len());
    for e in trace {
        let index = names.iter().position(|n| n == &e.interface).unwrap_or(0);
        let from = if index == 0 {
            Side::Controller
        } else {
            Side::Vehicle
        };
        let out_iface = if names.len() == 2 {
            names[1 - index].clone()
        } else {
            e.interface.clone()
        };
        let mut outputs = Vec::new();
        let mut events = Vec::new();
        link.push(
            &mut gw,
            from,
            &e.frame,
            e.time_us.saturating_sub(t0),
            |_, f| {
                outputs.push(*f);
                emitted.push(LogEntry {
                    time_us: e.time_us,
                    interface: out_iface.clone(),
                    frame: *f,
                });
            },
            |ev| events.push(ev),
        );
        steps.push(DroneCanStep {
            time_us: e.time_us,
            from,
            input: e.frame,
            events,
            outputs,
        });
    }
    Ok(DroneCanReport {
        steps,
        emitted,
        buses: names,
        stats: gw.stats(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_ids_parse_and_pick_sides() {
        assert_eq!(ControllerId::parse("255"), Some(ControllerId::System(255)));
        assert_eq!(
            ControllerId::parse(":191"),
            Some(ControllerId::Component(191))
        );
        assert_eq!(
            ControllerId::parse("1:191"),
            Some(ControllerId::Exact(1, 191))
        );
        assert_eq!(ControllerId::parse("1:x"), None);
        assert_eq!(ControllerId::parse("300"), None);
        let c = ControllerId::default();
        assert_eq!(c.side(Some((1, 191))), Side::Controller);
        assert_eq!(c.side(Some((1, 1))), Side::Vehicle);
        assert_eq!(c.side(None), Side::Vehicle);
    }
}
