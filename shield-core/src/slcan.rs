//! SLCAN (Lawicel ASCII) framing of CAN frames, the serial protocol of most
//! USB-CAN adapters, used by the firmware's simulated CAN channel (QEMU's
//! UART) and by the host tools.
//!
//! A frame is one line terminated by `\r`:
//!
//! | line                  | frame                                    |
//! |-----------------------|------------------------------------------|
//! | `tIIILDD..\r`         | standard id `III` (3 hex), `L` data bytes |
//! | `TIIIIIIIILDD..\r`    | extended id (8 hex), `L` data bytes       |
//! | `rIIIL\r`, `RIIIIIIIIL\r` | remote frames                        |
//!
//! `L` is one decimal digit `0..=8`, data bytes are two hex digits each. The
//! encoder writes upper-case hex; the decoder accepts either case, an
//! optional 4-hex-digit time stamp after the data (Lawicel `Z1` mode), and
//! `\n` as a terminator (so `\r\n` works). Nothing here allocates or panics,
//! whatever bytes arrive.
//!
//! ```
//! use shield_core::binding::Frame;
//! use shield_core::slcan::{encode, Decoder, MAX_LINE};
//! let f = Frame::new(0x0B4, false, &[0, 0, 0, 0, 0, 0x03, 0xE8, 0xA7]).unwrap();
//! let mut line = [0u8; MAX_LINE];
//! let n = encode(&f, &mut line);
//! assert_eq!(&line[..n], b"t0B48000000000003E8A7\r");
//! let mut dec = Decoder::new();
//! let got: Vec<_> = line[..n].iter().filter_map(|&b| dec.push(b)).collect();
//! assert_eq!(got, vec![Ok(f)]);
//! ```

use core::fmt;

use crate::binding::Frame;

/// The longest line (extended frame, 8 bytes, time stamp, terminator).
pub const MAX_LINE: usize = 1 + 8 + 1 + 16 + 4 + 1;

/// Why a line is not a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SlcanError {
    /// The line does not start with `t`, `T`, `r` or `R` (another SLCAN
    /// command or a response such as `z`, or noise); holds the first byte.
    NotAFrame(u8),
    /// A character that should be a hex digit is not.
    BadDigit,
    /// The data length is not `0..=8` or the line's length does not match it.
    BadLength,
    /// The identifier does not fit 11 (`t`, `r`) or 29 (`T`, `R`) bits.
    IdOutOfRange,
    /// More than [`MAX_LINE`] bytes without a terminator; the line was dropped.
    TooLong,
}

impl fmt::Display for SlcanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SlcanError::NotAFrame(b) => write!(f, "not an SLCAN frame (starts with byte {b:#04x})"),
            SlcanError::BadDigit => f.write_str("invalid hex digit in SLCAN frame"),
            SlcanError::BadLength => f.write_str("invalid SLCAN frame length"),
            SlcanError::IdOutOfRange => f.write_str("CAN identifier out of range"),
            SlcanError::TooLong => f.write_str("SLCAN line too long"),
        }
    }
}

impl core::error::Error for SlcanError {}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// Writes `frame` as one SLCAN line (with its `\r`) into `out` and returns
/// the number of bytes written (at most [`MAX_LINE`] - 4, no time stamp).
pub fn encode(frame: &Frame, out: &mut [u8; MAX_LINE]) -> usize {
    let mut n = 0;
    let mut put = |b: u8| {
        out[n] = b;
        n += 1;
    };
    let (cmd, digits) = match (frame.is_extended(), frame.is_remote()) {
        (false, false) => (b't', 3),
        (true, false) => (b'T', 8),
        (false, true) => (b'r', 3),
        (true, true) => (b'R', 8),
    };
    put(cmd);
    for i in (0..digits).rev() {
        put(HEX[((frame.id() >> (4 * i)) & 0xf) as usize]);
    }
    put(b'0' + frame.len());
    for &b in frame.data() {
        put(HEX[(b >> 4) as usize]);
        put(HEX[(b & 0xf) as usize]);
    }
    put(b'\r');
    n
}

fn hex_value(c: u8) -> Result<u32, SlcanError> {
    match c {
        b'0'..=b'9' => Ok((c - b'0') as u32),
        b'a'..=b'f' => Ok((c - b'a' + 10) as u32),
        b'A'..=b'F' => Ok((c - b'A' + 10) as u32),
        _ => Err(SlcanError::BadDigit),
    }
}

fn hex_number(digits: &[u8]) -> Result<u32, SlcanError> {
    digits
        .iter()
        .try_fold(0u32, |acc, &c| Ok((acc << 4) | hex_value(c)?))
}

/// Parses one line without its terminator.
pub fn parse_line(line: &[u8]) -> Result<Frame, SlcanError> {
    let Some(&cmd) = line.first() else {
        return Err(SlcanError::BadLength);
    };
    let (extended, remote) = match cmd {
        b't' => (false, false),
        b'T' => (true, false),
        b'r' => (false, true),
        b'R' => (true, true),
        other => return Err(SlcanError::NotAFrame(other)),
    };
    let digits = if extended { 8 } else { 3 };
    let id_digits = line.get(1..1 + digits).ok_or(SlcanError::BadLength)?;
    let id = hex_number(id_digits)?;
    let dlc = match line.get(1 + digits) {
        Some(c @ b'0'..=b'8') => c - b'0',
        Some(_) => return Err(SlcanError::BadLength),
        None => return Err(SlcanError::BadLength),
    };
    let data_start = 2 + digits;
    let data_chars = if remote { 0 } else { 2 * dlc as usize };
    let rest = line.len() - data_start;
    // Either exactly the data, or the data and a 4-digit time stamp.
    if rest != data_chars && rest != data_chars + 4 {
        return Err(SlcanError::BadLength);
    }
    if rest == data_chars + 4 {
        hex_number(&line[data_start + data_chars..])?;
    }
    let mut data = [0u8; 8];
    for (i, pair) in line[data_start..data_start + data_chars]
        .chunks_exact(2)
        .enumerate()
    {
        data[i] = (hex_value(pair[0])? << 4 | hex_value(pair[1])?) as u8;
    }
    let frame = if remote {
        Frame::remote(id, extended, dlc)
    } else {
        Frame::new(id, extended, &data[..dlc as usize])
    };
    frame.ok_or(SlcanError::IdOutOfRange)
}

/// A streaming decoder: feed it bytes as they arrive from the UART.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_LINE],
    len: usize,
    /// The current line overflowed; skip to the next terminator.
    overflow: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; MAX_LINE],
            len: 0,
            overflow: false,
        }
    }

    /// Takes one byte; at the end of a non-empty line returns the frame or
    /// why the line is not one. Empty lines (such as the `\n` of `\r\n`)
    /// return `None`.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, SlcanError>> {
        if byte == b'\r' || byte == b'\n' {
            let len = core::mem::take(&mut self.len);
            if core::mem::take(&mut self.overflow) {
                return Some(Err(SlcanError::TooLong));
            }
            if len == 0 {
                return None;
            }
            return Some(parse_line(&self.buf[..len]));
        }
        if self.overflow {
            return None;
        }
        if self.len == MAX_LINE {
            self.overflow = true;
            self.len = 0;
            return None;
        }
        self.buf[self.len] = byte;
        self.len += 1;
        None
    }
}
