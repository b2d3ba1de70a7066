//! The MAVLink and DroneCAN links on the example table's drone bindings
//! (`example_for`): what each kind of frame becomes.

use std::vec;
use std::vec::Vec;

use super::*;
use crate::dronecan::{split, CanId, RawCommand, Reassembler};
use crate::mavlink::{common, FrameBuf, Header, Messages, Parser, MAX_FRAME};
use crate::{Table, Verdict};

const ACCEL: u8 = 2;
const COAST: u8 = 1;

/// A MAVLink 2 frame of `info` from `(system, component)` with `seq`, its
/// payload set by `fill`.
fn mav(
    info: crate::mavlink::MessageInfo,
    sender: (u8, u8),
    seq: u8,
    fill: impl Fn(&mut FrameBuf),
) -> Vec<u8> {
    let mut f = FrameBuf::new(
        Header {
            sequence: seq,
            system_id: sender.0,
            component_id: sender.1,
        },
        info,
    );
    fill(&mut f);
    let mut out = [0u8; MAX_FRAME];
    let n = f.write(&mut out).unwrap();
    out[..n].to_vec()
}

fn position(vx: f32, seq: u8) -> Vec<u8> {
    mav(common::LOCAL_POSITION_NED, (1, 1), seq, |f| {
        f.set_f32(16, vx).unwrap()
    })
}

fn setpoint(vx: f32, seq: u8) -> Vec<u8> {
    mav(common::SET_POSITION_TARGET_LOCAL_NED, (1, 191), seq, |f| {
        f.set_f32(16, vx).unwrap();
        f.set_f32(20, 0.25).unwrap(); // vy: kept by a rewrite
    })
}

/// Runs `input` (side, bytes, time) through a fresh MAVLink gateway:
/// everything sent and every report.
fn run_mavlink(
    table: &Table<'_>,
    input: &[(Side, Vec<u8>, u64)],
) -> (Vec<(Side, Vec<u8>)>, Vec<MavlinkEvent>) {
    let mut gw = Gateway::new(table).unwrap();
    let mut link = MavlinkLink::new();
    let (mut sent, mut events) = (Vec::new(), Vec::new());
    for (side, bytes, t) in input {
        link.push(
            &mut gw,
            *side,
            bytes,
            *t,
            |to, b| sent.push((to, b.to_vec())),
            |e| events.push(e),
        );
    }
    (sent, events)
}

fn commands(events: &[MavlinkEvent]) -> Vec<CommandEvent> {
    events
        .iter()
        .filter_map(|e| match e {
            MavlinkEvent::Message {
                event: Event::Command(c),
                ..
            }
            | MavlinkEvent::SignedDropped {
                event: Event::Command(c),
                ..
            } => Some(*c),
            _ => None,
        })
        .collect()
}

/// The f32 at `offset` of the (zero-extended) payload of a frame.
fn field_f32(frame: &[u8], offset: usize) -> f32 {
    let mut p = Parser::new(Messages::COMMON);
    let mut input = frame;
    let f = p.push(&mut input).unwrap().unwrap();
    f.fields().f32(offset).unwrap()
}

#[test]
fn mavlink_frames_pass_byte_for_byte_and_replaced_setpoints_get_a_new_crc() {
    let (bytes, _) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    // Slow: accel kept. Medium (vx 30 m/s): accel replaced by coast.
    let input = vec![
        (V, position(5.0, 0), 0),
        (C, setpoint(1.0, 0), 1_000),
        (V, position(30.0, 1), 10_000),
        (C, setpoint(1.0, 1), 11_000),
    ];
    let (sent, events) = run_mavlink(&table, &input);
    assert_eq!(sent.len(), 4);
    assert_eq!(sent[0], (C, input[0].1.clone()));
    assert_eq!(sent[1], (V, input[1].1.clone()));
    assert_eq!(sent[2], (C, input[2].1.clone()));
    let c = commands(&events);
    assert_eq!((c[0].action, c[0].intervened), (ACCEL, false));
    assert_eq!(
        (c[1].proposed, c[1].action, c[1].intervened),
        (ACCEL, COAST, true)
    );
    // The rewrite: coast's 0.0 in vx, vy kept, same sender and sequence,
    // and a CRC the parser accepts (`field_f32` parses it).
    let (to, out) = &sent[3];
    assert_eq!(*to, V);
    assert_eq!((field_f32(out, 16), field_f32(out, 20)), (0.0, 0.25));
    assert_eq!(&out[4..7], &input[3].1[4..7]);
    assert_ne!(out, &input[3].1);
}

