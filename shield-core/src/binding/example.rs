//! A small table with a binding, for documentation and tests (feature `std`).

use std::vec;
use std::vec::Vec;

use super::*;
use crate::writer::{OwnedBody, OwnedEncoder, OwnedEncoderMap, Provenance};

fn le_i64(v: &[i64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A table over the Toyota 2017 DBC: one variable `speed` in `0..=2` from
/// `SPEED.SPEED` (0xB4, `47|16@0+ (0.01,0)` km/h) with bins `< 20`, `< 50`,
/// `>= 50` km/h, and actions `brake`, `coast`, `accel` from
/// `ACC_CONTROL.ACCEL_CMD` (835, `7|16@0- (0.001,0)` m/s²) with bins
/// `< -0.5`, `< 0.5`, `>= 0.5`, representatives -1.5, 0 and 1.0 m/s², and
/// the Toyota checksum in byte 7. Safety `G !fast`: `accel` is allowed only
/// when slow, `fast` is losing, the fail-safe is `brake`. Signals time out
/// after 100 ms. Returns (table bytes, binding section bytes).
pub fn example() -> (Vec<u8>, Vec<u8>) {
    example_for(Transport::Can)
}

/// The [`example`] table with its binding on `transport`: the same model,
/// bins and actions, with
///
/// * MAVLink: `speed` from `LOCAL_POSITION_NED.vx` (float at byte 16, m/s:
///   bins `< 20`, `< 50`, `>= 50`), the command in
///   `SET_POSITION_TARGET_LOCAL_NED.vx` (float at byte 16: bins `< -0.5`,
///   `< 0.5`, `>= 0.5`, representatives -1.5, 0 and 1.0);
/// * DroneCAN: `speed` from `uavcan.equipment.gnss.Fix2.height_msl_mm`
///   (int27 at DSDL bit 237: bins `< 2000`, `< 5000`, `>= 5000`), the
///   command in `uavcan.equipment.esc.RawCommand.cmd[0]` (int14 at bit 0:
///   bins `< -500`, `< 500`, `>= 500`, representatives -1500, 0, 1000).
///
/// Both block another command message from the controller: MANUAL_CONTROL
/// (69) and `uavcan.equipment.actuator.ArrayCommand` (1010).
///
/// Returns (table bytes, binding section bytes).
pub fn example_for(transport: Transport) -> (Vec<u8>, Vec<u8>) {
    match transport {
        Transport::Can => can_example(),
        Transport::Mavlink => {
            let f32_at = |offset| Layout {
                float: true,
                offset,
                ..Layout::dbc(0, 32, ByteOrder::Intel, false)
            };
            let key = |x: f32| f32_at(0).float_key(u64::from(x.to_bits()));
            let send = [-1.5f32, 0.0, 1.0].map(|x| i64::from(x.to_bits()));
            drone_example(
                transport,
                [(32, 28, 0), (84, 53, 0)],
                f32_at(16),
                [key(20.0), key(50.0)],
                f32_at(16),
                [key(-0.5), key(0.5)],
                send,
            )
        }
        Transport::DroneCan => {
            let dsdl = |bit: u16, len| Layout {
                offset: (bit / 8) as u8,
                ..Layout::dbc((bit % 8) as u8, len, ByteOrder::Dsdl, true)
            };
            drone_example(
                transport,
                [
                    (1063, 33, 0xCA41_E700_0F37_435F),
                    (1030, 2, crate::dronecan::RawCommand::SIGNATURE),
                ],
                dsdl(237, 27),
                [2000, 5000],
                dsdl(0, 14),
                [-500, 500],
                [-1500, 0, 1000],
            )
        }
    }
}

/// A drone example: `messages` (key, length, signature) of the observed
/// and the command message, the observed layout with its two raw
/// thresholds, the command layout with its two raw thresholds and the raw
/// value sent per action.
fn drone_example(
    transport: Transport,
    messages: [(u32, u8, u64); 2],
    observed: Layout,
    thresholds: [i64; 2],
    command: Layout,
    command_thresholds: [i64; 2],
    send: [i64; 3],
) -> (Vec<u8>, Vec<u8>) {
    let (table, can) = can_example();
    let mut spec = BindingSpec::from_bytes(&can).expect("the CAN example decodes");
    spec.transport = transport;
    spec.options = OPT_PASS_UNKNOWN;
    let blocked = match transport {
        Transport::Mavlink => 69,
        _ => 1010,
    };
    let _ = spec.blocked.push(blocked);
    for (m, (key, len, signature)) in spec.messages.iter_mut().zip(messages) {
        *m = MessageSpec {
            key,
            len,
            checksum: None,
            counter: None,
            signature,
        };
    }
    spec.signals[0].layout = observed;
    let thr = le_i64(&thresholds);
    let cmd_thr = le_i64(&command_thresholds);
    let send = le_i64(&send);
    spec.thresholds = &thr;
    spec.command.layout = command;
    spec.command.thresholds = &cmd_thr;
    spec.command.send = &send;
    let binding = postcard::to_stdvec(&spec).expect("the example binding encodes");
    let t = crate::Table::from_bytes(&table).expect("the example table loads");
    let mut body = t.body().clone();
    body.binding = Some(&binding);
    let provenance = Provenance {
        fingerprint: t.header().fingerprint,
        compiler_version: t.header().compiler_version,
    };
    let out = crate::writer::encode(&body, provenance).expect("the example table encodes");
    drop(body);
    (out, binding)
}

/// The CAN example (see [`example`]).
fn can_example() -> (Vec<u8>, Vec<u8>) {
    let be = |start, len, signed| Layout {
        start,
        len,
        order: ByteOrder::Motorola,
        signed,
        offset: 0,
        float: false,
    };
    let toyota = Some(ChecksumSpec {
        layout: be(63, 8, false),
        kind: ChecksumKind::Toyota,
        init: 0,
    });
    let mut messages = heapless::Vec::new();
    let _ = messages.push(MessageSpec {
        key: 0xB4,
        len: 8,
        checksum: toyota,
        counter: None,
        signature: 0,
    });
    let _ = messages.push(MessageSpec {
        key: 835,
        len: 8,
        checksum: toyota,
        counter: None,
        signature: 0,
    });
    let mut signals = heapless::Vec::new();
    let _ = signals.push(SignalSpec {
        message: 0,
        layout: be(47, 16, false),
        timeout_us: 100_000,
    });
    let mut variables = heapless::Vec::new();
    let _ = variables.push(VariableSpec {
        lo: 0,
        hi: 2,
        source: Source::Bins {
            signal: 0,
            first: 0,
            descending: false,
        },
    });
    let thresholds = le_i64(&[2000, 5000]);
    let cmd_thresholds = le_i64(&[-500, 500]);
    let send = le_i64(&[-1500, 0, 1000]);
    let mut bin_action = heapless::Vec::new();
    let _ = bin_action.extend_from_slice(&[0, 1, 2]);
    let spec = BindingSpec {
        version: BINDING_VERSION,
        options: OPT_PASS_UNKNOWN,
        messages,
        signals,
        variables,
        affine: heapless::Vec::new(),
        thresholds: &thresholds,
        command: CommandSpec {
            message: 1,
            layout: be(7, 16, true),
            descending: false,
            thresholds: &cmd_thresholds,
            bin_action,
            send: &send,
            sets: heapless::Vec::new(),
            set_send: &[],
        },
        transport: Transport::Can,
        blocked: heapless::Vec::new(),
    };
    let binding = postcard::to_stdvec(&spec).expect("the example binding encodes");
    // DFA of `G !fast`: q0 --fast--> q1 (bad sink). Class 0 = {}, 1 = {fast}.
    let body = OwnedBody {
        num_states: 3,
        num_classes: 2,
        dfa_states: 2,
        dfa_initial: 0,
        fail_safe: 0,
        state_class: vec![0, 0, 1],
        delta: vec![0, 1, 1, 1],
        dfa_bad: vec![false, true],
        // (slow,q0): all; (medium,q0): brake|coast; (fast,q1): losing.
        product_mask: vec![2, 0, 3, 0, 0, 1],
        masks: vec![0, 0, 0b111, 0b011],
        fallback_order: vec![vec![0, 1, 2], vec![1, 0, 2], vec![2, 1, 0]],
        action_names: vec!["brake".into(), "coast".into(), "accel".into()],
        binding: Some(binding.clone()),
        // The binding's one variable `speed` feeds the table's encoder:
        // value `v` is row `v`.
        encoder: Some(OwnedEncoder {
            variables: vec![("speed".into(), 0, 2)],
            map: OwnedEncoderMap::Identity,
        }),
        ..Default::default()
    };
    let table = body
        .to_bytes(Provenance::default())
        .expect("the example table is valid");
    (table, binding)
}
