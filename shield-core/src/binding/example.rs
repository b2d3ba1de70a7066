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
        transport: crate::binding::Transport::Can,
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
