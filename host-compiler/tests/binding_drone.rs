//! MAVLink and DroneCAN bindings end to end (issue #19):
//!
//! * the MAVLink catalogue's fields read frames written by an independent
//!   encoder, the `mavlink` crate (rust-mavlink, common dialect);
//! * the DroneCAN catalogue's fields read payloads serialised by
//!   pydronecan (the reference Python implementation; a visible SKIP
//!   without it);
//! * the example bindings (`examples/drone-gateway`) compile, and
//!   `shieldc simulate` runs them over the example traces: the shield
//!   holds the drone inside the fence, refuses corrupt frames, passes
//!   unknown ones, rewrites commands with valid CRCs, and goes out of model
//!   when the position is stale;
//! * the example traces are the ones this file generates (closed loop: the
//!   drone follows the commands the gateway sends on); regenerate them with
//!   `SHIELDC_BLESS=1 cargo test -p host-compiler --test binding_drone`.

use std::path::{Path, PathBuf};
use std::process::Command;

use host_compiler::binding::catalog::{self, FieldType, Protocol};
use host_compiler::binding::simulate::Buses;
use host_compiler::binding::simulate_drone::{
    simulate_dronecan, simulate_mavlink, ControllerId, DroneCanReport, MavlinkReport,
};
use host_compiler::candump::{self, LogEntry};
use host_compiler::tlog::{self, TlogEntry};
use mavlink::dialects::common::{
    MavAutopilot, MavBatteryChargeState, MavBatteryFault, MavBatteryFunction, MavBatteryMode,
    MavBatteryType, MavFrame, MavMessage, MavModeFlag, MavState, MavType, PositionTargetTypemask,
    ATTITUDE_DATA, BATTERY_STATUS_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, MANUAL_CONTROL_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use shield_core::binding::{
    DroneCanEvent, Event, Forward, Frame, Layout, MavlinkEvent, Side, MAX_MESSAGE_LEN,
};
use shield_core::dronecan::{self, split, CanId};
use shield_core::mavlink::{Messages, Parser};
use shield_core::{Mode, Table, Verdict};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/drone-gateway")
}

