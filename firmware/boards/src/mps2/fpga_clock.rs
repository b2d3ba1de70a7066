//! The millisecond clock of the MPS2 boards: the FPGA I/O block's
//! free-running `COUNTER`, incremented once per `PRESCALE + 1` cycles of the
//! 25 MHz reference clock.
//!
//! A hardware counter rather than a count of SysTick interrupts: under
//! emulation, periodic interrupts can be coalesced when the host is busy,
//! and a tick count would then fall behind real time; the counter is
//! computed from QEMU's virtual clock on every read, like a real counter.

use super::mmio::Reg;

const FPGAIO: usize = 0x4002_8000;
const COUNTER: Reg = Reg::at(FPGAIO, 0x18);
const PRESCALE: Reg = Reg::at(FPGAIO, 0x1c);

/// The reference clock of the FPGA I/O counters.
const REF_HZ: u32 = 25_000_000;

/// Milliseconds since [`FpgaClock::start`] (wraps after 49.7 days).
pub fn millis() -> u32 {
    COUNTER.read()
}

/// The millisecond clock.
pub struct FpgaClock {
    _private: (),
}

impl FpgaClock {
    /// Sets the prescaler to one count per millisecond and clears the counter.
    pub fn start() -> Self {
        PRESCALE.write(REF_HZ / 1000 - 1);
        COUNTER.write(0);
        FpgaClock { _private: () }
    }

    /// Milliseconds since start.
    pub fn now_ms(&self) -> u32 {
        millis()
    }
}

impl embedded_hal::delay::DelayNs for FpgaClock {
    fn delay_ns(&mut self, ns: u32) {
        // Millisecond resolution: round up, and wait one count more so that
        // a partly elapsed first millisecond does not shorten the delay.
        let ms = ns.div_ceil(1_000_000).saturating_add(1);
        let start = millis();
        while millis().wrapping_sub(start) < ms {
            core::hint::spin_loop();
        }
    }
}
