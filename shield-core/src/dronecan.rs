//! DroneCAN (UAVCAN v0) transport on classic CAN: the 29-bit identifier,
//! the tail byte, the transfer CRC, and multi-frame transfers split and
//! reassembled in fixed buffers.
//!
//! This is the layer a DroneCAN binding stands on: it turns frames into
//! transfers (the serialized message bytes) and back, with the rules of
//! the DroneCAN specification as `libcanard` implements them:
//!
//! * a frame's last data byte is the tail byte: start of transfer (bit 7),
//!   end of transfer (bit 6), toggle (bit 5), transfer ID (bits 4..0);
//! * a transfer of at most 7 bytes is one frame (start and end set, toggle
//!   0); a longer one starts with the 16-bit transfer CRC (little-endian)
//!   followed by the payload, 7 bytes per frame including the CRC, with the
//!   toggle alternating from 0;
//! * the transfer CRC is CRC-16-CCITT (polynomial 0x1021, initial 0xFFFF,
//!   not reflected) over the data type signature (8 bytes,
//!   little-endian) and then the payload;
//! * a reassembly restarts on a start frame, and drops the transfer on a
//!   wrong toggle, a transfer ID that is not the one in progress, a frame
//!   with no start, a payload past its buffer, a bad CRC, or a gap of more
//!   than [`TRANSFER_TIMEOUT_US`] between frames.
//!
//! [`Fields`] and [`FieldsMut`] read and write the scalar fields of a
//! transfer's payload at their DSDL bit offsets.
//!
//! Capacity is fixed at compile time ([`Reassembler`]'s `N`): no
//! allocation, and a transfer longer than `N` bytes is refused as
//! [`RxError::Overflow`], never truncated.
//!
//! ```
//! use shield_core::dronecan::{split, Reassembler, TailByte};
//!
//! // A 12-byte transfer goes as two frames and comes back whole.
//! let payload = *b"hello, drone";
//! let signature = 0x217F_5C87_D7EC_951D; // uavcan.equipment.esc.RawCommand
//! let mut frames = heapless::Vec::<heapless::Vec<u8, 8>, 4>::new();
//! split(&payload, signature, 3, |frame| frames.push(heapless::Vec::from_slice(frame).unwrap()).unwrap())
//!     .unwrap();
//! assert_eq!(frames.len(), 2);
//! assert!(TailByte(*frames[0].last().unwrap()).start());
//! let mut rx = Reassembler::<64>::new();
//! assert_eq!(rx.push(&frames[0], 0, signature), Ok(None));
//! assert_eq!(rx.push(&frames[1], 100, signature), Ok(Some(&payload[..])));
//! ```

/// Payload bytes of one classic CAN frame besides its tail byte.
pub const FRAME_PAYLOAD: usize = 7;

/// Longest gap between two frames of one transfer (DroneCAN: 2 s).
pub const TRANSFER_TIMEOUT_US: u64 = 2_000_000;

/// What a 29-bit DroneCAN identifier addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A broadcast message of a data type (16-bit ID).
    Message {
        /// The data type ID.
        data_type: u16,
    },
    /// A message from a node without a node ID (source 0): only the two
    /// lowest bits of its data type ID are in the identifier.
    Anonymous {
        /// The identifier's discriminator (bits 23..10).
        discriminator: u16,
        /// The two lowest bits of the data type ID.
        data_type_low: u8,
    },
    /// A service request or response (8-bit data type ID).
    Service {
        /// The data type ID.
        data_type: u8,
        /// A request (else a response).
        request: bool,
        /// The destination node ID.
        destination: u8,
    },
}

/// A 29-bit DroneCAN CAN identifier.
///
/// ```
/// use shield_core::dronecan::{CanId, Kind};
///
/// let id = CanId::message(8, 1030, 42); // esc.RawCommand from node 42
/// assert_eq!(id.0, 0x0804_062A);
/// assert_eq!(id.kind(), Kind::Message { data_type: 1030 });
/// assert_eq!((id.priority(), id.source()), (8, 42));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanId(pub u32);

impl CanId {
    /// The identifier of a message of `data_type` at `priority` (0–31,
    /// lower is more urgent) from node `source` (1–127).
    pub const fn message(priority: u8, data_type: u16, source: u8) -> CanId {
        CanId(((priority as u32 & 0x1F) << 24) | ((data_type as u32) << 8) | (source as u32 & 0x7F))
    }

    /// The priority (bits 28..24).
    pub const fn priority(self) -> u8 {
        ((self.0 >> 24) & 0x1F) as u8
    }

    /// The source node ID (bits 6..0; 0 for an anonymous message).
    pub const fn source(self) -> u8 {
        (self.0 & 0x7F) as u8
    }