/// The example's table with the binding of `transport` attached.
fn example_table(transport: &str) -> Vec<u8> {
    let dir = example_dir();
    let out = std::env::temp_dir().join(format!(
        "shield-drone-{transport}-{}.bin",
        std::process::id()
    ));
    let status = Command::new(env!("CARGO_BIN_EXE_shieldc"))
        .arg("compile")
        .arg(dir.join("shield.toml"))
        .arg("--binding")
        .arg(dir.join(format!("{transport}.binding.toml")))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let bytes = std::fs::read(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    bytes
}

/// The value a layout reads from `payload`: the integer, or the float's
/// value.
fn read(layout: &Layout, payload: &[u8]) -> f64 {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    buf[..payload.len()].copy_from_slice(payload);
    if layout.float {
        let bits = layout.extract(&buf);
        if layout.len == 16 {
            f64::from(dronecan::float16_to_f32(bits as u16))
        } else {
            f64::from(f32::from_bits(bits as u32))
        }
    } else {
        layout.decode(&buf) as f64
    }
}

/// A MAVLink 2 frame from the `mavlink` crate.
fn crate_frame(system_id: u8, component_id: u8, sequence: u8, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    let header = MavHeader {
        system_id: system_id.into(),
        component_id,
        sequence,
    };
    mavlink::write_v2_msg(&mut out, header, msg).unwrap();
    out
}

/// The payload (zero-extended as MAVLink 2 defines) of a frame the shield's
/// parser reads.
fn parsed_payload(frame: &[u8]) -> (u32, Vec<u8>) {
    let mut parser = Parser::new(Messages::COMMON);
    let mut input = frame;
    let f = parser.push(&mut input).unwrap().unwrap();
    let info = f.info().unwrap();
    let mut p = f.payload().to_vec();
    p.resize(usize::from(info.len).max(p.len()), 0);
    (f.message_id(), p)
}

#[test]
fn mavlink_catalogue_fields_read_the_mavlink_crates_frames() {
    let catalogue = catalog::mavlink();
    let mut messages: Vec<(MavMessage, Vec<(&str, f64)>)> = Vec::new();
    let lp = LOCAL_POSITION_NED_DATA {
        time_boot_ms: 123_456,
        x: 1.5,
        y: -2.25,
        z: -10.0,
        vx: 0.5,
        vy: -0.125,
        vz: 3.0,
    };
    messages.push((
        MavMessage::LOCAL_POSITION_NED(lp),
        vec![
            ("time_boot_ms", 123_456.0),
            ("x", 1.5),
            ("y", -2.25),
            ("z", -10.0),
            ("vx", 0.5),
            ("vy", -0.125),
            ("vz", 3.0),
        ],
    ));
    let sp = SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 77,
        x: 1.0,
        y: 2.0,
        z: 3.0,
        vx: 4.0,
        vy: 5.0,
        vz: 6.0,
        afx: 7.0,
        afy: 8.0,
        afz: 9.0,
        yaw: 10.0,
        yaw_rate: 11.0,
        type_mask: PositionTargetTypemask::from_bits_truncate(0x0DC7),
        target_system: 1,
        target_component: 2,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    };
    messages.push((
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp),
        vec![
            ("time_boot_ms", 77.0),
            ("x", 1.0),
            ("y", 2.0),
            ("z", 3.0),
            ("vx", 4.0),
            ("vy", 5.0),
            ("vz", 6.0),
            ("afx", 7.0),
            ("afy", 8.0),
            ("afz", 9.0),
            ("yaw", 10.0),
            ("yaw_rate", 11.0),
            ("type_mask", 3527.0),
            ("target_system", 1.0),
            ("target_component", 2.0),
            (
                "coordinate_frame",
                MavFrame::MAV_FRAME_LOCAL_NED as u8 as f64,
            ),
        ],
    ));
    let gp = GLOBAL_POSITION_INT_DATA {
        time_boot_ms: 9,
        lat: 473_977_418,
        lon: -85_455_938,
        alt: 488_000,
        relative_alt: -1_500,
        vx: -12,
        vy: 34,
        vz: -56,
        hdg: 35_999,
    };
    messages.push((
        MavMessage::GLOBAL_POSITION_INT(gp),
        vec![
            ("time_boot_ms", 9.0),
            ("lat", 473_977_418.0),
            ("lon", -85_455_938.0),
            ("alt", 488_000.0),
            ("relative_alt", -1_500.0),
            ("vx", -12.0),
            ("vy", 34.0),
            ("vz", -56.0),
            ("hdg", 35_999.0),
        ],
    ));
    let mut voltages = [0u16; 10];
    for (i, v) in voltages.iter_mut().enumerate() {
        *v = 3_700 + i as u16;
    }
    let bs = BATTERY_STATUS_DATA {
        current_consumed: -5,
        energy_consumed: 12_345,
        temperature: -300,
        voltages,
        current_battery: -1_234,
        id: 3,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: -1,
        time_remaining: 600,
        charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
        voltages_ext: [11, 12, 13, 14],
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: MavBatteryFault::from_bits_truncate(0),
    };
    let mut expected = vec![
        ("current_consumed", -5.0),
        ("energy_consumed", 12_345.0),
        ("temperature", -300.0),
        ("current_battery", -1_234.0),
        ("id", 3.0),
        (
            "battery_function",
            MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL as u8 as f64,
        ),
        ("type", MavBatteryType::MAV_BATTERY_TYPE_LIPO as u8 as f64),
        ("battery_remaining", -1.0),
        ("time_remaining", 600.0),
        (
            "charge_state",
            MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW as u8 as f64,
        ),
        ("fault_bitmask", 0.0),
    ];
    let names: Vec<String> = (0..10).map(|i| format!("voltages[{i}]")).collect();
    let ext: Vec<String> = (0..4).map(|i| format!("voltages_ext[{i}]")).collect();
    for (i, n) in names.iter().enumerate() {
        expected.push((n.as_str(), 3_700.0 + i as f64));
    }
    for (i, n) in ext.iter().enumerate() {
        expected.push((n.as_str(), 11.0 + i as f64));
    }
    messages.push((MavMessage::BATTERY_STATUS(bs), expected));
    let hb = HEARTBEAT_DATA {
        custom_mode: 0x0102_0304,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::from_bits_truncate(0x81),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    };
    messages.push((
        MavMessage::HEARTBEAT(hb),
        vec![
            ("custom_mode", f64::from(0x0102_0304u32)),
            ("type", MavType::MAV_TYPE_QUADROTOR as u8 as f64),
            ("autopilot", MavAutopilot::MAV_AUTOPILOT_PX4 as u8 as f64),
            ("base_mode", 129.0),
            ("system_status", MavState::MAV_STATE_ACTIVE as u8 as f64),
            ("mavlink_version", 3.0),
        ],
    ));
    let mut checked = 0;
    for (msg, expected) in &messages {
        let frame = crate_frame(1, 1, 0, msg);
        let (id, payload) = parsed_payload(&frame);
        let m = catalogue.iter().find(|m| m.key == id).unwrap();
        for (name, want) in expected {
            let field = m
                .fields
                .iter()
                .find(|f| f.name == *name)
                .unwrap_or_else(|| panic!("{}.{name} not in the catalogue", m.name));
            let layout = field.layout(Protocol::Mavlink).unwrap();
            assert_eq!(read(&layout, &payload), *want, "{}.{name}", m.name);
            checked += 1;
        }
    }
    assert!(checked > 60, "{checked}");
}

