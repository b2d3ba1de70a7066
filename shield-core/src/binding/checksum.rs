//! Frame checksums the gateway verifies on input and recomputes on the
//! frames it rewrites.

use serde::{Deserialize, Serialize};

use super::layout::Layout;

/// A checksum algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ChecksumKind {
    /// Toyota's 8-bit checksum as implemented by opendbc (`toyota_checksum`):
    /// the data length, plus each byte of the identifier, plus every data
    /// byte except the last, modulo 256. (Used by ACC_CONTROL, STEERING_LKA,
    /// SPEED, ...: the checksum is the last byte.)
    Toyota,
    /// `init` XOR every data byte, with the checksum field's bits cleared.
    Xor,
    /// `init` plus every data byte modulo 256, with the checksum field's bits
    /// cleared.
    Sum,
}

/// A checksum field of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ChecksumSpec {
    /// Where the checksum is stored (at most 8 bits; the result is truncated
    /// to the field's length).
    pub layout: Layout,
    /// The algorithm.
    pub kind: ChecksumKind,
    /// Initial value for [`ChecksumKind::Xor`] and [`ChecksumKind::Sum`].
    pub init: u8,
}

impl ChecksumSpec {
    /// The checksum of a frame with identifier `id` and `len` data bytes
    /// (`data` zero-padded to 8 bytes).
    pub fn compute(&self, id: u32, data: &[u8; 8], len: u8) -> u8 {
        let len = len.min(8) as usize;
        let value = match self.kind {
            ChecksumKind::Toyota => {
                let id_sum = id.to_le_bytes().iter().fold(0u8, |s, b| s.wrapping_add(*b));
                let body = data[..len.saturating_sub(1)]
                    .iter()
                    .fold(0u8, |s, b| s.wrapping_add(*b));
                (len as u8).wrapping_add(id_sum).wrapping_add(body)
            }
            ChecksumKind::Xor | ChecksumKind::Sum => {
                let mut cleared = *data;
                self.layout.insert(&mut cleared, 0);
                let bytes = &cleared[..len];
                if self.kind == ChecksumKind::Xor {
                    bytes.iter().fold(self.init, |s, b| s ^ b)
                } else {
                    bytes.iter().fold(self.init, |s, b| s.wrapping_add(*b))
                }
            }
        };
        let bits = self.layout.len.clamp(1, 8) as u32;
        ((value as u16) & ((1u16 << bits) - 1)) as u8
    }

    /// Whether the frame's stored checksum is right.
    pub fn verify(&self, id: u32, data: &[u8; 8], len: u8) -> bool {
        self.layout.extract(data) == self.compute(id, data, len) as u64
    }

    /// Writes the right checksum into `data`.
    pub fn apply(&self, id: u32, data: &mut [u8; 8], len: u8) {
        let c = self.compute(id, data, len);
        self.layout.insert(data, c as u64);
    }
}
