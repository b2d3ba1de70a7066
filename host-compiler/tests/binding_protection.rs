//! Bindings that would silently drop a message's end-to-end protection (a
//! DBC checksum or counter the binding does not declare) or that send
//! values the command signal cannot carry are refused by `shieldc
//! compile`, with the offending message or value in the diagnostic.
//!
//! The DBC excerpts are written here; the production files of
//! `../shared/data/dbc` (Hyundai, VW) are used when present (else a
//! visible `SKIP:`).

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{compile_acc, repo, text, tmp as tmp_in, words};
use host_compiler::binding::{self, BindingTarget};

fn tmp(name: &str) -> PathBuf {
    tmp_in("binding_protection", name)
}

/// The ACC example's messages, each with one more signal: SPEED and
/// ACC_CONTROL a Toyota checksum, LEAD_INFO a counter, KINEMATICS a signal
/// that only looks like a counter; ACC_CONTROL also a coarse command
/// signal (factor 0.01).
const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 36 KINEMATICS: 8 ECU
 SG_ ACCEL_X : 17|10@0+ (0.03589,-18.375) [-18.375|18.34] "m/s^2" ECU
 SG_ TRIP_COUNTER : 39|8@0+ (1,0) [0|255] "km" ECU

BO_ 180 SPEED: 8 ECU
 SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU

BO_ 742 LEAD_INFO: 8 ECU
 SG_ LEAD_LONG_DIST : 7|13@0+ (0.05,0) [0|300] "m" ECU
 SG_ LEAD_COUNTER : 51|4@0+ (1,0) [0|15] "" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU

BO_ 835 ACC_CONTROL: 8 ECU
 SG_ ACCEL_CMD : 7|16@0- (0.001,0) [-20|20] "m/s^2" ECU
 SG_ ACCEL_REQ : 23|16@0- (0.01,0) [-20|20] "m/s^2" ECU
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" ECU
"#;

/// A binding of the ACC model (variables d, v, moving; actions brake,
/// coast, accel) over [`DBC`] that declares every protection field.
const GOOD: &str = r#"version = 1
dbc = "protection.dbc"

[[message]]
name = "ACC_CONTROL"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[message]]
name = "SPEED"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[message]]
name = "LEAD_INFO"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }
counter = { signal = "LEAD_COUNTER", mode = "keep" }

[[message]]
name = "KINEMATICS"
not_protection = ["TRIP_COUNTER"]   # an odometer, not a message counter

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
"#;

/// `GOOD` with `from` replaced by `to` (which must be there).
fn changed(from: &str, to: &str) -> String {
    assert!(
        GOOD.contains(from),
        "test bug: `{from}` is not in the binding"
    );
    GOOD.replacen(from, to, 1)
}

/// Writes `binding` and the DBC excerpt beside it (as `protection.dbc`)
/// into a directory of its own and runs `shieldc compile` of the ACC
/// example with it.
fn compile(name: &str, binding: &str) -> std::process::Output {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("protection.dbc"), DBC).unwrap();
    let path = dir.join("binding.toml");
    std::fs::write(&path, binding).unwrap();
    compile_acc(&path.to_string_lossy(), &dir.join("shield.bin"))
}

/// `compile` expecting exit code 2 and every one of `wants` in the
/// diagnostic; returns its words.
fn refused(name: &str, binding: &str, wants: &[&str]) -> String {
    let o = compile(name, binding);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
    let w = words(&o);
    for want in wants {
        assert!(w.contains(want), "{name}: `{want}` not in: {w}");
    }
    w
}

#[test]
fn a_binding_declaring_every_protection_field_compiles() {
    let o = compile("good", GOOD);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn an_ignored_checksum_of_the_command_message_is_refused() {
    let w = refused(
        "no-acc-checksum",
        &changed(
            "name = \"ACC_CONTROL\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }",
            "name = \"ACC_CONTROL\"",
        ),
        &[
            "message `ACC_CONTROL` (0x343) has a checksum signal `CHECKSUM` in the DBC, but the \
             binding declares no checksum for it",
            "command frames the gateway rewrites would carry a stale checksum",
            "not_protection = [\"CHECKSUM\"]",
        ],
    );
    // The span is the message's [[message]] entry.
    assert!(w.contains("declared here"), "{w}");
}

#[test]
fn an_ignored_checksum_of_an_observed_message_is_refused_at_its_first_use() {
    // No [[message]] for SPEED at all: the span is the signal reference.
    let text = changed(
        "[[message]]\nname = \"SPEED\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }\n",
        "",
    );
    refused(
        "no-speed-checksum",
        &text,
        &[
            "message `SPEED` (0xb4) has a checksum signal `CHECKSUM` in the DBC",
            "frames with a wrong checksum would be taken as valid signal values",
            "the message is used here",
            "a [[message]] with name = \"SPEED\"",
        ],
    );
    // The same through the library, with the span checked.
    let dir = tmp("lib");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("protection.dbc"), DBC).unwrap();
    let target = BindingTarget {
        action_names: vec!["brake".into(), "coast".into(), "accel".into()],
        variables: vec![
            ("d".into(), 0, 6),
            ("v".into(), 0, 3),
            ("moving".into(), 0, 1),
        ],
        ..Default::default()
    };
    binding::parse("good.toml", GOOD.to_string(), &dir)
        .unwrap()
        .compile(&target)
        .expect("the good binding compiles");
    let err = binding::parse("b.toml", text.clone(), &dir)
        .unwrap()
        .compile(&target)
        .unwrap_err();
    let span = err.span().expect("a span");
    assert_eq!(&text[span], "\"SPEED.SPEED\"", "{}", err.message());
}