/// The pydronecan oracle's lines, or `None` (with a SKIP line).
fn dronecan_oracle(seed: u64, count: u32) -> Option<Vec<serde_json::Value>> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/dronecan_catalog.py");
    match Command::new("python3")
        .args([script, &seed.to_string(), &count.to_string()])
        .output()
    {
        Ok(o) if o.status.success() => Some(
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect(),
        ),
        Ok(o) => {
            println!(
                "SKIP: pydronecan unavailable (pip install dronecan): {}",
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            );
            None
        }
        Err(e) => {
            println!("SKIP: python3 not found ({e}); the DroneCAN catalogue oracle did not run");
            None
        }
    }
}

#[test]
fn dronecan_catalogue_fields_read_pydronecans_payloads() {
    let Some(cases) = dronecan_oracle(19, 200) else {
        return;
    };
    let catalogue = catalog::dronecan();
    let mut checked = 0;
    for case in &cases {
        let name = case["name"].as_str().unwrap();
        let m = catalogue.iter().find(|m| m.name == name).unwrap();
        assert_eq!(u64::from(m.key), case["dtid"].as_u64().unwrap(), "{name}");
        assert_eq!(m.signature, case["signature"].as_u64().unwrap(), "{name}");
        let hex = case["payload"].as_str().unwrap();
        let payload: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        for (field, want) in case["ints"].as_object().unwrap() {
            let f = m.fields.iter().find(|f| &f.name == field).unwrap();
            let layout = f.layout(Protocol::DroneCan).unwrap();
            let want = want.as_i64().unwrap() as f64;
            assert_eq!(read(&layout, &payload), want, "{name}.{field}");
            checked += 1;
        }
        for (field, want) in case["floats"].as_object().unwrap() {
            let f = m.fields.iter().find(|f| &f.name == field).unwrap();
            let layout = f.layout(Protocol::DroneCan).unwrap();
            let want = want.as_f64().unwrap();
            let got = read(&layout, &payload);
            let precision = match f.ty {
                FieldType::Float(16) => 1e-3,
                _ => 1e-6,
            };
            assert!(
                (got - want).abs() <= precision * want.abs().max(1.0),
                "{name}.{field}: {got} vs {want}"
            );
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked}");
}

/// The closed-loop MAVLink example trace: the autopilot (1:1) reports its
/// local position every 100 ms, the companion computer (1:191) always asks
/// for 1 m/s north, and the drone follows what the gateway sends on. Also:
/// heartbeats of both, an ATTITUDE (not in the link's CRC table: passed
/// unchecked), a position frame corrupted on the wire (bad CRC: dropped),
/// and a 500 ms position gap at the end (stale: out of model).
fn mavlink_example_trace(table: &Table<'_>) -> Vec<TlogEntry> {
    let t0: u64 = 1_766_534_400_000_000;
    let mut entries: Vec<TlogEntry> = Vec::new();
    let mut x = 3.0f32;
    let (mut seq_ap, mut seq_cc) = (0u8, 0u8);
    let heartbeat = |ty| {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: ty,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::from_bits_truncate(0x81),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    };
    entries.push(TlogEntry {
        time_us: t0,
        frame: crate_frame(1, 1, seq_ap, &heartbeat(MavType::MAV_TYPE_QUADROTOR)),
    });
    seq_ap += 1;
    entries.push(TlogEntry {
        time_us: t0 + 1_000,
        frame: crate_frame(
            1,
            191,
            seq_cc,
            &heartbeat(MavType::MAV_TYPE_ONBOARD_CONTROLLER),
        ),
    });
    seq_cc += 1;
    for k in 0..77u64 {
        let t = t0 + 100_000 * (k + 1);
        if k < 76 {
            let position = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: (t / 1000) as u32,
                x,
                y: 0.0,
                z: -5.0,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
            });
            let mut frame = crate_frame(1, 1, seq_ap, &position);
            seq_ap = seq_ap.wrapping_add(1);
            if k == 20 {
                // A bit flipped on the wire: the CRC no longer matches.
                frame[14] ^= 0x04;
            }
            entries.push(TlogEntry { time_us: t, frame });
        }
        if k == 40 {
            // The companion tries MANUAL_CONTROL: blocked.
            let manual = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
                x: 1000,
                y: 0,
                z: 500,
                r: 0,
                buttons: 0,
                target: 1,
                ..Default::default()
            });
            entries.push(TlogEntry {
                time_us: t + 3_000,
                frame: crate_frame(1, 191, seq_cc, &manual),
            });
            seq_cc = seq_cc.wrapping_add(1);
        }
        if k == 30 {
            let attitude = MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: (t / 1000) as u32,
                roll: 0.01,
                pitch: -0.02,
                yaw: 1.5,
                rollspeed: 0.0,
                pitchspeed: 0.0,
                yawspeed: 0.0,
            });
            entries.push(TlogEntry {
                time_us: t + 2_000,
                frame: crate_frame(1, 1, seq_ap, &attitude),
            });
            seq_ap = seq_ap.wrapping_add(1);
        }
        // The last setpoint comes 500 ms late: the position is stale.
        let gap = if k == 76 { 500_000 } else { 0 };
        let setpoint =
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: (t / 1000) as u32,
                x: 0.0,
                y: 0.0,
                z: 0.0,
                vx: 1.0,
                vy: 0.0,
                vz: 0.0,
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: 0.0,
                yaw_rate: 0.0,
                type_mask: PositionTargetTypemask::from_bits_truncate(0x0DC7),
                target_system: 1,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            });
        entries.push(TlogEntry {
            time_us: t + 5_000 + gap,
            frame: crate_frame(1, 191, seq_cc, &setpoint),
        });
        seq_cc = seq_cc.wrapping_add(1);
        // The drone flies what reached the autopilot: replay so far.
        let report =
            simulate_mavlink(table, &entries, Mode::Enforce, ControllerId::default()).unwrap();
        let vx = report
            .emitted
            .iter()
            .rev()
            .find_map(|(to, e)| {
                let (id, payload) = parsed_payload(&e.frame);
                (*to == Side::Vehicle && id == 84).then(|| {
                    f32::from_le_bytes([payload[16], payload[17], payload[18], payload[19]])
                })
            })
            .unwrap_or(0.0);
        x += 0.1 * vx;
    }
    entries
}

