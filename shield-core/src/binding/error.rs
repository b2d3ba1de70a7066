//! Why a binding section was rejected.

use core::fmt;

/// Why [`Gateway::new`](super::Gateway::new) or
/// [`BindingSpec::validate`](super::BindingSpec::validate) rejected a
/// binding. The gateway never panics on a bad binding: it refuses to start
/// and the firmware stays in fail-safe forwarding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum BindingError {
    /// The table has no binding section.
    Missing,
    /// The section is not a valid postcard encoding of a binding.
    Malformed,
    /// A binding format version this runtime does not read.
    UnsupportedVersion(u8),
    /// A message identifier is out of range or appears twice.
    BadMessage,
    /// A signal, checksum or counter does not fit its message, is longer
    /// than its kind allows, or a message length is not `1..=8`.
    BadLayout,
    /// An array has the wrong size, a count is zero or above its capacity.
    BadDimensions,
    /// An index stored in the binding is out of range (message, signal,
    /// threshold, affine map, action, table state).
    IndexOutOfRange,
    /// The binding has not as many variables as the table's state encoder
    /// (the binding's variables feed the encoder, in its order).
    VariableMismatch,
    /// An affine map could overflow 64-bit arithmetic for some raw input.
    AffineOverflow,
    /// A counter check's parameters are invalid: the counter is wider than
    /// 8 bits or `max_gap` is not in `1..2^len`.
    BadProtection,
}

impl fmt::Display for BindingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            BindingError::Missing => "the table has no binding section",
            BindingError::Malformed => "malformed binding section",
            BindingError::UnsupportedVersion(_) => {
                "unsupported binding section version (recompile the binding with this \
                 shieldc; this runtime reads version"
            }
            BindingError::BadMessage => "invalid or duplicate message identifier",
            BindingError::BadLayout => "a signal does not fit its message",
            BindingError::BadDimensions => "binding dimensions are inconsistent",
            BindingError::IndexOutOfRange => "an index in the binding is out of range",
            BindingError::VariableMismatch => {
                "the binding's variables are not the table encoder's variables"
            }
            BindingError::AffineOverflow => "an affine map can overflow",
            BindingError::BadProtection => {
                "a counter check is wider than 8 bits or its max_gap is not in 1..2^len"
            }
        };
        f.write_str(s)?;
        if let BindingError::UnsupportedVersion(v) = self {
            write!(
                f,
                " {}): the section is version {v}",
                super::BINDING_VERSION
            )?;
        }
        Ok(())
    }
}

impl core::error::Error for BindingError {}