#[test]
fn a_checksum_field_that_does_not_cover_the_signal_is_refused() {
    refused(
        "wrong-field",
        &changed(
            "name = \"ACC_CONTROL\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }",
            "name = \"ACC_CONTROL\"\nchecksum = { signal = { start = 55, length = 8, byte_order = \
             \"motorola\" }, algorithm = \"toyota\" }",
        ),
        &["`CHECKSUM` in the DBC, but the binding's checksum field does not cover it"],
    );
}

#[test]
fn an_ignored_counter_is_refused() {
    refused(
        "no-counter",
        &changed(
            "counter = { signal = \"LEAD_COUNTER\", mode = \"keep\" }\n",
            "",
        ),
        &[
            "message `LEAD_INFO` (0x2e6) has a counter signal `LEAD_COUNTER` in the DBC, but the \
             binding declares no counter for it",
            "add `counter = { signal = \"LEAD_COUNTER\", mode = \"keep\" }` (or `mode = \"own\"` \
             for the gateway's own numbering) to its [[message]]",
        ],
    );
}

#[test]
fn the_opt_out_is_needed_and_checked() {
    // Without `not_protection`, the odometer reads as a counter.
    refused(
        "no-opt-out",
        &changed(
            "not_protection = [\"TRIP_COUNTER\"]   # an odometer, not a message counter\n",
            "",
        ),
        &["message `KINEMATICS` (0x24) has a counter signal `TRIP_COUNTER`"],
    );
    // An opt-out of a signal the message does not have.
    refused(
        "opt-out-typo",
        &changed("[\"TRIP_COUNTER\"]", "[\"TRIP_CONTER\"]"),
        &["message `KINEMATICS` has no signal `TRIP_CONTER`"],
    );
    // An opt-out of the declared counter itself.
    refused(
        "opt-out-declared",
        &changed(
            "counter = { signal = \"LEAD_COUNTER\", mode = \"keep\" }",
            "counter = { signal = \"LEAD_COUNTER\", mode = \"keep\" }\nnot_protection = \
             [\"LEAD_COUNTER\"]",
        ),
        &[
            "`LEAD_COUNTER` is declared as this message's checksum or counter and listed in \
           `not_protection`",
        ],
    );
    // The opt-out also stands in for a checksum (here a wrong choice, but
    // the binding's to make, visibly).
    let o = compile(
        "opt-out-checksum",
        &changed(
            "name = \"SPEED\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"toyota\" }",
            "name = \"SPEED\"\nnot_protection = [\"CHECKSUM\"]",
        ),
    );
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn an_inexact_send_value_is_refused_with_the_nearest_values() {
    let coarse = changed(
        "signal = \"ACC_CONTROL.ACCEL_CMD\"",
        "signal = \"ACC_CONTROL.ACCEL_REQ\"",
    );
    // -3.0 and -3.01 are values of the 0.01 signal (up to the rounding
    // of -301 * 0.01 in f64).
    let o = compile("coarse", &coarse);
    assert!(o.status.success(), "{}", text(&o));
    let o = compile(
        "coarse-301",
        &coarse.replace("brake = -3.0", "brake = -3.01"),
    );
    assert!(o.status.success(), "{}", text(&o));
    let w = refused(
        "inexact",
        &coarse.replace("brake = -3.0", "brake = -3.005"),
        &[
            "send = -3.005 for `brake` is not a value of `ACCEL_REQ` (factor 0.01, offset 0.0): \
             the nearest are -3.01 and -3.0",
        ],
    );
    assert!(w.contains("not encodable"), "{w}");
    // With the 0.001 signal, -3.005 is a value; -3.0005 is not.
    let o = compile("fine", &changed("brake = -3.0", "brake = -3.005"));
    assert!(o.status.success(), "{}", text(&o));
    refused(
        "inexact-fine",
        &changed("brake = -3.0", "brake = -3.0005"),
        &["the nearest are -3.001 and -3.0"],
    );
}

#[test]
fn an_out_of_range_send_value_is_refused() {
    refused(
        "out-of-range",
        &changed("brake = -3.0", "brake = -40.0"),
        &[
            "send = -40.0 for `brake` cannot be encoded in `ACCEL_CMD`: its values are -32.768 to \
             32.767 (16-bit signed, factor 0.001, offset 0.0)",
            "out of range",
        ],
    );
}

/// `../shared/data/dbc/FILE`, or `None` after a visible `SKIP:`.
fn shared_dbc(file: &str) -> Option<PathBuf> {
    let path = PathBuf::from(repo(&format!("../shared/data/dbc/{file}")));
    if path.is_file() {
        Some(std::fs::canonicalize(path).unwrap())
    } else {
        println!(
            "SKIP: {} is not present; the production-DBC cases are not checked",
            path.display()
        );
        None
    }
}

/// A binding over `dbc` whose command is `command` and whose variables
/// read inline signals of identifiers that are in neither production file
/// (0x6F0..0x6F2), with `messages` in front.
fn production_binding(dbc: &Path, messages: &str, command: &str) -> String {
    format!(
        r#"dbc = {dbc:?}
{messages}
[[variable]]
name = "d"
range = [0, 6]
signal = {{ message = 0x6F0, start = 0, length = 8, byte_order = "intel" }}
thresholds = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]

[[variable]]
name = "v"
range = [0, 3]
signal = {{ message = 0x6F1, start = 0, length = 8, byte_order = "intel" }}
thresholds = [1.0, 2.0, 3.0]

[[variable]]
name = "moving"
range = [0, 1]
signal = {{ message = 0x6F2, start = 0, length = 8, byte_order = "intel" }}
thresholds = [1.0]

[command]
signal = "{command}"
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = {{ brake = -3.0, coast = 0.0, accel = 1.0 }}
"#,
        dbc = dbc.display().to_string()
    )
}

