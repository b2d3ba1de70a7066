//! The CAN shield gateway.
//!
//! It sits between a controller (an RL policy, an ECU) and the actuators:
//! every received frame goes through `shield_core::binding::Gateway`, which
//! keeps the latest observed signals, and on each command frame lets the
//! shield observe the abstract state and filter the proposed command; the
//! frame is forwarded unchanged or rewritten to the action the shield
//! allows. Everything vehicle-specific comes from the table in the `TABLE`
//! flash region, so a new shield needs no firmware rebuild.
//!
//! * Frames are `embedded-can` frames; the board provides the CAN port
//!   (SLCAN over the UART on QEMU, bxCAN on the STM32F407).
//! * An `embedded-hal` 1.0 `OutputPin` lights while the shield intervenes
//!   (held [`INDICATOR_MS`] after the last intervention); the board's
//!   SysTick clock gives the time stamps for signal staleness, and its
//!   `DelayNs` paces the boot-fault blink.
//! * Received and outgoing frames wait in `heapless` queues; no heap.
//! * Logs are `defmt` (semihosting on QEMU, RTT on the board).
//! * Faults never stop forwarding: without a valid table or binding,
//!   command frames are replaced by the fail-safe command
//!   ([`failsafe`]) and all other frames pass; a stale signal makes the
//!   shield `OutOfModel`, which sends the table's fail-safe action.
#![no_std]
#![no_main]

mod board;
mod failsafe;

use cortex_m_rt::{entry, exception};
use defmt::{error, info, warn};
use embedded_can::nb::Can;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use heapless::Deque;
use shield_boards::can::CanFrame;
use shield_core::binding::{BindingError, BindingSpec, Event, Gateway};
use shield_core::{Table, Verdict};

use failsafe::FailSafe;

/// Frames buffered in each direction.
const QUEUE: usize = 16;
/// How long the intervention indicator stays lit after an intervention.
pub const INDICATOR_MS: u32 = 50;

/// What decides on command frames.
enum Mode<'t, 'a> {
    /// A valid table with a valid binding.
    Shielded(Gateway<'t, 'a>),
    /// No usable table: the fail-safe of last resort.
    FailSafe(FailSafe),
}

defmt::timestamp!("{=u32:ms}", shield_boards::millis());

/// SysTick drives the millisecond clock of boards without a free-running
/// counter (the STM32F407); unused on the MPS2 boards.
#[exception]
fn SysTick() {
    #[cfg(feature = "stm32f407")]
    shield_boards::clock::tick();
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
    info!(
        "RAM: Table {=usize} B, Gateway {=usize} B, queues 2 x {=usize} B",
        core::mem::size_of::<Table>(),
        core::mem::size_of::<Gateway>(),
        core::mem::size_of::<Deque<CanFrame, QUEUE>>()
    );
    // Boot and service are separate, non-inlined functions so that the
    // temporaries of decoding the table and binding do not stay in the
    // frame that lives for the whole run (stack high-water: see the log).
    let loaded = load_table();
    let mut mode = start(&loaded);
    // Boot (decoding the binding) and service have different peaks: log
    // the boot peak, then measure the service loop on its own.
    info!(
        "stack high-water at boot {=u32} B",
        shield_boards::stack::high_water()
    );
    shield_boards::stack::paint();
    if matches!(mode, Mode::FailSafe(_)) {
        // Three short blinks: visible on a bench without a debugger.
        for _ in 0..3 {
            indicate(&mut parts.led, true);
            parts.clock.delay_ms(20);
            indicate(&mut parts.led, false);
            parts.clock.delay_ms(20);
        }
    }
    serve(&mut parts, &mut mode)
}

/// Validates the table in the `TABLE` region.
#[inline(never)]
fn load_table() -> Result<Table<'static>, shield_core::TableError> {
    Table::from_prefix(shield_boards::regions::table())
}

/// The gateway for a loaded table, or the fail-safe of last resort.
#[inline(never)]
fn start<'t>(loaded: &'t Result<Table<'static>, shield_core::TableError>) -> Mode<'t, 'static> {
    match loaded {
        Ok(table) => match decode_binding(table).and_then(|spec| make_gateway(table, spec)) {
            Ok(gw) => {
                info!(
                    "table loaded: {=u32} states, {=u32} actions, fingerprint {=u64:#x}",
                    table.num_states(),
                    table.num_actions(),
                    table.header().fingerprint
                );
                Mode::Shielded(gw)
            }
            Err(e) => {
                error!(
                    "table has no usable binding ({}): fail-safe commands only",
                    e
                );
                Mode::FailSafe(FailSafe::new())
            }
        },
        Err(e) => {
            error!("no valid shield table ({}): fail-safe commands only", e);
            Mode::FailSafe(FailSafe::new())
        }
    }
}

