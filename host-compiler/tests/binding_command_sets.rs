//! `[[command.set]]`: an emitted action writes several signals of the
//! command frame (issue #23: a "brake" that lowered the requested
//! acceleration but left the upper limit at +2.52 m/s²). The compiler
//! refuses sets it cannot write exactly or that would undo another field.

mod cli_support;

use std::path::PathBuf;

use cli_support::{compile_acc, text, tmp as tmp_in, words};
use shield_core::binding::{ByteOrder, ChecksumKind, ChecksumSpec, Event, Frame, Gateway, Layout};
use shield_core::Table;

fn tmp(name: &str) -> PathBuf {
    tmp_in("binding_command_sets", name)
}

/// The ACC example's messages; ACC_CONTROL also carries an upper limit
/// `ACCEL_MAX` (factor 0.01) and a 1-bit `BRAKE_REQ`.
const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 36 KINEMATICS: 8 ECU
 SG_ ACCEL_X : 17|10@0+ (0.03589,-18.375) [-18.375|18.34] "m/s^2" ECU

BO_ 180 SPEED: 8 ECU
 SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU

BO_ 742 LEAD_INFO: 8 ECU
 SG_ LEAD_LONG_DIST : 7|13@0+ (0.05,0) [0|300] "m" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU

BO_ 835 ACC_CONTROL: 8 ECU
 SG_ ACCEL_CMD : 7|16@0- (0.001,0) [-20|20] "m/s^2" ECU
 SG_ ACCEL_MAX : 23|16@0- (0.01,0) [-20|20] "m/s^2" ECU
 SG_ BRAKE_REQ : 32|1@1+ (1,0) [0|1] "" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU
"#;

const GOOD: &str = r#"version = 1
dbc = "sets.dbc"

[[message]]
name = "ACC_CONTROL"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[message]]
name = "SPEED"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[message]]
name = "LEAD_INFO"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[variable]]
name = "d"
range = [0, 6]
signal = "LEAD_INFO.LEAD_LONG_DIST"
thresholds = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
timeout_ms = 250

[[variable]]
name = "v"
range = [0, 3]
signal = "SPEED.SPEED"
thresholds = [30.0, 60.0, 90.0]
timeout_ms = 250

[[variable]]
name = "moving"
range = [0, 1]
signal = "KINEMATICS.ACCEL_X"
thresholds = [-0.5]
timeout_ms = 250

[command]
signal = "ACC_CONTROL.ACCEL_CMD"
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = { brake = -3.0, coast = 0.0, accel = 1.0 }

[[command.set]]
signal = "ACC_CONTROL.ACCEL_MAX"
send = { brake = -3.0, coast = 0.0, accel = 1.0 }

[[command.set]]
signal = "ACC_CONTROL.BRAKE_REQ"
send = { brake = 1, coast = 0, accel = 0 }
"#;

fn changed(from: &str, to: &str) -> String {
    assert!(
        GOOD.contains(from),
        "test bug: `{from}` is not in the binding"
    );
    GOOD.replacen(from, to, 1)
}

fn compile(name: &str, binding: &str) -> (std::process::Output, PathBuf) {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("sets.dbc"), DBC).unwrap();
    let path = dir.join("binding.toml");
    std::fs::write(&path, binding).unwrap();
    let out = dir.join("shield.bin");
    (compile_acc(&path.to_string_lossy(), &out), out)
}

fn refused(name: &str, binding: &str, wants: &[&str]) {
    let (o, _) = compile(name, binding);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
    let w = words(&o);
    for want in wants {
        assert!(w.contains(want), "{name}: `{want}` not in: {w}");
    }
}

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
fn an_emitted_action_writes_every_set_signal() {
    let (o, out) = compile("good", &GOOD.replace("brake = 1,", "brake = 1.0,"));
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(out).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    assert_eq!(gw.binding().command.sets.len(), 2);
    // Before any signal was received the fail-safe (brake) goes out. The
    // controller asked for +2 m/s² with a limit of +2.52 and a byte 6 the
    // binding does not know.
    let mut d = [0u8; 8];
    be(7, 16, true).insert(&mut d, 2000);
    be(23, 16, true).insert(&mut d, 252);
    d[6] = 0x77;
    TOYOTA.apply(835, &mut d, 8);
    let sent = gw.process(&Frame::new(835, false, &d).unwrap(), 1_000);
    let Event::Command(c) = sent.event else {
        panic!("{:?}", sent.event)
    };
    assert!(c.intervened);
    let f = *sent.frame.unwrap().padded();
    assert_eq!(be(7, 16, true).decode(&f), -3000, "ACCEL_CMD -3.0");
    assert_eq!(be(23, 16, true).decode(&f), -300, "ACCEL_MAX -3.0");
    let brake_req = Layout {
        start: 32,
        len: 1,
        order: ByteOrder::Intel,
        signed: false,
        offset: 0,
        float: false,
    };
    assert_eq!(brake_req.decode(&f), 1, "BRAKE_REQ");
    assert_eq!(f[6], 0x77, "unshielded bytes keep the controller's value");
    assert!(TOYOTA.verify(835, &f, 8));
}

