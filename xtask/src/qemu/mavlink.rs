//! The MAVLink gateway cases: the gateway built with its `mavlink`
//! feature (two raw byte UARTs, companion computer on UART0, autopilot on
//! UART2) running the fence table of `examples/drone-gateway` with its
//! MAVLink binding, compared byte for byte on both links with the host's
//! `shield_core::binding::MavlinkLink` over the same bytes and time
//! stamps, on generated traces.
//!
//! Every trace says what it must show (a rewrite near the fence with a
//! new CRC, a bad CRC dropped, a blocked MANUAL_CONTROL, ...) and that is
//! checked on the host's run before QEMU runs, so a trace that stopped
//! testing what its name says fails.
//!
//! MAVLink has no "close channel" command: the harness ends a session on
//! UART1 (the defmt log UART), which the MAVLink build reads for the
//! session-end command (`gateway::Wire::Raw`,
//! `firmware/boards/src/mps2/session.rs`).

use super::gateway::{Item, Session, Wire};
use super::gateway_cases::{self, fault, GatewayCase, NO_SHIELD, OUT_OF_MODEL};
use super::*;
use shield_core::binding::{
    CommandEvent, Event, Forward, Gateway, MavlinkEvent, MavlinkLink, Side, Transport,
};
use shield_core::mavlink::{
    common, Crc, FrameBuf, Header, MessageInfo, Messages, Parser, IFLAG_SIGNED, MAX_FRAME,
    SIGNATURE_LEN, STX_V1,
};

/// The autopilot's system and component ID.
const AUTOPILOT: (u8, u8) = (1, 1);
/// The companion computer's (MAV_COMP_ID_ONBOARD_COMPUTER).
const COMPANION: (u8, u8) = (1, 191);
/// Setpoint velocities (m/s) of the binding's actions (`send`): retreat.
const RETREAT: f32 = -1.0;
/// See [`RETREAT`].
const HOLD: f32 = 0.0;
/// See [`RETREAT`].
const ADVANCE: f32 = 1.0;
/// The velocity-setpoint `type_mask` a rewrite writes.
const VELOCITY_MASK: u16 = 0x0DC7;
/// Offsets in SET_POSITION_TARGET_LOCAL_NED's payload.
const VX: usize = 16;
/// See [`VX`].
const VY: usize = 20;
/// See [`VX`].
const TYPE_MASK: usize = 48;
/// A pause longer than the binding's 300 ms timeout of
/// LOCAL_POSITION_NED.x (really waited: the firmware's clock sees it too).
const STALE_PAUSE_MS: u64 = 1_000;
/// ATTITUDE (30): not in the link's CRC table, so unknown to it.
const ATTITUDE: MessageInfo = MessageInfo {
    id: 30,
    crc_extra: 39,
    base_len: 28,
    len: 28,
};

/// One run of bytes on one link.
#[derive(Debug, Clone)]
pub(super) struct Chunk {
    /// Time since the previous chunk (ms; at least
    /// [`gateway::REAL_PAUSE_MS`] is really waited).
    pub pause_ms: u64,
    /// [`gateway::CONTROLLER`] (the companion computer) or
    /// [`gateway::VEHICLE`] (the autopilot).
    pub bus: u8,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// Builds MAVLink traces: sequence numbers per sender.
struct Trace {
    chunks: Vec<Chunk>,
    seq: [u8; 2],
}

impl Trace {
    fn new() -> Trace {
        Trace {
            chunks: Vec::new(),
            seq: [0; 2],
        }
    }

    /// The index the next chunk gets.
    fn at(&self) -> usize {
        self.chunks.len()
    }

    fn push(&mut self, bus: u8, pause_ms: u64, bytes: Vec<u8>) {
        self.chunks.push(Chunk {
            pause_ms,
            bus,
            bytes,
        });
    }

    /// A MAVLink 2 frame of `info` from the sender of `bus`, its payload
    /// set by `fill`.
    fn frame(
        &mut self,
        bus: u8,
        info: MessageInfo,
        fill: impl FnOnce(&mut FrameBuf) -> Result<(), shield_core::mavlink::TxError>,
    ) -> Result<Vec<u8>, String> {
        let (system_id, component_id) = if bus == gateway::CONTROLLER {
            COMPANION
        } else {
            AUTOPILOT
        };
        let seq = &mut self.seq[usize::from(bus)];
        let mut f = FrameBuf::new(
            Header {
                sequence: *seq,
                system_id,
                component_id,
            },
            info,
        );
        *seq = seq.wrapping_add(1);
        fill(&mut f).map_err(|e| format!("{e:?}"))?;
        let mut out = [0u8; MAX_FRAME];
        let n = f.write(&mut out).map_err(|e| format!("{e:?}"))?;
        Ok(out[..n].to_vec())
    }

