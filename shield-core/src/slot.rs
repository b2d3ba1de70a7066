//! A/B flash slots: two regions that each hold one table behind a small
//! slot header, so that an interrupted update never disarms the shield.
//!
//! A slot region begins with a [`SLOT_HEADER_LEN`]-byte header followed by
//! the table (the bytes `shieldc compile` wrote):
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0  | 4 | magic `b"SSLT"` |
//! | 4  | 4 | sequence number (`u32`, ≥ 1) |
//! | 8  | 4 | table length in bytes (`u32`) |
//! | 12 | 4 | CRC-32 ([`crc32`](crate::crc32::crc32)) of bytes 0..12 |
//! | 16 | table length | the table |
//!
//! All fields are little-endian. The flasher writes the **table first and
//! the slot header last**, into the slot that is not running: until the
//! header is complete the slot has no valid header (erased flash reads
//! `0xFF`), and a header that is complete describes a table already in
//! place. A torn table under a complete header (a write that was cut and
//! retried badly, a bit flip) still fails the table's own CRCs. In every
//! case [`choose`] falls back to the other slot, so the previous shield
//! keeps running. `docs/table-format.md` ("Flash slots") is the full
//! specification.
//!
//! ```
//! use shield_core::slot::{self, SlotId};
//! # let table = shield_core::example_table();
//! let old = slot::image(1, &table);
//! let mut new = slot::image(2, &table);
//! new.truncate(40); // an interrupted write of the newer table
//! let chosen = slot::choose(slot::load(&old), slot::load(&new));
//! let (id, header, _table) = chosen.unwrap();
//! assert_eq!((id, header.sequence), (SlotId::A, 1));
//! ```

use core::fmt;

use crate::crc32::crc32;
use crate::{Table, TableError};

/// The size of the slot header in front of the table.
pub const SLOT_HEADER_LEN: usize = 16;

/// The magic number at offset 0 of a slot.
pub const SLOT_MAGIC: [u8; 4] = *b"SSLT";

/// The little-endian `u32` at `bytes[at..at + 4]` (0 when out of range;
/// callers pass a slice of at least [`SLOT_HEADER_LEN`] bytes).
fn u32_le(bytes: &[u8], at: usize) -> u32 {
    match bytes.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

/// The decoded header of a slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SlotHeader {
    /// Sequence number of the update that wrote the slot (≥ 1); the valid
    /// slot with the highest sequence is the active one.
    pub sequence: u32,
    /// Length of the table that follows the header, in bytes.
    pub table_len: u32,
}

impl SlotHeader {
    /// Encodes the header (magic, sequence, length, CRC).
    pub fn to_bytes(&self) -> [u8; SLOT_HEADER_LEN] {
        let mut out = [0u8; SLOT_HEADER_LEN];
        out[0..4].copy_from_slice(&SLOT_MAGIC);
        out[4..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..12].copy_from_slice(&self.table_len.to_le_bytes());
        let crc = crc32(&out[0..12]);
        out[12..16].copy_from_slice(&crc.to_le_bytes());
        out
    }

    /// Decodes the header at the start of `bytes` (only the first
    /// [`SLOT_HEADER_LEN`] bytes are read).
    ///
    /// An erased header (all `0xFF`, or all `0x00`) is
    /// [`SlotError::Empty`]; a short input, a wrong magic or CRC, sequence 0
    /// or table length 0 is [`SlotError::BadHeader`].
    pub fn parse(bytes: &[u8]) -> Result<SlotHeader, SlotError> {
        let Some(h) = bytes.get(..SLOT_HEADER_LEN) else {
            return Err(SlotError::BadHeader);
        };
        if h.iter().all(|&b| b == 0xFF) || h.iter().all(|&b| b == 0x00) {
            return Err(SlotError::Empty);
        }
        if h[0..4] != SLOT_MAGIC || crc32(&h[0..12]) != u32_le(h, 12) {
            return Err(SlotError::BadHeader);
        }
        let header = SlotHeader {
            sequence: u32_le(h, 4),
            table_len: u32_le(h, 8),
        };
        if header.sequence == 0 || header.table_len == 0 {
            return Err(SlotError::BadHeader);
        }
        Ok(header)
    }
}

