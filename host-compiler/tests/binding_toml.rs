//! Binding files: compilation of real Toyota bindings and diagnostics on
//! bad input.

use std::path::{Path, PathBuf};

use host_compiler::binding::{self, BindingFileError, BindingTarget};
use host_compiler::model::Valuations;
use shield_core::binding::{BindingSpec, ChecksumKind, Frame, Gateway, Source, NO_STATE};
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

fn target3() -> BindingTarget {
    BindingTarget {
        action_names: vec!["brake".into(), "coast".into(), "accel".into()],
        num_states: 3,
        ..Default::default()
    }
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
        num_states: 3,
        ..Default::default()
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
fn valuations_build_a_state_map() {
    let Some(dir) = dbc_dir() else { return };
    // Model states 0..4 with variables (phase, speed); abstract state = model state.
    let val = Valuations {
        names: vec!["phase".into(), "speed".into()],
        values: vec![0, 2, 0, 0, 0, 1, 1, 0],
    };
    let target = BindingTarget {
        num_states: 4,
        valuations: Some(val.clone()),
        ..target3()
    };
    // `speed` alone cannot tell states 1 and 3 apart (phase differs).
    let err = compile(SPEED_BINDING, &target, &dir).unwrap_err();
    assert!(
        err.message().contains("cannot tell them apart"),
        "{}",
        err.message()
    );
    assert!(format!("{:?}", miette::Report::new(err)).contains("phase"));
    // A quotient that merges 1 and 3 makes it fine.
    let target = BindingTarget {
        num_states: 3,
        valuations: Some(val),
        abstract_of: Some(vec![2, 0, 1, 0]),
        ..target3()
    };
    let bytes = compile(SPEED_BINDING, &target, &dir).unwrap();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    let map: Vec<u32> = spec
        .state_map
        .chunks(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(map, vec![0, 1, 2]);
    // Bind both variables: 2 * 3 valuations, two of which are no model state.
    let two_vars = SPEED_BINDING.replace(
        "[[variable]]\nname = \"speed\"",
        "[[variable]]\nname = \"phase\"\nrange = [0, 1]\nsignal = \"GEAR_PACKET.GEAR\"\nthresholds = [1.0]\n\n[[variable]]\nname = \"speed\"",
    );
    let target = BindingTarget {
        num_states: 4,
        valuations: Some(Valuations {
            names: vec!["phase".into(), "speed".into()],
            values: vec![0, 2, 0, 0, 0, 1, 1, 0],
        }),
        ..target3()
    };
    let bytes = compile(&two_vars, &target, &dir).unwrap();
    let spec = BindingSpec::from_bytes(&bytes).unwrap();
    let map: Vec<u32> = spec
        .state_map
        .chunks(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(map, vec![1, 2, 0, 3, NO_STATE, NO_STATE]);
}

#[test]
fn affine_grid_over_radar_tracks() {
    let Some(dir) = dbc_dir() else { return };
    let text = r#"
dbc = "toyota_adas.dbc"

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
        num_states: 40,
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
    let mut values = [0i64; shield_core::binding::MAX_SIGNALS];
    let mut digits = [0u32; shield_core::binding::MAX_VARIABLES];
    for (long, lat, x, y) in [
        (3750, -30, 3, 1),
        (0, 0, 0, 2),
        (30000, 1000, 9, 3),
        (1999, -100, 1, 0),
        (2000, -25, 2, 1),
    ] {
        values[0] = long;
        values[1] = lat;
        let idx = shield_core::binding::abstract_index(&spec, &values, &mut digits);
        assert_eq!((digits[0], digits[1]), (x, y), "long {long} lat {lat}");
        assert_eq!(idx, x * 4 + y);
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
    // More valuations than the table has states, without a model to map them.
    let t4 = BindingTarget {
        num_states: 4,
        ..target3()
    };
    expect_error(SPEED_BINDING, &t4, "3 valuations but the table has 4", None);
    // The model does not have the variable.
    let tv = BindingTarget {
        valuations: Some(Valuations {
            names: vec!["v".into()],
            values: vec![0, 1, 2],
        }),
        ..target3()
    };
    expect_error(SPEED_BINDING, &tv, "no variable `speed`", Some("speed"));
    // A model value outside the declared range.
    let tv = BindingTarget {
        valuations: Some(Valuations {
            names: vec!["speed".into()],
            values: vec![0, 1, 5],
        }),
        ..target3()
    };
    expect_error(
        SPEED_BINDING,
        &tv,
        "speed = 5, outside the range",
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
    let bytes = compile(text, &target3(), Path::new(".")).unwrap();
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
    let mut values = [0i64; shield_core::binding::MAX_SIGNALS];
    let mut digits = [0u32; shield_core::binding::MAX_VARIABLES];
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
        values[0] = raw;
        assert_eq!(
            shield_core::binding::abstract_index(&spec, &values, &mut digits),
            bin,
            "raw {raw}"
        );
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
