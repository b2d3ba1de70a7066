//! The watchdog on QEMU: the CMSDK APB watchdog the gateway feeds, and
//! the reset the gateway's `NMI` handler makes of its expiry.
//!
//! First boot: starts the watchdog with a 100 ms period, feeds it for
//! 500 ms (it must not fire), then stalls. The watchdog's interrupt (the
//! NMI on QEMU's MPS2) resets the core as the gateway's handler does
//! (`SCB::sys_reset`). Second boot: a marker in RAM that the reset does
//! not clear says the reset came from the watchdog; it prints the result
//! and exits 0. Without an NMI within 2 s of the stall, or an NMI while
//! fed, it exits 1.
#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use core::ptr::{addr_of, addr_of_mut};

use cortex_m_rt::{entry, exception};
use semihosting::println;
use shield_boards::mps2;

/// Set before the stall, checked after the reset (`.uninit`: cortex-m-rt
/// neither zeroes nor initialises it, and QEMU's reset keeps RAM).
#[link_section = ".uninit.WATCHDOG_MARK"]
static mut MARK: MaybeUninit<[u32; 2]> = MaybeUninit::uninit();
const STALLED: u32 = 0x57A1_1ED0;
const FIRED: u32 = 0xF1ED_0000;
/// The watchdog period of the test.
const PERIOD_MS: u32 = 100;

fn mark() -> [u32; 2] {
    // SAFETY: a plain read of two words of RAM reserved for this marker;
    // any bit pattern is a valid `[u32; 2]`; single-threaded except for
    // the NMI, which only runs after `set` wrote it.
    unsafe { addr_of!(MARK).cast::<[u32; 2]>().read_volatile() }
}

fn set(value: [u32; 2]) {
    // SAFETY: as in `mark`; the write is volatile so that it reaches RAM
    // before the reset.
    unsafe { addr_of_mut!(MARK).cast::<[u32; 2]>().write_volatile(value) }
}

#[exception]
unsafe fn NonMaskableInt() {
    // SAFETY of the handler as a whole: it only touches `MARK` and resets.
    let m = mark();
    if m[0] != STALLED {
        println!("watchdog: NMI while the loop was still feeding");
        mps2::exit(1)
    }
    let elapsed = mps2::millis().wrapping_sub(m[1]);
    set([FIRED, elapsed]);
    cortex_m::peripheral::SCB::sys_reset()
}

#[entry]
fn main() -> ! {
    let Some(core) = cortex_m::Peripherals::take() else {
        mps2::exit(1)
    };
    let m = mark();
    if m[0] == FIRED {
        set([0, 0]);
        println!(
            "watchdog: reset {} ms after the loop stopped feeding (period {} ms)",
            m[1], PERIOD_MS
        );
        // The FPGA millisecond counter and the watchdog's clock are
        // separate QEMU timers, and a loaded host skews them a little
        // (97 to 103 ms measured for 100 ms): half a period to three
        // periods after the stall. Feeding for five periods without a
        // reset is the other half of the check.
        mps2::exit(if m[1] >= PERIOD_MS / 2 && m[1] <= 3 * PERIOD_MS {
            0
        } else {
            1
        })
    }
    set([0, 0]);
    let mut parts = mps2::init(core);
    parts.watchdog.start(PERIOD_MS);
    let t0 = mps2::millis();
    while mps2::millis().wrapping_sub(t0) < 5 * PERIOD_MS {
        parts.watchdog.feed();
    }
    println!("watchdog: fed for {} ms without a reset", 5 * PERIOD_MS);
    set([STALLED, mps2::millis()]);
    let t1 = mps2::millis();
    while mps2::millis().wrapping_sub(t1) < 2000 {
        core::hint::spin_loop();
    }
    println!("watchdog: no reset 2 s after the loop stopped feeding");
    mps2::exit(1)
}
