//! The one error type of the loader.

use core::fmt;

/// Why [`Table::from_bytes`](crate::Table::from_bytes) rejected a table.
///
/// Every way a table can be malformed maps to one of these; the loader never
/// panics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum TableError {
    /// Fewer bytes than the header, or than the header's body length, say.
    Truncated,
    /// More bytes after the table than its header accounts for.
    TrailingBytes,
    /// The first four bytes are not `SHLD`.
    BadMagic,
    /// A format version this loader does not read.
    UnsupportedVersion(u16),
    /// A flag bit this loader does not know is set.
    UnsupportedFlags(u16),
    /// The header's own CRC-32 does not match (a corrupted header).
    HeaderCrc,
    /// The body's CRC-32 does not match (a corrupted body).
    BodyCrc,
    /// The body is not a valid postcard encoding of the table body.
    Malformed,
    /// The flags and the optional sections present in the body disagree.
    SectionMismatch,
    /// A dimension is zero, too large, or the arrays do not have the sizes
    /// the dimensions imply.
    BadDimensions,
    /// An index stored in the table is out of range (class, DFA state, mask
    /// id, action).
    IndexOutOfRange,
    /// The mask dictionary breaks its invariants (reserved entries not
    /// empty, a winning mask empty or naming an unknown action).
    BadMask,
    /// A fallback entry is not the first allowed action of its preference
    /// order, or a preference order is not a permutation.
    BadFallback,
    /// A bad (violating) DFA state is marked as allowing actions, or the bad
    /// bits of the transition table disagree with the bad-state list.
    BadState,
    /// A precomputed step record disagrees with the DFA, the letter classes
    /// and the product masks it is derived from.
    BadStep,
    /// The state encoder is malformed: no variables or too many, a bad
    /// range, an entry width other than 2 or 4, an array of the wrong size,
    /// or a decision diagram whose levels do not increase along its edges.
    BadEncoder,
    /// A signature was required but the table carries none.
    Unsigned,
    /// The signature does not verify with the given public key.
    BadSignature,
    /// The table's security version
    /// ([`Table::security_version`](crate::Table::security_version)) is
    /// below the highest one the device has accepted (its floor): a
    /// rollback to an older release.
    RolledBack,
    /// The table names a signing key (by its key id,
    /// [`Security::key_id`](crate::Security)) the device does not trust.
    UnknownKey,
    /// The table is for another product (its product id, not 0, differs
    /// from the device's).
    WrongProduct,
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TableError::Truncated => f.write_str("table is truncated"),
            TableError::TrailingBytes => f.write_str("unexpected bytes after the table"),
            TableError::BadMagic => f.write_str("not a shield table (bad magic)"),
            TableError::UnsupportedVersion(v) => {
                write!(f, "unsupported table format version {v}")
            }
            TableError::UnsupportedFlags(x) => write!(f, "unsupported table flags {x:#06x}"),
            TableError::HeaderCrc => f.write_str("header checksum mismatch"),
            TableError::BodyCrc => f.write_str("body checksum mismatch"),
            TableError::Malformed => f.write_str("malformed table body"),
            TableError::SectionMismatch => f.write_str("flags and optional sections disagree"),
            TableError::BadDimensions => f.write_str("table dimensions are inconsistent"),
            TableError::IndexOutOfRange => f.write_str("an index in the table is out of range"),
            TableError::BadMask => f.write_str("invalid action-mask dictionary"),
            TableError::BadFallback => f.write_str("invalid fallback table (decision rows)"),
            TableError::BadStep => f.write_str("a step record disagrees with the DFA and masks"),
            TableError::BadState => f.write_str("a bad DFA state allows actions"),
            TableError::BadEncoder => f.write_str("the state encoder is malformed"),
            TableError::Unsigned => f.write_str("table is not signed"),
            TableError::BadSignature => f.write_str("table signature does not verify"),
            TableError::RolledBack => f.write_str(
                "table security version is below the highest one accepted (rollback refused)",
            ),
            TableError::UnknownKey => f.write_str("table is signed with an unknown key (key id)"),
            TableError::WrongProduct => f.write_str("table is for another product"),
        }
    }
}

impl core::error::Error for TableError {}
