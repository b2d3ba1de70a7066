//! The binding section: the postcard blob stored in the table body's
//! `binding` field, its capacities and its validation.
//!
//! The host compiler (`shieldc`) writes a [`BindingSpec`]; the target
//! decodes it with [`BindingSpec::from_bytes`] and checks it against the
//! table with [`BindingSpec::validate`], once, so that the gateway's step
//! path never reads out of range. Fixed-size descriptors are decoded into
//! `heapless` vectors (RAM, bounded by the capacities below); the arrays
//! whose size depends on the model (thresholds, representative values) stay
//! borrowed from the table bytes (flash). The decoder
//! (`decode.rs`) writes straight into an existing spec, so decoding needs
//! no second copy of it on the stack.

use serde::{Deserialize, Serialize};

use super::checksum::ChecksumSpec;
use super::layout::{ByteOrder, Layout};
use super::state;
use super::BindingError;
use crate::{Table, MAX_ACTIONS};

/// Version of the binding section format.
///
/// Version 2: the binding has no state map of its own; its variables are
/// the table's state encoder's variables, in the encoder's order, and the
/// gateway finds the row through the encoder (`Table::row_of`).
///
/// Version 3: end-to-end protection (the checksum kinds of AUTOSAR E2E
/// profiles 1 and 2 with their data IDs, Honda, Hyundai and Tesla, and the
/// counter check of received frames, [`CounterMode::Check`]); an emitted
/// action sets further signals of the command frame
/// ([`CommandSpec::sets`]); a command frame shorter than its message is
/// dropped instead of being rebuilt around zero bytes. A runtime of
/// version 2 would read such a section as malformed; the version byte
/// makes the refusal explicit ([`BindingError::UnsupportedVersion`]).
///
/// Version 4: transports besides CAN ([`Transport`]: MAVLink 2 messages
/// and DroneCAN transfers); a signal's window starts at a payload byte
/// ([`Layout::offset`]), DroneCAN's DSDL bit order
/// ([`ByteOrder::Dsdl`](super::ByteOrder::Dsdl)) and IEEE floats
/// ([`Layout::float`]); a message carries its DroneCAN data type signature
/// ([`MessageSpec::signature`]) and may be longer than eight bytes.
pub const BINDING_VERSION: u8 = 4;

/// The longest message payload a binding may name: a MAVLink payload.
pub const MAX_MESSAGE_LEN: usize = 255;

/// The longest DroneCAN transfer payload a binding may name (the gateway's
/// reassembly buffers have this size; `power.BatteryInfo` with a model name
/// of 16 characters and `ahrs.Solution` fit).
pub const MAX_DRONECAN_PAYLOAD: usize = 64;

/// What carries the binding's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Transport {
    /// Classic CAN frames (DBC signals); a message is a frame identifier.
    Can,
    /// MAVLink 2 (and 1) frames on a serial link; a message is a message ID
    /// of [`crate::mavlink::common`], whose payload (zero-extended to the
    /// message's full length) the layouts read. The frame CRC and sequence
    /// number are the transport's (`crate::binding::MavlinkLink`).
    Mavlink,
    /// DroneCAN (UAVCAN v0) message transfers on CAN; a message is a data
    /// type ID, its payload the reassembled transfer. The tail byte and
    /// the transfer CRC are the transport's (`crate::binding::DroneCanLink`).
    DroneCan,
}

/// At most this many distinct CAN messages (identifiers) in a binding.
pub const MAX_MESSAGES: usize = 16;
/// At most this many observed signals.
pub const MAX_SIGNALS: usize = 16;
/// At most this many blocked messages ([`BindingSpec::blocked`]).
pub const MAX_BLOCKED: usize = 8;
/// At most this many model variables (the gateway computes one value per
/// variable of the table's state encoder).
pub const MAX_VARIABLES: usize = 8;
/// At most this many affine maps.
pub const MAX_AFFINE_MAPS: usize = 2;
/// Inputs and outputs per affine map (the map is always evaluated as a full
/// `AFFINE_DIM × AFFINE_DIM` product, unused entries are zero).
pub const AFFINE_DIM: usize = 4;
/// At most this many further signals of the command frame that an emitted
/// action sets beside the command signal ([`CommandSpec::sets`]).
pub const MAX_COMMAND_SETS: usize = 4;
/// At most this many thresholds over all variables.
pub const MAX_THRESHOLDS: usize = 1024;
/// Fractional bits of the fixed-point affine maps: a weight `w` is stored
/// as `round(w * 2^AFFINE_FRAC)`, and `floor` is an arithmetic shift.
pub const AFFINE_FRAC: u32 = 32;
/// The state a [`CommandEvent`](super::CommandEvent) reports when the
/// valuation is no row of the table (not a reachable model state) or a
/// signal is stale: the shield is told an out-of-range state and reports
/// `OutOfModel`.
pub const NO_STATE: u32 = u32::MAX;

