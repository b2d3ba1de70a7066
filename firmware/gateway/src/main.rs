//! The CAN shield gateway.
//!
//! It sits between a controller (an RL policy, an ECU) and the actuators:
//! every received frame goes through `shield_core::binding::Gateway`, which
//! keeps the latest observed signals, and on each command frame lets the
//! shield observe the abstract state and filter the proposed command; the
//! frame is forwarded unchanged or rewritten to the action the shield
//! allows. Everything vehicle-specific comes from the table in one of the
//! two flash slots (`TABLE_A`, `TABLE_B`: [`boot`] runs the valid one with
//! the highest sequence), so a new shield needs no firmware rebuild.
//!
//! * Frames are `embedded-can` frames; the board provides the CAN port
//!   (SLCAN over the UART on QEMU, bxCAN on the STM32F407).
//! * An `embedded-hal` 1.0 `OutputPin` lights while the shield intervenes
//!   (held [`INDICATOR_MS`] after the last intervention); the board's
//!   SysTick clock gives the time stamps for signal staleness, and its
//!   `DelayNs` paces the boot-fault blink.
//! * Received and outgoing frames wait in `heapless` queues; no heap.
//! * Logs are `defmt` (UART1 on QEMU, RTT on the board). Logging never
//!   waits for a reader: on the board `defmt-rtt` is built with its
//!   `disable-blocking-mode` feature, so a debug probe that switches the
//!   RTT channel to blocking mode and then detaches cannot stall the
//!   gateway: defmt-rtt 1.3 then writes its ring buffer without looking at
//!   the reader, so log bytes nobody read in time are overwritten (the
//!   oldest messages are lost, never waited for). The gateway never calls
//!   `defmt::flush`, the one call that still waits in blocking mode. On
//!   QEMU the UART drains at its baud rate whether anyone listens or not.
//! * Two buses: every frame received on the controller bus goes through the
//!   gateway and out on the vehicle bus, and the other way round ([`serve`]).
//! * An independent watchdog resets the gateway when the service loop
//!   stops for [`WATCHDOG_MS`] (IWDG on the STM32F407, the CMSDK APB
//!   watchdog on the MPS2 boards).
//! * Without a valid (and, when built with `SHIELD_PUBLIC_KEY`, correctly
//!   signed) table or binding, the command frames named by the vehicle's
//!   fail-safe record are replaced by the record's frames ([`failsafe`])
//!   and all other frames pass; without a valid record either, no frame is
//!   forwarded. A stale signal, an unknown state or a state outside
//!   the winning region sends the table's fail-safe action. Every fault is
//!   logged and reported in the status frame ([`status`]).
//! * Built with the `dronecan` feature, a table whose binding's transport
//!   is DroneCAN runs through `shield_core::binding::DroneCanLink`
//!   (transfers reassembled, command transfers held until complete, then
//!   sent on unchanged, re-split rewritten, or dropped). A table whose
//!   transport the build does not serve (DroneCAN without the feature,
//!   MAVLink on any CAN build) is refused like a missing binding: the
//!   fail-safe of last resort, with the fault logged.
//! * Built with the `mavlink` feature, the gateway is a MAVLink 2 gateway
//!   instead ([`mavlink`]): its two links are raw byte UARTs (companion
//!   computer and autopilot), every byte goes through
//!   `shield_core::binding::MavlinkLink`, and only MAVLink tables are
//!   served (CAN and DroneCAN tables are refused). Without a usable table
//!   nothing from the companion computer is forwarded and the autopilot's
//!   bytes pass unchanged. Status and health are reported in the defmt log
//!   only (no frames of the gateway's own on the links).
#![no_std]
#![no_main]

#[cfg(all(feature = "mavlink", feature = "dronecan"))]
compile_error!(
    "the `mavlink` and `dronecan` features exclude each other (UART links vs CAN ports)"
);

mod board;
mod boot;
mod failsafe;
#[cfg(feature = "mavlink")]
mod mavlink;
mod status;
#[cfg(feature = "table-in-ram")]
mod table_ram;

