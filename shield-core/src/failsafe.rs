//! The fail-safe record: the frames a gateway sends in place of the
//! shielded command frames when it has no valid table.
//!
//! With a valid table the fail-safe command comes from the table (its
//! fail-safe action, written by the binding). Without one — nothing
//! flashed, a corrupted table, a bad signature, a table from before a
//! rollback floor — the firmware knows nothing of the vehicle, so the
//! vehicle facts it needs come from this record, flashed once per vehicle
//! into a region of its own and never touched by table updates: which
//! frames carry the shielded commands and the exact bytes to send instead.
//! The host (`shieldc fail-safe-record`, [`frames_for`]) builds it from
//! the table's binding, so the firmware stays vehicle-independent.
//!
//! Checksums and alive counters are data as well: for a message with an
//! `n`-bit counter (`n ≤ 8`) the record holds `2^n` payloads, payload `i`
//! carrying counter value `i` and its checksum, computed on the host by the
//! same code the gateway runs. The gateway picks the payload by the counter
//! of the frame it replaces (so the receiver sees the controller's
//! sequence) or, for a message without a counter field in the record, by
//! its own running count. No checksum algorithm is linked into this path.
//!
//! # Layout (little endian)
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0 | 4 | magic `b"SSFS"` |
//! | 4 | 1 | version ([`FAILSAFE_VERSION`]) |
//! | 5 | 1 | number of frames `n`, `1..=`[`MAX_FAILSAFE_FRAMES`] |
//! | 6 | 2 | flags: bit 0 = signed |
//! | 8 | 4 | product id (0 = any product) |
//! | 12 | 4 | key id of the signing key ([`crate::security::key_id`]; 0 unsigned) |
//! | 16 | 12·n | entries: identifier `u32` (bit 31 = extended), length `u8` (1..=8), cycle − 1 `u8`, counter start bit `u8`, counter length `u8` (0: no counter field), counter byte order `u8` (0 Intel, 1 Motorola), 3 zero bytes |
//! | … | 8·Σ cycle | payloads: `cycle` payloads of 8 bytes per entry, in entry order (the first `length` bytes are sent) |
//! | … | 4 | CRC-32 ([`crate::crc32::crc32`]) of every byte before |
//! | … | 64 | if signed: Ed25519 signature of every byte before |
//!
//! Bytes after the record (erased flash) are ignored.
//!
//! ```
//! use shield_core::failsafe::{FailSafeFrame, FailSafeRecord};
//! let frame = FailSafeFrame {
//!     key: 835,
//!     len: 8,
//!     counter: None,
//!     payloads: vec![[0xFA, 0x24, 0, 0, 0, 0, 0, 0x6C]],
//! };
//! let bytes = shield_core::failsafe::encode(&[frame], 0).unwrap();
//! let record = FailSafeRecord::parse(&bytes).unwrap();
//! let (len, data) = record.replacement(835, &[0; 8], 0).unwrap();
//! assert_eq!((len, data[7]), (8, 0x6C));
//! assert_eq!(record.replacement(836, &[0; 8], 0), None);
//! ```

use crate::binding::{ByteOrder, Layout};
use crate::crc32::crc32;

/// The magic number at offset 0.
pub const FAILSAFE_MAGIC: [u8; 4] = *b"SSFS";
/// The record format version.
pub const FAILSAFE_VERSION: u8 = 1;
/// At most this many command frames in a record.
pub const MAX_FAILSAFE_FRAMES: usize = 4;
/// At most this many payloads per frame (an 8-bit counter).
pub const MAX_CYCLE: usize = 256;
/// Flag bit: the record ends with an Ed25519 signature.
pub const FLAG_SIGNED: u16 = 1 << 0;

const HEADER_LEN: usize = 16;
const ENTRY_LEN: usize = 12;
const CRC_LEN: usize = 4;
const SIGNATURE_LEN: usize = 64;

/// Why a record was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FailSafeError {
    /// No record: the magic is missing (erased flash).
    Missing,
    /// A version this code does not read.
    UnsupportedVersion,
    /// A field out of range, or the region ends inside the record.
    Malformed,
    /// The CRC does not match: the record is damaged.
    BadCrc,
    /// A signature was required, and the record has none.
    Unsigned,
    /// The record names a key the device does not have.
    UnknownKey,
    /// The signature does not verify.
    BadSignature,
    /// The record is for another product.
    WrongProduct,
}