    /// What the identifier addresses.
    pub const fn kind(self) -> Kind {
        if self.0 & (1 << 7) != 0 {
            Kind::Service {
                data_type: ((self.0 >> 16) & 0xFF) as u8,
                request: self.0 & (1 << 15) != 0,
                destination: ((self.0 >> 8) & 0x7F) as u8,
            }
        } else if self.source() == 0 {
            Kind::Anonymous {
                discriminator: ((self.0 >> 10) & 0x3FFF) as u16,
                data_type_low: ((self.0 >> 8) & 0x3) as u8,
            }
        } else {
            Kind::Message {
                data_type: ((self.0 >> 8) & 0xFFFF) as u16,
            }
        }
    }
}

/// The last data byte of a DroneCAN frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TailByte(pub u8);

impl TailByte {
    /// A tail byte from its fields (`transfer_id` modulo 32).
    pub const fn new(start: bool, end: bool, toggle: bool, transfer_id: u8) -> TailByte {
        TailByte(
            ((start as u8) << 7)
                | ((end as u8) << 6)
                | ((toggle as u8) << 5)
                | (transfer_id & 0x1F),
        )
    }

    /// Start of transfer.
    pub const fn start(self) -> bool {
        self.0 & 0x80 != 0
    }

    /// End of transfer.
    pub const fn end(self) -> bool {
        self.0 & 0x40 != 0
    }

    /// The toggle bit.
    pub const fn toggle(self) -> bool {
        self.0 & 0x20 != 0
    }

    /// The transfer ID (0–31).
    pub const fn transfer_id(self) -> u8 {
        self.0 & 0x1F
    }
}

/// The transfer CRC: CRC-16-CCITT (0x1021, initial 0xFFFF) over the data
/// type signature, little-endian, and the bytes added after it.
///
/// ```
/// use shield_core::dronecan::Crc16;
///
/// // The CRC-16/CCITT-FALSE check value.
/// assert_eq!(Crc16::plain().update(b"123456789").value(), 0x29B1);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc16(u16);

impl Crc16 {
    /// The CRC of a transfer of the data type with `signature`, before
    /// any payload.
    pub fn new(signature: u64) -> Crc16 {
        Crc16::plain().update(&signature.to_le_bytes())
    }

    /// The CRC with its initial value only (no signature).
    pub const fn plain() -> Crc16 {
        Crc16(0xFFFF)
    }

    /// The CRC after `bytes`.
    pub fn update(self, bytes: &[u8]) -> Crc16 {
        let mut crc = self.0;
        for &b in bytes {
            crc ^= u16::from(b) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ 0x1021
                } else {
                    crc << 1
                };
            }
        }
        Crc16(crc)
    }

    /// The CRC's value.
    pub const fn value(self) -> u16 {
        self.0
    }
}

/// Why a frame did not continue or complete a transfer. The reassembly is
/// reset in every case but [`RxError::Empty`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum RxError {
    /// A frame without data (no tail byte).
    Empty,
    /// A frame longer than a classic CAN frame's 8 bytes.
    TooLong,
    /// A frame that continues a transfer whose start was not seen.
    MissedStart,
    /// The toggle bit is not the one expected.
    WrongToggle,
    /// The transfer ID is not the one of the transfer in progress.
    UnexpectedTransferId,
    /// The first frame of a multi-frame transfer has no room for its CRC
    /// and a payload byte.
    ShortFrame,
    /// The transfer is longer than the buffer.
    Overflow,
    /// The transfer's CRC does not match its payload.
    BadCrc,
    /// A [`Router`] has no free stream for a new source node (all its
    /// streams are taken by others within [`TRANSFER_TIMEOUT_US`]).
    NoStream,
}

/// Reassembles the transfers of one stream (one data type from one source
/// node) in an `N`-byte buffer.
#[derive(Debug, Clone)]
pub struct Reassembler<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// A multi-frame transfer is in progress.
    active: bool,
    transfer_id: u8,
    next_toggle: bool,
    /// The CRC the first frame gave and the one computed so far.
    expected_crc: u16,
    crc: Crc16,
    /// When the last frame of the transfer in progress arrived.
    last_us: u64,
}

impl<const N: usize> Default for Reassembler<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Reassembler<N> {
    /// No transfer in progress.
    pub const fn new() -> Self {
        Reassembler {
            buf: [0; N],
            len: 0,
            active: false,
            transfer_id: 0,
            next_toggle: false,
            expected_crc: 0,
            crc: Crc16::plain(),
            last_us: 0,
        }
    }

    /// Whether a multi-frame transfer has begun and not ended.
    pub const fn in_progress(&self) -> bool {
        self.active
    }

