//! The board the gateway runs on (selected by feature).

#[cfg(feature = "mps2")]
pub use shield_boards::mps2::{init, Parts, PortError};

/// Whether a port error means the host closed the channel (QEMU: SLCAN `C`).
#[cfg(feature = "mps2")]
pub fn is_close(e: &PortError) -> bool {
    *e == PortError::Closed
}

/// Ends the session after `C` (QEMU: exit status 0).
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
pub use shield_boards::stm32f4::{Parts, PortError};

/// Brings up the board (resets via `halt` if its peripherals were taken).
#[cfg(feature = "stm32f407")]
pub fn init(core: cortex_m::Peripherals) -> shield_boards::stm32f4::Parts {
    match shield_boards::stm32f4::init(core) {
        Some(parts) => parts,
        None => halt(),
    }
}

/// bxCAN has no "close": the session never ends on a real bus.
#[cfg(feature = "stm32f407")]
pub fn is_close(_: &PortError) -> bool {
    false
}

/// Never reached on the real board (see [`is_close`]).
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
