//! End-to-end protection from the binding file to the gateway: bindings
//! with the AUTOSAR E2E profile 1 and 2, Hyundai, Tesla (and, on the
//! production DBC files, Hyundai and VW PQ) checksums and alive-counter
//! checks compile with `shieldc compile`, and the compiled table's
//! `shield_core::binding::Gateway` rejects frames with a bad checksum, a
//! frozen counter or a replayed counter, so that a frozen sensor goes stale
//! and the shield `OutOfModel` after its timeout. Bad parameters are
//! refused with a diagnostic that points at them.
//!
//! The frames are built here with the test's own implementations of the
//! checksums (not the gateway's), so a gateway that computed them wrongly
//! would reject the good frames. The production files of
//! `../shared/data/dbc` are used when present (else a visible `SKIP:`).

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{compile_acc, repo, text, tmp as tmp_in};
use host_compiler::binding::{self, BindingTarget};
use shield_core::binding::{
    ByteOrder, ChecksumKind, CounterMode, DataIdMode, Event, Frame, Gateway, Layout, NO_STATE,
};
use shield_core::{Table, Verdict};

fn tmp(name: &str) -> PathBuf {
    tmp_in("binding_e2e", name)
}

/// The ACC example's messages, protected four ways: LEAD_INFO by AUTOSAR
/// profile 1 (CRC byte 0, counter in the low nibble of byte 1), SPEED by
/// profile 2 (the same layout), KINEMATICS by Hyundai's nibble checksum
/// and a 4-bit alive counter in byte 7, ACC_CONTROL by Tesla's checksum in
/// byte 7 and a counter the controller numbers.
const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 36 KINEMATICS: 8 ECU
 SG_ ACCEL_X : 16|10@1+ (0.03589,-18.375) [-18.375|18.34] "m/s^2" ECU
 SG_ ALIVE : 56|4@1+ (1,0) [0|15] "" ECU
 SG_ CHECKSUM : 60|4@1+ (1,0) [0|15] "" ECU

BO_ 180 SPEED: 8 ECU
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" ECU
 SG_ COUNTER : 8|4@1+ (1,0) [0|15] "" ECU
 SG_ SPEED : 16|16@1+ (0.01,0) [0|250] "km/h" ECU

BO_ 742 LEAD_INFO: 8 ECU
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" ECU
 SG_ COUNTER : 8|4@1+ (1,0) [0|15] "" ECU
 SG_ LEAD_LONG_DIST : 16|13@1+ (0.05,0) [0|300] "m" ECU

BO_ 835 ACC_CONTROL: 8 ECU
 SG_ ACCEL_CMD : 7|16@0- (0.001,0) [-20|20] "m/s^2" ECU
 SG_ COUNTER : 51|4@0+ (1,0) [0|15] "" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU
"#;

/// SPEED's data-ID list (one byte per counter value).
const SPEED_IDS: [u8; 16] = [
    0x30, 0x31, 0x32, 0x33, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x3B, 0x3C, 0x3D, 0x3E, 0x3F,
];

/// The ACC model's binding over [`DBC`] with every message protected.
const GOOD: &str = r#"version = 1
dbc = "e2e.dbc"

[[message]]
name = "LEAD_INFO"
checksum = { signal = "CRC", algorithm = "autosar_p1", data_id = 0x123, data_id_mode = "both" }
counter = { signal = "COUNTER", mode = "check", max_gap = 2 }

[[message]]
name = "SPEED"
checksum = { signal = "CRC", algorithm = "autosar_p2", data_id_list = [0x30, 0x31, 0x32, 0x33, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x3B, 0x3C, 0x3D, 0x3E, 0x3F] }
counter = { signal = "COUNTER", mode = "check", max_gap = 1 }

[[message]]
name = "KINEMATICS"
checksum = { signal = "CHECKSUM", algorithm = "hyundai_nibble" }
counter = { signal = "ALIVE", mode = "check", max_gap = 1 }

[[message]]
name = "ACC_CONTROL"
checksum = { signal = "CHECKSUM", algorithm = "tesla" }
counter = { signal = "COUNTER", mode = "keep" }

[[variable]]
name = "d"
range = [0, 6]
signal = "LEAD_INFO.LEAD_LONG_DIST"
thresholds = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
timeout_ms = 100

