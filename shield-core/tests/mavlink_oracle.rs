//! `shield_core::mavlink` against an independent implementation: the
//! `mavlink` crate (rust-mavlink 0.21), whose common dialect is generated
//! from `common.xml` (extension fields and signing enabled).
//!
//! For each message the shield knows, with random field values: the
//! crate's MAVLink 2 bytes equal the ones `FrameBuf` builds from the same
//! values at the shield's byte offsets, the `Parser` reads the crate's
//! bytes (MAVLink 2, MAVLink 1, signed) and finds every value at its
//! offset, the crate reads the shield's bytes back as the same message,
//! and a rewritten frame keeps its sender and sequence. The tables
//! (CRC_EXTRA, base and full lengths) and the CRC are checked against the
//! crate's.

use mavlink::dialects::common::{
    MavAutopilot, MavBatteryChargeState, MavBatteryFault, MavBatteryFunction, MavBatteryMode,
    MavBatteryType, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, BATTERY_STATUS_DATA, COMMAND_LONG_DATA, GLOBAL_POSITION_INT_DATA,
    HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MANUAL_CONTROL_DATA, POSITION_TARGET_LOCAL_NED_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message, MessageData, SigningConfig, SigningData};
use proptest::prelude::*;
use shield_core::mavlink::{
    common, Crc, Frame, FrameBuf, Header, MessageInfo, Messages, Parser, TxError, Version,
    MAX_FRAME,
};

/// A field value at a byte offset of a payload.
#[derive(Debug, Clone, Copy, PartialEq)]
enum V {
    U8(u8),
    I8(i8),
    U16(u16),
    I16(i16),
    U32(u32),
    I32(i32),
    F32(f32),
}

/// Deterministic values from a seed (xorshift64*), zero a third of the
/// time so that MAVLink 2 trims trailing zeros.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn raw(&mut self) -> u64 {
        let v = self.next();
        if v.is_multiple_of(3) {
            0
        } else {
            self.next()
        }
    }
    fn u8(&mut self) -> u8 {
        self.raw() as u8
    }
    fn i8(&mut self) -> i8 {
        self.raw() as i8
    }
    fn u16(&mut self) -> u16 {
        self.raw() as u16
    }
    fn i16(&mut self) -> i16 {
        self.raw() as i16
    }
    fn u32(&mut self) -> u32 {
        self.raw() as u32
    }
    fn i32(&mut self) -> i32 {
        self.raw() as i32
    }
    /// Finite (the crate's messages compare with `==`).
    fn f32(&mut self) -> f32 {
        self.raw() as i32 as f32 / 1024.0
    }
    fn pick<T: Copy>(&mut self, from: &[T]) -> T {
        from[(self.next() % from.len() as u64) as usize]
    }
}

