//! The drone gateway cases: the CAN gateway built with its `dronecan`
//! feature running the fence table of `examples/drone-gateway` with its
//! DroneCAN binding, compared frame for frame with the host's
//! `shield_core::binding::DroneCanLink` on generated traces.
//!
//! Every trace says what it must show (an intervention near the fence, a
//! stale verdict, a refused transfer, ...) and that is checked on the
//! host's run before QEMU runs, so a trace that stopped testing what its
//! name says fails.

use super::gateway_cases::{fault, GatewayCase, NO_SHIELD, OUT_OF_MODEL};
use super::*;
use shield_core::binding::{
    DroneCanEvent, DroneCanLink, Event, Forward, Frame, Gateway, Side, Transport,
};
use shield_core::dronecan::{split, CanId, FieldsMut, RawCommand, RxError, TailByte};

/// `uavcan.equipment.gnss.Fix2`'s data type ID.
const FIX2: u16 = 1063;
/// Its DSDL signature.
const FIX2_SIGNATURE: u64 = 0xCA41_E700_0F37_435F;
/// Bit offset of `height_msl_mm` (int27) in Fix2: after two uint56 time
/// stamps, uint3 + void13 + uint8, two int37 and `height_ellipsoid_mm`.
const HEIGHT_MSL_BIT: usize = 56 + 56 + 3 + 13 + 8 + 37 + 37 + 27;
/// The Fix2 payload the traces send (up to `sub_mode`, 378 bits): a
/// multi-frame transfer of 8 frames.
const FIX2_LEN: usize = 48;
/// The autopilot's node ID (controller bus).
const AUTOPILOT: u8 = 10;
/// The GNSS receiver's node ID (vehicle bus).
const GNSS: u8 = 20;
/// `esc.RawCommand` values of the binding's actions (`send`).
const RETREAT: i16 = 2000;
/// See [`RETREAT`].
const HOLD: i16 = 4000;
/// See [`RETREAT`].
const ADVANCE: i16 = 6000;
/// A pause longer than the binding's 300 ms timeout of the Fix2 height
/// (really waited: the firmware's clock sees it too).
const STALE_PAUSE_MS: u64 = 1_000;

/// The fence table compiled with the example's binding `which`
/// (`dronecan` or `mavlink`): the unsigned table.
pub(super) fn fence_table(dir: &Path, which: &str) -> Result<Vec<u8>, String> {
    fence_table_with(dir, which, None)
}

/// [`fence_table`] with the binding's signal timeout (300 ms in the
/// example) replaced by `timeout_ms`, if given: the per-frame counts run
/// the gateway under QEMU's instruction trace, which slows it so much that
/// the example's timeout would make its decisions depend on the speed of
/// the machine.
pub(super) fn fence_table_with(
    dir: &Path,
    which: &str,
    timeout_ms: Option<u32>,
) -> Result<Vec<u8>, String> {
    let root = crate::util::repo_root().join("examples/drone-gateway");
    let mut binding = root.join(format!("{which}.binding.toml"));
    let mut stem = format!("drone-{which}");
    if let Some(ms) = timeout_ms {
        let text =
            std::fs::read_to_string(&binding).map_err(|e| format!("{}: {e}", binding.display()))?;
        if !text.contains("timeout_ms = 300\n") {
            return Err(format!("{}: no `timeout_ms = 300`", binding.display()));
        }
        stem = format!("drone-{which}-timeout{ms}");
        binding = dir.join(format!("{stem}.binding.toml"));
        write(
            &binding,
            text.replace("timeout_ms = 300\n", &format!("timeout_ms = {ms}\n"))
                .as_bytes(),
        )?;
    }
    let shield = dir.join(format!("{stem}.shield.toml"));
    let text = format!(
        "model = {:?}\nbinding = {:?}\nformula = \"G !outside\"\n\
         fallback = [\"retreat\", \"hold\", \"advance\"]\nfail-safe = \"retreat\"\n",
        root.join("fence.prism").display().to_string(),
        binding.display().to_string()
    );
    write(&shield, text.as_bytes())?;
    gateway_cases::shieldc_compile(&shield, &dir.join(format!("{stem}.bin")))
}