[[variable]]
name = "v"
range = [0, 3]
signal = "SPEED.SPEED"
thresholds = [30.0, 60.0, 90.0]
timeout_ms = 100

[[variable]]
name = "moving"
range = [0, 1]
signal = "KINEMATICS.ACCEL_X"
thresholds = [-0.5]
timeout_ms = 100

[command]
signal = "ACC_CONTROL.ACCEL_CMD"
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = { brake = -3.0, coast = 0.0, accel = 1.0 }
"#;

// --- The test's own checksums (bit by bit, as the specifications say). ---

/// CRC-8, MSB first, from register `init`, no final XOR.
fn crc8(poly: u8, init: u8, bytes: &[u8]) -> u8 {
    let mut crc = init;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ poly
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// AUTOSAR E2E profile 1, data-ID mode BOTH, CRC in byte 0: CRC-8 0x1D
/// from 0 over the data ID's low and high byte, then bytes 1.. .
fn p1_crc(data_id: u16, d: &[u8; 8]) -> u8 {
    let mut bytes = vec![data_id as u8, (data_id >> 8) as u8];
    bytes.extend_from_slice(&d[1..]);
    crc8(0x1D, 0x00, &bytes)
}

/// AUTOSAR E2E profile 2, CRC in byte 0, counter in the low nibble of
/// byte 1: CRC-8H2F from 0xFF over bytes 1.., then the data ID of the
/// counter, final XOR 0xFF.
fn p2_crc(ids: &[u8; 16], d: &[u8; 8]) -> u8 {
    let mut bytes = d[1..].to_vec();
    bytes.push(ids[(d[1] & 0x0F) as usize]);
    crc8(0x2F, 0xFF, &bytes) ^ 0xFF
}

/// Hyundai's nibble checksum with the checksum in the high nibble of
/// byte 7 (cleared before summing).
fn hyundai_nibble(d: &[u8; 8]) -> u8 {
    let mut c = *d;
    c[7] &= 0x0F;
    let s: u32 = c.iter().map(|b| (b & 0xF) as u32 + (b >> 4) as u32).sum();
    ((16 - s % 16) % 16) as u8
}

/// Tesla's checksum with the checksum in byte 7.
fn tesla(id: u32, d: &[u8; 8]) -> u8 {
    let s: u32 = (id & 0xFF) + ((id >> 8) & 0xFF) + d[..7].iter().map(|&b| b as u32).sum::<u32>();
    s as u8
}

fn le(start: u8, len: u8) -> Layout {
    Layout {
        start,
        len,
        order: ByteOrder::Intel,
        signed: false,
        offset: 0,
        float: false,
    }
}

/// LEAD_INFO with distance `m` metres and counter `n`.
fn lead(m: f64, n: u8) -> Frame {
    let mut d = [0u8; 8];
    le(16, 13).insert(&mut d, (m / 0.05).round() as u64);
    d[1] = n & 0x0F;
    d[0] = p1_crc(0x123, &d);
    Frame::new(742, false, &d).unwrap()
}

/// SPEED with `kmh` and counter `n`.
fn speed(kmh: f64, n: u8) -> Frame {
    let mut d = [0u8; 8];
    le(16, 16).insert(&mut d, (kmh / 0.01).round() as u64);
    d[1] = n & 0x0F;
    d[0] = p2_crc(&SPEED_IDS, &d);
    Frame::new(180, false, &d).unwrap()
}

/// KINEMATICS with ACCEL_X raw `raw` and counter `n`.
fn kinematics(raw: u64, n: u8) -> Frame {
    let mut d = [0u8; 8];
    le(16, 10).insert(&mut d, raw);
    d[7] = n & 0x0F;
    d[7] |= hyundai_nibble(&d) << 4;
    Frame::new(36, false, &d).unwrap()
}

/// ACC_CONTROL proposing `milli` mm/s² with counter `n`.
fn command(milli: i16, n: u8) -> Frame {
    let mut d = [0u8; 8];
    Layout {
        start: 7,
        len: 16,
        order: ByteOrder::Motorola,
        signed: true,
        offset: 0,
        float: false,
    }
    .insert(&mut d, milli as i64 as u64);
    d[6] = n & 0x0F;
    d[7] = tesla(835, &d);
    Frame::new(835, false, &d).unwrap()
}

/// Writes `binding` and [`DBC`] into a directory of their own and compiles
/// the ACC example with it into `shield.bin`; returns the table bytes.
fn compile(name: &str, binding: &str) -> Result<Vec<u8>, String> {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("e2e.dbc"), DBC).unwrap();
    let path = dir.join("binding.toml");
    std::fs::write(&path, binding).unwrap();
    let out = dir.join("shield.bin");
    let o = compile_acc(&path.to_string_lossy(), &out);
    if o.status.success() {
        Ok(std::fs::read(&out).unwrap())
    } else {
        Err(text(&o))
    }
}

