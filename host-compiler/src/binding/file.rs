//! The binding file (TOML) as written by the user, with source spans for
//! diagnostics. See `docs/binding-format.md` for the format.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

/// A whole binding file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BindingFile {
    /// Format version, 1.
    #[serde(default)]
    pub version: Option<Spanned<u32>>,
    /// What carries the messages: `"can"` (default), `"mavlink"` or
    /// `"dronecan"`.
    #[serde(default)]
    pub transport: Option<Spanned<TransportDecl>>,
    /// A DBC file (relative to the binding file) to take signals from.
    #[serde(default)]
    pub dbc: Option<Spanned<String>>,
    /// `"pass"` (default) or `"drop"` frames of unknown identifiers.
    #[serde(default)]
    pub unknown_frames: Option<Spanned<UnknownFrames>>,
    /// MAVLink and DroneCAN: messages dropped when they come from the
    /// controller (names, or message IDs / data type IDs as integers).
    #[serde(default)]
    pub block: Option<Spanned<Vec<Spanned<BlockedMessage>>>>,
    /// `"latch"` (default) or `"reset"` after a staleness episode.
    #[serde(default)]
    pub on_recovery: Option<Spanned<OnRecovery>>,
    /// Message declarations: checksums, counters, messages not in the DBC.
    #[serde(default)]
    pub message: Vec<MessageDecl>,
    /// Affine maps from several signals to grid coordinates.
    #[serde(default)]
    pub affine: Vec<AffineDecl>,
    /// The model variables, in abstract-index order.
    #[serde(default)]
    pub variable: Vec<VariableDecl>,
    /// The command signal.
    pub command: Spanned<CommandDecl>,
}

/// An entry of `block`: a message name or its key.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum BlockedMessage {
    /// A message name (the catalogue's, or a known command message).
    Name(String),
    /// A MAVLink message ID or DroneCAN data type ID.
    Key(u32),
}

/// The binding file's `transport`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransportDecl {
    /// CAN frames with DBC signals.
    Can,
    /// MAVLink 2 messages of the common dialect.
    Mavlink,
    /// DroneCAN (UAVCAN v0) message transfers.
    Dronecan,
}

/// What to do with frames of unknown identifiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnknownFrames {
    /// Forward them unchanged.
    Pass,
    /// Drop them.
    Drop,
}

/// What to do when every signal is fresh again after being stale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnRecovery {
    /// Stay out of model until restart (sound for every formula).
    Latch,
    /// Reset the shield to the DFA's initial state.
    Reset,
}

/// A `[[message]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MessageDecl {
    /// A DBC message name.
    #[serde(default)]
    pub name: Option<Spanned<String>>,
    /// Or an identifier (then `length` applies; default 8).
    #[serde(default)]
    pub id: Option<Spanned<u32>>,
    /// Whether `id` is extended (29 bits).
    #[serde(default)]
    pub extended: bool,
    /// Data length in bytes.
    #[serde(default)]
    pub length: Option<Spanned<u8>>,
    /// A checksum field.
    #[serde(default)]
    pub checksum: Option<Spanned<FieldDecl>>,
    /// A counter field.
    #[serde(default)]
    pub counter: Option<Spanned<FieldDecl>>,
    /// DBC signals of the message whose names look like a checksum or a
    /// counter but are not one (see `docs/binding-format.md`, "Checksums
    /// and counters of the DBC"): the compiler does not require a
    /// `checksum` or `counter` for them.
    #[serde(default)]
    pub not_protection: Option<Spanned<Vec<Spanned<String>>>>,
}

/// A checksum or counter field of a message.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldDecl {
    /// The field: a signal name of the message (DBC) or an inline layout.
    pub signal: Spanned<FieldSignal>,
    /// Checksum algorithm: `"toyota"`, `"xor"`, `"sum"`, `"autosar_p1"`,
    /// `"autosar_p2"` (alias `"volkswagen_mqb"`), `"honda"`,
    /// `"hyundai_nibble"`, `"hyundai_crc8"` or `"tesla"`.
    #[serde(default)]
    pub algorithm: Option<Spanned<String>>,
    /// Initial value of `xor` and `sum`.
    #[serde(default)]
    pub init: Option<Spanned<u8>>,
    /// The 16-bit data ID of `autosar_p1`.
    #[serde(default)]
    pub data_id: Option<Spanned<i64>>,
    /// How `autosar_p1` includes the data ID: `"both"` (default), `"alt"`
    /// or `"low"`.
    #[serde(default)]
    pub data_id_mode: Option<Spanned<String>>,
    /// The 16 data-ID bytes of `autosar_p2`, indexed by the counter (VW
    /// MQB's "magic bytes").
    #[serde(default)]
    pub data_id_list: Option<Spanned<Vec<Spanned<i64>>>>,
    /// Counter mode: `"keep"` (default), `"own"` or `"check"`.
    #[serde(default)]
    pub mode: Option<Spanned<String>>,
    /// The largest counter step `"check"` accepts (`1..2^length`).
    #[serde(default)]
    pub max_gap: Option<Spanned<i64>>,
}

