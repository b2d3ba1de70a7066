//! Where a signal sits in a message, with DBC, MAVLink and DSDL semantics.
//!
//! A layout reads an 8-byte **window** of the message's payload, starting
//! at byte [`Layout::offset`] (always 0 on CAN, where the payload is the
//! frame's eight data bytes; a MAVLink or DroneCAN field's window starts
//! at the field's first byte). Bytes of the window past the payload read
//! as zero and are never written.
//!
//! Bit numbering in the window follows DBC files: bit `8 * i + j` is bit
//! `j` (0 = least significant) of window byte `i`.
//!
//! * **Intel** (`@1`, little endian): the start bit is the signal's least
//!   significant bit; the signal continues towards higher bit numbers.
//!   MAVLink fields are Intel signals at bit 0 of their window.
//! * **Motorola** (`@0`, big endian): the start bit is the signal's most
//!   significant bit; the signal continues towards lower bits of the same
//!   byte and then into the *next* byte from its bit 7 (the "sawtooth").
//! * **Dsdl** (DroneCAN, UAVCAN v0): the window is a bit stream read most
//!   significant bit first, and `start` is the field's position in it
//!   (`0..8`: its DSDL bit offset modulo 8). The value's little-endian
//!   bytes follow one another in the stream, each most significant bit
//!   first, the last one holding only the bits that are left: the rule of
//!   `libcanard`'s `canardDecodeScalar` ([`crate::dronecan::Fields`]).
//!
//! Intel and Motorola become one shift and one mask: Intel signals are
//! contiguous in the little-endian reading of the window, Motorola signals
//! in the big-endian reading. In the big-endian word, DBC bit `8 * i + j`
//! has position `8 * (7 - i) + j`. A Dsdl field is at most eight such
//! chunks of the big-endian reading.
//!
//! **Floating-point fields** ([`Layout::float`]: IEEE 754 binary16 or
//! binary32, as MAVLink's `float` and DSDL's `float16`/`float32`) decode to
//! an order-preserving integer, the *float key*: `+m` for a non-negative
//! value whose bits without the sign are `m`, `-m` for a negative one. For
//! two non-NaN values `x < y` exactly when `key(x) < key(y)` (and `-0` and
//! `+0` both have key 0), so the host converts physical thresholds into key
//! thresholds and the target compares integers: it never uses floating
//! point. A NaN field is no value: the gateway refuses the message
//! ([`Layout::is_nan`]).

use serde::{Deserialize, Serialize};

/// The byte order of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ByteOrder {
    /// Little endian (`@1` in DBC; MAVLink).
    Intel,
    /// Big endian (`@0` in DBC).
    Motorola,
    /// The DSDL bit stream of DroneCAN (see the module documentation).
    Dsdl,
}

/// The layout of a signal in a message: the window's first byte, start
/// bit, length, byte order, signedness and whether it is a float. On CAN
/// this is exactly a DBC `SG_` line (`start|len@order sign`) with offset 0.
/// Scaling (factor, offset) is applied on the host; the target works on raw
/// values only, so it never needs floating point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Layout {
    /// The DBC start bit (LSB for Intel, MSB for Motorola), or the field's
    /// position in the window's bit stream (Dsdl).
    pub start: u8,
    /// Length in bits, `1..=64`.
    pub len: u8,
    /// Byte order.
    pub order: ByteOrder,
    /// Two's-complement signed (`-` in DBC) or unsigned (`+`).
    pub signed: bool,
    /// The payload byte the 8-byte window starts at (0 on CAN).
    pub offset: u8,
    /// An IEEE 754 binary16 (`len` 16) or binary32 (`len` 32) field,
    /// decoded to its float key (see the module documentation).
    pub float: bool,
}

impl Layout {
    /// A DBC signal of a CAN frame (window at byte 0, integer).
    ///
    /// ```
    /// use shield_core::binding::{ByteOrder, Layout};
    /// let speed = Layout::dbc(40, 16, ByteOrder::Motorola, false);
    /// assert_eq!(speed.offset, 0);
    /// assert!(speed.fits(8) && !speed.fits(5));
    /// ```
    pub const fn dbc(start: u8, len: u8, order: ByteOrder, signed: bool) -> Layout {
        Layout {
            start,
            len,
            order,
            signed,
            offset: 0,
            float: false,
        }
    }