fn accepted(gw: &mut Gateway<'_, '_>, f: &Frame, t: u64) -> bool {
    match gw.process(f, t).event {
        Event::Observation { accepted, .. } => accepted,
        other => panic!("expected an observation, got {other:?}"),
    }
}

fn step(gw: &mut Gateway<'_, '_>, f: &Frame, t: u64) -> shield_core::binding::CommandEvent {
    match gw.process(f, t).event {
        Event::Command(c) => c,
        other => panic!("expected a command, got {other:?}"),
    }
}

#[test]
fn the_new_kinds_compile_into_the_binding() {
    let bytes = compile("kinds", GOOD).unwrap_or_else(|e| panic!("{e}"));
    let table = Table::from_bytes(&bytes).unwrap();
    let gw = Gateway::new(&table).unwrap();
    let spec = gw.binding();
    let msg = |key: u32| spec.messages.iter().find(|m| m.key == key).unwrap();
    let counter = le(8, 4);
    assert_eq!(
        msg(742).checksum.unwrap().kind,
        ChecksumKind::E2eP1 {
            data_id: 0x123,
            mode: DataIdMode::Both,
            counter
        }
    );
    assert_eq!(
        msg(742).counter.unwrap().mode,
        CounterMode::Check { max_gap: 2 }
    );
    assert_eq!(
        msg(180).checksum.unwrap().kind,
        ChecksumKind::E2eP2 {
            data_ids: SPEED_IDS,
            counter
        }
    );
    assert_eq!(msg(36).checksum.unwrap().kind, ChecksumKind::HyundaiNibble);
    assert_eq!(msg(36).counter.unwrap().layout, le(56, 4));
    assert_eq!(msg(835).checksum.unwrap().kind, ChecksumKind::Tesla);
    assert_eq!(msg(835).counter.unwrap().mode, CounterMode::Keep);
}