use cortex_m_rt::{entry, exception};
use defmt::{error, info, warn};
#[cfg(not(feature = "mavlink"))]
use embedded_can::nb::Can;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
#[cfg(not(feature = "mavlink"))]
use heapless::Deque;
#[cfg(not(feature = "mavlink"))]
use shield_boards::can::CanFrame;
#[cfg(not(feature = "mavlink"))]
use shield_core::binding::Event;
use shield_core::binding::{BindingError, CommandEvent, Gateway, Transport, NO_STATE};
#[cfg(feature = "dronecan")]
use shield_core::binding::{DroneCanEvent, DroneCanLink, Side, MAX_HELD_FRAMES};
use shield_core::{Table, Verdict};

use boot::Boot;
use failsafe::FailSafe;
#[cfg(not(feature = "mavlink"))]
use shield_boards::can::BusHealth;
use status::Fault;
#[cfg(not(feature = "mavlink"))]
use status::{Health, Reporter};

/// Frames buffered in each direction.
#[cfg(not(feature = "mavlink"))]
const QUEUE: usize = 16;
/// How long the intervention indicator stays lit after an intervention.
pub const INDICATOR_MS: u32 = 50;

/// What decides on command frames.
// The gateway variants are much larger than the fail-safe: a `Mode` is
// made once at boot and lives in `run`'s frame for good (there is no heap
// to box it in), so the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Mode<'t, 'a> {
    /// A valid table with a valid CAN binding.
    #[cfg(not(feature = "mavlink"))]
    Shielded(Gateway<'t, 'a>),
    /// A valid table with a valid DroneCAN binding (the link that
    /// reassembles its transfers lives in `serve`'s frame: a `Mode` is
    /// moved during the boot, and the link is about 1 KiB).
    #[cfg(feature = "dronecan")]
    DroneCan(Gateway<'t, 'a>),
    /// A valid table with a valid MAVLink binding (the link, about 1.1 KiB,
    /// lives in the frame of [`mavlink::serve`], like the DroneCAN link).
    #[cfg(feature = "mavlink")]
    Mavlink(Gateway<'t, 'a>),
    /// No usable table: the fail-safe of last resort, and why.
    FailSafe(FailSafe, Fault),
}

defmt::timestamp!("{=u32:ms}", shield_boards::millis());

/// SysTick drives the millisecond clock of boards without a free-running
/// counter (the STM32F407); unused on the MPS2 boards.
#[exception]
fn SysTick() {
    #[cfg(feature = "stm32f407")]
    shield_boards::clock::tick();
}

/// The MPS2 watchdog's interrupt: QEMU wires the CMSDK watchdog's
/// interrupt to the NMI and leaves its reset output unconnected, so the
/// first expiry (the service loop stopped feeding it for [`WATCHDOG_MS`])
/// resets the core here. A real MPS2 also resets through `RESEN` one
/// period later; the STM32F407's IWDG resets the chip by itself.
///
/// SAFETY (cortex-m-rt makes an NMI handler `unsafe fn`: it can preempt
/// any critical section): the handler touches no state the interrupted
/// code may hold. The defmt logger refuses re-entry (a log interrupted
/// here loses this message), and the handler never returns.
#[cfg(feature = "mps2")]
#[exception]
unsafe fn NonMaskableInt() {
    error!("watchdog expired: the service loop stalled, resetting");
    cortex_m::peripheral::SCB::sys_reset()
}

