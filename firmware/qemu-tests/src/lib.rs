//! On-target tests of shield-core under QEMU.
//!
//! `cargo xtask qemu` generates tables and *scripts* on the host with
//! `shield_core::writer` and runs the same shield-core code there to record
//! the expected result of every step. QEMU's `-device loader` places the
//! bare table at the start of the board's slot A region (`TABLE_A`) and the
//! script in `SCRIPT`; the
//! `shield-check` binary replays the script on the target and compares each
//! result. Output goes to the host through semihosting, as plain text lines
//! that the xtask parses.
//!
//! # Script format (little-endian)
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0 | 4 | magic `b"SCRP"` |
//! | 4 | 4 | number of records `n` |
//! | 8 | 12·n | records: `op: u8`, 3 bytes zero, `arg: u32`, `expect: u32` |
//!
//! See [`Op`] for what `arg` and `expect` mean per operation. The xtask's
//! `qemu::script` module writes this format; the two must agree.
#![no_std]

use shield_core::{Decision, Verdict};

/// The magic number of a script.
pub const SCRIPT_MAGIC: [u8; 4] = *b"SCRP";
/// Size of a script's header.
pub const SCRIPT_HEADER: usize = 8;
/// Size of one record.
pub const RECORD_LEN: usize = 12;

/// One step of a script.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `Shield::reset()`; `expect` unused.
    Reset,
    /// `Shield::observe(arg)`; `expect` = [`observe_code`] after the call.
    Observe,
    /// `Shield::filter(arg)`; `expect` = [`decision_code`] of the result.
    Filter,
    /// `Shield::allowed()`; `expect` = the mask bits.
    Allowed,
    /// `Shield::set_mode`: `arg` 0 = enforce, 1 = monitor only.
    SetMode,
    /// `Shield::allowed_at_least(arg as u16)`; `expect` = the mask bits.
    AllowedAtLeast,
    /// Appends `arg as i32` to the pending valuation ([`Valuation`]);
    /// `expect` unused.
    Value,
    /// `Shield::observe_valuation` on the pending values, then clears them;
    /// `arg` = how many values were pushed (a check of the script: another
    /// number is a mismatch). The slice may be shorter or longer than the
    /// table's variables. `expect` = [`observe_code`] after the call.
    ObserveValuation,
}

impl Op {
    /// The operation with code `code`.
    pub fn from_code(code: u8) -> Option<Op> {
        Some(match code {
            1 => Op::Reset,
            2 => Op::Observe,
            3 => Op::Filter,
            4 => Op::Allowed,
            5 => Op::SetMode,
            6 => Op::AllowedAtLeast,
            7 => Op::Value,
            8 => Op::ObserveValuation,
            _ => return None,
        })
    }
}

/// One record of a script.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record {
    /// The operation.
    pub op: Op,
    /// Its argument.
    pub arg: u32,
    /// The host's result.
    pub expect: u32,
}

/// A script: a borrowed, checked view of the `SCRIPT` region.
pub struct Script<'a> {
    records: &'a [u8],
}

/// Why a script region could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptError {
    /// No `SCRP` magic (nothing was loaded).
    BadMagic,
    /// The header counts more records than the region holds.
    Truncated,
}

impl<'a> Script<'a> {
    /// Checks the header of the script at the start of `region`.
    pub fn parse(region: &'a [u8]) -> Result<Self, ScriptError> {
        let (Some(magic), Some(n)) = (region.get(0..4), region.get(4..8)) else {
            return Err(ScriptError::Truncated);
        };
        if magic != SCRIPT_MAGIC {
            return Err(ScriptError::BadMagic);
        }
        let n = u32::from_le_bytes([n[0], n[1], n[2], n[3]]) as usize;
        let end = n
            .checked_mul(RECORD_LEN)
            .and_then(|len| len.checked_add(SCRIPT_HEADER))
            .ok_or(ScriptError::Truncated)?;
        let records = region
            .get(SCRIPT_HEADER..end)
            .ok_or(ScriptError::Truncated)?;
        Ok(Script { records })
    }

    /// The number of records.
    pub fn len(&self) -> usize {
        self.records.len() / RECORD_LEN
    }

    /// Whether the script has no records.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// The records in order; `Err(code)` for an unknown operation code.
    pub fn records(&self) -> impl Iterator<Item = Result<Record, u8>> + 'a {
        self.records.chunks_exact(RECORD_LEN).map(|r| {
            let word = |i: usize| u32::from_le_bytes([r[i], r[i + 1], r[i + 2], r[i + 3]]);
            let op = Op::from_code(r[0]).ok_or(r[0])?;
            Ok(Record {
                op,
                arg: word(4),
                expect: word(8),
            })
        })
    }
}

/// The values pushed by [`Op::Value`] records since the last
/// [`Op::ObserveValuation`].
pub struct Valuation {
    values: [i32; Valuation::CAPACITY],
    len: usize,
}

impl Valuation {
    /// The most values a script may push: one more than a table can have
    /// variables, so that a slice one too long can be passed.
    pub const CAPACITY: usize = shield_core::encoder::MAX_ENCODER_VARIABLES + 1;

    /// No values.
    pub const fn new() -> Self {
        Valuation {
            values: [0; Valuation::CAPACITY],
            len: 0,
        }
    }

    /// Appends `x`; `false` (and nothing stored) when full.
    pub fn push(&mut self, x: i32) -> bool {
        match self.values.get_mut(self.len) {
            Some(slot) => {
                *slot = x;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// The values pushed, when there are `n` of them (`None` otherwise),
    /// and clears them.
    pub fn take(&mut self, n: usize) -> Option<&[i32]> {
        let len = core::mem::take(&mut self.len);
        if len == n {
            self.values.get(..len)
        } else {
            None
        }
    }
}

impl Default for Valuation {
    fn default() -> Self {
        Self::new()
    }
}

/// The number of a verdict: Safe 0, Violated 1, OutOfModel 2.
pub fn verdict_code(v: Verdict) -> u32 {
    match v {
        Verdict::Safe => 0,
        Verdict::Violated => 1,
        _ => 2,
    }
}

/// What an `observe` step is checked against: verdict (bits 0-7), whether
/// a bad prefix was seen (bit 8) and the DFA state (bits 16-31).
pub fn observe_code(verdict: Verdict, bad_prefix: bool, dfa_state: u32) -> u32 {
    verdict_code(verdict) | (bad_prefix as u32) << 8 | dfa_state << 16
}

/// What a `filter` step is checked against: action (bits 0-7), intervened
/// (bit 8), verdict (bits 16-23).
pub fn decision_code(d: &Decision) -> u32 {
    d.action as u32 | (d.intervened as u32) << 8 | verdict_code(d.verdict()) << 16
}