fn check_or_bless(path: &Path, bytes: &[u8]) {
    if std::env::var_os("SHIELDC_BLESS").is_some() {
        std::fs::write(path, bytes).unwrap();
        return;
    }
    let stored = std::fs::read(path).unwrap_or_default();
    assert!(
        stored == bytes,
        "{} differs from the trace this test generates (regenerate with SHIELDC_BLESS=1)",
        path.display()
    );
}

fn mavlink_report() -> (Vec<u8>, MavlinkReport) {
    let bytes = example_table("mavlink");
    let table = Table::from_bytes(&bytes).unwrap();
    let trace = mavlink_example_trace(&table);
    check_or_bless(&example_dir().join("companion.tlog"), &tlog::format(&trace));
    let report = simulate_mavlink(&table, &trace, Mode::Enforce, ControllerId::default()).unwrap();
    drop(table);
    (bytes, report)
}

#[test]
fn the_mavlink_example_keeps_the_drone_inside_the_fence() {
    let (bytes, report) = mavlink_report();
    let table = Table::from_bytes(&bytes).unwrap();
    let advance = (0..3)
        .find(|&a| table.action_name(a) == Some("advance"))
        .unwrap();
    let mut commands = Vec::new();
    let (mut bad_crc, mut unchecked) = (0, 0);
    for step in &report.steps {
        for ev in &step.events {
            match ev {
                MavlinkEvent::Message {
                    event: Event::Command(c),
                    forward,
                    ..
                } => commands.push((*c, *forward, step.outputs.clone())),
                MavlinkEvent::BadCrc { .. } => bad_crc += 1,
                MavlinkEvent::Unchecked { forwarded, .. } => {
                    assert!(forwarded, "the binding passes unknown messages");
                    unchecked += 1
                }
                _ => {}
            }
        }
    }
    assert_eq!((bad_crc, unchecked), (1, 1));
    let blocked: Vec<_> = report
        .steps
        .iter()
        .filter(|s| {
            s.events
                .iter()
                .any(|e| matches!(e, MavlinkEvent::Blocked { message_id: 69 }))
        })
        .collect();
    assert_eq!(
        blocked.len(),
        1,
        "the companion's MANUAL_CONTROL is blocked"
    );
    assert!(blocked[0].outputs.is_empty());
    assert!(commands.len() >= 70, "{}", commands.len());
    let replaced = commands.iter().filter(|(c, ..)| c.intervened).count();
    assert!(
        replaced >= 10,
        "the companion pushes north all the time: {replaced}"
    );
    for (c, forward, outputs) in &commands {
        assert_eq!(c.proposed, advance, "the companion always asks for advance");
        if c.intervened {
            assert_eq!(*forward, Forward::Rewritten);
            // The rewritten frame is a valid MAVLink frame for the crate,
            // with the replacement's setpoint.
            let (_, msg): (MavHeader, MavMessage) = mavlink::MavlinkReader::new(&outputs[0][..])
                .read_message::<MavMessage>(MavlinkVersion::V2)
                .unwrap();
            let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = msg else {
                panic!("{msg:?}")
            };
            let want = match table.action_name(c.action) {
                Some("retreat") => -1.0,
                Some("hold") => 0.0,
                other => panic!("emitted {other:?}"),
            };
            assert_eq!((d.vx, d.vy, d.type_mask.bits()), (want, 0.0, 0x0DC7));
        }
    }
    // The drone never reached cell 6 (10 m) while the shield had fresh
    // positions: every fresh decision was in a winning state.
    for (c, ..) in &commands {
        if c.fresh {
            assert_eq!(c.verdict, Verdict::Safe);
            assert!(c.values[0] <= 5, "cell {}", c.values[0]);
        }
    }
    // The last command came 500 ms after the last position: stale.
    let (last, ..) = commands.last().unwrap();
    assert!(!last.fresh && last.verdict == Verdict::OutOfModel);
    assert!(last.intervened && table.action_name(last.action) == Some("retreat"));
}