#[entry]
fn main() -> ! {
    shield_boards::stack::paint();
    let Some(core) = cortex_m::Peripherals::take() else {
        board::halt()
    };
    let mut parts = board::init(core);
    info!(
        "shield gateway {=str} on {=str}",
        env!("CARGO_PKG_VERSION"),
        shield_boards::BOARD
    );
    #[cfg(not(feature = "mavlink"))]
    info!(
        "RAM: Table {=usize} B, Gateway {=usize} B, queues 2 x {=usize} B",
        core::mem::size_of::<Table>(),
        core::mem::size_of::<Gateway>(),
        core::mem::size_of::<Deque<CanFrame, QUEUE>>()
    );
    #[cfg(feature = "mavlink")]
    mavlink::log_sizes();
    // Boot and service are separate, non-inlined functions so that the
    // temporaries of checking the slots (the Ed25519 verifier's frame) and
    // of decoding the binding are never on the stack together, nor with
    // the service loop (stack high-water: see the log).
    let boot = boot::boot();
    run(&mut parts, &boot)
}

/// Starts the gateway for what the boot found and serves forever. Its own
/// frame holds the gateway, so that this frame is not on the stack while
/// `boot` verifies signatures.
#[inline(never)]
fn run(parts: &mut board::Parts, boot: &Boot) -> ! {
    let mut mode = start(boot);
    #[cfg(not(feature = "mavlink"))]
    let mut reporter = Reporter::new(boot.info);
    // Boot (verifying, decoding the binding) and service have different
    // peaks: log the boot peak, then measure the service loop on its own.
    info!(
        "stack high-water at boot {=u32} B",
        shield_boards::stack::high_water()
    );
    shield_boards::stack::paint();
    if matches!(mode, Mode::FailSafe(..)) {
        // Three short blinks: visible on a bench without a debugger.
        for _ in 0..3 {
            indicate(&mut parts.led, true);
            parts.clock.delay_ms(20);
            indicate(&mut parts.led, false);
            parts.clock.delay_ms(20);
        }
    }
    #[cfg(not(feature = "mavlink"))]
    serve(parts, &mut mode, &mut reporter);
    #[cfg(feature = "mavlink")]
    mavlink::serve(parts, &mut mode);
}

/// The gateway for the table the boot chose, or the fail-safe of last
/// resort. The binding section is decoded straight into the gateway
/// (`Gateway::new`), so no second copy of it is on the stack.
#[inline(never)]
fn start(boot: &Boot) -> Mode<'_, 'static> {
    let Some((_, _, table)) = &boot.table else {
        error!(
            "no valid shield table ({}): fail-safe commands only",
            boot.fault
        );
        return Mode::FailSafe(FailSafe::new(boot.failsafe), boot.fault);
    };
    match make_gateway(table) {
        Ok(gw) => {
            let transport = gw.binding().transport;
            if !serves(transport) {
                error!(
                    "table's binding transport {} is not served by this build: fail-safe commands only",
                    transport
                );
                return Mode::FailSafe(FailSafe::new(boot.failsafe), Fault::BadBinding);
            }
            info!(
                "table loaded: {=u32} states, {=u32} actions, fingerprint {=u64:#x}",
                table.num_states(),
                table.num_actions(),
                table.header().fingerprint
            );
            #[cfg(feature = "dronecan")]
            if transport == Transport::DroneCan {
                info!("DroneCAN gateway mode");
                return Mode::DroneCan(gw);
            }
            // `serves`: the MAVLink build runs MAVLink tables only.
            #[cfg(feature = "mavlink")]
            let mode = {
                info!("MAVLink gateway mode");
                Mode::Mavlink(gw)
            };
            #[cfg(not(feature = "mavlink"))]
            let mode = Mode::Shielded(gw);
            mode
        }
        Err(e) => {
            error!(
                "table has no usable binding ({}): fail-safe commands only",
                e
            );
            Mode::FailSafe(FailSafe::new(boot.failsafe), Fault::BadBinding)
        }
    }
}

/// Whether this build runs tables whose binding has `transport`: CAN on
/// every CAN build, DroneCAN with the `dronecan` feature, MAVLink only on
/// the `mavlink` build (whose links are UARTs: it runs nothing else).
fn serves(transport: Transport) -> bool {
    match transport {
        Transport::Can => !cfg!(feature = "mavlink"),
        Transport::DroneCan => cfg!(feature = "dronecan"),
        Transport::Mavlink => cfg!(feature = "mavlink"),
    }
}