/// Option bit: frames of unknown identifiers are forwarded (otherwise dropped).
pub const OPT_PASS_UNKNOWN: u8 = 1 << 0;
/// Option bit: when every signal is fresh again after a staleness episode,
/// the shield is reset to its initial DFA state. Without it the
/// out-of-model verdict is latched until the gateway is restarted — the
/// sound choice for any formula whose DFA must not miss a letter.
pub const OPT_RESET_ON_RECOVERY: u8 = 1 << 1;

/// The decoded binding section.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BindingSpec<'a> {
    /// [`BINDING_VERSION`].
    pub version: u8,
    /// `OPT_*` bits.
    pub options: u8,
    /// What carries the messages.
    pub transport: Transport,
    /// The messages the binding reads or writes.
    pub messages: heapless::Vec<MessageSpec, MAX_MESSAGES>,
    /// The observed signals.
    pub signals: heapless::Vec<SignalSpec, MAX_SIGNALS>,
    /// The model variables in the order of the table's state encoder (the
    /// host compiler reorders the binding file's variables to it): the
    /// gateway computes one value per variable and the encoder maps the
    /// valuation to the table's row.
    pub variables: heapless::Vec<VariableSpec, MAX_VARIABLES>,
    /// The affine maps used by [`Source::Affine`] variables.
    pub affine: heapless::Vec<AffineSpec, MAX_AFFINE_MAPS>,
    /// `i64` little endian: the raw thresholds of all [`Source::Bins`]
    /// variables, each variable a contiguous run.
    #[serde(borrow)]
    pub thresholds: &'a [u8],
    /// The command (actuator) signal.
    pub command: CommandSpec<'a>,
    /// Messages (keys as in [`MessageSpec::key`]) that the gateway drops
    /// when they come from the controller's side: on a drone link, the
    /// other messages that can command the vehicle (MAVLink's
    /// MANUAL_CONTROL and COMMAND_LONG beside a shielded setpoint), so
    /// that the controller cannot go around the shield. MAVLink and
    /// DroneCAN links only; empty on CAN.
    pub blocked: heapless::Vec<u32, MAX_BLOCKED>,
}

/// A message the binding knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MessageSpec {
    /// CAN: the identifier, with bit 31 set for extended frames (DBC
    /// convention). MAVLink: the message ID. DroneCAN: the data type ID.
    pub key: u32,
    /// The payload length the message must have (shorter ones are
    /// rejected): CAN `1..=8`; MAVLink and DroneCAN the bytes up to the
    /// end of the last bound field (at most the MAVLink message's full
    /// length, at most [`MAX_DRONECAN_PAYLOAD`]), so that a MAVLink 1 frame
    /// or a DroneCAN transfer with a short tail array that holds every
    /// bound field is read.
    pub len: u8,
    /// A checksum verified on input and recomputed on rewritten frames.
    pub checksum: Option<ChecksumSpec>,
    /// A counter field: numbered by the gateway or kept on the command
    /// message, checked on received frames ([`CounterMode::Check`]).
    /// (CAN only: MAVLink and DroneCAN protect their frames themselves.)
    pub counter: Option<CounterSpec>,
    /// DroneCAN: the data type signature, the seed of the transfer CRC of
    /// multi-frame transfers. 0 on the other transports.
    pub signature: u64,
}

/// An alive-counter field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CounterSpec {
    /// Where the counter is.
    pub layout: Layout,
    /// Who numbers the frames.
    pub mode: CounterMode,
}

