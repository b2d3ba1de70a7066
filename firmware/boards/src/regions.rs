//! The flash regions named in the board's `memory.x`, and the RAM region
//! a table may be copied into (`TABLE_RAM`).

/// Builds a `'static` slice over a region whose bounds the linker script
/// defines.
macro_rules! linker_region {
    ($start:ident, $end:ident) => {{
        extern "C" {
            static $start: u8;
            static $end: u8;
        }
        // SAFETY: `$start`/`$end` are symbols of the board's `memory.x` that
        // delimit a MEMORY region reserved for this data: no output section
        // of the firmware is placed there, so nothing Rust owns aliases it,
        // and the firmware never writes it (only a flash programmer or QEMU's
        // `-device loader` does, before reset). The region is mapped for the
        // whole run, hence `'static`, and any byte pattern is a valid `u8`.
        // The addresses are taken with `addr_of!` and never dereferenced as
        // the 1-byte statics they are declared as; the slice is built from
        // the exposed address, which is what the memory really is.
        unsafe {
            let start = core::ptr::addr_of!($start) as usize;
            let end = core::ptr::addr_of!($end) as usize;
            core::slice::from_raw_parts(
                core::ptr::with_exposed_provenance::<u8>(start),
                end.saturating_sub(start),
            )
        }
    }};
}

/// Table slot A (`TABLE_A` in `memory.x`): a slot header and a table
/// (`shield_core::slot`), or erased flash (0xFF on a real part, 0x00 on
/// QEMU). Load it with `shield_core::slot::load`.
pub fn slot_a() -> &'static [u8] {
    linker_region!(__shield_slot_a_start, __shield_slot_a_end)
}

/// Table slot B (`TABLE_B` in `memory.x`), the other half of the A/B pair;
/// see [`slot_a`].
pub fn slot_b() -> &'static [u8] {
    linker_region!(__shield_slot_b_start, __shield_slot_b_end)
}

/// The fail-safe record region (`FAILSAFE` in `memory.x`): the record
/// `shieldc fail-safe-record` writes (`shield_core::failsafe`), or erased
/// flash. The gateway reads it only when it has no valid table.
pub fn failsafe_record() -> &'static [u8] {
    linker_region!(__shield_failsafe_start, __shield_failsafe_end)
}

/// The region of slot A seen as a bare table, without a slot header: where
/// the on-target tests of shield-core (`qemu-tests`) place the table they
/// check. Load it with `shield_core::Table::from_prefix`. The gateway uses
/// [`slot_a`] and [`slot_b`].
pub fn table() -> &'static [u8] {
    slot_a()
}

/// The on-target test script slot (`SCRIPT` in the MPS2 `memory.x`).
#[cfg(feature = "mps2")]
pub fn test_script() -> &'static [u8] {
    linker_region!(__test_script_start, __test_script_end)
}

/// The RAM region a verified table may be copied into (`TABLE_RAM` in
/// `memory.x`: the STM32F407's 64 KiB core-coupled RAM, on MPS2 64 KiB of
/// SSRAM above the firmware's `RAM`), so that the shield's table reads take
/// the same time whatever they read (docs/firmware.md, "What is constant").
/// No output section is placed there; only the gateway built with its
/// `table-in-ram` feature uses it. Handed out once: later calls return
/// `None`, so the one `&'static mut` never aliases.
pub fn table_ram() -> Option<&'static mut [u8]> {
    use core::sync::atomic::{AtomicBool, Ordering};
    static TAKEN: AtomicBool = AtomicBool::new(false);
    if TAKEN.swap(true, Ordering::AcqRel) {
        return None;
    }
    extern "C" {
        static __shield_table_ram_start: u8;
        static __shield_table_ram_end: u8;
    }
    // SAFETY: the two symbols of the board's `memory.x` delimit a MEMORY
    // region of RAM that no output section uses, so nothing else Rust owns
    // lives there; `TAKEN` makes this the only reference ever made to it,
    // hence `&'static mut`; any byte pattern is a valid `u8` (it holds
    // whatever the RAM held at reset until the caller writes it, and the
    // caller reads only what it wrote). The addresses are taken with
    // `addr_of!` and the slice is built from the exposed address, as in
    // `linker_region!`.
    unsafe {
        let start = core::ptr::addr_of!(__shield_table_ram_start) as usize;
        let end = core::ptr::addr_of!(__shield_table_ram_end) as usize;
        Some(core::slice::from_raw_parts_mut(
            core::ptr::with_exposed_provenance_mut::<u8>(start),
            end.saturating_sub(start),
        ))
    }
}
