//! Unit and property tests of the binding layer against hand-computed
//! frames of the Toyota 2017 DBC (opendbc).

use std::vec::Vec;

use proptest::prelude::*;

use super::*;
use crate::{Table, Verdict};

fn be(start: u8, len: u8, signed: bool) -> Layout {
    Layout {
        start,
        len,
        order: ByteOrder::Motorola,
        signed,
        offset: 0,
        float: false,
    }
}

fn le(start: u8, len: u8, signed: bool) -> Layout {
    Layout {
        start,
        len,
        order: ByteOrder::Intel,
        signed,
        offset: 0,
        float: false,
    }
}

const TOYOTA: ChecksumSpec = ChecksumSpec {
    layout: Layout {
        start: 63,
        len: 8,
        order: ByteOrder::Motorola,
        signed: false,
        offset: 0,
        float: false,
    },
    kind: ChecksumKind::Toyota,
    init: 0,
};

#[test]
fn speed_0xb4_decodes_and_encodes_by_hand() {
    // SG_ SPEED : 47|16@0+ (0.01,0): bytes 5 (MSB) and 6.
    // 72.5 km/h = raw 7250 = 0x1C52; checksum 8 + 0xB4 + 0x1C + 0x52 = 0x12A.
    let frame = [0, 0, 0, 0, 0, 0x1C, 0x52, 0x2A];
    let speed = be(47, 16, false);
    assert_eq!(speed.decode(&frame), 7250);
    let mut d = [0u8; 8];
    speed.insert(&mut d, 7250);
    TOYOTA.apply(0xB4, &mut d, 8);
    assert_eq!(d, frame);
    assert!(TOYOTA.verify(0xB4, &frame, 8));
    // The issue's example frame: SPEED raw 0x001A, ENCODER 0, CHECKSUM 0x2B.
    let ex = [0, 0, 0, 0, 0, 0, 0x1A, 0x2B];
    assert_eq!(speed.decode(&ex), 0x1A);
    assert_eq!(be(39, 8, false).decode(&ex), 0);
    assert_eq!(be(63, 8, false).decode(&ex), 0x2B);
}

#[test]
fn acc_control_accel_cmd_and_checksum_by_hand() {
    // SG_ ACCEL_CMD : 7|16@0- (0.001,0): -1.5 m/s^2 = raw -1500 = 0xFA24.
    // opendbc toyota_checksum: len 8 + 0x43 + 0x03 (id 835 = 0x343) + 0xFA + 0x24 = 0x16C.
    let frame = [0xFA, 0x24, 0, 0, 0, 0, 0, 0x6C];
    let accel = be(7, 16, true);
    assert_eq!(accel.decode(&frame), -1500);
    let mut d = [0u8; 8];
    accel.insert(&mut d, (-1500i64) as u64);
    TOYOTA.apply(835, &mut d, 8);
    assert_eq!(d, frame);
    assert_eq!(TOYOTA.compute(835, &frame, 8), 0x6C);
    // ACC_TYPE : 23|2@0+ sits in byte 2 bits 7..6; PERMIT_BRAKING 30|1 in byte 3 bit 6.
    let mut d2 = frame;
    be(23, 2, false).insert(&mut d2, 1);
    be(30, 1, false).insert(&mut d2, 1);
    assert_eq!(d2[2], 0x40);
    assert_eq!(d2[3], 0x40);
    assert_eq!(accel.decode(&d2), -1500);
}

#[test]
fn motorola_sawtooth_and_intel_across_bytes() {
    // STEER_ANGLE : 3|12@0- : byte 0 bits 3..0 then byte 1. raw -67 = 0xFBD.
    let d = [0x0F, 0xBD, 0, 0, 0, 0, 0, 0];
    assert_eq!(be(3, 12, true).decode(&d), -67);
    // ACCEL_NET : 48|16@1+ : byte 6 low, byte 7 high.
    let d = [0, 0, 0, 0, 0, 0, 0x34, 0x12];
    assert_eq!(le(48, 16, false).decode(&d), 0x1234);
    // Intel 4|12: high nibble of byte 0 is the low nibble of the value.
    let mut d = [0u8; 8];
    le(4, 12, false).insert(&mut d, 0xABC);
    assert_eq!(&d[..2], &[0xC0, 0xAB]);
    // A 64-bit signal in either order.
    let all = [1, 2, 3, 4, 5, 6, 7, 8];
    assert_eq!(le(0, 64, true).decode(&all) as u64, u64::from_le_bytes(all));
    assert_eq!(be(7, 64, true).decode(&all) as u64, u64::from_be_bytes(all));
}

#[test]
fn layout_fit_checks() {
    assert!(be(47, 16, false).fits(8));
    assert!(!be(47, 16, false).fits(6)); // byte 6 is past a 6-byte frame
                                         // 3|5@0 continues from byte 0 bit 0 into byte 1 bit 7.
    assert!(be(3, 5, false).fits(2));
    assert!(!be(3, 5, false).fits(1));
    assert!(!be(0, 9, false).fits(1));
    assert!(!le(60, 8, false).fits(8));
    assert!(le(56, 8, false).fits(8));
    assert!(!le(0, 0, false).fits(8));
}

#[test]
fn xor_and_sum_checksums_clear_their_own_field() {
    let xor = ChecksumSpec {
        layout: le(0, 8, false),
        kind: ChecksumKind::Xor,
        init: 0xFF,
    };
    let mut d = [0x99, 0x01, 0x02, 0x04, 0, 0, 0, 0];
    xor.apply(0x100, &mut d, 4);
    assert_eq!(d[0], 0xFF ^ 0x01 ^ 0x02 ^ 0x04);
    assert!(xor.verify(0x100, &d, 4));
    let sum = ChecksumSpec {
        layout: be(63, 4, false),
        kind: ChecksumKind::Sum,
        init: 0,
    };
    let mut d = [0x10, 0x20, 0, 0, 0, 0, 0, 0xF0];
    sum.apply(0x100, &mut d, 8);
    // Sum of bytes with the field (byte 7 bits 7..4) cleared = 0x30, 4 bits = 0.
    assert_eq!(d[7], 0x00);
    d[0] = 0x11;
    sum.apply(0x100, &mut d, 8);
    assert_eq!(d[7], 0x10);
}