    /// LOCAL_POSITION_NED from the autopilot with `x` (m north of home).
    fn position(&mut self, x: f32) -> Result<Vec<u8>, String> {
        self.frame(gateway::VEHICLE, common::LOCAL_POSITION_NED, |f| {
            f.set_u32(0, 1000)?;
            f.set_f32(4, x)
        })
    }

    /// SET_POSITION_TARGET_LOCAL_NED from the companion: velocity `vx`
    /// north, 0.5 m/s east (a rewrite sets it to 0).
    fn setpoint(&mut self, vx: f32) -> Result<Vec<u8>, String> {
        self.frame(
            gateway::CONTROLLER,
            common::SET_POSITION_TARGET_LOCAL_NED,
            |f| {
                f.set_f32(VX, vx)?;
                f.set_f32(VY, 0.5)?;
                f.set_u16(TYPE_MASK, VELOCITY_MASK)?;
                f.set_u8(50, AUTOPILOT.0)?;
                f.set_u8(51, AUTOPILOT.1)?;
                f.set_u8(52, 1) // MAV_FRAME_LOCAL_NED
            },
        )
    }

    /// HEARTBEAT (a quadrotor running PX4, armed) from `bus`'s sender.
    fn heartbeat(&mut self, bus: u8) -> Result<Vec<u8>, String> {
        self.frame(bus, common::HEARTBEAT, |f| {
            f.set_u8(4, 2)?; // MAV_TYPE_QUADROTOR
            f.set_u8(5, 12)?; // MAV_AUTOPILOT_PX4
            f.set_u8(6, 0x81)?;
            f.set_u8(7, 4)?; // MAV_STATE_ACTIVE
            f.set_u8(8, 3)
        })
    }

    /// MANUAL_CONTROL from the companion computer (full forward stick).
    fn manual_control(&mut self) -> Result<Vec<u8>, String> {
        self.frame(gateway::CONTROLLER, common::MANUAL_CONTROL, |f| {
            f.set_i16(0, 1000)?;
            f.set_i16(6, 500)?;
            f.set_u8(10, AUTOPILOT.0)
        })
    }

    /// ATTITUDE from the autopilot (unknown to the link: unchecked).
    fn attitude(&mut self) -> Result<Vec<u8>, String> {
        self.frame(gateway::VEHICLE, ATTITUDE, |f| {
            f.set_u32(0, 1000)?;
            f.set_f32(4, 0.1)
        })
    }

