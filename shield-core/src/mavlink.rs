//! MAVLink 2 transport on a serial link: framing, the frame CRC with each
//! message's CRC_EXTRA, a streaming parser in a fixed buffer, payload
//! fields, and a writer that rewrites or builds frames.
//!
//! This is the layer a MAVLink binding stands on (the analogue of
//! [`crate::dronecan`]). It follows the MAVLink serialization rules (the
//! protocol's serialization and signing guides), checked against
//! rust-mavlink, this module's test oracle:
//!
//! * a MAVLink 2 frame is `0xFD`, payload length, incompat flags, compat
//!   flags, sequence, system ID, component ID, a 24-bit message ID
//!   (little-endian), the payload, the CRC (little-endian) and, when
//!   incompat flag bit 0 is set, a 13-byte signature;
//! * a MAVLink 1 frame (`0xFE`, length, sequence, system, component, 8-bit
//!   message ID, payload, CRC) is read too, so a link that mixes versions
//!   can be forwarded; frames are built as MAVLink 2 only;
//! * the CRC is CRC-16/MCRF4XX (X.25: polynomial 0x1021 reflected, initial
//!   0xFFFF) over every header byte after the start byte and the payload,
//!   then the message's CRC_EXTRA byte;
//! * a MAVLink 2 sender trims the payload's trailing zero bytes (keeping at
//!   least one); [`Fields`] reads the payload zero-extended to the
//!   message's full length.
//!
//! What the [`Parser`] checks: the start byte, the incompat flags (only
//! "signed" is known; a frame with another flag is dropped, since its
//! layout is unknown, as the MAVLink C library drops it; rust-mavlink's
//! own 32-bit system ID flag, 0x02, is one such), the CRC with the
//! CRC_EXTRA of [`Messages`], and the payload length against the message's
//! definition. What it does not: the signature (that needs the link's
//! secret key and SHA-256; a signed frame is delivered with its signature
//! unchecked, and [`FrameBuf::from_frame`] refuses to rewrite it), and the
//! sequence numbers (gaps are the binding's business).
//!
//! **Unknown messages.** A frame whose message ID is not in [`Messages`]
//! cannot have its CRC checked: CRC_EXTRA is a hash of the message's
//! definition, which the shield does not have. The parser reports it as
//! [`RxError::UnknownMessage`] carrying the whole frame, so a gateway can
//! forward it byte for byte. Forwarding it is a choice of the gateway: its
//! bytes are unchecked and may be line noise that starts with a start byte
//! and swallowed a real frame. A gateway that does not forward unknown
//! messages calls [`Parser::reject`], and the parser rescans those bytes
//! for the frames they may hide.
//!
//! **Resynchronisation.** After a frame that fails (a bad CRC, an unknown
//! incompat flag, or [`Parser::reject`]), the parser drops its start byte
//! only and rescans the bytes it had buffered from the next start byte on,
//! so a real frame hidden in a noise "frame" is still found.
//!
//! **Capacity.** The parser holds one frame of at most [`MAX_FRAME`] (280)
//! bytes, the longest MAVLink frame; [`FrameBuf`] holds a payload of at
//! most 255 bytes. No allocation; no input makes either panic.
//!
//! **Why not the `mavlink` crate on the target.** The crate (0.21) is the
//! test oracle of this module (`shield-core/tests/mavlink_oracle.rs`), but
//! not a dependency of it. Its generated common dialect turns every frame
//! into an enum of a few hundred message structs, and `MavMessage::parse`
//! is one match over all of them, so the linker keeps every message's
//! decoder. Measured for `thumbv7em-none-eabihf` at opt-level "s"
//! (`features = ["dialect-common", "embedded"]`, no extension fields):
//! `MavMessage::parse` is 11 KiB and the decoders it calls 71 KiB, twice
//! the gateway firmware's whole 40 KiB budget, of which 3 KiB are left. A
//! gateway needs eight messages' lengths and CRC_EXTRA bytes and a handful
//! of fields at fixed offsets: this whole module is about 2.7 KiB of Thumb
//! code (same target and level, every public function, before LTO drops
//! the ones a gateway does not call), a 64-byte table, and about 300 bytes
//! of RAM per [`Parser`] and per [`FrameBuf`]. Using only `mavlink-core`'s
//! raw frame types (4.4 KiB) and the eight messages' own decoders would fit,
//! but would add little to what this module does (and the generated
//! encoders panic on a short buffer).
//!
//! ```
//! use shield_core::mavlink::{common, FrameBuf, Header, Messages, Parser, RxError};
//!
//! // Build a MANUAL_CONTROL frame (x = 500 at offset 0, buttons at 8) ...
//! let mut tx = FrameBuf::new(Header { sequence: 7, system_id: 255, component_id: 190 }, common::MANUAL_CONTROL);
//! tx.set_i16(0, 500).unwrap();
//! tx.set_u16(8, 0x0001).unwrap();
//! let mut wire = [0u8; shield_core::mavlink::MAX_FRAME];
//! let n = tx.write(&mut wire).unwrap();
//!
//! // ... and read it back from a stream with noise before it. The noise's
//! // 0xFD starts a 13-byte "frame" of an unknown message that swallows the
//! // real frame's header; a gateway that forwards only checked frames
//! // rejects it, and the rescan finds the real frame.
//! let mut bytes = [0u8; 64];
//! bytes[..4].copy_from_slice(&[0x55, 0xFD, 0x01, 0x00]);
//! bytes[4..4 + n].copy_from_slice(&wire[..n]);
//! let mut parser = Parser::new(Messages::COMMON);
//! let mut input = &bytes[..4 + n];
//! let mut seen = 0;
//! while let Some(event) = parser.push(&mut input) {
//!     let reject = match event {
//!         Ok(frame) => {
//!             assert_eq!((frame.message_id(), frame.sequence()), (69, 7));
//!             assert_eq!(frame.fields().i16(0), Some(500));
//!             assert_eq!(frame.fields().i16(28), Some(0)); // trimmed: reads as zero
//!             assert_eq!(frame.raw(), &wire[..n]);        // forwardable as is
//!             seen += 1;
//!             false
//!         }
//!         Err(RxError::UnknownMessage(_)) => true,
//!         Err(e) => panic!("{e:?}"),
//!     };
//!     if reject {
//!         parser.reject();
//!     }
//! }
//! assert_eq!(seen, 1);
//! ```