    /// The position of the signal's least significant bit in the
    /// little-endian (Intel) or big-endian (Motorola) 64-bit reading of the
    /// window, or `None` when the signal does not fit in the first
    /// `payload_len` bytes of the payload. For Dsdl, the position of the
    /// field's first stream bit counted from the big-endian word's top (its
    /// `start`).
    pub fn lsb_position(&self, payload_len: u8) -> Option<u32> {
        let len = self.len as u32;
        let start = self.start as u32;
        let window = (payload_len as u32).checked_sub(self.offset as u32)?.min(8);
        let window_bits = 8 * window;
        if len == 0 || len > 64 || start >= 64 {
            return None;
        }
        if self.float && (len != 16 && len != 32 || self.signed) {
            return None;
        }
        match self.order {
            ByteOrder::Intel => (start + len <= window_bits).then_some(start),
            ByteOrder::Motorola => {
                let msb = 8 * (7 - start / 8) + start % 8;
                let lsb = (msb + 1).checked_sub(len)?;
                // Bytes at index >= window occupy the low positions of the
                // big-endian word.
                (lsb >= 64 - window_bits).then_some(lsb)
            }
            ByteOrder::Dsdl => (start + len <= window_bits).then_some(start),
        }
    }

    /// Whether the signal lies within the first `payload_len` bytes (and is
    /// a well-formed layout: a float is an unsigned-read field of 16 or 32
    /// bits).
    pub fn fits(&self, payload_len: u8) -> bool {
        self.lsb_position(payload_len).is_some()
    }

    /// The mask of `len` low bits: the values the signal can carry.
    ///
    /// ```
    /// use shield_core::binding::{ByteOrder, Layout};
    /// let counter = Layout::dbc(8, 4, ByteOrder::Intel, false);
    /// assert_eq!(counter.mask(), 0xF);
    /// ```
    #[inline(always)]
    pub fn mask(&self) -> u64 {
        // `len` is in 1..=64 for a validated layout; the clamp keeps the
        // shift in range for any value without a branch.
        u64::MAX >> (64 - (self.len as u32).clamp(1, 64))
    }

    /// The window: payload bytes `offset..offset + 8`, zero past the
    /// payload. (A CAN frame's padded data is the whole window: one copy.)
    #[inline(always)]
    fn window(&self, data: &[u8]) -> [u8; 8] {
        let o = self.offset as usize;
        match data.get(o..o.wrapping_add(8)) {
            Some(w) => {
                let mut out = [0u8; 8];
                out.copy_from_slice(w);
                out
            }
            None => {
                let mut out = [0u8; 8];
                for (i, b) in out.iter_mut().enumerate() {
                    *b = data.get(o.wrapping_add(i)).copied().unwrap_or(0);
                }
                out
            }
        }
    }

    /// Writes `window` back over the payload bytes it covers.
    #[inline(always)]
    fn put_window(&self, data: &mut [u8], window: [u8; 8]) {
        let o = self.offset as usize;
        match data.get_mut(o..o.wrapping_add(8)) {
            Some(w) => w.copy_from_slice(&window),
            None => {
                for (i, b) in window.iter().enumerate() {
                    if let Some(slot) = data.get_mut(o.wrapping_add(i)) {
                        *slot = *b;
                    }
                }
            }
        }
    }

    /// The 64-bit reading of the window in this signal's byte order (Dsdl:
    /// big endian), and the shift of the signal in it (Intel, Motorola).
    #[inline(always)]
    fn word(&self, window: &[u8; 8]) -> (u64, u32) {
        let shift = self
            .lsb_position(8u8.saturating_add(self.offset))
            .unwrap_or(0);
        let word = match self.order {
            ByteOrder::Intel => u64::from_le_bytes(*window),
            ByteOrder::Motorola | ByteOrder::Dsdl => u64::from_be_bytes(*window),
        };
        (word, shift)
    }

    /// The `k`-th byte-sized chunk of a Dsdl field: its width (`0..=8`) and
    /// its shift in the big-endian word.
    #[inline(always)]
    fn dsdl_chunk(&self, k: u32) -> (u32, u32) {
        let len = (self.len as u32).clamp(1, 64);
        let width = len.saturating_sub(8 * k).min(8);
        // Stream bit p is bit 63 - p of the big-endian word; the chunk
        // covers stream bits start + 8k .. start + 8k + width.
        let end = (self.start as u32 + 8 * k + width).min(64);
        (width, 64 - end)
    }

