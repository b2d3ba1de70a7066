//! The fixed-width header in front of every table.
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0  | 4 | magic `b"SHLD"` |
//! | 4  | 2 | format version (`u16`, currently 3) |
//! | 6  | 2 | flags (`u16`, see [`flags`]) |
//! | 8  | 4 | body length in bytes (`u32`) |
//! | 12 | 4 | CRC-32 of the body (`u32`) |
//! | 16 | 8 | fingerprint of the sources (`u64`) |
//! | 24 | 4 | compiler version: major `u8`, minor `u8`, patch `u16` |
//! | 28 | 4 | CRC-32 of bytes 0..28 (`u32`) |
//!
//! All fields are little-endian. `docs/table-format.md` is the full
//! specification.

use crate::bytes::u64_le;
use crate::crc32::crc32;
use crate::TableError;

/// The magic number at offset 0.
pub const MAGIC: [u8; 4] = *b"SHLD";
/// The format version this crate writes and reads.
pub const FORMAT_VERSION: u16 = 3;
/// The size of the header in bytes.
pub const HEADER_LEN: usize = 32;
/// The size of the Ed25519 signature trailer present when [`flags::SIGNED`] is set.
pub const SIGNATURE_LEN: usize = 64;

/// Header flag bits. Bits not listed here must be zero.
pub mod flags {
    /// The body carries the quantitative section (per-action safety values).
    pub const QUANT: u16 = 1 << 0;
    /// The body carries the agent section (a per-agent table of a multi-agent shield).
    pub const AGENT: u16 = 1 << 1;
    /// The body carries the CAN binding section.
    pub const BINDING: u16 = 1 << 2;
    /// A 64-byte Ed25519 signature over header and body follows the body.
    pub const SIGNED: u16 = 1 << 3;
    /// The body ends with the 12-byte security section (security version,
    /// key id, product id; [`crate::security`]) after its postcard encoding.
    pub const SECURITY: u16 = 1 << 4;
    /// Every flag bit this version defines.
    pub const KNOWN: u16 = QUANT | AGENT | BINDING | SIGNED | SECURITY;
}

/// The decoded header of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Header {
    /// Format version ([`FORMAT_VERSION`]).
    pub version: u16,
    /// Flag bits, see [`flags`].
    pub flags: u16,
    /// Body length in bytes.
    pub body_len: u32,
    /// CRC-32 of the body.
    pub body_crc: u32,
    /// 64-bit fingerprint of the model, formula and options the table was compiled from.
    pub fingerprint: u64,
    /// Version of the compiler that wrote the table: `(major, minor, patch)`.
    pub compiler_version: (u8, u8, u16),
}

impl Header {
    /// Parses and checks the header at the start of `bytes`: length, magic,
    /// header CRC, version and flags. The body is not looked at.
    pub fn parse(bytes: &[u8]) -> Result<Header, TableError> {
        let Some(h) = bytes.get(..HEADER_LEN) else {
            return Err(TableError::Truncated);
        };
        if h[0..4] != MAGIC {
            return Err(TableError::BadMagic);
        }
        let u16_at = |i: usize| u16::from_le_bytes([h[i], h[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
        if crc32(&h[..28]) != u32_at(28) {
            return Err(TableError::HeaderCrc);
        }
        let version = u16_at(4);
        if version != FORMAT_VERSION {
            return Err(TableError::UnsupportedVersion(version));
        }
        let flags = u16_at(6);
        if flags & !flags::KNOWN != 0 {
            return Err(TableError::UnsupportedFlags(flags));
        }
        Ok(Header {
            version,
            flags,
            body_len: u32_at(8),
            body_crc: u32_at(12),
            fingerprint: u64_le(h, 16),
            compiler_version: (h[24], h[25], u16_at(26)),
        })
    }

    /// The total length of the table this header describes: header, body
    /// and (when signed) the signature trailer.
    pub fn table_len(&self) -> usize {
        let sig = if self.flags & flags::SIGNED != 0 {
            SIGNATURE_LEN
        } else {
            0
        };
        // Wrapping, explicitly: on a 32-bit target a body length near
        // `u32::MAX` wraps the sum (a release build wraps anyway; a debug
        // build would panic). `Table::from_prefix` rejects such a header as
        // `Truncated` when it slices the body (its end wraps below the
        // header's). Saturating instead cost 88 B of gateway flash.
        HEADER_LEN
            .wrapping_add(self.body_len as usize)
            .wrapping_add(sig)
    }

    /// The 32 header bytes, with the header CRC filled in.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut h = [0u8; HEADER_LEN];
        h[0..4].copy_from_slice(&MAGIC);
        h[4..6].copy_from_slice(&self.version.to_le_bytes());
        h[6..8].copy_from_slice(&self.flags.to_le_bytes());
        h[8..12].copy_from_slice(&self.body_len.to_le_bytes());
        h[12..16].copy_from_slice(&self.body_crc.to_le_bytes());
        h[16..24].copy_from_slice(&self.fingerprint.to_le_bytes());
        h[24] = self.compiler_version.0;
        h[25] = self.compiler_version.1;
        h[26..28].copy_from_slice(&self.compiler_version.2.to_le_bytes());
        let crc = crc32(&h[..28]);
        h[28..32].copy_from_slice(&crc.to_le_bytes());
        h
    }
}