/// Builds DroneCAN traces: transfer IDs per (data type, node).
struct Trace {
    steps: Vec<gateway::Step>,
    tid: std::collections::HashMap<(u16, u8), u8>,
}

impl Trace {
    fn new() -> Trace {
        Trace {
            steps: Vec::new(),
            tid: Default::default(),
        }
    }

    fn next_tid(&mut self, data_type: u16, node: u8) -> u8 {
        let t = self.tid.entry((data_type, node)).or_insert(0);
        let id = *t;
        *t = (*t + 1) % 32;
        id
    }

    /// The frames of one transfer of `payload`, `edit` applied to the
    /// frames' data (index, data) before they are added; `pause_ms` before
    /// the first.
    #[allow(clippy::too_many_arguments)]
    fn transfer(
        &mut self,
        bus: u8,
        pause_ms: u64,
        data_type: u16,
        node: u8,
        signature: u64,
        payload: &[u8],
        mut edit: impl FnMut(usize, &mut Vec<u8>),
    ) -> Result<(), String> {
        let tid = self.next_tid(data_type, node);
        let id = CanId::message(16, data_type, node).0;
        let mut frames: Vec<Vec<u8>> = Vec::new();
        split(payload, signature, tid, |d| frames.push(d.to_vec()))
            .map_err(|e| format!("split: {e:?}"))?;
        for (i, mut d) in frames.into_iter().enumerate() {
            edit(i, &mut d);
            let frame = Frame::new(id, true, &d).ok_or("a DroneCAN frame over 8 bytes")?;
            self.steps.push(gateway::Step {
                pause_ms: if i == 0 { pause_ms } else { 0 },
                frame,
                bus,
            });
        }
        Ok(())
    }

    /// A Fix2 transfer from the GNSS receiver (vehicle bus) with
    /// `height_msl_mm` = `height`.
    fn fix2(
        &mut self,
        pause_ms: u64,
        height: i64,
        edit: impl FnMut(usize, &mut Vec<u8>),
    ) -> Result<(), String> {
        let mut p = [0u8; FIX2_LEN];
        if !FieldsMut(&mut p).set_int(HEIGHT_MSL_BIT, 27, height) {
            return Err("Fix2 height does not fit".into());
        }
        self.transfer(
            gateway::VEHICLE,
            pause_ms,
            FIX2,
            GNSS,
            FIX2_SIGNATURE,
            &p,
            edit,
        )
    }

    /// An `esc.RawCommand` transfer from the autopilot (controller bus):
    /// `cmd` for each of `escs` ESCs (4: one frame; 8: three frames).
    fn command(
        &mut self,
        pause_ms: u64,
        cmd: i16,
        escs: usize,
        edit: impl FnMut(usize, &mut Vec<u8>),
    ) -> Result<(), String> {
        let mut p = [0u8; RawCommand::MAX_PAYLOAD];
        let n = RawCommand::encode(&vec![cmd; escs], &mut p).ok_or("RawCommand")?;
        self.transfer(
            gateway::CONTROLLER,
            pause_ms,
            RawCommand::DATA_TYPE,
            AUTOPILOT,
            RawCommand::SIGNATURE,
            &p[..n],
            edit,
        )
    }

    /// One frame added as it is.
    fn raw(&mut self, bus: u8, id: u32, extended: bool, data: &[u8]) -> Result<(), String> {
        let frame = Frame::new(id, extended, data).ok_or("frame")?;
        self.steps.push(gateway::Step {
            pause_ms: 0,
            frame,
            bus,
        });
        Ok(())
    }
}

/// No edit of a transfer's frames.
fn keep(_: usize, _: &mut Vec<u8>) {}

