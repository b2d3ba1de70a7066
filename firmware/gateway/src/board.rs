//! The board the gateway runs on (selected by feature).

#[cfg(feature = "mps2")]
pub use shield_boards::mps2::init;

/// Whether a port error means the host closed the channel (QEMU: SLCAN `C`).
#[cfg(feature = "mps2")]
pub fn is_close(e: &shield_boards::mps2::PortError) -> bool {
    *e == shield_boards::mps2::PortError::Closed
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