impl core::fmt::Display for FailSafeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FailSafeError::Missing => "no fail-safe record",
            FailSafeError::UnsupportedVersion => "unsupported fail-safe record version",
            FailSafeError::Malformed => "malformed fail-safe record",
            FailSafeError::BadCrc => "fail-safe record CRC mismatch",
            FailSafeError::Unsigned => "the fail-safe record is not signed",
            FailSafeError::UnknownKey => "the fail-safe record's key is unknown",
            FailSafeError::BadSignature => "the fail-safe record's signature does not verify",
            FailSafeError::WrongProduct => "the fail-safe record is for another product",
        })
    }
}

/// A parsed record, borrowed from flash. Every accessor stays inside the
/// bytes [`parse`](FailSafeRecord::parse) checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FailSafeRecord<'a> {
    /// The record up to and including the CRC.
    bytes: &'a [u8],
    /// The signature, if the record is signed.
    signature: Option<&'a [u8]>,
}

/// One entry, decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Entry {
    /// Identifier, bit 31 set for extended frames.
    pub key: u32,
    /// Data length of the frame sent.
    pub len: u8,
    /// Number of payloads.
    pub cycle: u16,
    /// The counter field of the replaced frame that picks the payload.
    pub counter: Option<Layout>,
    /// Offset of the entry's first payload in the record.
    offset: usize,
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    match bytes.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

impl<'a> FailSafeRecord<'a> {
    /// Parses the record at the start of `region` and checks its structure
    /// and CRC (not its signature: [`verify_signature_by_id`](Self::verify_signature_by_id)).
    pub fn parse(region: &'a [u8]) -> Result<FailSafeRecord<'a>, FailSafeError> {
        use FailSafeError as E;
        if region.get(0..4) != Some(&FAILSAFE_MAGIC[..]) {
            return Err(E::Missing);
        }
        let header = region.get(..HEADER_LEN).ok_or(E::Malformed)?;
        if header[4] != FAILSAFE_VERSION {
            return Err(E::UnsupportedVersion);
        }
        let n = header[5] as usize;
        let flags = u16::from_le_bytes([header[6], header[7]]);
        if n == 0 || n > MAX_FAILSAFE_FRAMES || flags & !FLAG_SIGNED != 0 {
            return Err(E::Malformed);
        }
        let entries_end = HEADER_LEN + n * ENTRY_LEN;
        let entries = region.get(HEADER_LEN..entries_end).ok_or(E::Malformed)?;
        let mut payloads = 0usize;
        for e in entries.chunks_exact(ENTRY_LEN) {
            let len = e[4];
            let cycle = e[5] as usize + 1;
            let (start, clen, order) = (e[6], e[7], e[8]);
            let counter_ok = clen == 0
                || (clen <= 8
                    && order <= 1
                    && Self::layout(start, clen, order).fits(len)
                    && (1usize << clen) == cycle);
            if len == 0 || len > 8 || !counter_ok || e[9..].iter().any(|&b| b != 0) {
                return Err(E::Malformed);
            }
            payloads += cycle;
        }
        let crc_at = entries_end + payloads * 8;
        let end = crc_at + CRC_LEN;
        let bytes = region.get(..end).ok_or(E::Malformed)?;
        if crc32(&bytes[..crc_at]) != u32_at(bytes, crc_at) {
            return Err(E::BadCrc);
        }
        let signature = if flags & FLAG_SIGNED != 0 {
            Some(region.get(end..end + SIGNATURE_LEN).ok_or(E::Malformed)?)
        } else {
            None
        };
        Ok(FailSafeRecord { bytes, signature })
    }

    fn layout(start: u8, len: u8, order: u8) -> Layout {
        let order = if order == 1 {
            ByteOrder::Motorola
        } else {
            ByteOrder::Intel
        };
        Layout::dbc(start, len, order, false)
    }

    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.bytes.get(5).copied().unwrap_or(0) as usize
    }

    /// The product the record is for (0 = any).
    pub fn product_id(&self) -> u32 {
        u32_at(self.bytes, 8)
    }

    /// The key id of the signing key (0 when unsigned).
    pub fn key_id(&self) -> u32 {
        u32_at(self.bytes, 12)
    }