/// A field of a known message: its DBC signal name or a layout.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum FieldSignal {
    /// A signal name in the message.
    Name(String),
    /// A layout.
    Inline(InlineLayout),
}

/// A signal reference: `"MESSAGE.SIGNAL"` from the DBC, or an inline
/// definition.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum SignalRef {
    /// `"MESSAGE.SIGNAL"`.
    Name(String),
    /// An inline definition.
    Inline(InlineSignal),
}

/// A signal's layout in a frame, as in a DBC `SG_` line.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineLayout {
    /// DBC start bit.
    pub start: u32,
    /// Length in bits.
    pub length: u32,
    /// `"intel"` / `"little_endian"` or `"motorola"` / `"big_endian"`.
    pub byte_order: String,
    /// Signed.
    #[serde(default)]
    pub signed: bool,
}

/// A signal defined in the binding file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineSignal {
    /// Message identifier.
    pub message: u32,
    /// Whether the identifier is extended.
    #[serde(default)]
    pub extended: bool,
    /// DBC start bit.
    pub start: u32,
    /// Length in bits.
    pub length: u32,
    /// Byte order (see [`InlineLayout::byte_order`]).
    pub byte_order: String,
    /// Signed.
    #[serde(default)]
    pub signed: bool,
    /// `physical = raw * factor + offset`.
    #[serde(default = "one")]
    pub factor: f64,
    /// See `factor`.
    #[serde(default)]
    pub offset: f64,
}

fn one() -> f64 {
    1.0
}

/// A `[[affine]]` map: `y = matrix · x + offset` over physical signal
/// values `x`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffineDecl {
    /// The map's name, used by variables.
    pub name: Spanned<String>,
    /// The input signals.
    pub signals: Spanned<Vec<Spanned<SignalRef>>>,
    /// Rows (outputs) of coefficients, one per input.
    pub matrix: Spanned<Vec<Vec<f64>>>,
    /// One offset per row.
    #[serde(default)]
    pub offset: Option<Spanned<Vec<f64>>>,
    /// Staleness period of the inputs, in milliseconds.
    #[serde(default)]
    pub timeout_ms: Option<u32>,
}

/// A `[[variable]]`: one model variable.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableDecl {
    /// The model variable's name.
    pub name: Spanned<String>,
    /// `[lo, hi]`, inclusive.
    pub range: Spanned<[i32; 2]>,
    /// The signal whose bins give the value.
    #[serde(default)]
    pub signal: Option<Spanned<SignalRef>>,
    /// `hi - lo` increasing physical thresholds: value `lo + i` for a
    /// physical value in `[thresholds[i-1], thresholds[i])`.
    #[serde(default)]
    pub thresholds: Option<Spanned<Vec<f64>>>,
    /// Or a row of an affine map: value `clamp(floor(y[row]), lo, hi)`.
    #[serde(default)]
    pub affine: Option<Spanned<AffineRef>>,
    /// Staleness period of the signal, in milliseconds.
    #[serde(default)]
    pub timeout_ms: Option<u32>,
}

/// A row of a named affine map.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffineRef {
    /// The map's name.
    pub map: String,
    /// The output row.
    pub row: usize,
}

/// The `[command]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandDecl {
    /// The command signal.
    pub signal: Spanned<SignalRef>,
    /// Model action names, one per bin, in increasing order of the value.
    pub actions: Spanned<Vec<Spanned<String>>>,
    /// `actions.len() - 1` increasing physical bin boundaries.
    #[serde(default)]
    pub thresholds: Option<Spanned<Vec<f64>>>,
    /// The physical value written for each model action, by action name.
    pub send: Spanned<BTreeMap<String, Spanned<f64>>>,
    /// `[[command.set]]`: further signals of the command frame that the
    /// shield sets when it replaces the proposal, each with a value per
    /// action (e.g. an acceleration limit beside the requested
    /// acceleration). Every other signal keeps the controller's value.
    #[serde(default)]
    pub set: Vec<SetDecl>,
}

/// A `[[command.set]]` entry: a signal of the command's message and the
/// physical value each emitted action writes into it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetDecl {
    /// The signal (in the command signal's message).
    pub signal: Spanned<SignalRef>,
    /// The physical value written for each action, by action name.
    pub send: Spanned<BTreeMap<String, Spanned<f64>>>,
}