/// The height (mm) in the middle of cell `x` (1..=6; 2 m cells from
/// 100 m).
fn height_of(x: i64) -> i64 {
    100_000 + (x - 1) * 2_000 + 1_000
}

/// What the host's link did on each step: the SLCAN lines sent on (to the
/// other bus) and its reports.
pub(super) struct HostRun {
    /// Per trace step, the frames sent on, in order.
    pub lines: Vec<Vec<String>>,
    /// Per trace step, the link's reports.
    pub events: Vec<Vec<DroneCanEvent>>,
}

/// Runs the host's DroneCAN link over `trace` with `table` (the firmware's
/// time: the sum of the pauses).
pub(super) fn host_run(table: &[u8], trace: &[gateway::Step]) -> Result<HostRun, String> {
    let table = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let mut gw = Gateway::new(&table).map_err(|e| e.to_string())?;
    if gw.binding().transport != Transport::DroneCan {
        return Err("not a DroneCAN table".into());
    }
    let mut link = DroneCanLink::new(&gw);
    let mut now_us = 0u64;
    let mut run = HostRun {
        lines: Vec::new(),
        events: Vec::new(),
    };
    for s in trace {
        now_us += s.pause_ms * 1000;
        let from = if s.bus == gateway::CONTROLLER {
            Side::Controller
        } else {
            Side::Vehicle
        };
        let mut lines = Vec::new();
        let mut events = Vec::new();
        link.push(
            &mut gw,
            from,
            &s.frame,
            now_us,
            |to, f| {
                debug_assert_eq!(to, from.other());
                lines.push(gateway::line_of(f));
            },
            |e| events.push(e),
        );
        run.lines.push(lines);
        run.events.push(events);
    }
    Ok(run)
}

/// The command decisions of a host run: (trace index, event, forward).
fn commands(run: &HostRun) -> Vec<(usize, shield_core::binding::CommandEvent, Forward)> {
    let mut out = Vec::new();
    for (i, ev) in run.events.iter().enumerate() {
        for e in ev {
            if let DroneCanEvent::Transfer {
                event: Event::Command(c),
                forward,
                ..
            } = e
            {
                out.push((i, *c, *forward));
            }
        }
    }
    out
}

/// Decoded `cmd` values of the RawCommand frames a host run sent at step
/// `i` (reassembled from the SLCAN lines' data).
fn sent_commands(run: &HostRun, i: usize) -> Vec<i16> {
    // The lines are `T<8 hex id><len><data>`: collect the data without
    // tail bytes; for a multi-frame transfer skip the CRC.
    let mut bytes = Vec::new();
    let lines = &run.lines[i];
    for l in lines {
        let len = usize::from_str_radix(&l[9..10], 16).unwrap_or(0);
        let data: Vec<u8> = (0..len)
            .filter_map(|k| u8::from_str_radix(l.get(10 + 2 * k..12 + 2 * k)?, 16).ok())
            .collect();
        if let Some((_, body)) = data.split_last() {
            bytes.extend_from_slice(body);
        }
    }
    if lines.len() > 1 && bytes.len() >= 2 {
        bytes.drain(..2);
    }
    RawCommand::decode(&bytes).to_vec()
}