    /// Whether the record carries a signature.
    pub fn is_signed(&self) -> bool {
        self.signature.is_some()
    }

    /// Refuses a record made for another product (`product` 0 = accept any).
    pub fn check_product(&self, product: u32) -> Result<(), FailSafeError> {
        let id = self.product_id();
        if product == 0 || id == 0 || id == product {
            Ok(())
        } else {
            Err(FailSafeError::WrongProduct)
        }
    }

    /// Entry `i` (`None` past the last).
    pub fn entry(&self, i: usize) -> Option<Entry> {
        if i >= self.num_frames() {
            return None;
        }
        let mut offset = HEADER_LEN + self.num_frames() * ENTRY_LEN;
        let mut found = None;
        for j in 0..=i {
            let e = self.bytes.get(HEADER_LEN + j * ENTRY_LEN..)?;
            let cycle = e.get(5).copied()? as u16 + 1;
            if j == i {
                let clen = *e.get(7)?;
                found = Some(Entry {
                    key: u32_at(e, 0),
                    len: *e.get(4)?,
                    cycle,
                    counter: (clen > 0).then(|| Self::layout(e[6], clen, e[8])),
                    offset,
                });
            }
            offset += cycle as usize * 8;
        }
        found
    }

    /// The frame to send in place of a received frame with identifier
    /// `key` (bit 31 = extended) and data `data`, when the record has an
    /// entry for it: its length and payload. `count` is the number of
    /// frames of that identifier replaced before (used when the entry has
    /// no counter field). `None`: the record does not know the frame.
    pub fn replacement(&self, key: u32, data: &[u8; 8], count: u32) -> Option<(u8, [u8; 8])> {
        let (_, e) = self.find(key)?;
        self.payload(&e, data, count)
    }

    /// The index and entry of the frame with identifier `key`.
    fn find(&self, key: u32) -> Option<(usize, Entry)> {
        (0..self.num_frames())
            .filter_map(|i| Some((i, self.entry(i)?)))
            .find(|(_, e)| e.key == key)
    }

    /// Entry `e`'s payload for a replaced frame with data `data`, the
    /// `count`-th of its identifier: its length and bytes.
    fn payload(&self, e: &Entry, data: &[u8; 8], count: u32) -> Option<(u8, [u8; 8])> {
        let index = match e.counter {
            Some(layout) => layout.extract(data) as usize,
            None => count as usize,
        } % e.cycle as usize;
        let at = e.offset + index * 8;
        let mut out = [0u8; 8];
        out.copy_from_slice(self.bytes.get(at..at + 8)?);
        Some((e.len, out))
    }

    /// Verifies the signature with the key of `keys` whose
    /// [`key_id`](crate::security::key_id) the record names.
    #[cfg(feature = "signature")]
    pub fn verify_signature_by_id(&self, keys: &[[u8; 32]]) -> Result<(), FailSafeError> {
        let signature = self.signature.ok_or(FailSafeError::Unsigned)?;
        let id = self.key_id();
        let key = keys
            .iter()
            .find(|k| crate::security::key_id(k) == id)
            .ok_or(FailSafeError::UnknownKey)?;
        crate::ed25519::verify(key, self.signed_bytes(), signature)
            .map_err(|_| FailSafeError::BadSignature)
    }

    /// The bytes the signature covers: the record up to and including the CRC.
    pub fn signed_bytes(&self) -> &'a [u8] {
        self.bytes
    }
}

/// The gateway of last resort over a checked record: every frame the
/// record names is replaced by the record's frame, every other frame
/// (remote frames included) is forwarded unchanged. The firmware and the
/// host's mirror of it (`cargo xtask qemu`) both run this.
///
/// ```
/// use shield_core::binding::Frame;
/// use shield_core::failsafe::{FailSafeFrame, FailSafeRecord, Replacer};
/// let frame = FailSafeFrame { key: 0x10, len: 2, counter: None, payloads: vec![[9, 9, 0, 0, 0, 0, 0, 0]] };
/// let bytes = shield_core::failsafe::encode(&[frame], 0).unwrap();
/// let mut r = Replacer::new(FailSafeRecord::parse(&bytes).unwrap());
/// let cmd = Frame::new(0x10, false, &[1, 2, 3]).unwrap();
/// assert_eq!(r.process(&cmd).unwrap().data(), &[9, 9]);
/// let other = Frame::new(0x11, false, &[1]).unwrap();
/// assert_eq!(r.process(&other), Some(other));
/// assert_eq!(r.replaced(), 1);
/// ```
#[derive(Debug, Clone)]
pub struct Replacer<'a> {
    record: FailSafeRecord<'a>,
    /// Frames replaced per entry (the payload of an entry without a
    /// counter field).
    counts: [u32; MAX_FAILSAFE_FRAMES],
    replaced: u32,
}