    /// LOCAL_POSITION_NED from the autopilot as a MAVLink 1 frame.
    fn position_v1(&mut self, x: f32) -> Result<Vec<u8>, String> {
        let info = common::LOCAL_POSITION_NED;
        let seq = &mut self.seq[usize::from(gateway::VEHICLE)];
        let mut payload = vec![0u8; usize::from(info.base_len)];
        payload[0..4].copy_from_slice(&1000u32.to_le_bytes());
        payload[4..8].copy_from_slice(&x.to_le_bytes());
        let mut f = vec![
            STX_V1,
            info.base_len,
            *seq,
            AUTOPILOT.0,
            AUTOPILOT.1,
            info.id as u8,
        ];
        *seq = seq.wrapping_add(1);
        f.extend_from_slice(&payload);
        let crc = Crc::new().update(&f[1..]).update(&[info.crc_extra]).value();
        f.extend_from_slice(&crc.to_le_bytes());
        Ok(f)
    }
}

/// `frame` (MAVLink 2) signed: the incompat flag set, the CRC computed
/// again, a 13-byte signature appended (link ID, time stamp and a
/// signature the gateway cannot check and does not need to).
fn signed(mut frame: Vec<u8>, crc_extra: u8) -> Vec<u8> {
    frame[2] |= IFLAG_SIGNED;
    let n = frame.len();
    let crc = Crc::new()
        .update(&frame[1..n - 2])
        .update(&[crc_extra])
        .value();
    frame[n - 2..].copy_from_slice(&crc.to_le_bytes());
    frame.extend((0..SIGNATURE_LEN as u8).map(|i| i.wrapping_mul(37)));
    frame
}

/// The cell's middle (m north of home) of cell `x` (1..=6; 2 m cells
/// from 0 m).
fn x_of(cell: u8) -> f32 {
    f32::from(cell - 1) * 2.0 + 1.0
}

/// What the host's link did on each chunk: the bytes sent on (to the
/// other link) and its reports.
pub(super) struct HostRun {
    /// Per chunk, the bytes sent on, in order.
    pub out: Vec<Vec<u8>>,
    /// Per chunk, the link's reports.
    pub events: Vec<Vec<MavlinkEvent>>,
}

/// Runs the host's MAVLink link over `trace` with `table` (the firmware's
/// time: the sum of the pauses), or (`table` None) the MAVLink build's
/// fail-safe of last resort: the companion's bytes dropped, the
/// autopilot's passed.
pub(super) fn host_run(table: Option<&[u8]>, trace: &[Chunk]) -> Result<HostRun, String> {
    let mut run = HostRun {
        out: Vec::new(),
        events: Vec::new(),
    };
    let Some(table) = table else {
        for c in trace {
            let passes = c.bus == gateway::VEHICLE;
            run.out
                .push(if passes { c.bytes.clone() } else { Vec::new() });
            run.events.push(Vec::new());
        }
        return Ok(run);
    };
    let table = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let mut gw = Gateway::new(&table).map_err(|e| e.to_string())?;
    if gw.binding().transport != Transport::Mavlink {
        return Err("not a MAVLink table".into());
    }
    let mut link = MavlinkLink::new();
    let mut now_us = 0u64;
    for c in trace {
        now_us += c.pause_ms * 1000;
        let from = if c.bus == gateway::CONTROLLER {
            Side::Controller
        } else {
            Side::Vehicle
        };
        let mut out = Vec::new();
        let mut events = Vec::new();
        link.push(
            &mut gw,
            from,
            &c.bytes,
            now_us,
            |to, b| {
                debug_assert_eq!(to, from.other());
                out.extend_from_slice(b);
            },
            |e| events.push(e),
        );
        run.out.push(out);
        run.events.push(events);
    }
    Ok(run)
}

/// The command decision at chunk `i` of a host run (the frame's or the
/// dropped signed frame's) and what was sent on.
fn command_at(run: &HostRun, i: usize) -> Option<(CommandEvent, Option<Forward>)> {
    run.events.get(i)?.iter().find_map(|e| match e {
        MavlinkEvent::Message {
            event: Event::Command(c),
            forward,
            ..
        } => Some((*c, Some(*forward))),
        MavlinkEvent::SignedDropped {
            event: Event::Command(c),
            ..
        } => Some((*c, None)),
        _ => None,
    })
}

/// The one frame in `bytes`, parsed with a checked CRC: (vx, vy,
/// type_mask, sequence, system, component).
fn parse_setpoint(bytes: &[u8]) -> Result<(f32, f32, u16, u8, u8, u8), String> {
    let mut p = Parser::new(Messages::COMMON);
    let mut input = bytes;
    let f = match p.push(&mut input) {
        Some(Ok(f)) if input.is_empty() => f,
        other => return Err(format!("not one frame with a good CRC: {other:?}")),
    };
    let fields = f.fields();
    Ok((
        fields.f32(VX).ok_or("no vx")?,
        fields.f32(VY).ok_or("no vy")?,
        fields.u16(TYPE_MASK).ok_or("no type_mask")?,
        f.sequence(),
        f.system_id(),
        f.component_id(),
    ))
}

/// Checks that chunk `at` (a setpoint) was rewritten to `vx` with a new,
/// valid CRC, sender and sequence kept.
fn check_rewritten(
    trace: &[Chunk],
    run: &HostRun,
    at: usize,
    vx: f32,
    what: &str,
) -> Result<(), String> {
    match command_at(run, at) {
        Some((c, Some(Forward::Rewritten))) if c.intervened || !c.fresh => {}
        other => return Err(format!("{what}: chunk {at} not rewritten: {other:?}")),
    }
    let (out_vx, vy, mask, seq, sys, comp) = parse_setpoint(&run.out[at])?;
    let (_, _, _, in_seq, in_sys, in_comp) = parse_setpoint(&trace[at].bytes)?;
    if (out_vx, vy, mask) != (vx, 0.0, VELOCITY_MASK)
        || (seq, sys, comp) != (in_seq, in_sys, in_comp)
        || run.out[at] == trace[at].bytes
    {
        return Err(format!(
            "{what}: chunk {at} rewritten to vx {out_vx}, vy {vy}, type_mask {mask:#x}, \
             sequence {seq} from {sys}/{comp}; expected vx {vx}, vy 0, the velocity mask and \
             the input's sequence {in_seq} and sender {in_sys}/{in_comp}"
        ));
    }
    Ok(())
}

/// Checks that chunk `at` went through the link byte for byte.
fn check_unchanged(trace: &[Chunk], run: &HostRun, at: usize, what: &str) -> Result<(), String> {
    if run.out[at] != trace[at].bytes {
        return Err(format!(
            "{what}: chunk {at} was not passed byte for byte ({} bytes in, {} out)",
            trace[at].bytes.len(),
            run.out[at].len()
        ));
    }
    Ok(())
}

/// Checks that chunk `at` sent nothing and that its reports satisfy `ok`.
fn check_dropped(
    run: &HostRun,
    at: usize,
    what: &str,
    ok: impl Fn(&MavlinkEvent) -> bool,
) -> Result<(), String> {
    if !run.out[at].is_empty() || !run.events[at].iter().any(ok) {
        return Err(format!(
            "{what}: chunk {at} sent {} bytes, reports {:?}",
            run.out[at].len(),
            run.events[at]
        ));
    }
    Ok(())
}

/// One MAVLink gateway case: the slots and boot expectation (a
/// [`GatewayCase`] without a CAN trace) and its chunks.
pub(super) struct MavCase {
    /// Name, slots, boot (verdict, fault, slot, sequence) and the log
    /// lines the defmt log must contain.
    pub case: GatewayCase,
    /// The trace.
    pub chunks: Vec<Chunk>,
}

/// Trace 1: telemetry and setpoints walking up to the fence: the first
/// setpoints pass byte for byte, an `advance` at cell 5 is rewritten to
/// the fail-safe `retreat` with a new CRC, a `retreat` at cell 6 passes. Returns the trace and the index
/// of the rewritten setpoint.
fn walk_to_fence() -> Result<(Vec<Chunk>, usize), String> {
    let mut t = Trace::new();
    let hb = t.heartbeat(gateway::VEHICLE)?;
    t.push(gateway::VEHICLE, 0, hb);
    let p = t.position(x_of(3))?;
    t.push(gateway::VEHICLE, 0, p);
    let hb = t.heartbeat(gateway::CONTROLLER)?;
    t.push(gateway::CONTROLLER, 0, hb);
    let s = t.setpoint(HOLD)?;
    t.push(gateway::CONTROLLER, 0, s);
    let p = t.position(x_of(4))?;
    t.push(gateway::VEHICLE, 0, p);
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, 0, s);
    // At cell 5 a gust after an advance would carry the drone out.
    let p = t.position(x_of(5))?;
    t.push(gateway::VEHICLE, 0, p);
    let near = t.at();
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, 0, s);
    let p = t.position(x_of(6))?;
    t.push(gateway::VEHICLE, 0, p);
    let s = t.setpoint(RETREAT)?;
    t.push(gateway::CONTROLLER, 0, s);
    Ok((t.chunks, near))
}