fn layouts() -> impl Strategy<Value = Layout> {
    (any::<bool>(), 0u8..64, 1u8..=64, any::<bool>())
        .prop_map(|(motorola, start, len, signed)| Layout {
            start,
            len,
            order: if motorola {
                ByteOrder::Motorola
            } else {
                ByteOrder::Intel
            },
            signed,
            offset: 0,
            float: false,
        })
        .prop_filter("fits a frame", |l| l.fits(8))
}

proptest! {
    #[test]
    fn insert_then_decode_round_trips(layout in layouts(), raw in any::<u64>(), background in any::<[u8; 8]>()) {
        let (lo, hi) = layout.raw_range();
        // A value in the signal's range.
        let span = (hi - lo + 1) as u128;
        let v = lo + (raw as u128 % span) as i128;
        let mut d = background;
        layout.insert(&mut d, v as i64 as u64);
        if layout.signed || layout.len < 64 {
            prop_assert_eq!(layout.decode(&d) as i128, v);
        } else {
            prop_assert_eq!(layout.decode(&d) as u64 as i128, v);
        }
        // Every other bit is unchanged.
        let mut mask = [0u8; 8];
        layout.insert(&mut mask, u64::MAX);
        for i in 0..8 {
            prop_assert_eq!(d[i] & !mask[i], background[i] & !mask[i]);
        }
        prop_assert_eq!(mask.iter().map(|b| b.count_ones()).sum::<u32>(), layout.len as u32);
    }

    #[test]
    fn slcan_round_trips(id in any::<u32>(), extended in any::<bool>(), remote in any::<bool>(), data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let id = if extended { id & MAX_EXTENDED_ID } else { id & MAX_STANDARD_ID };
        let f = if remote {
            Frame::remote(id, extended, data.len() as u8).unwrap()
        } else {
            Frame::new(id, extended, &data).unwrap()
        };
        let mut line = [0u8; crate::slcan::MAX_LINE];
        let n = crate::slcan::encode(&f, &mut line);
        let mut dec = crate::slcan::Decoder::new();
        let got: Vec<_> = line[..n].iter().filter_map(|&b| dec.push(b)).collect();
        prop_assert_eq!(got, std::vec![Ok(f)]);
        prop_assert_eq!(crate::slcan::parse_line(&line[..n - 1]), Ok(f));
    }

    #[test]
    fn slcan_garbage_never_panics_and_resynchronises(garbage in proptest::collection::vec(any::<u8>(), 0..200)) {
        let mut dec = crate::slcan::Decoder::new();
        for &b in &garbage {
            let _ = dec.push(b);
        }
        // After a terminator the decoder reads the next good line.
        let _ = dec.push(b'\r');
        let got: Vec<_> = b"t1232ABCD\r".iter().filter_map(|&b| dec.push(b)).collect();
        prop_assert_eq!(got, std::vec![Ok(Frame::new(0x123, false, &[0xAB, 0xCD]).unwrap())]);
    }

    #[test]
    fn gateway_never_panics_on_any_frame(id in 0u32..0x800, data in proptest::collection::vec(any::<u8>(), 0..=8), t in any::<u32>()) {
        let (bytes, _) = example();
        let table = Table::from_bytes(&bytes).unwrap();
        let mut gw = Gateway::new(&table).unwrap();
        let f = Frame::new(id, false, &data).unwrap();
        let out = gw.process(&f, t as u64);
        if let Event::Command(c) = out.event {
            prop_assert!(c.action < 3);
            // A command frame shorter than its message (8 bytes) is
            // dropped, never padded; a full one goes out at full length.
            if data.len() < 8 {
                prop_assert_eq!(out.frame, None);
            } else {
                prop_assert_eq!(out.frame.map(|f| f.len()), Some(8));
            }
        }
    }
}

#[test]
fn every_short_command_frame_is_dropped() {
    // The case the random test above reaches only by chance (id 835).
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    for len in 0..8usize {
        let mut gw = Gateway::new(&table).unwrap();
        let f = Frame::new(835, false, &[0u8; 8][..len]).unwrap();
        let out = gw.process(&f, 0);
        assert!(matches!(out.event, Event::Command(_)), "len {len}");
        assert_eq!(out.frame, None, "len {len}");
    }
}

#[test]
fn slcan_rejects_malformed_lines() {
    use crate::slcan::{parse_line, SlcanError};
    assert_eq!(parse_line(b"t12"), Err(SlcanError::BadLength));
    assert_eq!(parse_line(b"t1239"), Err(SlcanError::BadLength));
    assert_eq!(parse_line(b"t1231G0"), Err(SlcanError::BadDigit));
    assert_eq!(parse_line(b"T2000000011"), Err(SlcanError::BadLength));
    assert_eq!(parse_line(b"T20000000100"), Err(SlcanError::IdOutOfRange));
    assert_eq!(parse_line(b"z"), Err(SlcanError::NotAFrame(b'z')));
    // With a Lawicel time stamp, and lower-case hex.
    assert_eq!(
        parse_line(b"t0b42abcd1234"),
        Ok(Frame::new(0xB4, false, &[0xAB, 0xCD]).unwrap())
    );
    let mut dec = crate::slcan::Decoder::new();
    let long = [b'1'; 100];
    assert!(long.iter().all(|&b| dec.push(b).is_none()));
    assert_eq!(dec.push(b'\r'), Some(Err(SlcanError::TooLong)));
}

/// SPEED frame with the right checksum.
fn speed_frame(kmh_x100: u16) -> Frame {
    let mut d = [0u8; 8];
    be(47, 16, false).insert(&mut d, kmh_x100 as u64);
    TOYOTA.apply(0xB4, &mut d, 8);
    Frame::new(0xB4, false, &d).unwrap()
}

/// ACC_CONTROL frame proposing `milli` mm/s^2, with the right checksum.
fn cmd_frame(milli: i16) -> Frame {
    let mut d = [0u8; 8];
    be(7, 16, true).insert(&mut d, milli as i64 as u64);
    TOYOTA.apply(835, &mut d, 8);
    Frame::new(835, false, &d).unwrap()
}

fn command(out: &Output) -> CommandEvent {
    match out.event {
        Event::Command(c) => c,
        other => panic!("expected a command event, got {other:?}"),
    }
}

