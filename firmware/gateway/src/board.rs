//! The board the gateway runs on (selected by feature).

#[cfg(all(feature = "mps2", not(feature = "mavlink")))]
pub use shield_boards::mps2::PortError;
#[cfg(feature = "mps2")]
pub use shield_boards::mps2::{init, Parts};

/// Whether a port error means the host closed the channel (QEMU: SLCAN `C`).
#[cfg(all(feature = "mps2", not(feature = "mavlink")))]
pub fn is_close(e: &PortError) -> bool {
    *e == PortError::Closed
}

/// The QEMU tests' session-end command of the MAVLink build (UART1's
/// receiver, `shield_boards::mps2::SessionEnd`): the byte counts of the
/// controller and the vehicle link after which the session ends.
#[cfg(all(feature = "mps2", feature = "mavlink"))]
pub fn session_end(parts: &mut Parts) -> Option<[u32; 2]> {
    parts.session.poll()
}

/// Ends the session after `C`, or the MAVLink build's session-end command
/// (QEMU: exit status 0).
#[cfg(feature = "mps2")]
pub fn end_session() -> ! {
    shield_boards::mps2::exit(0)
}

/// Stops after an unrecoverable error (QEMU: exit status 1).
#[cfg(feature = "mps2")]
pub fn halt() -> ! {
    shield_boards::mps2::exit(1)
}

#[cfg(feature = "stm32f407")]
use defmt_rtt as _;

#[cfg(feature = "stm32f407")]
pub use shield_boards::stm32f4::Parts;
#[cfg(all(feature = "stm32f407", not(feature = "mavlink")))]
pub use shield_boards::stm32f4::PortError;

/// Brings up the board (resets via `halt` if its peripherals were taken).
#[cfg(feature = "stm32f407")]
pub fn init(core: cortex_m::Peripherals) -> shield_boards::stm32f4::Parts {
    match shield_boards::stm32f4::init(core) {
        Some(parts) => parts,
        None => halt(),
    }
}

/// bxCAN has no "close": the session never ends on a real bus.
#[cfg(all(feature = "stm32f407", not(feature = "mavlink")))]
pub fn is_close(_: &PortError) -> bool {
    false
}

/// A real board has no session-end channel: the gateway serves forever.
#[cfg(all(feature = "stm32f407", feature = "mavlink"))]
pub fn session_end(_: &mut Parts) -> Option<[u32; 2]> {
    None
}

/// Never reached on the real board (no session end).
#[cfg(feature = "stm32f407")]
pub fn end_session() -> ! {
    halt()
}

/// Stops after an unrecoverable error: reset, so the gateway comes back
/// forwarding (a watchdog would do the same for a hang).
#[cfg(feature = "stm32f407")]
pub fn halt() -> ! {
    cortex_m::peripheral::SCB::sys_reset()
}