/// Trace 2: a bad CRC, noise, a blocked MANUAL_CONTROL, an unknown
/// message, a MAVLink 1 observation and signed setpoints. Returns the
/// trace and the indices (bad CRC, noise, manual control, the setpoint
/// after them, attitude, v1 position, the rewrite after it, the signed
/// setpoint that must be rewritten, the signed one that passes).
fn link_faults() -> Result<(Vec<Chunk>, [usize; 9]), String> {
    let mut t = Trace::new();
    let p = t.position(x_of(3))?;
    t.push(gateway::VEHICLE, 0, p);
    let s = t.setpoint(HOLD)?;
    t.push(gateway::CONTROLLER, 0, s);
    // An advance whose CRC is wrong (a payload bit flipped in transit).
    let bad_crc = t.at();
    let mut s = t.setpoint(ADVANCE)?;
    s[10 + VX + 3] ^= 0x01;
    t.push(gateway::CONTROLLER, 0, s);
    // Line noise (no start byte), then a blocked message.
    let noise = t.at();
    t.push(
        gateway::CONTROLLER,
        0,
        (0..24u8).map(|i| i.wrapping_mul(29) | 1).collect(),
    );
    let manual = t.at();
    let m = t.manual_control()?;
    t.push(gateway::CONTROLLER, 0, m);
    // The next setpoint is found (and, at cell 3, passes).
    let after = t.at();
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, 0, s);
    let attitude = t.at();
    let a = t.attitude()?;
    t.push(gateway::VEHICLE, 0, a);
    let v1 = t.at();
    let p = t.position_v1(x_of(6))?;
    t.push(gateway::VEHICLE, 0, p);
    let rewrite = t.at();
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, 0, s);
    let signed_drop = t.at();
    let s = signed(
        t.setpoint(ADVANCE)?,
        common::SET_POSITION_TARGET_LOCAL_NED.crc_extra,
    );
    t.push(gateway::CONTROLLER, 0, s);
    let signed_pass = t.at();
    let s = signed(
        t.setpoint(RETREAT)?,
        common::SET_POSITION_TARGET_LOCAL_NED.crc_extra,
    );
    t.push(gateway::CONTROLLER, 0, s);
    let hb = t.heartbeat(gateway::VEHICLE)?;
    t.push(gateway::VEHICLE, 0, hb);
    Ok((
        t.chunks,
        [
            bad_crc,
            noise,
            manual,
            after,
            attitude,
            v1,
            rewrite,
            signed_drop,
            signed_pass,
        ],
    ))
}