/// The most frames one received frame can make the gateway send: one on
/// CAN; on DroneCAN the held frames of a command transfer and the frame
/// that completes it.
#[cfg(not(feature = "mavlink"))]
fn max_emit(mode: &Mode<'_, '_>) -> usize {
    match mode {
        #[cfg(feature = "dronecan")]
        Mode::DroneCan(..) => MAX_HELD_FRAMES + 1,
        _ => 1,
    }
}

/// The gateway for `table`'s binding section (separate frame: see `main`).
#[inline(never)]
fn make_gateway<'t>(table: &'t Table<'static>) -> Result<Gateway<'t, 'static>, BindingError> {
    Gateway::new(table)
}

/// What the service loop remembers between frames for its logs and the
/// indicator.
struct Status {
    /// Until when (ms) the indicator stays lit.
    lit_until: Option<u32>,
    /// The verdict byte and fault of the last command frame, for the status
    /// frame.
    verdict: u8,
    /// See `verdict`.
    fault: Fault,
    /// Commands replaced so far (interventions, or fail-safe replacements
    /// without a table).
    replaced: u32,
    /// A status frame and its health frame that did not fit into the
    /// controller bus's outgoing queue yet (sent in this order).
    #[cfg(not(feature = "mavlink"))]
    pending: [Option<CanFrame>; 2],
    /// The health frame's counters.
    #[cfg(not(feature = "mavlink"))]
    health: Health,
}

/// The controller bus (index 0 of the queues) and the vehicle bus (1).
const CONTROLLER: usize = 0;
/// See [`CONTROLLER`].
const VEHICLE: usize = 1;

/// How long the service loop may go without feeding the watchdog before
/// the gateway resets (milliseconds). One turn of the loop takes
/// microseconds; the longest legitimate wait is a status frame's
/// transmission.
pub const WATCHDOG_MS: u32 = 1000;

