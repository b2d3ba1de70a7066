//! The ARM MPS2 boards with the AN385 (Cortex-M3) and AN386 (Cortex-M4F)
//! FPGA images, as QEMU models them (`-machine mps2-an385` / `mps2-an386`).
//!
//! Both images have the same peripherals at the same addresses; the drivers
//! here are the few the firmware needs: the CMSDK APB UART (the two
//! simulated CAN buses, in SLCAN framing, and the defmt log), the CMSDK APB
//! watchdog, the FPGA I/O LEDs (the intervention indicator) and semihosting
//! exit.
//!
//! | UART | address | QEMU `-serial` | use |
//! |---|---|---|---|
//! | UART0 | `0x4000_4000` | first | controller bus (SLCAN); with `raw-uart`: the controller link, raw bytes (the companion computer's MAVLink) |
//! | UART1 | `0x4000_5000` | second | defmt log (feature `defmt-uart`); with `raw-uart` its receiver takes the tests' session-end command ([`SessionEnd`]) |
//! | UART2 | `0x4000_6000` | third | vehicle bus (SLCAN); with `raw-uart`: the vehicle link, raw bytes (the autopilot's MAVLink) |

#[cfg(feature = "defmt-uart")]
mod defmt_uart;
mod fpga_clock;
mod led;
mod mmio;
mod uart;
mod watchdog;

pub use fpga_clock::{millis, FpgaClock};
pub use led::Led;
pub use uart::Uart;
pub use watchdog::{Watchdog, WATCHDOG};

/// The core clock of both FPGA images (SYSCLK), in Hz.
pub const CORE_HZ: u32 = 25_000_000;

/// Base address of UART0 (the controller bus, SLCAN).
pub const UART0: usize = 0x4000_4000;
/// Base address of UART1 (the defmt log, feature `defmt-uart`).
pub const UART1: usize = 0x4000_5000;
/// Base address of UART2 (the vehicle bus, SLCAN).
pub const UART2: usize = 0x4000_6000;

/// Ends the QEMU run with an exit status (semihosting `SYS_EXIT`).
pub fn exit(code: i32) -> ! {
    semihosting::process::exit(code)
}

mod slcan_port;
pub use slcan_port::{PortError, SlcanPort};

#[cfg(feature = "raw-uart")]
mod session;
#[cfg(feature = "raw-uart")]
pub use session::SessionEnd;

/// The peripherals the gateway uses on an MPS2 board.
#[cfg(not(feature = "raw-uart"))]
pub struct Parts {
    /// The controller bus (the side of the controller whose commands are
    /// shielded): SLCAN over UART0.
    pub controller: SlcanPort,
    /// The vehicle bus (the actuators' side): SLCAN over UART2.
    pub vehicle: SlcanPort,
    /// The intervention indicator: user LED 0.
    pub led: Led,
    /// The millisecond clock (FPGA I/O counter).
    pub clock: FpgaClock,
    /// The CMSDK APB watchdog, not started yet.
    pub watchdog: Watchdog,
}

/// Brings up UART0 and UART2 (SLCAN), LED 0 and the millisecond clock.
#[cfg(not(feature = "raw-uart"))]
/// Call once. The watchdog is started separately ([`Watchdog::start`]),
/// once the boot is done.
/// (The core peripherals are taken to keep one owner for them; the MPS2
/// boards need none of them.)
pub fn init(_core: cortex_m::Peripherals) -> Parts {
    Parts {
        controller: SlcanPort::new(Uart::new(UART0, CORE_HZ, 115_200)),
        vehicle: SlcanPort::new(Uart::new(UART2, CORE_HZ, 115_200)),
        led: Led::new(0),
        clock: FpgaClock::start(),
        watchdog: Watchdog::new(),
    }
}

/// The peripherals the raw-byte (MAVLink) gateway uses on an MPS2 board.
#[cfg(feature = "raw-uart")]
pub struct Parts {
    /// The controller link (the companion computer): UART0, raw bytes.
    pub controller: Uart,
    /// The vehicle link (the autopilot): UART2, raw bytes.
    pub vehicle: Uart,
    /// The tests' session-end command on UART1's receiver.
    pub session: SessionEnd,
    /// The intervention indicator: user LED 0.
    pub led: Led,
    /// The millisecond clock (FPGA I/O counter).
    pub clock: FpgaClock,
    /// The CMSDK APB watchdog, not started yet.
    pub watchdog: Watchdog,
}

/// Brings up UART0 and UART2 (raw bytes, 115 200 baud), UART1's receiver
/// (the session-end command), LED 0 and the millisecond clock. Call once,
/// before the first log message.
#[cfg(feature = "raw-uart")]
pub fn init(_core: cortex_m::Peripherals) -> Parts {
    Parts {
        controller: Uart::new(UART0, CORE_HZ, 115_200),
        vehicle: Uart::new(UART2, CORE_HZ, 115_200),
        session: SessionEnd::new(),
        led: Led::new(0),
        clock: FpgaClock::start(),
        watchdog: Watchdog::new(),
    }
}