#[test]
fn gateway_keeps_safe_proposals_bit_identical() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    assert!(matches!(
        gw.process(&speed_frame(1000), 0).event,
        Event::Observation {
            message: 0,
            accepted: true
        }
    ));
    let cmd = cmd_frame(2000);
    let out = gw.process(&cmd, 10_000);
    let c = command(&out);
    assert_eq!(
        (c.proposed, c.action, c.intervened, c.rewritten),
        (2, 2, false, false)
    );
    assert_eq!(c.verdict, Verdict::Safe);
    assert_eq!((c.values, c.state), ([0; MAX_VARIABLES], 0));
    assert_eq!(out.frame, Some(cmd));
}

#[test]
fn gateway_rewrites_unsafe_proposals_with_representative_and_checksum() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    gw.process(&speed_frame(3000), 0); // 30 km/h: medium
    let out = gw.process(&cmd_frame(2000), 10_000);
    let c = command(&out);
    assert_eq!(
        (c.proposed, c.action, c.intervened, c.rewritten),
        (2, 1, true, true)
    );
    // coast = 0 m/s^2; checksum 8 + 0x43 + 0x03 = 0x4E.
    assert_eq!(out.frame.unwrap().data(), &[0, 0, 0, 0, 0, 0, 0, 0x4E]);
    // 60 km/h: fast is losing, the fail-safe brake (-1.5) goes out.
    gw.process(&speed_frame(6000), 20_000);
    let out = gw.process(&cmd_frame(0), 30_000);
    let c = command(&out);
    assert_eq!(c.verdict, Verdict::Violated);
    assert_eq!(c.action, 0);
    assert_eq!(
        out.frame.unwrap().data(),
        &[0xFA, 0x24, 0, 0, 0, 0, 0, 0x6C]
    );
    assert_eq!(gw.stats().interventions, 2);
}

#[test]
fn gateway_is_fail_safe_before_signals_and_when_stale() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    // Nothing observed yet: fail-safe, out of model, nothing latched.
    let c = command(&gw.process(&cmd_frame(0), 0));
    assert_eq!(
        (c.action, c.verdict, c.fresh),
        (0, Verdict::OutOfModel, false)
    );
    gw.process(&speed_frame(1000), 1_000);
    let c = command(&gw.process(&cmd_frame(0), 2_000));
    assert_eq!((c.action, c.verdict, c.fresh), (1, Verdict::Safe, true));
    // 100 ms timeout: at 101.001 ms the speed is stale.
    let c = command(&gw.process(&cmd_frame(0), 101_001));
    assert_eq!(
        (c.action, c.intervened, c.verdict, c.fresh),
        (0, true, Verdict::OutOfModel, false)
    );
    assert_eq!(c.state, NO_STATE);
    // Fresh again, but the shield latched: still fail-safe.
    gw.process(&speed_frame(1000), 110_000);
    let c = command(&gw.process(&cmd_frame(0), 111_000));
    assert_eq!(
        (c.action, c.verdict, c.fresh),
        (0, Verdict::OutOfModel, true)
    );
    assert_eq!(gw.stats().stale, 2);
}

#[test]
fn gateway_resets_on_recovery_when_the_binding_says_so() {
    let (_, binding) = example();
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut spec = BindingSpec::from_bytes(&binding).unwrap();
    spec.options |= OPT_RESET_ON_RECOVERY;
    let mut gw = Gateway::with_binding(&table, spec).unwrap();
    gw.process(&speed_frame(1000), 0);
    assert_eq!(
        command(&gw.process(&cmd_frame(0), 200_000)).verdict,
        Verdict::OutOfModel
    );
    gw.process(&speed_frame(1000), 210_000);
    let c = command(&gw.process(&cmd_frame(0), 211_000));
    assert_eq!((c.action, c.verdict), (1, Verdict::Safe));
}

#[test]
fn gateway_rejects_bad_checksums_and_passes_unknown_frames() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    let mut bad = *speed_frame(1000).padded();
    bad[7] ^= 1;
    let out = gw.process(&Frame::new(0xB4, false, &bad).unwrap(), 0);
    assert!(matches!(
        out.event,
        Event::Observation {
            accepted: false,
            ..
        }
    ));
    assert_eq!(gw.signal_value(0), Some(0));
    // A command with a wrong checksum is not trusted: replaced, re-checksummed.
    gw.process(&speed_frame(1000), 0);
    let mut badc = *cmd_frame(0).padded();
    badc[7] ^= 1;
    let out = gw.process(&Frame::new(835, false, &badc).unwrap(), 1_000);
    let c = command(&out);
    assert_eq!((c.proposed, c.intervened), (3, true));
    let f = out.frame.unwrap();
    assert!(TOYOTA.verify(835, f.padded(), 8));
    // Unknown ids pass unchanged.
    let other = Frame::new(0x123, false, &[1, 2, 3]).unwrap();
    let out = gw.process(&other, 2_000);
    assert_eq!(out.frame, Some(other));
    assert_eq!(out.event, Event::Unknown { forwarded: true });
    assert_eq!(gw.stats().rejected, 2);
}

#[test]
fn validation_refuses_inconsistent_bindings() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let good = BindingSpec::from_bytes(&binding).unwrap();
    let mut s = good.clone();
    // A second variable: the table's encoder has one.
    let extra = s.variables[0];
    let _ = s.variables.push(extra);
    assert_eq!(s.validate(&table), Err(BindingError::VariableMismatch));
    let mut s = good.clone();
    s.variables[0].hi = 3; // a fourth bin needs a third threshold
    assert_eq!(s.validate(&table), Err(BindingError::IndexOutOfRange));
    let mut s = good.clone();
    s.command.bin_action[0] = 9;
    assert_eq!(s.validate(&table), Err(BindingError::IndexOutOfRange));
    let mut s = good.clone();
    s.signals[0].layout.start = 63; // 16 bits from bit 63 Motorola: fine; from 7 in a 1-byte message: not
    s.messages[0].len = 1;
    assert_eq!(s.validate(&table), Err(BindingError::BadLayout));
    let mut s = good.clone();
    s.command.send = &[];
    assert_eq!(s.validate(&table), Err(BindingError::BadDimensions));
    // Truncated sections never decode.
    for n in 0..binding.len() {
        assert!(BindingSpec::from_bytes(&binding[..n]).is_err());
    }
}