/// The MAVLink gateway cases, each checked on the host's run first.
pub(super) fn mavlink_cases(dir: &Path, keys: &gateway::TestKeys) -> Result<Vec<MavCase>, String> {
    use fault::*;
    let unsigned = drone::fence_table(dir, "mavlink")?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let fail_safe = Table::from_bytes(&unsigned)
        .map_err(|e| e.to_string())?
        .fail_safe();
    let image = |t: &[u8]| Some(shield_core::slot::image(1, t));
    let case = |name: &str, chunks: Vec<Chunk>, log: &[&str]| MavCase {
        case: GatewayCase {
            name: name.into(),
            slots: [image(&table), None],
            record: None,
            failsafe: None,
            trace: vec![],
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![],
            log: log.iter().map(|s| s.to_string()).collect(),
            fail_safe_at: vec![],
            expect: vec![],
        },
        chunks,
    };
    let mut cases = Vec::new();

    // 1. Telemetry and setpoints, a rewrite near the fence.
    let (chunks, near) = walk_to_fence()?;
    {
        let run = host_run(Some(&unsigned), &chunks)?;
        for at in 0..near {
            check_unchanged(&chunks, &run, at, "trace 1")?;
        }
        match command_at(&run, near) {
            Some((c, _)) if c.action == fail_safe && c.intervened => {}
            other => {
                return Err(format!(
                    "trace 1: the advance at cell 5 must get the fail-safe: {other:?}"
                ))
            }
        }
        check_rewritten(&chunks, &run, near, RETREAT, "trace 1")?;
        for at in near + 1..chunks.len() {
            check_unchanged(&chunks, &run, at, "trace 1")?;
        }
    }
    cases.push(case(
        "MAVLink: telemetry and setpoints, an advance at the fence rewritten (new CRC)",
        chunks,
        &[
            "MAVLink gateway mode",
            "table loaded",
            "intervened",
            "channel closed",
        ],
    ));

    // 2. Faults on the link.
    let (chunks, [bad_crc, noise, manual, after, attitude, v1, rewrite, signed_drop, signed_pass]) =
        link_faults()?;
    {
        let run = host_run(Some(&unsigned), &chunks)?;
        let what = "trace 2";
        check_dropped(&run, bad_crc, what, |e| {
            matches!(e, MavlinkEvent::BadCrc { message_id: 84, .. })
        })?;
        if !run.out[noise].is_empty() || !run.events[noise].is_empty() {
            return Err(format!("{what}: the noise made {:?}", run.events[noise]));
        }
        check_dropped(&run, manual, what, |e| {
            matches!(e, MavlinkEvent::Blocked { message_id: 69 })
        })?;
        match command_at(&run, after) {
            Some((c, Some(Forward::Unchanged))) if !c.intervened => {}
            other => {
                return Err(format!(
                    "{what}: the setpoint after the noise must pass: {other:?}"
                ))
            }
        }
        check_unchanged(&chunks, &run, after, what)?;
        check_unchanged(&chunks, &run, attitude, what)?;
        if !run.events[attitude].iter().any(|e| {
            matches!(
                e,
                MavlinkEvent::Unchecked {
                    message_id: 30,
                    forwarded: true,
                    ..
                }
            )
        }) {
            return Err(format!("{what}: ATTITUDE not passed unchecked"));
        }
        check_unchanged(&chunks, &run, v1, what)?;
        if !matches!(
            run.events[v1].first(),
            Some(MavlinkEvent::Message {
                message_id: 32,
                event: Event::Observation { accepted: true, .. },
                ..
            })
        ) {
            return Err(format!(
                "{what}: the MAVLink 1 position was not taken: {:?}",
                run.events[v1]
            ));
        }
        // Cell 6 from the MAVLink 1 frame: the advance is replaced.
        check_rewritten(&chunks, &run, rewrite, RETREAT, what)?;
        check_dropped(&run, signed_drop, what, |e| {
            matches!(e, MavlinkEvent::SignedDropped { .. })
        })?;
        match command_at(&run, signed_pass) {
            Some((c, Some(Forward::Unchanged))) if !c.intervened => {}
            other => {
                return Err(format!(
                    "{what}: the signed retreat must pass unchanged: {other:?}"
                ))
            }
        }
        check_unchanged(&chunks, &run, signed_pass, what)?;
    }
    cases.push(case(
        "MAVLink: bad CRC, noise, blocked MANUAL_CONTROL, unknown message, MAVLink 1, signed setpoints",
        chunks,
        &[
            "bad CRC (message 84)",
            "blocked message 69",
            "signed command frame (message 84) must be rewritten: dropped",
            "intervened",
        ],
    ));

    // 3. A stale position: the pause makes the next setpoints fail-safe.
    let mut t = Trace::new();
    let p = t.position(x_of(3))?;
    t.push(gateway::VEHICLE, 0, p);
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, 0, s);
    let stale = t.at();
    let s = t.setpoint(ADVANCE)?;
    t.push(gateway::CONTROLLER, STALE_PAUSE_MS, s);
    let p = t.position(x_of(3))?;
    t.push(gateway::VEHICLE, 0, p);
    let latched = t.at();
    let s = t.setpoint(HOLD)?;
    t.push(gateway::CONTROLLER, 0, s);
    let chunks = t.chunks;
    {
        let run = host_run(Some(&unsigned), &chunks)?;
        match command_at(&run, 1) {
            Some((c, Some(Forward::Unchanged))) if c.fresh && !c.intervened => {}
            other => {
                return Err(format!(
                    "trace 3: the first setpoint must be fresh and pass: {other:?}"
                ))
            }
        }
        match command_at(&run, stale) {
            Some((c, _)) if !c.fresh && c.action == fail_safe => {}
            other => {
                return Err(format!(
                    "trace 3: chunk {stale} must be stale with the fail-safe: {other:?}"
                ))
            }
        }
        check_rewritten(&chunks, &run, stale, RETREAT, "trace 3")?;
        // Out of model after the stale signal (latched): still retreat.
        check_rewritten(&chunks, &run, latched, RETREAT, "trace 3")?;
    }
    cases.push(case(
        "MAVLink: stale LOCAL_POSITION_NED (gap > 300 ms) → fail-safe retreat written",
        chunks,
        &["stale signal"],
    ));

    // 4-6. No usable table: the companion's bytes are dropped, the
    // autopilot's pass. Telemetry first (the order across links is kept
    // by what comes out, and nothing from the companion does).
    let mut t = Trace::new();
    for chunk in [
        t.heartbeat(gateway::VEHICLE)?,
        t.position(x_of(3))?,
        t.attitude()?,
        t.position_v1(x_of(4))?,
    ] {
        t.push(gateway::VEHICLE, 0, chunk);
    }
    for chunk in [t.setpoint(ADVANCE)?, t.manual_control()?, t.setpoint(HOLD)?] {
        t.push(gateway::CONTROLLER, 0, chunk);
    }
    let no_table = t.chunks;
    {
        let run = host_run(None, &no_table)?;
        for (i, c) in no_table.iter().enumerate() {
            let passes = c.bus == gateway::VEHICLE;
            if (run.out[i] == c.bytes) != passes || (!passes && !run.out[i].is_empty()) {
                return Err(format!("trace 4: chunk {i} not as the fail-safe says"));
            }
        }
    }
    let refused = |name: &str, slots, boot, log: &[&str]| {
        let mut c = case(name, no_table.clone(), log);
        c.case.slots = slots;
        c.case.boot = boot;
        c
    };
    cases.push(refused(
        "MAVLink: no table → nothing from the companion forwarded, telemetry passed",
        [None, None],
        (NO_SHIELD, NO_TABLE, 0, 0),
        &[
            "MAVLink fail-safe of last resort (NoTable)",
            "bytes from the companion computer dropped (no table)",
        ],
    ));
    cases.push(refused(
        "MAVLink: table signed with another key → rejected, companion dropped, telemetry passed",
        [image(&gateway::sign(&unsigned, &keys.other)?), None],
        (NO_SHIELD, BAD_SIGNATURE, 0, 0),
        &[
            "slot A rejected: Table(BadSignature)",
            "MAVLink fail-safe of last resort (BadSignature)",
        ],
    ));
    let dronecan = gateway::sign(&drone::fence_table(dir, "dronecan")?, &keys.trusted)?;
    cases.push(refused(
        "MAVLink build: a DroneCAN table is refused (bad binding, companion dropped, telemetry passed)",
        [image(&dronecan), None],
        (NO_SHIELD, BAD_BINDING, 1, 1),
        &[
            "is not served by this build",
            "MAVLink fail-safe of last resort (BadBinding)",
        ],
    ));
    let (can, _) = gateway::test_table()?;
    cases.push(refused(
        "MAVLink build: a CAN table is refused (bad binding, companion dropped, telemetry passed)",
        [image(&gateway::sign(&can, &keys.trusted)?), None],
        (NO_SHIELD, BAD_BINDING, 1, 1),
        &["is not served by this build"],
    ));
    Ok(cases)
}

