//! The CMSDK APB watchdog of the MPS2 boards (`0x4000_8000`), which QEMU
//! models (`cmsdk-apb-watchdog`, clocked at SYSCLK).
//!
//! The counter counts down from `LOAD`; at zero it raises its interrupt and
//! reloads; at zero again with the interrupt still pending it asserts the
//! reset output. QEMU's MPS2 machines wire the interrupt to the NMI and
//! leave the reset output unconnected, so the gateway's `NMI` handler
//! resets the core itself (`SCB::sys_reset`): the first expiry resets, one
//! [`Watchdog::period_ms`] after the last feed. On the real board the
//! reset output (`RESEN`) resets the FPGA as well, one period later.

use super::mmio::Reg;
use super::CORE_HZ;

/// Base address of the watchdog.
pub const WATCHDOG: usize = 0x4000_8000;

const LOAD: Reg = Reg::at(WATCHDOG, 0x00);
const CONTROL: Reg = Reg::at(WATCHDOG, 0x08);
const INTCLR: Reg = Reg::at(WATCHDOG, 0x0C);
const LOCK: Reg = Reg::at(WATCHDOG, 0xC00);

const CONTROL_INTEN: u32 = 1 << 0;
const CONTROL_RESEN: u32 = 1 << 1;
/// Writing this to `LOCK` unlocks the other registers; anything else locks.
const UNLOCK: u32 = 0x1ACC_E551;

/// The watchdog; once [`Watchdog::start`]ed, [`Watchdog::feed`] it at
/// least once per period.
pub struct Watchdog {
    period_ms: u32,
}

impl Watchdog {
    /// The watchdog, not started.
    pub(crate) const fn new() -> Self {
        Watchdog { period_ms: 0 }
    }

    /// Starts the watchdog with a period of `period_ms` milliseconds (at
    /// most about 171 s at 25 MHz) and locks its registers.
    pub fn start(&mut self, period_ms: u32) {
        let ticks = (CORE_HZ / 1000).saturating_mul(period_ms.max(1));
        LOCK.write(UNLOCK);
        LOAD.write(ticks);
        CONTROL.write(CONTROL_INTEN | CONTROL_RESEN);
        LOCK.write(0);
        self.period_ms = period_ms;
    }

    /// Restarts the count (clears the interrupt and reloads `LOAD`).
    pub fn feed(&mut self) {
        LOCK.write(UNLOCK);
        INTCLR.write(1);
        LOCK.write(0);
    }

    /// The period it was started with (0: not started).
    pub fn period_ms(&self) -> u32 {
        self.period_ms
    }
}
