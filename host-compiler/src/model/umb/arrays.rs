//! The binary arrays of UMB: little-endian CSR offsets (`uint64`), TO1
//! mappings (`uint32`, `uint64`, probabilities) and bit sets, decoded
//! with their lengths checked against the counts of the index, and
//! encoded for the writer.

use super::index::ProbType;
use super::Fail;

/// The `n`-th little-endian `u64` of `bytes` (the caller checked the length).
fn u64_at(bytes: &[u8], n: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[n * 8..n * 8 + 8]);
    u64::from_le_bytes(b)
}

/// Checks that `member` has `expected` bytes (`what` says why).
pub fn check_len(member: &str, bytes: &[u8], expected: u64, what: &str) -> Result<(), Fail> {
    if bytes.len() as u64 != expected {
        return Err(Fail::new(format!(
            "has {} bytes, expected {expected} ({what})",
            bytes.len()
        ))
        .member(member));
    }
    Ok(())
}

/// A CSR file of `n + 1` offsets into `targets` entries: starts at 0,
/// never decreases, ends at `targets`. Returned as `u32` (the caller
/// bounded `targets` to `u32::MAX`).
pub fn csr(member: &str, bytes: &[u8], n: u64, targets: u64, what: &str) -> Result<Vec<u32>, Fail> {
    check_len(
        member,
        bytes,
        (n + 1).saturating_mul(8),
        &format!("{n} + 1 uint64 offsets, one per {what} and the end"),
    )?;
    let len = n as usize + 1;
    let mut out = Vec::with_capacity(len);
    let mut prev = 0u64;
    for i in 0..len {
        let v = u64_at(bytes, i);
        if i == 0 && v != 0 {
            return Err(Fail::new(format!("the first offset is {v}, not 0")).member(member));
        }
        if v < prev {
            return Err(Fail::new(format!(
                "offset {i} is {v}, less than offset {} ({prev}): the ranges must follow each other",
                i - 1
            ))
            .member(member));
        }
        if v > targets {
            return Err(Fail::new(format!(
                "offset {i} is {v}, beyond the {targets} entries it indexes"
            ))
            .member(member));
        }
        prev = v;
        out.push(v as u32);
    }
    if prev != targets {
        return Err(Fail::new(format!(
            "the last offset is {prev}, but there are {targets} entries to cover"
        ))
        .member(member));
    }
    Ok(out)
}

/// A checked TO1 file of `uint64` values below a bound, read in place
/// (no copy: a model's targets are its largest array).
#[derive(Debug, Clone, Copy)]
pub struct Targets<'a>(&'a [u8]);

impl Targets<'_> {
    /// Value `i` (below the bound, so it fits a `u32`).
    pub fn get(&self, i: usize) -> u32 {
        u64_at(self.0, i) as u32
    }
}

/// A TO1 file of `n` `uint64` values, each below `bound` (`what` names
/// them; the caller bounded `bound` to `u32::MAX`).
pub fn indices_u64<'a>(
    member: &str,
    bytes: &'a [u8],
    n: u64,
    bound: u64,
    what: &str,
) -> Result<Targets<'a>, Fail> {
    check_len(
        member,
        bytes,
        n.saturating_mul(8),
        &format!("{n} uint64 values"),
    )?;
    for i in 0..n as usize {
        let v = u64_at(bytes, i);
        if v >= bound {
            return Err(Fail::new(format!(
                "entry {i} is {v}, but there are only {bound} {what}"
            ))
            .member(member));
        }
    }
    Ok(Targets(bytes))
}

/// A TO1 file of `n` `uint32` values, each below `bound`.
pub fn indices_u32(
    member: &str,
    bytes: &[u8],
    n: u64,
    bound: u64,
    what: &str,
) -> Result<Vec<u32>, Fail> {
    check_len(
        member,
        bytes,
        n.saturating_mul(4),
        &format!("{n} uint32 values"),
    )?;
    let mut out = Vec::with_capacity(n as usize);
    for (i, c) in bytes.chunks_exact(4).enumerate() {
        let v = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if u64::from(v) >= bound {
            return Err(Fail::new(format!(
                "entry {i} is {v}, but there are only {bound} {what}"
            ))
            .member(member));
        }
        out.push(v);
    }
    Ok(out)
}

/// The number of bytes of a bit set over `n` entries (whole `uint64`s).
pub fn bitset_bytes(n: u64) -> u64 {
    n.div_ceil(64) * 8
}

/// A bit set over `n` entries as `u64` words (bit `i` of the set is bit
/// `i % 64` of word `i / 64`); the padding bits past `n` are cleared.
pub fn bitset(member: &str, bytes: &[u8], n: u64) -> Result<Vec<u64>, Fail> {
    check_len(
        member,
        bytes,
        bitset_bytes(n),
        &format!("a bit set over {n} entries, padded to whole uint64s"),
    )?;
    let words = n.div_ceil(64) as usize;
    let mut out: Vec<u64> = (0..words).map(|w| u64_at(bytes, w)).collect();
    if !n.is_multiple_of(64) {
        if let Some(last) = out.last_mut() {
            *last &= (1u64 << (n % 64)) - 1;
        }
    }
    Ok(out)
}

/// One probability as read: a point or an interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prob {
    /// An exact probability.
    Point(f64),
    /// An interval of probabilities.
    Interval(f64, f64),
}