/// Start byte of a MAVLink 2 frame.
pub const STX_V2: u8 = 0xFD;
/// Start byte of a MAVLink 1 frame.
pub const STX_V1: u8 = 0xFE;
/// Header length of a MAVLink 2 frame, start byte included.
pub const HEADER_V2: usize = 10;
/// Header length of a MAVLink 1 frame, start byte included.
pub const HEADER_V1: usize = 6;
/// Length of the CRC.
pub const CRC_LEN: usize = 2;
/// Length of a MAVLink 2 signature (link ID, 6-byte timestamp, 6-byte
/// signature).
pub const SIGNATURE_LEN: usize = 13;
/// The longest payload.
pub const MAX_PAYLOAD: usize = 255;
/// The longest frame: a signed MAVLink 2 frame with a 255-byte payload.
pub const MAX_FRAME: usize = HEADER_V2 + MAX_PAYLOAD + CRC_LEN + SIGNATURE_LEN;
/// Incompat flag: the frame is signed.
pub const IFLAG_SIGNED: u8 = 0x01;

/// The frame CRC: CRC-16/MCRF4XX (X.25), as the MAVLink C library's
/// `crc_accumulate`.
///
/// ```
/// use shield_core::mavlink::Crc;
///
/// // The CRC-16/MCRF4XX check value.
/// assert_eq!(Crc::new().update(b"123456789").value(), 0x6F91);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc(u16);

impl Default for Crc {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc {
    /// The initial value (0xFFFF).
    pub const fn new() -> Crc {
        Crc(0xFFFF)
    }

    /// The CRC after `bytes`.
    pub fn update(self, bytes: &[u8]) -> Crc {
        let mut crc = self.0;
        for &b in bytes {
            // The C library's byte-wise form of the reflected 0x1021 CRC.
            let tmp = b ^ (crc as u8);
            let tmp = u16::from(tmp ^ (tmp << 4));
            crc = (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4);
        }
        Crc(crc)
    }

    /// The CRC's value.
    pub const fn value(self) -> u16 {
        self.0
    }
}

/// What the shield knows of one message of a dialect: its ID, its
/// CRC_EXTRA byte, and its payload lengths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageInfo {
    /// The message ID (24 bits).
    pub id: u32,
    /// The CRC_EXTRA byte (a hash of the message's definition).
    pub crc_extra: u8,
    /// The payload length without extension fields (a MAVLink 1 frame's
    /// payload length).
    pub base_len: u8,
    /// The payload length with extension fields: the length a MAVLink 2
    /// payload is zero-extended to.
    pub len: u8,
}

/// The messages of the common dialect that a shield reads or rewrites.
/// Lengths and CRC_EXTRA as `common.xml` defines them (checked against the
/// `mavlink` crate's generated dialect in the tests).
pub mod common {
    use super::MessageInfo;

    /// HEARTBEAT (0).
    pub const HEARTBEAT: MessageInfo = MessageInfo {
        id: 0,
        crc_extra: 50,
        base_len: 9,
        len: 9,
    };
    /// LOCAL_POSITION_NED (32).
    pub const LOCAL_POSITION_NED: MessageInfo = MessageInfo {
        id: 32,
        crc_extra: 185,
        base_len: 28,
        len: 28,
    };
    /// GLOBAL_POSITION_INT (33).
    pub const GLOBAL_POSITION_INT: MessageInfo = MessageInfo {
        id: 33,
        crc_extra: 104,
        base_len: 28,
        len: 28,
    };
    /// MANUAL_CONTROL (69).
    pub const MANUAL_CONTROL: MessageInfo = MessageInfo {
        id: 69,
        crc_extra: 243,
        base_len: 11,
        len: 30,
    };
    /// COMMAND_LONG (76).
    pub const COMMAND_LONG: MessageInfo = MessageInfo {
        id: 76,
        crc_extra: 152,
        base_len: 33,
        len: 33,
    };
    /// SET_POSITION_TARGET_LOCAL_NED (84).
    pub const SET_POSITION_TARGET_LOCAL_NED: MessageInfo = MessageInfo {
        id: 84,
        crc_extra: 143,
        base_len: 53,
        len: 53,
    };
    /// POSITION_TARGET_LOCAL_NED (85).
    pub const POSITION_TARGET_LOCAL_NED: MessageInfo = MessageInfo {
        id: 85,
        crc_extra: 140,
        base_len: 51,
        len: 51,
    };
    /// BATTERY_STATUS (147).
    pub const BATTERY_STATUS: MessageInfo = MessageInfo {
        id: 147,
        crc_extra: 154,
        base_len: 36,
        len: 54,
    };

    /// All of the above.
    pub const ALL: [MessageInfo; 8] = [
        HEARTBEAT,
        LOCAL_POSITION_NED,
        GLOBAL_POSITION_INT,
        MANUAL_CONTROL,
        COMMAND_LONG,
        SET_POSITION_TARGET_LOCAL_NED,
        POSITION_TARGET_LOCAL_NED,
        BATTERY_STATUS,
    ];
}

/// The messages a parser checks: two tables, the caller's first (so it can
/// add messages, or replace a definition of [`common`]), then the common
/// ones. Lookup is a linear scan: the tables are a handful of entries.
///
/// ```
/// use shield_core::mavlink::{Messages, MessageInfo};
///
/// // ATTITUDE (30), which the common table leaves out.
/// const MINE: [MessageInfo; 1] = [MessageInfo { id: 30, crc_extra: 39, base_len: 28, len: 28 }];
/// let messages = Messages::COMMON.with(&MINE);
/// assert_eq!(messages.get(30).map(|m| m.crc_extra), Some(39));
/// assert_eq!(messages.get(0).map(|m| m.len), Some(9)); // HEARTBEAT
/// assert_eq!(messages.get(31), None);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Messages<'t> {
    extra: &'t [MessageInfo],
    base: &'t [MessageInfo],
}