/// The DroneCAN gateway cases (a `dronecan` build of the gateway runs
/// them), each checked on the host's run first.
pub(super) fn dronecan_cases(
    dir: &Path,
    keys: &gateway::TestKeys,
) -> Result<Vec<GatewayCase>, String> {
    use fault::*;
    let unsigned = fence_table(dir, "dronecan")?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let fail_safe = Table::from_bytes(&unsigned)
        .map_err(|e| e.to_string())?
        .fail_safe();
    let image = |t: &[u8]| Some(shield_core::slot::image(1, t));
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let case = |name: &str, trace: Vec<gateway::Step>, faults: Vec<u8>, log: &[&str]| GatewayCase {
        name: name.into(),
        slots: [image(&table), None],
        record: None,
        failsafe: None,
        trace,
        boot: (OUT_OF_MODEL, NONE, 1, 1),
        faults,
        log: s(log),
        fail_safe_at: vec![],
        expect: vec![],
    };
    let mut cases = Vec::new();

    // 1. Commands of 4 ESCs (one frame) and 8 ESCs (three frames, held
    //    until complete), multi-frame Fix2 observations, walking up to the
    //    ceiling: an advance at cell 6 is rewritten to the fail-safe
    //    retreat in every ESC.
    let mut t = Trace::new();
    t.fix2(0, height_of(3), keep)?;
    t.command(0, HOLD, 4, keep)?;
    t.fix2(0, height_of(4), keep)?;
    t.command(0, ADVANCE, 8, keep)?;
    t.fix2(0, height_of(5), keep)?;
    t.command(0, ADVANCE, 4, keep)?;
    t.fix2(0, height_of(6), keep)?;
    let near = t.steps.len();
    t.command(0, ADVANCE, 4, keep)?;
    t.fix2(0, height_of(6), keep)?;
    let near8 = t.steps.len() + 2;
    t.command(0, ADVANCE, 8, keep)?;
    t.fix2(0, height_of(5), keep)?;
    let steps = t.steps;
    {
        let run = host_run(&unsigned, &steps)?;
        let cmds = commands(&run);
        if cmds.len() != 5 {
            return Err(format!(
                "trace 1: {} command transfers, expected 5",
                cmds.len()
            ));
        }
        if cmds
            .iter()
            .take(2)
            .any(|(_, c, f)| c.intervened || *f != Forward::Unchanged)
        {
            return Err(format!(
                "trace 1: the first commands must pass unchanged: {cmds:?}"
            ));
        }
        for at in [near, near8] {
            let Some((_, c, f)) = cmds.iter().find(|(i, ..)| *i == at) else {
                return Err(format!("trace 1: no command decided at step {at}"));
            };
            let sent = sent_commands(&run, at);
            if !c.intervened || *f != Forward::Rewritten || c.action != fail_safe {
                return Err(format!(
                    "trace 1: step {at} must be rewritten to the fail-safe: {c:?}"
                ));
            }
            let escs = if at == near { 4 } else { 8 };
            let want: Vec<i16> = [vec![RETREAT; 4], vec![ADVANCE; escs - 4]].concat();
            if sent != want {
                return Err(format!(
                    "trace 1: step {at} sent {sent:?}, expected {want:?}"
                ));
            }
        }
        // The 8-ESC command's first two frames are held, the third
        // releases three frames.
        if !run.lines[near8 - 2].is_empty() || !run.lines[near8 - 1].is_empty() {
            return Err("trace 1: the 8-ESC command's first frames were not held".into());
        }
        if run.lines[near8].len() != 3 {
            return Err(format!(
                "trace 1: the rewritten 8-ESC command went out as {} frames, not 3",
                run.lines[near8].len()
            ));
        }
    }
    cases.push(case(
        "DroneCAN: 4- and 8-ESC commands, multi-frame Fix2, rewrite near the fence",
        steps,
        vec![NONE],
        &[
            "DroneCAN gateway mode",
            "table loaded",
            "intervened",
            "channel closed",
        ],
    ));

    // 2. Refused transfers: a Fix2 with a bad transfer CRC and one with a
    //    wrong toggle (their frames go on, their height is not taken: the
    //    shield still sees cell 3 and lets the advance through), an 8-ESC
    //    command with a bad CRC and one with a wrong toggle (dropped with
    //    their held frames), an unknown data type, a service frame and a
    //    standard-id frame (passed).
    let mut t = Trace::new();
    t.fix2(0, height_of(3), keep)?;
    t.command(0, HOLD, 4, keep)?;
    t.fix2(0, height_of(6), |i, d| {
        if i == 0 {
            d[0] ^= 0x5A; // the transfer CRC's low byte
        }
    })?;
    t.fix2(0, height_of(6), |i, d| {
        if i == 3 {
            let last = d.len() - 1;
            d[last] ^= 0x20; // the toggle bit
        }
    })?;
    let advance_at = t.steps.len();
    t.command(0, ADVANCE, 4, keep)?;
    let bad_crc = t.steps.len() + 2;
    t.command(0, HOLD, 8, |i, d| {
        if i == 2 {
            d[0] ^= 0x01; // a payload byte: the CRC no longer matches
        }
    })?;
    let bad_toggle = t.steps.len() + 1;
    t.command(0, HOLD, 8, |i, d| {
        if i == 1 {
            let last = d.len() - 1;
            d[last] ^= 0x20;
        }
    })?;
    // esc.RPMCommand (1031) from the autopilot: the binding blocks it.
    // (Followed by a frame of the same bus that goes out: the harness
    // orders the buses by what comes out.)
    let blocked = t.steps.len();
    t.raw(
        gateway::CONTROLLER,
        CanId::message(8, 1031, AUTOPILOT).0,
        true,
        &[0x10, 0x27, TailByte::new(true, true, false, 1).0],
    )?;
    let unknown = t.steps.len();
    // uavcan.protocol.NodeStatus (341) from the autopilot: not in the binding.
    t.raw(
        gateway::CONTROLLER,
        CanId::message(16, 341, AUTOPILOT).0,
        true,
        &[0, 0, 0, 0, 0, 0, 0, TailByte::new(true, true, false, 0).0],
    )?;
    // A GetNodeInfo (1) request from the autopilot to node 20.
    let service = (16 << 24) | (1 << 16) | (1 << 15) | (u32::from(GNSS) << 8) | (1 << 7);
    t.raw(
        gateway::CONTROLLER,
        service | u32::from(AUTOPILOT),
        true,
        &[TailByte::new(true, true, false, 0).0],
    )?;
    t.raw(gateway::CONTROLLER, 0x123, false, &[1, 2, 3])?;
    t.fix2(0, height_of(4), keep)?;
    t.command(0, HOLD, 8, keep)?;
    t.fix2(0, height_of(4), keep)?;
    let steps = t.steps;
    {
        let run = host_run(&unsigned, &steps)?;
        let refused: Vec<(usize, u16, RxError, bool)> = run
            .events
            .iter()
            .enumerate()
            .flat_map(|(i, ev)| {
                ev.iter().filter_map(move |e| match e {
                    DroneCanEvent::Refused {
                        data_type,
                        error,
                        forwarded,
                        ..
                    } => Some((i, *data_type, *error, *forwarded)),
                    _ => None,
                })
            })
            .collect();
        let has = |dt: u16, err: RxError, fwd: bool| {
            refused
                .iter()
                .any(|&(_, d, e, f)| d == dt && e == err && f == fwd)
        };
        for (what, ok) in [
            (
                "a Fix2 with a bad CRC, forwarded",
                has(FIX2, RxError::BadCrc, true),
            ),
            (
                "a Fix2 with a wrong toggle, forwarded",
                has(FIX2, RxError::WrongToggle, true),
            ),
            (
                "a RawCommand with a bad CRC, dropped",
                has(RawCommand::DATA_TYPE, RxError::BadCrc, false),
            ),
            (
                "a RawCommand with a wrong toggle, dropped",
                has(RawCommand::DATA_TYPE, RxError::WrongToggle, false),
            ),
        ] {
            if !ok {
                return Err(format!("trace 2 lacks {what}: {refused:?}"));
            }
        }
        let cmds = commands(&run);
        match cmds.iter().find(|(i, ..)| *i == advance_at) {
            Some((_, c, Forward::Unchanged)) if !c.intervened && c.fresh => {}
            other => {
                return Err(format!(
                    "trace 2: the advance after the refused Fix2 transfers must pass (cell 3 \
                     kept): {other:?}"
                ))
            }
        }
        for at in [bad_crc, bad_toggle] {
            if !run.lines[at].is_empty() || cmds.iter().any(|(i, ..)| *i == at) {
                return Err(format!(
                    "trace 2: the broken command at step {at} was not dropped"
                ));
            }
        }
        for at in unknown..unknown + 3 {
            let passed = run.events[at].iter().any(|e| {
                matches!(
                    e,
                    DroneCanEvent::Unknown {
                        forwarded: true,
                        ..
                    }
                )
            });
            if !passed || run.lines[at].len() != 1 {
                return Err(format!(
                    "trace 2: unknown frame at step {at} was not passed"
                ));
            }
        }
        let was_blocked = run.events[blocked].iter().any(|e| {
            matches!(
                e,
                DroneCanEvent::Blocked {
                    data_type: 1031,
                    ..
                }
            )
        });
        if !was_blocked || !run.lines[blocked].is_empty() {
            return Err(format!(
                "trace 2: the blocked RPMCommand at step {blocked} went through"
            ));
        }
    }
    cases.push(case(
        "DroneCAN: bad transfer CRC, wrong toggle, unknown data type, service frame, blocked command",
        steps,
        vec![NONE],
        &["DroneCAN transfer of data type 1063 refused", "refused"],
    ));

    // 3. Stale Fix2: a command more than 300 ms after the last height is
    //    decided out of model: the fail-safe retreat is written into every
    //    ESC.
    let mut t = Trace::new();
    t.fix2(0, height_of(3), keep)?;
    t.command(0, HOLD, 4, keep)?;
    t.fix2(0, height_of(3), keep)?;
    let stale = t.steps.len();
    t.command(STALE_PAUSE_MS, HOLD, 4, keep)?;
    let stale8 = t.steps.len() + 2;
    t.command(0, ADVANCE, 8, keep)?;
    let steps = t.steps;
    {
        let run = host_run(&unsigned, &steps)?;
        let cmds = commands(&run);
        if !matches!(cmds.first(), Some((_, c, Forward::Unchanged)) if c.fresh && !c.intervened) {
            return Err(format!(
                "trace 3: the first command must be fresh and pass: {cmds:?}"
            ));
        }
        for (at, escs) in [(stale, 4), (stale8, 8)] {
            let Some((_, c, f)) = cmds.iter().find(|(i, ..)| *i == at) else {
                return Err(format!("trace 3: no command decided at step {at}"));
            };
            if c.fresh || c.action != fail_safe || *f != Forward::Rewritten {
                return Err(format!(
                    "trace 3: step {at} must be stale and rewritten to the fail-safe: {c:?}"
                ));
            }
            let sent = sent_commands(&run, at);
            // cmd[0..3] rewritten, the other ESCs' commands kept.
            let want: Vec<i16> = [vec![RETREAT; 4], vec![ADVANCE; escs - 4]].concat();
            if sent != want {
                return Err(format!(
                    "trace 3: step {at} sent {sent:?}, expected {want:?}"
                ));
            }
        }
    }
    cases.push(case(
        "DroneCAN: stale Fix2 (gap > 300 ms) → fail-safe retreat written",
        steps,
        vec![NONE, STALE],
        &["stale signal"],
    ));

    // 4. A MAVLink table on the DroneCAN build: refused like a missing
    //    binding (no fail-safe record: nothing is forwarded).
    let mavlink = gateway::sign(&fence_table(dir, "mavlink")?, &keys.trusted)?;
    let mut t = Trace::new();
    t.command(0, HOLD, 4, keep)?;
    t.raw(gateway::CONTROLLER, 0x123, false, &[1])?;
    cases.push(GatewayCase {
        slots: [image(&mavlink), None],
        boot: (NO_SHIELD, BAD_BINDING, 1, 1),
        ..case(
            "DroneCAN build: a MAVLink table is refused (bad binding, nothing forwarded)",
            t.steps,
            vec![BAD_BINDING],
            &["is not served by this build"],
        )
    });
    Ok(cases)
}