/// One message with random values: the crate's form, the shield's table
/// entry, and every field at its byte offset.
fn message(kind: usize, seed: u64) -> (MavMessage, MessageInfo, Vec<(usize, V)>) {
    let mut r = Rng(seed | 1);
    match kind {
        0 => {
            let d = HEARTBEAT_DATA {
                custom_mode: r.u32(),
                mavtype: r.pick(&[
                    MavType::MAV_TYPE_GENERIC,
                    MavType::MAV_TYPE_QUADROTOR,
                    MavType::MAV_TYPE_HEXAROTOR,
                ]),
                autopilot: r.pick(&[
                    MavAutopilot::MAV_AUTOPILOT_GENERIC,
                    MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    MavAutopilot::MAV_AUTOPILOT_PX4,
                ]),
                base_mode: MavModeFlag::from_bits_truncate(r.u8()),
                system_status: r.pick(&[
                    MavState::MAV_STATE_UNINIT,
                    MavState::MAV_STATE_STANDBY,
                    MavState::MAV_STATE_ACTIVE,
                ]),
                mavlink_version: r.u8(),
            };
            let fields = vec![
                (0, V::U32(d.custom_mode)),
                (4, V::U8(d.mavtype as u8)),
                (5, V::U8(d.autopilot as u8)),
                (6, V::U8(d.base_mode.bits())),
                (7, V::U8(d.system_status as u8)),
                (8, V::U8(d.mavlink_version)),
            ];
            (MavMessage::HEARTBEAT(d), common::HEARTBEAT, fields)
        }
        1 => {
            let d = LOCAL_POSITION_NED_DATA {
                time_boot_ms: r.u32(),
                x: r.f32(),
                y: r.f32(),
                z: r.f32(),
                vx: r.f32(),
                vy: r.f32(),
                vz: r.f32(),
            };
            let fields = vec![
                (0, V::U32(d.time_boot_ms)),
                (4, V::F32(d.x)),
                (8, V::F32(d.y)),
                (12, V::F32(d.z)),
                (16, V::F32(d.vx)),
                (20, V::F32(d.vy)),
                (24, V::F32(d.vz)),
            ];
            (
                MavMessage::LOCAL_POSITION_NED(d),
                common::LOCAL_POSITION_NED,
                fields,
            )
        }
        2 => {
            let d = GLOBAL_POSITION_INT_DATA {
                time_boot_ms: r.u32(),
                lat: r.i32(),
                lon: r.i32(),
                alt: r.i32(),
                relative_alt: r.i32(),
                vx: r.i16(),
                vy: r.i16(),
                vz: r.i16(),
                hdg: r.u16(),
            };
            let fields = vec![
                (0, V::U32(d.time_boot_ms)),
                (4, V::I32(d.lat)),
                (8, V::I32(d.lon)),
                (12, V::I32(d.alt)),
                (16, V::I32(d.relative_alt)),
                (20, V::I16(d.vx)),
                (22, V::I16(d.vy)),
                (24, V::I16(d.vz)),
                (26, V::U16(d.hdg)),
            ];
            (
                MavMessage::GLOBAL_POSITION_INT(d),
                common::GLOBAL_POSITION_INT,
                fields,
            )
        }
        3 => {
            let d = MANUAL_CONTROL_DATA {
                x: r.i16(),
                y: r.i16(),
                z: r.i16(),
                r: r.i16(),
                buttons: r.u16(),
                target: r.u8(),
                buttons2: r.u16(),
                enabled_extensions: r.u8(),
                s: r.i16(),
                t: r.i16(),
                aux1: r.i16(),
                aux2: r.i16(),
                aux3: r.i16(),
                aux4: r.i16(),
                aux5: r.i16(),
                aux6: r.i16(),
            };
            let fields = vec![
                (0, V::I16(d.x)),
                (2, V::I16(d.y)),
                (4, V::I16(d.z)),
                (6, V::I16(d.r)),
                (8, V::U16(d.buttons)),
                (10, V::U8(d.target)),
                (11, V::U16(d.buttons2)),
                (13, V::U8(d.enabled_extensions)),
                (14, V::I16(d.s)),
                (16, V::I16(d.t)),
                (18, V::I16(d.aux1)),
                (20, V::I16(d.aux2)),
                (22, V::I16(d.aux3)),
                (24, V::I16(d.aux4)),
                (26, V::I16(d.aux5)),
                (28, V::I16(d.aux6)),
            ];
            (
                MavMessage::MANUAL_CONTROL(d),
                common::MANUAL_CONTROL,
                fields,
            )
        }
        4 => {
            let d = COMMAND_LONG_DATA {
                param1: r.f32(),
                param2: r.f32(),
                param3: r.f32(),
                param4: r.f32(),
                param5: r.f32(),
                param6: r.f32(),
                param7: r.f32(),
                command: r.pick(&[
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    MavCmd::MAV_CMD_NAV_LAND,
                    MavCmd::MAV_CMD_NAV_TAKEOFF,
                    MavCmd::MAV_CMD_DO_SET_MODE,
                ]),
                target_system: r.u8(),
                target_component: r.u8(),
                confirmation: r.u8(),
            };
            let fields = vec![
                (0, V::F32(d.param1)),
                (4, V::F32(d.param2)),
                (8, V::F32(d.param3)),
                (12, V::F32(d.param4)),
                (16, V::F32(d.param5)),
                (20, V::F32(d.param6)),
                (24, V::F32(d.param7)),
                (28, V::U16(d.command as u16)),
                (30, V::U8(d.target_system)),
                (31, V::U8(d.target_component)),
                (32, V::U8(d.confirmation)),
            ];
            (MavMessage::COMMAND_LONG(d), common::COMMAND_LONG, fields)
        }
        5 | 6 => {
            let (time_boot_ms, x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate) = (
                r.u32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
                r.f32(),
            );
            let type_mask = PositionTargetTypemask::from_bits_truncate(r.u16());
            let coordinate_frame = r.pick(&[
                MavFrame::MAV_FRAME_GLOBAL,
                MavFrame::MAV_FRAME_LOCAL_NED,
                MavFrame::MAV_FRAME_BODY_FRD,
            ]);
            let mut fields = vec![(0, V::U32(time_boot_ms))];
            for (k, v) in [x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate]
                .iter()
                .enumerate()
            {
                fields.push((4 + 4 * k, V::F32(*v)));
            }
            fields.push((48, V::U16(type_mask.bits())));
            if kind == 5 {
                let (target_system, target_component) = (r.u8(), r.u8());
                fields.push((50, V::U8(target_system)));
                fields.push((51, V::U8(target_component)));
                fields.push((52, V::U8(coordinate_frame as u8)));
                let d = SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms,
                    x,
                    y,
                    z,
                    vx,
                    vy,
                    vz,
                    afx,
                    afy,
                    afz,
                    yaw,
                    yaw_rate,
                    type_mask,
                    target_system,
                    target_component,
                    coordinate_frame,
                };
                let info = common::SET_POSITION_TARGET_LOCAL_NED;
                (MavMessage::SET_POSITION_TARGET_LOCAL_NED(d), info, fields)
            } else {
                fields.push((50, V::U8(coordinate_frame as u8)));
                let d = POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms,
                    x,
                    y,
                    z,
                    vx,
                    vy,
                    vz,
                    afx,
                    afy,
                    afz,
                    yaw,
                    yaw_rate,
                    type_mask,
                    coordinate_frame,
                };
                let info = common::POSITION_TARGET_LOCAL_NED;
                (MavMessage::POSITION_TARGET_LOCAL_NED(d), info, fields)
            }
        }
        _ => {
            let mut voltages = [0u16; 10];
            voltages.iter_mut().for_each(|v| *v = r.u16());
            let mut voltages_ext = [0u16; 4];
            voltages_ext.iter_mut().for_each(|v| *v = r.u16());
            let d = BATTERY_STATUS_DATA {
                current_consumed: r.i32(),
                energy_consumed: r.i32(),
                temperature: r.i16(),
                voltages,
                current_battery: r.i16(),
                id: r.u8(),
                battery_function: r.pick(&[
                    MavBatteryFunction::MAV_BATTERY_FUNCTION_UNKNOWN,
                    MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                ]),
                mavtype: r.pick(&[
                    MavBatteryType::MAV_BATTERY_TYPE_UNKNOWN,
                    MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                ]),
                battery_remaining: r.i8(),
                time_remaining: r.i32(),
                charge_state: r.pick(&[
                    MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_UNDEFINED,
                    MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                ]),
                voltages_ext,
                mode: r.pick(&[
                    MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
                    MavBatteryMode::MAV_BATTERY_MODE_AUTO_DISCHARGING,
                ]),
                fault_bitmask: MavBatteryFault::from_bits_truncate(r.u32()),
            };
            let mut fields = vec![
                (0, V::I32(d.current_consumed)),
                (4, V::I32(d.energy_consumed)),
                (8, V::I16(d.temperature)),
            ];
            for (k, v) in d.voltages.iter().enumerate() {
                fields.push((10 + 2 * k, V::U16(*v)));
            }
            fields.extend([
                (30, V::I16(d.current_battery)),
                (32, V::U8(d.id)),
                (33, V::U8(d.battery_function as u8)),
                (34, V::U8(d.mavtype as u8)),
                (35, V::I8(d.battery_remaining)),
                (36, V::I32(d.time_remaining)),
                (40, V::U8(d.charge_state as u8)),
            ]);
            for (k, v) in d.voltages_ext.iter().enumerate() {
                fields.push((41 + 2 * k, V::U16(*v)));
            }
            fields.push((49, V::U8(d.mode as u8)));
            fields.push((50, V::U32(d.fault_bitmask.bits())));
            (
                MavMessage::BATTERY_STATUS(d),
                common::BATTERY_STATUS,
                fields,
            )
        }
    }
}