/// Why a slot holds no usable table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SlotError {
    /// The slot is erased: its header is all `0xFF` or all `0x00`.
    Empty,
    /// The slot header is damaged: short, wrong magic, wrong CRC, sequence 0
    /// or table length 0 (for example a header whose write was interrupted).
    BadHeader,
    /// The header's table length does not fit in the slot region.
    TooLong,
    /// The header is valid but the table behind it is not (a torn or
    /// corrupted table).
    Table(TableError),
}

impl fmt::Display for SlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SlotError::Empty => f.write_str("slot is empty (erased)"),
            SlotError::BadHeader => f.write_str("slot header is damaged"),
            SlotError::TooLong => f.write_str("slot table length exceeds the slot region"),
            SlotError::Table(e) => write!(f, "slot table is invalid: {e}"),
        }
    }
}

impl core::error::Error for SlotError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            SlotError::Table(e) => Some(e),
            _ => None,
        }
    }
}

impl From<TableError> for SlotError {
    fn from(e: TableError) -> Self {
        SlotError::Table(e)
    }
}

/// Loads the slot in `region` (the whole slot: header, table, and whatever
/// follows, typically erased flash).
///
/// The table must occupy exactly the header's `table_len` bytes at offset
/// [`SLOT_HEADER_LEN`]: it is loaded with [`Table::from_bytes`] on that range
/// (the same as [`Table::from_prefix`] at offset 16 with the length
/// cross-checked), so a table whose own header disagrees with the slot's
/// length is rejected as [`TableError::Truncated`] or
/// [`TableError::TrailingBytes`]. O(table size), no allocation.
pub fn load(region: &[u8]) -> Result<(SlotHeader, Table<'_>), SlotError> {
    let header = SlotHeader::parse(region)?;
    let len = usize::try_from(header.table_len).map_err(|_| SlotError::TooLong)?;
    let end = SLOT_HEADER_LEN.checked_add(len).ok_or(SlotError::TooLong)?;
    let Some(bytes) = region.get(SLOT_HEADER_LEN..end) else {
        return Err(SlotError::TooLong);
    };
    let table = Table::from_bytes(bytes)?;
    Ok((header, table))
}

/// [`load`], refusing a table whose signed security version is below
/// `floor` (the highest security version the device has accepted, which
/// the application persists): such a slot is
/// `SlotError::Table(TableError::RolledBack)`.
///
/// ```
/// use shield_core::slot::{self, SlotError};
/// use shield_core::{security::Security, TableError};
/// # let plain = shield_core::example_table();
/// let v1 = shield_core::writer::with_security(&plain, Security { version: 1, ..Default::default() })?;
/// let image = slot::image(9, &v1);
/// assert!(slot::load_at_least(&image, 1).is_ok());
/// assert_eq!(
///     slot::load_at_least(&image, 2).unwrap_err(),
///     SlotError::Table(TableError::RolledBack)
/// );
/// # Ok::<(), TableError>(())
/// ```
pub fn load_at_least(region: &[u8], floor: u32) -> Result<(SlotHeader, Table<'_>), SlotError> {
    let (header, table) = load(region)?;
    table.check_floor(floor)?;
    Ok((header, table))
}

/// One of the two table slots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SlotId {
    /// The first slot.
    A,
    /// The second slot.
    B,
}

impl SlotId {
    /// The other slot (the one an update writes).
    pub fn other(self) -> SlotId {
        match self {
            SlotId::A => SlotId::B,
            SlotId::B => SlotId::A,
        }
    }
}

