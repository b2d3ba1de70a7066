//! candump log files (`candump -L` of can-utils): one frame per line,
//!
//! ```text
//! (1700000000.000000) can0 0B4#0000000000001A2B
//! (1700000000.010000) can0 12345678#DEADBEEF
//! (1700000000.020000) can0 123#R
//! ```
//!
//! A 3-digit identifier is standard, an 8-digit one extended; `#R` marks a
//! remote frame (optionally with its length, `#R4`). Blank lines and lines
//! starting with `#` or `;` are skipped. CAN FD frames (`##`) are refused.

use std::fmt::Write as _;
use std::sync::Arc;

use miette::{NamedSource, SourceSpan};
use shield_core::binding::Frame;

/// One line of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEntry {
    /// Time stamp in microseconds.
    pub time_us: u64,
    /// The interface name (`can0`).
    pub interface: String,
    /// The frame.
    pub frame: Frame,
}

/// Why a log could not be read.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("line {line}: {message}")]
#[diagnostic(code(shieldc::candump))]
pub struct CandumpError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
    /// The log.
    #[source_code]
    pub src: Option<Arc<NamedSource<String>>>,
    /// Where.
    #[label("here")]
    pub span: Option<SourceSpan>,
}

fn hex_byte(s: &str) -> Option<u8> {
    u8::from_str_radix(s, 16).ok()
}

/// Parses `secs.frac` into microseconds (up to 6 fraction digits used).
fn parse_time(t: &str) -> Result<u64, String> {
    let (secs, frac) = t.split_once('.').unwrap_or((t, ""));
    if secs.is_empty()
        || !secs.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return Err(format!("`{t}` is not a time stamp"));
    }
    let secs: u64 = secs
        .parse()
        .map_err(|_| format!("time stamp `{t}` is too large"))?;
    let mut micros = 0u64;
    for i in 0..6 {
        micros = micros * 10 + frac.as_bytes().get(i).map_or(0, |b| (b - b'0') as u64);
    }
    secs.checked_mul(1_000_000)
        .and_then(|s| s.checked_add(micros))
        .ok_or_else(|| format!("time stamp `{t}` is too large"))
}

/// Parses one line (without its newline). Errors carry the byte offset
/// within the line of the offending part.
pub fn parse_line(line: &str) -> Result<LogEntry, (usize, String)> {
    let mut parts = line.split_ascii_whitespace();
    let (Some(time), Some(interface), Some(frame)) = (parts.next(), parts.next(), parts.next())
    else {
        return Err((0, "expected `(time) interface ID#DATA`".into()));
    };
    let at = |part: &str| part.as_ptr() as usize - line.as_ptr() as usize;
    let Some(t) = time.strip_prefix('(').and_then(|t| t.strip_suffix(')')) else {
        return Err((at(time), "the time stamp must be in parentheses".into()));
    };
    let time_us = parse_time(t).map_err(|m| (at(time), m))?;
    let Some((id, data)) = frame.split_once('#') else {
        return Err((at(frame), "expected ID#DATA".into()));
    };
    if data.starts_with('#') {
        return Err((at(frame), "CAN FD frames are not supported".into()));
    }
    let extended = match id.len() {
        3 => false,
        8 => true,
        _ => {
            return Err((
                at(frame),
                format!("identifier `{id}` must have 3 (standard) or 8 (extended) hex digits"),
            ))
        }
    };
    let idv = u32::from_str_radix(id, 16)
        .map_err(|_| (at(frame), format!("identifier `{id}` is not hex")))?;
    let frame_v = if let Some(len) = data.strip_prefix('R').or_else(|| data.strip_prefix('r')) {
        let len = if len.is_empty() {
            0
        } else {
            len.parse::<u8>().map_err(|_| {
                (
                    at(frame),
                    format!("remote frame length `{len}` is not a number"),
                )
            })?
        };
        Frame::remote(idv, extended, len)
    } else {
        let data = data.replace('.', "");
        if data.len() % 2 != 0 || data.len() > 16 {
            return Err((
                at(frame),
                "data must be 0 to 8 bytes of two hex digits".into(),
            ));
        }
        let bytes = (0..data.len() / 2)
            .map(|i| data.get(2 * i..2 * i + 2).and_then(hex_byte))
            .collect::<Option<Vec<u8>>>()
            .ok_or_else(|| (at(frame), "data is not hex".to_string()))?;
        Frame::new(idv, extended, &bytes)
    };
    let frame = frame_v.ok_or_else(|| (at(frame), format!("identifier {idv:#x} out of range")))?;
    if parts.next().is_some_and(|p| !p.starts_with(['#', ';'])) {
        return Err((0, "unexpected text after the frame".into()));
    }
    Ok(LogEntry {
        time_us,
        interface: interface.to_owned(),
        frame,
    })
}

/// Parses a whole log; `name` names it in diagnostics.
pub fn parse(name: &str, text: &str) -> Result<Vec<LogEntry>, CandumpError> {
    let mut out = Vec::new();
    let mut offset = 0;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let start = offset;
        offset += line.len();
        let line = line.trim_end_matches(['\n', '\r']);
        let trimmed = line.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') || trimmed.starts_with(';') {
            continue;
        }
        match parse_line(line) {
            // Time stamps may repeat but never go back: the gateway's
            // staleness rule measures message age against them, and a log
            // whose clock jumps back would replay old signals as fresh.
            Ok(e) if out.last().is_some_and(|p: &LogEntry| e.time_us < p.time_us) => {
                let prev = out.last().map_or(0, |p: &LogEntry| p.time_us);
                let col = line.len() - trimmed.len();
                return Err(CandumpError {
                    line: i + 1,
                    message: format!(
                        "time stamp goes back: {}.{:06} s after {}.{:06} s (a log's time stamps \
                         must not decrease)",
                        e.time_us / 1_000_000,
                        e.time_us % 1_000_000,
                        prev / 1_000_000,
                        prev % 1_000_000
                    ),
                    src: Some(Arc::new(NamedSource::new(name, text.to_owned()))),
                    span: Some((start + col, trimmed.find(')').map_or(1, |p| p + 1)).into()),
                });
            }
            Ok(e) => out.push(e),
            Err((col, message)) => {
                return Err(CandumpError {
                    line: i + 1,
                    message,
                    src: Some(Arc::new(NamedSource::new(name, text.to_owned()))),
                    span: Some((start + col, line.len().saturating_sub(col).max(1)).into()),
                })
            }
        }
    }
    Ok(out)
}

/// Formats one entry as a candump line (without newline).
pub fn format_entry(e: &LogEntry) -> String {
    let f = &e.frame;
    let mut s = format!(
        "({}.{:06}) {} ",
        e.time_us / 1_000_000,
        e.time_us % 1_000_000,
        e.interface
    );
    if f.is_extended() {
        let _ = write!(s, "{:08X}#", f.id());
    } else {
        let _ = write!(s, "{:03X}#", f.id());
    }
    if f.is_remote() {
        s.push('R');
        if !f.is_empty() {
            let _ = write!(s, "{}", f.len());
        }
    } else {
        for b in f.data() {
            let _ = write!(s, "{b:02X}");
        }
    }
    s
}

/// Formats a log, one line per entry, each ending in a newline.
pub fn format(entries: &[LogEntry]) -> String {
    entries.iter().map(|e| format_entry(e) + "\n").collect()
}