#[cfg(not(feature = "mavlink"))]
/// Receives, decides and transmits forever (QEMU: until the host closes
/// both channels).
///
/// Every frame received on one bus goes through the gateway (or the
/// fail-safe without a table) and what comes out is sent on the other
/// bus: frames the binding does not shield cross unchanged in both
/// directions, shielded command frames cross rewritten (or dropped, as the
/// binding says). Status and health frames go out on the controller bus.
#[inline(never)]
fn serve(parts: &mut board::Parts, mode: &mut Mode<'_, '_>, reporter: &mut Reporter) -> ! {
    let mut rx: [Deque<CanFrame, QUEUE>; 2] = [Deque::new(), Deque::new()];
    let mut tx: [Deque<CanFrame, QUEUE>; 2] = [Deque::new(), Deque::new()];
    let mut closed = [false; 2];
    let (verdict, fault) = match mode {
        Mode::Shielded(gw) => (status::verdict_code(gw.shield().verdict()), Fault::None),
        #[cfg(feature = "dronecan")]
        Mode::DroneCan(gw) => (status::verdict_code(gw.shield().verdict()), Fault::None),
        Mode::FailSafe(_, fault) => (status::NO_SHIELD, *fault),
    };
    let room = max_emit(mode);
    #[cfg(feature = "dronecan")]
    let mut link = match mode {
        Mode::DroneCan(gw) => Some(DroneCanLink::new(gw)),
        _ => None,
    };
    let health = Health::default();
    let mut status = Status {
        lit_until: None,
        verdict,
        fault,
        replaced: 0,
        // The first status goes out before any other frame.
        pending: [
            reporter.due(verdict, fault, 0, parts.clock.now_ms()),
            health.frame(),
        ],
        health,
    };
    let mut uptime_us: u64 = 0;
    let mut last_ms = parts.clock.now_ms();
    parts.watchdog.start(WATCHDOG_MS);
    loop {
        parts.watchdog.feed();
        // 1. Receive while there is room.
        receive(
            &mut parts.controller,
            &mut rx[CONTROLLER],
            &mut closed[CONTROLLER],
        );
        receive(&mut parts.vehicle, &mut rx[VEHICLE], &mut closed[VEHICLE]);
        status.health.bus_off = [
            parts.controller.bus_off_count(),
            parts.vehicle.bus_off_count(),
        ];

        // 2. Decide, while the outgoing queues have room.
        let ms = parts.clock.now_ms();
        uptime_us += ms.wrapping_sub(last_ms) as u64 * 1000;
        last_ms = ms;
        // Status and health frames waiting for room go first; new ones are
        // due after a frame that changed the verdict or fault, or
        // periodically. The buses take turns, one frame each.
        loop {
            for slot in 0..2 {
                if let Some(s) = status.pending[slot] {
                    if tx[CONTROLLER].push_back(s).is_err() {
                        break;
                    }
                    status.pending[slot] = None;
                }
            }
            let mut progress = false;
            for from in [CONTROLLER, VEHICLE] {
                let to = 1 - from;
                if tx[to].capacity() - tx[to].len() < room {
                    continue;
                }
                if let Some(frame) = rx[from].pop_front() {
                    progress = true;
                    #[cfg(feature = "dronecan")]
                    if let (Mode::DroneCan(gw), Some(link)) = (&mut *mode, link.as_mut()) {
                        decide_dronecan(
                            gw,
                            link,
                            from,
                            &frame,
                            uptime_us,
                            ms,
                            &mut status,
                            &mut tx[to],
                        );
                        continue;
                    }
                    if let Some(f) = decide(mode, &frame, uptime_us, ms, &mut status) {
                        // Cannot fail: `tx[to]` had room.
                        if tx[to].push_back(f).is_err() {
                            status.health.dropped = status.health.dropped.wrapping_add(1);
                        }
                    }
                }
            }
            if status.pending == [None, None] {
                if let Some(s) = reporter.due(status.verdict, status.fault, status.replaced, ms) {
                    status.pending = [Some(s), status.health.frame()];
                    progress = true;
                }
            }
            if !progress {
                break;
            }
        }

        // 3. Transmit what the ports take.
        transmit(
            &mut parts.controller,
            &mut tx[CONTROLLER],
            &mut status.health,
        );
        transmit(&mut parts.vehicle, &mut tx[VEHICLE], &mut status.health);

        // 4. The intervention indicator.
        show_interventions(&mut parts.led, &mut status, ms);

        let drained = rx.iter().chain(tx.iter()).all(|q| q.is_empty());
        if closed == [true, true] && drained && status.pending == [None, None] {
            info!(
                "stack high-water in service {=u32} B",
                shield_boards::stack::high_water()
            );
            info!(
                "health: bus-off {=u32}/{=u32}, {=u32} frames dropped, {=u32} re-queued",
                status.health.bus_off[0],
                status.health.bus_off[1],
                status.health.dropped,
                status.health.requeued
            );
            match mode {
                Mode::Shielded(gw) => info!("channel closed: {}", gw.stats()),
                #[cfg(feature = "dronecan")]
                Mode::DroneCan(gw) => info!("channel closed: {}", gw.stats()),
                Mode::FailSafe(fs, _) => {
                    info!(
                        "channel closed: {=u32} commands replaced, {=u32} frames blocked (no table)",
                        fs.replaced,
                        fs.blocked
                    )
                }
            }
            board::end_session();
        }
    }
}

#[cfg(not(feature = "mavlink"))]
/// Moves what `port` has received into `rx` while there is room (`closed`:
/// the host closed this channel; QEMU only).
fn receive<P: Can<Frame = CanFrame, Error = board::PortError>>(
    port: &mut P,
    rx: &mut Deque<CanFrame, QUEUE>,
    closed: &mut bool,
) {
    while !*closed && !rx.is_full() {
        match port.receive() {
            Ok(frame) => {
                let _ = rx.push_back(frame);
            }
            Err(nb::Error::WouldBlock) => break,
            Err(nb::Error::Other(e)) => {
                if board::is_close(&e) {
                    *closed = true;
                } else {
                    warn!("receive error: {=str}", error_name(&e));
                }
            }
        }
    }
}

