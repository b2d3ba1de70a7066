//! Frame checksums the gateway verifies on input and recomputes on the
//! frames it rewrites: the simple sums of several vehicle makes and the
//! AUTOSAR E2E CRCs (profiles 1 and 2).
//!
//! Every function here runs the same instruction sequence for every frame of
//! a given binding: the loops go over all eight data bytes and all eight
//! bits of a byte, the bytes past the frame length and the checksum's own
//! byte are masked out rather than skipped with a branch, and the CRC's
//! polynomial step is a mask, not a conditional. Nothing here panics or
//! allocates.

use serde::{Deserialize, Serialize};

use super::layout::{ByteOrder, Layout};

/// Number of entries of an AUTOSAR E2E profile 2 data-ID list (one per
/// value of the 4-bit counter).
pub const DATA_ID_LIST_LEN: usize = 16;

/// Polynomial of CRC-8 SAE J1850 (`x^8 + x^4 + x^3 + x^2 + 1`), used by
/// AUTOSAR E2E profile 1 and by Hyundai's CRC-8 checksum.
pub const CRC8_SAE_J1850_POLY: u8 = 0x1D;
/// Polynomial of CRC-8H2F ("CRC-8/AUTOSAR", `x^8 + x^5 + x^3 + x^2 + x + 1`),
/// used by AUTOSAR E2E profile 2 and Volkswagen MQB.
pub const CRC8_H2F_POLY: u8 = 0x2F;

/// How AUTOSAR E2E profile 1 includes its 16-bit data ID in the CRC (the
/// data ID is never transmitted; sender and receiver both know it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DataIdMode {
    /// `E2E_P01_DATAID_BOTH`: the low byte, then the high byte of the data
    /// ID, before the data.
    Both,
    /// `E2E_P01_DATAID_ALT`: the low byte when the counter is even, the
    /// high byte when it is odd.
    Alt,
    /// `E2E_P01_DATAID_LOW`: the low byte only (the high byte is not
    /// protected).
    Low,
}

/// A checksum algorithm.
///
/// The CRC kinds ([`E2eP1`](ChecksumKind::E2eP1),
/// [`E2eP2`](ChecksumKind::E2eP2), [`HyundaiCrc8`](ChecksumKind::HyundaiCrc8))
/// and [`Tesla`](ChecksumKind::Tesla) need a checksum field that is one
/// whole data byte (8 bits, byte aligned; [`BindingSpec::validate`] checks
/// it): that byte is left out of the computation. The other kinds compute
/// over the frame with the checksum field's bits cleared.
///
/// [`BindingSpec::validate`]: super::BindingSpec::validate
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ChecksumKind {
    /// Toyota's 8-bit checksum as implemented by opendbc (`toyota_checksum`):
    /// the data length, plus each byte of the identifier, plus every data
    /// byte except the last, modulo 256. (Used by ACC_CONTROL, STEERING_LKA,
    /// SPEED, ...: the checksum is the last byte.)
    Toyota,
    /// `init` XOR every data byte, with the checksum field's bits cleared
    /// (Volkswagen PQ: `init = 0`, opendbc's `volkswagen_pq_checksum`).
    Xor,
    /// `init` plus every data byte modulo 256, with the checksum field's bits
    /// cleared (Hyundai MDPS12 and the LKAS11 of most 2015-2018 cars:
    /// `init = 0`).
    Sum,
    /// AUTOSAR E2E profile 1 (`E2E_P01`): CRC-8 SAE J1850 (polynomial 0x1D)
    /// with start value 0x00 and no final XOR (the chained
    /// `Crc_CalculateCRC8` calls of the profile amount to that) over the
    /// data ID (as `mode` says), then every data byte except the CRC byte,
    /// in order.
    E2eP1 {
        /// The 16-bit data ID.
        data_id: u16,
        /// How the data ID enters the CRC.
        mode: DataIdMode,
        /// The alive counter, read by [`DataIdMode::Alt`] (its parity picks
        /// the data-ID byte); unused by the other modes.
        counter: Layout,
    },
    /// AUTOSAR E2E profile 2 (`E2E_P02`), also Volkswagen MQB's checksum:
    /// CRC-8H2F (polynomial 0x2F, start value 0xFF, final XOR 0xFF) over
    /// every data byte except the CRC byte, then one data-ID byte,
    /// `data_ids[counter mod 16]` (MQB's per-message "magic bytes").
    E2eP2 {
        /// The data-ID list, indexed by the counter.
        data_ids: [u8; DATA_ID_LIST_LEN],
        /// The alive counter that indexes `data_ids`.
        counter: Layout,
    },
    /// Honda's 4-bit checksum (opendbc `honda_checksum`): 8 minus the sum
    /// of the nibbles of the identifier and of the data (checksum field
    /// cleared), plus 3 for identifiers above 0x7FF, modulo 16.
    Honda,
    /// Hyundai/Kia's 4-bit nibble checksum (panda's
    /// `hyundai_compute_checksum`, C-CAN 2015+: EMS16 0x260, SCC12 0x421):
    /// minus the sum of every nibble of the data with the checksum field
    /// cleared, modulo 16.
    HyundaiNibble,
    /// Hyundai/Kia's CRC-8 (openpilot's `hyundai_checksum`, LKAS11 of the
    /// cars with a CRC checksum, e.g. 2019 Santa Fe): CRC-8 polynomial 0x1D,
    /// final XOR 0xDF, over every data byte except the checksum byte.
    /// openpilot defines it with `crcmod.mkCrcFun(0x11D, initCrc=0xFD,
    /// rev=False, xorOut=0xdf)`, and crcmod's `initCrc` is the CRC of the
    /// empty message, so the register starts at `0xFD ^ 0xDF = 0x22`.
    HyundaiCrc8,
    /// Tesla's 8-bit checksum (opendbc `tesla_checksum`): the low plus the
    /// high byte of the identifier plus every data byte except the
    /// checksum byte, modulo 256.
    Tesla,
}