/// The closed-loop DroneCAN example trace: can0 is the autopilot's bus
/// (node 10 sends `esc.RawCommand` for 4 ESCs every 100 ms, asking to
/// climb), can1 the ESCs' and sensors' bus (the GNSS, node 20, sends
/// `gnss.Fix2`, an 8-frame transfer, every 100 ms; the ESCs' node status
/// is unknown to the binding and passes). Once the autopilot sends 8 ESC
/// commands (a 3-frame transfer); one Fix2 has a corrupted frame (bad
/// transfer CRC: not taken); at the end the GNSS is silent for 500 ms
/// (stale: out of model).
fn dronecan_example_trace(table: &Table<'_>) -> Vec<LogEntry> {
    let t0: u64 = 1_766_534_400_000_000;
    let mut entries = Vec::new();
    let mut altitude_mm: i64 = 104_500;
    let fix_sig = 0xCA41_E700_0F37_435F;
    let fix_layout = catalog::dronecan()[2]
        .fields
        .iter()
        .find(|f| f.name == "height_msl_mm")
        .unwrap()
        .layout(Protocol::DroneCan)
        .unwrap();
    let mut tid_fix = 0u8;
    let mut tid_esc = 0u8;
    // The autopilot's NodeStatus first: `can0` is the log's first
    // interface, the controller's bus.
    entries.push(LogEntry {
        time_us: t0,
        interface: "can0".into(),
        frame: Frame::new(
            CanId::message(30, 341, 10).0,
            true,
            &[0, 0, 0, 0, 0, 0, 0, 0xC0],
        )
        .unwrap(),
    });
    for k in 0..60u64 {
        let t = t0 + 100_000 * (k + 1);
        if k < 55 {
            // A Fix2 with the altitude (the other fields zero), 48 bytes
            // up to sub_mode plus an empty covariance and pdop.
            let mut payload = [0u8; 50];
            fix_layout.insert(&mut payload, altitude_mm as u64);
            let mut frames = Vec::new();
            split(&payload, fix_sig, tid_fix, |d| frames.push(d.to_vec())).unwrap();
            tid_fix = (tid_fix + 1) % 32;
            if k == 15 {
                frames[3][2] ^= 0x10;
            }
            for (i, d) in frames.iter().enumerate() {
                entries.push(LogEntry {
                    time_us: t + i as u64 * 200,
                    interface: "can1".into(),
                    frame: Frame::new(CanId::message(16, 1063, 20).0, true, d).unwrap(),
                });
            }
        }
        if k == 35 {
            // The autopilot tries esc.RPMCommand (1031): blocked.
            let d = [0x10, 0x27, 0xC0 | (k as u8 % 32)];
            entries.push(LogEntry {
                time_us: t + 4_000,
                interface: "can0".into(),
                frame: Frame::new(CanId::message(8, 1031, 10).0, true, &d).unwrap(),
            });
        }
        if k % 10 == 0 {
            // uavcan.protocol.NodeStatus of an ESC: not in the binding.
            let d = [k as u8, 0, 0, 0, 0, 0, 0, 0xC0 | (k as u8 % 32)];
            entries.push(LogEntry {
                time_us: t + 3_000,
                interface: "can1".into(),
                frame: Frame::new(CanId::message(30, 341, 31).0, true, &d[..8]).unwrap(),
            });
        }
        let escs = if k == 25 { 8 } else { 4 };
        let cmds = vec![6000i16; escs];
        let mut payload = [0u8; 35];
        let n = dronecan::RawCommand::encode(&cmds, &mut payload).unwrap();
        let mut frames = Vec::new();
        split(
            &payload[..n],
            dronecan::RawCommand::SIGNATURE,
            tid_esc,
            |d| frames.push(d.to_vec()),
        )
        .unwrap();
        tid_esc = (tid_esc + 1) % 32;
        for (i, d) in frames.iter().enumerate() {
            entries.push(LogEntry {
                time_us: t + 5_000 + i as u64 * 200,
                interface: "can0".into(),
                frame: Frame::new(CanId::message(8, 1030, 10).0, true, d).unwrap(),
            });
        }
        // The drone climbs or sinks with what reached the ESCs.
        let report = simulate_dronecan(table, &entries, Mode::Enforce, &Buses::FromLog).unwrap();
        let sent = report
            .emitted
            .iter()
            .rev()
            .find(|e| {
                let tail = dronecan::TailByte(*e.frame.data().last().unwrap_or(&0));
                e.interface == "can1"
                    && CanId(e.frame.id()).source() == 10
                    && tail.start()
                    && tail.end()
            })
            .map(|e| dronecan::RawCommand::decode(&e.frame.data()[..e.frame.data().len() - 1]))
            .and_then(|c| c.first().copied())
            .unwrap_or(4000);
        altitude_mm += (i64::from(sent) - 4000) / 10;
    }
    entries
}