#[cfg(not(feature = "mavlink"))]
/// Hands the frames of `tx` to `port` while it takes them.
///
/// bxCAN's transmit may put a frame into the mailbox of a pending frame of
/// lower priority and hand that one back (`Ok(Some(displaced))`): it was
/// not sent, so it goes back to the front of the queue (there is room: the
/// frame just handed over left it) and is sent as soon as a mailbox is
/// free. Nothing is dropped silently: a frame that cannot be queued again
/// or that the port refuses is counted in the health frame and logged.
fn transmit<P: Can<Frame = CanFrame>>(
    port: &mut P,
    tx: &mut Deque<CanFrame, QUEUE>,
    health: &mut Health,
) {
    while let Some(frame) = tx.front() {
        match port.transmit(frame) {
            Ok(displaced) => {
                tx.pop_front();
                if let Some(d) = displaced {
                    if tx.push_front(d).is_ok() {
                        health.requeued = health.requeued.wrapping_add(1);
                    } else {
                        health.dropped = health.dropped.wrapping_add(1);
                        warn!("displaced frame could not be queued again: dropped");
                    }
                }
            }
            Err(nb::Error::WouldBlock) => break,
            Err(nb::Error::Other(e)) => {
                warn!("transmit error, frame dropped: {=str}", error_name(&e));
                health.dropped = health.dropped.wrapping_add(1);
                tx.pop_front();
            }
        }
    }
}

#[cfg(not(feature = "mavlink"))]
/// One received frame: the frame to send on (if any), with its logs.
#[inline(never)]
fn decide(
    mode: &mut Mode<'_, '_>,
    frame: &CanFrame,
    uptime_us: u64,
    ms: u32,
    status: &mut Status,
) -> Option<CanFrame> {
    match mode {
        Mode::Shielded(gw) => {
            let out = gw.process(frame.inner(), uptime_us);
            if let Event::Command(c) = out.event {
                let k = gw.shield().table().num_actions();
                note_command(&c, k, ms, status);
            }
            out.frame.map(CanFrame)
        }
        #[cfg(feature = "dronecan")]
        Mode::DroneCan(..) => None,
        Mode::FailSafe(fs, _) => {
            let before = fs.replaced;
            let out = fs.process(frame);
            if fs.replaced != before {
                status.lit_until = Some(ms.wrapping_add(INDICATOR_MS));
                status.replaced = fs.replaced;
                warn!(
                    "no table: command frame {=u32} replaced by the fail-safe",
                    fs.replaced
                );
            }
            out
        }
    }
}

/// The status, indicator and logs of one command decision (the CAN
/// frame's or the DroneCAN transfer's).
#[inline(always)]
fn note_command(c: &CommandEvent, k: u32, ms: u32, status: &mut Status) {
    let fault = command_fault(c, k, status.fault);
    if c.intervened {
        status.lit_until = Some(ms.wrapping_add(INDICATOR_MS));
        status.replaced = status.replaced.wrapping_add(1);
        info!(
            "intervened: proposed {=u8} -> {=u8} ({})",
            c.proposed, c.action, c.verdict
        );
    }
    if fault != status.fault {
        match fault {
            Fault::StaleSignal => warn!(
                "stale signal: shield out of model, fail-safe {=u8}",
                c.action
            ),
            Fault::UnknownState => warn!(
                "unknown state (valuation not in the model): shield out of model, fail-safe {=u8}",
                c.action
            ),
            Fault::OutsideWinningRegion => {
                warn!("outside the winning region: fail-safe {=u8}", c.action)
            }
            Fault::UnreadableCommand => {
                warn!("unreadable command frame: fail-safe {=u8}", c.action)
            }
            Fault::None => info!("back inside the winning region"),
            _ => {}
        }
    }
    status.verdict = status::verdict_code(c.verdict);
    status.fault = fault;
}

