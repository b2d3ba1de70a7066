//! Exact decimal numbers for the explicit-model readers (DRN, JSON): a
//! scanner for the bytes of a number, a fast path that is exact where it
//! applies, and a cache of values already read.
//!
//! Exactness is the invariant: every value here is the one
//! `str::parse::<f64>` gives for the same bytes (the correctly rounded
//! double), so a model reads the same through any path. The fast path is
//! Clinger's: a decimal with at most 19 significant digits whose integer
//! mantissa `w` is at most 2^53 and whose power of ten `e` is within
//! ±22 is `w · 10^e` or `w / 10^-e` with both operands exact doubles, and
//! one IEEE multiplication or division is correctly rounded. Anything
//! else goes to the standard library.

#[cfg(doc)]
use super::probs::Probabilities;

/// The exact powers of ten as doubles (10^22 is the last one that is).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The length of the number at the start of `b`: `[+-]? digits [. digits]
/// ([eE] [+-]? digits)?`, with at least one digit before the exponent.
/// `0` when `b` does not start with one. The scan stops at the first byte
/// that cannot continue the number; the caller checks what follows.
#[inline]
pub fn scan_decimal(b: &[u8]) -> usize {
    let mut i = usize::from(matches!(b.first(), Some(b'+' | b'-')));
    let int_start = i;
    while b.get(i).is_some_and(u8::is_ascii_digit) {
        i += 1;
    }
    let mut digits = i - int_start;
    if b.get(i) == Some(&b'.') {
        let frac_start = i + 1;
        let mut j = frac_start;
        while b.get(j).is_some_and(u8::is_ascii_digit) {
            j += 1;
        }
        digits += j - frac_start;
        i = j;
    }
    if digits == 0 {
        return 0;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1 + usize::from(matches!(b.get(i + 1), Some(b'+' | b'-')));
        let exp_start = j;
        while b.get(j).is_some_and(u8::is_ascii_digit) {
            j += 1;
        }
        if j > exp_start {
            i = j;
        }
    }
    i
}

/// The value of a number scanned by [`scan_decimal`] (all of `b`), exactly
/// as `str::parse::<f64>` gives it; `None` if `b` is not such a number.
#[inline]
pub fn parse_decimal(b: &[u8]) -> Option<f64> {
    if b.is_empty() || scan_decimal(b) != b.len() {
        return None;
    }
    fast_path(b).or_else(|| std::str::from_utf8(b).ok()?.parse().ok())
}

/// Clinger's fast path (see the module docs), or `None` where it does not
/// apply.
#[inline]
fn fast_path(b: &[u8]) -> Option<f64> {
    let (negative, mut i) = match b.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let mut w: u64 = 0;
    let mut significant = 0u32;
    let mut exp10: i32 = 0;
    let mut seen_point = false;
    while let Some(&c) = b.get(i) {
        match c {
            b'0'..=b'9' => {
                if w != 0 || c != b'0' {
                    significant += 1;
                    if significant > 19 {
                        return None;
                    }
                    w = w * 10 + u64::from(c - b'0');
                }
                if seen_point {
                    exp10 -= 1;
                }
            }
            b'.' => seen_point = true,
            _ => break,
        }
        i += 1;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        let rest = b.get(i + 1..)?;
        let (sign, digits) = match rest.first() {
            Some(b'-') => (-1, &rest[1..]),
            Some(b'+') => (1, &rest[1..]),
            _ => (1, rest),
        };
        if digits.is_empty() || digits.len() > 4 {
            return None;
        }
        let mut e: i32 = 0;
        for &d in digits {
            e = e * 10 + i32::from(d - b'0');
        }
        exp10 += sign * e;
    }
    if w > 1 << 53 {
        return None;
    }
    let m = w as f64;
    let v = if w == 0 {
        0.0
    } else if (0..=22).contains(&exp10) {
        m * POW10[exp10 as usize]
    } else if (-22..0).contains(&exp10) {
        m / POW10[(-exp10) as usize]
    } else {
        return None;
    };
    Some(if negative { -v } else { v })
}

/// A direct-mapped cache from a number's bytes to a value made from it
/// (the number itself, or its handle interned in one [`Probabilities`]),
/// so that a value repeated in a file (an exported model repeats a few
/// distinct probabilities millions of times) is parsed, and interned,
/// once. A hit compares the whole key, so it returns exactly what parsing
/// the bytes would.
pub struct ValueCache<T> {
    slots: Vec<Slot<T>>,
}

/// One cache entry: the key's length (0: empty) and bytes (zero-padded).
#[derive(Clone, Copy)]
struct Slot<T> {
    len: u8,
    key: [u64; 3],
    value: Option<T>,
}

impl<T: Copy> Default for ValueCache<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy> ValueCache<T> {
    /// Entries (a power of two).
    const SLOTS: usize = 1024;
    /// The longest key cached, in bytes.
    const MAX_KEY: usize = 24;

    /// An empty cache.
    pub fn new() -> Self {
        let empty = Slot {
            len: 0,
            key: [0; 3],
            value: None,
        };
        ValueCache {
            slots: vec![empty; Self::SLOTS],
        }
    }

    /// `make` of the value of the number `b` (as [`parse_decimal`]), or
    /// `None` if `b` is not a number. `make` must be the same function at
    /// every call (a cache interning in a [`Probabilities`] serves that
    /// one only).
    #[inline]
    pub fn get(&mut self, b: &[u8], make: impl FnOnce(f64) -> T) -> Option<T> {
        self.get_in(b, 0, b.len(), make)
    }