impl Messages<'static> {
    /// The messages of [`common::ALL`].
    pub const COMMON: Messages<'static> = Messages {
        extra: &[],
        base: &common::ALL,
    };
}

impl<'t> Messages<'t> {
    /// The messages of `table` only.
    pub const fn new(table: &'t [MessageInfo]) -> Messages<'t> {
        Messages {
            extra: &[],
            base: table,
        }
    }

    /// These messages and the caller's `extra` ones (which take precedence).
    pub const fn with(self, extra: &'t [MessageInfo]) -> Messages<'t> {
        Messages {
            extra,
            base: self.base,
        }
    }

    /// The message with `id`, if known.
    pub fn get(&self, id: u32) -> Option<MessageInfo> {
        self.extra
            .iter()
            .chain(self.base)
            .find(|m| m.id == id)
            .copied()
    }
}

/// The MAVLink version of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// MAVLink 1 (start byte 0xFE).
    V1,
    /// MAVLink 2 (start byte 0xFD).
    V2,
}

/// The sender fields of a frame built by [`FrameBuf::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The sender's sequence number.
    pub sequence: u8,
    /// The sender's system ID.
    pub system_id: u8,
    /// The sender's component ID.
    pub component_id: u8,
}

/// A complete frame whose framing the parser has checked: its raw bytes,
/// and the definition of its message when known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Exactly one frame, start byte to CRC (or signature): the parser
    /// guarantees the length matches the header, so the accessors' reads
    /// are in range.
    raw: &'a [u8],
    info: Option<MessageInfo>,
}

impl<'a> Frame<'a> {
    fn byte(&self, at: usize) -> u8 {
        self.raw.get(at).copied().unwrap_or(0)
    }

    /// The frame's version.
    pub fn version(&self) -> Version {
        if self.byte(0) == STX_V2 {
            Version::V2
        } else {
            Version::V1
        }
    }

    fn header_len(&self) -> usize {
        match self.version() {
            Version::V2 => HEADER_V2,
            Version::V1 => HEADER_V1,
        }
    }

    /// The whole frame, as received: forward this to pass it on unchanged.
    pub fn raw(&self) -> &'a [u8] {
        self.raw
    }

    /// The definition of the frame's message, if [`Messages`] has it (then
    /// the CRC was checked).
    pub fn info(&self) -> Option<MessageInfo> {
        self.info
    }

    /// The message ID.
    pub fn message_id(&self) -> u32 {
        match self.version() {
            Version::V2 => u32::from_le_bytes([self.byte(7), self.byte(8), self.byte(9), 0]),
            Version::V1 => u32::from(self.byte(5)),
        }
    }

    /// The sequence number.
    pub fn sequence(&self) -> u8 {
        match self.version() {
            Version::V2 => self.byte(4),
            Version::V1 => self.byte(2),
        }
    }

    /// The sender's system ID.
    pub fn system_id(&self) -> u8 {
        match self.version() {
            Version::V2 => self.byte(5),
            Version::V1 => self.byte(3),
        }
    }

    /// The sender's component ID.
    pub fn component_id(&self) -> u8 {
        match self.version() {
            Version::V2 => self.byte(6),
            Version::V1 => self.byte(4),
        }
    }

    /// The incompat flags (0 for MAVLink 1).
    pub fn incompat_flags(&self) -> u8 {
        match self.version() {
            Version::V2 => self.byte(2),
            Version::V1 => 0,
        }
    }

    /// The compat flags (0 for MAVLink 1).
    pub fn compat_flags(&self) -> u8 {
        match self.version() {
            Version::V2 => self.byte(3),
            Version::V1 => 0,
        }
    }

    /// Whether the frame carries a signature (not checked by this module).
    pub fn is_signed(&self) -> bool {
        self.incompat_flags() & IFLAG_SIGNED != 0
    }

    /// The payload as sent (a MAVLink 2 payload may be trimmed).
    pub fn payload(&self) -> &'a [u8] {
        let start = self.header_len();
        let len = usize::from(self.byte(1));
        self.raw.get(start..start + len).unwrap_or(&[])
    }

    /// The CRC as sent.
    pub fn crc(&self) -> u16 {
        let at = self.header_len() + usize::from(self.byte(1));
        u16::from_le_bytes([self.byte(at), self.byte(at + 1)])
    }

    /// The 13 signature bytes of a signed frame.
    pub fn signature(&self) -> Option<&'a [u8]> {
        if !self.is_signed() {
            return None;
        }
        let at = self.header_len() + usize::from(self.byte(1)) + CRC_LEN;
        self.raw.get(at..at + SIGNATURE_LEN)
    }

    /// The payload's fields, zero-extended to the message's full length
    /// (to the payload's own length for an unknown message).
    pub fn fields(&self) -> Fields<'a> {
        let payload = self.payload();
        let len = self.info.map_or(0, |m| usize::from(m.len));
        Fields {
            payload,
            len: len.max(payload.len()),
        }
    }
}

/// Reads little-endian fields at byte offsets of a payload, zero-extended
/// to a length: bytes past the payload and within the length read as zero
/// (MAVLink 2 trims trailing zeros), reads past the length are `None`.
///
/// ```
/// use shield_core::mavlink::Fields;
///
/// let f = Fields::new(&[0x34, 0x12, 0xFF], 8);
/// assert_eq!(f.u16(0), Some(0x1234));
/// assert_eq!(f.i16(2), Some(0x00FF)); // the trimmed byte 3 is zero
/// assert_eq!(f.u32(4), Some(0));
/// assert_eq!(f.u32(5), None);         // past the 8 bytes
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fields<'a> {
    payload: &'a [u8],
    len: usize,
}

impl<'a> Fields<'a> {
    /// The fields of `payload` zero-extended to `len` bytes (or to its own
    /// length if longer).
    pub fn new(payload: &'a [u8], len: usize) -> Fields<'a> {
        Fields {
            payload,
            len: len.max(payload.len()),
        }
    }

    /// The length the payload reads as.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the payload reads as no bytes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn bytes<const N: usize>(&self, offset: usize) -> Option<[u8; N]> {
        if offset.checked_add(N)? > self.len {
            return None;
        }
        let mut out = [0u8; N];
        for (k, b) in out.iter_mut().enumerate() {
            *b = self.payload.get(offset + k).copied().unwrap_or(0);
        }
        Some(out)
    }