/// Who owns a counter field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CounterMode {
    /// The controller's counter is kept as it is in rewritten frames (the
    /// receiver sees the controller's sequence).
    Keep,
    /// The gateway numbers every command frame it forwards itself (modulo
    /// `2^len`), rewriting the field and the checksum in every frame.
    Own,
    /// Every received frame's alive counter is checked against the last
    /// frame of the message the gateway took (on the command message the
    /// controller's counter is then kept, as with [`Keep`](CounterMode::Keep)).
    ///
    /// With `c` the previous frame's counter and `c'` this frame's, the
    /// step is `d = (c' - c) mod 2^len`. The frame is accepted when
    /// `1 <= d <= max_gap` (the counter advanced, at most `max_gap - 1`
    /// frames were lost; the wrap from `2^len - 1` to 0 is a step of 1) and
    /// rejected when `d = 0` (the same counter again: a frozen sender or a
    /// repeated frame) or `d > max_gap` (a step backwards or too far: a
    /// replayed or stale frame). A rejected frame leaves the message's
    /// signals with their old values and ages, so a sender whose counter
    /// stays frozen goes stale after its timeout and the shield
    /// `OutOfModel`. The first frame after start is accepted. See
    /// `Gateway::process` for how the reference counter moves.
    Check {
        /// The largest accepted step, `1..2^len` (a 1-bit counter: 1).
        max_gap: u8,
    },
}

/// An observed signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SignalSpec {
    /// Index into [`BindingSpec::messages`].
    pub message: u8,
    /// Where the signal is.
    pub layout: Layout,
    /// The signal is stale when not refreshed within this many
    /// microseconds; 0: never stale (but it must have been received once).
    pub timeout_us: u32,
}

/// A model variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VariableSpec {
    /// The smallest value of the variable.
    pub lo: i32,
    /// The largest value (`hi - lo` bins). The table's encoder may have a
    /// different range for the variable: a value outside the encoder's
    /// range is no model state (`OutOfModel`).
    pub hi: i32,
    /// How the value is computed.
    pub source: Source,
}

/// How a variable gets its value from the signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Source {
    /// `value = lo + #{ i : raw passes threshold i }` over
    /// `thresholds[first..first + count]` (`count = hi - lo`), where a raw
    /// value passes `t` when `raw >= t`, or `raw <= t` when `descending`
    /// (a negative DBC factor reverses the order of raw values).
    Bins {
        /// Index into [`BindingSpec::signals`].
        signal: u8,
        /// First threshold.
        first: u16,
        /// Compare with `<=` instead of `>=`.
        descending: bool,
    },
    /// `value = clamp(floor(y[row]), lo, hi)` where `y` is the output of
    /// affine map `map`.
    Affine {
        /// Index into [`BindingSpec::affine`].
        map: u8,
        /// Output row of the map.
        row: u8,
    },
}

/// A fixed-point affine map `y = W · raw + b` over up to
/// [`AFFINE_DIM`] raw signal values. The host folds the DBC factor and
/// offset and the user's map into `W` and `b`; entries are
/// `round(x * 2^AFFINE_FRAC)`. The loader proves that no sum overflows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AffineSpec {
    /// Number of inputs used, `1..=AFFINE_DIM`.
    pub num_inputs: u8,
    /// Signal index of each input (unused entries 0).
    pub inputs: [u8; AFFINE_DIM],
    /// Row-major weights `W[row][input]` (unused entries 0).
    pub weights: [[i64; AFFINE_DIM]; AFFINE_DIM],
    /// Offsets `b[row]`.
    pub bias: [i64; AFFINE_DIM],
}

/// The command signal and the action classification.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CommandSpec<'a> {
    /// Index into [`BindingSpec::messages`].
    pub message: u8,
    /// Where the proposed value is.
    pub layout: Layout,
    /// Compare with `<=` instead of `>=` (negative factor).
    pub descending: bool,
    /// `i64` little endian, `B - 1` raw thresholds for `B` bins (bin =
    /// number of thresholds passed, as for [`Source::Bins`]).
    #[serde(borrow)]
    pub thresholds: &'a [u8],
    /// The table action of each bin, `B` entries.
    pub bin_action: heapless::Vec<u8, MAX_ACTIONS>,
    /// `u64` little endian, one per table action: the raw value written into
    /// the command signal when the shield emits that action.
    #[serde(borrow)]
    pub send: &'a [u8],
    /// Further signals of the command frame that the shield sets when it
    /// replaces the proposal (an upper acceleration limit beside the
    /// requested acceleration, a request flag): each emitted action writes
    /// its own value into every one of them, on top of the received
    /// frame's bytes. The host refuses sets that overlap the command
    /// signal, each other, or the message's checksum and counter.
    pub sets: heapless::Vec<Layout, MAX_COMMAND_SETS>,
    /// `u64` little endian, `sets.len()` entries per table action
    /// (action-major): entry `a * sets.len() + j` is the raw value written
    /// into `sets[j]` when the shield emits action `a`.
    #[serde(borrow)]
    pub set_send: &'a [u8],
}

