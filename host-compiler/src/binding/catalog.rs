//! The messages a MAVLink or DroneCAN binding can name, with their fields:
//! the host's counterpart of a DBC file for the drone transports.
//!
//! * **MAVLink**: the messages of `shield_core::mavlink::common` (the ones
//!   whose CRC_EXTRA the gateway knows), with every field of the common
//!   dialect's `common.xml` at its payload offset. MAVLink orders a
//!   message's base fields by decreasing type size and appends extension
//!   fields in definition order; the offsets below are that order
//!   (checked against the `mavlink` crate's serialiser in
//!   `tests/binding_drone.rs`). Arrays are fields `name[i]`.
//! * **DroneCAN**: the `uavcan.equipment` messages a shield reads or
//!   rewrites, with their data type IDs and signatures, and every field at
//!   a fixed DSDL bit offset (fields after a dynamic array that is not the
//!   last one move with its length, so they are not listed; checked
//!   against pydronecan's serialiser in `python/tests`).
//!
//! Field names are those of the definitions; a binding names a field as
//! `MESSAGE.field`, e.g. `LOCAL_POSITION_NED.x` or
//! `uavcan.equipment.esc.RawCommand.cmd[0]`.

use shield_core::binding::{ByteOrder, Layout};
use shield_core::mavlink::common;

/// A field's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    /// An unsigned integer of this many bits.
    Uint(u8),
    /// A signed integer of this many bits.
    Int(u8),
    /// An IEEE float of 16 or 32 bits.
    Float(u8),
}

impl FieldType {
    /// Its width in bits.
    pub fn bits(self) -> u8 {
        match self {
            FieldType::Uint(b) | FieldType::Int(b) | FieldType::Float(b) => b,
        }
    }
}

/// A field of a catalogue message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Its name (`name[i]` for array elements).
    pub name: String,
    /// Its offset in the payload, in bits.
    pub bit: u32,
    /// Its type.
    pub ty: FieldType,
}

/// A catalogue message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Its name.
    pub name: &'static str,
    /// The binding key: the MAVLink message ID, the DroneCAN data type ID.
    pub key: u32,
    /// DroneCAN: the data type signature (0 for MAVLink).
    pub signature: u64,
    /// Its fields.
    pub fields: Vec<Field>,
}

/// Which catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// MAVLink 2, common dialect.
    Mavlink,
    /// DroneCAN (UAVCAN v0).
    DroneCan,
}

impl Field {
    /// The field's layout in the gateway's terms: its window starts at its
    /// first byte; MAVLink fields are little-endian, DroneCAN fields DSDL
    /// bit streams from the bit offset modulo 8.
    pub fn layout(&self, protocol: Protocol) -> Option<Layout> {
        let bits = self.ty.bits();
        let offset = u8::try_from(self.bit / 8).ok()?;
        let (start, order) = match protocol {
            Protocol::Mavlink => (0, ByteOrder::Intel),
            Protocol::DroneCan => ((self.bit % 8) as u8, ByteOrder::Dsdl),
        };
        Some(Layout {
            start,
            len: bits,
            order,
            signed: matches!(self.ty, FieldType::Int(_)),
            offset,
            float: matches!(self.ty, FieldType::Float(_)),
        })
    }

    /// The payload bytes up to the field's end.
    pub fn end_byte(&self) -> u32 {
        (self.bit + u32::from(self.ty.bits())).div_ceil(8)
    }
}

/// Fields laid out one after the other from bit `at` (MAVLink: bytes,
/// DroneCAN: bits), with arrays `(name, type, count)` expanded.
fn packed(at: &mut u32, fields: &[(&str, FieldType, u32)]) -> Vec<Field> {
    let mut out = Vec::new();
    for &(name, ty, count) in fields {
        for i in 0..count {
            let name = if count == 1 {
                name.to_string()
            } else {
                format!("{name}[{i}]")
            };
            if !name.starts_with("void") {
                out.push(Field { name, bit: *at, ty });
            }
            *at += u32::from(ty.bits());
        }
    }
    out
}

use FieldType::{Float as F, Int as I, Uint as U};

fn mavlink_message(
    info: shield_core::mavlink::MessageInfo,
    name: &'static str,
    fields: &[(&str, FieldType, u32)],
) -> Message {
    let mut at = 0;
    let fields = packed(&mut at, fields);
    debug_assert_eq!(at, u32::from(info.len) * 8, "{name}");
    Message {
        name,
        key: info.id,
        signature: 0,
        fields,
    }
}