impl<'a> Replacer<'a> {
    /// A replacer over a record that [`FailSafeRecord::parse`] (and, where
    /// keys exist, the signature check) accepted.
    pub fn new(record: FailSafeRecord<'a>) -> Self {
        Replacer {
            record,
            counts: [0; MAX_FAILSAFE_FRAMES],
            replaced: 0,
        }
    }

    /// The record.
    pub fn record(&self) -> &FailSafeRecord<'a> {
        &self.record
    }

    /// Frames replaced so far.
    pub fn replaced(&self) -> u32 {
        self.replaced
    }

    /// The frame to send for a received `frame`.
    pub fn process(&mut self, frame: &crate::binding::Frame) -> Option<crate::binding::Frame> {
        if frame.is_remote() {
            return Some(*frame);
        }
        let Some((i, entry)) = self.record.find(frame.key()) else {
            return Some(*frame);
        };
        let count = self.counts.get(i).copied().unwrap_or(0);
        let (len, data) = self.record.payload(&entry, frame.padded(), count)?;
        if let Some(c) = self.counts.get_mut(i) {
            *c = c.wrapping_add(1);
        }
        self.replaced = self.replaced.wrapping_add(1);
        crate::binding::Frame::new(frame.id(), frame.is_extended(), data.get(..len as usize)?)
    }
}

/// One frame of a record, as the host builds it.
#[cfg(feature = "std")]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FailSafeFrame {
    /// Identifier, bit 31 set for extended frames.
    pub key: u32,
    /// Data length, 1..=8.
    pub len: u8,
    /// The counter field that picks the payload (then `payloads` has
    /// `2^len` entries, entry `i` carrying counter value `i`).
    pub counter: Option<Layout>,
    /// The payloads (one without a counter field: the gateway cycles
    /// through them by its own count otherwise).
    pub payloads: std::vec::Vec<[u8; 8]>,
}

/// Encodes an unsigned record (`key_id` 0); [`FailSafeError::Malformed`]
/// for an input [`FailSafeRecord::parse`] would refuse. The host signs it
/// with [`sign`].
#[cfg(feature = "std")]
pub fn encode(
    frames: &[FailSafeFrame],
    product_id: u32,
) -> Result<std::vec::Vec<u8>, FailSafeError> {
    let out = encode_with(frames, product_id, 0, false)?;
    // The encoder checks its output with the parser the firmware runs.
    FailSafeRecord::parse(&out)?;
    Ok(out)
}

