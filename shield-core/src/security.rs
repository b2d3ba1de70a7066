//! Anti-rollback and key rotation: the optional, signed security section of
//! a table, and the persisted counter record of the highest security
//! version a device has accepted.
//!
//! A table whose header has flag [`SECURITY`](crate::header::flags::SECURITY)
//! ends its body, after the postcard encoding, with [`SECURITY_LEN`] bytes
//! (little-endian):
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0 | 4 | security version (`u32`): raised for every release that must replace the previous ones |
//! | 4 | 4 | key id (`u32`): [`key_id`] of the public key that signs the table (0 in an unsigned table) |
//! | 8 | 4 | product id (`u32`): the product the table is for; 0 = any product |
//!
//! The section is part of the body, so the body CRC and the Ed25519
//! signature (header and body) cover it: unlike the slot's sequence
//! number, nobody without the signing key can raise or lower it. A table
//! without the section (every table written before it existed, and
//! `shieldc compile` without `--security-version`) has security version 0,
//! no key id and no product id, byte for byte as before.
//!
//! The device keeps the highest security version it has accepted (a
//! *floor*) in its own storage and refuses tables below it
//! ([`Table::check_floor`], [`slot::load_at_least`](crate::slot::load_at_least));
//! [`slot::choose`](crate::slot::choose) prefers the higher security
//! version and compares the unsigned sequence only among equal ones. The
//! [`record`] encoding is the gateway's persisted form of the floor.
//!
//! ```
//! use shield_core::security::{self, Security};
//! use shield_core::{Table, TableError};
//! # let plain = shield_core::example_table();
//! let bytes = shield_core::writer::with_security(
//!     &plain,
//!     Security { version: 2, key_id: 0, product_id: 7 },
//! )?;
//! let table = Table::from_bytes(&bytes)?;
//! assert_eq!(table.security_version(), 2);
//! assert_eq!(table.check_floor(2), Ok(()));
//! assert_eq!(table.check_floor(3), Err(TableError::RolledBack));
//! assert_eq!(table.check_product(7), Ok(()));
//! assert_eq!(table.check_product(8), Err(TableError::WrongProduct));
//! # Ok::<(), TableError>(())
//! ```

use crate::crc32::crc32;

/// Bytes of the security section at the end of the body.
pub const SECURITY_LEN: usize = 12;

/// The security section of a table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Security {
    /// The signed, monotonic security version.
    pub version: u32,
    /// [`key_id`] of the signing key (0 while unsigned).
    pub key_id: u32,
    /// The product (vehicle line, ECU variant) the table is for; 0 = any.
    pub product_id: u32,
}

impl Security {
    /// The section's [`SECURITY_LEN`] bytes.
    pub fn to_bytes(&self) -> [u8; SECURITY_LEN] {
        let mut out = [0u8; SECURITY_LEN];
        out[0..4].copy_from_slice(&self.version.to_le_bytes());
        out[4..8].copy_from_slice(&self.key_id.to_le_bytes());
        out[8..12].copy_from_slice(&self.product_id.to_le_bytes());
        out
    }

    /// Decodes a section of exactly [`SECURITY_LEN`] bytes.
    pub fn parse(bytes: &[u8]) -> Option<Security> {
        let b: &[u8; SECURITY_LEN] = bytes.try_into().ok()?;
        let at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        Some(Security {
            version: at(0),
            key_id: at(4),
            product_id: at(8),
        })
    }
}

/// The key id of an Ed25519 public key: the CRC-32 of its 32 bytes.
///
/// It only *selects* the key a table is verified with (the id is signed,
/// and the signature must still verify with the selected key), so it need
/// not be a cryptographic hash; it lets a device trust several keys at
/// once while one is rotated out.
///
/// ```
/// assert_eq!(shield_core::security::key_id(&[0; 32]), 0x190a_55ad);
/// ```
pub fn key_id(public_key: &[u8; 32]) -> u32 {
    crc32(public_key)
}

/// The persisted floor: a log of 16-byte counter records in a region of
/// its own (erased flash), each recording a security version the device
/// has accepted.
///
/// | offset | size | field |
/// |-------:|-----:|-------|
/// | 0 | 4 | magic `b"SSVR"` |
/// | 4 | 4 | security version (`u32`) |
/// | 8 | 4 | the version's bitwise complement |
/// | 12 | 4 | CRC-32 of bytes 0..12 |
///
/// Records are appended in the first erased 16-byte cell (all `0xFF`, or
/// all `0x00` on QEMU's RAM-backed flash), so raising the floor never
/// erases anything: a write cut by a power loss leaves a record that fails
/// its CRC and is skipped, and the records before it still count. The
/// floor is the highest version of any valid record (0 when there is none).
///
/// ```
/// use shield_core::security::record;
/// let mut region = [0xFFu8; 64];
/// let empty = record::scan(&region);
/// assert_eq!((empty.floor, empty.free), (0, Some(0)));
/// region[0..16].copy_from_slice(&record::encode(2));
/// let after = record::scan(&region);
/// assert_eq!((after.floor, after.free), (2, Some(1)));
/// ```
pub mod record {
    use crate::crc32::crc32;