#[test]
fn affine_map_floors_and_clamps() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut s = BindingSpec::from_bytes(&binding).unwrap();
    // speed digit = clamp(floor(raw * 0.0005 - 0.5), 0, 2): raw 1000 -> 0, 5000 -> 2.
    let mut weights = [[0i64; AFFINE_DIM]; AFFINE_DIM];
    weights[0][0] = (0.0005 * (1u64 << AFFINE_FRAC) as f64).round() as i64;
    let mut bias = [0i64; AFFINE_DIM];
    bias[0] = -(1i64 << (AFFINE_FRAC - 1));
    let _ = s.affine.push(AffineSpec {
        num_inputs: 1,
        inputs: [0; AFFINE_DIM],
        weights,
        bias,
    });
    s.variables[0].source = Source::Affine { map: 0, row: 0 };
    s.validate(&table).unwrap();
    let mut signals = [0i64; MAX_SIGNALS];
    let mut values = [0i32; MAX_VARIABLES];
    for (raw, want) in [
        (0, 0),
        (1000, 0),
        (2999, 0),
        (3000, 1),
        (4999, 1),
        (5000, 2),
        (65535, 2),
    ] {
        signals[0] = raw;
        variable_values(&s, &signals, &mut values);
        assert_eq!(values[0], want, "raw {raw}");
    }
    // Overflowing weights are refused.
    s.affine[0].weights[0][0] = i64::MAX / 2;
    assert_eq!(s.validate(&table), Err(BindingError::AffineOverflow));
}

#[test]
fn gateway_state_is_small() {
    let size = core::mem::size_of::<Gateway<'static, 'static>>();
    std::println!(
        "size_of::<Gateway>() = {size} bytes on this host ({}-bit)",
        usize::BITS
    );
    // Descriptors dominate; pointers are the only width-dependent part.
    // Binding format 4 added 88 bytes on a 64-bit host (each message's
    // DroneCAN signature, each layout's window offset and float flag).
    assert!(size <= 2176, "{size}");
}

#[test]
fn own_counter_numbers_every_command_frame() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut spec = BindingSpec::from_bytes(&binding).unwrap();
    // A 4-bit counter in byte 6, bits 3..0 (Motorola start 51).
    spec.messages[1].counter = Some(CounterSpec {
        layout: be(51, 4, false),
        mode: CounterMode::Own,
    });
    let mut gw = Gateway::with_binding(&table, spec).unwrap();
    gw.process(&speed_frame(1000), 0);
    for i in 0..20u64 {
        let out = gw.process(&cmd_frame(2000), 1_000 + i);
        let c = command(&out);
        let f = out.frame.unwrap();
        assert!(!c.intervened);
        // The controller's frames carry counter 0: only frame 0 matches.
        assert_eq!(c.rewritten, i % 16 != 0);
        assert_eq!(be(51, 4, false).decode(f.padded()), (i % 16) as i64);
        assert_eq!(be(7, 16, true).decode(f.padded()), 2000);
        assert!(TOYOTA.verify(835, f.padded(), 8));
    }
}

#[test]
fn short_command_frames_are_dropped_not_padded() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    gw.process(&speed_frame(1000), 0);
    let out = gw.process(&Frame::new(835, false, &[0x07, 0xD0]).unwrap(), 1_000);
    // The step happens (the shield observed the state), but no frame is
    // built from invented bytes.
    let c = command(&out);
    assert_eq!((c.proposed, c.state, c.rewritten), (3, 0, false));
    assert_eq!(out.frame, None);
    assert_eq!(gw.stats().rejected, 1);
    // The next full frame is shielded as usual.
    let out = gw.process(&cmd_frame(2000), 2_000);
    assert_eq!(out.frame, Some(cmd_frame(2000)));
    // Remote frames with the command's id are forwarded untouched.
    let r = Frame::remote(835, false, 8).unwrap();
    assert_eq!(gw.process(&r, 3_000).frame, Some(r));
}

