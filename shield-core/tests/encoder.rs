//! The state encoder (format 3): dense maps and decision diagrams give the
//! rows they were built with, out-of-range and unreachable valuations give
//! no row, and corrupt encoders are refused with a typed error.

mod common;

use proptest::prelude::*;
use shield_core::writer::{OwnedBody, OwnedEncoder, OwnedEncoderMap, NO_ROW};
use shield_core::{Shield, Table, TableError, Verdict};

/// A random assignment of rows (or no row) to the valuations of two
/// variables `x ∈ [lo, lo + rx)`, `y ∈ [0, ry)`.
fn arb_map(rows: u32) -> impl Strategy<Value = (i32, u32, u32, Vec<u32>)> {
    (-3i32..3, 1u32..7, 1u32..9).prop_flat_map(move |(lo, rx, ry)| {
        let n = (rx * ry) as usize;
        (
            Just(lo),
            Just(rx),
            Just(ry),
            prop::collection::vec(prop_oneof![3 => 0..rows, 1 => Just(NO_ROW)], n),
        )
    })
}

/// The reduced ordered diagram of `rows` over the 2 variables, built here
/// independently of the host compiler by Shannon expansion on the key bits.
fn diagram(rx: u32, ry: u32, rows: &[u32]) -> (u32, Vec<[u32; 3]>) {
    let bits = |r: u32| 32 - (r - 1).leading_zeros();
    let (bx, by) = (bits(rx), bits(ry));
    let l = bx + by;
    let f = |key: u64| {
        let (x, y) = ((key >> by) as u32, (key & ((1 << by) - 1)) as u32);
        if x < rx && y < ry {
            rows[(x * ry + y) as usize]
        } else {
            NO_ROW
        }
    };
    let mut nodes: Vec<[u32; 3]> = Vec::new();
    fn go(
        f: &dyn Fn(u64) -> u64,
        prefix: u64,
        level: u32,
        l: u32,
        nodes: &mut Vec<[u32; 3]>,
    ) -> u32 {
        let intern = |n: [u32; 3], nodes: &mut Vec<[u32; 3]>| {
            if let Some(i) = nodes.iter().position(|m| *m == n) {
                return i as u32;
            }
            nodes.push(n);
            nodes.len() as u32 - 1
        };
        if level == l {
            return intern([l, f(prefix) as u32, 0], nodes);
        }
        let lo = go(f, prefix << 1, level + 1, l, nodes);
        let hi = go(f, (prefix << 1) | 1, level + 1, l, nodes);
        if lo == hi {
            return lo;
        }
        intern([level, lo, hi], nodes)
    }
    let g = |k: u64| f(k) as u64;
    let root = go(&g, 0, 0, l, &mut nodes);
    (root, nodes)
}

fn with_encoder(mut body: OwnedBody, encoder: OwnedEncoder) -> Vec<u8> {
    body.encoder = Some(encoder);
    common::encode(&body)
}

proptest! {
    #[test]
    fn dense_and_diagram_give_the_rows((body, (lo, rx, ry, rows)) in common::arb_body()
        .prop_flat_map(|b| { let s = b.num_states; (Just(b), arb_map(s)) }))
    {
        let variables = vec![("x".to_string(), lo, lo + rx as i32 - 1), ("y".to_string(), 0, ry as i32 - 1)];
        let dense = with_encoder(body.clone(), OwnedEncoder {
            variables: variables.clone(),
            map: OwnedEncoderMap::Dense(rows.clone()),
        });
        let (root, nodes) = diagram(rx, ry, &rows);
        let diag = with_encoder(body.clone(), OwnedEncoder {
            variables,
            map: OwnedEncoderMap::Diagram { root, nodes },
        });
        let model = with_encoder(body.clone(), OwnedEncoder::identity(body.num_states));
        let model = Table::from_bytes(&model).unwrap();
        for bytes in [&dense, &diag] {
            let table = Table::from_bytes(bytes).unwrap();
            // Every valuation in range and a margin outside it.
            for x in lo - 2..lo + rx as i32 + 2 {
                for y in -2..ry as i32 + 2 {
                    let inside = x >= lo && x < lo + rx as i32 && y >= 0 && y < ry as i32;
                    let want = if inside {
                        let r = rows[((x - lo) as u32 * ry + y as u32) as usize];
                        (r != NO_ROW).then_some(r)
                    } else {
                        None
                    };
                    prop_assert_eq!(table.row_of(&[x, y]), want, "x={} y={}", x, y);
                    // Decisions through the valuation equal those through
                    // the row on a table by rows, for every proposal.
                    let mut a = Shield::new(&table);
                    let mut b = Shield::new(&model);
                    a.observe_valuation(&[x, y]);
                    b.observe(want.unwrap_or(u32::MAX));
                    for p in 0..table.num_actions() + 2 {
                        prop_assert_eq!(a.filter(p), b.filter(p));
                    }
                    if want.is_none() {
                        prop_assert_eq!(a.verdict(), Verdict::OutOfModel);
                    }
                }
            }
            prop_assert_eq!(table.row_of(&[lo]), None);
            prop_assert_eq!(table.row_of(&[lo, 0, 0]), None);
        }
    }
}