/// The CAN gateway's refusal of a drone table (`which`: `dronecan` or
/// `mavlink`; the default build serves neither): a case for the default
/// image.
pub(super) fn can_build_refuses(
    dir: &Path,
    keys: &gateway::TestKeys,
    which: &str,
) -> Result<GatewayCase, String> {
    let table = gateway::sign(&fence_table(dir, which)?, &keys.trusted)?;
    let mut t = Trace::new();
    t.command(0, HOLD, 4, keep)?;
    t.raw(gateway::CONTROLLER, 0x123, false, &[1])?;
    let name = if which == "mavlink" {
        "MAVLink"
    } else {
        "DroneCAN"
    };
    Ok(GatewayCase {
        name: format!(
            "fault: {name} table on the CAN build → refused (bad binding, nothing forwarded)"
        ),
        slots: [Some(shield_core::slot::image(1, &table)), None],
        record: None,
        failsafe: None,
        trace: t.steps,
        boot: (NO_SHIELD, fault::BAD_BINDING, 1, 1),
        faults: vec![fault::BAD_BINDING],
        log: vec!["is not served by this build".into()],
        fail_safe_at: vec![],
        expect: vec![],
    })
}

/// The DroneCAN gateway tests: builds the gateway with its `dronecan`
/// feature (kept as `shield-gateway-dronecan` beside the default image,
/// which is built again afterwards), runs [`dronecan_cases`] on it,
/// measures its per-frame path and checks its footprint against
/// [`DRONECAN_FLASH_MAX`] and [`GATEWAY_RAM_MAX`].
pub(super) fn dronecan_tests(
    board: Board,
    dir: &Path,
    keys: &gateway::TestKeys,
    key_file: &std::ffi::OsStr,
) -> Vec<Outcome> {
    variant_tests(
        Variant {
            board,
            key_file,
            prefix: "gateway (dronecan): ",
            feature: "dronecan",
            what: "DroneCAN gateway",
            flash_max: DRONECAN_FLASH_MAX,
        },
        dronecan_cases(dir, keys),
        |c| &c.name,
        |elf, i, case| {
            gateway_cases::run_case_on(
                board,
                dir,
                (elf, gateway_cases::Build::DroneCan),
                &format!("gateway-dronecan{i}"),
                case,
                keys,
            )
        },
        |elf, cases| dronecan_frame_count(board, dir, elf, keys, cases),
    )
}