#[test]
fn an_emitted_action_sets_every_signal_of_the_command_on_the_received_bytes() {
    let (bytes, _) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut spec = Gateway::new(&table).unwrap().binding().clone();
    // A second signal of ACC_CONTROL (bytes 2..4, an upper acceleration
    // limit in mm/s^2) and a 1-bit request flag at bit 32: brake sets the
    // limit to -1500 and the flag, coast to 0 and clears it, accel to 1000.
    spec.command.sets.push(be(23, 16, true)).unwrap();
    spec.command.sets.push(le(32, 1, false)).unwrap();
    let set_send: Vec<u8> = [-1500i64, 1, 0, 0, 1000, 0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    spec.command.set_send = &set_send;
    let mut gw = Gateway::with_binding(&table, spec.clone()).unwrap();
    gw.process(&speed_frame(1000), 0);
    // The controller's frame: accel +2.0, limit +2.5, flag clear, and a
    // byte 5 the binding knows nothing of.
    let mut d = [0u8; 8];
    be(7, 16, true).insert(&mut d, 2000);
    be(23, 16, true).insert(&mut d, 2500);
    d[5] = 0x5A;
    TOYOTA.apply(835, &mut d, 8);
    // Slow: allowed, so the frame passes bit for bit, its limit untouched.
    let sent = Frame::new(835, false, &d).unwrap();
    assert_eq!(gw.process(&sent, 500).frame, Some(sent));
    gw.process(&speed_frame(3000), 600); // medium: accel is not allowed
    let out = gw.process(&sent, 1_000);
    let c = command(&out);
    assert_eq!((c.proposed, c.action, c.intervened), (2, 1, true));
    let f = *out.frame.unwrap().padded();
    // coast: command 0, limit 0, flag clear; byte 5 kept; checksum redone.
    assert_eq!(be(7, 16, true).decode(&f), 0);
    assert_eq!(be(23, 16, true).decode(&f), 0);
    assert_eq!(le(32, 1, false).decode(&f), 0);
    assert_eq!(f[5], 0x5A);
    assert!(TOYOTA.verify(835, &f, 8));
    // Fast: the fail-safe brake sets the limit to -1500 and the flag.
    gw.process(&speed_frame(6000), 2_000);
    let out = gw.process(&Frame::new(835, false, &d).unwrap(), 3_000);
    let f = *out.frame.unwrap().padded();
    assert_eq!(be(7, 16, true).decode(&f), -1500);
    assert_eq!(be(23, 16, true).decode(&f), -1500);
    assert_eq!(le(32, 1, false).decode(&f), 1);
    assert_eq!(f[5], 0x5A);
    assert!(TOYOTA.verify(835, &f, 8));
    // Values for every action and set, or the loader refuses the spec.
    spec.command.set_send = &set_send[..40];
    assert_eq!(
        Gateway::with_binding(&table, spec.clone()).err(),
        Some(BindingError::BadDimensions)
    );
    // A set outside the message is refused.
    spec.command.set_send = &set_send;
    spec.command.sets[1] = le(64, 1, false);
    assert_eq!(
        Gateway::with_binding(&table, spec).err(),
        Some(BindingError::BadLayout)
    );
}

#[test]
fn the_gateway_finds_rows_through_the_tables_encoder() {
    // The example table with its encoder's map replaced by the dense map
    // [0, no row, 2]: speed value 1 (20..50 km/h) is no state of the model.
    let (bytes, _) = example();
    let base = Table::from_bytes(&bytes).unwrap();
    let entries: Vec<u8> = [0u32, crate::encoder::no_row(4), 2]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let mut body = base.body().clone();
    body.encoder.map = crate::EncoderMap::Dense {
        width: 4,
        entries: &entries,
    };
    let reencoded = crate::writer::encode(&body, crate::writer::Provenance::default()).unwrap();
    let table = Table::from_bytes(&reencoded).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    gw.process(&speed_frame(1000), 0);
    let c = command(&gw.process(&cmd_frame(0), 1_000));
    assert_eq!((c.values[0], c.state, c.verdict), (0, 0, Verdict::Safe));
    assert_eq!(Some(c.state), table.row_of(&c.values[..1]));
    // 30 km/h: value 1, which the encoder maps to no row.
    gw.process(&speed_frame(3000), 2_000);
    let c = command(&gw.process(&cmd_frame(0), 3_000));
    assert_eq!((c.values[0], c.state), (1, NO_STATE));
    assert_eq!((c.action, c.verdict), (0, Verdict::OutOfModel));
    assert_eq!(table.row_of(&[1]), None);
    // A binding with more variables than the encoder is refused at load.
    let mut spec = gw.binding().clone();
    let extra = spec.variables[0];
    let _ = spec.variables.push(extra);
    assert_eq!(
        Gateway::with_binding(&table, spec).err(),
        Some(BindingError::VariableMismatch)
    );
}

// ---------------------------------------------------------------------------
// End-to-end protection: checksum vectors and counter checks.
// ---------------------------------------------------------------------------

use super::checksum::crc8;

/// A checksum spec with the field `layout`.
fn cs(layout: Layout, kind: ChecksumKind) -> ChecksumSpec {
    ChecksumSpec {
        layout,
        kind,
        init: 0,
    }
}

#[test]
fn crc8_check_values_of_the_catalogue() {
    // The "check" of a CRC: its value for the ASCII bytes "123456789"
    // (Greg Cook's CRC catalogue; AUTOSAR SWS CRC Library, 7.2.1 and
    // 7.2.2): CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF) 0x4B,
    // CRC-8/AUTOSAR = 8H2F (poly 0x2F, init 0xFF, xorout 0xFF) 0xDF.
    let msg = b"123456789";
    assert_eq!(crc8(CRC8_SAE_J1850_POLY, 0xFF, msg) ^ 0xFF, 0x4B);
    assert_eq!(crc8(CRC8_H2F_POLY, 0xFF, msg) ^ 0xFF, 0xDF);
    // The vectors tell the polynomials apart.
    assert_ne!(crc8(CRC8_H2F_POLY, 0xFF, msg) ^ 0xFF, 0x4B);
    assert_ne!(crc8(CRC8_SAE_J1850_POLY, 0xFF, msg) ^ 0xFF, 0xDF);
    // AUTOSAR's further SAE-J1850 examples (SWS CRC Library, table of
    // 8-bit SAE-J1850 results): 00 00 00 00 -> 0x59, F2 01 83 -> 0x37.
    assert_eq!(crc8(CRC8_SAE_J1850_POLY, 0xFF, &[0, 0, 0, 0]) ^ 0xFF, 0x59);
    assert_eq!(
        crc8(CRC8_SAE_J1850_POLY, 0xFF, &[0xF2, 0x01, 0x83]) ^ 0xFF,
        0x37
    );
    // And 8H2F: 00 00 00 00 -> 0x12, F2 01 83 -> 0xC2.
    assert_eq!(crc8(CRC8_H2F_POLY, 0xFF, &[0, 0, 0, 0]) ^ 0xFF, 0x12);
    assert_eq!(crc8(CRC8_H2F_POLY, 0xFF, &[0xF2, 0x01, 0x83]) ^ 0xFF, 0xC2);
}

/// AUTOSAR E2E profile 1 in its standard layout: CRC in byte 0, counter
/// in the low nibble of byte 1.
fn p1(data_id: u16, mode: DataIdMode) -> ChecksumSpec {
    cs(
        le(0, 8, false),
        ChecksumKind::E2eP1 {
            data_id,
            mode,
            counter: le(8, 4, false),
        },
    )
}

#[test]
fn e2e_profile_1_matches_the_published_frames() {
    // The frames of the `autosar-e2e` package's profile 1 tests (data ID
    // 0x123, 8 bytes, CRC byte 0, counter low nibble of byte 1, the rest
    // zero), which reproduce the AUTOSAR E2E protocol specification's
    // example: (mode, counter, CRC).
    for (mode, counter, crc) in [
        (DataIdMode::Both, 0u8, 0xCCu8),
        (DataIdMode::Both, 1, 0x91),
        (DataIdMode::Alt, 0, 0xCE),
        (DataIdMode::Alt, 1, 0x02),
        (DataIdMode::Low, 0, 0xCE),
        (DataIdMode::Low, 1, 0x93),
    ] {
        let spec = p1(0x123, mode);
        let mut d = [0u8; 8];
        d[1] = counter;
        assert_eq!(spec.compute(0, &d, 8), crc, "{mode:?} counter {counter}");
        d[0] = crc;
        assert!(spec.verify(0x7FF, &d, 8));
        // Any other data ID, or one more bit, fails.
        assert!(!p1(0x224, mode).verify(0, &d, 8), "{mode:?}");
        d[5] ^= 0x10;
        assert!(!spec.verify(0, &d, 8));
    }
    // The package's negative check: the frame of counter 0 with a data bit
    // set in byte 1.
    let bad = [0xCC, 0x10, 0, 0, 0, 0, 0, 0];
    assert!(!p1(0x123, DataIdMode::Both).verify(0, &bad, 8));
    // LOW ignores the high byte; BOTH does not.
    let low = [0xCE, 0, 0, 0, 0, 0, 0, 0];
    assert!(p1(0x0F23, DataIdMode::Low).verify(0, &low, 8));
    assert!(!p1(0x0F23, DataIdMode::Both).verify(0, &low, 8));
}

#[test]
fn e2e_profile_1_skips_the_crc_byte_wherever_it_is() {
    // A CRC in byte 7 (Motorola start 63): the CRC of the first seven
    // bytes, the same bytes in the same order as with the CRC in front.
    let front = p1(0x123, DataIdMode::Both);
    let back = cs(
        be(63, 8, false),
        ChecksumKind::E2eP1 {
            data_id: 0x123,
            mode: DataIdMode::Both,
            counter: le(8, 4, false),
        },
    );
    let body = [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77];
    let mut a = [0u8; 8];
    a[1..].copy_from_slice(&body);
    let mut b = [0u8; 8];
    b[..7].copy_from_slice(&body);
    assert_eq!(front.compute(0, &a, 8), back.compute(0, &b, 8));
    // A shorter frame covers only its own bytes.
    assert_eq!(
        front.compute(0, &a, 4),
        crc8(CRC8_SAE_J1850_POLY, 0, &[0x23, 0x01, 0x11, 0x22, 0x33])
    );
}

/// AUTOSAR E2E profile 2: CRC in byte 0, counter in the low nibble of
/// byte 1.
fn p2(data_ids: [u8; 16]) -> ChecksumSpec {
    cs(
        le(0, 8, false),
        ChecksumKind::E2eP2 {
            data_ids,
            counter: le(8, 4, false),
        },
    )
}

#[test]
fn e2e_profile_2_matches_the_published_frames() {
    // The `autosar-e2e` package's profile 2 tests: a zero frame with
    // counter 1 and an all-zero data-ID list has CRC 0x45; the frame
    // 02 02 03 04 05 06 07 (counter 2) with the list 0, 1, ..., 15 has CRC
    // 0xBC.
    let zero = p2([0; 16]);
    assert!(zero.verify(0, &[0x45, 0x01, 0, 0, 0, 0, 0, 0], 8));
    let list: [u8; 16] = core::array::from_fn(|i| i as u8);
    let counting = p2(list);
    let frame = [0xBC, 0x02, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07];
    assert!(counting.verify(0, &frame, 8));
    // The data ID is the list's entry at the counter: another entry there
    // fails, other entries do not matter.
    let mut other = list;
    other[2] = 0x77;
    assert!(!p2(other).verify(0, &frame, 8));
    let mut other = list;
    other[3] = 0x77;
    assert!(p2(other).verify(0, &frame, 8));
    // The same computation by hand: 8H2F over bytes 1..8, then the data ID
    // byte, final XOR 0xFF.
    let mut bytes = frame[1..].to_vec();
    bytes.push(list[2]);
    assert_eq!(crc8(CRC8_H2F_POLY, 0xFF, &bytes) ^ 0xFF, 0xBC);
    // A J1850 polynomial would give another CRC.
    assert_ne!(crc8(CRC8_SAE_J1850_POLY, 0xFF, &bytes) ^ 0xFF, 0xBC);
}

/// opendbc's `honda_checksum`, transcribed as written there (address
/// nibbles, data nibbles with the last byte's low nibble dropped).
fn honda_reference(address: u32, d: &[u8]) -> u8 {
    let mut s: i32 = 0;
    let extended = address > 0x7FF;
    let mut a = address;
    while a != 0 {
        s += (a & 0xF) as i32;
        a >>= 4;
    }
    for (i, &b) in d.iter().enumerate() {
        let x = if i == d.len() - 1 { b >> 4 } else { b };
        s += (x & 0xF) as i32 + (x >> 4) as i32;
    }
    s = 8 - s;
    if extended {
        s += 3;
    }
    (s & 0xF) as u8
}

/// panda's `hyundai_compute_checksum` (nibble-sum branch), transcribed
/// for EMS16 (0x260) and SCC12 (0x421).
fn hyundai_nibble_reference(addr: u32, d: &[u8; 8]) -> u8 {
    let mut chksum: u32 = 0;
    for (i, &byte) in d.iter().enumerate() {
        let mut b = byte;
        if (addr == 0x260 || addr == 0x421) && i == 7 {
            b &= if addr == 0x421 { 0x0F } else { 0xF0 };
        }
        chksum += (b % 16) as u32 + (b / 16) as u32;
    }
    ((16 - (chksum % 16)) % 16) as u8
}

/// crcmod's non-reflected CRC-8 as openpilot's `hyundai_checksum` calls
/// it: `xorOut ^ crc8(data, xorOut ^ initCrc)`.
fn hyundai_crc8_reference(data: &[u8]) -> u8 {
    let (init_crc, xor_out) = (0xFDu8, 0xDFu8);
    let mut crc = xor_out ^ init_crc;
    for &b in data {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x1D
            } else {
                crc << 1
            };
        }
    }
    xor_out ^ crc
}