#[cfg(feature = "std")]
fn encode_with(
    frames: &[FailSafeFrame],
    product_id: u32,
    key_id: u32,
    signed: bool,
) -> Result<std::vec::Vec<u8>, FailSafeError> {
    if frames.is_empty() || frames.len() > MAX_FAILSAFE_FRAMES {
        return Err(FailSafeError::Malformed);
    }
    let mut out = std::vec::Vec::new();
    out.extend_from_slice(&FAILSAFE_MAGIC);
    out.push(FAILSAFE_VERSION);
    out.push(frames.len() as u8);
    out.extend_from_slice(&(if signed { FLAG_SIGNED } else { 0 }).to_le_bytes());
    out.extend_from_slice(&product_id.to_le_bytes());
    out.extend_from_slice(&key_id.to_le_bytes());
    for f in frames {
        let cycle = f.payloads.len();
        if cycle == 0 || cycle > MAX_CYCLE {
            return Err(FailSafeError::Malformed);
        }
        out.extend_from_slice(&f.key.to_le_bytes());
        out.push(f.len);
        out.push((cycle - 1) as u8);
        match f.counter {
            Some(c) => {
                out.extend_from_slice(&[c.start, c.len, (c.order == ByteOrder::Motorola) as u8])
            }
            None => out.extend_from_slice(&[0, 0, 0]),
        }
        out.extend_from_slice(&[0, 0, 0]);
    }
    for f in frames {
        for p in &f.payloads {
            out.extend_from_slice(p);
        }
    }
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Encodes a record signed by `sign` (which returns the Ed25519 signature
/// of the bytes it is given) under key id `key_id`.
#[cfg(feature = "std")]
pub fn sign(
    frames: &[FailSafeFrame],
    product_id: u32,
    key_id: u32,
    sign: impl FnOnce(&[u8]) -> [u8; SIGNATURE_LEN],
) -> Result<std::vec::Vec<u8>, FailSafeError> {
    let mut out = encode_with(frames, product_id, key_id, true)?;
    let signature = sign(&out);
    out.extend_from_slice(&signature);
    FailSafeRecord::parse(&out)?;
    Ok(out)
}

/// Why [`frames_for`] cannot build a record for a table.
#[cfg(feature = "std")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RecordError {
    /// The table has no binding section.
    NoBinding,
    /// The binding section does not load or does not fit the table.
    Binding(crate::binding::BindingError),
    /// The command message's counter has this many bits (more than 8).
    CounterTooWide(u8),
}

#[cfg(feature = "std")]
impl core::fmt::Display for RecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RecordError::NoBinding => {
                f.write_str("the table has no binding section: compile it with --binding")
            }
            RecordError::Binding(e) => write!(f, "the table's binding section does not load: {e}"),
            RecordError::CounterTooWide(n) => write!(
                f,
                "the command message's counter has {n} bits: a fail-safe record holds at most \
                 {MAX_CYCLE} payloads per frame (8-bit counters)"
            ),
        }
    }
}