fn dronecan_report() -> (Vec<u8>, DroneCanReport) {
    let bytes = example_table("dronecan");
    let table = Table::from_bytes(&bytes).unwrap();
    let trace = dronecan_example_trace(&table);
    check_or_bless(
        &example_dir().join("dronecan.candump"),
        candump::format(&trace).as_bytes(),
    );
    let buses = Buses::Pair("can0".into(), "can1".into());
    let report = simulate_dronecan(&table, &trace, Mode::Enforce, &buses).unwrap();
    drop(table);
    (bytes, report)
}

#[test]
fn the_dronecan_example_keeps_the_drone_below_the_ceiling() {
    let (bytes, report) = dronecan_report();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut commands = Vec::new();
    let (mut refused, mut unknown, mut held) = (0, 0, 0);
    for step in &report.steps {
        for ev in &step.events {
            match ev {
                DroneCanEvent::Transfer {
                    event: Event::Command(c),
                    forward,
                    ..
                } => commands.push((*c, *forward, step.outputs.clone())),
                DroneCanEvent::Refused { forwarded, .. } => {
                    assert!(forwarded, "observation frames are sent on");
                    refused += 1
                }
                DroneCanEvent::Unknown { forwarded, .. } => {
                    assert!(forwarded);
                    unknown += 1
                }
                DroneCanEvent::Partial { held: true, .. } => held += 1,
                _ => {}
            }
        }
    }
    assert!(refused >= 1, "the corrupted Fix2 is refused");
    let blocked: Vec<_> = report
        .steps
        .iter()
        .filter(|s| {
            s.events.iter().any(|e| {
                matches!(
                    e,
                    DroneCanEvent::Blocked {
                        data_type: 1031,
                        ..
                    }
                )
            })
        })
        .collect();
    assert_eq!(blocked.len(), 1, "the autopilot's RPMCommand is blocked");
    assert!(blocked[0].outputs.is_empty());
    assert_eq!(unknown, 7, "the node status frames pass");
    assert_eq!(held, 2, "the 8-ESC command's first two frames are held");
    assert_eq!(commands.len(), 60);
    let replaced: Vec<_> = commands.iter().filter(|(c, ..)| c.intervened).collect();
    assert!(replaced.len() >= 10, "{}", replaced.len());
    for (c, forward, outputs) in &commands {
        if c.intervened {
            assert_eq!(*forward, Forward::Rewritten);
            // The rewritten transfer reassembles (transfer CRC included for
            // the multi-frame one) into the replacement for every ESC.
            let mut rx = dronecan::Reassembler::<64>::new();
            let mut done = None;
            for f in outputs {
                if let Ok(Some(p)) = rx.push(f.data(), 0, dronecan::RawCommand::SIGNATURE) {
                    done = Some(dronecan::RawCommand::decode(p));
                }
            }
            let cmds = done.expect("a whole transfer");
            let want = match table.action_name(c.action) {
                Some("retreat") => 2000,
                Some("hold") => 4000,
                other => panic!("emitted {other:?}"),
            };
            assert!(cmds.len() >= 4);
            assert!(cmds[..4].iter().all(|&v| v == want), "{cmds:?}");
            // ESCs 5-8 of the 8-ESC command keep the autopilot's value.
            assert!(cmds[4..].iter().all(|&v| v == 6000), "{cmds:?}");
        } else {
            assert_ne!(*forward, Forward::Rewritten);
        }
        if c.fresh {
            assert_eq!(c.verdict, Verdict::Safe);
            assert!(c.values[0] <= 5, "cell {}", c.values[0]);
        }
    }
    let (last, ..) = commands.last().unwrap();
    assert!(!last.fresh && last.verdict == Verdict::OutOfModel);
}