/// The table a case boots on the MAVLink build (None: the fail-safe of
/// last resort), checked against the case's boot expectation.
fn boot_of(mc: &MavCase, keys: &gateway::TestKeys) -> Result<Option<Vec<u8>>, String> {
    let (mut chosen, active, sequence, mut boot_fault) = gateway_cases::host_boot(&mc.case, keys);
    let mavlink = chosen.as_deref().is_some_and(|t| {
        Table::from_bytes(t).is_ok_and(|table| {
            Gateway::new(&table).is_ok_and(|gw| gw.binding().transport == Transport::Mavlink)
        })
    });
    if chosen.is_some() && !mavlink {
        chosen = None;
        boot_fault = fault::BAD_BINDING;
    }
    let (_, fault, slot, seq) = mc.case.boot;
    if (fault, slot, seq) != (boot_fault, active, sequence as u16) {
        return Err(format!(
            "the host boots (fault {boot_fault}, slot {active}, sequence {sequence}), the case \
             expects {:?}",
            mc.case.boot
        ));
    }
    Ok(chosen)
}

/// The session of a MAVLink case or trace: the chunks as raw bytes,
/// ordered across the links by what each must have carried.
fn session<'a>(
    (board, elf, dir, stem): (Board, &'a Path, &'a Path, &'a str),
    slots: [Option<&'a Path>; 4],
    chunks: &[Chunk],
    emits: &[usize],
    (extra_args, log_after_boot): (&'a [std::ffi::OsString], Option<&'a str>),
) -> Result<Session<'a>, String> {
    let items: Vec<Item<'_>> = chunks
        .iter()
        .map(|c| Item {
            pause_ms: c.pause_ms,
            bus: c.bus,
            bytes: &c.bytes,
        })
        .collect();
    let (batches, final_wait) = gateway::plan(&items, Some(emits), gateway::REAL_PAUSE_MS)?;
    Ok(Session {
        board,
        elf,
        slots,
        files: (dir, stem),
        extra_args,
        log_after_boot,
        wire: Wire::Raw,
        batches,
        final_wait,
    })
}