const KINDS: usize = 8;

fn set(tx: &mut FrameBuf, offset: usize, v: V) -> Result<(), TxError> {
    match v {
        V::U8(x) => tx.set_u8(offset, x),
        V::I8(x) => tx.set_i8(offset, x),
        V::U16(x) => tx.set_u16(offset, x),
        V::I16(x) => tx.set_i16(offset, x),
        V::U32(x) => tx.set_u32(offset, x),
        V::I32(x) => tx.set_i32(offset, x),
        V::F32(x) => tx.set_f32(offset, x),
    }
}

/// The value of the type of `like` at `offset` of `frame`.
fn get(frame: &Frame<'_>, offset: usize, like: V) -> Option<V> {
    let f = frame.fields();
    Some(match like {
        V::U8(_) => V::U8(f.u8(offset)?),
        V::I8(_) => V::I8(f.i8(offset)?),
        V::U16(_) => V::U16(f.u16(offset)?),
        V::I16(_) => V::I16(f.i16(offset)?),
        V::U32(_) => V::U32(f.u32(offset)?),
        V::I32(_) => V::I32(f.i32(offset)?),
        V::F32(_) => V::F32(f.f32(offset)?),
    })
}

fn zero(like: V) -> V {
    match like {
        V::U8(_) => V::U8(0),
        V::I8(_) => V::I8(0),
        V::U16(_) => V::U16(0),
        V::I16(_) => V::I16(0),
        V::U32(_) => V::U32(0),
        V::I32(_) => V::I32(0),
        V::F32(_) => V::F32(0.0),
    }
}

