//! The MAVLink gateway: a [`Gateway`] between two serial links, the
//! controller's (a companion computer running the policy) and the
//! vehicle's (the autopilot).
//!
//! Every byte received on one side goes through that side's
//! [`Parser`](crate::mavlink::Parser); every frame that comes out is one
//! message for the gateway ([`Gateway::process_message`]) and what the
//! gateway says goes out on the *other* side:
//!
//! * a frame with a good CRC is sent on byte for byte (unknown to the
//!   binding: when it passes unknown messages), or rewritten — the
//!   emitted action's setpoint written into the payload, the frame
//!   serialised again with its sender, sequence number and version and a
//!   new CRC ([`FrameBuf`](crate::mavlink::FrameBuf));
//! * a frame with a bad CRC or unknown incompat flags is dropped (it is
//!   line noise or a frame the shield cannot read);
//! * a frame of a message whose CRC_EXTRA the link does not know (so its
//!   CRC cannot be checked) is sent on byte for byte when the binding
//!   passes unknown messages, and dropped otherwise;
//! * a frame of a binding message whose payload is longer than the
//!   message's definition (another dialect's definition) is dropped and
//!   counted as rejected; one of another message is treated as unknown;
//! * a frame **from the controller** of a message the binding blocks
//!   (`block` in the binding file: the other messages that command the
//!   vehicle) is dropped, checked or not;
//! * a **signed** frame cannot be rewritten (its signature covers the
//!   bytes and the shield holds no key): a signed command the shield must
//!   replace is dropped ([`MavlinkEvent::SignedDropped`]); signed frames
//!   are read, but their signatures are not checked.
//!
//! Staleness is by message age: a field's timeout in the binding runs
//! from the last accepted frame of its message, as on CAN.
//!
//! Fixed capacity: two 280-byte parsers, a 255-byte payload and a
//! 280-byte transmit buffer (about 1.1 KiB); no allocation.

use super::gateway::{Event, Forward, Gateway};
use super::spec::MAX_MESSAGE_LEN;
use crate::mavlink::{FrameBuf, Messages, Parser, RxError, Version, MAX_FRAME};

/// The two sides of a gateway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Side {
    /// The controller: the companion computer (MAVLink), the autopilot's
    /// CAN bus (DroneCAN); commands come from here.
    Controller,
    /// The vehicle: the autopilot (MAVLink), the actuators' and sensors'
    /// bus (DroneCAN).
    Vehicle,
}

impl Side {
    /// The other side: where what comes from this side goes.
    pub fn other(self) -> Side {
        match self {
            Side::Controller => Side::Vehicle,
            Side::Vehicle => Side::Controller,
        }
    }

    fn index(self) -> usize {
        match self {
            Side::Controller => 0,
            Side::Vehicle => 1,
        }
    }
}

/// What the link did with one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum MavlinkEvent {
    /// A frame with a good CRC went through the gateway.
    Message {
        /// Where it came from.
        from: Side,
        /// Its message ID.
        message_id: u32,
        /// Its sequence number.
        sequence: u8,
        /// What the gateway did.
        event: Event,
        /// What was sent on.
        forward: Forward,
    },
    /// A signed command frame that the shield replaced: its signature
    /// cannot be renewed, so nothing was sent on.
    SignedDropped {
        /// Where it came from.
        from: Side,
        /// Its message ID.
        message_id: u32,
        /// The gateway's decision.
        event: Event,
    },
    /// A frame from the controller of a message the binding blocks
    /// (another message that commands the vehicle): dropped, whether or not
    /// its CRC could be checked.
    Blocked {
        /// Its message ID.
        message_id: u32,
    },
    /// A frame whose CRC does not match: dropped.
    BadCrc {
        /// Where it came from.
        from: Side,
        /// The message ID its (possibly corrupt) header names.
        message_id: u32,
    },
    /// A MAVLink 2 header with unknown incompat flags: dropped.
    UnsupportedFlags {
        /// Where it came from.
        from: Side,
        /// The flags.
        incompat_flags: u8,
    },
    /// A frame whose CRC could not be checked (no CRC_EXTRA for its
    /// message), or whose payload is longer than its definition.
    Unchecked {
        /// Where it came from.
        from: Side,
        /// Its message ID.
        message_id: u32,
        /// Whether it was sent on.
        forwarded: bool,
    },
}

/// Counters of the link's own refusals (the gateway counts the rest).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkStats {
    /// Frames dropped for a bad CRC.
    pub bad_crc: u32,
    /// Frames dropped for unknown incompat flags.
    pub unsupported: u32,
    /// Frames sent on or dropped without a CRC check.
    pub unchecked: u32,
    /// Signed command frames dropped because they had to be rewritten.
    pub signed_dropped: u32,
    /// Frames of blocked messages from the controller, dropped.
    pub blocked: u32,
}