    /// The `u8` at `offset`.
    pub fn u8(&self, offset: usize) -> Option<u8> {
        self.bytes::<1>(offset).map(|b| b[0])
    }

    /// The `i8` at `offset`.
    pub fn i8(&self, offset: usize) -> Option<i8> {
        self.bytes::<1>(offset).map(i8::from_le_bytes)
    }

    /// The `u16` at `offset`.
    pub fn u16(&self, offset: usize) -> Option<u16> {
        self.bytes(offset).map(u16::from_le_bytes)
    }

    /// The `i16` at `offset`.
    pub fn i16(&self, offset: usize) -> Option<i16> {
        self.bytes(offset).map(i16::from_le_bytes)
    }

    /// The `u32` at `offset`.
    pub fn u32(&self, offset: usize) -> Option<u32> {
        self.bytes(offset).map(u32::from_le_bytes)
    }

    /// The `i32` at `offset`.
    pub fn i32(&self, offset: usize) -> Option<i32> {
        self.bytes(offset).map(i32::from_le_bytes)
    }

    /// The `f32` at `offset`.
    pub fn f32(&self, offset: usize) -> Option<f32> {
        self.bytes(offset).map(f32::from_le_bytes)
    }
}

/// Why bytes did not make a frame, or a frame is not one to trust.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RxError<'a> {
    /// The CRC does not match the header, payload and CRC_EXTRA; the frame
    /// is dropped and its bytes after the start byte rescanned.
    BadCrc {
        /// The message ID the (corrupt) header names.
        message_id: u32,
    },
    /// A MAVLink 2 header with an incompat flag other than "signed": its
    /// layout is unknown, so it is dropped and rescanned.
    UnsupportedFlags {
        /// The incompat flags.
        incompat_flags: u8,
    },
    /// A frame of a message [`Messages`] does not know: its CRC could not
    /// be checked. Forward [`Frame::raw`], or call [`Parser::reject`].
    UnknownMessage(Frame<'a>),
    /// A frame with a good CRC whose payload is longer than the message's
    /// definition (MAVLink 2), or not of its base length (MAVLink 1): the
    /// sender's definition differs. Forward it or [`Parser::reject`] it.
    WrongLength(Frame<'a>),
}

/// A streaming MAVLink parser in a fixed [`MAX_FRAME`]-byte buffer.
///
/// Feed it what the UART received with [`Parser::push`] until it returns
/// `None`; every frame and every error comes out once.
///
/// ```
/// use shield_core::mavlink::{Messages, Parser, RxError};
///
/// // A HEARTBEAT from system 1 (quadrotor, ArduPilot, active), then a
/// // copy with one bit flipped, fed byte by byte.
/// let good = [
///     0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0, // header: length 9, sequence 0, message 0
///     0, 0, 0, 0, 2, 3, 81, 4, 3,      // payload
///     0xE7, 0x1E,                      // CRC (CRC_EXTRA 50)
/// ];
/// let mut bad = good;
/// bad[14] ^= 0x10;
/// let mut parser = Parser::new(Messages::COMMON);
/// let mut events = heapless::Vec::<Result<u32, ()>, 4>::new();
/// for byte in good.iter().chain(&bad) {
///     let mut one = &[*byte][..];
///     while let Some(event) = parser.push(&mut one) {
///         events.push(match event {
///             Ok(frame) => Ok(frame.message_id()),
///             Err(RxError::BadCrc { .. }) => Err(()),
///             Err(e) => panic!("{e:?}"),
///         }).unwrap();
///     }
/// }
/// assert_eq!(events, [Ok(0), Err(())]);
/// ```
#[derive(Debug, Clone)]
pub struct Parser<'t> {
    /// `buf[..len]` starts with a start byte (or is empty): the candidate
    /// frame and, after a rescan, the bytes buffered after it.
    buf: [u8; MAX_FRAME],
    len: usize,
    /// Bytes of the frame last delivered, dropped on the next push (they
    /// stay in place while the caller holds the [`Frame`]).
    consumed: usize,
    messages: Messages<'t>,
}

/// What the buffered bytes make.
enum Scan {
    /// Not a whole frame yet.
    NeedMore,
    /// A header that cannot start a frame.
    Reject(RxError<'static>),
    /// A whole frame of this many bytes.
    Complete(usize),
}

impl<'t> Parser<'t> {
    /// An empty parser checking frames against `messages`.
    pub const fn new(messages: Messages<'t>) -> Parser<'t> {
        Parser {
            buf: [0; MAX_FRAME],
            len: 0,
            consumed: 0,
            messages,
        }
    }

    /// Takes bytes from the front of `input` until a frame or an error
    /// comes out, and returns it; `None` once `input` is empty and no
    /// buffered byte completes anything. Call it again (with the rest of
    /// `input`, or the next bytes) until `None`: after a failed frame, the
    /// rescanned bytes may hold frames before any new byte is needed.
    pub fn push<'s>(&'s mut self, input: &mut &[u8]) -> Option<Result<Frame<'s>, RxError<'s>>> {
        if self.consumed > 0 {
            self.discard(self.consumed);
            self.consumed = 0;
        }
        loop {
            match self.scan() {
                Scan::NeedMore => {}
                Scan::Reject(e) => {
                    self.discard(1);
                    return Some(Err(e));
                }
                Scan::Complete(n) => return Some(self.complete(n)),
            }
            let (&byte, rest) = input.split_first()?;
            *input = rest;
            if self.len == 0 && byte != STX_V2 && byte != STX_V1 {
                continue; // noise between frames
            }
            // `scan` said NeedMore, so `len` is below the candidate's
            // length, which is at most MAX_FRAME: there is room.
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.discard(1),
            }
        }
    }

    /// Treats the frame last delivered (an [`RxError::UnknownMessage`] or
    /// [`RxError::WrongLength`], or even a good one) as noise: its start
    /// byte is dropped and the rest rescanned by the next
    /// [`Parser::push`]. Nothing happens if the last push delivered no
    /// frame.
    pub fn reject(&mut self) {
        if self.consumed > 0 {
            self.consumed = 1;
        }
    }