/// The table's binding section, decoded (separate frame: see `main`).
#[inline(never)]
fn decode_binding<'a>(table: &Table<'a>) -> Result<BindingSpec<'a>, BindingError> {
    BindingSpec::from_bytes(table.body().binding.ok_or(BindingError::Missing)?)
}

/// The gateway for `spec` (validated against `table`).
#[inline(never)]
fn make_gateway<'t, 'a>(
    table: &'t Table<'a>,
    spec: BindingSpec<'a>,
) -> Result<Gateway<'t, 'a>, BindingError> {
    Gateway::with_binding(table, spec)
}

/// What the service loop remembers between frames for its logs and the
/// indicator.
struct Status {
    /// Until when (ms) the indicator stays lit.
    lit_until: Option<u32>,
    /// Whether the last command saw fresh signals (logs the transition).
    was_fresh: bool,
}

/// Receives, decides and transmits forever (QEMU: until the host closes
/// the channel).
#[inline(never)]
fn serve(parts: &mut board::Parts, mode: &mut Mode<'_, '_>) -> ! {
    let mut rx: Deque<CanFrame, QUEUE> = Deque::new();
    let mut tx: Deque<CanFrame, QUEUE> = Deque::new();
    let mut closing = false;
    let mut status = Status {
        lit_until: None,
        was_fresh: true,
    };
    let mut uptime_us: u64 = 0;
    let mut last_ms = parts.clock.now_ms();
    loop {
        // 1. Receive while there is room.
        while !closing && !rx.is_full() {
            match parts.can.receive() {
                Ok(frame) => {
                    let _ = rx.push_back(frame);
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => {
                    if board::is_close(&e) {
                        closing = true;
                    } else {
                        warn!("receive error: {}", defmt::Debug2Format(&e));
                    }
                }
            }
        }

        // 2. Decide, while the outgoing queue has room.
        let ms = parts.clock.now_ms();
        uptime_us += ms.wrapping_sub(last_ms) as u64 * 1000;
        last_ms = ms;
        while !tx.is_full() {
            let Some(frame) = rx.pop_front() else { break };
            if let Some(f) = decide(mode, &frame, uptime_us, ms, &mut status) {
                let _ = tx.push_back(f);
            }
        }

        // 3. Transmit what the port takes.
        while let Some(frame) = tx.front() {
            match parts.can.transmit(frame) {
                Ok(_) => {
                    tx.pop_front();
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => {
                    warn!("transmit error, frame dropped: {}", defmt::Debug2Format(&e));
                    tx.pop_front();
                }
            }
        }

        // 4. The intervention indicator.
        let lit = status
            .lit_until
            .is_some_and(|t| (t.wrapping_sub(ms) as i32) > 0);
        if !lit {
            status.lit_until = None;
        }
        indicate(&mut parts.led, lit);

        if closing && rx.is_empty() && tx.is_empty() {
            info!(
                "stack high-water in service {=u32} B",
                shield_boards::stack::high_water()
            );
            match mode {
                Mode::Shielded(gw) => info!("channel closed: {}", gw.stats()),
                Mode::FailSafe(fs) => {
                    info!(
                        "channel closed: {=u32} commands replaced (no table)",
                        fs.replaced
                    )
                }
            }
            board::end_session();
        }
    }
}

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
                if c.intervened {
                    status.lit_until = Some(ms.wrapping_add(INDICATOR_MS));
                    info!(
                        "intervened: proposed {=u8} -> {=u8} ({})",
                        c.proposed, c.action, c.verdict
                    );
                }
                if !c.fresh && status.was_fresh {
                    warn!(
                        "stale signal: shield out of model, fail-safe {=u8}",
                        c.action
                    );
                }
                if c.fresh && c.verdict == Verdict::Violated {
                    warn!("outside the winning region: fail-safe {=u8}", c.action);
                }
                status.was_fresh = c.fresh;
            }
            out.frame.map(CanFrame)
        }
        Mode::FailSafe(fs) => {
            let before = fs.replaced;
            let out = fs.process(frame);
            if fs.replaced != before {
                status.lit_until = Some(ms.wrapping_add(INDICATOR_MS));
                warn!(
                    "no table: command frame {=u32} replaced by the fail-safe",
                    fs.replaced
                );
            }
            out
        }
    }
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
