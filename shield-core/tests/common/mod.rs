//! Random valid tables for the property tests.

use proptest::prelude::*;
use shield_core::writer::{default_fallback_order, OwnedBody, Provenance};

/// Dimensions and contents of a random table, built so that it is valid:
/// bad DFA states only get mask ids 0 or 1, and the bad set is closed.
pub fn arb_body() -> impl Strategy<Value = OwnedBody> {
    (1u32..6, 1u32..5, 1u32..4, 1usize..6)
        .prop_flat_map(|(s, q, c, k)| {
            let masks_n = 1usize..6;
            (
                Just((s, q, c, k)),
                prop::collection::vec(0u16..c as u16, s as usize),
                prop::collection::vec(0u16..q as u16, (q * c) as usize),
                prop::collection::vec(any::<bool>(), q as usize),
                masks_n.prop_flat_map(move |m| prop::collection::vec(1u32..(1u32 << k), m)),
                prop::collection::vec(any::<u16>(), (s * q) as usize),
                0u32..k as u32,
                any::<bool>(),
            )
        })
        .prop_map(
            |((s, q, c, k), state_class, delta, bad0, win_masks, ids, fail_safe, quant)| {
                // Close the bad set under delta: a target of a bad state is bad.
                let mut bad = bad0;
                loop {
                    let mut changed = false;
                    for qi in 0..q as usize {
                        if bad[qi] {
                            for ci in 0..c as usize {
                                let t = delta[qi * c as usize + ci] as usize;
                                if !bad[t] {
                                    bad[t] = true;
                                    changed = true;
                                }
                            }
                        }
                    }
                    if !changed {
                        break;
                    }
                }
                let mut masks = vec![0, 0];
                masks.extend(win_masks);
                let m = masks.len() as u16;
                let product_mask = ids
                    .iter()
                    .enumerate()
                    .map(|(i, &r)| {
                        let qi = i % q as usize;
                        if bad[qi] {
                            r % 2
                        } else {
                            r % m
                        }
                    })
                    .collect();
                OwnedBody {
                    num_states: s,
                    num_classes: c,
                    dfa_states: q,
                    dfa_initial: 0,
                    fail_safe,
                    state_class,
                    delta,
                    dfa_bad: bad,
                    product_mask,
                    masks,
                    fallback_order: (0..k).map(|p| default_fallback_order(k, p)).collect(),
                    action_names: (0..k).map(|a| format!("a{a}")).collect(),
                    quant: quant.then(|| {
                        (
                            0,
                            (0..s * q * k as u32).map(|i| (i * 7919) as u16).collect(),
                        )
                    }),
                    agent: None,
                    binding: None,
                    encoder: None,
                }
            },
        )
}

/// Encodes a body with a fixed provenance.
pub fn encode(body: &OwnedBody) -> Vec<u8> {
    body.to_bytes(Provenance {
        fingerprint: 0x0123_4567_89ab_cdef,
        compiler_version: (0, 1, 0),
    })
    .expect("generated bodies are valid")
}
