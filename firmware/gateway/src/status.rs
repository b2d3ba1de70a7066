#![cfg_attr(feature = "mavlink", allow(dead_code))] // the status and health frames are CAN frames: the MAVLink build logs instead
//! The status CAN frame: what the gateway is doing, for a supervisor on the
//! bus (a dashboard, a data logger, the vehicle's diagnostic ECU).
//!
//! Standard identifier [`STATUS_ID`], 8 data bytes, little-endian:
//!
//! | byte | field |
//! |-----:|-------|
//! | 0 | verdict: 0 safe, 1 violated (outside the winning region), 2 out of model, 3 no shield (no usable table) |
//! | 1 | fault code ([`Fault`]), 0 = none |
//! | 2 | bits 0-3: slot A, bits 4-7: slot B ([`SlotState`]) |
//! | 3 | bits 0-1: active slot (0 none, 1 A, 2 B); bit 7: table signatures are checked |
//! | 4-5 | sequence number of the active slot, low 16 bits (0 without a table) |
//! | 6-7 | interventions so far (commands replaced), wrapping |
//!
//! It is sent once at boot before any other frame, after every command
//! frame whose verdict or fault differs from the last status sent, and
//! every [`STATUS_PERIOD_MS`] otherwise. `docs/firmware.md` has the same
//! table; the QEMU tests decode it.
//!
//! Each status frame is followed by a health frame, standard identifier
//! [`HEALTH_ID`], 8 data bytes, little-endian:
//!
//! | byte | field |
//! |-----:|-------|
//! | 0 | bus-off events of the controller bus (saturating at 255) |
//! | 1 | bus-off events of the vehicle bus (saturating at 255) |
//! | 2-3 | frames dropped: a transmit error, or a displaced frame that could not be queued again (saturating) |
//! | 4-5 | frames displaced from a transmit mailbox by a frame of higher priority and queued again (wrapping) |
//! | 6-7 | 0 (reserved) |
//!
//! Both go out on the controller bus.

use shield_boards::can::CanFrame;
use shield_core::binding::Frame;
use shield_core::Verdict;

/// Identifier of the status frame (standard id). Pick one that is free on
/// your bus; it must not be the id of a message of the binding.
pub const STATUS_ID: u32 = 0x6F5;
/// Identifier of the health frame (standard id), sent after each status
/// frame; like [`STATUS_ID`], it must be free on your bus.
pub const HEALTH_ID: u32 = 0x6F6;
/// The status frame goes out at least this often (milliseconds).
pub const STATUS_PERIOD_MS: u32 = 1000;

/// Why the gateway is not simply forwarding the controller's commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
#[repr(u8)]
pub enum Fault {
    /// Shielded, inside the winning region.
    None = 0,
    /// Neither slot holds a table (both erased).
    NoTable = 1,
    /// No slot holds a valid table, and at least one was corrupt (damaged
    /// slot header, torn or corrupted table).
    CorruptTable = 2,
    /// No slot holds a valid table, and at least one table was unsigned or
    /// its signature did not verify with the built-in public key.
    BadSignature = 3,
    /// The chosen table has no usable binding section.
    BadBinding = 4,
    /// An observed signal is stale or was never received: the shield is out
    /// of model and the table's fail-safe action goes out.
    StaleSignal = 5,
    /// The signals map to a valuation that is no state of the model (or a
    /// product state unreachable at compile time): out of model.
    UnknownState = 6,
    /// The state is outside the winning region (the model was violated, or a
    /// bad prefix was read): the table's fail-safe action goes out.
    OutsideWinningRegion = 7,
    /// The command frame itself could not be read (short, wrong checksum):
    /// the fail-safe action goes out.
    UnreadableCommand = 8,
    /// No slot holds an acceptable table, and at least one table's security
    /// version was below the highest one the gateway has accepted (a
    /// rollback, refused).
    RolledBack = 9,
    /// No slot holds an acceptable table, and at least one table was for
    /// another product (`SHIELD_PRODUCT_ID`).
    WrongProduct = 10,
}