impl CommandSpec<'_> {
    /// The table action that the command signal in `data` proposes: the
    /// signal's raw value, its bin among the thresholds, and that bin's
    /// action; `None` when the bin has no action (a spec that
    /// [`BindingSpec::validate`] refused). This is the gateway's own
    /// classification, so the host certifies bindings with it
    /// (`shieldc check`: every action's sent value reads back as itself).
    ///
    /// ```
    /// # let (bytes, _) = shield_core::binding::example();
    /// let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// let section = table.body().binding.unwrap();
    /// let spec = shield_core::binding::BindingSpec::from_bytes(section).unwrap();
    /// let c = &spec.command;
    /// for a in 0..table.num_actions() as u8 {
    ///     let mut data = [0u8; 8];
    ///     c.layout.insert(&mut data, c.send_raw(a));
    ///     assert_eq!(c.classify(&data), Some(a));
    /// }
    /// ```
    #[inline(always)]
    pub fn classify(&self, data: &[u8]) -> Option<u8> {
        let raw = self.layout.decode(data);
        let bins = self.bin_action.len();
        let bin = state::bin_of(
            raw,
            self.thresholds,
            0,
            bins.saturating_sub(1),
            self.descending,
        );
        self.bin_action.get(bin as usize).copied()
    }

    /// The raw value the gateway writes into the command signal when the
    /// shield emits `action` (0 for an action the spec has no entry for).
    #[inline(always)]
    pub fn send_raw(&self, action: u8) -> u64 {
        i64_at(self.send, action as usize) as u64
    }

    /// The raw value the gateway writes into `sets[j]` when the shield
    /// emits `action` (0 out of range, which the loader excludes).
    #[inline(always)]
    pub fn set_raw(&self, action: u8, j: usize) -> u64 {
        let i = (action as usize)
            .wrapping_mul(self.sets.len())
            .wrapping_add(j);
        i64_at(self.set_send, i) as u64
    }

    /// Writes the emitted `action` into `data` (the message's payload): the
    /// command signal's value and the value of every further set signal.
    #[inline(always)]
    pub fn write_action(&self, data: &mut [u8], action: u8) {
        self.layout.insert(data, self.send_raw(action));
        for (j, set) in self.sets.iter().enumerate() {
            set.insert(data, self.set_raw(action, j));
        }
    }
}

/// Entry `i` of an `i64` little-endian array (0 out of range; the loader
/// proves the gateway never reads out of range).
#[inline(always)]
pub(crate) fn i64_at(bytes: &[u8], i: usize) -> i64 {
    let mut v = [0u8; 8];
    if let Some(src) = bytes.get(i.wrapping_mul(8)..i.wrapping_mul(8).wrapping_add(8)) {
        v.copy_from_slice(src);
    }
    i64::from_le_bytes(v)
}