proptest! {
    #[test]
    fn honda_checksum_is_opendbcs(
        id in prop_oneof![0u32..0x800, 0x800u32..0x2000_0000],
        len in 1u8..=8,
        data in any::<[u8; 8]>(),
    ) {
        // The checksum in the low nibble of the last byte, as in every
        // Honda DBC (`CHECKSUM : (8*len-5)|4@0+`).
        let mut d = data;
        for b in d.iter_mut().skip(len as usize) {
            *b = 0;
        }
        let spec = cs(be(8 * len - 5, 4, false), ChecksumKind::Honda);
        prop_assert_eq!(spec.compute(id, &d, len), honda_reference(id, &d[..len as usize]));
    }

    #[test]
    fn hyundai_nibble_checksum_is_pandas(data in any::<[u8; 8]>()) {
        // EMS16: `Checksum : 56|4@1+`; SCC12: `CR_VSM_ChkSum : 60|4@1+`.
        let ems16 = cs(le(56, 4, false), ChecksumKind::HyundaiNibble);
        prop_assert_eq!(ems16.compute(0x260, &data, 8), hyundai_nibble_reference(0x260, &data));
        let scc12 = cs(le(60, 4, false), ChecksumKind::HyundaiNibble);
        prop_assert_eq!(scc12.compute(0x421, &data, 8), hyundai_nibble_reference(0x421, &data));
        let mut fixed = data;
        scc12.apply(0x421, &mut fixed, 8);
        prop_assert!(scc12.verify(0x421, &fixed, 8));
    }

    #[test]
    fn hyundai_crc8_is_openpilots(data in any::<[u8; 8]>()) {
        // LKAS11: `CF_Lkas_Chksum : 48|8@1+` (byte 6); openpilot computes
        // the CRC of bytes 0..6 and 7.
        let lkas11 = cs(le(48, 8, false), ChecksumKind::HyundaiCrc8);
        let mut rest = data[..6].to_vec();
        rest.push(data[7]);
        prop_assert_eq!(lkas11.compute(0x340, &data, 8), hyundai_crc8_reference(&rest));
    }
}

