//! The DroneCAN gateway: a [`Gateway`] between two CAN buses, the
//! controller's (the autopilot sending `esc.RawCommand`) and the
//! vehicle's (ESCs, servos and sensors).
//!
//! Every frame received on one side goes on to the other, as on a CAN
//! binding, with these rules:
//!
//! * message frames from the controller's bus of a data type the binding
//!   blocks (`block` in the binding file: other actuator commands, such as
//!   `uavcan.equipment.actuator.ArrayCommand`) are dropped;
//! * frames of data types the binding does not name, service frames,
//!   anonymous messages and standard-identifier frames are unknown: sent on
//!   unchanged when the binding passes unknown frames, dropped otherwise;
//! * frames of an **observed** data type are sent on as they come, and the
//!   transfer they complete (reassembled with its transfer CRC in a
//!   [`MAX_DRONECAN_PAYLOAD`]-byte buffer, [`Router`]) is one message for
//!   the gateway; a transfer that fails (wrong toggle, transfer ID, CRC,
//!   a missed start, overflow, or a gap of more than
//!   [`TRANSFER_TIMEOUT_US`](crate::dronecan::TRANSFER_TIMEOUT_US)) is not
//!   taken, and its fields age until they are stale;
//! * frames of the **command** data type are held until their transfer is
//!   complete (at most [`MAX_HELD_FRAMES`]): the transfer is one step of
//!   the model, and then either the held frames go out unchanged, or the
//!   rewritten transfer goes out split again into frames with the same
//!   identifier (priority, data type, source node) and transfer ID, or
//!   nothing goes out (a command shorter than its message). A command
//!   transfer that fails is dropped with its held frames: the actuators'
//!   own command timeout takes over, as for a dropped CAN command.
//!
//! One command transfer is held at a time: a frame of the command data
//! type from another source node while one is held is dropped (a vehicle
//! has one autopilot sending actuator commands).
//!
//! Fixed capacity: a router of [`MAX_MESSAGES`] data types and
//! [`STREAMS`] reassembly streams, [`MAX_HELD_FRAMES`] held frames; no
//! allocation.

use super::gateway::{Event, Forward, Gateway};
use super::mavlink_link::Side;
use super::spec::{MAX_DRONECAN_PAYLOAD, MAX_MESSAGES, MAX_MESSAGE_LEN};
use super::Frame;
use crate::dronecan::{split, CanId, Kind, Router, RxError, TailByte};

/// Reassembly streams: one per (data type, source node) in transfer at
/// the same time.
pub const STREAMS: usize = 6;

/// The most frames of one command transfer held back: a
/// [`MAX_DRONECAN_PAYLOAD`]-byte payload and its CRC, 7 bytes per frame.
pub const MAX_HELD_FRAMES: usize = (MAX_DRONECAN_PAYLOAD + 2).div_ceil(7);

/// What the link did with one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DroneCanEvent {
    /// The frame completed a transfer of a binding data type, which went
    /// through the gateway.
    Transfer {
        /// Where it came from.
        from: Side,
        /// The data type ID.
        data_type: u16,
        /// The source node.
        source: u8,
        /// What the gateway did.
        event: Event,
        /// What was sent on (for an observation: the frame itself).
        forward: Forward,
    },
    /// The frame continues a transfer of a binding data type: sent on
    /// (observation) or held (command).
    Partial {
        /// Where it came from.
        from: Side,
        /// The data type ID.
        data_type: u16,
        /// Held back (a command transfer).
        held: bool,
    },
    /// A frame of a binding data type that the reassembly refused; a
    /// command's held frames are dropped with it.
    Refused {
        /// Where it came from.
        from: Side,
        /// The data type ID.
        data_type: u16,
        /// Why.
        error: RxError,
        /// Whether it was sent on (observations are).
        forwarded: bool,
    },
    /// A frame from the controller's bus of a data type the binding
    /// blocks (another actuator command): dropped.
    Blocked {
        /// Where it came from.
        from: Side,
        /// The data type ID.
        data_type: u16,
    },
    /// A frame the binding does not know.
    Unknown {
        /// Where it came from.
        from: Side,
        /// Whether it was sent on.
        forwarded: bool,
    },
}

/// A DroneCAN gateway's link state: the reassembly router and the held
/// command frames (module documentation).
#[derive(Debug, Clone)]
pub struct DroneCanLink {
    router: Router<MAX_MESSAGES, STREAMS, MAX_DRONECAN_PAYLOAD>,
    /// The command data type and its signature (`None` for a binding of
    /// another transport).
    command: Option<(u16, u64)>,
    held: heapless::Vec<Frame, MAX_HELD_FRAMES>,
    /// The identifier of the held transfer's frames.
    held_id: u32,
    payload: [u8; MAX_MESSAGE_LEN],
}