    /// [`Self::get`] of `buf[start..end]`; the key is loaded as whole
    /// words from `buf` where it has 24 bytes from `start` on.
    #[inline]
    pub fn get_in(
        &mut self,
        buf: &[u8],
        start: usize,
        end: usize,
        make: impl FnOnce(f64) -> T,
    ) -> Option<T> {
        let len = end - start;
        let b = &buf[start..end];
        if len == 0 || len > Self::MAX_KEY {
            return parse_decimal(b).map(make);
        }
        let key = match buf.get(start..start + 24) {
            Some(window) => {
                let word = |i: usize| {
                    let w =
                        u64::from_le_bytes(window[8 * i..8 * i + 8].try_into().unwrap_or_default());
                    let valid = len.saturating_sub(8 * i).min(8);
                    if valid == 8 {
                        w
                    } else {
                        w & ((1u64 << (8 * valid)) - 1)
                    }
                };
                [word(0), word(1), word(2)]
            }
            None => {
                let mut bytes = [0u8; 24];
                bytes[..len].copy_from_slice(b);
                let word = |i: usize| {
                    u64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().unwrap_or_default())
                };
                [word(0), word(1), word(2)]
            }
        };
        let h = (key[0] ^ key[1].rotate_left(21) ^ key[2].rotate_left(42) ^ len as u64)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let slot = &mut self.slots[(h >> 54) as usize & (Self::SLOTS - 1)];
        if slot.len as usize == len && slot.key == key {
            // A slot with a non-zero length holds a value.
            if let Some(value) = slot.value {
                return Some(value);
            }
        }
        let value = make(parse_decimal(b)?);
        *slot = Slot {
            len: len as u8,
            key,
            value: Some(value),
        };
        Some(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every path gives `str::parse`'s value, bit for bit.
    #[test]
    fn decimals_are_exact() {
        let cases = [
            "0",
            "1",
            "0.5",
            "0.8",
            "0.1",
            "0.09999999999999998",
            "1e-3",
            "2.5E+2",
            "-0.25",
            "+3",
            "0.3333333333333333",
            "123456789012345678901234",
            "1.7976931348623157e308",
            "4.9e-324",
            "5e-324",
            "0.000000000000000000000001",
            "9007199254740993",
            "9007199254740992",
            "00000.1000",
            "1.",
            ".5",
            "1e22",
            "1e23",
            "3e-22",
            "3e-23",
        ];
        for c in cases {
            let std: f64 = c.parse().unwrap();
            assert_eq!(scan_decimal(c.as_bytes()), c.len(), "{c}");
            let ours = parse_decimal(c.as_bytes()).unwrap();
            assert_eq!(ours.to_bits(), std.to_bits(), "{c}");
        }
        for bad in ["", ".", "-", "e5", "1/4", "0x1", "inf", "NaN", "1e", "1..2"] {
            assert_eq!(parse_decimal(bad.as_bytes()), None, "{bad}");
        }
        assert_eq!(scan_decimal(b"0.5 ]"), 3);
        assert_eq!(scan_decimal(b"1e"), 1);
    }

    /// Random decimals of up to 20 digits with exponents: the fast path
    /// agrees with the standard library wherever it applies.
    #[test]
    fn fast_path_agrees_with_std() {
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            let digits = 1 + next() % 20;
            let mut s = String::new();
            for _ in 0..digits {
                s.push(char::from(b'0' + (next() % 10) as u8));
            }
            let point = (next() % (digits + 1)) as usize;
            s.insert(point, '.');
            if next() % 3 == 0 {
                s.push_str(&format!("e{}", next() as i64 % 40));
            }
            if s.starts_with('.') && s.len() == 1 {
                continue;
            }
            let std: f64 = s.parse().unwrap();
            let ours = parse_decimal(s.as_bytes()).unwrap();
            assert_eq!(ours.to_bits(), std.to_bits(), "{s}");
        }
    }

    #[test]
    fn the_cache_returns_what_parsing_returns() {
        let mut probs = crate::model::Probabilities::new();
        let mut cache = ValueCache::new();
        for _ in 0..3 {
            for c in [
                "0.8",
                "0.09999999999999998",
                "0.1",
                "1",
                "0.100",
                "0.0999999999999999800001",
            ] {
                let h = cache.get(c.as_bytes(), |p| probs.intern(p)).unwrap();
                assert_eq!(
                    h.value().to_bits(),
                    c.parse::<f64>().unwrap().to_bits(),
                    "{c}"
                );
            }
        }
        assert!(cache.get(b"1/4", |p| probs.intern(p)).is_none());
        // Keys read from a longer buffer (whole-word loads, masked) hit
        // the entries of the same bytes read alone, and differ from
        // their neighbours.
        let buf = b"0.8 0.09999999999999998 0.1 0.10 1 0.8]";
        let mut at = 0;
        for word in buf.split(|&c| c == b' ' || c == b']') {
            if !word.is_empty() {
                let h = cache
                    .get_in(buf, at, at + word.len(), |p| probs.intern(p))
                    .unwrap();
                let text = std::str::from_utf8(word).unwrap();
                assert_eq!(h.value(), text.parse::<f64>().unwrap(), "{text}");
            }
            at += word.len() + 1;
        }
    }

    /// Odd but valid spellings are read as the standard library reads
    /// them, and what it refuses is refused.
    #[test]
    fn odd_spellings_agree_with_std() {
        for c in [
            "1.e5", "1.", "+.5", ".e5", "1e+5", "-.5", "+1", "1E5", "00.5", "-0", "1e", "e",
        ] {
            assert_eq!(
                parse_decimal(c.as_bytes()).map(f64::to_bits),
                c.parse::<f64>().ok().map(f64::to_bits),
                "{c}"
            );
        }
    }
}