#[test]
fn bad_checksums_frozen_and_replayed_frames_are_rejected_and_end_out_of_model() {
    let bytes = compile("run", GOOD).unwrap_or_else(|e| panic!("{e}"));
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    let ms = 1_000u64;
    // 10 ms periods: far lead (65 m), 45 km/h, not braking (raw 600 is
    // +3.2 m/s²), counters advancing.
    let mut t = 0;
    for n in 0..5u8 {
        t = n as u64 * 10 * ms;
        assert!(accepted(&mut gw, &lead(65.0, n), t));
        assert!(accepted(&mut gw, &speed(45.0, n), t));
        assert!(accepted(&mut gw, &kinematics(600, n), t));
        let c = step(&mut gw, &command(0, n), t + ms);
        assert!(c.fresh);
        assert_eq!(c.values[..3], [6, 1, 1]);
        assert_eq!(c.verdict, Verdict::Safe, "frame {n}");
    }
    assert_eq!(gw.stats().rejected, 0);
    // The command frame's Tesla checksum is verified: one bit off and the
    // proposal is unreadable (the shield's fail-safe goes out).
    let mut bad = command(0, 5);
    let mut d = *bad.padded();
    d[7] ^= 0x01;
    bad = Frame::new(835, false, &d).unwrap();
    let c = step(&mut gw, &bad, t + 2 * ms);
    assert_eq!(c.proposed, 3);
    // A SPEED frame with a bad CRC, a LEAD_INFO with a wrong data ID
    // (another message's CRC), a KINEMATICS with a wrong nibble: rejected.
    let mut d = *speed(45.0, 5).padded();
    d[0] ^= 0x80;
    assert!(!accepted(
        &mut gw,
        &Frame::new(180, false, &d).unwrap(),
        t + 3 * ms
    ));
    let mut d = *lead(65.0, 5).padded();
    d[0] = p1_crc(0x124, &d);
    assert!(!accepted(
        &mut gw,
        &Frame::new(742, false, &d).unwrap(),
        t + 3 * ms
    ));
    let mut d = *kinematics(600, 5).padded();
    d[7] ^= 0x10;
    assert!(!accepted(
        &mut gw,
        &Frame::new(36, false, &d).unwrap(),
        t + 3 * ms
    ));
    assert_eq!(gw.stats().rejected, 4);
    // A replayed SPEED frame (counter 2, recorded earlier, right CRC) is
    // rejected, and so is the genuine frame after it (3 past the replayed
    // one); the next one is accepted again.
    assert!(!accepted(&mut gw, &speed(45.0, 2), t + 4 * ms));
    assert!(!accepted(&mut gw, &speed(45.0, 5), t + 4 * ms));
    assert!(accepted(&mut gw, &speed(45.0, 6), t + 4 * ms));
    // LEAD_INFO tolerates one lost frame (max_gap 2): 4 -> 6.
    assert!(accepted(&mut gw, &lead(65.0, 6), t + 5 * ms));
    // Then SPEED freezes: its sender keeps sending counter 7 with a right
    // CRC, while the others stay fresh.
    let t0 = 60 * ms;
    assert!(accepted(&mut gw, &speed(45.0, 7), t0));
    for k in 1..=30u64 {
        let t = t0 + k * 10 * ms;
        let n = (6 + k) as u8;
        assert!(accepted(&mut gw, &lead(65.0, n), t));
        assert!(accepted(&mut gw, &kinematics(600, (4 + k) as u8), t));
        assert!(!accepted(&mut gw, &speed(45.0, 7), t), "frozen frame {k}");
        let c = step(&mut gw, &command(0, n), t + ms);
        if t + ms <= t0 + 100 * ms {
            // Within the timeout of the last good SPEED frame.
            assert!(c.fresh, "at {k}");
            assert_eq!(c.verdict, Verdict::Safe);
        } else {
            assert!(!c.fresh, "at {k}");
            assert_eq!(c.state, NO_STATE);
            assert_eq!(c.verdict, Verdict::OutOfModel, "at {k}");
            // The fail-safe (brake, -3.0 m/s²) goes out.
            assert_eq!(c.action, 0);
        }
    }
    // A stale signal latches (`on_recovery` is "latch"): the sender
    // recovering does not bring the shield back.
    let t = t0 + 31 * 10 * ms;
    assert!(accepted(&mut gw, &speed(45.0, 8), t));
    assert!(accepted(&mut gw, &lead(65.0, 5), t));
    assert!(accepted(&mut gw, &kinematics(600, 3), t));
    let c = step(&mut gw, &command(0, 5), t + ms);
    assert!(c.fresh);
    assert_eq!(c.verdict, Verdict::OutOfModel);
}

#[test]
fn a_binding_without_counter_checks_takes_frozen_frames() {
    // The contrast: with `mode = "keep"` the frozen SPEED frame keeps the
    // signal fresh (what issue #23 reported).
    let keep = GOOD.replace(
        "counter = { signal = \"COUNTER\", mode = \"check\", max_gap = 1 }",
        "counter = { signal = \"COUNTER\", mode = \"keep\" }",
    );
    assert_ne!(keep, GOOD);
    let bytes = compile("keep", &keep).unwrap_or_else(|e| panic!("{e}"));
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    for k in 0..30u64 {
        let t = k * 10_000;
        let n = k as u8;
        assert!(accepted(&mut gw, &lead(65.0, n), t));
        assert!(accepted(&mut gw, &kinematics(600, n), t));
        assert!(accepted(&mut gw, &speed(45.0, 7), t));
        let c = step(&mut gw, &command(0, n), t + 1_000);
        assert!(c.fresh);
        assert_eq!(c.verdict, Verdict::Safe);
    }
}