fn oracle_v2(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    mavlink::write_v2_msg(&mut out, header, msg).unwrap();
    out
}

fn oracle_read_v2(bytes: &[u8]) -> (MavHeader, MavMessage) {
    mavlink::MavlinkReader::new(bytes)
        .read_message::<MavMessage>(MavlinkVersion::V2)
        .unwrap()
}

fn write(tx: &FrameBuf) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME];
    let n = tx.write(&mut out).unwrap();
    out[..n].to_vec()
}

#[test]
fn tables_match_the_generated_dialect() {
    fn check<D: MessageData<Message = MavMessage> + Default>(info: MessageInfo) {
        assert_eq!(info.id, D::ID, "{}", D::NAME);
        assert_eq!(info.crc_extra, D::EXTRA_CRC, "{}", D::NAME);
        assert_eq!(
            info.crc_extra,
            MavMessage::extra_crc(info.id),
            "{}",
            D::NAME
        );
        assert_eq!(usize::from(info.len), D::ENCODED_LEN, "{}", D::NAME);
        // A MAVLink 1 payload is untrimmed and has no extension fields.
        let mut buf = [0u8; 255];
        assert_eq!(
            usize::from(info.base_len),
            D::default().ser(MavlinkVersion::V1, &mut buf),
            "{}",
            D::NAME
        );
    }
    check::<HEARTBEAT_DATA>(common::HEARTBEAT);
    check::<LOCAL_POSITION_NED_DATA>(common::LOCAL_POSITION_NED);
    check::<GLOBAL_POSITION_INT_DATA>(common::GLOBAL_POSITION_INT);
    check::<MANUAL_CONTROL_DATA>(common::MANUAL_CONTROL);
    check::<COMMAND_LONG_DATA>(common::COMMAND_LONG);
    check::<SET_POSITION_TARGET_LOCAL_NED_DATA>(common::SET_POSITION_TARGET_LOCAL_NED);
    check::<POSITION_TARGET_LOCAL_NED_DATA>(common::POSITION_TARGET_LOCAL_NED);
    check::<BATTERY_STATUS_DATA>(common::BATTERY_STATUS);
    assert_eq!(common::ALL.len(), KINDS);
    for (kind, info) in common::ALL.iter().enumerate() {
        assert_eq!(message(kind, 1).1, *info);
    }
}

