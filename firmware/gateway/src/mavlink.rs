//! The MAVLink 2 gateway mode (feature `mavlink`): the shield inline on
//! the serial link between a companion computer (the controller: the
//! policy sending setpoints) and an autopilot (the vehicle: telemetry).
//!
//! * Two raw byte UARTs, no framing of their own: the controller link
//!   (MPS2: UART0; STM32F407: USART2) and the vehicle link (MPS2: UART2;
//!   STM32F407: USART3), through the `embedded-hal-nb` serial traits.
//! * Every byte read from one link goes through
//!   `shield_core::binding::MavlinkLink::push` ([`decide`]); whatever the
//!   link sends (a frame byte for byte, a rewritten setpoint with a new
//!   CRC) is queued for the other link's transmitter, in order. What the
//!   link drops (bad CRC, a signed setpoint that would need a rewrite, a
//!   message the binding blocks from the companion) is logged.
//! * Stale telemetry, an unknown state or a state outside the winning
//!   region is the link's business: the table's fail-safe action is
//!   written into the setpoint.
//! * Without a usable table (none, a bad signature, a table whose binding
//!   is not MAVLink: `serves` in `main.rs`) the fail-safe of last resort
//!   is: **nothing from the companion computer is forwarded** (no setpoint
//!   or command reaches the autopilot, which falls back to its own
//!   offboard-loss behaviour), and **every byte from the autopilot passes
//!   unchanged** (telemetry, so the companion computer still sees the
//!   vehicle). The fault is logged at boot. The board's fail-safe record
//!   (which names CAN frames) is not used.
//! * Status and health go to the defmt log only: the gateway sends no
//!   MAVLink frame of its own (so the host's `MavlinkLink` predicts every
//!   byte on both links). Logged: the mode at boot, every intervention and
//!   fault change (`intervened: ...`, `stale signal: ...`, as on CAN),
//!   dropped frames, and at the end of a QEMU session the gateway's and
//!   the link's counters.
//! * Transmission never waits: each link has a [`TX_QUEUE`]-byte queue,
//!   and a received byte is handled only while the queue it feeds has room
//!   for [`ROOM`] bytes (otherwise it waits in the UART). Bytes that still
//!   find no room (a pathological burst of frames found again in the bytes
//!   of a rejected one) are counted and logged, never silently lost.
//! * Watchdog and boot as in the CAN build. On QEMU the session ends on
//!   the tests' command on UART1 (`shield_boards::mps2::SessionEnd`): once
//!   the named byte counts have been read from both links and both queues
//!   are empty.

use defmt::{error, info, warn};
use embedded_hal_nb::serial::{Error as _, ErrorKind, Read, Write};
use heapless::Deque;
use shield_core::binding::{Event, Gateway, MavlinkEvent, MavlinkLink, Side};
use shield_core::mavlink::MAX_FRAME;
use shield_core::Table;

use crate::status::{self, Fault};
use crate::{
    board, note_command, show_interventions, Mode, Status, CONTROLLER, VEHICLE, WATCHDOG_MS,
};

/// Bytes queued for each link's transmitter.
pub const TX_QUEUE: usize = 1024;
/// A received byte is handled only while the other link's queue has room
/// for this many bytes: two of the longest MAVLink frame (one byte
/// completes at most the frame it ends, and rarely a second one found
/// again in the bytes of a rejected frame).
pub const ROOM: usize = 2 * MAX_FRAME;
/// Bytes taken from one link per turn of the service loop before the
/// other link's turn.
const BURST: usize = 64;

/// Logs the RAM of the MAVLink mode's parts at boot.
pub fn log_sizes() {
    info!(
        "RAM: Table {=usize} B, Gateway {=usize} B, MavlinkLink {=usize} B, queues 2 x {=usize} B",
        core::mem::size_of::<Table>(),
        core::mem::size_of::<Gateway>(),
        core::mem::size_of::<MavlinkLink>(),
        core::mem::size_of::<Deque<u8, TX_QUEUE>>()
    );
}

/// The service loop's counters (the end-of-session log).
#[derive(Default)]
struct Counters {
    /// Bytes read per link `[controller, vehicle]`.
    read: [u32; 2],
    /// Bytes sent per link.
    sent: [u32; 2],
    /// Bytes the link emitted that found no room in a queue.
    overflow: u32,
    /// Receive errors (overruns, framing errors) per link.
    rx_errors: [u32; 2],
    /// Bytes the transmitter refused with an error (dropped).
    tx_errors: u32,
}