/// A feature build of the gateway whose cases [`variant_tests`] runs.
pub(super) struct Variant<'a> {
    /// The board.
    pub board: Board,
    /// The public keys the gateway is built with.
    pub key_file: &'a std::ffi::OsStr,
    /// The prefix of the tests' names.
    pub prefix: &'a str,
    /// The gateway feature.
    pub feature: &'a str,
    /// What the image is called in the footprint line.
    pub what: &'a str,
    /// Its flash budget.
    pub flash_max: u64,
}

/// The tests of a feature build of the gateway (the drone gateways):
/// builds it ([`build_gateway_variant`]) if any of its tests is
/// selected, runs each case (`run_case`: the image, the case's index and
/// the case; the detail line and the RAM peak), the per-frame count
/// (`per_frame`, named `per-frame: traces 1 and 2`) and the footprint
/// against the variant's flash budget and [`GATEWAY_RAM_MAX`].
pub(super) fn variant_tests<C>(
    v: Variant<'_>,
    cases: Result<Vec<C>, String>,
    name_of: impl Fn(&C) -> &str,
    run_case: impl Fn(&Path, usize, &C) -> Result<(String, u64), String>,
    per_frame: impl FnOnce(&Path, &[C]) -> Result<String, String>,
) -> Vec<Outcome> {
    let prefix = v.prefix;
    let mut out = Vec::new();
    let cases = match cases {
        Ok(c) => c,
        Err(e) => {
            out.push(Outcome {
                name: format!("{prefix}test cases"),
                result: Err(e),
            });
            return out;
        }
    };
    let footprint = format!("{prefix}footprint");
    let per_frame_name = format!("{prefix}per-frame: traces 1 and 2");
    if !cases
        .iter()
        .any(|c| selected(&format!("{prefix}{}", name_of(c))))
        && !selected(&footprint)
        && !selected(&per_frame_name)
    {
        return out;
    }
    let elf = match build_gateway_variant(v.board, v.key_file, v.feature) {
        Ok(path) => path,
        Err(e) => {
            out.push(Outcome {
                name: format!("{prefix}build"),
                result: Err(e),
            });
            return out;
        }
    };
    let mut peak = 0u64;
    for (i, case) in cases.iter().enumerate() {
        let name = format!("{prefix}{}", name_of(case));
        if !selected(&name) {
            continue;
        }
        let result = run_case(&elf, i, case);
        if let Ok((_, ram)) = &result {
            peak = peak.max(*ram);
        }
        out.push(Outcome {
            name,
            result: result.map(|(detail, _)| detail),
        });
    }
    if selected(&per_frame_name) {
        out.push(Outcome {
            result: per_frame(&elf, &cases),
            name: per_frame_name,
        });
    }
    if selected(&footprint) {
        out.push(Outcome {
            name: footprint,
            result: image_footprint(v.what, &elf, v.flash_max, peak),
        });
    }
    out
}

