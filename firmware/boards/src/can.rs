//! CAN frames as `embedded-can` sees them.
//!
//! The gateway logic (`shield_core::binding::Gateway`) works on
//! `shield_core::binding::Frame`; [`CanFrame`] wraps it and implements
//! [`embedded_can::Frame`], the frame type every CAN port of the firmware
//! (SLCAN over a UART, bxCAN) speaks.

use embedded_can::{ExtendedId, Id, StandardId};
use shield_core::binding::Frame;

/// A classic CAN frame (standard or extended id, data or remote, up to 8 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame(pub Frame);

impl CanFrame {
    /// The frame the gateway logic works on.
    pub fn inner(&self) -> &Frame {
        &self.0
    }
}

impl From<Frame> for CanFrame {
    fn from(f: Frame) -> Self {
        CanFrame(f)
    }
}

fn raw_id(id: Id) -> (u32, bool) {
    match id {
        Id::Standard(s) => (s.as_raw() as u32, false),
        Id::Extended(e) => (e.as_raw(), true),
    }
}

impl embedded_can::Frame for CanFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        let (raw, ext) = raw_id(id.into());
        Frame::new(raw, ext, data).map(CanFrame)
    }

    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        let (raw, ext) = raw_id(id.into());
        let len = u8::try_from(dlc).ok()?;
        Frame::remote(raw, ext, len).map(CanFrame)
    }

    fn is_extended(&self) -> bool {
        self.0.is_extended()
    }

    fn is_remote_frame(&self) -> bool {
        self.0.is_remote()
    }

    fn id(&self) -> Id {
        // `Frame` keeps ids within 11 or 29 bits, so both constructors
        // succeed; the fallbacks only exist to avoid a panic path.
        if self.0.is_extended() {
            Id::Extended(ExtendedId::new(self.0.id()).unwrap_or(ExtendedId::ZERO))
        } else {
            Id::Standard(StandardId::new(self.0.id() as u16).unwrap_or(StandardId::ZERO))
        }
    }

    fn dlc(&self) -> usize {
        self.0.len() as usize
    }

    fn data(&self) -> &[u8] {
        self.0.data()
    }
}

/// What a CAN port reports about its controller's health (the gateway's
/// health frame).
pub trait BusHealth {
    /// How often the controller has gone bus-off since boot. Polled by the
    /// service loop, which counts a bus-off it sees (the controller
    /// recovers by itself: bxCAN's automatic bus-off management). Ports
    /// without error confinement (SLCAN) always say 0.
    fn bus_off_count(&mut self) -> u32;
}