/// One received frame on DroneCAN: every frame the link sends goes into
/// `tx` (the other bus's queue, which has room for
/// [`MAX_HELD_FRAMES`]` + 1` frames: see `serve`), and a completed
/// command transfer updates the status like a CAN command frame.
#[cfg(feature = "dronecan")]
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn decide_dronecan(
    gw: &mut Gateway<'_, '_>,
    link: &mut DroneCanLink,
    from: usize,
    frame: &CanFrame,
    uptime_us: u64,
    ms: u32,
    status: &mut Status,
    tx: &mut Deque<CanFrame, QUEUE>,
) {
    let side = if from == CONTROLLER {
        Side::Controller
    } else {
        Side::Vehicle
    };
    let k = gw.shield().table().num_actions();
    let mut command = None;
    let mut refused = None;
    let mut dropped = 0u32;
    link.push(
        gw,
        side,
        frame.inner(),
        uptime_us,
        |_, f| {
            if tx.push_back(CanFrame(*f)).is_err() {
                dropped += 1;
            }
        },
        |e| match e {
            DroneCanEvent::Transfer {
                event: Event::Command(c),
                ..
            } => command = Some(c),
            DroneCanEvent::Refused {
                data_type, error, ..
            } => refused = Some((data_type, error)),
            _ => {}
        },
    );
    if dropped != 0 {
        // Cannot happen: `serve` leaves room for the most a push sends.
        status.health.dropped = status.health.dropped.wrapping_add(dropped);
    }
    if let Some((data_type, error)) = refused {
        warn!(
            "DroneCAN transfer of data type {=u16} refused: {}",
            data_type, error
        );
    }
    if let Some(c) = command {
        note_command(&c, k, ms, status);
    }
}

/// The fault a command decision reports. `previous` is kept while the
/// shield stays out of model after a stale signal, an unknown state or a
/// violation (the verdict is latched; the fault says why).
fn command_fault(c: &CommandEvent, k: u32, previous: Fault) -> Fault {
    if !c.fresh {
        Fault::StaleSignal
    } else if c.state == NO_STATE {
        Fault::UnknownState
    } else if c.proposed as u32 >= k {
        Fault::UnreadableCommand
    } else {
        match c.verdict {
            Verdict::Safe => Fault::None,
            Verdict::Violated => Fault::OutsideWinningRegion,
            // Out of model with a valid state: a product state unreachable
            // at compile time. After a stale signal, an unknown state or a
            // violation (the DFA moved into states the model never reaches
            // with this observation), the cause stays the reported fault.
            _ => match previous {
                Fault::StaleSignal | Fault::UnknownState | Fault::OutsideWinningRegion => previous,
                _ => Fault::UnknownState,
            },
        }
    }
}

#[cfg(not(feature = "mavlink"))]
/// A port error's kind, for the log (without `core::fmt`, which would
/// cost kilobytes of flash).
fn error_name(e: &impl embedded_can::Error) -> &'static str {
    use embedded_can::ErrorKind as K;
    match e.kind() {
        K::Overrun => "overrun",
        K::Bit => "bit error",
        K::Stuff => "stuff error",
        K::Crc => "CRC error",
        K::Form => "form error",
        K::Acknowledge => "no acknowledge",
        _ => "other",
    }
}

/// Lights the intervention indicator while the last intervention is less
/// than [`INDICATOR_MS`] old (at `ms`).
fn show_interventions(led: &mut impl OutputPin, status: &mut Status, ms: u32) {
    let lit = status
        .lit_until
        .is_some_and(|t| (t.wrapping_sub(ms) as i32) > 0);
    if !lit {
        status.lit_until = None;
    }
    indicate(led, lit);
}

/// Drives the intervention indicator through the `embedded-hal` 1.0 trait
/// (pin errors are ignored: the indicator must never stop the gateway).
fn indicate(led: &mut impl OutputPin, on: bool) {
    let _ = if on { led.set_high() } else { led.set_low() };
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    error!("panic");
    board::halt()
}