    /// Takes one frame's data (`frame`, tail byte included) received at
    /// `now_us` for a data type with `signature`: `Ok(Some(payload))` when
    /// it completes a transfer, `Ok(None)` when the transfer goes on.
    pub fn push(
        &mut self,
        frame: &[u8],
        now_us: u64,
        signature: u64,
    ) -> Result<Option<&[u8]>, RxError> {
        let Some((&tail, data)) = frame.split_last() else {
            return Err(RxError::Empty);
        };
        if frame.len() > FRAME_PAYLOAD + 1 {
            self.active = false;
            return Err(RxError::TooLong);
        }
        let tail = TailByte(tail);
        if tail.start() {
            // A start frame restarts the stream, whatever was in progress.
            self.active = false;
            if tail.end() {
                if data.len() > N {
                    return Err(RxError::Overflow);
                }
                self.buf[..data.len()].copy_from_slice(data);
                return Ok(Some(&self.buf[..data.len()]));
            }
            if tail.toggle() {
                return Err(RxError::WrongToggle);
            }
            let [lo, hi, payload @ ..] = data else {
                return Err(RxError::ShortFrame);
            };
            if payload.is_empty() {
                return Err(RxError::ShortFrame);
            }
            if payload.len() > N {
                return Err(RxError::Overflow);
            }
            self.buf[..payload.len()].copy_from_slice(payload);
            self.len = payload.len();
            self.expected_crc = u16::from_le_bytes([*lo, *hi]);
            self.crc = Crc16::new(signature).update(payload);
            self.transfer_id = tail.transfer_id();
            self.next_toggle = true;
            self.active = true;
            self.last_us = now_us;
            return Ok(None);
        }
        if !self.active || now_us.saturating_sub(self.last_us) > TRANSFER_TIMEOUT_US {
            self.active = false;
            return Err(RxError::MissedStart);
        }
        if tail.toggle() != self.next_toggle {
            self.active = false;
            return Err(RxError::WrongToggle);
        }
        if tail.transfer_id() != self.transfer_id {
            self.active = false;
            return Err(RxError::UnexpectedTransferId);
        }
        let end = self.len + data.len();
        if end > N {
            self.active = false;
            return Err(RxError::Overflow);
        }
        self.buf[self.len..end].copy_from_slice(data);
        self.len = end;
        self.crc = self.crc.update(data);
        self.next_toggle = !self.next_toggle;
        self.last_us = now_us;
        if !tail.end() {
            return Ok(None);
        }
        self.active = false;
        if self.crc.value() != self.expected_crc {
            return Err(RxError::BadCrc);
        }
        Ok(Some(&self.buf[..self.len]))
    }
}

/// A transfer reassembled by a [`Router`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transfer<'a> {
    /// The data type ID.
    pub data_type: u16,
    /// The source node ID.
    pub source: u8,
    /// The priority of its frames.
    pub priority: u8,
    /// Its transfer ID.
    pub transfer_id: u8,
    /// The serialized message.
    pub payload: &'a [u8],
}

/// One reassembly stream of a [`Router`]: a data type from a source.
#[derive(Debug, Clone)]
struct Stream<const N: usize> {
    /// `(subscription, source)` while in use.
    key: Option<(usize, u8)>,
    last_us: u64,
    rx: Reassembler<N>,
}

/// Routes the frames of broadcast messages to bounded reassembly
/// streams: `S` subscribed data types, `K` streams of `N` bytes each, one
/// per (data type, source node) pair seen, so a gateway that observes a
/// few message types from a few nodes reassembles their transfers
/// interleaved on one bus without allocating.
///
/// Frames of data types not subscribed, service frames and anonymous
/// messages are not routed (`None`). A new (data type, source) pair takes
/// a stream that is free, between two transfers, or silent for longer
/// than [`TRANSFER_TIMEOUT_US`]; with none (all `K` in the middle of a
/// transfer), its frame is refused as [`RxError::NoStream`].
///
/// ```
/// use shield_core::dronecan::{split, CanId, Router};
///
/// const SIG: u64 = 0x249C_2654_8A71_1966; // power.BatteryInfo
/// let mut router = Router::<2, 4, 64>::new();
/// router.subscribe(1092, SIG).unwrap();
/// let payload = [7u8; 12];
/// let id = CanId::message(16, 1092, 5);
/// let mut done = None;
/// split(&payload, SIG, 0, |f| {
///     if let Some(r) = router.push(id, f, 0) {
///         done = r.ok().map(|t| (t.source, t.payload.len()));
///     }
/// }).unwrap();
/// assert_eq!(done, Some((5, 12)));
/// ```
#[derive(Debug, Clone)]
pub struct Router<const S: usize, const K: usize, const N: usize> {
    /// `(data type, signature)` per subscription.
    subscriptions: heapless::Vec<(u16, u64), S>,
    streams: [Stream<N>; K],
}

