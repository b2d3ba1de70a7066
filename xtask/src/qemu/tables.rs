//! The tables of the on-target tests, generated on the host with
//! `shield_core::writer`: valid tables of several shapes (pseudo-random but
//! reproducible) and corrupted images with the loader error each must get.

use shield_core::header::{Header, HEADER_LEN};
use shield_core::writer::{default_fallback_order, OwnedBody, Provenance};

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

/// A random valid table of `shape`, as bytes ready for flash.
pub fn generate(shape: Shape, seed: u64) -> Result<Vec<u8>, String> {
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
        ..Default::default()
    };
    body.to_bytes(Provenance {
        fingerprint: seed,
        compiler_version: (0, 1, 0),
    })
    .map_err(|e| format!("generated table {shape:?} rejected by the writer: {e}"))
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