#[test]
fn mavlink_noise_bad_crcs_unknown_and_signed_frames() {
    let (bytes, _) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    let mut corrupt = position(5.0, 1);
    corrupt[12] ^= 1;
    // ATTITUDE (30) is not in the link's CRC table: passed unchecked.
    let attitude = {
        let mut f = position(0.0, 2);
        f[7] = 30;
        f
    };
    let mut noisy = vec![0x00, 0x55, 0xFD, 0x03];
    noisy.extend(position(5.0, 3));
    // A signed setpoint asking for accel at medium speed: cannot be
    // rewritten, so it is dropped.
    let mut signed = setpoint(1.0, 2);
    signed[2] |= crate::mavlink::IFLAG_SIGNED;
    let n = signed.len();
    let crc = crate::mavlink::Crc::new()
        .update(&signed[1..n - 2])
        .update(&[common::SET_POSITION_TARGET_LOCAL_NED.crc_extra])
        .value();
    signed[n - 2..].copy_from_slice(&crc.to_le_bytes());
    signed.extend([0u8; crate::mavlink::SIGNATURE_LEN]);
    let input = vec![
        (V, position(5.0, 0), 0),
        (V, corrupt, 1_000),
        (V, attitude.clone(), 2_000),
        (V, noisy, 3_000),
        (V, position(30.0, 4), 4_000),
        (C, signed, 5_000),
    ];
    let (sent, events) = run_mavlink(&table, &input);
    assert!(events
        .iter()
        .any(|e| matches!(e, MavlinkEvent::BadCrc { .. })));
    assert!(sent.contains(&(C, attitude)), "unknown messages pass");
    assert_eq!(
        sent.iter().filter(|(to, _)| *to == C).count(),
        4,
        "three good positions and the attitude reach the companion"
    );
    assert!(
        sent.iter().all(|(to, _)| *to == C),
        "the signed setpoint is dropped"
    );
    let dropped = events
        .iter()
        .find_map(|e| match e {
            MavlinkEvent::SignedDropped {
                event: Event::Command(c),
                ..
            } => Some(*c),
            _ => None,
        })
        .unwrap();
    assert!(dropped.intervened);
}

#[test]
fn mavlink_nan_and_stale_inputs_are_not_values() {
    let (bytes, _) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    let input = vec![
        (V, position(5.0, 0), 0),
        (C, setpoint(f32::NAN, 0), 1_000),
        // A NaN position is not taken: the old one ages.
        (V, position(f32::NAN, 1), 50_000),
        (C, setpoint(1.0, 1), 150_000),
    ];
    let (_, events) = run_mavlink(&table, &input);
    let c = commands(&events);
    let k = table.num_actions() as u8;
    assert_eq!(
        (c[0].proposed, c[0].intervened),
        (k, true),
        "a NaN command is unreadable"
    );
    assert!(!c[1].fresh && c[1].verdict == Verdict::OutOfModel);
    assert!(events.iter().any(|e| matches!(
        e,
        MavlinkEvent::Message {
            event: Event::Observation {
                accepted: false,
                ..
            },
            ..
        }
    )));
}

#[test]
fn mavlink_one_frames_are_rewritten_as_mavlink_one() {
    let (bytes, _) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    // MAVLink 1 SET_POSITION_TARGET_LOCAL_NED asking for accel at medium speed.
    let info = common::SET_POSITION_TARGET_LOCAL_NED;
    let mut v1 = vec![0xFE, info.base_len, 9, 1, 191, info.id as u8];
    let mut payload = vec![0u8; usize::from(info.base_len)];
    payload[16..20].copy_from_slice(&1.0f32.to_le_bytes());
    v1.extend(&payload);
    let crc = crate::mavlink::Crc::new()
        .update(&v1[1..])
        .update(&[info.crc_extra])
        .value();
    v1.extend(crc.to_le_bytes());
    let input = vec![
        (Side::Vehicle, position(30.0, 0), 0),
        (Side::Controller, v1.clone(), 1_000),
    ];
    let (sent, events) = run_mavlink(&table, &input);
    assert!(commands(&events)[0].intervened);
    let out = &sent[1].1;
    assert_eq!((out[0], out.len()), (0xFE, v1.len()));
    assert_eq!(field_f32(out, 16), 0.0);
}