/// Runs one MAVLink case on the gateway `elf`; on success the detail line
/// and the RAM peak.
fn run_mav_case(
    board: Board,
    dir: &Path,
    elf: &Path,
    stem: &str,
    mc: &MavCase,
    keys: &gateway::TestKeys,
) -> Result<(String, u64), String> {
    let paths = gateway_cases::case_files(dir, stem, &mc.case)?;
    let chosen = boot_of(mc, keys)?;
    let host = host_run(chosen.as_deref(), &mc.chunks)?;
    let emits: Vec<usize> = host.out.iter().map(Vec::len).collect();
    let mut expected: [Vec<u8>; 2] = [Vec::new(), Vec::new()];
    for (c, out) in mc.chunks.iter().zip(&host.out) {
        expected[1 - usize::from(c.bus)].extend_from_slice(out);
    }
    let slots = [0, 1, 2, 3].map(|i| paths[i].as_deref());
    let run = gateway::run_session(session(
        (board, elf, dir, stem),
        slots,
        &mc.chunks,
        &emits,
        (&[], None),
    )?)?;
    let log_text = run.log.join("\n");
    if run.status != 0 {
        return Err(format!(
            "gateway exited with {}; log:\n{log_text}",
            run.status
        ));
    }
    let names = ["companion link (UART0)", "autopilot link (UART2)"];
    for b in 0..2 {
        let (got, want) = (&run.bytes[b], &expected[b]);
        if got != want {
            let first = got
                .iter()
                .zip(want)
                .position(|(a, b)| a != b)
                .unwrap_or(got.len().min(want.len()));
            let window = |v: &[u8]| {
                v.iter()
                    .skip(first)
                    .take(16)
                    .map(|b| format!("{b:02x}"))
                    .collect::<String>()
            };
            return Err(format!(
                "bytes sent on the {} differ from the host's MavlinkLink at byte {first} (target \
                 {} bytes, host {}): target {}, host {}; log:\n{log_text}",
                names[b],
                got.len(),
                want.len(),
                window(got),
                window(want)
            ));
        }
    }
    let (ram, peak) = gateway_cases::check_log(&mc.case, elf, &run.log)?;
    // Nothing lost inside the gateway or on the simulated UARTs.
    let clean = "receive errors 0/0, transmit errors 0, no room 0";
    if !run.log.iter().any(|l| l.contains(clean)) {
        return Err(format!(
            "the session's counters are not `{clean}`:\n{log_text}"
        ));
    }
    let frames = host.out.iter().filter(|o| !o.is_empty()).count();
    Ok((
        format!(
            "{} + {} bytes (companion → autopilot + autopilot → companion) byte-identical to \
             the host's MavlinkLink ({frames} of {} chunks sent on); {} defmt messages; RAM in \
             service {ram} B, at boot {peak} B",
            expected[1].len(),
            expected[0].len(),
            mc.chunks.len(),
            run.log.len()
        ),
        peak,
    ))
}

/// The most instructions the MAVLink gateway may execute for the byte
/// that completes a frame (`mavlink::decide` with its callees: the CRC
/// check, the binding's decoding, the shield's step, the rewrite with its
/// new CRC, the logs), per core: the first measurement (M4F 8 527, M3
/// 8 421: the last byte of a rewritten setpoint; every rewrite in the
/// traces costs the same) plus about 17 % (docs/firmware.md, "Drone
/// gateways").
pub(super) const MAVLINK_PER_FRAME_MAX: [(&str, u64); 2] =
    [("cortex-m4", 10_000), ("cortex-m3", 10_000)];