#[test]
fn shieldc_simulate_replays_both_example_traces() {
    // The traces must be current (generated by the tests above).
    let _ = mavlink_report();
    let _ = dronecan_report();
    let dir = example_dir();
    for (transport, trace, expect) in [
        (
            "mavlink",
            "companion.tlog",
            "1 bad CRC, 0 unsupported flags, 1 unchecked",
        ),
        ("dronecan", "dronecan.candump", "command transfers"),
    ] {
        let table =
            std::env::temp_dir().join(format!("shield-sim-{transport}-{}.bin", std::process::id()));
        std::fs::write(&table, example_table(transport)).unwrap();
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_shieldc"));
        cmd.arg("simulate")
            .arg(&table)
            .arg("--trace")
            .arg(dir.join(trace));
        if transport == "dronecan" {
            cmd.args(["--buses", "can0,can1"]);
        }
        let out = cmd.output().unwrap();
        let _ = std::fs::remove_file(&table);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(expect), "{stdout}");
        assert!(stdout.contains("INTERVENED"), "{stdout}");
        assert!(stdout.contains("out of model"), "{stdout}");
    }
}

#[test]
fn drone_binding_errors_name_the_field() {
    let dir = std::env::temp_dir().join(format!("shield-drone-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(example_dir().join("fence.prism"), dir.join("fence.prism")).unwrap();
    std::fs::copy(example_dir().join("shield.toml"), dir.join("shield.toml")).unwrap();
    let base = std::fs::read_to_string(example_dir().join("mavlink.binding.toml")).unwrap();
    for (from, to, want) in [
        (
            "\"LOCAL_POSITION_NED.x\"",
            "\"LOCAL_POSITION_NED.q\"",
            "has no field `q`",
        ),
        (
            "\"LOCAL_POSITION_NED.x\"",
            "\"LOCAL_POS.x\"",
            "no message `LOCAL_POS`",
        ),
        (
            "transport = \"mavlink\"",
            "transport = \"mavlink\"\ndbc = \"x.dbc\"",
            "not a DBC file",
        ),
        (
            "send = { retreat = -1.0, hold = 0.0, advance = 1.0 }",
            "send = { retreat = -1.0, hold = 0.0, advance = 1e39 }",
            "cannot be encoded",
        ),
        (
            "block = [\"MANUAL_CONTROL\"",
            "block = [\"SET_POSITION_TARGET_LOCAL_NED\", \"MANUAL_CONTROL\"",
            "cannot also block it",
        ),
        (
            "block = [\"MANUAL_CONTROL\"",
            "block = [\"MANUAL_CONTROLS\"",
            "no message `MANUAL_CONTROLS` to block",
        ),
    ] {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        std::fs::write(dir.join("b.toml"), text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_shieldc"))
            .arg("compile")
            .arg(dir.join("shield.toml"))
            .arg("--binding")
            .arg(dir.join("b.toml"))
            .arg("-o")
            .arg(dir.join("t.bin"))
            .output()
            .unwrap();
        // Diagnostics wrap at the terminal width: compare words.
        let stderr = String::from_utf8_lossy(&out.stderr)
            .replace('│', " ")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        assert!(!out.status.success(), "{to}");
        assert!(stderr.contains(want), "{to}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