/// What the boot found in a slot (a nibble of byte 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
#[repr(u8)]
pub enum SlotState {
    /// A valid (and, if required, correctly signed) table.
    Valid = 0,
    /// Erased.
    Empty = 1,
    /// A damaged slot header or a torn or corrupted table.
    Corrupt = 2,
    /// Unsigned, signed with a key the gateway does not have, or the
    /// signature does not verify.
    SignatureRejected = 3,
    /// A security version below the gateway's floor (a rollback).
    RolledBack = 4,
    /// A table for another product.
    WrongProduct = 5,
}

/// Byte 0 for a verdict of the shield.
pub fn verdict_code(v: Verdict) -> u8 {
    match v {
        Verdict::Safe => 0,
        Verdict::Violated => 1,
        _ => 2,
    }
}

/// Byte 0 when there is no shield.
pub const NO_SHIELD: u8 = 3;

/// The parts of the status that change only at boot.
#[derive(Debug, Clone, Copy)]
pub struct BootInfo {
    /// Slot A and slot B.
    pub slots: [SlotState; 2],
    /// 0 none, 1 A, 2 B.
    pub active: u8,
    /// Whether signatures are checked (built with public keys).
    pub signatures_checked: bool,
    /// Sequence number of the active slot (0: none).
    pub sequence: u32,
}

/// Decides when a status frame goes out and builds it.
pub struct Reporter {
    boot: BootInfo,
    /// The (verdict, fault) of the last status sent; `None` before the first.
    last: Option<(u8, Fault)>,
    /// When (ms) the last status went out.
    sent_at: u32,
}

impl Reporter {
    /// A reporter for what the boot found.
    pub fn new(boot: BootInfo) -> Self {
        Reporter {
            boot,
            last: None,
            sent_at: 0,
        }
    }

    /// The status frame for `verdict`, `fault` and `interventions` if one is
    /// due at `ms`: the first one, a change, or the period elapsed.
    pub fn due(
        &mut self,
        verdict: u8,
        fault: Fault,
        interventions: u32,
        ms: u32,
    ) -> Option<CanFrame> {
        let changed = self.last != Some((verdict, fault));
        let periodic = ms.wrapping_sub(self.sent_at) >= STATUS_PERIOD_MS;
        if !changed && !periodic {
            return None;
        }
        self.last = Some((verdict, fault));
        self.sent_at = ms;
        self.frame(verdict, fault, interventions)
    }

    /// The status frame (see the module documentation for the layout);
    /// `None` cannot happen (a standard id and 8 bytes always make a frame)
    /// but is passed on rather than panicking.
    pub fn frame(&self, verdict: u8, fault: Fault, interventions: u32) -> Option<CanFrame> {
        let b = &self.boot;
        let seq = (b.sequence as u16).to_le_bytes();
        let iv = (interventions as u16).to_le_bytes();
        let data = [
            verdict,
            fault as u8,
            (b.slots[0] as u8) | (b.slots[1] as u8) << 4,
            (b.active & 3) | (b.signatures_checked as u8) << 7,
            seq[0],
            seq[1],
            iv[0],
            iv[1],
        ];
        Frame::new(STATUS_ID, false, &data).map(CanFrame)
    }
}

/// The counters of the health frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct Health {
    /// Bus-off events of the controller bus and of the vehicle bus.
    pub bus_off: [u32; 2],
    /// Frames dropped (transmit errors, displaced frames that did not fit
    /// into their queue again).
    pub dropped: u32,
    /// Frames displaced from a mailbox and queued again.
    pub requeued: u32,
}

impl Health {
    /// The health frame (layout in the module documentation); `None`
    /// cannot happen but is passed on rather than panicking.
    pub fn frame(&self) -> Option<CanFrame> {
        let sat8 = |v: u32| v.min(255) as u8;
        let dropped = (self.dropped.min(u16::MAX as u32) as u16).to_le_bytes();
        let requeued = (self.requeued as u16).to_le_bytes();
        let data = [
            sat8(self.bus_off[0]),
            sat8(self.bus_off[1]),
            dropped[0],
            dropped[1],
            requeued[0],
            requeued[1],
            0,
            0,
        ];
        Frame::new(HEALTH_ID, false, &data).map(CanFrame)
    }
}