/// The fields SET_POSITION_TARGET_LOCAL_NED and POSITION_TARGET_LOCAL_NED
/// share, from the start of the payload.
const TARGET_LOCAL: [(&str, FieldType, u32); 13] = [
    ("time_boot_ms", U(32), 1),
    ("x", F(32), 1),
    ("y", F(32), 1),
    ("z", F(32), 1),
    ("vx", F(32), 1),
    ("vy", F(32), 1),
    ("vz", F(32), 1),
    ("afx", F(32), 1),
    ("afy", F(32), 1),
    ("afz", F(32), 1),
    ("yaw", F(32), 1),
    ("yaw_rate", F(32), 1),
    ("type_mask", U(16), 1),
];

/// The MAVLink messages a binding can name.
pub fn mavlink() -> Vec<Message> {
    vec![
        mavlink_message(
            common::HEARTBEAT,
            "HEARTBEAT",
            &[
                ("custom_mode", U(32), 1),
                ("type", U(8), 1),
                ("autopilot", U(8), 1),
                ("base_mode", U(8), 1),
                ("system_status", U(8), 1),
                ("mavlink_version", U(8), 1),
            ],
        ),
        mavlink_message(
            common::LOCAL_POSITION_NED,
            "LOCAL_POSITION_NED",
            // time_boot_ms, x, y, z, vx, vy, vz: the setpoints' first fields.
            &TARGET_LOCAL[..7],
        ),
        mavlink_message(
            common::GLOBAL_POSITION_INT,
            "GLOBAL_POSITION_INT",
            &[
                ("time_boot_ms", U(32), 1),
                ("lat", I(32), 1),
                ("lon", I(32), 1),
                ("alt", I(32), 1),
                ("relative_alt", I(32), 1),
                ("vx", I(16), 1),
                ("vy", I(16), 1),
                ("vz", I(16), 1),
                ("hdg", U(16), 1),
            ],
        ),
        mavlink_message(
            common::MANUAL_CONTROL,
            "MANUAL_CONTROL",
            &[
                ("x", I(16), 1),
                ("y", I(16), 1),
                ("z", I(16), 1),
                ("r", I(16), 1),
                ("buttons", U(16), 1),
                ("target", U(8), 1),
                // Extensions.
                ("buttons2", U(16), 1),
                ("enabled_extensions", U(8), 1),
                ("s", I(16), 1),
                ("t", I(16), 1),
                ("aux1", I(16), 1),
                ("aux2", I(16), 1),
                ("aux3", I(16), 1),
                ("aux4", I(16), 1),
                ("aux5", I(16), 1),
                ("aux6", I(16), 1),
            ],
        ),
        mavlink_message(
            common::COMMAND_LONG,
            "COMMAND_LONG",
            &[
                ("param1", F(32), 1),
                ("param2", F(32), 1),
                ("param3", F(32), 1),
                ("param4", F(32), 1),
                ("param5", F(32), 1),
                ("param6", F(32), 1),
                ("param7", F(32), 1),
                ("command", U(16), 1),
                ("target_system", U(8), 1),
                ("target_component", U(8), 1),
                ("confirmation", U(8), 1),
            ],
        ),
        mavlink_message(
            common::SET_POSITION_TARGET_LOCAL_NED,
            "SET_POSITION_TARGET_LOCAL_NED",
            &[
                TARGET_LOCAL.as_slice(),
                &[
                    ("target_system", U(8), 1),
                    ("target_component", U(8), 1),
                    ("coordinate_frame", U(8), 1),
                ],
            ]
            .concat(),
        ),
        mavlink_message(
            common::POSITION_TARGET_LOCAL_NED,
            "POSITION_TARGET_LOCAL_NED",
            &[TARGET_LOCAL.as_slice(), &[("coordinate_frame", U(8), 1)]].concat(),
        ),
        mavlink_message(
            common::BATTERY_STATUS,
            "BATTERY_STATUS",
            &[
                ("current_consumed", I(32), 1),
                ("energy_consumed", I(32), 1),
                ("temperature", I(16), 1),
                ("voltages", U(16), 10),
                ("current_battery", I(16), 1),
                ("id", U(8), 1),
                ("battery_function", U(8), 1),
                ("type", U(8), 1),
                ("battery_remaining", I(8), 1),
                // Extensions.
                ("time_remaining", I(32), 1),
                ("charge_state", U(8), 1),
                ("voltages_ext", U(16), 4),
                ("mode", U(8), 1),
                ("fault_bitmask", U(32), 1),
            ],
        ),
    ]
}

fn dronecan_message(
    name: &'static str,
    key: u32,
    signature: u64,
    fields: &[(&str, FieldType, u32)],
) -> Message {
    let mut at = 0;
    Message {
        name,
        key,
        signature,
        fields: packed(&mut at, fields),
    }
}