impl<const S: usize, const K: usize, const N: usize> Default for Router<S, K, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const S: usize, const K: usize, const N: usize> Router<S, K, N> {
    /// No subscriptions, every stream free.
    pub fn new() -> Self {
        Router {
            subscriptions: heapless::Vec::new(),
            streams: core::array::from_fn(|_| Stream {
                key: None,
                last_us: 0,
                rx: Reassembler::new(),
            }),
        }
    }

    /// Routes the messages of `data_type`, whose DSDL signature is
    /// `signature`; `Err` when `S` data types are subscribed already (a
    /// data type subscribed twice keeps its first signature).
    pub fn subscribe(&mut self, data_type: u16, signature: u64) -> Result<(), (u16, u64)> {
        if self.subscriptions.iter().any(|&(d, _)| d == data_type) {
            return Ok(());
        }
        self.subscriptions.push((data_type, signature))
    }

    /// Takes one frame (identifier `id`, data with its tail byte) received
    /// at `now_us`: `None` when it is not routed or continues a transfer,
    /// `Some(Ok(transfer))` when it completes one, `Some(Err(e))` when it
    /// is refused (the errors of [`Reassembler::push`], and
    /// [`RxError::NoStream`]).
    pub fn push(
        &mut self,
        id: CanId,
        frame: &[u8],
        now_us: u64,
    ) -> Option<Result<Transfer<'_>, RxError>> {
        let Kind::Message { data_type } = id.kind() else {
            return None;
        };
        let sub = self
            .subscriptions
            .iter()
            .position(|&(d, _)| d == data_type)?;
        let signature = self.subscriptions[sub].1;
        let key = Some((sub, id.source()));
        let slot = match self.streams.iter().position(|s| s.key == key) {
            Some(k) => k,
            None => {
                // A stream between two transfers holds nothing; one in the
                // middle of a transfer is kept until that times out.
                let free = self.streams.iter().position(|s| {
                    s.key.is_none()
                        || !s.rx.in_progress()
                        || now_us.saturating_sub(s.last_us) > TRANSFER_TIMEOUT_US
                });
                let Some(k) = free else {
                    return Some(Err(RxError::NoStream));
                };
                self.streams[k] = Stream {
                    key,
                    last_us: now_us,
                    rx: Reassembler::new(),
                };
                k
            }
        };
        let stream = &mut self.streams[slot];
        stream.last_us = now_us;
        let transfer_id = frame.last().map_or(0, |&t| TailByte(t).transfer_id());
        Some(match stream.rx.push(frame, now_us, signature) {
            Ok(None) => return None,
            Ok(Some(payload)) => Ok(Transfer {
                data_type,
                source: id.source(),
                priority: id.priority(),
                transfer_id,
                payload,
            }),
            Err(e) => Err(e),
        })
    }
}

/// Why a transfer could not be split into frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TxError {
    /// An empty multi-frame payload cannot be sent; a transfer of more
    /// than 2^16 frames' worth is refused too.
    Length,
}

/// Splits the transfer `payload` of a data type with `signature` into
/// frames with `transfer_id`, handing each frame's data (tail byte
/// included, at most 8 bytes) to `emit` in order.
pub fn split(
    payload: &[u8],
    signature: u64,
    transfer_id: u8,
    mut emit: impl FnMut(&[u8]),
) -> Result<(), TxError> {
    let mut frame = [0u8; FRAME_PAYLOAD + 1];
    if payload.len() <= FRAME_PAYLOAD {
        frame[..payload.len()].copy_from_slice(payload);
        frame[payload.len()] = TailByte::new(true, true, false, transfer_id).0;
        emit(&frame[..=payload.len()]);
        return Ok(());
    }
    if payload.len() > (1 << 16) * FRAME_PAYLOAD {
        return Err(TxError::Length);
    }
    let crc = Crc16::new(signature).update(payload).value().to_le_bytes();
    // The stream of frame bytes: the CRC, then the payload.
    let total = payload.len() + 2;
    let byte = |i: usize| if i < 2 { crc[i] } else { payload[i - 2] };
    let mut toggle = false;
    let mut at = 0;
    while at < total {
        let n = (total - at).min(FRAME_PAYLOAD);
        for (k, slot) in frame.iter_mut().take(n).enumerate() {
            *slot = byte(at + k);
        }
        let (start, end) = (at == 0, at + n == total);
        frame[n] = TailByte::new(start, end, toggle, transfer_id).0;
        emit(&frame[..=n]);
        toggle = !toggle;
        at += n;
    }
    Ok(())
}