impl<'a> BindingSpec<'a> {
    /// Decodes the section (the whole of `bytes`). Does not validate: call
    /// [`validate`](BindingSpec::validate).
    ///
    /// The bytes are the postcard encoding the host writes with serde; the
    /// target-friendly decoder [`decode_in_place`](BindingSpec::decode_in_place)
    /// reads them (tests prove it agrees with serde's).
    pub fn from_bytes(bytes: &'a [u8]) -> Result<BindingSpec<'a>, BindingError> {
        let mut spec = BindingSpec::empty();
        spec.decode_in_place(bytes)?;
        Ok(spec)
    }

    /// Number of thresholds of variable `v`'s bins (`hi - lo`).
    pub(crate) fn radix(v: &VariableSpec) -> u32 {
        (v.hi as i64 - v.lo as i64 + 1) as u32
    }

    /// The number of valuations the binding can produce (product of the
    /// ranges, saturating).
    pub fn num_valuations(&self) -> u32 {
        self.variables
            .iter()
            .fold(1u32, |n, v| n.saturating_mul(Self::radix(v)))
    }

    /// Checks every invariant the gateway relies on, against `table`.
    pub fn validate(&self, table: &Table<'_>) -> Result<(), BindingError> {
        self.validate_for(table.encoder().num_variables(), table.num_actions())
    }

    /// [`validate`](BindingSpec::validate) for a table whose state encoder
    /// has `num_variables` variables and `num_actions` actions (the host
    /// compiler checks a binding before the table exists).
    pub fn validate_for(&self, num_variables: usize, num_actions: u32) -> Result<(), BindingError> {
        use BindingError as E;
        let nmsg = self.messages.len();
        for (i, m) in self.messages.iter().enumerate() {
            if self.messages[..i].iter().any(|o| o.key == m.key) {
                return Err(E::BadMessage);
            }
            match self.transport {
                Transport::Can => {
                    if m.len as usize > 8 || m.len == 0 {
                        return Err(E::BadLayout);
                    }
                    let id = m.key & !(1 << 31);
                    let max = if m.key >> 31 == 1 { 0x1fff_ffff } else { 0x7ff };
                    if id > max || m.signature != 0 {
                        return Err(E::BadMessage);
                    }
                }
                Transport::Mavlink => {
                    // Only messages whose CRC_EXTRA the link knows: their
                    // frames are checked, and a rewritten one gets a CRC.
                    let info = crate::mavlink::Messages::COMMON
                        .get(m.key)
                        .ok_or(E::BadMessage)?;
                    if m.len == 0 || m.len > info.len || m.signature != 0 {
                        return Err(E::BadMessage);
                    }
                }
                Transport::DroneCan => {
                    if m.key > 0xffff || m.len == 0 || m.len as usize > MAX_DRONECAN_PAYLOAD {
                        return Err(E::BadMessage);
                    }
                }
            }
            if self.transport != Transport::Can && (m.checksum.is_some() || m.counter.is_some()) {
                return Err(E::BadProtection);
            }
            // Checksums and counters are CAN fields: DBC orders, integers.
            let plain = |l: &Layout| l.offset == 0 && !l.float && l.order != ByteOrder::Dsdl;
            let protection = [
                m.checksum.map(|c| c.layout),
                m.checksum.and_then(|c| c.kind.counter()),
                m.counter.map(|c| c.layout),
            ];
            if protection.iter().flatten().any(|l| !plain(l)) {
                return Err(E::BadLayout);
            }
            if let Some(c) = &m.checksum {
                if !c.layout.fits(m.len) || c.layout.len > 8 || c.layout.signed {
                    return Err(E::BadLayout);
                }
                if c.kind.needs_whole_byte() && !c.is_whole_byte(m.len) {
                    return Err(E::BadLayout);
                }
                if let Some(ctr) = c.kind.counter() {
                    if !ctr.fits(m.len) || ctr.len > 32 || ctr.signed {
                        return Err(E::BadLayout);
                    }
                }
            }
            if let Some(c) = &m.counter {
                if !c.layout.fits(m.len) || c.layout.len > 32 || c.layout.signed {
                    return Err(E::BadLayout);
                }
                if let CounterMode::Check { max_gap } = c.mode {
                    // Counters of at most 8 bits: after a jump the check
                    // resynchronises within one frame, and every step fits
                    // `max_gap`'s byte.
                    if c.layout.len > 8 || max_gap == 0 || max_gap as u32 >= 1 << c.layout.len {
                        return Err(E::BadProtection);
                    }
                }
            }
        }
        let signal_ok = |msg: u8, layout: &Layout| -> Result<(), BindingError> {
            let m = self.messages.get(msg as usize).ok_or(E::IndexOutOfRange)?;
            if !layout.fits(m.len) || (!layout.signed && layout.len > 63) {
                return Err(E::BadLayout);
            }
            // Each transport has its own bit order: DBC orders and whole
            // frames on CAN, little-endian fields on MAVLink, DSDL streams
            // on DroneCAN.
            let order_ok = match self.transport {
                Transport::Can => layout.order != ByteOrder::Dsdl && layout.offset == 0,
                Transport::Mavlink => layout.order == ByteOrder::Intel,
                Transport::DroneCan => layout.order == ByteOrder::Dsdl,
            };
            if !order_ok || (layout.float && self.transport == Transport::Can) {
                return Err(E::BadLayout);
            }
            Ok(())
        };
        for s in &self.signals {
            signal_ok(s.message, &s.layout)?;
        }
        if !self.thresholds.len().is_multiple_of(8) || self.thresholds.len() / 8 > MAX_THRESHOLDS {
            return Err(E::BadDimensions);
        }
        let nthr = self.thresholds.len() / 8;
        if self.variables.is_empty() {
            return Err(E::BadDimensions);
        }
        if self.variables.len() != num_variables {
            return Err(E::VariableMismatch);
        }
        for v in &self.variables {
            // Radices up to 2^31 (as the encoder's) keep every digit in a
            // `u32` and `lo + digit` in an `i32`.
            if v.hi < v.lo || v.hi as i64 - v.lo as i64 >= 1 << 31 {
                return Err(E::BadDimensions);
            }
            let radix = Self::radix(v) as u64;
            match v.source {
                Source::Bins { signal, first, .. } => {
                    if signal as usize >= self.signals.len() {
                        return Err(E::IndexOutOfRange);
                    }
                    if first as u64 + radix - 1 > nthr as u64 {
                        return Err(E::IndexOutOfRange);
                    }
                }
                Source::Affine { map, row } => {
                    if map as usize >= self.affine.len() || row as usize >= AFFINE_DIM {
                        return Err(E::IndexOutOfRange);
                    }
                }
            }
        }
        for m in &self.affine {
            let n = m.num_inputs as usize;
            if n == 0 || n > AFFINE_DIM {
                return Err(E::BadDimensions);
            }
            let mut bound = [0i128; AFFINE_DIM];
            for (j, &sig) in m.inputs.iter().enumerate() {
                let range = if j < n {
                    let s = self.signals.get(sig as usize).ok_or(E::IndexOutOfRange)?;
                    // A float key is ordered but not linear in the value.
                    if s.layout.float {
                        return Err(E::BadLayout);
                    }
                    let (lo, hi) = s.layout.raw_range();
                    lo.unsigned_abs().max(hi.unsigned_abs())
                } else {
                    // Unused inputs read 0; their weights must be 0 as well.
                    if m.weights.iter().any(|row| row[j] != 0) {
                        return Err(E::BadDimensions);
                    }
                    0
                };
                for (r, row) in m.weights.iter().enumerate() {
                    let w = row[j].unsigned_abs() as u128;
                    let term = w.checked_mul(range).ok_or(E::AffineOverflow)?;
                    bound[r] = bound[r]
                        .checked_add(i128::try_from(term).map_err(|_| E::AffineOverflow)?)
                        .ok_or(E::AffineOverflow)?;
                }
            }
            for (r, b) in bound.iter().enumerate() {
                let total = b
                    .checked_add(m.bias[r].unsigned_abs() as i128)
                    .ok_or(E::AffineOverflow)?;
                // Every partial sum of a row is bounded by `total`, so the
                // step path's additions cannot overflow.
                if total > i64::MAX as i128 {
                    return Err(E::AffineOverflow);
                }
            }
        }

        // A blocked message is no binding message (it would be both taken
        // and dropped), and blocking is a link's: not on CAN.
        for (i, &b) in self.blocked.iter().enumerate() {
            if self.transport == Transport::Can
                || self.messages.iter().any(|m| m.key == b)
                || self.blocked[..i].contains(&b)
            {
                return Err(E::BadMessage);
            }
        }
        let c = &self.command;
        if c.message as usize >= nmsg {
            return Err(E::IndexOutOfRange);
        }
        signal_ok(c.message, &c.layout)?;
        let k = num_actions as usize;
        let bins = c.bin_action.len();
        if bins == 0 || c.thresholds.len() != (bins - 1) * 8 {
            return Err(E::BadDimensions);
        }
        if c.bin_action.iter().any(|&a| a as usize >= k) {
            return Err(E::IndexOutOfRange);
        }
        if c.send.len() != k * 8 {
            return Err(E::BadDimensions);
        }
        for set in &c.sets {
            signal_ok(c.message, set)?;
        }
        if c.set_send.len() != k * c.sets.len() * 8 {
            return Err(E::BadDimensions);
        }
        Ok(())
    }
}
