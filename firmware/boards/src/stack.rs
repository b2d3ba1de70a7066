//! Measuring the stack: paint the unused stack at boot, find the lowest
//! overwritten word later. The high-water mark plus the static RAM is the
//! firmware's real RAM use.

use core::ptr::{addr_of, read_volatile, with_exposed_provenance, with_exposed_provenance_mut};

/// The pattern of unused stack.
const PAINT: u32 = 0x5AC3_5AC3;
/// Room left unpainted below the current stack pointer for `paint`'s own frame.
const HEADROOM: usize = 256;

extern "C" {
    /// Top of the stack (cortex-m-rt `link.x`: end of RAM).
    static _stack_start: u8;
    /// Lowest address the stack may grow to (end of `.uninit`).
    static _stack_end: u8;
}

fn bounds() -> (usize, usize) {
    // Only the addresses of the linker symbols are used (see `regions`).
    (
        addr_of!(_stack_end) as usize & !3,
        addr_of!(_stack_start) as usize & !3,
    )
}

/// Fills the stack below the current stack pointer with a pattern. Call
/// first thing in `main`.
pub fn paint() {
    let (bottom, _) = bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let mut p = bottom;
    while p + 4 <= sp.saturating_sub(HEADROOM) {
        // SAFETY: `[bottom, sp - HEADROOM)` is the part of the stack region
        // below the live stack: the stack grows down from `_stack_start`,
        // nothing Rust owns lives below the stack pointer, and the linker
        // places no section there (cortex-m-rt puts `.bss`/`.uninit` below
        // `_stack_end`). Interrupt frames pushed meanwhile only overwrite
        // paint, which is what the measurement wants.
        unsafe { core::ptr::write_volatile(with_exposed_provenance_mut::<u32>(p), PAINT) };
        p += 4;
    }
}

/// The largest number of stack bytes used since [`paint`].
pub fn high_water() -> u32 {
    let (bottom, top) = bounds();
    let mut p = bottom;
    // SAFETY: reads of the stack region, which is mapped RAM; words above
    // the stack pointer belong to live frames but reading a `u32` there
    // has no effect on them.
    while p < top && unsafe { read_volatile(with_exposed_provenance::<u32>(p)) } == PAINT {
        p += 4;
    }
    (top - p) as u32
}