#[test]
fn sets_must_be_exact_complete_and_in_the_command_frame() {
    refused(
        "inexact",
        &changed(
            "send = { brake = -3.0, coast = 0.0, accel = 1.0 }\n\n[[command.set]]\nsignal = \"ACC_CONTROL.BRAKE_REQ\"",
            "send = { brake = -3.005, coast = 0.0, accel = 1.0 }\n\n[[command.set]]\nsignal = \"ACC_CONTROL.BRAKE_REQ\"",
        ),
        &[
            "send = -3.005 for `brake` is not a value of `ACCEL_MAX`",
            "the nearest are -3.01 and -3.0",
        ],
    );
    refused(
        "missing",
        &changed(
            "send = { brake = 1, coast = 0, accel = 0 }",
            "send = { brake = 1, coast = 0 }",
        ),
        &["`send` of this set has no value for action `accel`"],
    );
    refused(
        "other-message",
        &changed(
            "signal = \"ACC_CONTROL.ACCEL_MAX\"",
            "signal = \"SPEED.SPEED\"",
        ),
        &["a `[[command.set]]` signal must be in the command signal's message"],
    );
    refused(
        "overlap-checksum",
        &changed(
            "signal = \"ACC_CONTROL.BRAKE_REQ\"",
            "signal = { message = 835, start = 56, length = 1, byte_order = \"intel\" }",
        ),
        &["this signal shares bits with the message's checksum"],
    );
    refused(
        "overlap-command",
        &changed(
            "signal = \"ACC_CONTROL.ACCEL_MAX\"",
            "signal = \"ACC_CONTROL.ACCEL_CMD\"",
        ),
        &["this signal shares bits with the command signal"],
    );
    refused(
        "unknown-action",
        &changed(
            "send = { brake = 1, coast = 0, accel = 0 }",
            "send = { brake = 1, coast = 0, accel = 0, jump = 1 }",
        ),
        &["`send` names `jump`, which is not an action of the table"],
    );
}

/// `shieldc fail-safe-record` of `table` into `out`; the record parsed.
fn record_of(table: &std::path::Path, out: &std::path::Path) -> Vec<u8> {
    let o = cli_support::shieldc(&[
        "fail-safe-record",
        &table.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        words(&o).contains("fail-safe action `brake`"),
        "{}",
        text(&o)
    );
    std::fs::read(out).unwrap()
}

#[test]
fn the_fail_safe_record_holds_the_fail_safe_actions_whole_frame() {
    let (o, table) = compile("record", GOOD);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = record_of(&table, &tmp("record").join("failsafe.bin"));
    let r = shield_core::failsafe::FailSafeRecord::parse(&bytes).unwrap();
    assert_eq!((r.num_frames(), r.is_signed()), (1, false));
    // Whatever the controller sent, the record's brake frame goes out.
    let (len, f) = r.replacement(835, &[0x11; 8], 0).unwrap();
    assert_eq!(len, 8);
    assert_eq!(be(7, 16, true).decode(&f), -3000);
    assert_eq!(be(23, 16, true).decode(&f), -300);
    assert_eq!(f[4] & 1, 1, "BRAKE_REQ");
    assert!(TOYOTA.verify(835, &f, 8));
    assert_eq!(r.replacement(180, &[0; 8], 0), None);
}

#[test]
fn a_counted_command_gets_one_payload_per_counter_value() {
    let dir = tmp("counted");
    std::fs::create_dir_all(&dir).unwrap();
    let dbc = DBC.replacen(
        " SG_ BRAKE_REQ : 32|1@1+ (1,0) [0|1] \"\" ECU\n",
        " SG_ BRAKE_REQ : 32|1@1+ (1,0) [0|1] \"\" ECU\n SG_ COUNTER : 51|4@0+ (1,0) [0|15] \"\" ECU\n",
        1,
    );
    assert!(dbc.contains("COUNTER : 51"), "test bug");
    std::fs::write(dir.join("sets.dbc"), dbc).unwrap();
    let binding = GOOD.replacen(
        "name = \"ACC_CONTROL\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }",
        "name = \"ACC_CONTROL\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }\ncounter = { signal = \"COUNTER\", mode = \"keep\" }",
        1,
    );
    let path = dir.join("binding.toml");
    std::fs::write(&path, binding).unwrap();
    let table = dir.join("shield.bin");
    let o = compile_acc(&path.to_string_lossy(), &table);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = record_of(&table, &dir.join("failsafe.bin"));
    let r = shield_core::failsafe::FailSafeRecord::parse(&bytes).unwrap();
    let counter = be(51, 4, false);
    for i in 0..16u64 {
        let mut received = [0u8; 8];
        counter.insert(&mut received, i);
        let (_, f) = r.replacement(835, &received, 0).unwrap();
        // The controller's sequence goes on, with a valid checksum.
        assert_eq!(counter.decode(&f), i as i64);
        assert_eq!(be(7, 16, true).decode(&f), -3000);
        assert!(TOYOTA.verify(835, &f, 8));
    }
}