/// Reads the scalar fields of a DroneCAN payload, as DSDL serializes them
/// (`libcanard`'s `canardDecodeScalar`): fields are packed one after the
/// other without padding, the bit stream is read most significant bit
/// first within each byte, and a field of `n` bits holds its value's
/// little-endian bytes, the last one cut to its `n % 8` low bits.
///
/// ```
/// use shield_core::dronecan::Fields;
///
/// // esc.RawCommand [1000, -1, 8191, 0]: four int14 fields.
/// let payload = [0xE8, 0x0F, 0xFF, 0xFF, 0xF7, 0xC0, 0x00];
/// let f = Fields(&payload);
/// assert_eq!(f.int(0, 14), Some(1000));
/// assert_eq!(f.int(14, 14), Some(-1));
/// assert_eq!(f.uint(28, 14), Some(8191));
/// assert_eq!(f.int(56, 14), None); // past the payload
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Fields<'a>(pub &'a [u8]);

impl Fields<'_> {
    /// The unsigned field of `bits` (1–64) bits at bit `offset`, or `None`
    /// past the payload.
    pub fn uint(&self, offset: usize, bits: u8) -> Option<u64> {
        if bits == 0 || bits > 64 || offset + bits as usize > self.0.len() * 8 {
            return None;
        }
        let mut value = 0u64;
        let mut at = offset;
        let (full, rest) = (bits / 8, bits % 8);
        for k in 0..full {
            value |= self.take(&mut at, 8) << (8 * k);
        }
        if rest > 0 {
            value |= self.take(&mut at, rest) << (8 * full);
        }
        Some(value)
    }

    /// The signed (two's complement) field of `bits` (2–64) bits at bit
    /// `offset`.
    pub fn int(&self, offset: usize, bits: u8) -> Option<i64> {
        let v = self.uint(offset, bits)?;
        if bits < 2 {
            return None;
        }
        let shift = 64 - u32::from(bits);
        Some(((v << shift) as i64) >> shift)
    }

    /// The IEEE half-precision field at bit `offset`, as an `f32`.
    pub fn float16(&self, offset: usize) -> Option<f32> {
        self.uint(offset, 16).map(|h| float16_to_f32(h as u16))
    }

    /// The single-precision field at bit `offset`.
    pub fn float32(&self, offset: usize) -> Option<f32> {
        self.uint(offset, 32).map(|b| f32::from_bits(b as u32))
    }

    /// `n` bits (at most 8) from the stream at `*at`, most significant
    /// first; the caller has checked the bounds.
    fn take(&self, at: &mut usize, n: u8) -> u64 {
        let mut v = 0u64;
        for _ in 0..n {
            let bit = (self.0[*at / 8] >> (7 - *at % 8)) & 1;
            v = (v << 1) | u64::from(bit);
            *at += 1;
        }
        v
    }
}

/// Writes scalar fields into a DroneCAN payload buffer, the inverse of
/// [`Fields`] (`libcanard`'s `canardEncodeScalar`).
#[derive(Debug)]
pub struct FieldsMut<'a>(pub &'a mut [u8]);

impl FieldsMut<'_> {
    /// Writes the low `bits` (1–64) bits of `value` at bit `offset`;
    /// `false` (and nothing written) past the buffer.
    pub fn set_uint(&mut self, offset: usize, bits: u8, value: u64) -> bool {
        if bits == 0 || bits > 64 || offset + bits as usize > self.0.len() * 8 {
            return false;
        }
        let mut at = offset;
        let (full, rest) = (bits / 8, bits % 8);
        for k in 0..full {
            self.put(&mut at, 8, (value >> (8 * k)) & 0xFF);
        }
        if rest > 0 {
            self.put(&mut at, rest, (value >> (8 * full)) & ((1 << rest) - 1));
        }
        true
    }

    /// Writes `value` as a signed field of `bits` bits (its low bits, two's
    /// complement).
    pub fn set_int(&mut self, offset: usize, bits: u8, value: i64) -> bool {
        self.set_uint(offset, bits, value as u64)
    }

    fn put(&mut self, at: &mut usize, n: u8, v: u64) {
        for j in (0..n).rev() {
            let mask = 1u8 << (7 - *at % 8);
            if (v >> j) & 1 == 1 {
                self.0[*at / 8] |= mask;
            } else {
                self.0[*at / 8] &= !mask;
            }
            *at += 1;
        }
    }
}

/// `uavcan.equipment.esc.RawCommand` (data type 1030): `int14[<=20] cmd`,
/// the ESC setpoints a DroneCAN gateway rewrites. As the message's last
/// field the array has no length prefix: its length is the payload's bits
/// divided by 14.
///
/// ```
/// use shield_core::dronecan::RawCommand;
///
/// let cmd = RawCommand::decode(&[0xE8, 0x0F, 0xFF, 0xFF, 0xF7, 0xC0, 0x00]);
/// assert_eq!(cmd.as_slice(), &[1000, -1, 8191, 0]);
/// let mut out = [0u8; RawCommand::MAX_PAYLOAD];
/// let n = RawCommand::encode(&cmd, &mut out).unwrap();
/// assert_eq!(out[..n], [0xE8, 0x0F, 0xFF, 0xFF, 0xF7, 0xC0, 0x00]);
/// ```
pub struct RawCommand;

