//! Binding files: compilation of real Toyota bindings and diagnostics on
//! bad input.

use std::path::{Path, PathBuf};

use host_compiler::binding::{self, BindingFileError, BindingTarget};
use shield_core::binding::{BindingSpec, ChecksumKind, Frame, Gateway, Source};
use shield_core::Table;

fn dbc_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/dbc"
    ));
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("SKIP: {} is missing", dir.display());
        None
    }
}

/// The binding of `shield_core::binding::example()`, written as a file.
const SPEED_BINDING: &str = r#"
version = 1
dbc = "toyota_2017.dbc"

[[message]]
name = "SPEED"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

[[message]]
name = "ACC_CONTROL"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }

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
send = { brake = -1.5, coast = 0.0, accel = 1.0 }
"#;

/// Actions brake, coast, accel; the encoder's one variable `speed` in 0..=2.
fn target3() -> BindingTarget {
    BindingTarget {
        action_names: vec!["brake".into(), "coast".into(), "accel".into()],
        variables: vec![("speed".into(), 0, 2)],
        ..Default::default()
    }
}

/// The values the gateway computes for `signals` (first `n` variables).
fn values_of(spec: &BindingSpec<'_>, signals: &[i64]) -> Vec<i32> {
    let mut raw = [0i64; shield_core::binding::MAX_SIGNALS];
    raw[..signals.len()].copy_from_slice(signals);
    let mut values = [0i32; shield_core::binding::MAX_VARIABLES];
    shield_core::binding::variable_values(spec, &raw, &mut values);
    values[..spec.variables.len()].to_vec()
}

fn compile(text: &str, target: &BindingTarget, dir: &Path) -> Result<Vec<u8>, BindingFileError> {
    binding::parse("test.toml", text.to_string(), dir)?.compile(target)
}

/// Compiles `text` expecting an error whose message contains `msg` and whose
/// span covers text containing `at`.
fn expect_error(text: &str, target: &BindingTarget, msg: &str, at: Option<&str>) {
    let Some(dir) = dbc_dir() else { return };
    let err = compile(text, target, &dir).expect_err("the binding should be refused");
    let m = err.message();
    assert!(m.contains(msg), "message `{m}` does not contain `{msg}`");
    if let Some(at) = at {
        let span = err.span().unwrap_or_else(|| panic!("no span for `{m}`"));
        assert!(
            text[span.clone()].contains(at),
            "span {:?} = `{}` does not contain `{at}` ({m})",
            span,
            &text[span.clone()]
        );
    }
    // Every diagnostic renders (spans inside the source).
    let rendered = format!("{:?}", miette::Report::new(err));
    assert!(!rendered.is_empty());
}

#[test]
fn the_speed_binding_compiles_to_the_reference_section() {
    let Some(dir) = dbc_dir() else { return };
    let bytes = compile(SPEED_BINDING, &target3(), &dir).unwrap();
    let (_, reference) = shield_core::binding::example();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    let want = BindingSpec::from_bytes(&reference).unwrap();
    assert_eq!(spec, want);
    assert_eq!(bytes, reference);
    assert_eq!(
        spec.messages[0].checksum.unwrap().kind,
        ChecksumKind::Toyota
    );
}

#[test]
fn attach_binding_reencodes_a_table_and_the_gateway_runs_it() {
    let Some(dir) = dbc_dir() else { return };
    let (table_bytes, _) = shield_core::binding::example();
    let bytes = compile(SPEED_BINDING, &target3(), &dir).unwrap();
    let attached = binding::attach_binding(&table_bytes, &bytes).unwrap();
    let table = Table::from_bytes(&attached).unwrap();
    let mut gw = Gateway::new(&table).unwrap();
    // 60 km/h (raw 6000 = 0x1770), checksum 8 + 0xB4 + 0x17 + 0x70 = 0x153.
    gw.process(
        &Frame::new(0xB4, false, &[0, 0, 0, 0, 0, 0x17, 0x70, 0x53]).unwrap(),
        0,
    );
    let out = gw.process(
        &Frame::new(835, false, &[0, 0, 0, 0, 0, 0, 0, 0x4E]).unwrap(),
        10,
    );
    assert_eq!(
        out.frame.unwrap().data(),
        &[0xFA, 0x24, 0, 0, 0, 0, 0, 0x6C]
    );
    // A binding for another action set is refused when attaching.
    let other = BindingTarget {
        action_names: vec!["a".into(), "b".into()],
        ..target3()
    };
    let two = compile(
        &SPEED_BINDING
            .replace("brake", "a")
            .replace("coast", "b")
            .replace(", \"accel\"", "")
            .replace("thresholds = [-0.5, 0.5]", "thresholds = [0.0]")
            .replace(", accel = 1.0", "")
            .replace("b = 0.0", "b = 0.5"),
        &other,
        &dir,
    )
    .unwrap();
    assert!(binding::attach_binding(&table_bytes, &two).is_err());
}

