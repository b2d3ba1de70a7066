//! A classic CAN 2.0 frame, the unit the gateway reads and writes.

/// The largest data length of a classic CAN frame.
pub const MAX_DLC: usize = 8;

/// The largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7ff;
/// The largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1fff_ffff;

/// A classic CAN frame: identifier, data length and up to eight data bytes.
///
/// The bytes past `len` are always zero (the constructors guarantee it and
/// the gateway keeps it so), which lets signal decoding read all eight bytes
/// without looking at `len`. Convert from and to `embedded_can` frames in the
/// firmware with [`Frame::new`] and [`Frame::data`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame {
    id: u32,
    extended: bool,
    remote: bool,
    len: u8,
    data: [u8; MAX_DLC],
}

impl Frame {
    /// A data frame. `None` when the identifier does not fit its format
    /// (11 bits standard, 29 bits extended) or `data` is longer than 8 bytes.
    pub fn new(id: u32, extended: bool, data: &[u8]) -> Option<Frame> {
        let max = if extended {
            MAX_EXTENDED_ID
        } else {
            MAX_STANDARD_ID
        };
        if id > max || data.len() > MAX_DLC {
            return None;
        }
        let mut bytes = [0u8; MAX_DLC];
        bytes[..data.len()].copy_from_slice(data);
        Some(Frame {
            id,
            extended,
            remote: false,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A remote (RTR) frame requesting `len` bytes; `None` as for [`Frame::new`]
    /// or when `len > 8`.
    pub fn remote(id: u32, extended: bool, len: u8) -> Option<Frame> {
        let mut f = Frame::new(id, extended, &[])?;
        if len as usize > MAX_DLC {
            return None;
        }
        f.remote = true;
        f.len = len;
        Some(f)
    }

    /// The identifier (11 or 29 bits).
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Whether the identifier is extended (29 bits).
    pub fn is_extended(&self) -> bool {
        self.extended
    }

    /// Whether this is a remote (RTR) frame; it carries no data.
    pub fn is_remote(&self) -> bool {
        self.remote
    }

    /// The data length code, `0..=8`.
    pub fn len(&self) -> u8 {
        self.len
    }

    /// Whether the frame has no data bytes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes (`len` of them; empty for remote frames).
    pub fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            &self.data[..self.len as usize]
        }
    }

    /// All eight data bytes, zero past `len`.
    pub fn padded(&self) -> &[u8; MAX_DLC] {
        &self.data
    }

    /// The identifier with bit 31 set for extended frames: the key the
    /// binding uses for messages (the same convention as DBC files).
    pub fn key(&self) -> u32 {
        self.id | ((self.extended as u32) << 31)
    }

    /// Replaces the data bytes, keeping the length (bytes past `len` are
    /// cleared so that the zero-padding invariant holds).
    pub(crate) fn set_padded(&mut self, data: [u8; MAX_DLC]) {
        let mut d = data;
        for (i, b) in d.iter_mut().enumerate() {
            if i >= self.len as usize {
                *b = 0;
            }
        }
        self.data = d;
    }
}
