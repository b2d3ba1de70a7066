//! MAVLink telemetry logs (`.tlog`, as QGroundControl, MAVProxy and
//! Mission Planner write them): a sequence of entries, each an 8-byte
//! big-endian time stamp in microseconds since the Unix epoch followed by
//! one MAVLink frame (MAVLink 2: `0xFD` and a 10-byte header, MAVLink 1:
//! `0xFE` and a 6-byte header; the payload length is the header's second
//! byte, then the 2-byte CRC and, for a signed MAVLink 2 frame, the 13-byte
//! signature).
//!
//! Reading takes each entry's length from its header only: the CRC is not
//! checked here, so a log with corrupt frames replays them as they were
//! recorded (the gateway's parser refuses them).

use shield_core::mavlink::{
    CRC_LEN, HEADER_V1, HEADER_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V1, STX_V2,
};

/// One entry of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlogEntry {
    /// Time stamp in microseconds.
    pub time_us: u64,
    /// The frame's bytes.
    pub frame: Vec<u8>,
}

impl TlogEntry {
    /// The frame's system and component IDs (`None` for a frame too short
    /// to have them).
    pub fn sender(&self) -> Option<(u8, u8)> {
        match self.frame.first()? {
            &STX_V2 => Some((*self.frame.get(5)?, *self.frame.get(6)?)),
            _ => Some((*self.frame.get(3)?, *self.frame.get(4)?)),
        }
    }
}

/// Why a log could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, miette::Diagnostic)]
#[error("{name}: entry {index} at byte {offset}: {message}")]
#[diagnostic(code(shieldc::tlog))]
pub struct TlogError {
    /// The log's name.
    pub name: String,
    /// 1-based entry number.
    pub index: usize,
    /// Byte offset of the entry.
    pub offset: usize,
    /// What is wrong.
    pub message: String,
}

/// Reads a whole log.
pub fn parse(name: &str, bytes: &[u8]) -> Result<Vec<TlogEntry>, TlogError> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let err = |message: String| TlogError {
            name: name.to_string(),
            index: out.len() + 1,
            offset: at,
            message,
        };
        let rest = &bytes[at..];
        let Some(stamp) = rest.get(..8) else {
            return Err(err(format!(
                "{} bytes left, a time stamp has 8",
                rest.len()
            )));
        };
        let time_us = u64::from_be_bytes(stamp.try_into().unwrap_or([0; 8]));
        let frame = &rest[8..];
        let len = match frame.first() {
            Some(&STX_V2) => {
                let Some(&n) = frame.get(1) else {
                    return Err(err("the MAVLink 2 header is cut off".into()));
                };
                let flags = frame.get(2).copied().unwrap_or(0);
                let signature = if flags & IFLAG_SIGNED != 0 {
                    SIGNATURE_LEN
                } else {
                    0
                };
                HEADER_V2 + usize::from(n) + CRC_LEN + signature
            }
            Some(&STX_V1) => {
                let Some(&n) = frame.get(1) else {
                    return Err(err("the MAVLink 1 header is cut off".into()));
                };
                HEADER_V1 + usize::from(n) + CRC_LEN
            }
            Some(b) => {
                return Err(err(format!(
                    "byte {b:#04x} after the time stamp is no MAVLink start byte (0xFD or 0xFE)"
                )))
            }
            None => return Err(err("a time stamp without a frame".into())),
        };
        let Some(frame) = frame.get(..len) else {
            return Err(err(format!(
                "the frame needs {len} bytes, the log has {}",
                frame.len()
            )));
        };
        out.push(TlogEntry {
            time_us,
            frame: frame.to_vec(),
        });
        at += 8 + len;
    }
    Ok(out)
}

/// Writes entries as a log.
pub fn format(entries: &[TlogEntry]) -> Vec<u8> {
    let mut out = Vec::new();
    for e in entries {
        out.extend_from_slice(&e.time_us.to_be_bytes());
        out.extend_from_slice(&e.frame);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEARTBEAT: [u8; 21] = [
        0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 2, 3, 81, 4, 3, 0xE7, 0x1E,
    ];

    #[test]
    fn entries_round_trip() {
        let entries = vec![
            TlogEntry {
                time_us: 1_700_000_000_000_000,
                frame: HEARTBEAT.to_vec(),
            },
            TlogEntry {
                time_us: 1_700_000_000_100_000,
                frame: vec![0xFE, 1, 7, 255, 190, 0, 42, 0xAA, 0xBB],
            },
        ];
        let bytes = format(&entries);
        assert_eq!(parse("t", &bytes).unwrap(), entries);
        assert_eq!(entries[0].sender(), Some((1, 1)));
        assert_eq!(entries[1].sender(), Some((255, 190)));
    }

    #[test]
    fn cut_and_foreign_logs_are_refused_with_their_offset() {
        let mut bytes = format(&[TlogEntry {
            time_us: 1,
            frame: HEARTBEAT.to_vec(),
        }]);
        bytes.truncate(bytes.len() - 1);
        let e = parse("t", &bytes).unwrap_err();
        assert_eq!((e.index, e.offset), (1, 0));
        assert!(e.message.contains("needs 21 bytes"), "{e}");
        let e = parse("t", &[0, 0, 0, 0, 0, 0, 0, 1, 0x55]).unwrap_err();
        assert!(e.message.contains("no MAVLink start byte"), "{e}");
        assert!(parse("t", &[0; 5])
            .unwrap_err()
            .message
            .contains("time stamp"));
    }
}