/// `GOOD` with `from` replaced by `to` (which must be there).
fn changed(from: &str, to: &str) -> String {
    assert!(
        GOOD.contains(from),
        "test bug: `{from}` is not in the binding"
    );
    GOOD.replacen(from, to, 1)
}

/// Compiles `text` through the library and returns the error's message,
/// help and the source text its span points at.
fn refused(text: &str) -> (String, String) {
    let dir = tmp("lib");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("e2e.dbc"), DBC).unwrap();
    let target = BindingTarget {
        action_names: vec!["brake".into(), "coast".into(), "accel".into()],
        variables: vec![
            ("d".into(), 0, 6),
            ("v".into(), 0, 3),
            ("moving".into(), 0, 1),
        ],
        ..Default::default()
    };
    let err = binding::parse("b.toml", text.to_string(), &dir)
        .unwrap()
        .compile(&target)
        .expect_err("the binding is refused");
    let span = err
        .span()
        .unwrap_or_else(|| panic!("no span: {}", err.message()));
    (err.message().to_string(), text[span].to_string())
}

#[test]
fn bad_parameters_are_refused_where_they_are_written() {
    // Each case: (from, to, part of the message, the text under the span).
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            "data_id = 0x123",
            "data_id = 0x12345",
            "data_id = 74565 does not fit 16 bits",
            "0x12345",
        ),
        (
            "data_id = 0x123, ",
            "",
            "an AUTOSAR profile 1 checksum needs its 16-bit `data_id`",
            "{ signal = \"CRC\", algorithm = \"autosar_p1\", data_id_mode = \"both\" }",
        ),
        (
            "data_id_mode = \"both\"",
            "data_id_mode = \"nibble\"",
            "unknown data_id_mode `nibble`",
            "\"nibble\"",
        ),
        (
            "0x3E, 0x3F]",
            "0x3F]",
            "data_id_list has 15 entries; it needs one per counter value, 16",
            "[0x30,",
        ),
        (
            "0x3E, 0x3F]",
            "0x3E, 0x13F]",
            "319 is not a byte (0 to 255)",
            "0x13F",
        ),
        (
            "algorithm = \"hyundai_nibble\"",
            "algorithm = \"hyundai\"",
            "unknown checksum algorithm `hyundai`",
            "\"hyundai\"",
        ),
        (
            "algorithm = \"hyundai_nibble\"",
            "algorithm = \"hyundai_crc8\"",
            "algorithm `hyundai_crc8` leaves the checksum byte out of its computation, so its \
             field must be one whole data byte",
            "{ signal = \"CHECKSUM\", algorithm = \"hyundai_crc8\" }",
        ),
        (
            "algorithm = \"tesla\"",
            "algorithm = \"tesla\", init = 3",
            "algorithm `tesla` takes no `init`",
            "3",
        ),
        (
            "mode = \"check\", max_gap = 2",
            "mode = \"check\", max_gap = 16",
            "max_gap = 16 is out of range for a 4-bit counter: it must be 1 to 15",
            "16",
        ),
        (
            "mode = \"check\", max_gap = 2",
            "mode = \"check\"",
            "a counter check needs `max_gap`",
            "\"check\"",
        ),
        (
            "mode = \"keep\" }",
            "mode = \"keep\", max_gap = 1 }",
            "`max_gap` only applies to `mode = \"check\"`",
            "1",
        ),
        (
            "mode = \"keep\" }",
            "mode = \"sometimes\" }",
            "unknown counter mode `sometimes`",
            "\"sometimes\"",
        ),
        (
            "counter = { signal = \"COUNTER\", mode = \"check\", max_gap = 1 }\n",
            "not_protection = [\"COUNTER\"]\n",
            "algorithm `autosar_p2` reads the message's alive counter, but the message declares \
             none",
            "",
        ),
    ];
    for &(from, to, want, under) in cases {
        let (message, at) = refused(&changed(from, to));
        assert!(message.contains(want), "`{want}` not in: {message}");
        assert!(
            at.starts_with(under),
            "{want}: the span is `{at}`, not `{under}`"
        );
    }
}

/// `../shared/data/dbc/FILE`, or `None` after a visible `SKIP:`.
fn shared_dbc(file: &str) -> Option<PathBuf> {
    let path = PathBuf::from(repo(&format!("../shared/data/dbc/{file}")));
    if path.is_file() {
        Some(std::fs::canonicalize(path).unwrap())
    } else {
        println!(
            "SKIP: {} is not present; the production-DBC case is not run",
            path.display()
        );
        None
    }
}

