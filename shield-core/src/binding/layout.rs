//! Where a signal sits in a frame, with DBC semantics.
//!
//! Bit numbering follows DBC files: bit `8 * i + j` is bit `j` (0 = least
//! significant) of data byte `i`.
//!
//! * **Intel** (`@1`, little endian): the start bit is the signal's least
//!   significant bit; the signal continues towards higher bit numbers.
//! * **Motorola** (`@0`, big endian): the start bit is the signal's most
//!   significant bit; the signal continues towards lower bits of the same
//!   byte and then into the *next* byte from its bit 7 (the "sawtooth").
//!
//! Both cases become one shift and one mask: Intel signals are contiguous in
//! the little-endian reading of the eight data bytes, Motorola signals in the
//! big-endian reading. In the big-endian word, DBC bit `8 * i + j` has
//! position `8 * (7 - i) + j`.

use serde::{Deserialize, Serialize};

/// The byte order of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ByteOrder {
    /// Little endian (`@1` in DBC).
    Intel,
    /// Big endian (`@0` in DBC).
    Motorola,
}

/// The layout of a signal in a frame: start bit, length, byte order and
/// signedness, exactly as in a DBC `SG_` line (`start|len@order sign`).
/// Scaling (factor, offset) is applied on the host; the target works on raw
/// values only, so it never needs floating point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Layout {
    /// The DBC start bit (LSB for Intel, MSB for Motorola).
    pub start: u8,
    /// Length in bits, `1..=64`.
    pub len: u8,
    /// Byte order.
    pub order: ByteOrder,
    /// Two's-complement signed (`-` in DBC) or unsigned (`+`).
    pub signed: bool,
}

impl Layout {
    /// The position of the signal's least significant bit in the
    /// little-endian (Intel) or big-endian (Motorola) 64-bit reading of the
    /// frame data, or `None` when the signal does not fit in `frame_len`
    /// bytes.
    pub fn lsb_position(&self, frame_len: u8) -> Option<u32> {
        let len = self.len as u32;
        let start = self.start as u32;
        let frame_bits = 8 * frame_len.min(8) as u32;
        if len == 0 || len > 64 || start >= 64 {
            return None;
        }
        match self.order {
            ByteOrder::Intel => (start + len <= frame_bits).then_some(start),
            ByteOrder::Motorola => {
                let msb = 8 * (7 - start / 8) + start % 8;
                let lsb = (msb + 1).checked_sub(len)?;
                // Bytes at index >= frame_len occupy the low positions of the
                // big-endian word.
                (lsb >= 64 - frame_bits).then_some(lsb)
            }
        }
    }

    /// Whether the signal lies within the first `frame_len` bytes.
    pub fn fits(&self, frame_len: u8) -> bool {
        self.lsb_position(frame_len).is_some()
    }

    /// The mask of `len` low bits: the values the signal can carry.
    ///
    /// ```
    /// use shield_core::binding::{ByteOrder, Layout};
    /// let counter = Layout { start: 8, len: 4, order: ByteOrder::Intel, signed: false };
    /// assert_eq!(counter.mask(), 0xF);
    /// ```
    #[inline(always)]
    pub fn mask(&self) -> u64 {
        // `len` is in 1..=64 for a validated layout; the `min`/`max` keep the
        // shift in range for any value without a branch.
        u64::MAX >> (64 - (self.len as u32).clamp(1, 64))
    }

    /// The 64-bit reading of `data` in this signal's byte order, and the
    /// shift of the signal in it. A layout that does not fit 8 bytes reads 0.
    #[inline(always)]
    fn word(&self, data: &[u8; 8]) -> (u64, u32) {
        let shift = self.lsb_position(8).unwrap_or(0);
        let word = match self.order {
            ByteOrder::Intel => u64::from_le_bytes(*data),
            ByteOrder::Motorola => u64::from_be_bytes(*data),
        };
        (word, shift)
    }

    /// The raw bits of the signal (zero-extended, `len` low bits).
    pub fn extract(&self, data: &[u8; 8]) -> u64 {
        let (word, shift) = self.word(data);
        (word >> shift) & self.mask()
    }

    /// The raw value: [`extract`](Layout::extract), sign-extended for
    /// signed signals. (Unsigned signals of 64 bits wrap; the host compiler
    /// refuses to bind them.)
    pub fn decode(&self, data: &[u8; 8]) -> i64 {
        let bits = self.extract(data);
        let sh = 64 - (self.len as u32).clamp(1, 64);
        let signed = ((bits << sh) as i64) >> sh;
        let unsigned = bits as i64;
        // Branch-free choice on a table constant.
        let m = 0i64.wrapping_sub(self.signed as i64);
        (signed & m) | (unsigned & !m)
    }

    /// Writes the `len` low bits of `raw` into `data`, leaving every other
    /// bit unchanged.
    pub fn insert(&self, data: &mut [u8; 8], raw: u64) {
        let (word, shift) = self.word(data);
        let mask = self.mask() << shift;
        let word = (word & !mask) | ((raw << shift) & mask);
        *data = match self.order {
            ByteOrder::Intel => word.to_le_bytes(),
            ByteOrder::Motorola => word.to_be_bytes(),
        };
    }

    /// The smallest and largest raw value of the signal.
    pub fn raw_range(&self) -> (i128, i128) {
        let len = (self.len as u32).clamp(1, 64);
        if self.signed {
            (-(1i128 << (len - 1)), (1i128 << (len - 1)) - 1)
        } else {
            (0, (1i128 << len) - 1)
        }
    }
}