/// Compiles a production binding (`name` keeps the files apart).
fn compile_production(name: &str, binding: &str) -> std::process::Output {
    let path = tmp(&format!("{name}.toml"));
    std::fs::write(&path, binding).unwrap();
    compile_acc(&path.to_string_lossy(), &tmp(&format!("{name}.bin")))
}

#[test]
fn hyundai_command_messages_need_their_checksum_and_counter() {
    let Some(dbc) = shared_dbc("hyundai_2015_ccan.dbc") else {
        return;
    };
    // SCC12 (0x421), the SCC's acceleration request: CR_VSM_Alive (4 bits)
    // and CR_VSM_ChkSum (4 bits). The checksum is reported first.
    let o = compile_production("scc12", &production_binding(&dbc, "", "SCC12.aReqMax"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains(
            "message `SCC12` (0x421) has a checksum signal `CR_VSM_ChkSum` in the DBC, but the \
             binding declares no checksum for it"
        ),
        "{w}"
    );
    // LKAS11 (0x340), the steering torque request: CF_Lkas_Chksum and
    // CF_Lkas_MsgCount.
    let o = compile_production(
        "lkas11",
        &production_binding(&dbc, "", "LKAS11.CR_Lkas_StrToqReq"),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("message `LKAS11` (0x340) has a checksum signal `CF_Lkas_Chksum`"),
        "{w}"
    );
    // With a checksum declared (the algorithm is beside the point: the
    // binding is refused for its counter), the counter is next.
    let o = compile_production(
        "lkas11-checksum",
        &production_binding(
            &dbc,
            "[[message]]\nname = \"LKAS11\"\nchecksum = { signal = \"CF_Lkas_Chksum\", algorithm = \"sum\" }\n",
            "LKAS11.CR_Lkas_StrToqReq",
        ),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let w = words(&o);
    assert!(
        w.contains("message `LKAS11` (0x340) has a counter signal `CF_Lkas_MsgCount`"),
        "{w}"
    );
}

#[test]
fn a_vw_acc_binding_compiles_once_checksum_and_counter_are_declared() {
    let Some(dbc) = shared_dbc("vw_pq.dbc") else {
        return;
    };
    // ACC_System (0x368): CHECKSUM (byte 0, XOR of the other bytes) and a
    // 4-bit COUNTER; the request ACS_Sollbeschl has factor 0.005, offset
    // -7.22.
    let command = "ACC_System.ACS_Sollbeschl";
    let o = compile_production("vw-none", &production_binding(&dbc, "", command));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        words(&o).contains("message `ACC_System` (0x368) has a checksum signal `CHECKSUM`"),
        "{}",
        text(&o)
    );
    let checksum =
        "[[message]]\nname = \"ACC_System\"\nchecksum = { signal = \"CHECKSUM\", algorithm = \"xor\" }\n";
    let o = compile_production("vw-checksum", &production_binding(&dbc, checksum, command));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        words(&o).contains("message `ACC_System` (0x368) has a counter signal `COUNTER`"),
        "{}",
        text(&o)
    );
    let both = format!("{checksum}counter = {{ signal = \"COUNTER\", mode = \"keep\" }}\n");
    let good = production_binding(&dbc, &both, command);
    let o = compile_production("vw-both", &good);
    assert!(o.status.success(), "{}", text(&o));
    // 1.0 is 1644 * 0.005 - 7.22 = 1.0000000000000009 in f64: a value of
    // the signal; -3.002 is not.
    let o = compile_production(
        "vw-inexact",
        &good.replace("brake = -3.0", "brake = -3.002"),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        words(&o).contains(
            "send = -3.002 for `brake` is not a value of `ACS_Sollbeschl` (factor 0.005, offset \
             -7.22): the nearest are -3.005 and -3.0"
        ),
        "{}",
        text(&o)
    );
}