#[test]
fn honda_and_hyundai_by_hand() {
    // Honda, id 0x1FA (nibbles 1 + 15 + 10 = 26), data 00 00 00 00 00 00 00
    // 30 (the last byte's high nibble 3): 8 - 29 = -21 = 11 (mod 16).
    let honda = cs(be(59, 4, false), ChecksumKind::Honda);
    let mut d = [0, 0, 0, 0, 0, 0, 0, 0x30];
    assert_eq!(honda.compute(0x1FA, &d, 8), 11);
    // The same frame on an extended id of the same nibbles: 3 more.
    assert_eq!(honda.compute(0x1_01FA, &d, 8), (11 + 3 - 1) & 0xF);
    honda.apply(0x1FA, &mut d, 8);
    assert_eq!(d[7], 0x3B);
    // Hyundai SCC12 (0x421), bytes 12 34 00 00 00 00 00 05 (the alive
    // counter 5 in the low nibble of byte 7): nibbles 1+2+3+4+5 = 15, so
    // the checksum is 1, stored in the high nibble of byte 7.
    let scc12 = cs(le(60, 4, false), ChecksumKind::HyundaiNibble);
    let mut d = [0x12, 0x34, 0, 0, 0, 0, 0, 0x05];
    scc12.apply(0x421, &mut d, 8);
    assert_eq!(d[7], 0x15);
    assert!(scc12.verify(0x421, &d, 8));
    // An empty message's Hyundai CRC is crcmod's `initCrc`, 0xFD.
    assert_eq!(hyundai_crc8_reference(&[]), 0xFD);
    let lkas = cs(le(0, 8, false), ChecksumKind::HyundaiCrc8);
    assert_eq!(lkas.compute(0x340, &[0; 8], 1), 0xFD);
}

#[test]
fn tesla_checksum_by_hand() {
    // opendbc's `tesla_checksum`: (id & 0xFF) + (id >> 8 & 0xFF) + every
    // byte except the checksum byte. DAS_steeringControl (0x488, 4 bytes,
    // `DAS_steeringControlChecksum : 31|8@0+`, byte 3): 0x88 + 0x04 + 0x12 +
    // 0x34 + 0x56 = 0x128 -> 0x28.
    let tesla = cs(be(31, 8, false), ChecksumKind::Tesla);
    let mut d = [0x12, 0x34, 0x56, 0xEE, 0, 0, 0, 0];
    assert_eq!(tesla.compute(0x488, &d, 4), 0x28);
    tesla.apply(0x488, &mut d, 4);
    assert_eq!(d[3], 0x28);
    // The undocumented trick it replaces: `sum` with init = the id bytes.
    let sum = ChecksumSpec {
        layout: be(31, 8, false),
        kind: ChecksumKind::Sum,
        init: 0x88 + 0x04,
    };
    assert_eq!(sum.compute(0x488, &d, 4), 0x28);
    assert!(tesla.verify(0x488, &d, 4));
    d[0] ^= 1;
    assert!(!tesla.verify(0x488, &d, 4));
}

#[test]
fn whole_byte_kinds_need_a_whole_byte_field() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let base = BindingSpec::from_bytes(&binding).unwrap();
    for kind in [ChecksumKind::HyundaiCrc8, ChecksumKind::Tesla] {
        let mut spec = base.clone();
        spec.messages[0].checksum = Some(cs(be(63, 8, false), kind));
        assert!(spec.validate(&table).is_ok());
        spec.messages[0].checksum = Some(cs(be(62, 8, false), kind));
        assert_eq!(spec.validate(&table), Err(BindingError::BadLayout));
        spec.messages[0].checksum = Some(cs(be(63, 4, false), kind));
        assert_eq!(spec.validate(&table), Err(BindingError::BadLayout));
    }
    // A profile 2 counter must fit the message.
    let mut spec = base.clone();
    spec.messages[0].len = 2;
    spec.signals.clear();
    spec.messages[0].checksum = Some(cs(
        le(0, 8, false),
        ChecksumKind::E2eP2 {
            data_ids: [0; 16],
            counter: le(16, 4, false),
        },
    ));
    assert_eq!(spec.validate_for(1, 3), Err(BindingError::BadLayout));
}

/// The example gateway with a 4-bit alive counter checked on SPEED (in
/// byte 4, bits 3..0: Motorola start 35; the speed is in bytes 5 and 6).
fn counter_gateway<'t>(table: &'t Table<'t>, binding: &'t [u8], max_gap: u8) -> Gateway<'t, 't> {
    let mut spec = BindingSpec::from_bytes(binding).unwrap();
    spec.messages[0].counter = Some(CounterSpec {
        layout: be(35, 4, false),
        mode: CounterMode::Check { max_gap },
    });
    Gateway::with_binding(table, spec).unwrap()
}

/// A SPEED frame of 10 km/h with alive counter `n` and the right checksum.
fn speed_counted(n: u8) -> Frame {
    let mut d = [0u8; 8];
    be(47, 16, false).insert(&mut d, 1000);
    be(35, 4, false).insert(&mut d, n as u64);
    TOYOTA.apply(0xB4, &mut d, 8);
    Frame::new(0xB4, false, &d).unwrap()
}

fn accepted(out: &Output) -> bool {
    match out.event {
        Event::Observation { accepted, .. } => accepted,
        other => panic!("expected an observation, got {other:?}"),
    }
}