/// Compiles a binding over a production DBC (the path is absolute).
fn compile_production(name: &str, binding: &str) -> Vec<u8> {
    let path = tmp(&format!("{name}.toml"));
    std::fs::write(&path, binding).unwrap();
    let out = tmp(&format!("{name}.bin"));
    let o = compile_acc(&path.to_string_lossy(), &out);
    assert!(o.status.success(), "{name}: {}", text(&o));
    std::fs::read(out).unwrap()
}

fn dbc_line(dbc: &Path) -> String {
    format!("dbc = {:?}\n", dbc.display().to_string())
}

#[test]
fn hyundai_2015_c_can_with_nibble_checksums_and_counter_checks() {
    let Some(dbc) = shared_dbc("hyundai_2015_ccan.dbc") else {
        return;
    };
    // SCC11 (0x420, lead distance; 4-bit AliveCounterACC, no checksum),
    // CLU11 (0x4F1, speed; 4-bit CF_Clu_AliveCnt1), EMS16 (0x260, engine
    // torque; nibble Checksum and 2-bit AliveCounter), and the command
    // SCC12.aReqMax (0x421; nibble CR_VSM_ChkSum, CR_VSM_Alive kept).
    let binding = dbc_line(&dbc) + include_str!("data/vehicles/hyundai_2015_ccan.binding.toml");
    let bytes = compile_production("hyundai", &binding);
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    // SCC11: ACC_ObjDist 33|11 (0.1 m) = 65 m, counter 4|4.
    let scc11 = |n: u8| {
        let mut d = [0u8; 8];
        le(33, 11).insert(&mut d, 650);
        le(4, 4).insert(&mut d, n as u64 & 0xF);
        Frame::new(0x420, false, &d).unwrap()
    };
    // CLU11 (4 bytes): CF_Clu_Vanz 8|9 (0.5 km/h) = 45 km/h, counter 28|4.
    let clu11 = |n: u8| {
        let mut d = [0u8; 8];
        le(8, 9).insert(&mut d, 90);
        le(28, 4).insert(&mut d, n as u64 & 0xF);
        Frame::new(0x4F1, false, &d[..4]).unwrap()
    };
    // EMS16: TQI 8|8 (0.390625 %) = 50 %, AliveCounter 60|2, Checksum
    // 56|4 = panda's nibble sum (checksum nibble cleared).
    let ems16 = |n: u8| {
        let mut d = [0u8; 8];
        d[1] = 128;
        le(60, 2).insert(&mut d, n as u64 & 3);
        let s: u32 = d.iter().map(|b| (b & 0xF) as u32 + (b >> 4) as u32).sum();
        le(56, 4).insert(&mut d, ((16 - s % 16) % 16) as u64);
        Frame::new(0x260, false, &d).unwrap()
    };
    // SCC12: aReqMax 24|11 (0.01, -10.23) = 0 m/s², CR_VSM_Alive 56|4,
    // CR_VSM_ChkSum 60|4.
    let scc12 = |n: u8| {
        let mut d = [0u8; 8];
        le(24, 11).insert(&mut d, 1023);
        le(56, 4).insert(&mut d, n as u64 & 0xF);
        let s: u32 = d.iter().map(|b| (b & 0xF) as u32 + (b >> 4) as u32).sum();
        le(60, 4).insert(&mut d, ((16 - s % 16) % 16) as u64);
        Frame::new(0x421, false, &d).unwrap()
    };
    for n in 0..6u8 {
        let t = n as u64 * 10_000;
        assert!(accepted(&mut gw, &scc11(n), t));
        assert!(accepted(&mut gw, &clu11(n), t));
        assert!(accepted(&mut gw, &ems16(n), t));
        let c = step(&mut gw, &scc12(n), t + 1_000);
        assert_eq!(c.values[..3], [6, 1, 1]);
        assert_eq!((c.proposed, c.verdict), (1, Verdict::Safe), "frame {n}");
    }
    // A replayed CLU11 (counter 2) and an EMS16 with a wrong checksum.
    assert!(!accepted(&mut gw, &clu11(2), 55_000));
    let mut d = *ems16(6).padded();
    d[7] ^= 0x01;
    assert!(!accepted(
        &mut gw,
        &Frame::new(0x260, false, &d).unwrap(),
        55_000
    ));
    // The radar freezes (SCC11 counter stuck at 5): stale after 100 ms.
    let mut last = None;
    for k in 0..20u64 {
        let t = 60_000 + k * 10_000;
        let n = 6 + k as u8;
        assert!(!accepted(&mut gw, &scc11(5), t));
        // The genuine CLU11 right after the replayed one is rejected too
        // (it is 4 past the replayed counter); then they are in sequence.
        assert_eq!(accepted(&mut gw, &clu11(n), t), k != 0);
        assert!(accepted(&mut gw, &ems16(n), t));
        last = Some(step(&mut gw, &scc12(n), t + 1_000));
    }
    let c = last.unwrap();
    assert!(!c.fresh);
    assert_eq!(c.verdict, Verdict::OutOfModel);
    assert_eq!(gw.stats().rejected, 23);
}