/// Receives, decides and transmits forever (QEMU: until the session-end
/// command). See the module documentation.
#[inline(never)]
pub fn serve(parts: &mut board::Parts, mode: &mut Mode<'_, '_>) -> ! {
    let mut link = MavlinkLink::new();
    let mut tx: [Deque<u8, TX_QUEUE>; 2] = [Deque::new(), Deque::new()];
    let mut counters = Counters::default();
    let (verdict, fault) = match mode {
        Mode::Mavlink(gw) => (status::verdict_code(gw.shield().verdict()), Fault::None),
        Mode::FailSafe(_, fault) => {
            error!(
                "MAVLink fail-safe of last resort ({}): nothing from the companion computer \
                 is forwarded, the autopilot's bytes pass unchanged",
                *fault
            );
            (status::NO_SHIELD, *fault)
        }
    };
    let mut status = Status {
        lit_until: None,
        verdict,
        fault,
        replaced: 0,
    };
    let mut uptime_us: u64 = 0;
    let mut last_ms = parts.clock.now_ms();
    parts.watchdog.start(WATCHDOG_MS);
    loop {
        parts.watchdog.feed();
        let ms = parts.clock.now_ms();
        uptime_us += ms.wrapping_sub(last_ms) as u64 * 1000;
        last_ms = ms;

        // 1. Receive and decide, each link in turn.
        let [to_vehicle, to_controller] = &mut tx;
        let mut turn = Turn {
            mode: &mut *mode,
            link: &mut link,
            uptime_us,
            ms,
            status: &mut status,
            counters: &mut counters,
        };
        turn.receive(&mut parts.controller, CONTROLLER, to_vehicle);
        turn.receive(&mut parts.vehicle, VEHICLE, to_controller);

        // 2. Transmit what the UARTs take.
        transmit(&mut parts.vehicle, &mut tx[0], &mut counters, VEHICLE);
        transmit(&mut parts.controller, &mut tx[1], &mut counters, CONTROLLER);

        // 3. The intervention indicator.
        show_interventions(&mut parts.led, &mut status, ms);

        // 4. QEMU: the session ends once everything announced was handled.
        if let Some(total) = board::session_end(parts) {
            if counters.read == total && tx.iter().all(|q| q.is_empty()) {
                end(mode, &link, &counters);
            }
        }
    }
}

/// One turn of the service loop's receive step.
struct Turn<'m, 'g, 't, 'a> {
    mode: &'m mut Mode<'t, 'a>,
    link: &'g mut MavlinkLink,
    uptime_us: u64,
    ms: u32,
    status: &'m mut Status,
    counters: &'m mut Counters,
}

impl Turn<'_, '_, '_, '_> {
    /// Takes up to [`BURST`] bytes from `port` (link `from`) while the
    /// queue `tx` of the other link has [`ROOM`].
    fn receive<P: Read<u8>>(&mut self, port: &mut P, from: usize, tx: &mut Deque<u8, TX_QUEUE>) {
        for _ in 0..BURST {
            if TX_QUEUE - tx.len() < ROOM {
                return;
            }
            let byte = match port.read() {
                Ok(b) => b,
                Err(nb::Error::WouldBlock) => return,
                Err(nb::Error::Other(e)) => {
                    self.counters.rx_errors[from] = self.counters.rx_errors[from].wrapping_add(1);
                    warn!(
                        "receive error on the {=str} link: {=str}",
                        link_name(from),
                        error_name(e.kind())
                    );
                    continue;
                }
            };
            self.counters.read[from] = self.counters.read[from].wrapping_add(1);
            match &mut *self.mode {
                Mode::Mavlink(gw) => {
                    let overflow = decide(
                        gw,
                        self.link,
                        from,
                        byte,
                        self.uptime_us,
                        self.ms,
                        self.status,
                        tx,
                    );
                    if overflow != 0 {
                        self.counters.overflow = self.counters.overflow.wrapping_add(overflow);
                        warn!(
                            "{=u32} bytes for the {=str} link found no room: dropped",
                            overflow,
                            link_name(1 - from)
                        );
                    }
                }
                Mode::FailSafe(..) if from == VEHICLE => {
                    // Telemetry passes (the queue has room: checked above).
                    let _ = tx.push_back(byte);
                }
                Mode::FailSafe(fs, _) => {
                    // Nothing from the companion computer is forwarded.
                    fs.blocked = fs.blocked.wrapping_add(1);
                }
            }
        }
    }
}