    /// Bytes of one counter record.
    pub const RECORD_LEN: usize = 16;
    /// The magic number of a counter record.
    pub const RECORD_MAGIC: [u8; 4] = *b"SSVR";

    /// The bytes of a record of `version`.
    pub fn encode(version: u32) -> [u8; RECORD_LEN] {
        let mut r = [0u8; RECORD_LEN];
        r[0..4].copy_from_slice(&RECORD_MAGIC);
        r[4..8].copy_from_slice(&version.to_le_bytes());
        r[8..12].copy_from_slice(&(!version).to_le_bytes());
        let crc = crc32(&r[0..12]);
        r[12..16].copy_from_slice(&crc.to_le_bytes());
        r
    }

    /// The version of a valid record, `None` for anything else.
    pub fn decode(cell: &[u8]) -> Option<u32> {
        let r: &[u8; RECORD_LEN] = cell.try_into().ok()?;
        let at = |i: usize| u32::from_le_bytes([r[i], r[i + 1], r[i + 2], r[i + 3]]);
        (r[0..4] == RECORD_MAGIC && at(8) == !at(4) && crc32(&r[0..12]) == at(12)).then(|| at(4))
    }

    /// Whether a cell is erased (all `0xFF`, or all `0x00`).
    pub fn erased(cell: &[u8; RECORD_LEN]) -> bool {
        let b = cell[0];
        (b == 0 || b == 0xFF) && cell.iter().all(|&x| x == b)
    }

    /// What a record region holds.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Scan {
        /// The floor: the highest version of a valid record before the
        /// first erased cell; 0 without one.
        pub floor: u32,
        /// The cell the next record goes into: the first erased one.
        /// `None` when the region is full (it must then be erased and the
        /// floor written again).
        pub free: Option<usize>,
    }

    /// Reads a record region.
    pub fn scan(region: &[u8]) -> Scan {
        let mut floor = 0;
        for (i, cell) in region.chunks_exact(RECORD_LEN).enumerate() {
            let Ok(cell) = <&[u8; RECORD_LEN]>::try_from(cell) else {
                break;
            };
            if erased(cell) {
                return Scan {
                    floor,
                    free: Some(i),
                };
            }
            if let Some(v) = decode(cell) {
                floor = floor.max(v);
            }
        }
        Scan { floor, free: None }
    }
}

#[cfg(test)]
mod tests {
    use super::record::*;
    use super::*;

    #[test]
    fn section_round_trips() {
        let s = Security {
            version: 0xdead_beef,
            key_id: 3,
            product_id: 9,
        };
        assert_eq!(Security::parse(&s.to_bytes()), Some(s));
        assert_eq!(Security::parse(&s.to_bytes()[..11]), None);
    }

    #[test]
    fn records_count_only_when_valid() {
        let mut region = [0u8; 80];
        let put = |region: &mut [u8], i: usize, bytes: &[u8]| {
            region[i * RECORD_LEN..i * RECORD_LEN + bytes.len()].copy_from_slice(bytes)
        };
        assert_eq!(scan(&region).floor, 0);
        for (i, v) in [1u32, 5, 3].into_iter().enumerate() {
            assert_eq!(scan(&region).free, Some(i));
            put(&mut region, i, &encode(v));
        }
        // The highest, not the last.
        assert_eq!(scan(&region).floor, 5);
        // A torn record (its CRC cut off) after them is skipped, and the
        // next one goes after it.
        put(&mut region, 3, &encode(9)[..12]);
        assert_eq!(scan(&region).floor, 5);
        assert_eq!(scan(&region).free, Some(4));
        // Any flipped bit invalidates a record.
        for i in 0..RECORD_LEN {
            let mut r = encode(7);
            r[i] ^= 0x10;
            assert_eq!(decode(&r), None, "byte {i}");
        }
        assert_eq!(decode(&encode(u32::MAX)), Some(u32::MAX));
        // Erased flash of a real part (0xFF) reads as no record too.
        let mut flash = [0xFFu8; 48];
        assert_eq!(scan(&flash).floor, 0);
        put(&mut flash, 0, &encode(2));
        assert_eq!(
            scan(&flash),
            Scan {
                floor: 2,
                free: Some(1)
            }
        );
        // A partly erased cell is not erased: a torn record.
        let mut half = [0xFFu8; RECORD_LEN];
        half[0] = 0;
        assert!(!erased(&half) && erased(&[0; RECORD_LEN]));
        // Full: nowhere to append.
        let full: std::vec::Vec<u8> = (0..4).flat_map(|_| encode(1)).collect();
        assert_eq!(
            scan(&full),
            Scan {
                floor: 1,
                free: None
            }
        );
    }
}
