//! A monotonic millisecond clock on SysTick, and an `embedded-hal` 1.0
//! `DelayNs` on top of it.
//!
//! SysTick runs from the core clock and interrupts once per millisecond; the
//! firmware's `SysTick` exception handler calls [`tick`]. (The handler lives
//! in the binary so that the linker always sees it: a handler in a library
//! object that nothing else references would be silently replaced by the
//! default one.)

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

static MILLIS: AtomicU32 = AtomicU32::new(0);

/// Milliseconds since the clock started (for log time stamps).
pub fn millis() -> u32 {
    MILLIS.load(Ordering::Relaxed)
}

/// Advances the clock by one millisecond; call it from the `SysTick` handler.
pub fn tick() {
    // Only the SysTick handler writes; a load/store pair is enough (and
    // works on cores without atomic read-modify-write).
    MILLIS.store(
        MILLIS.load(Ordering::Relaxed).wrapping_add(1),
        Ordering::Relaxed,
    );
}

/// The millisecond clock (owns SysTick).
pub struct Clock {
    syst: SYST,
    ticks_per_ms: u32,
}

impl Clock {
    /// Starts SysTick at one interrupt per millisecond of a `core_hz` clock.
    pub fn start(mut syst: SYST, core_hz: u32) -> Self {
        let ticks_per_ms = core_hz / 1000;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(ticks_per_ms.saturating_sub(1));
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        Clock { syst, ticks_per_ms }
    }

    /// Milliseconds since [`Clock::start`] (wraps after 49.7 days).
    pub fn now_ms(&self) -> u32 {
        MILLIS.load(Ordering::Relaxed)
    }

    /// Core-clock ticks since start, from the millisecond count and the
    /// SysTick down-counter (re-read when a tick happened in between).
    fn now_ticks(&self) -> u64 {
        loop {
            let ms = MILLIS.load(Ordering::Relaxed);
            let cvr = SYST::get_current();
            if MILLIS.load(Ordering::Relaxed) == ms {
                let into = self.ticks_per_ms.saturating_sub(1).saturating_sub(cvr);
                return ms as u64 * self.ticks_per_ms as u64 + into as u64;
            }
        }
    }

    /// Gives SysTick back.
    pub fn free(self) -> SYST {
        self.syst
    }
}

impl embedded_hal::delay::DelayNs for Clock {
    fn delay_ns(&mut self, ns: u32) {
        let ticks = (ns as u64 * self.ticks_per_ms as u64).div_ceil(1_000_000);
        let until = self.now_ticks() + ticks;
        while self.now_ticks() < until {
            core::hint::spin_loop();
        }
    }
}