#[test]
fn signed_frames_from_the_crate_are_read_and_not_rewritten() {
    let signing = SigningData::from_config(SigningConfig::new([7; 32], 3, true, false));
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 200,
    };
    let mut stream = Vec::new();
    let mut expected = Vec::new();
    for kind in 0..KINDS {
        let (msg, _, _) = message(kind, 99 + kind as u64);
        let mut f = Vec::new();
        mavlink::write_v2_msg_signed(&mut f, header, &msg, Some(&signing)).unwrap();
        // And an unsigned one between, so that the lengths must be right.
        let u = oracle_v2(header, &msg);
        stream.extend(&f);
        stream.extend(&u);
        expected.push((f, true));
        expected.push((u, false));
    }
    let mut parser = Parser::new(Messages::COMMON);
    let mut input = &stream[..];
    let mut seen = 0;
    while let Some(event) = parser.push(&mut input) {
        let frame = event.unwrap();
        let (bytes, signed) = &expected[seen];
        assert_eq!(frame.raw(), &bytes[..]);
        assert_eq!(frame.is_signed(), *signed);
        if *signed {
            assert_eq!(frame.signature(), Some(&bytes[bytes.len() - 13..]));
            assert_eq!(frame.signature().map(|s| s[0]), Some(3)); // link ID
            assert_eq!(FrameBuf::from_frame(&frame).err(), Some(TxError::Signed));
        } else {
            assert!(FrameBuf::from_frame(&frame).is_ok());
        }
        seen += 1;
    }
    assert_eq!(seen, expected.len());
}

proptest! {
    #[test]
    fn crc_matches_the_crate(data in prop::collection::vec(any::<u8>(), 0..300), extra in any::<u8>()) {
        prop_assert_eq!(
            Crc::new().update(&data).update(&[extra]).value(),
            mavlink::calculate_crc(&data, extra)
        );
    }

    #[test]
    fn every_message_matches_the_crate(
        seed in any::<u64>(),
        seed2 in any::<u64>(),
        sequence in any::<u8>(),
        system_id in any::<u8>(),
        component_id in any::<u8>(),
    ) {
        let header = MavHeader { system_id: u32::from(system_id), component_id, sequence };
        let ours = Header { sequence, system_id, component_id };
        for kind in 0..KINDS {
            let (msg, info, fields) = message(kind, seed);

            // The crate's bytes are the ones the shield builds.
            let theirs = oracle_v2(header, &msg);
            let mut tx = FrameBuf::new(ours, info);
            for &(offset, v) in &fields {
                set(&mut tx, offset, v).unwrap();
            }
            let built = write(&tx);
            prop_assert_eq!(&built, &theirs, "{:?}", msg);

            // The shield reads every value of the crate's frame.
            let mut parser = Parser::new(Messages::COMMON);
            let frame = parser.push(&mut &theirs[..]).unwrap().unwrap();
            prop_assert_eq!(frame.raw(), &theirs[..]);
            prop_assert_eq!(frame.version(), Version::V2);
            prop_assert_eq!(frame.message_id(), info.id);
            prop_assert_eq!(
                (frame.sequence(), frame.system_id(), frame.component_id()),
                (sequence, system_id, component_id)
            );
            for &(offset, v) in &fields {
                prop_assert_eq!(get(&frame, offset, v), Some(v), "{} at {}", info.id, offset);
            }

            // The crate reads the shield's frame as the same message.
            let (h, back) = oracle_read_v2(&built);
            prop_assert_eq!(h, header);
            prop_assert_eq!(&back, &msg);

            // Rewriting every field to another message's values keeps the
            // sender and sequence, and gives the crate's bytes of that message.
            let (msg2, _, fields2) = message(kind, seed2);
            let mut rw = FrameBuf::from_frame(&frame).unwrap();
            for &(offset, v) in &fields2 {
                set(&mut rw, offset, v).unwrap();
            }
            prop_assert_eq!(write(&rw), oracle_v2(header, &msg2));

            // MAVLink 1: the base fields, extension fields read as zero.
            let mut v1 = Vec::new();
            mavlink::write_v1_msg(&mut v1, header, &msg).unwrap();
            let frame = parser.push(&mut &v1[..]).unwrap().unwrap();
            prop_assert_eq!(frame.version(), Version::V1);
            prop_assert_eq!(frame.payload().len(), usize::from(info.base_len));
            prop_assert_eq!(frame.sequence(), sequence);
            for &(offset, v) in &fields {
                let want = if offset < usize::from(info.base_len) { v } else { zero(v) };
                prop_assert_eq!(get(&frame, offset, v), Some(want), "{} at {}", info.id, offset);
            }
        }
    }
}