/// One received byte through the MAVLink link: what the link sends goes
/// into `tx` (the other link's queue, which has [`ROOM`]); a command
/// decision updates the status like a CAN command frame; drops are
/// logged. Returns the bytes that found no room (0 in practice). This is
/// the MAVLink gateway's per-byte path, measured as the per-frame path on
/// the byte that completes a frame.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn decide(
    gw: &mut Gateway<'_, '_>,
    link: &mut MavlinkLink,
    from: usize,
    byte: u8,
    uptime_us: u64,
    ms: u32,
    status: &mut Status,
    tx: &mut Deque<u8, TX_QUEUE>,
) -> u32 {
    let side = if from == CONTROLLER {
        Side::Controller
    } else {
        Side::Vehicle
    };
    let k = gw.shield().table().num_actions();
    let mut command = None;
    let mut overflow = 0u32;
    link.push(
        gw,
        side,
        core::slice::from_ref(&byte),
        uptime_us,
        |_, bytes| {
            if TX_QUEUE - tx.len() < bytes.len() {
                overflow = overflow.wrapping_add(bytes.len() as u32);
            } else {
                for &b in bytes {
                    let _ = tx.push_back(b);
                }
            }
        },
        |e| match e {
            MavlinkEvent::Message {
                event: Event::Command(c),
                ..
            } => command = Some(c),
            MavlinkEvent::SignedDropped {
                message_id,
                event: Event::Command(c),
                ..
            } => {
                warn!(
                    "signed command frame (message {=u32}) must be rewritten: dropped",
                    message_id
                );
                command = Some(c);
            }
            MavlinkEvent::Blocked { message_id } => {
                warn!(
                    "blocked message {=u32} from the companion computer: dropped",
                    message_id
                )
            }
            MavlinkEvent::BadCrc { message_id, .. } => {
                warn!(
                    "MAVLink frame with a bad CRC (message {=u32}): dropped",
                    message_id
                )
            }
            MavlinkEvent::UnsupportedFlags { incompat_flags, .. } => warn!(
                "MAVLink frame with incompat flags {=u8:#x}: dropped",
                incompat_flags
            ),
            _ => {}
        },
    );
    if let Some(c) = command {
        note_command(&c, k, ms, status);
    }
    overflow
}

/// Hands the bytes of `tx` to `port` while it takes them.
fn transmit<P: Write<u8>>(
    port: &mut P,
    tx: &mut Deque<u8, TX_QUEUE>,
    counters: &mut Counters,
    to: usize,
) {
    while let Some(&b) = tx.front() {
        match port.write(b) {
            Ok(()) => {
                tx.pop_front();
                counters.sent[to] = counters.sent[to].wrapping_add(1);
            }
            Err(nb::Error::WouldBlock) => break,
            Err(nb::Error::Other(e)) => {
                tx.pop_front();
                counters.tx_errors = counters.tx_errors.wrapping_add(1);
                warn!(
                    "transmit error on the {=str} link, byte dropped: {=str}",
                    link_name(to),
                    error_name(e.kind())
                );
            }
        }
    }
}

/// The end of a QEMU session: the counters, the stack, exit.
fn end(mode: &Mode<'_, '_>, link: &MavlinkLink, c: &Counters) -> ! {
    info!(
        "stack high-water in service {=u32} B",
        shield_boards::stack::high_water()
    );
    info!(
        "bytes read {=u32}/{=u32}, sent {=u32}/{=u32} (controller/vehicle link); \
         receive errors {=u32}/{=u32}, transmit errors {=u32}, no room {=u32}",
        c.read[0],
        c.read[1],
        c.sent[0],
        c.sent[1],
        c.rx_errors[0],
        c.rx_errors[1],
        c.tx_errors,
        c.overflow
    );
    match mode {
        Mode::Mavlink(gw) => info!("channel closed: {}, link {}", gw.stats(), link.stats()),
        Mode::FailSafe(fs, _) => info!(
            "channel closed: {=u32} bytes from the companion computer dropped (no table)",
            fs.blocked
        ),
    }
    board::end_session()
}

/// A link's name for the log.
fn link_name(link: usize) -> &'static str {
    if link == CONTROLLER {
        "controller"
    } else {
        "vehicle"
    }
}

/// A serial error's kind, for the log (without `core::fmt`).
fn error_name(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::Overrun => "overrun",
        ErrorKind::FrameFormat => "framing error",
        ErrorKind::Parity => "parity error",
        ErrorKind::Noise => "noise",
        _ => "other",
    }
}
