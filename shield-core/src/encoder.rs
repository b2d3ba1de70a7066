//! The state encoder: from a valuation of the model's variables to a table
//! row, in constant time (format 3, `docs/table-format.md`).
//!
//! Every table carries one [`Encoder`]: the model's state variables (names
//! and ranges) and a map from each valuation to the table row (abstract
//! state) the table uses for it — the model state itself, or its row class
//! when the table is a quotient. Valuations that are out of range or that
//! were not reachable when the table was compiled map to no row; the shield
//! then observes the lost row `S` and reports `OutOfModel`.
//!
//! Three forms of the map, chosen by the compiler for size:
//!
//! * [`EncoderMap::Identity`]: the mixed-radix index of the valuation *is*
//!   the row (tables by model states of models without variables: one
//!   variable `state`).
//! * [`EncoderMap::Dense`]: one entry per valuation of the mixed-radix
//!   space, the row or [`no_row`].
//! * [`EncoderMap::Diagram`]: an ordered multi-terminal decision diagram
//!   over the bits of the valuation's digits, whose terminals are rows.
//!
//! # Why the evaluation takes constant time
//!
//! [`Encoder::row`] runs the same instructions for every valuation of a
//! given table: one pass over the `V` variables (range test as 0/1
//! integers, digits clamped with masks, no early exit), then for a diagram
//! exactly `L` steps (the total number of key bits): each step reads the
//! current node, and moves to a child only when the node tests that step's
//! level — a select, not a branch. Levels strictly increase along every
//! edge (checked by the loader), so after `L` steps every path has reached
//! its terminal whatever its length: short paths are padded by steps that
//! keep the node. The final row is again a select between the map's answer
//! and `S`. The only branches depend on the table (the map's form, the
//! entry width, `V`, `L`) and on the slice length, never on the values.

use serde::{Deserialize, Serialize};

use crate::bytes::{select, u16_at, u32_at};
use crate::TableError;

/// At most this many state variables.
pub const MAX_ENCODER_VARIABLES: usize = 32;

/// At most this many key bits in a decision diagram (the key is a `u64`).
pub const MAX_KEY_BITS: u32 = 64;

/// The "no row" entry of a map of entry width `width` (2 or 4 bytes): all
/// ones. The valuation is not a reachable state of the model.
pub const fn no_row(width: u8) -> u32 {
    if width == 2 {
        0xffff
    } else {
        u32::MAX
    }
}

/// The encoder section of a table body (postcard, zero copy).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Encoder<'a> {
    /// The `V` variable names, each followed by `'\n'`.
    pub names: &'a str,
    /// `V × (i32 lo, i32 hi)` little-endian: the range of each variable,
    /// `lo <= hi`. The first variable is the most significant digit.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub ranges: &'a [u8],
    /// The map from valuations to rows.
    pub map: EncoderMap<'a>,
}

/// How an [`Encoder`] maps a valuation's digits to a row.
///
/// A valuation's *digits* are `d_i = x_i - lo_i`; its *index* is the
/// mixed-radix number `((d_0 · r_1 + d_1) · r_2 + d_2) …` with radices
/// `r_i = hi_i - lo_i + 1`; its *key* is the concatenation of the digits in
/// binary, `b_i = bits(r_i - 1)` bits each, `d_0` in the most significant
/// bits: `L = Σ b_i` bits in all.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum EncoderMap<'a> {
    /// The index is the row (rows `>= S` are no row).
    Identity,
    /// `∏ r_i` entries of `width` bytes (2 or 4), indexed by the index:
    /// a row `< S`, or [`no_row`]`(width)`.
    Dense {
        /// Entry width in bytes, 2 or 4.
        width: u8,
        /// The entries.
        #[serde(serialize_with = "crate::bytes::serialize")]
        entries: &'a [u8],
    },
    /// An ordered decision diagram over the `L` key bits, level `l` testing
    /// key bit `L - 1 - l` (so level 0 is the most significant bit).
    Diagram {
        /// Entry width in bytes, 2 or 4.
        width: u8,
        /// The node evaluation starts from.
        root: u32,
        /// `N × 3` entries of `width` bytes: per node `(level, lo, hi)`.
        /// An inner node has `level < L` and children `lo` (bit 0) and `hi`
        /// (bit 1) whose levels are greater than its own; a terminal has
        /// `level == L`, `lo` its row (`< S` or [`no_row`]) and `hi == 0`.
        #[serde(serialize_with = "crate::bytes::serialize")]
        nodes: &'a [u8],
    },
}