/// A MAVLink gateway's link state: one parser per side and the buffers of
/// a rewrite (module documentation).
///
/// ```
/// # let (table_bytes, _) = shield_core::binding::example();
/// use shield_core::binding::{Gateway, MavlinkLink, Side};
/// use shield_core::Table;
/// let table = Table::from_bytes(&table_bytes).unwrap();
/// let mut gw = Gateway::new(&table).unwrap(); // a CAN binding: every frame is unknown
/// let mut link = MavlinkLink::new();
/// let heartbeat = [
///     0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 2, 3, 81, 4, 3, 0xE7, 0x1E,
/// ];
/// let mut sent = 0;
/// link.push(&mut gw, Side::Vehicle, &heartbeat, 0, |to, bytes| {
///     assert_eq!((to, bytes), (Side::Controller, &heartbeat[..]));
///     sent += 1;
/// }, |_| {});
/// assert_eq!(sent, 1); // the example binding passes unknown messages
/// ```
#[derive(Debug, Clone)]
pub struct MavlinkLink {
    parsers: [Parser<'static>; 2],
    payload: [u8; MAX_MESSAGE_LEN],
    tx: [u8; MAX_FRAME],
    stats: LinkStats,
}

impl Default for MavlinkLink {
    fn default() -> Self {
        Self::new()
    }
}

impl MavlinkLink {
    /// A link with empty parsers, checking the messages of
    /// [`crate::mavlink::common`] (the messages a MAVLink binding may name).
    pub const fn new() -> MavlinkLink {
        MavlinkLink {
            parsers: [Parser::new(Messages::COMMON), Parser::new(Messages::COMMON)],
            payload: [0; MAX_MESSAGE_LEN],
            tx: [0; MAX_FRAME],
            stats: LinkStats {
                bad_crc: 0,
                unsupported: 0,
                unchecked: 0,
                signed_dropped: 0,
                blocked: 0,
            },
        }
    }

    /// The link's own counters.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Takes `input`, bytes received from `from` at `now_us`, runs
    /// `gateway` on every frame they complete, and hands every frame to
    /// send on to `send` (with the side it goes to, always `from.other()`)
    /// and a report of every frame to `report`, in order.
    pub fn push(
        &mut self,
        gateway: &mut Gateway<'_, '_>,
        from: Side,
        mut input: &[u8],
        now_us: u64,
        mut send: impl FnMut(Side, &[u8]),
        mut report: impl FnMut(MavlinkEvent),
    ) {
        let to = from.other();
        let parser = &mut self.parsers[from.index()];
        while let Some(result) = parser.push(&mut input) {
            let mut reject = false;
            match result {
                Ok(frame) if gateway.blocks(frame.message_id(), from) => {
                    self.stats.blocked = self.stats.blocked.wrapping_add(1);
                    report(MavlinkEvent::Blocked {
                        message_id: frame.message_id(),
                    });
                }
                Ok(frame) => {
                    let message_id = frame.message_id();
                    let payload = frame.payload();
                    self.payload = [0; MAX_MESSAGE_LEN];
                    self.payload[..payload.len()].copy_from_slice(payload);
                    // MAVLink 2 trims trailing zeros: the payload is its
                    // full length of zero-extended bytes. A MAVLink 1
                    // payload is what was sent (the base fields).
                    let len = match (frame.version(), frame.info()) {
                        (Version::V2, Some(info)) => usize::from(info.len).max(payload.len()),
                        _ => payload.len(),
                    };
                    let out = gateway.process_message(message_id, &mut self.payload, len, now_us);
                    match out.forward {
                        Forward::Unchanged => send(to, frame.raw()),
                        Forward::Rewritten => {
                            let written = FrameBuf::from_frame(&frame).ok().and_then(|mut buf| {
                                let p = buf.payload_mut();
                                let n = p.len().min(MAX_MESSAGE_LEN);
                                p[..n].copy_from_slice(&self.payload[..n]);
                                buf.write(&mut self.tx).ok()
                            });
                            match written {
                                Some(n) => send(to, &self.tx[..n]),
                                None => {
                                    // Only a signed frame cannot be
                                    // rebuilt (its message is known).
                                    self.stats.signed_dropped =
                                        self.stats.signed_dropped.wrapping_add(1);
                                    report(MavlinkEvent::SignedDropped {
                                        from,
                                        message_id,
                                        event: out.event,
                                    });
                                    continue;
                                }
                            }
                        }
                        Forward::Dropped => {}
                    }
                    report(MavlinkEvent::Message {
                        from,
                        message_id,
                        sequence: frame.sequence(),
                        event: out.event,
                        forward: out.forward,
                    });
                }
                Err(RxError::BadCrc { message_id }) => {
                    self.stats.bad_crc = self.stats.bad_crc.wrapping_add(1);
                    report(MavlinkEvent::BadCrc { from, message_id });
                }
                Err(RxError::UnsupportedFlags { incompat_flags }) => {
                    self.stats.unsupported = self.stats.unsupported.wrapping_add(1);
                    report(MavlinkEvent::UnsupportedFlags {
                        from,
                        incompat_flags,
                    });
                }
                Err(RxError::UnknownMessage(frame)) | Err(RxError::WrongLength(frame))
                    if gateway.blocks(frame.message_id(), from) =>
                {
                    self.stats.blocked = self.stats.blocked.wrapping_add(1);
                    report(MavlinkEvent::Blocked {
                        message_id: frame.message_id(),
                    });
                    // Not sent on; its bytes are a frame, not noise.
                }
                Err(RxError::UnknownMessage(frame)) | Err(RxError::WrongLength(frame)) => {
                    self.stats.unchecked = self.stats.unchecked.wrapping_add(1);
                    let message_id = frame.message_id();
                    // A binding message with a payload of another length
                    // is not the message the binding was compiled for.
                    let forwarded = gateway.pass_unchecked(message_id);
                    if forwarded {
                        send(to, frame.raw());
                    } else {
                        reject = true;
                    }
                    report(MavlinkEvent::Unchecked {
                        from,
                        message_id,
                        forwarded,
                    });
                }
            }
            if reject {
                // The bytes may hide real frames: rescan them.
                parser.reject();
            }
        }
    }
}