/// Picks the slot to boot from: of the valid ones, the one with the
/// higher **signed** security version ([`Table::security_version`]); among
/// equal security versions the higher sequence; on a complete tie slot A.
/// `None` when neither slot is valid.
///
/// The sequence is not signed (anyone who can write a slot header can set
/// it), so it only orders the releases of one security version: a genuine
/// older table under a higher sequence, even `u32::MAX`, loses to a table
/// of a higher security version. Pass slots loaded with [`load_at_least`]
/// to refuse tables below the device's floor as well. Sequences are
/// compared as plain `u32` (no wrap-around): at one update a minute they
/// last for eight thousand years.
pub fn choose<'a>(
    a: Result<(SlotHeader, Table<'a>), SlotError>,
    b: Result<(SlotHeader, Table<'a>), SlotError>,
) -> Option<(SlotId, SlotHeader, Table<'a>)> {
    match (a, b) {
        (Ok((ha, ta)), Ok((hb, tb))) => {
            if (tb.security_version(), hb.sequence) > (ta.security_version(), ha.sequence) {
                Some((SlotId::B, hb, tb))
            } else {
                Some((SlotId::A, ha, ta))
            }
        }
        (Ok((ha, ta)), Err(_)) => Some((SlotId::A, ha, ta)),
        (Err(_), Ok((hb, tb))) => Some((SlotId::B, hb, tb)),
        (Err(_), Err(_)) => None,
    }
}

/// The bytes of a slot: the header for `sequence` followed by `table`
/// (what a flasher writes, table first and header last).
///
/// A `table` longer than `u32::MAX` bytes cannot be described; its header
/// then carries `u32::MAX` and the image never loads.
#[cfg(feature = "std")]
pub fn image(sequence: u32, table: &[u8]) -> std::vec::Vec<u8> {
    let header = SlotHeader {
        sequence,
        table_len: u32::try_from(table.len()).unwrap_or(u32::MAX),
    };
    let mut out = std::vec::Vec::with_capacity(SLOT_HEADER_LEN + table.len());
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(table);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn table() -> Vec<u8> {
        crate::example_table()
    }

    /// A slot region of `size` bytes (erased flash) with `image` at its start.
    fn region(image: &[u8], size: usize) -> Vec<u8> {
        let mut r = vec![0xFF; size.max(image.len())];
        r[..image.len()].copy_from_slice(image);
        r
    }

    #[test]
    fn header_round_trips() {
        let h = SlotHeader {
            sequence: 7,
            table_len: 1234,
        };
        let bytes = h.to_bytes();
        assert_eq!(&bytes[0..4], b"SSLT");
        assert_eq!(u32_le(&bytes, 4), 7);
        assert_eq!(u32_le(&bytes, 8), 1234);
        assert_eq!(u32_le(&bytes, 12), crc32(&bytes[0..12]));
        assert_eq!(SlotHeader::parse(&bytes), Ok(h));
    }

    #[test]
    fn erased_headers_are_empty() {
        assert_eq!(SlotHeader::parse(&[0xFF; 64]), Err(SlotError::Empty));
        assert_eq!(SlotHeader::parse(&[0x00; 16]), Err(SlotError::Empty));
        assert_eq!(load(&[0xFF; 4096]).unwrap_err(), SlotError::Empty);
    }

    #[test]
    fn damaged_headers_are_rejected() {
        let good = SlotHeader {
            sequence: 3,
            table_len: 100,
        }
        .to_bytes();
        assert_eq!(SlotHeader::parse(&good[..15]), Err(SlotError::BadHeader));
        for i in 0..SLOT_HEADER_LEN {
            for bit in 0..8 {
                let mut bad = good;
                bad[i] ^= 1 << bit;
                assert_eq!(
                    SlotHeader::parse(&bad),
                    Err(SlotError::BadHeader),
                    "byte {i} bit {bit}"
                );
            }
        }
        // A header cut after any prefix (the rest still erased) is not valid.
        for cut in 1..SLOT_HEADER_LEN {
            let mut torn = [0xFF; SLOT_HEADER_LEN];
            torn[..cut].copy_from_slice(&good[..cut]);
            assert!(SlotHeader::parse(&torn).is_err(), "cut at {cut}");
        }
    }

    #[test]
    fn sequence_and_length_zero_are_rejected() {
        for (sequence, table_len) in [(0, 10), (1, 0)] {
            let bytes = SlotHeader {
                sequence,
                table_len,
            }
            .to_bytes();
            assert_eq!(SlotHeader::parse(&bytes), Err(SlotError::BadHeader));
        }
    }

    #[test]
    fn loads_an_image_in_erased_flash() {
        let t = table();
        let r = region(&image(5, &t), 4096);
        let (h, loaded) = load(&r).unwrap();
        assert_eq!(h.sequence, 5);
        assert_eq!(h.table_len as usize, t.len());
        assert_eq!(
            loaded.num_states(),
            Table::from_bytes(&t).unwrap().num_states()
        );
        // The exact image without any erased tail also loads.
        assert!(load(&image(5, &t)).is_ok());
    }

    #[test]
    fn truncated_tables_are_rejected() {
        let t = table();
        let img = image(2, &t);
        // The region ends inside the table: the header's length does not fit.
        for cut in SLOT_HEADER_LEN..img.len() {
            assert_eq!(
                load(&img[..cut]).unwrap_err(),
                SlotError::TooLong,
                "cut {cut}"
            );
        }
        // A torn write: the table cut short, the rest of the slot erased,
        // under a complete header.
        for cut in [
            SLOT_HEADER_LEN,
            SLOT_HEADER_LEN + 10,
            img.len() / 2,
            img.len() - 1,
        ] {
            let mut torn = img[..cut].to_vec();
            torn.resize(img.len() + 256, 0xFF);
            assert!(
                matches!(load(&torn), Err(SlotError::Table(_))),
                "cut {cut}: {:?}",
                load(&torn).err()
            );
        }
    }

    #[test]
    fn length_must_match_the_table() {
        let t = table();
        let mut shorter = SlotHeader {
            sequence: 1,
            table_len: t.len() as u32 - 1,
        }
        .to_bytes()
        .to_vec();
        shorter.extend_from_slice(&t);
        assert_eq!(
            load(&shorter).unwrap_err(),
            SlotError::Table(TableError::Truncated)
        );
        let mut longer = image(1, &t);
        longer.push(0xFF);
        longer[8..12].copy_from_slice(&(t.len() as u32 + 1).to_le_bytes());
        let crc = crc32(&longer[0..12]);
        longer[12..16].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(
            load(&longer).unwrap_err(),
            SlotError::Table(TableError::TrailingBytes)
        );
        let huge = SlotHeader {
            sequence: 1,
            table_len: u32::MAX,
        }
        .to_bytes();
        assert_eq!(load(&region(&huge, 64)).unwrap_err(), SlotError::TooLong);
    }

    #[test]
    fn a_flipped_table_byte_is_rejected() {
        let t = table();
        let img = image(9, &t);
        for i in (SLOT_HEADER_LEN..img.len()).step_by(7) {
            let mut bad = img.clone();
            bad[i] ^= 0x40;
            assert!(matches!(load(&bad), Err(SlotError::Table(_))), "byte {i}");
        }
    }

    #[test]
    fn choose_takes_the_highest_valid_sequence() {
        let t = table();
        let (i1, i2, i3) = (image(1, &t), image(2, &t), image(2, &t));
        let seq = |c: Option<(SlotId, SlotHeader, Table<'_>)>| c.map(|(id, h, _)| (id, h.sequence));
        assert_eq!(seq(choose(load(&i1), load(&i2))), Some((SlotId::B, 2)));
        assert_eq!(seq(choose(load(&i2), load(&i1))), Some((SlotId::A, 2)));
        // Tie: slot A.
        assert_eq!(seq(choose(load(&i2), load(&i3))), Some((SlotId::A, 2)));
        // The newer slot torn: the older one keeps running.
        let mut torn = i2.clone();
        torn.truncate(i2.len() - 5);
        torn.resize(i2.len(), 0xFF);
        assert_eq!(seq(choose(load(&i1), load(&torn))), Some((SlotId::A, 1)));
        assert_eq!(seq(choose(load(&torn), load(&i1))), Some((SlotId::B, 1)));
        // An erased slot next to a valid one.
        let erased = [0xFFu8; 256];
        assert_eq!(seq(choose(load(&erased), load(&i1))), Some((SlotId::B, 1)));
        assert!(choose(load(&erased), load(&torn)).is_none());
    }

    #[test]
    fn errors_display_and_chain() {
        use core::error::Error;
        use std::string::ToString;
        let e = SlotError::Table(TableError::BodyCrc);
        assert!(e.to_string().contains("body checksum"));
        assert!(e.source().is_some());
        assert!(SlotError::Empty.source().is_none());
        assert_eq!(SlotId::A.other(), SlotId::B);
    }
}