#[test]
fn vw_pq_with_xor_checksums_and_counter_checks() {
    let Some(dbc) = shared_dbc("vw_pq.dbc") else {
        return;
    };
    // Bremse_1 (0x1A0, wheel speed; 4-bit BR1_Zaehler, no checksum) and the
    // command ACC_System.ACS_Sollbeschl (0x368; XOR CHECKSUM in byte 0 as
    // opendbc's volkswagen_pq_checksum, COUNTER kept). d and moving come
    // from inline signals of identifiers the file does not have.
    let binding = dbc_line(&dbc) + include_str!("data/vehicles/vw_pq.binding.toml");
    let bytes = compile_production("vw", &binding);
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    let inline = |id: u32, v: u8| Frame::new(id, false, &[v, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    // Bremse_1: BR1_Rad_kmh 17|15 (0.01 km/h) = 45 km/h, BR1_Zaehler 56|4.
    let bremse1 = |n: u8| {
        let mut d = [0u8; 8];
        le(17, 15).insert(&mut d, 4500);
        le(56, 4).insert(&mut d, n as u64 & 0xF);
        Frame::new(0x1A0, false, &d).unwrap()
    };
    // ACC_System: ACS_Sollbeschl 24|11 (0.005, -7.22) = 0 m/s² (raw 1444),
    // COUNTER 8|4, CHECKSUM byte 0 = XOR of bytes 1..8.
    let acc = |n: u8| {
        let mut d = [0u8; 8];
        le(24, 11).insert(&mut d, 1444);
        le(8, 4).insert(&mut d, n as u64 & 0xF);
        d[0] = d[1..].iter().fold(0, |x, b| x ^ b);
        Frame::new(0x368, false, &d).unwrap()
    };
    for n in 0..4u8 {
        let t = n as u64 * 10_000;
        accepted(&mut gw, &inline(0x6F0, 7), t);
        accepted(&mut gw, &inline(0x6F2, 2), t);
        assert!(accepted(&mut gw, &bremse1(n), t));
        let c = step(&mut gw, &acc(n), t + 1_000);
        assert_eq!(c.values[..3], [6, 1, 1]);
        assert_eq!((c.proposed, c.verdict), (1, Verdict::Safe), "frame {n}");
    }
    // A wrong XOR makes the proposal unreadable.
    let mut d = *acc(4).padded();
    d[0] ^= 0x40;
    let c = step(&mut gw, &Frame::new(0x368, false, &d).unwrap(), 45_000);
    assert_eq!(c.proposed, 3);
    // The brake ECU freezes at counter 3: stale, out of model.
    let mut last = None;
    for k in 0..20u64 {
        let t = 50_000 + k * 10_000;
        accepted(&mut gw, &inline(0x6F0, 7), t);
        accepted(&mut gw, &inline(0x6F2, 2), t);
        assert!(!accepted(&mut gw, &bremse1(3), t));
        last = Some(step(&mut gw, &acc(5 + k as u8), t + 1_000));
    }
    let c = last.unwrap();
    assert!(!c.fresh);
    assert_eq!(c.verdict, Verdict::OutOfModel);
}
