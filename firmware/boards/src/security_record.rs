//! The security-version record region (`SECURITY` in `memory.x`): where
//! the gateway keeps the highest table security version it has accepted
//! (anti-rollback), as a log of 16-byte counter records
//! (`shield_core::security::record`).
//!
//! Unlike the table slots, the firmware writes this region, so it is never
//! handed out as a `'static` reference: [`read`] lends it to a closure
//! (the reference cannot outlive the call), and [`write_cell`] writes one
//! cell with volatile stores after that. On the MPS2 boards (QEMU) the
//! region is RAM-backed "flash" that the tests preload with
//! `-device loader` (erased: zeros); on the STM32F407 it is flash sector 9,
//! programmed word by word (erased: `0xFF`), never erased by the firmware.

/// Bytes of one cell (`shield_core::security::record::RECORD_LEN`).
pub const CELL: usize = 16;

/// Start address and number of cells of the region.
fn region() -> (usize, usize) {
    extern "C" {
        static __shield_security_start: u8;
        static __shield_security_end: u8;
    }
    // The addresses of the linker symbols only, never dereferenced (see
    // `regions::linker_region!`).
    let start = core::ptr::addr_of!(__shield_security_start) as usize;
    let end = core::ptr::addr_of!(__shield_security_end) as usize;
    (start, end.saturating_sub(start) / CELL)
}

/// Calls `f` with the region's bytes. The slice lives only for the call;
/// nothing writes the region meanwhile (the gateway is single-threaded and
/// writes only with [`write_cell`], never from `f`).
pub fn read<R>(f: impl FnOnce(&[u8]) -> R) -> R {
    let (start, n) = region();
    // SAFETY: `start .. start + n * CELL` is the `SECURITY` region of
    // `memory.x`, mapped for the whole run, reserved for this record (no
    // output section of the firmware is placed there) and any byte
    // pattern is a valid `u8`. The reference is confined to `f` (its
    // lifetime is that of the call), and the only writes to the region,
    // `write_cell`'s volatile stores, never happen while `f` runs.
    let bytes = unsafe {
        core::slice::from_raw_parts(core::ptr::with_exposed_provenance::<u8>(start), n * CELL)
    };
    f(bytes)
}

/// Cell `i` read with volatile loads (all zeros past the end of the region).
fn read_cell(i: usize) -> [u8; CELL] {
    let (start, n) = region();
    let mut out = [0u8; CELL];
    if i < n {
        for (k, b) in out.iter_mut().enumerate() {
            // SAFETY: `start + i * CELL + k` is inside the `SECURITY`
            // region (`i < n`, `k < CELL`), see `read`.
            *b = unsafe {
                core::ptr::read_volatile(core::ptr::with_exposed_provenance::<u8>(
                    start + i * CELL + k,
                ))
            };
        }
    }
    out
}

/// Writes cell `i` (which must be erased) and reads it back: whether the
/// cell now holds `cell`.
pub fn write_cell(i: usize, cell: &[u8; CELL]) -> bool {
    let (start, n) = region();
    if i >= n {
        return false;
    }
    let addr = start + i * CELL;
    program(addr, cell);
    read_cell(i) == *cell
}

/// MPS2: the region is RAM, a volatile store is the write.
#[cfg(feature = "mps2")]
fn program(addr: usize, cell: &[u8; CELL]) {
    for (k, w) in cell.chunks_exact(4).enumerate() {
        let word = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        // SAFETY: an aligned word of the `SECURITY` region (see `read`);
        // no reference to the region is alive while it is written.
        unsafe {
            core::ptr::write_volatile(
                core::ptr::with_exposed_provenance_mut::<u32>(addr + 4 * k),
                word,
            )
        }
    }
}

/// STM32F407: flash programming, 32-bit parallelism (RM0090 §3.6.3):
/// unlock, `PG` with `PSIZE = x32`, one word at a time waiting for `BSY`,
/// lock. Programming only clears bits, so an erased cell takes any value;
/// the read-back in [`write_cell`] catches a failed write.
#[cfg(all(feature = "stm32f407", not(feature = "mps2")))]
fn program(addr: usize, cell: &[u8; CELL]) {
    const FLASH: usize = 0x4002_3C00;
    const KEYR: usize = FLASH + 0x04;
    const SR: usize = FLASH + 0x0C;
    const CR: usize = FLASH + 0x10;
    const BSY: u32 = 1 << 16;
    const ERRORS: u32 = 0xF0; // WRPERR, PGAERR, PGPERR, PGSERR
    const PG: u32 = 1;
    const PSIZE_X32: u32 = 0b10 << 8;
    const LOCK: u32 = 1 << 31;
    // SAFETY: FLASH_KEYR/SR/CR of the STM32F407 flash interface (RM0090
    // §3.9), always mapped. The HAL only set the wait states (ACR) at
    // init; nothing else touches these registers, and the gateway is
    // single-threaded with no interrupt using flash programming. The
    // words written are inside the `SECURITY` sector, which holds no
    // code or data of the firmware.
    unsafe {
        let reg = |a: usize| core::ptr::with_exposed_provenance_mut::<u32>(a);
        let wait = || while core::ptr::read_volatile(reg(SR)) & BSY != 0 {};
        wait();
        core::ptr::write_volatile(reg(SR), ERRORS);
        if core::ptr::read_volatile(reg(CR)) & LOCK != 0 {
            core::ptr::write_volatile(reg(KEYR), 0x4567_0123);
            core::ptr::write_volatile(reg(KEYR), 0xCDEF_89AB);
        }
        core::ptr::write_volatile(reg(CR), PSIZE_X32 | PG);
        for (k, w) in cell.chunks_exact(4).enumerate() {
            let word = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            core::ptr::write_volatile(reg(addr + 4 * k), word);
            wait();
        }
        core::ptr::write_volatile(reg(CR), LOCK);
    }
}