impl ChecksumKind {
    /// Whether the kind needs its field to be one whole data byte.
    pub fn needs_whole_byte(&self) -> bool {
        matches!(
            self,
            ChecksumKind::E2eP1 { .. }
                | ChecksumKind::E2eP2 { .. }
                | ChecksumKind::HyundaiCrc8
                | ChecksumKind::Tesla
        )
    }

    /// The counter layout the kind reads, if any.
    pub fn counter(&self) -> Option<Layout> {
        match self {
            ChecksumKind::E2eP1 {
                mode: DataIdMode::Alt,
                counter,
                ..
            }
            | ChecksumKind::E2eP2 { counter, .. } => Some(*counter),
            _ => None,
        }
    }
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
    /// Initial value for [`ChecksumKind::Xor`] and [`ChecksumKind::Sum`]
    /// (ignored by the other kinds).
    pub init: u8,
}

/// One bit-serial CRC-8 step over `byte`, MSB first (not reflected), without
/// a data-dependent branch: the polynomial is XORed in under a mask made
/// from the register's top bit. Out of line: unrolled into every caller it
/// cost kilobytes of flash.
#[inline(never)]
fn crc8_byte(crc: u8, byte: u8, poly: u8) -> u8 {
    let mut c = crc ^ byte;
    for _ in 0..8 {
        let top = 0u8.wrapping_sub(c >> 7);
        c = (c << 1) ^ (poly & top);
    }
    c
}

/// The CRC-8 register after `bytes` from `init` (no final XOR).
#[inline(always)]
pub(crate) fn crc8(poly: u8, init: u8, bytes: &[u8]) -> u8 {
    bytes.iter().fold(init, |c, &b| crc8_byte(c, b, poly))
}

/// Branch-free `a` if `c` else `b`.
#[inline(always)]
fn select_u8(c: bool, a: u8, b: u8) -> u8 {
    let m = 0u8.wrapping_sub(c as u8);
    (a & m) | (b & !m)
}

/// The CRC-8 register after the first `len` bytes of `data` except byte
/// `skip`, from `init`. All eight bytes are processed; the left-out ones
/// leave the register unchanged (a select, not a branch).
#[inline(always)]
fn crc8_frame(poly: u8, init: u8, data: &[u8; 8], len: usize, skip: usize) -> u8 {
    let mut crc = init;
    for (i, &b) in data.iter().enumerate() {
        let next = crc8_byte(crc, b, poly);
        crc = select_u8((i < len) & (i != skip), next, crc);
    }
    crc
}

/// The sum of the nibbles of the first `len` bytes of `data`.
#[inline(always)]
fn nibble_sum(data: &[u8; 8], len: usize) -> u32 {
    let mut s = 0u32;
    for (i, &b) in data.iter().enumerate() {
        let n = (b & 0x0F) as u32 + (b >> 4) as u32;
        s += n & 0u32.wrapping_sub((i < len) as u32);
    }
    s
}