/// A little-endian two's-complement integer of `b.len()` bytes as `f64`
/// (`signed`: numerator; else a denominator), or `None` when it does not
/// fit 64 bits.
fn int_of(b: &[u8], signed: bool) -> Option<f64> {
    let (low, high) = b.split_at(b.len().min(8));
    let mut w = [0u8; 8];
    w[..low.len()].copy_from_slice(low);
    if signed && low.len() < 8 && low.last().is_some_and(|&x| x & 0x80 != 0) {
        for x in &mut w[low.len()..] {
            *x = 0xFF;
        }
    }
    let v = u64::from_le_bytes(w);
    let negative = signed && (v >> 63) == 1;
    let fill = if negative { 0xFF } else { 0 };
    if high.iter().any(|&x| x != fill) {
        return None;
    }
    Some(if signed { v as i64 as f64 } else { v as f64 })
}

/// A rational `num / den` stored in `b` (two halves), as `f64`.
fn rational(b: &[u8]) -> Result<f64, String> {
    let (n, d) = b.split_at(b.len() / 2);
    let (Some(n), Some(d)) = (int_of(n, true), int_of(d, false)) else {
        return Err("a rational whose numerator or denominator does not fit 64 bits".to_string());
    };
    if d == 0.0 {
        return Err(format!("the rational {n}/0"));
    }
    Ok(n / d)
}

/// The branch probabilities of `branch-to-probability.bin`, decoded in
/// place, one at a time.
#[derive(Debug, Clone, Copy)]
pub struct Probs<'a> {
    bytes: &'a [u8],
    ty: ProbType,
    width: usize,
}

impl Probs<'_> {
    /// Branch `i`'s probability (`i` below the count the file was checked
    /// for); an error for a rational that does not fit or divides by 0.
    pub fn get(&self, i: usize) -> Result<Prob, String> {
        let b = &self.bytes[i * self.width..(i + 1) * self.width];
        let f = |b: &[u8]| {
            let mut w = [0u8; 8];
            w.copy_from_slice(b);
            f64::from_le_bytes(w)
        };
        Ok(match self.ty {
            ProbType::Double => Prob::Point(f(b)),
            ProbType::DoubleInterval => Prob::Interval(f(&b[..8]), f(&b[8..])),
            ProbType::Rational { .. } => Prob::Point(rational(b)?),
            ProbType::RationalInterval { .. } => {
                let (lo, hi) = b.split_at(b.len() / 2);
                Prob::Interval(rational(lo)?, rational(hi)?)
            }
        })
    }
}

/// The `n` branch probabilities of `branch-to-probability.bin`, of type `ty`.
pub fn probabilities<'a>(
    member: &str,
    bytes: &'a [u8],
    n: u64,
    ty: ProbType,
) -> Result<Probs<'a>, Fail> {
    let width = ty.bytes();
    check_len(
        member,
        bytes,
        n.saturating_mul(width),
        &format!("{n} values of {width} bytes"),
    )?;
    Ok(Probs {
        bytes,
        ty,
        width: width as usize,
    })
}

/// `values` as little-endian `uint64`s.
pub fn put_u64s(values: impl IntoIterator<Item = u64>) -> Vec<u8> {
    values.into_iter().flat_map(u64::to_le_bytes).collect()
}

/// `values` as little-endian `uint32`s.
pub fn put_u32s(values: impl IntoIterator<Item = u32>) -> Vec<u8> {
    values.into_iter().flat_map(u32::to_le_bytes).collect()
}

/// `values` as little-endian doubles.
pub fn put_f64s(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_le_bytes).collect()
}

/// A bit set over `n` entries (words as in [`bitset`]), padded to whole
/// `uint64`s.
pub fn put_bitset(words: &[u64], n: u64) -> Vec<u8> {
    let count = n.div_ceil(64) as usize;
    put_u64s((0..count).map(|w| words.get(w).copied().unwrap_or(0)))
}

/// Strings as a CSR of byte offsets and the bytes (`string-mapping.bin`,
/// `strings.bin`).
pub fn put_strings<'a>(strings: impl IntoIterator<Item = &'a str>) -> (Vec<u8>, Vec<u8>) {
    let mut offsets = vec![0u64];
    let mut bytes = Vec::new();
    for s in strings {
        bytes.extend_from_slice(s.as_bytes());
        offsets.push(bytes.len() as u64);
    }
    (put_u64s(offsets), bytes)
}

/// The `n` strings of a string table: `mapping` a CSR of byte offsets
/// into `strings`, each range valid UTF-8.
pub fn strings(
    mapping_member: &str,
    mapping: &[u8],
    strings_member: &str,
    strings: &[u8],
    n: u64,
) -> Result<Vec<String>, Fail> {
    let offsets = csr(mapping_member, mapping, n, strings.len() as u64, "string")?;
    let mut out = Vec::with_capacity(n as usize);
    for (i, w) in offsets.windows(2).enumerate() {
        let b = &strings[w[0] as usize..w[1] as usize];
        let s = std::str::from_utf8(b).map_err(|_| {
            Fail::new(format!("string {i} is not valid UTF-8")).member(strings_member)
        })?;
        out.push(s.to_string());
    }
    Ok(out)
}

/// Bits `pos..pos + len` (`len ≤ 64`) of the little-endian number `bytes`.
pub fn bits(bytes: &[u8], pos: usize, len: usize) -> u64 {
    let mut v = 0u64;
    for k in 0..len {
        let bit = pos + k;
        if (bytes[bit / 8] >> (bit % 8)) & 1 == 1 {
            v |= 1 << k;
        }
    }
    v
}