/// The DroneCAN messages a binding can name.
pub fn dronecan() -> Vec<Message> {
    vec![
        // `int14[<=20] cmd`, the last field: no length prefix (tail array
        // optimisation); a transfer carries as many as the sender sends.
        dronecan_message(
            "uavcan.equipment.esc.RawCommand",
            shield_core::dronecan::RawCommand::DATA_TYPE as u32,
            shield_core::dronecan::RawCommand::SIGNATURE,
            &[("cmd", I(14), 20)],
        ),
        // Up to the first dynamic array (orientation_covariance).
        dronecan_message(
            "uavcan.equipment.ahrs.Solution",
            1000,
            0x72A6_3A3C_6F41_FA9B,
            &[("timestamp", U(56), 1), ("orientation_xyzw", F(16), 4)],
        ),
        // Up to the covariance array.
        dronecan_message(
            "uavcan.equipment.gnss.Fix2",
            1063,
            0xCA41_E700_0F37_435F,
            &[
                ("timestamp", U(56), 1),
                ("gnss_timestamp", U(56), 1),
                ("gnss_time_standard", U(3), 1),
                ("void13", U(13), 1),
                ("num_leap_seconds", U(8), 1),
                ("longitude_deg_1e8", I(37), 1),
                ("latitude_deg_1e8", I(37), 1),
                ("height_ellipsoid_mm", I(27), 1),
                ("height_msl_mm", I(27), 1),
                ("ned_velocity", F(32), 3),
                ("sats_used", U(6), 1),
                ("status", U(2), 1),
                ("mode", U(4), 1),
                ("sub_mode", U(6), 1),
            ],
        ),
        // Up to the model name (the tail array).
        dronecan_message(
            "uavcan.equipment.power.BatteryInfo",
            1092,
            0x249C_2654_8A71_1966,
            &[
                ("temperature", F(16), 1),
                ("voltage", F(16), 1),
                ("current", F(16), 1),
                ("average_power_10sec", F(16), 1),
                ("remaining_capacity_wh", F(16), 1),
                ("full_charge_capacity_wh", F(16), 1),
                ("hours_to_full_charge", F(16), 1),
                ("status_flags", U(11), 1),
                ("state_of_health_pct", U(7), 1),
                ("state_of_charge_pct", U(7), 1),
                ("state_of_charge_pct_stdev", U(7), 1),
                ("battery_id", U(8), 1),
                ("model_instance_id", U(32), 1),
            ],
        ),
    ]
}

/// Messages a binding can name in `block` besides the catalogue's own:
/// the other messages that command a vehicle, by name and key.
pub fn blockable(protocol: Protocol) -> &'static [(&'static str, u32)] {
    match protocol {
        Protocol::Mavlink => &[
            ("SET_MODE", 11),
            ("MISSION_ITEM_INT", 73),
            ("COMMAND_INT", 75),
            ("RC_CHANNELS_OVERRIDE", 70),
            ("SET_ATTITUDE_TARGET", 82),
            ("SET_POSITION_TARGET_GLOBAL_INT", 86),
            ("SET_ACTUATOR_CONTROL_TARGET", 139),
        ],
        Protocol::DroneCan => &[
            ("uavcan.equipment.actuator.ArrayCommand", 1010),
            ("uavcan.equipment.esc.RPMCommand", 1031),
        ],
    }
}

/// The catalogue of `protocol`.
pub fn messages(protocol: Protocol) -> Vec<Message> {
    match protocol {
        Protocol::Mavlink => mavlink(),
        Protocol::DroneCan => dronecan(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mavlink_fields_fill_each_message_exactly() {
        for m in mavlink() {
            let info = shield_core::mavlink::Messages::COMMON.get(m.key).unwrap();
            let last = m.fields.iter().map(Field::end_byte).max().unwrap();
            assert_eq!(last, u32::from(info.len), "{}", m.name);
            for f in &m.fields {
                let l = f.layout(Protocol::Mavlink).unwrap();
                assert!(l.fits(info.len), "{}.{}", m.name, f.name);
            }
        }
    }

    #[test]
    fn dronecan_fields_fit_the_reassembly_buffer() {
        for m in dronecan() {
            for f in &m.fields {
                let l = f.layout(Protocol::DroneCan).unwrap();
                assert!(f.end_byte() as usize <= shield_core::binding::MAX_DRONECAN_PAYLOAD);
                assert!(l.fits(f.end_byte() as u8), "{}.{}", m.name, f.name);
            }
        }
        // RawCommand's 20 commands at 14 bits each.
        let raw = &dronecan()[0];
        assert_eq!(raw.fields[19].bit, 19 * 14);
        // Fix2's latitude after the 37-bit longitude.
        let fix = &dronecan()[2];
        let lat = fix
            .fields
            .iter()
            .find(|f| f.name == "latitude_deg_1e8")
            .unwrap();
        assert_eq!(lat.bit, 56 + 56 + 3 + 13 + 8 + 37);
    }
}
