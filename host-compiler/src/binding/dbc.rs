//! DBC files: the signal definitions of real vehicles, read with the
//! `can-dbc` crate and reduced to what a binding needs.

use std::path::{Path, PathBuf};

use can_dbc::{ByteOrder as DbcOrder, MultiplexIndicator, ValueType};
use shield_core::binding::{ByteOrder, Layout};

/// Why a DBC file could not be used.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum DbcError {
    /// The file could not be read.
    #[error("cannot read DBC file {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// `can-dbc` rejected the file.
    #[error("cannot parse DBC file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
}

/// A message of a DBC file.
#[derive(Debug, Clone, PartialEq)]
pub struct DbcMessage {
    /// The name (`ACC_CONTROL`).
    pub name: String,
    /// The identifier with bit 31 set for extended frames.
    pub key: u32,
    /// The data length in bytes.
    pub len: u8,
    /// The signals.
    pub signals: Vec<DbcSignal>,
}

/// A signal of a DBC message.
#[derive(Debug, Clone, PartialEq)]
pub struct DbcSignal {
    /// The name (`ACCEL_CMD`).
    pub name: String,
    /// Start bit as written in the file.
    pub start: u64,
    /// Length in bits.
    pub len: u64,
    /// Byte order.
    pub order: ByteOrder,
    /// Signed.
    pub signed: bool,
    /// `physical = raw * factor + offset`.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
    /// The unit text.
    pub unit: String,
    /// Whether the signal is multiplexed (bindings refuse those).
    pub multiplexed: bool,
}

impl DbcSignal {
    /// The layout, when start and length fit a classic frame.
    pub fn layout(&self) -> Option<Layout> {
        let layout = Layout {
            start: u8::try_from(self.start).ok()?,
            len: u8::try_from(self.len).ok()?,
            order: self.order,
            signed: self.signed,
            offset: 0,
            float: false,
        };
        layout.fits(8).then_some(layout)
    }
}

/// The messages of one DBC file.
#[derive(Debug, Clone, PartialEq)]
pub struct Dbc {
    /// Where it was read from.
    pub path: PathBuf,
    /// The messages in file order.
    pub messages: Vec<DbcMessage>,
}

impl Dbc {
    /// Reads and parses a DBC file. Bytes that are not UTF-8 (some vendor
    /// files use Latin-1 in comments) are replaced.
    pub fn load(path: &Path) -> Result<Dbc, DbcError> {
        let bytes = std::fs::read(path).map_err(|source| DbcError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(path, &String::from_utf8_lossy(&bytes))
    }

    /// Parses DBC text (`path` is only for messages).
    pub fn parse(path: &Path, text: &str) -> Result<Dbc, DbcError> {
        let dbc = can_dbc::Dbc::try_from(text).map_err(|e| DbcError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let messages = dbc
            .messages
            .iter()
            .map(|m| DbcMessage {
                name: m.name.clone(),
                key: m.id.raw(),
                len: m.size.min(255) as u8,
                signals: m
                    .signals
                    .iter()
                    .map(|s| DbcSignal {
                        name: s.name.clone(),
                        start: s.start_bit,
                        len: s.size,
                        order: match s.byte_order {
                            DbcOrder::LittleEndian => ByteOrder::Intel,
                            DbcOrder::BigEndian => ByteOrder::Motorola,
                        },
                        signed: matches!(s.value_type, ValueType::Signed),
                        factor: s.factor,
                        offset: s.offset,
                        unit: s.unit.clone(),
                        multiplexed: !matches!(s.multiplexer_indicator, MultiplexIndicator::Plain),
                    })
                    .collect(),
            })
            .collect();
        Ok(Dbc {
            path: path.to_owned(),
            messages,
        })
    }

    /// The message called `name`.
    pub fn message(&self, name: &str) -> Option<&DbcMessage> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// The message with identifier key `key` (bit 31 = extended).
    pub fn message_by_key(&self, key: u32) -> Option<&DbcMessage> {
        self.messages.iter().find(|m| m.key == key)
    }

    /// Number of signals in all messages.
    pub fn num_signals(&self) -> usize {
        self.messages.iter().map(|m| m.signals.len()).sum()
    }
}

impl DbcMessage {
    /// The signal called `name`.
    pub fn signal(&self, name: &str) -> Option<&DbcSignal> {
        self.signals.iter().find(|s| s.name == name)
    }
}