#[test]
fn the_binding_variables_are_the_encoders_in_its_order() {
    let Some(dir) = dbc_dir() else { return };
    let two_vars = SPEED_BINDING.replace(
        "[[variable]]\nname = \"speed\"",
        "[[variable]]\nname = \"phase\"\nrange = [0, 1]\nsignal = \"GEAR_PACKET.GEAR\"\nthresholds = [1.0]\n\n[[variable]]\nname = \"speed\"",
    );
    // The file binds (phase, speed); the encoder's order is (speed, phase):
    // the compiled variables follow the encoder.
    let target = BindingTarget {
        variables: vec![("speed".into(), 0, 2), ("phase".into(), 0, 1)],
        ..target3()
    };
    let bytes = compile(&two_vars, &target, &dir).unwrap();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    assert_eq!(
        spec.variables
            .iter()
            .map(|v| (v.lo, v.hi))
            .collect::<Vec<_>>(),
        vec![(0, 2), (0, 1)]
    );
    // SPEED raw 6000 (60 km/h: value 2); the gear signal is read raw.
    let speed = spec.variables[0].source;
    let phase = spec.variables[1].source;
    let (
        Source::Bins {
            signal: s_speed, ..
        },
        Source::Bins {
            signal: s_phase, ..
        },
    ) = (speed, phase)
    else {
        panic!("both variables read bins")
    };
    let mut raw = [0i64; 2];
    raw[s_speed as usize] = 6000;
    raw[s_phase as usize] = 0;
    assert_eq!(values_of(&spec, &raw), vec![2, 0]);
    // An encoder variable the file does not bind: refused, naming it.
    let target = BindingTarget {
        variables: vec![("speed".into(), 0, 2), ("gear".into(), 0, 1)],
        ..target3()
    };
    let err = compile(SPEED_BINDING, &target, &dir).unwrap_err();
    assert!(
        err.message()
            .contains("does not bind the table's variable `gear`"),
        "{}",
        err.message()
    );
    assert!(format!("{:?}", miette::Report::new(err)).contains("speed, gear"));
    // A bound variable the encoder does not have: refused at its name,
    // with the encoder's note (a model without valuations).
    let target = BindingTarget {
        variables: vec![("state".into(), 0, 2)],
        variables_note: Some("the model has no variable valuations".into()),
        ..target3()
    };
    expect_error(
        SPEED_BINDING,
        &target,
        "has no variable `speed`",
        Some("speed"),
    );
    // The encoder's range (the model's reachable values) must lie inside
    // the binding's: speed 0..=3 in the model, bins only for 0..=2.
    let target = BindingTarget {
        variables: vec![("speed".into(), 0, 3)],
        ..target3()
    };
    expect_error(
        SPEED_BINDING,
        &target,
        "spans [0, 3] in the table's state encoder",
        Some("[0, 2]"),
    );
    // A narrower encoder range is fine: value 2 is then no model state.
    let target = BindingTarget {
        variables: vec![("speed".into(), 0, 1)],
        ..target3()
    };
    compile(SPEED_BINDING, &target, &dir).unwrap();
}

