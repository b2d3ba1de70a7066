//! `shieldc simulate` end to end: a table built with `OwnedBody`, a binding
//! over the Toyota 2017 DBC, a generated candump trace; the CLI's output and
//! emitted log are checked frame by frame against the library gateway and
//! against the binding's semantics.

use std::path::PathBuf;
use std::process::Command;

use host_compiler::binding::simulate::simulate;
use host_compiler::candump::{self, LogEntry};
use shield_core::binding::{ByteOrder, ChecksumKind, ChecksumSpec, Event, Frame, Layout};
use shield_core::{Mode, Table, Verdict};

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
const SPEED: Layout = Layout {
    start: 47,
    len: 16,
    order: ByteOrder::Motorola,
    signed: false,
    offset: 0,
    float: false,
};
const ACCEL: Layout = Layout {
    start: 7,
    len: 16,
    order: ByteOrder::Motorola,
    signed: true,
    offset: 0,
    float: false,
};

fn frame(id: u32, layout: Layout, raw: i64) -> Frame {
    let mut d = [0u8; 8];
    layout.insert(&mut d, raw as u64);
    TOYOTA.apply(id, &mut d, 8);
    Frame::new(id, false, &d).unwrap()
}

/// SPEED every 10 ms ramping 0 → 70 km/h, a command 2 ms after each proposing
/// `accel` (+1.2 m/s^2) or, every fifth, `coast`; an unknown frame; and a
/// 150 ms gap in SPEED at the start to show the fail-safe before signals.
fn trace() -> Vec<LogEntry> {
    let t0 = 1_700_000_000_000_000u64;
    let mut log = Vec::new();
    let push = |log: &mut Vec<LogEntry>, t: u64, f: Frame| {
        log.push(LogEntry {
            time_us: t0 + t,
            interface: "can0".into(),
            frame: f,
        })
    };
    // Commands before any SPEED frame.
    push(&mut log, 0, frame(835, ACCEL, 1200));
    push(
        &mut log,
        5_000,
        Frame::new(0x123, false, &[1, 2, 3]).unwrap(),
    );
    for i in 0..100u64 {
        let t = 10_000 + i * 10_000;
        push(&mut log, t, frame(0xB4, SPEED, (i * 70) as i64)); // 0.7 km/h per step
        let proposal = if i % 5 == 4 { 100 } else { 1200 };
        push(&mut log, t + 2_000, frame(835, ACCEL, proposal));
    }
    log
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shield-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn simulate_matches_the_gateway_and_the_binding_semantics() {
    let (table_bytes, _) = shield_core::binding::example();
    let table_path = tmp("shield.bin");
    std::fs::write(&table_path, &table_bytes).unwrap();
    let log = trace();
    let trace_path = tmp("trace.candump");
    std::fs::write(&trace_path, candump::format(&log)).unwrap();
    let out_path = tmp("emitted.candump");

    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args(["simulate"])
        .arg(&table_path)
        .arg("--trace")
        .arg(&trace_path)
        .arg("--out")
        .arg(&out_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let table = Table::from_bytes(&table_bytes).unwrap();
    let report = simulate(&table, &log, Mode::Enforce).unwrap();
    let emitted = candump::parse("emitted", &std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(
        emitted, report.emitted,
        "the CLI and the library emit the same frames"
    );
    assert_eq!(emitted.len(), log.len(), "every frame is forwarded");

    let lines: Vec<&str> = stdout.lines().filter(|l| l.contains("proposed=")).collect();
    assert_eq!(lines.len(), 101, "one line per command frame");
    assert!(
        lines[0].contains("proposed=accel")
            && lines[0].contains("emitted=brake")
            && lines[0].contains("out-of-model (stale)"),
        "{}",
        lines[0]
    );

    // Check every command against the binding by hand.
    let mut interventions = 0;
    let mut seen_fast = false;
    let mut speed = None::<i64>;
    for step in &report.steps {
        let f = step.input;
        if f.id() == 0xB4 {
            speed = Some(SPEED.decode(f.padded()));
            continue;
        }
        let Event::Command(c) = step.event else {
            continue;
        };
        let o = step.output.unwrap();
        assert!(TOYOTA.verify(835, o.padded(), 8), "emitted checksum");
        let proposed_raw = ACCEL.decode(f.padded());
        let proposed = if proposed_raw < -500 {
            0
        } else if proposed_raw < 500 {
            1
        } else {
            2
        };
        assert_eq!(c.proposed, proposed);
        let want = match speed {
            None => 0, // nothing observed: fail-safe
            Some(v) => {
                seen_fast |= v >= 5000;
                if seen_fast {
                    0
                } else if v >= 2000 {
                    proposed.min(1)
                } else {
                    proposed
                }
            }
        };
        assert_eq!(c.action, want, "at {} speed {:?}", step.time_us, speed);
        if c.intervened {
            interventions += 1;
            let sent = ACCEL.decode(o.padded());
            assert_eq!(sent, [-1500, 0, 1000][c.action as usize]);
        } else {
            assert_eq!(o, f, "kept commands are forwarded bit-identically");
        }
        if seen_fast {
            assert_eq!(c.verdict, Verdict::Violated);
        }
    }
    assert_eq!(report.stats.interventions, interventions);
    assert!(
        stdout.contains(&format!(
            "{interventions} interventions in 101 command frames"
        )),
        "{stdout}"
    );
    assert!(interventions > 30 && interventions < 101);
}

#[test]
fn simulate_with_a_binding_file_and_stale_signals() {
    // The ACC example's DBC (the Toyota SPEED and ACC_CONTROL layouts).
    let dbc = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/acc/acc.dbc"
    ));
    assert!(dbc.is_file(), "{} is missing", dbc.display());
    // A table without a binding section.
    let (with, _) = shield_core::binding::example();
    let t = Table::from_bytes(&with).unwrap();
    let mut body = t.body().clone();
    body.binding = None;
    let bare = shield_core::writer::encode(&body, Default::default()).unwrap();
    let table_path = tmp("bare.bin");
    std::fs::write(&table_path, &bare).unwrap();
    // The binding with a 30 ms timeout: the trace's 10 ms SPEED period is fine,
    // then SPEED stops.
    let binding = format!(
        r#"dbc = "{}"
unknown_frames = "drop"
[[message]]
name = "ACC_CONTROL"
checksum = {{ signal = "CHECKSUM", algorithm = "toyota" }}
[[message]]
name = "SPEED"
checksum = {{ signal = "CHECKSUM", algorithm = "toyota" }}
[[variable]]
name = "speed"
range = [0, 2]
signal = "SPEED.SPEED"
thresholds = [20.0, 50.0]
timeout_ms = 30
[command]
signal = "ACC_CONTROL.ACCEL_CMD"
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = {{ brake = -1.5, coast = 0.0, accel = 1.0 }}
"#,
        dbc.display()
    );
    let binding_path = tmp("b.toml");
    std::fs::write(&binding_path, binding).unwrap();
    let mut log: Vec<LogEntry> = Vec::new();
    for i in 0..10u64 {
        let t = i * 10_000;
        if i < 5 {
            log.push(LogEntry {
                time_us: t,
                interface: "can0".into(),
                frame: frame(0xB4, SPEED, 1000),
            });
        }
        log.push(LogEntry {
            time_us: t + 1_000,
            interface: "can0".into(),
            frame: frame(835, ACCEL, 1200),
        });
    }
    log.push(LogEntry {
        time_us: 200_000,
        interface: "can0".into(),
        frame: Frame::new(0x7DF, false, &[2, 1, 0]).unwrap(),
    });
    let trace_path = tmp("stale.candump");
    std::fs::write(&trace_path, candump::format(&log)).unwrap();
    let out_path = tmp("stale-out.candump");
    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .arg("simulate")
        .arg(&table_path)
        .arg("--binding")
        .arg(&binding_path)
        .arg("--trace")
        .arg(&trace_path)
        .arg("--out")
        .arg(&out_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().filter(|l| l.contains("proposed=")).collect();
    assert_eq!(lines.len(), 10);
    // Last SPEED at 40 ms: fresh until 70 ms, stale from the 71 ms command on.
    for (i, l) in lines.iter().enumerate() {
        if i < 7 {
            assert!(
                l.contains("emitted=accel") && l.contains("kept") && l.contains("verdict=safe"),
                "{i}: {l}"
            );
        } else {
            assert!(
                l.contains("emitted=brake") && l.contains("INTERVENED") && l.contains("(stale)"),
                "{i}: {l}"
            );
        }
    }
    // The unknown frame was dropped.
    let emitted = candump::parse("o", &std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(emitted.len(), log.len() - 1);
    assert!(stdout.contains("1 unknown (dropped)"), "{stdout}");
    // A bad binding is reported with exit code 2.
    std::fs::write(&binding_path, "[command]\nsignal = 3\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .arg("simulate")
        .arg(&table_path)
        .arg("--binding")
        .arg(&binding_path)
        .arg("--trace")
        .arg(&trace_path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // Without any binding the table is refused with a clear message.
    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .arg("simulate")
        .arg(&table_path)
        .arg("--trace")
        .arg(&trace_path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no usable binding"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