    /// Drops the buffered bytes (e.g. after a link reset).
    pub fn clear(&mut self) {
        self.len = 0;
        self.consumed = 0;
    }

    /// Drops the first `n` buffered bytes and then every byte up to the
    /// next start byte.
    fn discard(&mut self, n: usize) {
        let n = n.min(self.len);
        let next = self.buf[n..self.len]
            .iter()
            .position(|&b| b == STX_V2 || b == STX_V1)
            .map_or(self.len, |p| n + p);
        self.buf.copy_within(next..self.len, 0);
        self.len -= next;
    }

    fn scan(&self) -> Scan {
        if self.len == 0 {
            return Scan::NeedMore;
        }
        // `buf[0]` is a start byte (`push` and `discard` keep it so).
        let (header, extra) = if self.buf[0] == STX_V2 {
            if self.len < HEADER_V2 {
                return Scan::NeedMore;
            }
            let flags = self.buf[2];
            if flags & !IFLAG_SIGNED != 0 {
                return Scan::Reject(RxError::UnsupportedFlags {
                    incompat_flags: flags,
                });
            }
            let signature = if flags & IFLAG_SIGNED != 0 {
                SIGNATURE_LEN
            } else {
                0
            };
            (HEADER_V2, signature)
        } else {
            (HEADER_V1, 0)
        };
        if self.len < header {
            return Scan::NeedMore;
        }
        let n = header + usize::from(self.buf[1]) + CRC_LEN + extra;
        if self.len < n {
            Scan::NeedMore
        } else {
            Scan::Complete(n)
        }
    }

    /// Checks the whole frame `buf[..n]`.
    fn complete(&mut self, n: usize) -> Result<Frame<'_>, RxError<'_>> {
        let frame = Frame {
            raw: &self.buf[..n],
            info: None,
        };
        let id = frame.message_id();
        let Some(info) = self.messages.get(id) else {
            self.consumed = n;
            return Err(RxError::UnknownMessage(Frame {
                raw: &self.buf[..n],
                info: None,
            }));
        };
        let covered = frame.header_len() + frame.payload().len();
        let crc = Crc::new()
            .update(&self.buf[1..covered])
            .update(&[info.crc_extra]);
        if crc.value() != frame.crc() {
            self.discard(1);
            return Err(RxError::BadCrc { message_id: id });
        }
        let len = frame.payload().len();
        let wrong = match frame.version() {
            Version::V2 => len > usize::from(info.len),
            Version::V1 => len != usize::from(info.base_len),
        };
        self.consumed = n;
        let frame = Frame {
            raw: &self.buf[..n],
            info: Some(info),
        };
        if wrong {
            Err(RxError::WrongLength(frame))
        } else {
            Ok(frame)
        }
    }
}

/// Why a frame could not be built or rewritten.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TxError {
    /// A signed frame: its signature covers the bytes, and a new one needs
    /// the link's secret key, which the shield does not hold.
    Signed,
    /// A frame of a message whose CRC_EXTRA is unknown.
    UnknownMessage,
    /// A field past the message's payload.
    OutOfRange,
    /// The output buffer is shorter than the frame.
    BufferTooShort,
}

/// A frame being built or rewritten: header fields and the full
/// (untrimmed) payload; [`FrameBuf::write`] serialises it with its CRC.
///
/// ```
/// use shield_core::mavlink::{common, FrameBuf, Header, Messages, Parser, MAX_FRAME};
///
/// // Rewrite the x setpoint (f32 at offset 4) of a received
/// // SET_POSITION_TARGET_LOCAL_NED, keeping its sender and sequence.
/// let mut fresh = FrameBuf::new(Header { sequence: 42, system_id: 1, component_id: 191 }, common::SET_POSITION_TARGET_LOCAL_NED);
/// fresh.set_f32(4, 12.5).unwrap();
/// let mut wire = [0u8; MAX_FRAME];
/// let n = fresh.write(&mut wire).unwrap();
///
/// let mut parser = Parser::new(Messages::COMMON);
/// let frame = parser.push(&mut &wire[..n]).unwrap().unwrap();
/// let mut rewritten = FrameBuf::from_frame(&frame).unwrap();
/// rewritten.set_f32(4, 2.0).unwrap();
/// let mut out = [0u8; MAX_FRAME];
/// let m = rewritten.write(&mut out).unwrap();
/// let frame = parser.push(&mut &out[..m]).unwrap().unwrap(); // good CRC
/// assert_eq!((frame.sequence(), frame.fields().f32(4)), (42, Some(2.0)));
/// ```
#[derive(Debug, Clone)]
pub struct FrameBuf {
    version: Version,
    /// The header, start byte included (`HEADER_V1` bytes used for
    /// MAVLink 1); its length byte is written by [`FrameBuf::write`].
    header: [u8; HEADER_V2],
    payload: [u8; MAX_PAYLOAD],
    /// The payload's length before trimming: the message's full length,
    /// or the received length if longer (MAVLink 1: the received length).
    len: usize,
    crc_extra: u8,
}

impl FrameBuf {
    /// A MAVLink 2 frame of message `info` from `header`, with no flags and
    /// an all-zero payload.
    pub fn new(header: Header, info: MessageInfo) -> FrameBuf {
        let id = info.id.to_le_bytes();
        FrameBuf {
            version: Version::V2,
            header: [
                STX_V2,
                0,
                0,
                0,
                header.sequence,
                header.system_id,
                header.component_id,
                id[0],
                id[1],
                id[2],
            ],
            payload: [0; MAX_PAYLOAD],
            len: usize::from(info.len),
            crc_extra: info.crc_extra,
        }
    }