#[test]
fn affine_grid_over_radar_tracks() {
    let Some(dir) = dbc_dir() else { return };
    let text = r#"
dbc = "toyota_adas.dbc"

[[message]]
name = "TRACK_A_0"
checksum = { signal = "CHECKSUM", algorithm = "toyota" }
counter = { signal = "COUNTER" }

[[affine]]
name = "grid"
signals = ["TRACK_A_0.LONG_DIST", "TRACK_A_0.LAT_DIST"]
# 10 m cells ahead, 2 m cells sideways centred on the lane.
matrix = [[0.1, 0.0], [0.0, 0.5]]
offset = [0.0, 2.0]
timeout_ms = 50

[[variable]]
name = "x"
range = [0, 9]
affine = { map = "grid", row = 0 }

[[variable]]
name = "y"
range = [0, 3]
affine = { map = "grid", row = 1 }

[command]
signal = { message = 0x343, start = 7, length = 16, byte_order = "motorola", signed = true, factor = 0.001 }
actions = ["brake", "coast", "accel"]
thresholds = [-0.5, 0.5]
send = { brake = -1.5, coast = 0.0, accel = 1.0 }
"#;
    let target = BindingTarget {
        variables: vec![("x".into(), 0, 9), ("y".into(), 0, 3)],
        ..target3()
    };
    let bytes = compile(text, &target, &dir).unwrap();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    assert_eq!(spec.affine.len(), 1);
    assert_eq!(spec.signals.len(), 2);
    assert_eq!(spec.signals[0].timeout_us, 50_000);
    assert!(matches!(
        spec.variables[1].source,
        Source::Affine { map: 0, row: 1 }
    ));
    // LONG_DIST 15|15@0+ (0.01): 37.5 m = raw 3750; LAT_DIST 31|11@0- (0.04): -1.2 m = raw -30.
    for (long, lat, x, y) in [
        (3750, -30, 3, 1),
        (0, 0, 0, 2),
        (30000, 1000, 9, 3),
        (1999, -100, 1, 0),
        (2000, -25, 2, 1),
    ] {
        assert_eq!(
            values_of(&spec, &[long, lat]),
            vec![x, y],
            "long {long} lat {lat}"
        );
    }
}

fn bad(from: &str, to: &str) -> String {
    assert!(
        SPEED_BINDING.contains(from),
        "test bug: `{from}` not in the binding"
    );
    SPEED_BINDING.replacen(from, to, 1)
}

#[test]
fn diagnostics_point_at_the_problem() {
    let t = target3();
    expect_error(
        &bad("[command]", "[command"),
        &t,
        "invalid binding file",
        None,
    );
    expect_error(
        &bad("signal = \"SPEED.SPEED\"", "signal = \"SPEED.SPED\""),
        &t,
        "no signal `SPED`",
        Some("SPEED.SPED"),
    );
    expect_error(
        &bad("signal = \"SPEED.SPEED\"", "signal = \"SPEDO.SPEED\""),
        &t,
        "no message `SPEDO`",
        Some("SPEDO"),
    );
    expect_error(
        &bad("signal = \"SPEED.SPEED\"", "signal = \"SPEED\""),
        &t,
        "MESSAGE.SIGNAL",
        Some("SPEED"),
    );
    expect_error(
        &bad("thresholds = [20.0, 50.0]", "thresholds = [20.0]"),
        &t,
        "2 thresholds are needed, not 1",
        Some("[20.0]"),
    );
    expect_error(
        &bad("thresholds = [20.0, 50.0]", "thresholds = [50.0, 20.0]"),
        &t,
        "strictly increasing",
        Some("[50.0, 20.0]"),
    );
    expect_error(
        &bad("thresholds = [20.0, 50.0]", "thresholds = [20.0, 900.0]"),
        &t,
        "no value of the signal reaches 900",
        Some("900"),
    );
    expect_error(
        &bad("range = [0, 2]", "range = [2, 0]"),
        &t,
        "lo <= hi",
        Some("[2, 0]"),
    );
    expect_error(
        &bad("range = [0, 2]", "range = [0, 3]"),
        &t,
        "3 thresholds are needed",
        Some("[20.0, 50.0]"),
    );
    expect_error(
        &bad("\"brake\", \"coast\"", "\"brak\", \"coast\""),
        &t,
        "no action `brak`",
        Some("brak"),
    );
    expect_error(
        &bad("coast = 0.0, ", ""),
        &t,
        "no value for action `coast`",
        Some("brake = -1.5"),
    );
    expect_error(
        &bad("coast = 0.0", "coast = 0.7"),
        &t,
        "classified as `accel`",
        Some("0.7"),
    );
    expect_error(
        &bad("brake = -1.5", "brake = -40.0"),
        &t,
        "cannot be encoded",
        Some("-40.0"),
    );
    expect_error(
        &bad("algorithm = \"toyota\"", "algorithm = \"crc9\""),
        &t,
        "unknown checksum algorithm",
        Some("crc9"),
    );
    expect_error(
        &bad("timeout_ms = 100", "timeout_ms = 100\ncolour = 1"),
        &t,
        "unknown field `colour`",
        Some("colour"),
    );
    expect_error(
        &bad("version = 1", "version = 2"),
        &t,
        "unsupported binding file version 2",
        Some("2"),
    );
    expect_error(
        &bad("dbc = \"toyota_2017.dbc\"\n", ""),
        &t,
        "needs a DBC file",
        Some("SPEED"),
    );
    // The encoder has no variable of that name.
    let tv = BindingTarget {
        variables: vec![("v".into(), 0, 2)],
        ..target3()
    };
    expect_error(SPEED_BINDING, &tv, "no variable `speed`", Some("speed"));
    // A model value outside the declared range.
    let tv = BindingTarget {
        variables: vec![("speed".into(), 0, 5)],
        ..target3()
    };
    expect_error(
        SPEED_BINDING,
        &tv,
        "spans [0, 5] in the table's state encoder",
        Some("[0, 2]"),
    );
}