impl RawCommand {
    /// The data type ID.
    pub const DATA_TYPE: u16 = 1030;
    /// The DSDL signature.
    pub const SIGNATURE: u64 = 0x217F_5C87_D7EC_951D;
    /// The most setpoints a message holds.
    pub const MAX_CMDS: usize = 20;
    /// The longest payload, in bytes (20 × 14 bits).
    pub const MAX_PAYLOAD: usize = 35;

    /// The setpoints of a payload (at most [`Self::MAX_CMDS`]; bits past
    /// the last whole setpoint are padding).
    pub fn decode(payload: &[u8]) -> heapless::Vec<i16, 20> {
        let f = Fields(payload);
        (0..(payload.len() * 8 / 14).min(Self::MAX_CMDS))
            .filter_map(|k| f.int(14 * k, 14).map(|v| v as i16))
            .collect()
    }

    /// Writes `cmds` (each within −8192..=8191) into `out`: the payload's
    /// length, or `None` if a setpoint is out of range, there are more
    /// than [`Self::MAX_CMDS`], or `out` is too short.
    pub fn encode(cmds: &[i16], out: &mut [u8]) -> Option<usize> {
        let len = (cmds.len() * 14).div_ceil(8);
        if cmds.len() > Self::MAX_CMDS
            || out.len() < len
            || cmds.iter().any(|&c| !(-8192..=8191).contains(&c))
        {
            return None;
        }
        let out = &mut out[..len];
        out.fill(0);
        let mut w = FieldsMut(out);
        for (k, &c) in cmds.iter().enumerate() {
            w.set_int(14 * k, 14, i64::from(c));
        }
        Some(len)
    }
}