    /// A copy of a received `frame` to rewrite: same version, flags,
    /// sender and sequence number. A MAVLink 2 payload is zero-extended to
    /// the message's full length; a MAVLink 1 payload keeps its length.
    pub fn from_frame(frame: &Frame<'_>) -> Result<FrameBuf, TxError> {
        if frame.is_signed() {
            return Err(TxError::Signed);
        }
        let info = frame.info().ok_or(TxError::UnknownMessage)?;
        let mut header = [0u8; HEADER_V2];
        let h = frame.header_len();
        if let Some(received) = frame.raw().get(..h) {
            header[..h].copy_from_slice(received);
        }
        let payload = frame.payload();
        let mut buf = [0u8; MAX_PAYLOAD];
        buf[..payload.len()].copy_from_slice(payload);
        let len = match frame.version() {
            Version::V2 => payload.len().max(usize::from(info.len)),
            Version::V1 => payload.len(),
        };
        Ok(FrameBuf {
            version: frame.version(),
            header,
            payload: buf,
            len,
            crc_extra: info.crc_extra,
        })
    }

    /// The (untrimmed) payload, to write fields of any layout into.
    pub fn payload_mut(&mut self) -> &mut [u8] {
        &mut self.payload[..self.len]
    }

    /// The fields of the (untrimmed) payload.
    pub fn fields(&self) -> Fields<'_> {
        Fields::new(&self.payload[..self.len], self.len)
    }

    fn set<const N: usize>(&mut self, offset: usize, bytes: [u8; N]) -> Result<(), TxError> {
        let end = offset.checked_add(N).ok_or(TxError::OutOfRange)?;
        let slot = self.payload[..self.len]
            .get_mut(offset..end)
            .ok_or(TxError::OutOfRange)?;
        slot.copy_from_slice(&bytes);
        Ok(())
    }

    /// Writes a `u8` at `offset`.
    pub fn set_u8(&mut self, offset: usize, value: u8) -> Result<(), TxError> {
        self.set(offset, [value])
    }

    /// Writes an `i8` at `offset`.
    pub fn set_i8(&mut self, offset: usize, value: i8) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Writes a `u16` at `offset`.
    pub fn set_u16(&mut self, offset: usize, value: u16) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Writes an `i16` at `offset`.
    pub fn set_i16(&mut self, offset: usize, value: i16) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Writes a `u32` at `offset`.
    pub fn set_u32(&mut self, offset: usize, value: u32) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Writes an `i32` at `offset`.
    pub fn set_i32(&mut self, offset: usize, value: i32) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Writes an `f32` at `offset`.
    pub fn set_f32(&mut self, offset: usize, value: f32) -> Result<(), TxError> {
        self.set(offset, value.to_le_bytes())
    }

    /// Serialises the frame into `out`: MAVLink 2 with its payload's
    /// trailing zeros trimmed (at least one byte kept, as the C library
    /// and the `mavlink` crate do), MAVLink 1 untrimmed; then the CRC.
    /// Returns the frame's length.
    pub fn write(&self, out: &mut [u8]) -> Result<usize, TxError> {
        let (h, len) = match self.version {
            Version::V2 => {
                let mut len = self.len;
                while len > 1 && self.payload[len - 1] == 0 {
                    len -= 1;
                }
                (HEADER_V2, len)
            }
            Version::V1 => (HEADER_V1, self.len),
        };
        let n = h + len + CRC_LEN;
        let out = out.get_mut(..n).ok_or(TxError::BufferTooShort)?;
        out[..h].copy_from_slice(&self.header[..h]);
        // `len` is at most MAX_PAYLOAD = 255.
        out[1] = len as u8;
        out[h..h + len].copy_from_slice(&self.payload[..len]);
        let crc = Crc::new()
            .update(&out[1..h + len])
            .update(&[self.crc_extra]);
        out[h + len..].copy_from_slice(&crc.value().to_le_bytes());
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::vec;
    use std::vec::Vec;

    /// What a parser made of a stream, in owned form.
    #[derive(Debug, Clone, PartialEq, Eq)]
    enum Event {
        Frame(Vec<u8>),
        BadCrc(u32),
        Flags(u8),
        Unknown(Vec<u8>),
        WrongLength(Vec<u8>),
    }

    /// Parses `bytes` in chunks of `chunk` bytes; when `strict`, frames of
    /// unknown messages or wrong lengths are rejected (rescanned), as a
    /// gateway that forwards only checked frames does.
    fn parse(bytes: &[u8], chunk: usize, strict: bool) -> Vec<Event> {
        let mut parser = Parser::new(Messages::COMMON);
        let mut events = Vec::new();
        for mut input in bytes.chunks(chunk.max(1)) {
            while let Some(event) = parser.push(&mut input) {
                let (event, reject) = match event {
                    Ok(f) => (Event::Frame(f.raw().to_vec()), false),
                    Err(RxError::BadCrc { message_id }) => (Event::BadCrc(message_id), false),
                    Err(RxError::UnsupportedFlags { incompat_flags }) => {
                        (Event::Flags(incompat_flags), false)
                    }
                    Err(RxError::UnknownMessage(f)) => (Event::Unknown(f.raw().to_vec()), strict),
                    Err(RxError::WrongLength(f)) => (Event::WrongLength(f.raw().to_vec()), strict),
                };
                events.push(event);
                if reject {
                    parser.reject();
                }
            }
        }
        events
    }

    fn frames(events: &[Event]) -> Vec<Vec<u8>> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Frame(f) => Some(f.clone()),
                _ => None,
            })
            .collect()
    }

    fn build(info: MessageInfo, sequence: u8, fill: impl Fn(usize) -> u8) -> Vec<u8> {
        let mut tx = FrameBuf::new(
            Header {
                sequence,
                system_id: 1,
                component_id: 1,
            },
            info,
        );
        for k in 0..usize::from(info.len) {
            tx.set_u8(k, fill(k)).unwrap();
        }
        let mut out = [0u8; MAX_FRAME];
        let n = tx.write(&mut out).unwrap();
        out[..n].to_vec()
    }

    /// A MAVLink 1 frame of `info` (base length, untrimmed).
    fn build_v1(info: MessageInfo, sequence: u8) -> Vec<u8> {
        let len = usize::from(info.base_len);
        let mut f = vec![STX_V1, info.base_len, sequence, 1, 1, info.id as u8];
        f.extend((0..len).map(|k| k as u8 + 1));
        let crc = Crc::new().update(&f[1..]).update(&[info.crc_extra]).value();
        f.extend(crc.to_le_bytes());
        f
    }

    #[test]
    fn sizes() {
        // About 300 bytes each on a 32-bit target (the module docs say so).
        let w = core::mem::size_of::<usize>();
        assert!(core::mem::size_of::<Parser<'static>>() <= MAX_FRAME + 6 * w);
        assert!(core::mem::size_of::<FrameBuf>() <= HEADER_V2 + MAX_PAYLOAD + 3 * w);
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(Crc::new().update(b"123456789").value(), 0x6F91);
        assert_eq!(Crc::new().update(b"").value(), 0xFFFF);
    }

    #[test]
    fn each_message_round_trips_in_any_chunking() {
        for info in common::ALL {
            let f = build(info, 3, |k| (k as u8).wrapping_mul(37) | 1);
            assert_eq!(f.len(), HEADER_V2 + usize::from(info.len) + CRC_LEN);
            for chunk in [1, 2, 7, 300] {
                assert_eq!(
                    parse(&f, chunk, false),
                    [Event::Frame(f.clone())],
                    "{info:?}"
                );
            }
        }
    }

    #[test]
    fn trimmed_payload_reads_zero_extended() {
        let f = build(common::BATTERY_STATUS, 0, |k| if k < 3 { 9 } else { 0 });
        assert_eq!(f[1], 3); // payload trimmed to 3 bytes
        let mut parser = Parser::new(Messages::COMMON);
        let frame = parser.push(&mut &f[..]).unwrap().unwrap();
        assert_eq!(frame.payload(), [9, 9, 9]);
        assert_eq!(frame.fields().len(), 54);
        assert_eq!(frame.fields().i32(0), Some(0x0009_0909));
        assert_eq!(frame.fields().u32(50), Some(0));
        assert_eq!(frame.fields().u32(51), None);
        // An all-zero payload keeps one byte.
        let z = build(common::HEARTBEAT, 0, |_| 0);
        assert_eq!(z[1], 1);
        assert_eq!(parse(&z, 1, false), [Event::Frame(z.clone())]);
    }

    #[test]
    fn mavlink1_frames_are_read_and_rewritten() {
        let f = build_v1(common::GLOBAL_POSITION_INT, 9);
        let mut parser = Parser::new(Messages::COMMON);
        let frame = parser.push(&mut &f[..]).unwrap().unwrap();
        assert_eq!(frame.version(), Version::V1);
        assert_eq!(
            (frame.message_id(), frame.sequence(), frame.system_id()),
            (33, 9, 1)
        );
        assert_eq!(frame.fields().u8(0), Some(1));
        let mut tx = FrameBuf::from_frame(&frame).unwrap();
        tx.set_i32(4, -5).unwrap();
        let mut out = [0u8; MAX_FRAME];
        let n = tx.write(&mut out).unwrap();
        assert_eq!(n, f.len());
        let back = parser.push(&mut &out[..n]).unwrap().unwrap();
        assert_eq!(
            (back.version(), back.fields().i32(4)),
            (Version::V1, Some(-5))
        );
        assert_eq!(back.raw()[..4], f[..4]);
        // A MAVLink 1 payload of another length than the base one.
        let mut short = f.clone();
        short[1] -= 1;
        short.remove(HEADER_V1);
        let n = short.len();
        let crc = Crc::new().update(&short[1..n - 2]).update(&[104]).value();
        short[n - 2..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(parse(&short, 5, false), [Event::WrongLength(short.clone())]);
    }

    #[test]
    fn every_truncation_yields_nothing_and_the_next_frame_is_found() {
        let f = build(common::SET_POSITION_TARGET_LOCAL_NED, 1, |k| k as u8 + 1);
        let g = build(common::HEARTBEAT, 2, |k| k as u8 + 1);
        for cut in 1..f.len() {
            assert_eq!(parse(&f[..cut], 1, false), [], "cut {cut}");
            // A truncated frame swallows the start of the next one; its CRC
            // fails and the rescan finds the next frame.
            let mut s = f[..cut].to_vec();
            s.extend(&g);
            s.extend([0u8; MAX_FRAME]);
            let events = parse(&s, 3, true);
            assert_eq!(
                frames(&events),
                std::slice::from_ref(&g),
                "cut {cut}: {events:?}"
            );
        }
    }

    #[test]
    fn every_bit_flip_is_caught() {
        let f = build(common::COMMAND_LONG, 5, |k| (k as u8) ^ 0x5A);
        for bit in 0..f.len() * 8 {
            let mut s = f.clone();
            s[bit / 8] ^= 1 << (bit % 8);
            s.extend([0u8; MAX_FRAME]); // so that a longer length completes
            let events = parse(&s, 4, true);
            assert!(frames(&events).is_empty(), "bit {bit}: {events:?}");
        }
    }

    #[test]
    fn unsupported_flags_are_dropped_and_rescanned() {
        let mut f = build(common::HEARTBEAT, 0, |k| k as u8 + 1);
        f[2] = 0x02;
        let g = build(common::HEARTBEAT, 1, |k| k as u8 + 1);
        let mut s = f.clone();
        s.extend(&g);
        assert_eq!(parse(&s, 1, false), [Event::Flags(0x02), Event::Frame(g)]);
    }

    #[test]
    fn signed_frames_are_delivered_and_not_rewritten() {
        let mut tx = FrameBuf::new(
            Header {
                sequence: 1,
                system_id: 2,
                component_id: 3,
            },
            common::MANUAL_CONTROL,
        );
        tx.set_i16(0, 1).unwrap();
        let mut out = [0u8; MAX_FRAME];
        let n = tx.write(&mut out).unwrap();
        // Sign it: the flag is in the CRC; the 13 signature bytes follow.
        let mut f = out[..n].to_vec();
        f[2] = IFLAG_SIGNED;
        let crc = Crc::new().update(&f[1..n - 2]).update(&[243]).value();
        f[n - 2..].copy_from_slice(&crc.to_le_bytes());
        f.extend(1..=13u8);
        let mut parser = Parser::new(Messages::COMMON);
        let frame = parser.push(&mut &f[..]).unwrap().unwrap();
        assert!(frame.is_signed());
        assert_eq!(frame.signature(), Some(&f[n..]));
        assert_eq!(frame.raw(), &f[..]);
        assert_eq!(FrameBuf::from_frame(&frame).err(), Some(TxError::Signed));
        // Truncated signature: no frame yet.
        assert_eq!(parse(&f[..f.len() - 1], 1, false), []);
    }

    #[test]
    fn unknown_messages_are_forwardable_or_rescanned() {
        let mut u = vec![
            STX_V2, 2, 0, 0, 0, 1, 1, 0x10, 0x27, 0, 0xAA, 0xBB, 0x12, 0x34,
        ];
        let g = build(common::HEARTBEAT, 1, |k| k as u8);
        assert_eq!(parse(&u, 1, false), [Event::Unknown(u.clone())]);
        // An unknown "frame" that swallows a real one.
        u[1] = 40;
        u.truncate(HEADER_V2);
        u.extend(&g);
        u.resize(HEADER_V2 + 40 + CRC_LEN, 0);
        let kept = parse(&u, 2, false);
        assert_eq!(kept, [Event::Unknown(u.clone())]);
        let rescanned = parse(&u, 2, true);
        assert_eq!(rescanned, [Event::Unknown(u.clone()), Event::Frame(g)]);
        // The caller's table makes it known.
        const MINE: [MessageInfo; 1] = [MessageInfo {
            id: 10000,
            crc_extra: 7,
            base_len: 2,
            len: 2,
        }];
        let mut parser = Parser::new(Messages::COMMON.with(&MINE));
        let short = [
            STX_V2, 2, 0, 0, 0, 1, 1, 0x10, 0x27, 0, 0xAA, 0xBB, 0x12, 0x34,
        ];
        assert_eq!(
            parser.push(&mut &short[..]),
            Some(Err(RxError::BadCrc { message_id: 10000 }))
        );
    }

    #[test]
    fn longer_than_defined_payload_is_wrong_length() {
        // A sender whose MANUAL_CONTROL has one more extension byte.
        let info = MessageInfo {
            len: 31,
            ..common::MANUAL_CONTROL
        };
        let messages = [info];
        let mut tx = FrameBuf::new(
            Header {
                sequence: 0,
                system_id: 1,
                component_id: 1,
            },
            info,
        );
        tx.set_u8(30, 1).unwrap();
        let mut out = [0u8; MAX_FRAME];
        let n = tx.write(&mut out).unwrap();
        assert_eq!(n, HEADER_V2 + 31 + CRC_LEN);
        let mut parser = Parser::new(Messages::COMMON);
        match parser.push(&mut &out[..n]) {
            Some(Err(RxError::WrongLength(f))) => assert_eq!(f.raw(), &out[..n]),
            other => panic!("{other:?}"),
        }
        let mut parser = Parser::new(Messages::new(&messages));
        assert!(matches!(parser.push(&mut &out[..n]), Some(Ok(_))));
    }

    #[test]
    fn writer_errors() {
        let mut tx = FrameBuf::new(
            Header {
                sequence: 0,
                system_id: 1,
                component_id: 1,
            },
            common::HEARTBEAT,
        );
        assert_eq!(tx.set_u32(5, 1 << 24), Ok(())); // byte 8: nothing trimmed
        assert_eq!(tx.set_u32(6, 1), Err(TxError::OutOfRange));
        assert_eq!(tx.set_u8(usize::MAX, 1), Err(TxError::OutOfRange));
        assert_eq!(tx.write(&mut [0u8; 20]), Err(TxError::BufferTooShort));
        assert_eq!(tx.write(&mut [0u8; 21]), Ok(21));
        assert_eq!(tx.fields().u32(5), Some(1 << 24));
        let u = [STX_V2, 1, 0, 0, 0, 1, 1, 0x10, 0x27, 0, 0xAA, 0x12, 0x34];
        let mut parser = Parser::new(Messages::COMMON);
        match parser.push(&mut &u[..]) {
            Some(Err(RxError::UnknownMessage(f))) => {
                assert_eq!(
                    FrameBuf::from_frame(&f).err(),
                    Some(TxError::UnknownMessage)
                );
            }
            other => panic!("{other:?}"),
        }
    }

    /// A stream of noise with valid frames embedded, and those frames.
    fn stream() -> impl Strategy<Value = (Vec<u8>, Vec<Vec<u8>>)> {
        let noise = prop::collection::vec(
            // Start bytes and zeros (flags, high ID bytes) often enough that
            // noise "frames" start and swallow real ones.
            prop_oneof![8 => any::<u8>(), 1 => Just(STX_V2), 1 => Just(STX_V1), 1 => Just(0u8)],
            0..80,
        );
        let frame = (
            0..common::ALL.len(),
            any::<u8>(),
            any::<bool>(),
            any::<u64>(),
        )
            .prop_map(|(m, seq, v1, seed)| {
                let info = common::ALL[m];
                if v1 {
                    build_v1(info, seq)
                } else {
                    build(info, seq, |k| {
                        // Sparse payloads, so that trimming happens.
                        let b = (seed >> (k % 64)) as u8;
                        if b & 3 == 0 {
                            b
                        } else {
                            0
                        }
                    })
                }
            });
        prop::collection::vec((noise, frame), 0..8).prop_map(|parts| {
            let mut bytes = Vec::new();
            let mut frames = Vec::new();
            for (noise, frame) in parts {
                bytes.extend(noise);
                bytes.extend(&frame);
                frames.push(frame);
            }
            // Noise at the end may hold an incomplete candidate: pad so that
            // every candidate completes.
            bytes.extend([0u8; MAX_FRAME]);
            (bytes, frames)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn noise_with_embedded_frames_yields_exactly_them(
            (bytes, expected) in stream(),
            chunk in 1usize..64,
        ) {
            let events = parse(&bytes, chunk, true);
            prop_assert_eq!(frames(&events), expected);
        }

        #[test]
        fn any_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..1200), chunk in 1usize..300) {
            let _ = parse(&bytes, chunk, false);
            let _ = parse(&bytes, chunk, true);
        }
    }
}