impl DroneCanLink {
    /// A link for `gateway`'s binding: every message of a DroneCAN binding
    /// is subscribed to with its signature. (For a binding of another
    /// transport nothing is subscribed: every frame is unknown.)
    pub fn new(gateway: &Gateway<'_, '_>) -> DroneCanLink {
        let spec = gateway.binding();
        let mut router = Router::new();
        let mut command = None;
        if spec.transport == super::Transport::DroneCan {
            for (i, m) in spec.messages.iter().enumerate() {
                // Validated: keys are 16-bit data type IDs, at most
                // MAX_MESSAGES of them, so `subscribe` has room.
                let _ = router.subscribe(m.key as u16, m.signature);
                if i == spec.command.message as usize {
                    command = Some((m.key as u16, m.signature));
                }
            }
        }
        DroneCanLink {
            router,
            command,
            held: heapless::Vec::new(),
            held_id: 0,
            payload: [0; MAX_MESSAGE_LEN],
        }
    }

    /// Takes one frame received from `from` at `now_us`, runs `gateway` on
    /// the transfer it completes, hands every frame to send on to `send`
    /// (with the side it goes to, `from.other()`) and a report to `report`.
    pub fn push(
        &mut self,
        gateway: &mut Gateway<'_, '_>,
        from: Side,
        frame: &Frame,
        now_us: u64,
        mut send: impl FnMut(Side, &Frame),
        mut report: impl FnMut(DroneCanEvent),
    ) {
        let to = from.other();
        let id = CanId(frame.id());
        let data_type = match id.kind() {
            Kind::Message { data_type } if frame.is_extended() && !frame.is_remote() => {
                Some(data_type)
            }
            _ => None,
        };
        if let Some(d) = data_type {
            if gateway.blocks(u32::from(d), from) {
                report(DroneCanEvent::Blocked { from, data_type: d });
                return;
            }
        }
        let bound = data_type.filter(|&d| gateway.binding_has(u32::from(d)));
        let Some(data_type) = bound else {
            let forwarded = gateway.pass_unknown();
            if forwarded {
                send(to, frame);
            }
            report(DroneCanEvent::Unknown { from, forwarded });
            return;
        };
        let is_command = self.command.is_some_and(|(d, _)| d == data_type);
        if is_command && !self.held.is_empty() && self.held_id != frame.id() {
            // Another sender's command while one is held: not ours to mix.
            report(DroneCanEvent::Refused {
                from,
                data_type,
                error: RxError::NoStream,
                forwarded: false,
            });
            return;
        }
        let starts = frame.data().last().is_some_and(|&t| TailByte(t).start());
        if is_command && starts {
            // A start frame restarts the sender's transfer (the router
            // does the same with its reassembly).
            self.held.clear();
        }
        let routed = self.router.push(id, frame.data(), now_us);
        match routed {
            None => {
                // The transfer goes on.
                if is_command {
                    let held = self.held.push(*frame).is_ok();
                    self.held_id = frame.id();
                    if !held {
                        // Cannot happen: the reassembly refuses a transfer
                        // longer than the held frames first.
                        self.held.clear();
                    }
                } else {
                    send(to, frame);
                }
                report(DroneCanEvent::Partial {
                    from,
                    data_type,
                    held: is_command,
                });
            }
            Some(Err(error)) => {
                let forwarded = !is_command;
                if is_command {
                    self.held.clear();
                } else {
                    send(to, frame);
                }
                report(DroneCanEvent::Refused {
                    from,
                    data_type,
                    error,
                    forwarded,
                });
            }
            Some(Ok(transfer)) => {
                let n = transfer.payload.len().min(MAX_MESSAGE_LEN);
                self.payload = [0; MAX_MESSAGE_LEN];
                self.payload[..n].copy_from_slice(&transfer.payload[..n]);
                let (source, transfer_id) = (transfer.source, transfer.transfer_id);
                let out =
                    gateway.process_message(u32::from(data_type), &mut self.payload, n, now_us);
                if !is_command {
                    send(to, frame);
                } else {
                    match out.forward {
                        Forward::Unchanged => {
                            for f in self.held.iter() {
                                send(to, f);
                            }
                            send(to, frame);
                        }
                        Forward::Rewritten => {
                            let signature = self.command.map_or(0, |(_, s)| s);
                            let _ = split(&self.payload[..n], signature, transfer_id, |data| {
                                if let Some(f) = Frame::new(frame.id(), true, data) {
                                    send(to, &f);
                                }
                            });
                        }
                        Forward::Dropped => {}
                    }
                    self.held.clear();
                }
                report(DroneCanEvent::Transfer {
                    from,
                    data_type,
                    source,
                    event: out.event,
                    forward: if is_command {
                        out.forward
                    } else {
                        Forward::Unchanged
                    },
                });
            }
        }
    }
}