/// An IEEE half-precision value as an `f32` (exact: every half is a
/// single).
pub fn float16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1F);
    let mant = u32::from(h & 0x3FF);
    let bits = match (exp, mant) {
        (0, 0) => sign,
        // Subnormal: normalise.
        (0, m) => {
            let shift = m.leading_zeros() - 21;
            let m = (m << shift) & 0x3FF;
            sign | ((127 - 15 + 1 - shift) << 23) | (m << 13)
        }
        (0x1F, 0) => sign | 0x7F80_0000,
        (0x1F, m) => sign | 0x7F80_0000 | (m << 13),
        (e, m) => sign | ((e + 127 - 15) << 23) | (m << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIG: u64 = 0x217F_5C87_D7EC_951D;

    fn frames(payload: &[u8], tid: u8) -> heapless::Vec<heapless::Vec<u8, 8>, 64> {
        let mut out = heapless::Vec::new();
        split(payload, SIG, tid, |f| {
            out.push(heapless::Vec::from_slice(f).unwrap()).unwrap()
        })
        .unwrap();
        out
    }

    #[test]
    fn fields_read_what_they_write_and_match_pydronecan() {
        // pydronecan: RawCommand(cmd=[1000, -1, 8191, 0]) from node 42,
        // transfer 3, priority 8 is frame 0x0804062A e80ffffff7c000c3.
        let mut payload = [0u8; 7];
        let mut w = FieldsMut(&mut payload);
        for (k, v) in [1000i64, -1, 8191, 0].into_iter().enumerate() {
            assert!(w.set_int(14 * k, 14, v));
        }
        assert_eq!(payload, [0xE8, 0x0F, 0xFF, 0xFF, 0xF7, 0xC0, 0x00]);
        let mut out = heapless::Vec::<u8, 8>::new();
        split(&payload, SIG, 3, |f| out.extend_from_slice(f).unwrap()).unwrap();
        assert_eq!(out[..], [0xE8, 0x0F, 0xFF, 0xFF, 0xF7, 0xC0, 0x00, 0xC3]);
        assert_eq!(CanId::message(8, 1030, 42).0, 0x0804_062A);
        // Random fields of every width round-trip.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..2000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let bits = 1 + (x % 64) as u8;
            let offset = (x >> 8) as usize % 40;
            let value = (x >> 3)
                & if bits == 64 {
                    u64::MAX
                } else {
                    (1 << bits) - 1
                };
            let mut buf = [0xA5u8; 16];
            let before = buf;
            assert!(FieldsMut(&mut buf).set_uint(offset, bits, value));
            assert_eq!(Fields(&buf).uint(offset, bits), Some(value));
            // Bits outside the field are untouched.
            for b in (0..offset).chain(offset + bits as usize..128) {
                let bit = |a: &[u8; 16]| (a[b / 8] >> (7 - b % 8)) & 1;
                assert_eq!(bit(&buf), bit(&before));
            }
        }
        assert!(!FieldsMut(&mut [0u8; 2]).set_uint(10, 8, 1));
        assert_eq!(Fields(&[0x80]).int(0, 1), None);
    }

    #[test]
    fn raw_commands_refuse_what_they_cannot_hold() {
        let mut out = [0u8; RawCommand::MAX_PAYLOAD];
        assert_eq!(RawCommand::encode(&[8192], &mut out), None);
        assert_eq!(RawCommand::encode(&[-8193], &mut out), None);
        assert_eq!(RawCommand::encode(&[0; 21], &mut out), None);
        assert_eq!(RawCommand::encode(&[1, 2], &mut out[..3]), None);
        let full = [-8192i16; 20];
        assert_eq!(RawCommand::encode(&full, &mut out), Some(35));
        assert_eq!(RawCommand::decode(&out).as_slice(), &full[..]);
        assert_eq!(RawCommand::encode(&[], &mut out), Some(0));
        assert!(RawCommand::decode(&[]).is_empty());
        // Bits past the last whole setpoint are padding.
        assert_eq!(RawCommand::decode(&[0xFF]).len(), 0);
    }

    #[test]
    fn half_precision_values_convert_exactly() {
        assert_eq!(float16_to_f32(0x3C00), 1.0);
        assert_eq!(float16_to_f32(0xC000), -2.0);
        assert_eq!(float16_to_f32(0x7BFF), 65504.0);
        assert_eq!(float16_to_f32(0x0001), 2f32.powi(-24));
        assert_eq!(float16_to_f32(0x0400), 2f32.powi(-14));
        assert_eq!(float16_to_f32(0x7C00), f32::INFINITY);
        assert!(float16_to_f32(0x7E00).is_nan());
        assert_eq!(float16_to_f32(0x8000).to_bits(), (-0.0f32).to_bits());
        assert_eq!(float16_to_f32(0x4A40), 12.5);
    }

    #[test]
    fn a_router_keeps_streams_in_transfer_and_reuses_idle_ones() {
        let mut router = Router::<1, 1, 64>::new();
        router.subscribe(1030, SIG).unwrap();
        assert!(router.subscribe(1030, 0).is_ok());
        let long = frames(&[1u8; 20], 0);
        let (a, b) = (CanId::message(8, 1030, 1), CanId::message(8, 1030, 2));
        assert_eq!(router.push(a, &long[0], 0), None);
        // Node 2 finds the one stream in the middle of node 1's transfer.
        assert_eq!(router.push(b, &long[0], 1), Some(Err(RxError::NoStream)));
        for f in &long[1..3] {
            assert_eq!(router.push(a, f, 2), None);
        }
        let done = router.push(a, &long[3], 3).unwrap().unwrap();
        assert_eq!((done.source, done.payload), (1, &[1u8; 20][..]));
        // Now idle, the stream serves node 2.
        assert_eq!(router.push(b, &long[0], 4), None);
        // Or after a silence past the timeout, even in the middle.
        assert_eq!(router.push(a, &long[0], TRANSFER_TIMEOUT_US + 10), None);
        // Other data types, services and anonymous frames are not routed.
        assert_eq!(router.push(CanId::message(8, 1031, 1), &long[0], 0), None);
        assert_eq!(router.push(CanId(1 << 7 | 3), &long[0], 0), None);
        assert_eq!(router.push(CanId(1030 << 8), &long[0], 0), None);
    }

    #[test]
    fn crc_matches_the_published_check_value_and_covers_the_signature() {
        assert_eq!(Crc16::plain().update(b"123456789").value(), 0x29B1);
        assert_ne!(Crc16::new(SIG).value(), Crc16::new(SIG ^ 1).value());
        // Adding in pieces is adding at once.
        assert_eq!(
            Crc16::new(SIG).update(b"1234").update(b"56789"),
            Crc16::new(SIG).update(b"123456789")
        );
    }

    #[test]
    fn identifiers_and_tail_bytes_round_trip() {
        let id = CanId::message(31, 0xFFFF, 127);
        assert_eq!(id.0, 0x1FFF_FF7F);
        assert_eq!(id.kind(), Kind::Message { data_type: 0xFFFF });
        // Service: request from node 10 to node 20, type 1 (GetNodeInfo).
        let service = CanId((16 << 24) | (1 << 16) | (1 << 15) | (20 << 8) | (1 << 7) | 10);
        assert_eq!(
            service.kind(),
            Kind::Service {
                data_type: 1,
                request: true,
                destination: 20
            }
        );
        assert_eq!(service.source(), 10);
        let anonymous = CanId((30 << 24) | (0x1234 << 10) | (1 << 8));
        assert_eq!(
            anonymous.kind(),
            Kind::Anonymous {
                discriminator: 0x1234,
                data_type_low: 1
            }
        );
        for b in 0..=255u8 {
            let t = TailByte(b);
            assert_eq!(
                TailByte::new(t.start(), t.end(), t.toggle(), t.transfer_id()),
                t
            );
        }
    }

    #[test]
    fn every_length_splits_and_reassembles() {
        for len in 0..=200usize {
            let payload: heapless::Vec<u8, 200> = (0..len).map(|i| (i * 7 + 3) as u8).collect();
            let fs = frames(&payload, (len % 32) as u8);
            let expected = if len <= 7 { 1 } else { (len + 2).div_ceil(7) };
            assert_eq!(fs.len(), expected, "{len}");
            let mut rx = Reassembler::<200>::new();
            for (k, f) in fs.iter().enumerate() {
                let t = TailByte(*f.last().unwrap());
                assert_eq!((t.start(), t.end()), (k == 0, k + 1 == fs.len()));
                assert_eq!(t.toggle(), k % 2 == 1);
                let got = rx.push(f, k as u64 * 1000, SIG).unwrap();
                if k + 1 == fs.len() {
                    assert_eq!(got, Some(&payload[..]), "{len}");
                } else {
                    assert_eq!(got, None);
                }
            }
        }
    }

    #[test]
    fn faults_are_refused_and_reset_the_stream() {
        let payload = [0x5Au8; 20];
        let fs = frames(&payload, 5);
        assert_eq!(fs.len(), 4);
        let mut rx = Reassembler::<32>::new();
        // No start.
        assert_eq!(rx.push(&fs[1], 0, SIG), Err(RxError::MissedStart));
        // A frame lost: the toggle of the next one is wrong.
        assert_eq!(rx.push(&fs[0], 0, SIG), Ok(None));
        assert_eq!(rx.push(&fs[2], 1, SIG), Err(RxError::WrongToggle));
        assert_eq!(rx.push(&fs[3], 2, SIG), Err(RxError::MissedStart));
        // Another transfer's frame in the middle.
        let other = frames(&payload, 6);
        assert_eq!(rx.push(&fs[0], 0, SIG), Ok(None));
        assert_eq!(
            rx.push(&other[1], 1, SIG),
            Err(RxError::UnexpectedTransferId)
        );
        // A corrupted byte: the CRC catches it.
        let mut bad = fs[2].clone();
        bad[0] ^= 1;
        assert_eq!(rx.push(&fs[0], 0, SIG), Ok(None));
        assert_eq!(rx.push(&fs[1], 1, SIG), Ok(None));
        assert_eq!(rx.push(&bad, 2, SIG), Ok(None));
        assert_eq!(rx.push(&fs[3], 3, SIG), Err(RxError::BadCrc));
        // The wrong signature: the CRC catches that too.
        for (k, f) in fs.iter().enumerate() {
            let r = rx.push(f, k as u64, SIG ^ 0xFF);
            if k == 3 {
                assert_eq!(r, Err(RxError::BadCrc));
            }
        }
        // Too slow: the gap times the transfer out.
        assert_eq!(rx.push(&fs[0], 0, SIG), Ok(None));
        assert_eq!(
            rx.push(&fs[1], TRANSFER_TIMEOUT_US + 1, SIG),
            Err(RxError::MissedStart)
        );
        // A transfer past the buffer is refused, not cut.
        let mut small = Reassembler::<16>::new();
        let mut last = Ok(None);
        for (k, f) in fs.iter().enumerate() {
            last = small.push(f, k as u64, SIG);
            if last.is_err() {
                break;
            }
        }
        assert_eq!(last, Err(RxError::Overflow));
        // Malformed frames.
        assert_eq!(rx.push(&[], 0, SIG), Err(RxError::Empty));
        assert_eq!(rx.push(&[0; 9], 0, SIG), Err(RxError::TooLong));
        let short = [0x12, TailByte::new(true, false, false, 0).0];
        assert_eq!(rx.push(&short, 0, SIG), Err(RxError::ShortFrame));
        // A start frame in the middle restarts the transfer.
        assert_eq!(rx.push(&fs[0], 0, SIG), Ok(None));
        assert_eq!(rx.push(&fs[1], 1, SIG), Ok(None));
        for (k, f) in fs.iter().enumerate() {
            let r = rx.push(f, 2 + k as u64, SIG).unwrap();
            assert_eq!(r.is_some(), k == 3);
        }
    }
}
