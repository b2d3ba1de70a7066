//! The fail-safe of last resort: what the gateway does without a usable
//! table.
//!
//! With a valid table, the fail-safe command comes from the table (its
//! fail-safe action, written by the binding). Without one — no table
//! flashed, a corrupted or badly signed table, a table without a valid
//! binding — the firmware knows nothing of the vehicle, so it takes the
//! vehicle facts from the **fail-safe record** (`shield_core::failsafe`) in
//! the board's `FAILSAFE` flash region, written once per vehicle by
//! `shieldc fail-safe-record` and never touched by table updates: which
//! frames carry the shielded commands, and the exact bytes (checksum and
//! counter included) to send in their place. The firmware itself holds no
//! vehicle fact.
//!
//! * A valid record (structure, CRC, and — when the firmware is built with
//!   `SHIELD_PUBLIC_KEY` — a signature by one of the built-in keys, and the
//!   product id of `SHIELD_PRODUCT_ID`): every frame the record names is
//!   replaced by the record's frame; every other frame is forwarded
//!   unchanged, so the rest of the vehicle keeps working.
//! * No valid record either: the gateway cannot tell a command from any
//!   other frame, so it forwards **nothing**: the actuators see no command
//!   and fall back to their own timeout behaviour, instead of receiving an
//!   unshielded command. (`docs/firmware.md`, "Fail-safe semantics".)

use defmt::info;
#[cfg(not(feature = "mavlink"))]
use defmt::{error, warn};
#[cfg(not(feature = "mavlink"))]
use shield_boards::can::CanFrame;
use shield_core::failsafe::{FailSafeError, FailSafeRecord, Replacer};

use crate::boot::{PRODUCT_ID, PUBLIC_KEYS};

/// The gateway without a table.
pub struct FailSafe {
    /// The replacer over the checked record, or why there is none (then
    /// nothing is forwarded). Unused by the MAVLink build, whose fail-safe
    /// of last resort needs no record (`mavlink.rs`).
    #[cfg_attr(feature = "mavlink", allow(dead_code))]
    record: Result<Replacer<'static>, FailSafeError>,
    /// Command frames replaced so far (the MAVLink build replaces none).
    #[cfg_attr(feature = "mavlink", allow(dead_code))]
    pub replaced: u32,
    /// Frames dropped because there is no valid record (the MAVLink build:
    /// bytes from the companion computer dropped).
    pub blocked: u32,
}

impl FailSafe {
    /// The fail-safe over the record [`check_region`] gave at boot.
    pub fn new(record: Result<FailSafeRecord<'static>, FailSafeError>) -> Self {
        #[cfg(not(feature = "mavlink"))]
        if let Err(e) = &record {
            error!("no valid fail-safe record ({}): no frame is forwarded", e);
        }
        FailSafe {
            record: record.map(Replacer::new),
            replaced: 0,
            blocked: 0,
        }
    }

    /// The frame to send for a received `frame` (`None`: drop it).
    #[cfg(not(feature = "mavlink"))]
    pub fn process(&mut self, frame: &CanFrame) -> Option<CanFrame> {
        let Ok(replacer) = &mut self.record else {
            self.blocked = self.blocked.wrapping_add(1);
            return None;
        };
        let out = replacer.process(frame.inner()).map(CanFrame);
        self.replaced = replacer.replaced();
        out
    }
}

/// Reads and checks the board's fail-safe record (at boot, every time, so
/// that the log says whether the vehicle has one), logging the outcome.
#[inline(never)]
pub fn check_region() -> Result<FailSafeRecord<'static>, FailSafeError> {
    let record = check(shield_boards::regions::failsafe_record());
    match &record {
        Ok(r) => info!(
            "fail-safe record: {=usize} frame(s){=str}",
            r.num_frames(),
            if r.is_signed() {
                ", signature verified"
            } else {
                ""
            }
        ),
        #[cfg(not(feature = "mavlink"))]
        Err(e) => warn!(
            "no valid fail-safe record ({}): without a valid table no frame is forwarded",
            e
        ),
        // The record names CAN frames: the MAVLink gateway's fail-safe of
        // last resort does not use it (`mavlink.rs`).
        #[cfg(feature = "mavlink")]
        Err(e) => info!(
            "no fail-safe record ({}): not used by the MAVLink gateway",
            e
        ),
    }
    record
}

/// Parses the record and checks its signature (with built-in keys) and
/// product id.
fn check(region: &'static [u8]) -> Result<FailSafeRecord<'static>, FailSafeError> {
    let record = FailSafeRecord::parse(region)?;
    if !PUBLIC_KEYS.is_empty() {
        record.verify_signature_by_id(PUBLIC_KEYS)?;
    }
    if let Some(product) = PRODUCT_ID {
        record.check_product(product)?;
    }
    Ok(record)
}