/// The most instructions the DroneCAN gateway may execute for one
/// received frame (`decide_dronecan` with its callees: the reassembly and
/// its transfer CRC, the gateway on a completed transfer, the re-split of
/// a rewritten command, the logs): the first measurement (M4F 8 214, M3
/// 8 144: the last frame of an 8-ESC command, its transfer CRC checked and
/// the rewritten command split again into three frames) plus about 16 %;
/// the median frame is about 750 (docs/firmware.md, "Per-frame
/// instruction budget").
pub(super) const DRONECAN_PER_FRAME_MAX: u64 = 9_500;

/// The per-frame count of the DroneCAN path: the frames of cases 1 and 2
/// (no stale pause) with the Fix2 timeout raised to 10 s (the instruction
/// trace slows the gateway), run under QEMU's instruction trace restricted
/// to `decide_dronecan` and its callees, each call checked against
/// [`DRONECAN_PER_FRAME_MAX`].
fn dronecan_frame_count(
    board: Board,
    dir: &Path,
    elf_path: &Path,
    keys: &gateway::TestKeys,
    cases: &[GatewayCase],
) -> Result<String, String> {
    let unsigned = fence_table_with(dir, "dronecan", Some(10_000))?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let trace: Vec<gateway::Step> = cases
        .iter()
        .take(2)
        .flat_map(|c| c.trace.iter().copied())
        .collect();
    let emits: Vec<usize> = host_run(&unsigned, &trace)?
        .lines
        .iter()
        .map(Vec::len)
        .collect();
    gateway_cases::count_frames_on(
        (board, dir, elf_path, "dronecan-per-frame"),
        "14shield_gateway15decide_dronecan",
        (&table, &trace, &emits),
        DRONECAN_PER_FRAME_MAX,
    )
}

/// Flash and RAM of a drone gateway image against `flash_max` and
/// [`GATEWAY_RAM_MAX`] (`peak_ram`: the largest RAM use its cases
/// measured; 0 when none ran, which fails).
pub(super) fn image_footprint(
    what: &str,
    elf_path: &Path,
    flash_max: u64,
    peak_ram: u64,
) -> Result<String, String> {
    let fp = elf::footprint(&elf::read(elf_path)?)?;
    let summary = format!(
        "flash {} B (budget {flash_max}), RAM {} B peak (static {} + stack; budget \
         {GATEWAY_RAM_MAX})",
        fp.flash, peak_ram, fp.static_ram
    );
    println!("  {what} size: {summary}");
    if fp.flash > flash_max || peak_ram > GATEWAY_RAM_MAX || peak_ram == 0 {
        Err(format!("over budget (or no case measured RAM): {summary}"))
    } else {
        Ok(summary)
    }
}
