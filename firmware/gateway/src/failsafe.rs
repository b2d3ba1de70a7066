//! The fail-safe of last resort: what the gateway does without a usable
//! table.
//!
//! With a valid table, the fail-safe command comes from the table (its
//! fail-safe action, re-encoded by the binding). Without one — no table
//! flashed, a corrupted table, or a table without a valid binding — the
//! gateway cannot know the vehicle from the table, so this module holds the
//! one vehicle fact the firmware is built with: which frame carries the
//! actuator command, and the command that is safe to send instead. Every
//! such frame is replaced by the fail-safe command; every other frame is
//! forwarded unchanged, so the bus keeps working.
//!
//! The constants describe the bundled example binding (Toyota ACC_CONTROL,
//! id 835, `ACCEL_CMD` at `7|16@0-` in mm/s², Toyota checksum in byte 7):
//! brake at -1.5 m/s². Change them together with the vehicle binding.

use shield_boards::can::CanFrame;
use shield_core::binding::{ByteOrder, ChecksumKind, ChecksumSpec, Frame, Layout};

/// Identifier of the command frame (standard id).
pub const COMMAND_ID: u32 = 835;
/// Data length of the command frame.
const COMMAND_LEN: u8 = 8;
/// Where the command value is stored.
const COMMAND_LAYOUT: Layout = Layout {
    start: 7,
    len: 16,
    order: ByteOrder::Motorola,
    signed: true,
};
/// The fail-safe command value (raw): -1500 mm/s², i.e. brake.
const FAIL_SAFE_RAW: i64 = -1500;
/// The command frame's checksum.
const COMMAND_CHECKSUM: Option<ChecksumSpec> = Some(ChecksumSpec {
    layout: Layout {
        start: 63,
        len: 8,
        order: ByteOrder::Motorola,
        signed: false,
    },
    kind: ChecksumKind::Toyota,
    init: 0,
});

/// The gateway without a table: command frames replaced by the fail-safe
/// command, everything else forwarded.
pub struct FailSafe {
    /// `None` only if the constants did not make a frame; command frames
    /// are then dropped rather than forwarded.
    command: Option<CanFrame>,
    /// Command frames replaced so far.
    pub replaced: u32,
}

impl FailSafe {
    /// Builds the fail-safe command frame from the constants above.
    pub fn new() -> Self {
        let mut data = [0u8; 8];
        COMMAND_LAYOUT.insert(&mut data, FAIL_SAFE_RAW as u64);
        if let Some(cs) = COMMAND_CHECKSUM {
            cs.apply(COMMAND_ID, &mut data, COMMAND_LEN);
        }
        let command = Frame::new(COMMAND_ID, false, &data[..COMMAND_LEN as usize]).map(CanFrame);
        FailSafe {
            command,
            replaced: 0,
        }
    }

    /// The frame to send for a received `frame` (`None`: drop it).
    pub fn process(&mut self, frame: &CanFrame) -> Option<CanFrame> {
        let f = frame.inner();
        if f.id() == COMMAND_ID && !f.is_extended() {
            self.replaced = self.replaced.wrapping_add(1);
            self.command
        } else {
            Some(*frame)
        }
    }
}