/// DroneCAN frames of a transfer.
fn transfer(id: CanId, payload: &[u8], signature: u64, tid: u8) -> Vec<Frame> {
    let mut frames = Vec::new();
    split(payload, signature, tid, |d| {
        frames.push(Frame::new(id.0, true, d).unwrap())
    })
    .unwrap();
    frames
}

const FIX2_SIG: u64 = 0xCA41_E700_0F37_435F;

/// A Fix2 with `height_msl_mm` = `h`, 8 frames.
fn fix(h: i64, tid: u8) -> Vec<Frame> {
    let mut p = [0u8; 50];
    let layout = Layout {
        offset: 29,
        ..Layout::dbc(5, 27, ByteOrder::Dsdl, true)
    };
    layout.insert(&mut p, h as u64);
    transfer(CanId::message(16, 1063, 20), &p, FIX2_SIG, tid)
}

fn esc(cmds: &[i16], tid: u8, source: u8) -> Vec<Frame> {
    let mut p = [0u8; 35];
    let n = RawCommand::encode(cmds, &mut p).unwrap();
    transfer(
        CanId::message(8, 1030, source),
        &p[..n],
        RawCommand::SIGNATURE,
        tid,
    )
}

fn run_dronecan(
    table: &Table<'_>,
    input: &[(Side, Frame, u64)],
) -> (Vec<Vec<Frame>>, Vec<DroneCanEvent>) {
    let mut gw = Gateway::new(table).unwrap();
    let mut link = DroneCanLink::new(&gw);
    let (mut sent, mut events) = (Vec::new(), Vec::new());
    for (side, f, t) in input {
        let mut out = Vec::new();
        link.push(
            &mut gw,
            *side,
            f,
            *t,
            |to, f| {
                assert_eq!(to, side.other());
                out.push(*f)
            },
            |e| events.push(e),
        );
        sent.push(out);
    }
    (sent, events)
}

fn at(side: Side, frames: Vec<Frame>, t: u64) -> Vec<(Side, Frame, u64)> {
    frames.into_iter().map(|f| (side, f, t)).collect()
}

fn decode_transfer(frames: &[Frame]) -> Vec<i16> {
    let mut rx = Reassembler::<64>::new();
    for f in frames {
        if let Ok(Some(p)) = rx.push(f.data(), 0, RawCommand::SIGNATURE) {
            return RawCommand::decode(p).to_vec();
        }
    }
    panic!("no whole transfer in {frames:?}")
}

#[test]
fn dronecan_commands_are_held_until_whole_then_sent_or_rewritten() {
    let (bytes, _) = example_for(Transport::DroneCan);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    let mut input = at(V, fix(1000, 0), 0); // slow
    let kept = esc(&[800; 8], 0, 10); // accel for 8 ESCs: 3 frames
    input.extend(at(C, kept.clone(), 1_000));
    input.extend(at(V, fix(3000, 1), 2_000)); // medium
    input.extend(at(
        C,
        esc(&[800, 700, 600, 500, 400, 300, 200, 100], 1, 10),
        3_000,
    ));
    input.extend(at(C, esc(&[800, 1, 2, 3], 2, 10), 4_000)); // single frame
    let (sent, events) = run_dronecan(&table, &input);
    // The Fix2 frames pass one by one.
    assert!(sent[..8].iter().all(|o| o.len() == 1));
    // The kept command: nothing until its last frame, then all three.
    assert_eq!((sent[8].len(), sent[9].len()), (0, 0));
    assert_eq!(sent[10], kept);
    // The replaced 8-ESC command: the first ESC gets coast's 0, the others
    // keep their values, in a transfer with a good CRC.
    let rewritten = &sent[21];
    assert_eq!(
        decode_transfer(rewritten),
        [0, 700, 600, 500, 400, 300, 200, 100]
    );
    assert!(rewritten
        .iter()
        .all(|f| f.id() == CanId::message(8, 1030, 10).0));
    // The single-frame one likewise.
    assert_eq!(decode_transfer(&sent[22]), [0, 1, 2, 3]);
    let held = events
        .iter()
        .filter(|e| matches!(e, DroneCanEvent::Partial { held: true, .. }))
        .count();
    assert_eq!(held, 4);
}

