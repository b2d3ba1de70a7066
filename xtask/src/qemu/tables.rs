//! The tables of the on-target tests, generated on the host with
//! `shield_core::writer`: valid tables of several shapes (pseudo-random but
//! reproducible) and corrupted images with the loader error each must get.

use std::collections::HashMap;

use shield_core::encoder::digit_bits;
use shield_core::header::{Header, HEADER_LEN};
use shield_core::writer::{
    default_fallback_order, OwnedBody, OwnedEncoder, OwnedEncoderMap, Provenance, NO_ROW,
};
use shield_core::{Encoder, EncoderMap, Table};

/// A reproducible pseudo-random generator (SplitMix64): the tests need
/// varied tables, never different ones from run to run.
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u32) -> u32 {
        (self.next_u64() % n as u64) as u32
    }
}

/// The shape of a generated table.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// Abstract states `S`.
    pub states: u32,
    /// Letter classes `C`.
    pub classes: u32,
    /// DFA states `Q` (the last `bad` of them are bad sinks).
    pub dfa: u32,
    /// Bad DFA states among them.
    pub bad: u32,
    /// Actions `K`.
    pub actions: u32,
    /// Masks in the dictionary besides the two reserved ones.
    pub masks: u32,
    /// Shuffle the fallback orders instead of the default by-distance order.
    pub shuffled_orders: bool,
    /// Add the quantitative section.
    pub quant: bool,
}

/// A random valid table of `shape`, as bytes ready for flash (the default
/// encoder: one variable `state` whose value is the row).
pub fn generate(shape: Shape, seed: u64) -> Result<Vec<u8>, String> {
    generate_with_encoder(shape, seed, None)
}

/// [`generate`] with the state encoder `encoder` (its rows must be below
/// `shape.states`).
pub fn generate_with_encoder(
    shape: Shape,
    seed: u64,
    encoder: Option<OwnedEncoder>,
) -> Result<Vec<u8>, String> {
    let mut rng = Rng::new(seed);
    let Shape {
        states: s,
        classes: c,
        dfa: q,
        bad,
        actions: k,
        masks: m,
        ..
    } = shape;
    let good = q - bad;
    // Bad states are sinks, as in a minimal bad-prefix DFA.
    let mut delta = Vec::with_capacity((q * c) as usize);
    for qi in 0..q {
        for _ in 0..c {
            delta.push(if qi >= good { qi } else { rng.below(q) } as u16);
        }
    }
    let dfa_bad: Vec<bool> = (0..q).map(|qi| qi >= good).collect();
    let all = if k == 32 { u32::MAX } else { (1u32 << k) - 1 };
    let mut masks = vec![0u32, 0];
    for _ in 0..m {
        let mut mask = (rng.next_u64() as u32) & all;
        if mask == 0 {
            mask = 1 << rng.below(k);
        }
        masks.push(mask);
    }
    let product_mask: Vec<u16> = (0..s * q)
        .map(|i| {
            let qi = i % q;
            if dfa_bad[qi as usize] {
                rng.below(2) as u16 // unknown or losing
            } else {
                // Mostly winning, some losing or unreachable states.
                match rng.below(8) {
                    0 => 0,
                    1 => 1,
                    _ => 2 + rng.below(m) as u16,
                }
            }
        })
        .collect();
    let fallback_order: Vec<Vec<u8>> = (0..k as usize)
        .map(|p| {
            let mut order = default_fallback_order(k as usize, p);
            if shape.shuffled_orders {
                // Keep `p` first; shuffle the rest (Fisher-Yates).
                for i in (2..order.len()).rev() {
                    let j = 1 + rng.below(i as u32) as usize;
                    order.swap(i, j);
                }
            }
            order
        })
        .collect();
    let quant = shape.quant.then(|| {
        let values = (0..s * q * k).map(|_| rng.next_u64() as u16).collect();
        (0, values)
    });
    let body = OwnedBody {
        num_states: s,
        num_classes: c,
        dfa_states: q,
        dfa_initial: rng.below(good.max(1)),
        fail_safe: rng.below(k),
        state_class: (0..s).map(|_| rng.below(c) as u16).collect(),
        delta,
        dfa_bad,
        product_mask,
        masks,
        fallback_order,
        action_names: (0..k).map(|a| format!("a{a}")).collect(),
        quant,
        encoder,
        ..Default::default()
    };
    body.to_bytes(Provenance {
        fingerprint: seed,
        compiler_version: (0, 1, 0),
    })
    .map_err(|e| format!("generated table {shape:?} rejected by the writer: {e}"))
}

