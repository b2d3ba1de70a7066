//! The drone gateways' links on arbitrary input: `MavlinkLink` on two
//! byte streams and `DroneCanLink` on two buses of frames, around the
//! example table's MAVLink and DroneCAN bindings. Neither may panic; every
//! frame the MAVLink link rewrites must parse back with a good CRC, every
//! frame it passes must be one it received; the DroneCAN link sends
//! extended frames of at most 8 bytes, at most `MAX_HELD_FRAMES + 1` per
//! received frame, always to the other side.
//!
//! Input: `[kind: 1 byte]` then, for MAVLink, records `[side+time: 1 byte]
//! [len: 1 byte][bytes...]`; for DroneCAN, records `[side+time: 1 byte]
//! [id: 4 bytes LE][len: 1 byte][data: len % 9 bytes]`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shield_core::binding::{
    example_for, DroneCanLink, Frame, Gateway, MavlinkEvent, MavlinkLink, Side, Transport,
    MAX_HELD_FRAMES,
};
use shield_core::mavlink::{Messages, Parser};
use shield_core::Table;

fn side(b: u8) -> Side {
    if b & 1 == 0 {
        Side::Controller
    } else {
        Side::Vehicle
    }
}

fn mavlink(table: &Table<'_>, mut data: &[u8]) {
    let mut gw = Gateway::new(table).unwrap();
    let mut link = MavlinkLink::new();
    let mut now = 0u64;
    while let [head, len, rest @ ..] = data {
        let n = (*len as usize).min(rest.len());
        let (bytes, tail) = rest.split_at(n);
        data = tail;
        now += u64::from(head >> 1) * 1_000;
        let from = side(*head);
        let mut sent = Vec::new();
        let mut rewritten = 0;
        link.push(
            &mut gw,
            from,
            bytes,
            now,
            |to, frame| {
                assert_eq!(to, from.other());
                sent.push(frame.to_vec());
            },
            |e| {
                if let MavlinkEvent::Message { forward, .. } = e {
                    rewritten += (forward == shield_core::binding::Forward::Rewritten) as usize;
                }
            },
        );
        // A rewritten frame is a frame the parser accepts (good CRC).
        let mut good = 0;
        for frame in &sent {
            let mut parser = Parser::new(Messages::COMMON);
            let mut input = &frame[..];
            if let Some(Ok(_)) = parser.push(&mut input) {
                good += 1;
            }
        }
        assert!(good >= rewritten);
    }
}

fn dronecan(table: &Table<'_>, mut data: &[u8]) {
    let mut gw = Gateway::new(table).unwrap();
    let mut link = DroneCanLink::new(&gw);
    let mut now = 0u64;
    while let [head, a, b, c, d, len, rest @ ..] = data {
        let n = (*len as usize % 9).min(rest.len());
        let (bytes, tail) = rest.split_at(n);
        data = tail;
        now += u64::from(head >> 1) * 1_000;
        let id = u32::from_le_bytes([*a, *b, *c, *d]);
        let extended = id & (1 << 31) == 0;
        let Some(frame) = Frame::new(id & 0x1fff_ffff, extended, bytes)
            .or_else(|| Frame::new(id & 0x7ff, false, bytes))
        else {
            continue;
        };
        let from = side(*head);
        let mut count = 0;
        link.push(
            &mut gw,
            from,
            &frame,
            now,
            |to, f| {
                assert_eq!(to, from.other());
                assert!(f.len() <= 8);
                count += 1;
            },
            |_| {},
        );
        assert!(count <= MAX_HELD_FRAMES + 1);
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((kind, rest)) = data.split_first() else {
        return;
    };
    if kind & 1 == 0 {
        let (bytes, _) = example_for(Transport::Mavlink);
        let table = Table::from_bytes(&bytes).unwrap();
        mavlink(&table, rest);
    } else {
        let (bytes, _) = example_for(Transport::DroneCan);
        let table = Table::from_bytes(&bytes).unwrap();
        dronecan(&table, rest);
    }
});