#[test]
fn dronecan_refused_unknown_and_foreign_frames() {
    let (bytes, _) = example_for(Transport::DroneCan);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    let mut input = at(V, fix(1000, 0), 0);
    // A corrupted medium-speed Fix2: refused, so the speed stays slow.
    let mut bad = fix(3000, 1);
    let mut d = bad[4].data().to_vec();
    d[0] ^= 0x40;
    bad[4] = Frame::new(bad[4].id(), true, &d).unwrap();
    input.extend(at(V, bad, 1_000));
    // A service frame, a standard frame and NodeStatus: unknown, passed.
    input.push((
        V,
        Frame::new(0x0080_1234 | (1 << 7), true, &[1, 0xC0]).unwrap(),
        2_000,
    ));
    input.push((V, Frame::new(0x123, false, &[1, 2]).unwrap(), 2_000));
    input.push((
        V,
        Frame::new(CanId::message(30, 341, 31).0, true, &[0, 0xC0]).unwrap(),
        2_000,
    ));
    // A multi-frame command from node 10 interleaved with one from node 11.
    let a = esc(&[800; 8], 0, 10);
    let b = esc(&[800; 8], 0, 11);
    input.push((C, a[0], 3_000));
    input.push((C, b[0], 3_000));
    input.extend(a[1..].iter().map(|f| (C, *f, 3_000)));
    let (sent, events) = run_dronecan(&table, &input);
    let refused = events
        .iter()
        .filter(|e| matches!(e, DroneCanEvent::Refused { .. }))
        .count();
    assert_eq!(
        refused, 2,
        "the bad CRC and the other node's command: {events:?}"
    );
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(
                e,
                DroneCanEvent::Unknown {
                    forwarded: true,
                    ..
                }
            ))
            .count(),
        3
    );
    // Node 10's command went out whole and unchanged: still slow, accel kept.
    assert_eq!(sent.last().unwrap(), &a);
    assert!(
        sent[sent.len() - 3].is_empty(),
        "node 11's frame is dropped"
    );
}

#[test]
fn blocked_messages_from_the_controller_are_dropped() {
    let (bytes, _) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    use Side::{Controller as C, Vehicle as V};
    let manual = mav(common::MANUAL_CONTROL, (1, 191), 0, |f| {
        f.set_i16(0, 1000).unwrap()
    });
    let input = vec![(C, manual.clone(), 0), (V, manual.clone(), 1_000)];
    let (sent, events) = run_mavlink(&table, &input);
    // From the companion: dropped. From the autopilot: not the
    // controller's, so it passes (as an unknown message).
    assert_eq!(sent, vec![(C, manual)]);
    assert!(matches!(
        events[0],
        MavlinkEvent::Blocked { message_id: 69 }
    ));

    let (bytes, _) = example_for(Transport::DroneCan);
    let table = Table::from_bytes(&bytes).unwrap();
    let array = Frame::new(CanId::message(8, 1010, 10).0, true, &[1, 2, 0xC0]).unwrap();
    let (sent, events) = run_dronecan(&table, &[(C, array, 0), (V, array, 0)]);
    assert_eq!(sent, vec![vec![], vec![array]]);
    assert!(matches!(
        events[0],
        DroneCanEvent::Blocked {
            data_type: 1010,
            ..
        }
    ));
}

#[test]
fn a_blocked_message_may_not_be_a_binding_message_nor_on_can() {
    let (bytes, binding) = example_for(Transport::Mavlink);
    let table = Table::from_bytes(&bytes).unwrap();
    let mut spec = BindingSpec::from_bytes(&binding).unwrap();
    assert_eq!(spec.validate(&table), Ok(()));
    spec.blocked.push(84).unwrap(); // the command message
    assert_eq!(spec.validate(&table), Err(BindingError::BadMessage));
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut spec = BindingSpec::from_bytes(&binding).unwrap();
    spec.blocked.push(0x123).unwrap();
    assert_eq!(spec.validate(&table), Err(BindingError::BadMessage));
}
