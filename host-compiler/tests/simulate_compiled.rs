//! `shieldc compile` → binding whose variable feeds the table's own state
//! encoder → `shieldc simulate`, on a PRISM model of a car's speed and the
//! Toyota 2017 DBC.

use std::path::PathBuf;
use std::process::Command;

use host_compiler::binding::simulate::simulate;
use host_compiler::binding::{self, BindingTarget};
use host_compiler::candump::{self, LogEntry};
use shield_core::binding::{ByteOrder, ChecksumKind, ChecksumSpec, Event, Frame, Layout};
use shield_core::{Mode, Table, Verdict};

const MODEL: &str = r#"mdp
module car
  speed : [0..2] init 0;
  [accel] speed<2 -> 0.8:(speed'=speed+1) + 0.2:(speed'=speed);
  [accel] speed=2 -> true;
  [coast] true -> true;
  [brake] speed>0 -> (speed'=speed-1);
  [brake] speed=0 -> true;
endmodule
label "fast" = speed=2;
"#;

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

#[test]
fn a_compiled_table_runs_over_a_trace_through_its_binding() {
    // The ACC example's DBC (the Toyota SPEED and ACC_CONTROL layouts).
    let dbc = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/acc/acc.dbc"
    ));
    assert!(dbc.is_file(), "{} is missing", dbc.display());
    let dir = std::env::temp_dir().join(format!("shield-simc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model_path = dir.join("car.prism");
    std::fs::write(&model_path, MODEL).unwrap();
    let table_path = dir.join("car.bin");
    let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .args([
            "compile",
            "--formula",
            "G !fast",
            "--fail-safe",
            "brake",
            "--model",
        ])
        .arg(&model_path)
        .arg("-o")
        .arg(&table_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "compile: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let binding_path = dir.join("car.toml");
    std::fs::write(
        &binding_path,
        format!(
            r#"dbc = "{}"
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
timeout_ms = 100
[command]
signal = "ACC_CONTROL.ACCEL_CMD"
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = {{ brake = -1.5, coast = 0.0, accel = 1.0 }}
"#,
            dbc.display()
        ),
    )
    .unwrap();
    // The trace: speed ramps 0 → 63 km/h, the controller always accelerates.
    let mut log = Vec::new();
    for i in 0..90u64 {
        let t = 1_700_000_000_000_000 + i * 10_000;
        log.push(LogEntry {
            time_us: t,
            interface: "can0".into(),
            frame: frame(0xB4, SPEED, (i * 70) as i64),
        });
        log.push(LogEntry {
            time_us: t + 1_000,
            interface: "can0".into(),
            frame: frame(835, ACCEL, 1000),
        });
    }
    let trace_path = dir.join("car.candump");
    std::fs::write(&trace_path, candump::format(&log)).unwrap();
    let out_path = dir.join("car-out.candump");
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

    // The same through the library: the table's encoder has the model's
    // variable `speed`, which the binding binds.
    let bytes = std::fs::read(&table_path).unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let target = BindingTarget::from_table(&table);
    assert_eq!(target.variables, vec![("speed".to_string(), 0, 2)]);
    let section = binding::compile_binding(&binding_path, &target).unwrap();
    let attached = binding::attach_binding(&bytes, &section).unwrap();
    let with = Table::from_bytes(&attached).unwrap();
    let report = simulate(&with, &log, Mode::Enforce).unwrap();
    let emitted = candump::parse("o", &std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(emitted, report.emitted);

    let accel = with.action_by_name("accel").unwrap();
    let coast = with.action_by_name("coast").unwrap();
    let brake = with.action_by_name("brake").unwrap();
    let mut fast_seen = false;
    let mut kinds = [0u32; 3];
    for step in &report.steps {
        let Event::Command(c) = step.event else {
            continue;
        };
        let i = ((step.time_us - 1_700_000_000_000_000) / 10_000) as i64;
        let kmh100 = i * 70;
        fast_seen |= kmh100 >= 5000;
        let (want, verdict, k) = if fast_seen {
            (brake, Verdict::Violated, 2)
        } else if kmh100 >= 2000 {
            (coast, Verdict::Safe, 1)
        } else {
            (accel, Verdict::Safe, 0)
        };
        assert_eq!(
            (c.proposed, c.action, c.verdict),
            (accel, want, verdict),
            "at step {i}"
        );
        kinds[k] += 1;
        let o = step.output.unwrap();
        assert!(TOYOTA.verify(835, o.padded(), 8));
        assert_eq!(ACCEL.decode(o.padded()), [1000, 0, -1500][k]);
    }
    assert!(kinds.iter().all(|&n| n > 10), "{kinds:?}");
    assert!(
        stdout.contains(&format!(
            "{} interventions in 90 command frames",
            kinds[1] + kinds[2]
        )),
        "{stdout}"
    );
}