/// Feeds counters `seq` and returns which frames were accepted.
fn run_counters(gw: &mut Gateway<'_, '_>, seq: &[u8]) -> Vec<bool> {
    seq.iter()
        .enumerate()
        .map(|(i, &n)| accepted(&gw.process(&speed_counted(n), i as u64 * 10_000)))
        .collect()
}

#[test]
fn counter_check_accepts_increments_and_the_wrap() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = counter_gateway(&table, &binding, 1);
    // The first frame after start (any value), then +1 with the wrap.
    let seq = [13, 14, 15, 0, 1, 2];
    assert_eq!(run_counters(&mut gw, &seq), [true; 6]);
    assert_eq!(gw.stats().rejected, 0);
}

#[test]
fn counter_check_allows_the_gap_and_no_more() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    // max_gap 2: one lost frame is fine (3 -> 5, and 15 -> 1 across the
    // wrap), two are not (5 -> 8).
    let mut gw = counter_gateway(&table, &binding, 2);
    let got = run_counters(&mut gw, &[3, 5, 8, 9, 11, 13, 15, 1]);
    assert_eq!(got, [true, true, false, true, true, true, true, true]);
    // max_gap 1: the lost frame rejects the next one; the one after is in
    // sequence again.
    let mut gw = counter_gateway(&table, &binding, 1);
    let got = run_counters(&mut gw, &[3, 5, 6, 7]);
    assert_eq!(got, [true, false, true, true]);
    assert_eq!(gw.stats().rejected, 1);
}

#[test]
fn counter_check_rejects_a_frozen_counter_until_it_moves() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = counter_gateway(&table, &binding, 3);
    let got = run_counters(&mut gw, &[4, 5, 5, 5, 5, 6]);
    assert_eq!(got, [true, true, false, false, false, true]);
    assert_eq!(gw.stats().rejected, 3);
}

#[test]
fn counter_check_rejects_replayed_frames() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = counter_gateway(&table, &binding, 2);
    // 7, 8, then a recorded frame 6 replayed (a step back = +14): rejected;
    // the genuine 9 is 3 past the replayed 6: rejected; 10 is accepted.
    let got = run_counters(&mut gw, &[7, 8, 6, 9, 10, 11]);
    assert_eq!(got, [true, true, false, false, true, true]);
    // A step back by one (8 -> 7) is a step of 15: rejected.
    let mut gw = counter_gateway(&table, &binding, 2);
    assert_eq!(run_counters(&mut gw, &[8, 7]), [true, false]);
}

#[test]
fn a_rejected_counter_keeps_the_old_value_and_age() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = counter_gateway(&table, &binding, 1);
    assert!(accepted(&gw.process(&speed_counted(1), 0)));
    // The frozen frame with another speed (and a right checksum): its
    // value is not taken.
    let mut d = *speed_counted(1).padded();
    be(47, 16, false).insert(&mut d, 6000);
    TOYOTA.apply(0xB4, &mut d, 8);
    let frozen = Frame::new(0xB4, false, &d).unwrap();
    let out = gw.process(&frozen, 10_000);
    assert!(!accepted(&out));
    // The frame is forwarded unchanged all the same (the gateway only
    // decides what it observes).
    assert_eq!(out.frame, Some(frozen));
    assert_eq!(gw.signal_value(0), Some(1000));
    // A corrupted frame does not move the reference: 2 after it is still
    // the next frame.
    let mut bad = *speed_counted(5).padded();
    bad[7] ^= 0xFF;
    assert!(!accepted(
        &gw.process(&Frame::new(0xB4, false, &bad).unwrap(), 20_000)
    ));
    assert!(accepted(&gw.process(&speed_counted(2), 30_000)));
    assert_eq!(gw.stats().rejected, 2);
}

#[test]
fn a_frozen_sensor_goes_stale_and_the_shield_out_of_model() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = counter_gateway(&table, &binding, 1);
    // Fresh: counters advance every 10 ms.
    for i in 0..5u8 {
        gw.process(&speed_counted(i), i as u64 * 10_000);
    }
    let c = command(&gw.process(&cmd_frame(0), 45_000));
    assert!(c.fresh);
    assert_eq!(c.verdict, Verdict::Safe);
    // Then the sender freezes at counter 4 and keeps transmitting with a
    // right checksum. Within the 100 ms timeout the shield still decides
    // on the last good value; past it the signal is stale.
    for k in 1..=20u64 {
        let out = gw.process(&speed_counted(4), 40_000 + k * 10_000);
        assert!(!accepted(&out));
    }
    let c = command(&gw.process(&cmd_frame(0), 100_000));
    assert!(c.fresh, "still within the timeout of the last good frame");
    let c = command(&gw.process(&cmd_frame(0), 250_000));
    assert!(!c.fresh);
    assert_eq!(c.state, NO_STATE);
    assert_eq!(c.verdict, Verdict::OutOfModel);
    assert_eq!(gw.stats().rejected, 20);
}

#[test]
fn counter_checks_are_validated() {
    let (bytes, binding) = example();
    let table = Table::from_bytes(&bytes).unwrap();
    let base = BindingSpec::from_bytes(&binding).unwrap();
    for (len, max_gap, ok) in [
        (4, 0, false),
        (4, 1, true),
        (4, 15, true),
        (4, 16, false),
        (1, 1, true),
        (1, 2, false),
        (8, 255, true),
        (9, 1, false),
    ] {
        let mut spec = base.clone();
        spec.messages[0].counter = Some(CounterSpec {
            layout: le(0, len, false),
            mode: CounterMode::Check { max_gap },
        });
        let want = if ok {
            Ok(())
        } else {
            Err(BindingError::BadProtection)
        };
        assert_eq!(spec.validate(&table), want, "len {len} max_gap {max_gap}");
    }
}

#[test]
fn an_old_binding_version_is_refused_by_name() {
    let (_, binding) = example();
    let mut old = binding.clone();
    old[0] = 2;
    let err = BindingSpec::from_bytes(&old).unwrap_err();
    assert_eq!(err, BindingError::UnsupportedVersion(2));
    let text = std::format!("{err}");
    assert!(
        text.contains("reads version 4") && text.contains("the section is version 2"),
        "{text}"
    );
    // Even when the rest of the bytes would not decode.
    assert_eq!(
        BindingSpec::from_bytes(&[2, 0xFF]),
        Err(BindingError::UnsupportedVersion(2))
    );
}