#[test]
fn a_missing_dbc_file_is_reported() {
    let Some(_) = dbc_dir() else { return };
    let err = binding::parse(
        "t.toml",
        SPEED_BINDING.to_string(),
        Path::new("/nonexistent"),
    )
    .unwrap_err();
    assert!(err.to_string().contains("toyota_2017.dbc"), "{err}");
    let err = binding::load(Path::new("/nonexistent/b.toml")).unwrap_err();
    assert!(matches!(err, BindingFileError::Io { .. }));
}

#[test]
fn negative_factors_reverse_raw_bins() {
    let text = r#"
[[message]]
id = 0x100
length = 2
checksum = { signal = { start = 8, length = 8, byte_order = "intel" }, algorithm = "xor", init = 0x5A }

[[variable]]
name = "v"
range = [0, 2]
signal = { message = 0x100, start = 0, length = 8, byte_order = "intel", signed = true, factor = -0.5 }
thresholds = [-10.0, 10.0]

[command]
signal = { message = 0x200, start = 0, length = 8, byte_order = "intel", signed = true, factor = -0.5 }
actions = ["accel", "coast", "brake"]
thresholds = [-1.0, 1.0]
send = { brake = 2.0, coast = 0.0, accel = -2.0 }
"#;
    let target = BindingTarget {
        variables: vec![("v".into(), 0, 2)],
        ..target3()
    };
    let bytes = compile(text, &target, Path::new(".")).unwrap();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    assert!(matches!(
        spec.variables[0].source,
        Source::Bins {
            descending: true,
            ..
        }
    ));
    let cs = spec.messages[0].checksum.unwrap();
    assert_eq!((cs.kind, cs.init), (ChecksumKind::Xor, 0x5A));
    // physical = -0.5 * raw: raw 40 → -20 (bin 0), 20 → -10 (bin 1), 0 → 0, -19 → 9.5, -20 → 10 (bin 2).
    for (raw, bin) in [
        (40, 0),
        (21, 0),
        (20, 1),
        (0, 1),
        (-19, 1),
        (-20, 2),
        (-128, 2),
    ] {
        assert_eq!(values_of(&spec, &[raw]), vec![bin], "raw {raw}");
    }
    // The representatives: brake 2.0 → raw -4, accel -2.0 → raw 4.
    let send: Vec<i64> = spec
        .command
        .send
        .chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(send, vec![-4, 0, 4]);
}