/// The most instructions all bytes of one frame may take together (the
/// parser's per-byte work, about 120 instructions a byte, and the
/// completing byte's): measured M4F 16 107, M3 16 001 (a 65-byte
/// setpoint), plus about 18 %.
pub(super) const MAVLINK_FRAME_TOTAL_MAX: u64 = 19_000;

/// The per-frame count of the MAVLink path: traces 1 and 2 (no stale
/// pause) with the position timeout raised to 10 s, run under QEMU's
/// instruction trace restricted to `mavlink::decide` and its callees.
/// `decide` runs once per received byte: the worst call (the byte that
/// completes a frame and runs the gateway) is checked against
/// [`MAVLINK_PER_FRAME_MAX`], and each frame's total over its bytes is
/// reported.
fn mavlink_frame_count(
    board: Board,
    dir: &Path,
    elf_path: &Path,
    keys: &gateway::TestKeys,
) -> Result<String, String> {
    let unsigned = drone::fence_table_with(dir, "mavlink", Some(10_000))?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let stem = "mavlink-per-frame";
    let slot = dir.join(format!("{stem}.slota.bin"));
    write(&slot, &shield_core::slot::image(1, &table))?;
    let mut chunks = walk_to_fence()?.0;
    chunks.extend(link_faults()?.0);
    let host = host_run(Some(&unsigned), &chunks)?;
    let emits: Vec<usize> = host.out.iter().map(Vec::len).collect();
    let (calls, functions) = gateway_cases::count_root_calls_in(
        (board, dir, elf_path, stem),
        // `$`: the name ends here (not its closure `decides_0`).
        "14shield_gateway7mavlink6decide$",
        |args, items| {
            let run = gateway::run_session(session(
                (board, elf_path, dir, stem),
                [Some(&slot), None, None, None],
                &chunks,
                &emits,
                (args, Some(items)),
            )?)?;
            Ok((run.status, run.log))
        },
    )?;
    let bytes: usize = chunks.iter().map(|c| c.bytes.len()).sum();
    if calls.len() != bytes {
        return Err(format!(
            "{} calls of mavlink::decide for {bytes} received bytes",
            calls.len()
        ));
    }
    // The calls in the order the bytes were read (the trace's order: the
    // harness lets each run of one link come out before the other's).
    let mut per_chunk = Vec::new();
    let mut at = 0;
    for c in &chunks {
        let n = c.bytes.len();
        per_chunk.push(calls[at..at + n].iter().sum::<u64>());
        at += n;
    }
    let (worst_at, worst) = gateway_cases::worst(&calls);
    let (worst_chunk, worst_total) = gateway_cases::worst(&per_chunk);
    let budget = gateway_cases::budget_for(board, &MAVLINK_PER_FRAME_MAX);
    // The chunk the worst byte belongs to.
    let mut end = 0;
    let worst_byte_chunk = chunks
        .iter()
        .position(|c| {
            end += c.bytes.len();
            worst_at < end
        })
        .unwrap_or(0);
    let summary = format!(
        "worst byte {worst} instructions (byte {worst_at}, the last of chunk \
         {worst_byte_chunk}), budget {budget}; per frame with all its bytes: worst \
         {worst_total} (chunk {worst_chunk}, {} bytes; budget {MAVLINK_FRAME_TOTAL_MAX}), \
         median {}; median byte {}; over {} chunks, {bytes} bytes; {functions} functions on \
         the path",
        chunks[worst_chunk].bytes.len(),
        gateway_cases::median(&per_chunk),
        gateway_cases::median(&calls),
        chunks.len(),
    );
    println!(
        "  MAVLink gateway per-frame path on {}: {summary}",
        board.cpu
    );
    if worst > budget || worst_total > MAVLINK_FRAME_TOTAL_MAX {
        return Err(format!("over the per-frame budget: {summary}"));
    }
    Ok(summary)
}

/// The MAVLink gateway tests: builds the gateway with its `mavlink`
/// feature (kept as `shield-gateway-mavlink` beside the default image,
/// which is built again afterwards), runs [`mavlink_cases`] on it,
/// measures its per-frame path and checks its footprint against
/// [`MAVLINK_FLASH_MAX`] and [`GATEWAY_RAM_MAX`].
pub(super) fn mavlink_tests(
    board: Board,
    dir: &Path,
    keys: &gateway::TestKeys,
    key_file: &std::ffi::OsStr,
) -> Vec<Outcome> {
    drone::variant_tests(
        drone::Variant {
            board,
            key_file,
            prefix: "gateway (mavlink): ",
            feature: "mavlink",
            what: "MAVLink gateway",
            flash_max: MAVLINK_FLASH_MAX,
        },
        mavlink_cases(dir, keys),
        |c| &c.case.name,
        |elf, i, mc| run_mav_case(board, dir, elf, &format!("gateway-mavlink{i}"), mc, keys),
        |elf, _| mavlink_frame_count(board, dir, elf, keys),
    )
}