fn small_body() -> OwnedBody {
    // The shield-core example: 2 rows, two actions.
    let bytes = shield_core::example_table();
    let t = Table::from_bytes(&bytes).unwrap();
    let b = t.body();
    OwnedBody {
        num_states: b.num_states,
        num_classes: b.num_classes,
        dfa_states: b.dfa_states,
        dfa_initial: b.dfa_initial,
        fail_safe: b.fail_safe,
        state_class: vec![0, 1],
        delta: vec![0, 1, 1, 1],
        dfa_bad: vec![false, true],
        product_mask: vec![2, 0, 0, 1],
        masks: vec![0, 0, 1],
        fallback_order: vec![vec![0, 1], vec![1, 0]],
        action_names: vec!["stay".into(), "go".into()],
        ..Default::default()
    }
}

#[test]
fn the_writer_refuses_invalid_encoders() {
    let x = |lo: i32, hi: i32| vec![("x".to_string(), lo, hi)];
    let cases: Vec<(OwnedEncoder, TableError)> = vec![
        // A row past S.
        (
            OwnedEncoder {
                variables: x(0, 1),
                map: OwnedEncoderMap::Dense(vec![0, 2]),
            },
            TableError::IndexOutOfRange,
        ),
        // Too few entries.
        (
            OwnedEncoder {
                variables: x(0, 2),
                map: OwnedEncoderMap::Dense(vec![0, 1]),
            },
            TableError::BadEncoder,
        ),
        // An empty range.
        (
            OwnedEncoder {
                variables: x(1, 0),
                map: OwnedEncoderMap::Identity,
            },
            TableError::BadEncoder,
        ),
        // No variables.
        (
            OwnedEncoder {
                variables: vec![],
                map: OwnedEncoderMap::Identity,
            },
            TableError::BadEncoder,
        ),
        // A diagram edge that does not go down a level (a cycle).
        (
            OwnedEncoder {
                variables: x(0, 1),
                map: OwnedEncoderMap::Diagram {
                    root: 0,
                    nodes: vec![[0, 0, 1], [1, 0, 0]],
                },
            },
            TableError::BadEncoder,
        ),
        // A child index past the nodes.
        (
            OwnedEncoder {
                variables: x(0, 1),
                map: OwnedEncoderMap::Diagram {
                    root: 0,
                    nodes: vec![[0, 1, 5], [1, 0, 0]],
                },
            },
            TableError::IndexOutOfRange,
        ),
        // A terminal row past S.
        (
            OwnedEncoder {
                variables: x(0, 1),
                map: OwnedEncoderMap::Diagram {
                    root: 0,
                    nodes: vec![[0, 1, 2], [1, 0, 0], [1, 9, 0]],
                },
            },
            TableError::IndexOutOfRange,
        ),
        // The root past the nodes.
        (
            OwnedEncoder {
                variables: x(0, 1),
                map: OwnedEncoderMap::Diagram {
                    root: 3,
                    nodes: vec![[1, 0, 0]],
                },
            },
            TableError::IndexOutOfRange,
        ),
    ];
    for (encoder, want) in cases {
        let mut body = small_body();
        body.encoder = Some(encoder.clone());
        let got = body.to_bytes(Default::default());
        assert_eq!(got.err(), Some(want), "{encoder:?}");
    }
    let mut body = small_body();
    body.encoder = Some(OwnedEncoder {
        variables: x(0, 1),
        map: OwnedEncoderMap::Diagram {
            root: 0,
            nodes: vec![[0, 1, 2], [1, 1, 0], [1, 0, 0]],
        },
    });
    let bytes = body.to_bytes(Default::default()).unwrap();
    let t = Table::from_bytes(&bytes).unwrap();
    assert_eq!((t.row_of(&[0]), t.row_of(&[1])), (Some(1), Some(0)));
}

#[test]
fn format_2_tables_are_refused() {
    let mut bytes = shield_core::example_table();
    bytes[4..6].copy_from_slice(&2u16.to_le_bytes());
    let crc = shield_core::crc32::crc32(&bytes[..28]);
    bytes[28..32].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        Table::from_bytes(&bytes).unwrap_err(),
        TableError::UnsupportedVersion(2)
    );
}