/// An ordered decision diagram over the key bits of the variables
/// `ranges` (`shield_core::encoder`: each digit `x - lo` in `bits(hi - lo)`
/// bits, the first variable most significant) mapping each valuation to
/// `row(values)` ([`NO_ROW`] for none). Tests that would not change the
/// answer are left out, so paths have different lengths and the runtime's
/// padding to `L` steps is exercised. Builds the full tree of the `2^L`
/// keys: for small spaces only.
pub fn diagram(ranges: &[(i32, i32)], row: impl Fn(&[i32]) -> u32) -> OwnedEncoderMap {
    let bits: Vec<u32> = ranges
        .iter()
        .map(|&(lo, hi)| digit_bits((hi as i64 - lo as i64 + 1) as u32))
        .collect();
    let l: u32 = bits.iter().sum();
    // The row of key `key`: NO_ROW when a digit is past its radix (the
    // runtime never forms such a key: out-of-range digits are cleared).
    let row_of_key = |key: u64| {
        let mut rest = l;
        let mut values = Vec::with_capacity(ranges.len());
        for (&(lo, hi), &b) in ranges.iter().zip(&bits) {
            rest -= b;
            let digit = ((key >> rest) & ((1u64 << b) - 1)) as i64;
            if digit > hi as i64 - lo as i64 {
                return NO_ROW;
            }
            values.push((lo as i64 + digit) as i32);
        }
        row(&values)
    };
    struct Build<'f> {
        l: u32,
        row_of_key: &'f dyn Fn(u64) -> u32,
        nodes: Vec<[u32; 3]>,
        unique: HashMap<[u32; 3], u32>,
    }
    impl Build<'_> {
        fn node(&mut self, n: [u32; 3]) -> u32 {
            if let Some(&id) = self.unique.get(&n) {
                return id;
            }
            let id = self.nodes.len() as u32;
            self.nodes.push(n);
            self.unique.insert(n, id);
            id
        }
        /// The node for the keys starting with the `level` bits `prefix`.
        fn build(&mut self, level: u32, prefix: u64) -> u32 {
            if level == self.l {
                let r = (self.row_of_key)(prefix);
                return self.node([self.l, r, 0]);
            }
            let lo = self.build(level + 1, prefix << 1);
            let hi = self.build(level + 1, prefix << 1 | 1);
            if lo == hi {
                lo
            } else {
                self.node([level, lo, hi])
            }
        }
    }
    let mut b = Build {
        l,
        row_of_key: &row_of_key,
        nodes: Vec::new(),
        unique: HashMap::new(),
    };
    let root = b.build(0, 0);
    OwnedEncoderMap::Diagram {
        root,
        nodes: b.nodes,
    }
}

/// `table` with its encoder's map re-written with 4-byte entries (same
/// rows, nodes and levels). The writer picks 2 bytes whenever everything
/// fits below `0xffff`, which every table that fits a 64 KiB slot does;
/// this exercises the loader's and the runtime's 4-byte path all the same.
pub fn widen_encoder(table: &[u8]) -> Result<Vec<u8>, String> {
    let t = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let body = t.body();
    let widen = |narrow: &[u8]| -> Vec<u8> {
        narrow
            .chunks_exact(2)
            .flat_map(|c| {
                let x = u16::from_le_bytes([c[0], c[1]]);
                let wide = if x == 0xffff { u32::MAX } else { x as u32 };
                wide.to_le_bytes()
            })
            .collect()
    };
    let wide;
    let map = match &body.encoder.map {
        EncoderMap::Dense { width: 2, entries } => {
            wide = widen(entries);
            EncoderMap::Dense {
                width: 4,
                entries: &wide,
            }
        }
        EncoderMap::Diagram {
            width: 2,
            root,
            nodes,
        } => {
            wide = widen(nodes);
            EncoderMap::Diagram {
                width: 4,
                root: *root,
                nodes: &wide,
            }
        }
        other => return Err(format!("no 2-byte map to widen: {other:?}")),
    };
    let header = t.header();
    let widened = shield_core::Body {
        encoder: Encoder {
            map,
            ..body.encoder.clone()
        },
        ..body.clone()
    };
    let bytes = shield_core::writer::encode(
        &widened,
        Provenance {
            fingerprint: header.fingerprint,
            compiler_version: header.compiler_version,
        },
    )
    .map_err(|e| e.to_string())?;
    Table::from_bytes(&bytes).map_err(|e| format!("widened table rejected: {e}"))?;
    Ok(bytes)
}

/// Rewrites the header of `table` (CRC recomputed) with `edit`.
fn with_header(table: &[u8], edit: impl FnOnce(&mut Header)) -> Result<Vec<u8>, String> {
    let mut header = Header::parse(table).map_err(|e| e.to_string())?;
    edit(&mut header);
    let mut out = table.to_vec();
    out[..HEADER_LEN].copy_from_slice(&header.to_bytes());
    Ok(out)
}

/// Corrupted images of a valid `table`, by name: bit flips in the header
/// and in the body, a header claiming more bytes than the slot holds, a
/// future format version, an empty slot (QEMU's zeroed memory) and erased
/// flash (0xFF).
pub fn corruptions(table: &[u8], slot_len: usize) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut out = Vec::new();
    let mut flip = |name: &str, bit: usize| {
        let mut t = table.to_vec();
        t[bit / 8] ^= 1 << (bit % 8);
        out.push((format!("{name} (bit {bit})"), t));
    };
    flip("header bit flip", 8 * 9 + 3);
    flip(
        "body bit flip",
        8 * (HEADER_LEN + (table.len() - HEADER_LEN) / 2) + 5,
    );
    out.push((
        "truncated (body longer than the slot)".into(),
        with_header(table, |h| h.body_len = slot_len as u32)?,
    ));
    out.push((
        "wrong format version".into(),
        with_header(table, |h| {
            h.version = shield_core::header::FORMAT_VERSION + 1
        })?,
    ));
    out.push(("no table (empty slot)".into(), Vec::new()));
    out.push(("erased flash".into(), vec![0xff; 256]));
    Ok(out)
}