/// Entry `i` of an array of `width`-byte entries (2 or 4; 0 past the end).
///
/// Not inlined: the loader and [`Encoder::row`] share one copy (code size
/// on the target). Its instructions depend on `width` (the table's), not
/// on `i`, so calling it keeps `row` constant-time.
#[inline(never)]
fn entry_at(bytes: &[u8], width: u8, i: usize) -> u32 {
    if width == 2 {
        u16_at(bytes, i) as u32
    } else {
        u32_at(bytes, i)
    }
}

/// The number of bits of the digits of a variable of radix `radix`.
#[inline(always)]
pub fn digit_bits(radix: u32) -> u32 {
    32 - radix.wrapping_sub(1).leading_zeros()
}

impl<'a> Encoder<'a> {
    /// The number of variables `V`.
    pub fn num_variables(&self) -> usize {
        self.ranges.len() / 8
    }

    /// The range `(lo, hi)` of variable `i` (`(0, 0)` past the end).
    #[inline(always)]
    pub fn range(&self, i: usize) -> (i32, i32) {
        (
            u32_at(self.ranges, 2 * i) as i32,
            u32_at(self.ranges, 2 * i + 1) as i32,
        )
    }

    /// The variables: name and range, in digit order.
    pub fn variables(&self) -> impl Iterator<Item = (&'a str, i32, i32)> + '_ {
        self.names.split_terminator('\n').enumerate().map(|(i, n)| {
            let (lo, hi) = self.range(i);
            (n, lo, hi)
        })
    }

    /// The index of the variable called `name`.
    pub fn variable_index(&self, name: &str) -> Option<usize> {
        self.names.split_terminator('\n').position(|n| n == name)
    }

    /// The total number of key bits `L`.
    pub fn key_bits(&self) -> u32 {
        (0..self.num_variables())
            .map(|i| {
                let (lo, hi) = self.range(i);
                digit_bits((hi as i64 - lo as i64 + 1) as u32)
            })
            .sum()
    }

    /// The number of valuations of the mixed-radix space, `∏ r_i` (`None`
    /// past `u64`).
    pub fn valuations(&self) -> Option<u64> {
        (0..self.num_variables()).try_fold(1u64, |acc, i| {
            let (lo, hi) = self.range(i);
            acc.checked_mul((hi as i64 - lo as i64 + 1) as u64)
        })
    }

    /// Bytes of the map's array (dense entries or diagram nodes).
    pub fn map_bytes(&self) -> usize {
        match &self.map {
            EncoderMap::Identity => 0,
            EncoderMap::Dense { entries, .. } => entries.len(),
            EncoderMap::Diagram { nodes, .. } => nodes.len(),
        }
    }

    /// Checks the section against a table of `rows` rows. O(map size).
    ///
    /// Written for code size (it ships in every firmware image): one pass
    /// over the variables computes the space and the key bits, the names
    /// are counted as bytes (their UTF-8 was checked by the decoder), and
    /// dense entries and diagram nodes share one entry reader.
    #[inline(never)]
    pub(crate) fn validate(&self, rows: u32) -> Result<(), TableError> {
        use TableError::{BadEncoder, IndexOutOfRange};
        let v = self.num_variables();
        let names = self.names.as_bytes();
        let lines = names.iter().filter(|&&b| b == b'\n').count();
        if self.ranges.len() != 8 * v
            || v == 0
            || v > MAX_ENCODER_VARIABLES
            || lines != v
            || names.last() != Some(&b'\n')
        {
            return Err(BadEncoder);
        }
        // The space `∏ r_i` in `u32` (`None` past it) and `L`. The space is
        // at most `2^L`, with equality iff every radix is a power of two:
        // so for `L <= 64` it overflows a `u64` (what `valuations` returns
        // `None` for) iff `L == 64` and every radix is a power of two.
        let mut space = Some(1u32);
        let mut key_bits = 0u32;
        let mut powers_of_two = true;
        for i in 0..v {
            let (lo, hi) = self.range(i);
            let span = (hi as u32).wrapping_sub(lo as u32);
            // Radices up to 2^31 keep every digit and radix in a `u32`.
            if hi < lo || span >= 1 << 31 {
                return Err(BadEncoder);
            }
            let radix = span + 1;
            space = space.and_then(|n| n.checked_mul(radix));
            key_bits += digit_bits(radix);
            powers_of_two &= radix.is_power_of_two();
        }
        if key_bits == 64 && powers_of_two {
            return Err(BadEncoder);
        }
        // (entry width, array, number of entries it must hold, diagram?)
        let (w, array, len, diagram) = match &self.map {
            // The index is computed in `u32`: the space must fit.
            EncoderMap::Identity => (4, &[][..], 0, false),
            EncoderMap::Dense { width, entries } => {
                (*width, *entries, space.unwrap_or(0) as usize, false)
            }
            EncoderMap::Diagram { width, nodes, .. } => {
                let n = nodes.len() / (3 * (*width as usize).max(1));
                (*width, *nodes, 3 * n, true)
            }
        };
        if !(w == 2 || w == 4)
            || (if diagram {
                key_bits > MAX_KEY_BITS
            } else {
                space.is_none()
            })
            || len.checked_mul(w as usize) != Some(array.len())
        {
            return Err(BadEncoder);
        }
        // One loop for both maps: a dense entry is checked as a terminal
        // node `(L, entry, 0)` would be.
        let (stride, n) = if diagram { (3, len / 3) } else { (1, len) };
        let root = match self.map {
            EncoderMap::Diagram { root, .. } => root as usize,
            _ => 0,
        };
        if diagram && root >= n {
            return Err(IndexOutOfRange);
        }
        let level = |i: u32| match diagram {
            true => entry_at(array, w, 3 * i as usize),
            false => key_bits,
        };
        for i in 0..n as u32 {
            let at = stride * i as usize + diagram as usize;
            let lv = level(i);
            let lo = entry_at(array, w, at);
            let hi = if diagram {
                entry_at(array, w, at + 1)
            } else {
                0
            };
            if lv > key_bits {
                return Err(BadEncoder);
            }
            if lv == key_bits {
                if lo >= rows && lo != no_row(w) {
                    return Err(IndexOutOfRange);
                }
                if hi != 0 {
                    return Err(BadEncoder);
                }
            } else if lo as usize >= n || hi as usize >= n {
                return Err(IndexOutOfRange);
            } else if level(lo) <= lv || level(hi) <= lv {
                // Levels increase along every edge: after `L` steps every
                // path has reached a terminal.
                return Err(BadEncoder);
            }
        }
        Ok(())
    }

    /// The row of `values` (one value per variable, in order) in a table of
    /// `rows` rows; `rows` itself when the valuation has the wrong length,
    /// is out of range or maps to no row. Constant time (module docs).
    #[inline(always)]
    pub fn row(&self, values: &[i32], rows: u32) -> u32 {
        let v = self.num_variables();
        let mut ok = (values.len() == v) as u32;
        let mut index = 0u32;
        let mut key = 0u64;
        let mut l = 0u32;
        for i in 0..v {
            let (lo, hi) = self.range(i);
            let x = match values.get(i) {
                Some(&x) => x,
                None => lo,
            };
            let inside = ((x >= lo) & (x <= hi)) as u32;
            ok &= inside;
            let radix = (hi as u32).wrapping_sub(lo as u32).wrapping_add(1);
            let digit = select(inside, (x as u32).wrapping_sub(lo as u32), 0);
            index = index.wrapping_mul(radix).wrapping_add(digit);
            let bits = digit_bits(radix);
            l += bits;
            // `bits <= 31`, so the shift is in range; a 0-bit digit is 0.
            key = (key << bits) | digit as u64;
        }
        let r = match &self.map {
            EncoderMap::Identity => index,
            EncoderMap::Dense { width, entries } => entry_at(entries, *width, index as usize),
            EncoderMap::Diagram { width, root, nodes } => {
                let w = *width;
                let mut node = *root;
                // `l` is the key bits `L` (as `key_bits`).
                for level in 0..l {
                    let at = 3 * node as usize;
                    let here = (entry_at(nodes, w, at) == level) as u32;
                    let bit = ((key >> (l - 1 - level)) & 1) as u32;
                    let child = entry_at(nodes, w, at + 1 + bit as usize);
                    node = select(here, child, node);
                }
                entry_at(nodes, w, 3 * node as usize + 1)
            }
        };
        select(ok & (r < rows) as u32, r, rows)
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    //! The loader's check is written for code size; this is the check as it
    //! was first written (straightforward), and a property test that both
    //! accept and refuse exactly the same encoders, with the same error.
    use super::*;
    use proptest::prelude::*;
    use std::string::String;
    use std::vec::Vec;

    fn reference_validate(e: &Encoder<'_>, rows: u32) -> Result<(), TableError> {
        let v = e.num_variables();
        if !e.ranges.len().is_multiple_of(8)
            || v == 0
            || v > MAX_ENCODER_VARIABLES
            || e.names.split_terminator('\n').count() != v
            || !e.names.ends_with('\n')
        {
            return Err(TableError::BadEncoder);
        }
        for i in 0..v {
            let (lo, hi) = e.range(i);
            // Radices up to 2^31 keep every digit and radix in a `u32`.
            if lo > hi || hi as i64 - lo as i64 >= 1 << 31 {
                return Err(TableError::BadEncoder);
            }
        }
        let space = e.valuations().ok_or(TableError::BadEncoder)?;
        let in_rows = |r: u32, width: u8| r < rows || r == no_row(width);
        match &e.map {
            // The index is computed in `u32`: the space must fit.
            EncoderMap::Identity => {
                if space > u32::MAX as u64 {
                    return Err(TableError::BadEncoder);
                }
            }
            EncoderMap::Dense { width, entries } => {
                let (w, n) = (*width, space as usize);
                if !(w == 2 || w == 4)
                    || space > u32::MAX as u64
                    || n.checked_mul(w as usize) != Some(entries.len())
                {
                    return Err(TableError::BadEncoder);
                }
                if (0..n).any(|i| !in_rows(entry_at(entries, w, i), w)) {
                    return Err(TableError::IndexOutOfRange);
                }
            }
            EncoderMap::Diagram { width, root, nodes } => {
                let w = *width;
                let l = e.key_bits();
                if !(w == 2 || w == 4)
                    || l > MAX_KEY_BITS
                    || !nodes.len().is_multiple_of(3 * w as usize)
                {
                    return Err(TableError::BadEncoder);
                }
                let n = nodes.len() / (3 * w as usize);
                if *root as usize >= n {
                    return Err(TableError::IndexOutOfRange);
                }
                let level = |i: usize| entry_at(nodes, w, 3 * i);
                for i in 0..n {
                    let lv = level(i);
                    let (lo, hi) = (entry_at(nodes, w, 3 * i + 1), entry_at(nodes, w, 3 * i + 2));
                    if lv > l {
                        return Err(TableError::BadEncoder);
                    }
                    if lv == l {
                        if !in_rows(lo, w) {
                            return Err(TableError::IndexOutOfRange);
                        }
                        if hi != 0 {
                            return Err(TableError::BadEncoder);
                        }
                        continue;
                    }
                    if lo as usize >= n || hi as usize >= n {
                        return Err(TableError::IndexOutOfRange);
                    }
                    // Levels increase along every edge: after `L` steps
                    // every path has reached a terminal.
                    if level(lo as usize) <= lv || level(hi as usize) <= lv {
                        return Err(TableError::BadEncoder);
                    }
                }
            }
        }
        Ok(())
    }

    /// A small xorshift generator: the cases are derived from one seed so
    /// that most of them are valid or one mistake away from it.
    struct Rng(u64);
    impl Rng {
        fn below(&mut self, n: u64) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0 % n.max(1)
        }
        fn one_in(&mut self, n: u64) -> bool {
            self.below(n) == 0
        }
    }

    /// A random encoder over `rows` rows: names, ranges (mostly small,
    /// sometimes at the limits), a map of the right size with entries in
    /// and around the valid ones, and sometimes one thing wrong.
    fn case(g: &mut Rng, rows: u32) -> (String, Vec<u8>, u8, u8, u32, Vec<u32>) {
        let v = g.below(4) as usize + g.one_in(8) as usize * 30;
        let mut vars = Vec::new();
        for _ in 0..v {
            vars.push(match g.below(12) {
                0 => (i32::MIN, i32::MAX),
                1 => (i32::MIN, -1),
                2 => (0, i32::MAX),
                3 => (5, 4),
                4 => (0, (1 << (g.below(32) as i32)).max(1) - 1),
                _ => {
                    let lo = g.below(7) as i32 - 3;
                    (lo, lo + g.below(4) as i32)
                }
            });
        }
        let mut names = String::new();
        for i in 0..v {
            names.push_str(&std::format!("v{i}\n"));
        }
        match g.below(10) {
            0 => names.push_str("extra\n"),
            1 => {
                names.pop();
            }
            _ => {}
        }
        let ranges: Vec<u8> = vars
            .iter()
            .flat_map(|&(lo, hi)| [lo.to_le_bytes(), hi.to_le_bytes()].concat())
            .collect();
        let space: u64 = vars
            .iter()
            .map(|&(lo, hi)| (hi as i64 - lo as i64 + 1).max(0) as u64)
            .fold(1u64, |a, r| a.saturating_mul(r));
        let l: u32 = vars
            .iter()
            .map(|&(lo, hi)| digit_bits((hi as i64 - lo as i64 + 1) as u32))
            .sum();
        let kind = g.below(3) as u8;
        let width = if g.one_in(20) {
            3
        } else {
            [2, 4][g.below(2) as usize]
        };
        let no = no_row(width);
        let row = |g: &mut Rng| match g.below(8) {
            0 => rows,
            1 => no,
            2 => u32::MAX,
            _ => g.below(rows as u64) as u32,
        };
        let mut array = Vec::new();
        let mut root = 0;
        if kind == 1 && space <= 64 {
            for _ in 0..space {
                array.push(row(g));
            }
        } else if kind == 2 {
            // Nodes by increasing level, children pointing further down.
            let n = 1 + g.below(6) as u32;
            for i in 0..n {
                let level = ((i as u64 * (l as u64 + 1)) / n as u64) as u32;
                let level = if g.one_in(6) {
                    g.below(l as u64 + 2) as u32
                } else {
                    level
                };
                let child = |g: &mut Rng| {
                    let back = g.one_in(8) as u32;
                    i + 1 + g.below((n - i) as u64) as u32 - back
                };
                if level >= l || i + 1 == n {
                    array.extend([l, row(g), g.one_in(8) as u32]);
                } else {
                    array.extend([level, child(g), child(g)]);
                }
            }
            let past = g.one_in(6) as u64;
            root = g.below(n as u64 + past) as u32;
        }
        if g.one_in(8) {
            array.pop();
        }
        (names, ranges, kind, width, root, array)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20000))]
        #[test]
        fn the_compact_check_is_the_reference_check(seed in 1u64.., rows in 1u32..6) {
            let mut g = Rng(seed);
            let (names, ranges, kind, width, root, values) = case(&mut g, rows);
            let array: Vec<u8> = values
                .iter()
                .flat_map(|&x| match width {
                    2 => (x as u16).to_le_bytes().to_vec(),
                    _ => x.to_le_bytes()[..width as usize].to_vec(),
                })
                .collect();
            let map = match kind {
                0 => EncoderMap::Identity,
                1 => EncoderMap::Dense { width, entries: &array },
                _ => EncoderMap::Diagram { width, root, nodes: &array },
            };
            let e = Encoder { names: &names, ranges: &ranges, map };
            prop_assert_eq!(e.validate(rows), reference_validate(&e, rows), "{:?}", e);
        }
    }
}
