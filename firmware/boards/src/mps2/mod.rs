//! The ARM MPS2 boards with the AN385 (Cortex-M3) and AN386 (Cortex-M4F)
//! FPGA images, as QEMU models them (`-machine mps2-an385` / `mps2-an386`).
//!
//! Both images have the same peripherals at the same addresses; the drivers
//! here are the few the firmware needs: the CMSDK APB UART (the simulated
//! CAN bus, in SLCAN framing), the FPGA I/O LEDs (the intervention
//! indicator) and semihosting exit.

#[cfg(feature = "defmt-uart")]
mod defmt_uart;
mod fpga_clock;
mod led;
mod mmio;
mod uart;

pub use fpga_clock::{millis, FpgaClock};
pub use led::Led;
pub use uart::Uart;

/// The core clock of both FPGA images (SYSCLK), in Hz.
pub const CORE_HZ: u32 = 25_000_000;

/// Base address of UART0 (the SLCAN channel).
pub const UART0: usize = 0x4000_4000;
/// Base address of UART1 (the defmt log, feature `defmt-uart`).
pub const UART1: usize = 0x4000_5000;

/// Ends the QEMU run with an exit status (semihosting `SYS_EXIT`).
pub fn exit(code: i32) -> ! {
    semihosting::process::exit(code)
}

mod slcan_port;
pub use slcan_port::{PortError, SlcanPort};

/// The peripherals the gateway uses on an MPS2 board.
pub struct Parts {
    /// The simulated CAN bus: SLCAN over UART0.
    pub can: SlcanPort,
    /// The intervention indicator: user LED 0.
    pub led: Led,
    /// The millisecond clock (FPGA I/O counter).
    pub clock: FpgaClock,
}

/// Brings up UART0 (SLCAN), LED 0 and the millisecond clock. Call once.
/// (The core peripherals are taken to keep one owner for them; the MPS2
/// boards need none of them.)
pub fn init(_core: cortex_m::Peripherals) -> Parts {
    Parts {
        can: SlcanPort::new(Uart::new(UART0, CORE_HZ, 115_200)),
        led: Led::new(0),
        clock: FpgaClock::start(),
    }
}