    /// The raw bits of the signal (zero-extended, `len` low bits).
    pub fn extract(&self, data: &[u8]) -> u64 {
        let window = self.window(data);
        let (word, shift) = self.word(&window);
        match self.order {
            ByteOrder::Intel | ByteOrder::Motorola => (word >> shift) & self.mask(),
            ByteOrder::Dsdl => {
                let mut value = 0u64;
                for k in 0..8 {
                    let (width, at) = self.dsdl_chunk(k);
                    let m = (1u64 << width) - 1;
                    value |= ((word >> at) & m) << (8 * k);
                }
                value & self.mask()
            }
        }
    }

    /// The raw value: [`extract`](Layout::extract), sign-extended for
    /// signed signals, or the float key for floats. (Unsigned signals of 64
    /// bits wrap; the host compiler refuses to bind them.)
    pub fn decode(&self, data: &[u8]) -> i64 {
        let bits = self.extract(data);
        if self.float {
            // A table constant: integer signals (every CAN signal) do not
            // pay for the key (the per-frame budget, docs/firmware.md).
            return self.float_key(bits);
        }
        let sh = 64 - (self.len as u32).clamp(1, 64);
        let signed = ((bits << sh) as i64) >> sh;
        let unsigned = bits as i64;
        // Branch-free choice on a table constant.
        let m = 0i64.wrapping_sub(self.signed as i64);
        (signed & m) | (unsigned & !m)
    }

    /// The float key of the raw bits `bits` of this float field: `+m` or
    /// `-m`, with `m` the bits below the sign bit. The host converts
    /// thresholds with it, so both sides order values identically.
    ///
    /// ```
    /// use shield_core::binding::{ByteOrder, Layout};
    /// let vx = Layout { float: true, ..Layout::dbc(0, 32, ByteOrder::Intel, false) };
    /// let key = |x: f32| vx.float_key(u64::from(x.to_bits()));
    /// assert!(key(-2.5) < key(-0.0) && key(-0.0) == key(0.0) && key(0.0) < key(1e-30));
    /// assert!(key(1.0) < key(f32::INFINITY));
    /// ```
    #[inline(always)]
    pub fn float_key(&self, bits: u64) -> i64 {
        let len = (self.len as u32).clamp(2, 64);
        let sign = (bits >> (len - 1)) & 1;
        let magnitude = (bits & (self.mask() >> 1)) as i64;
        let m = 0i64.wrapping_sub(sign as i64);
        (magnitude.wrapping_neg() & m) | (magnitude & !m)
    }

    /// Whether a float field holds a NaN (always false for integers).
    #[inline(always)]
    pub fn is_nan(&self, data: &[u8]) -> bool {
        if !self.float {
            // A table constant: an integer field is never NaN, and the
            // gateway asks for every signal of every frame, so it does not
            // read the field (the per-frame budget, docs/firmware.md).
            return false;
        }
        let bits = self.extract(data);
        let magnitude = bits & (self.mask() >> 1);
        // The all-ones exponent with a zero mantissa is infinity; above it
        // is NaN (binary32: 8 exponent bits, binary16: 5).
        let infinity = if self.len == 16 { 0x7c00 } else { 0x7f80_0000 };
        magnitude > infinity
    }

    /// Writes the `len` low bits of `raw` into `data`, leaving every other
    /// bit unchanged. (For a float field `raw` is the IEEE bits.)
    pub fn insert(&self, data: &mut [u8], raw: u64) {
        let window = self.window(data);
        let (word, shift) = self.word(&window);
        let word = match self.order {
            ByteOrder::Intel | ByteOrder::Motorola => {
                let mask = self.mask() << shift;
                (word & !mask) | ((raw << shift) & mask)
            }
            ByteOrder::Dsdl => {
                let mut word = word;
                for k in 0..8 {
                    let (width, at) = self.dsdl_chunk(k);
                    let m = (1u64 << width) - 1;
                    let chunk = (raw >> (8 * k)) & m;
                    word = (word & !(m << at)) | (chunk << at);
                }
                word
            }
        };
        let bytes = match self.order {
            ByteOrder::Intel => word.to_le_bytes(),
            ByteOrder::Motorola | ByteOrder::Dsdl => word.to_be_bytes(),
        };
        self.put_window(data, bytes);
    }