/// The sum of the first `len` bytes of `data` except byte `skip`, modulo
/// 256.
#[inline(always)]
fn byte_sum(data: &[u8; 8], len: usize, skip: usize) -> u8 {
    let mut s = 0u8;
    for (i, &b) in data.iter().enumerate() {
        s = s.wrapping_add(select_u8((i < len) & (i != skip), b, 0));
    }
    s
}

impl ChecksumSpec {
    /// The index of the data byte that holds the checksum when the field is
    /// one whole byte (`usize::MAX`, i.e. no byte, otherwise; validation
    /// refuses that for the kinds that need it).
    #[inline(always)]
    fn byte_index(&self) -> usize {
        let l = &self.layout;
        let aligned = match l.order {
            ByteOrder::Intel => l.start.is_multiple_of(8),
            ByteOrder::Motorola => l.start % 8 == 7,
            // Not a CAN layout (refused at load for checksums).
            ByteOrder::Dsdl => false,
        };
        if l.len == 8 && aligned && l.start < 64 {
            (l.start / 8) as usize
        } else {
            usize::MAX
        }
    }

    /// Whether the field is one whole data byte within the first `len`
    /// bytes (what [`ChecksumKind::needs_whole_byte`] kinds require).
    pub fn is_whole_byte(&self, len: u8) -> bool {
        self.byte_index() < len.min(8) as usize
    }

    /// The checksum of a frame with identifier `id` and `len` data bytes
    /// (`data` zero-padded to 8 bytes). One copy in the image (verified on
    /// input, applied on output), not inlined into each caller.
    #[inline(never)]
    pub fn compute(&self, id: u32, data: &[u8; 8], len: u8) -> u8 {
        let len = len.min(8) as usize;
        let mut cleared = *data;
        self.layout.insert(&mut cleared, 0);
        let skip = self.byte_index();
        let value = match self.kind {
            ChecksumKind::Toyota => {
                let id_sum = id.to_le_bytes().iter().fold(0u8, |s, b| s.wrapping_add(*b));
                let body = data[..len.saturating_sub(1)]
                    .iter()
                    .fold(0u8, |s, b| s.wrapping_add(*b));
                (len as u8).wrapping_add(id_sum).wrapping_add(body)
            }
            ChecksumKind::Xor => cleared[..len].iter().fold(self.init, |s, b| s ^ b),
            ChecksumKind::Sum => cleared[..len]
                .iter()
                .fold(self.init, |s, b| s.wrapping_add(*b)),
            ChecksumKind::E2eP1 {
                data_id,
                mode,
                counter,
            } => {
                let [lo, hi] = data_id.to_le_bytes();
                let start = match mode {
                    DataIdMode::Both => crc8(CRC8_SAE_J1850_POLY, 0x00, &[lo, hi]),
                    DataIdMode::Low => crc8(CRC8_SAE_J1850_POLY, 0x00, &[lo]),
                    DataIdMode::Alt => {
                        let odd = counter.extract(data) & 1 == 1;
                        crc8(CRC8_SAE_J1850_POLY, 0x00, &[select_u8(odd, hi, lo)])
                    }
                };
                crc8_frame(CRC8_SAE_J1850_POLY, start, data, len, skip)
            }
            ChecksumKind::E2eP2 { data_ids, counter } => {
                let n = (counter.extract(data) & 0x0F) as usize;
                // Constant-time table read: every entry is visited.
                let mut id_byte = 0u8;
                for (i, &d) in data_ids.iter().enumerate() {
                    id_byte |= select_u8(i == n, d, 0);
                }
                let crc = crc8_frame(CRC8_H2F_POLY, 0xFF, data, len, skip);
                crc8_byte(crc, id_byte, CRC8_H2F_POLY) ^ 0xFF
            }
            ChecksumKind::Honda => {
                let mut s = 0u32;
                for k in 0..8 {
                    s += (id >> (4 * k)) & 0xF;
                }
                s += nibble_sum(&cleared, len);
                let extended = 3u32 & 0u32.wrapping_sub((id > 0x7FF) as u32);
                (8u32.wrapping_sub(s).wrapping_add(extended) & 0xF) as u8
            }
            ChecksumKind::HyundaiNibble => {
                (0u32.wrapping_sub(nibble_sum(&cleared, len)) & 0xF) as u8
            }
            ChecksumKind::HyundaiCrc8 => {
                crc8_frame(CRC8_SAE_J1850_POLY, 0xFD ^ 0xDF, data, len, skip) ^ 0xDF
            }
            ChecksumKind::Tesla => {
                let [b0, b1, _, _] = id.to_le_bytes();
                b0.wrapping_add(b1).wrapping_add(byte_sum(data, len, skip))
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