/// The record frames of `table`'s binding: one, for the command message.
///
/// The frame is the table's fail-safe action written by the binding (the
/// command signal and every set signal, `CommandSpec::write_action`) on
/// top of zero bytes — the record has no received frame to start from, so
/// every other signal of the message is raw 0 — with the message's
/// checksum. A counter field of `n ≤ 8` bits gives `2^n` payloads, payload
/// `i` with counter value `i` and its checksum; a `keep` counter is
/// followed (the payload is picked by the replaced frame's counter), an
/// `own` one is the gateway's running count.
#[cfg(feature = "std")]
pub fn frames_for(table: &crate::Table<'_>) -> Result<std::vec::Vec<FailSafeFrame>, RecordError> {
    use crate::binding::{BindingSpec, CounterMode};
    let section = table.body().binding.ok_or(RecordError::NoBinding)?;
    let spec = BindingSpec::from_bytes(section).map_err(RecordError::Binding)?;
    spec.validate(table).map_err(RecordError::Binding)?;
    let c = &spec.command;
    let msg = spec.messages[c.message as usize];
    let id = msg.key & !(1 << 31);
    let mut base = [0u8; 8];
    c.write_action(&mut base, table.fail_safe());
    let finish = |mut data: [u8; 8]| {
        if let Some(cs) = &msg.checksum {
            cs.apply(id, &mut data, msg.len);
        }
        data
    };
    let (counter, payloads) = match msg.counter {
        None => (None, std::vec![finish(base)]),
        Some(counter) => {
            if counter.layout.len > 8 {
                return Err(RecordError::CounterTooWide(counter.layout.len));
            }
            let payloads = (0..1u64 << counter.layout.len)
                .map(|i| {
                    let mut data = base;
                    counter.layout.insert(&mut data, i);
                    finish(data)
                })
                .collect();
            let follow = (counter.mode != CounterMode::Own).then_some(counter.layout);
            (follow, payloads)
        }
    };
    Ok(std::vec![FailSafeFrame {
        key: msg.key,
        len: msg.len,
        counter,
        payloads,
    }])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;
    use std::vec::Vec;

    fn counter4() -> Layout {
        Layout {
            start: 51,
            len: 4,
            order: ByteOrder::Motorola,
            signed: false,
            offset: 0,
            float: false,
        }
    }

    fn frames() -> Vec<FailSafeFrame> {
        let payloads = (0..16u8)
            .map(|i| {
                let mut d = [0u8; 8];
                counter4().insert(&mut d, i as u64);
                d[7] = 0xA0 ^ i;
                d
            })
            .collect();
        vec![
            FailSafeFrame {
                key: 0x340,
                len: 8,
                counter: Some(counter4()),
                payloads,
            },
            FailSafeFrame {
                key: (1 << 31) | 0x18DA_F110,
                len: 3,
                counter: None,
                payloads: vec![[1, 2, 3, 0, 0, 0, 0, 0], [4, 5, 6, 0, 0, 0, 0, 0]],
            },
        ]
    }

    #[test]
    fn the_payload_follows_the_replaced_frames_counter() {
        let bytes = encode(&frames(), 7).unwrap();
        let r = FailSafeRecord::parse(&bytes).unwrap();
        assert_eq!(
            (r.num_frames(), r.product_id(), r.is_signed()),
            (2, 7, false)
        );
        for i in 0..16u64 {
            let mut received = [0xFFu8; 8];
            counter4().insert(&mut received, i);
            let (len, d) = r.replacement(0x340, &received, 99).unwrap();
            assert_eq!(len, 8);
            assert_eq!(counter4().extract(&d), i);
            assert_eq!(d[7], 0xA0 ^ i as u8);
        }
        // Without a counter field: by the gateway's own count.
        let ext = (1 << 31) | 0x18DA_F110;
        assert_eq!(
            r.replacement(ext, &[0; 8], 0).unwrap(),
            (3, [1, 2, 3, 0, 0, 0, 0, 0])
        );
        assert_eq!(
            r.replacement(ext, &[0; 8], 3).unwrap(),
            (3, [4, 5, 6, 0, 0, 0, 0, 0])
        );
        // A standard frame with the same number is another frame.
        assert_eq!(r.replacement(0x18DA_F110 & 0x7FF, &[0; 8], 0), None);
        assert_eq!(r.check_product(7), Ok(()));
        assert_eq!(r.check_product(8), Err(FailSafeError::WrongProduct));
        assert_eq!(r.check_product(0), Ok(()));
    }

    #[test]
    fn damaged_records_are_refused_never_misread() {
        let bytes = encode(&frames(), 0).unwrap();
        // Erased flash (0xFF on a part, 0x00 on QEMU): missing.
        assert_eq!(
            FailSafeRecord::parse(&[0xFF; 64]),
            Err(FailSafeError::Missing)
        );
        assert_eq!(FailSafeRecord::parse(&[0; 64]), Err(FailSafeError::Missing));
        // Every truncation is refused; trailing erased bytes are ignored.
        for cut in 0..bytes.len() {
            assert!(FailSafeRecord::parse(&bytes[..cut]).is_err(), "cut {cut}");
        }
        let mut padded = bytes.clone();
        padded.extend_from_slice(&[0xFF; 100]);
        assert!(FailSafeRecord::parse(&padded).is_ok());
        // Every single bit flip is refused (the CRC or a field check).
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(FailSafeRecord::parse(&b).is_err(), "byte {i} bit {bit}");
            }
        }
        // A counter field whose cycle is not 2^len is malformed.
        let mut f = frames();
        f[0].payloads.pop();
        assert_eq!(encode(&f, 0), Err(FailSafeError::Malformed));
        assert_eq!(encode(&[], 0), Err(FailSafeError::Malformed));
    }

    #[cfg(feature = "signature")]
    #[test]
    fn signed_records_verify_with_their_key_only() {
        let pair = salty::Keypair::from(&[7u8; 32]);
        let public = pair.public.to_bytes();
        let id = crate::security::key_id(&public);
        let bytes = sign(&frames(), 0, id, |m| pair.sign(m).to_bytes()).unwrap();
        let r = FailSafeRecord::parse(&bytes).unwrap();
        assert!(r.is_signed());
        assert_eq!(r.verify_signature_by_id(&[public]), Ok(()));
        assert_eq!(
            r.verify_signature_by_id(&[[1; 32]]),
            Err(FailSafeError::UnknownKey)
        );
        let unsigned = encode(&frames(), 0).unwrap();
        let u = FailSafeRecord::parse(&unsigned).unwrap();
        assert_eq!(
            u.verify_signature_by_id(&[public]),
            Err(FailSafeError::Unsigned)
        );
        let mut forged = bytes.clone();
        let last = forged.len() - 1;
        forged[last] ^= 1;
        let f = FailSafeRecord::parse(&forged).unwrap();
        assert_eq!(
            f.verify_signature_by_id(&[public]),
            Err(FailSafeError::BadSignature)
        );
    }
}