    /// The smallest and largest raw value of the signal (for a float: of
    /// its key).
    pub fn raw_range(&self) -> (i128, i128) {
        let len = (self.len as u32).clamp(1, 64);
        if self.signed || self.float {
            (
                -(1i128 << (len - 1)) + self.float as i128,
                (1i128 << (len - 1)) - 1,
            )
        } else {
            (0, (1i128 << len) - 1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dronecan::{float16_to_f32, Fields, FieldsMut};
    use proptest::prelude::*;

    fn dsdl(bit: usize, len: u8) -> Layout {
        Layout {
            offset: (bit / 8) as u8,
            ..Layout::dbc((bit % 8) as u8, len, ByteOrder::Dsdl, false)
        }
    }

    proptest! {
        /// A DSDL layout reads and writes what `dronecan::Fields` (the
        /// transport's own reader, checked against pydronecan) does.
        #[test]
        fn dsdl_layouts_agree_with_the_dronecan_fields(
            payload in proptest::collection::vec(any::<u8>(), 1..64),
            bit in 0usize..512,
            len in 1u8..=56,
            value in any::<u64>(),
        ) {
            let l = dsdl(bit, len);
            let fits = bit + len as usize <= payload.len() * 8;
            prop_assert_eq!(l.fits(payload.len() as u8), fits && bit / 8 < 256);
            if !l.fits(payload.len() as u8) {
                return Ok(());
            }
            prop_assert_eq!(Some(l.extract(&payload)), Fields(&payload).uint(bit, len));
            let mut ours = payload.clone();
            let mut theirs = payload.clone();
            l.insert(&mut ours, value);
            prop_assert!(FieldsMut(&mut theirs).set_uint(bit, len, value));
            prop_assert_eq!(ours, theirs);
        }

        /// An Intel layout at a byte offset is the little-endian value
        /// there (MAVLink fields), zero past the payload.
        #[test]
        fn windows_read_little_endian_fields_at_their_offset(
            payload in proptest::collection::vec(any::<u8>(), 1..255),
            offset in 0u8..255,
            bytes in 1u8..=8,
        ) {
            let l = Layout { offset, ..Layout::dbc(0, 8 * bytes, ByteOrder::Intel, false) };
            let o = offset as usize;
            let mut want = [0u8; 8];
            for (i, w) in want.iter_mut().take(bytes as usize).enumerate() {
                *w = payload.get(o + i).copied().unwrap_or(0);
            }
            prop_assert_eq!(l.extract(&payload), u64::from_le_bytes(want));
            prop_assert_eq!(l.fits(payload.len() as u8), o + bytes as usize <= payload.len());
        }

        /// Float keys order values as the floats do (binary32 and binary16).
        #[test]
        fn float_keys_order_values(a in any::<u32>(), b in any::<u32>()) {
            let l32 = Layout { float: true, ..Layout::dbc(0, 32, ByteOrder::Intel, false) };
            let (x, y) = (f32::from_bits(a), f32::from_bits(b));
            if !x.is_nan() && !y.is_nan() {
                let (kx, ky) = (l32.float_key(a.into()), l32.float_key(b.into()));
                prop_assert_eq!(x.partial_cmp(&y), kx.partial_cmp(&ky), "{} {}", x, y);
            }
            prop_assert_eq!(l32.is_nan(&a.to_le_bytes()), x.is_nan());
            let l16 = Layout { float: true, ..Layout::dbc(0, 16, ByteOrder::Intel, false) };
            let (h, k) = (a as u16, b as u16);
            let (x, y) = (float16_to_f32(h), float16_to_f32(k));
            if !x.is_nan() && !y.is_nan() {
                let (kx, ky) = (l16.float_key(h.into()), l16.float_key(k.into()));
                prop_assert_eq!(x.partial_cmp(&y), kx.partial_cmp(&ky), "{} {}", x, y);
            }
            prop_assert_eq!(l16.is_nan(&h.to_le_bytes()), x.is_nan());
        }
    }
}
