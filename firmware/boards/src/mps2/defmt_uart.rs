//! A defmt global logger that sends the encoded log over UART1.
//!
//! defmt frames are binary (rzcobs-encoded, 0-delimited); the host decodes
//! them with the ELF's string table (`defmt-decoder`, `defmt-print`). On
//! QEMU the second `-serial` is UART1: `-serial file:log.defmt` records the
//! stream. A UART is the transport a bench setup without a debug probe has.
//!
//! The logger owns UART1 for the whole run: nothing else in the firmware
//! touches it.

use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicBool, Ordering};

use super::mmio::Reg;
use super::{CORE_HZ, UART1};

const DATA: Reg = Reg::at(UART1, 0x00);
const STATE: Reg = Reg::at(UART1, 0x04);
const CTRL: Reg = Reg::at(UART1, 0x08);
const BAUDDIV: Reg = Reg::at(UART1, 0x10);

/// The logger state, only touched inside the critical section that
/// `acquire` opens and `release` closes.
struct State {
    encoder: defmt::Encoder,
    restore: critical_section::RestoreState,
}

struct Cell(UnsafeCell<State>);

// SAFETY: the inner state is only accessed between `acquire` and `release`,
// i.e. inside a critical section on this single-core MCU, and `TAKEN`
// refuses re-entry (a log from an interrupt that preempted a log cannot
// happen inside the critical section).
unsafe impl Sync for Cell {}

static STATE_CELL: Cell = Cell(UnsafeCell::new(State {
    encoder: defmt::Encoder::new(),
    restore: critical_section::RestoreState::invalid(),
}));
/// `CTRL` of UART1: the transmitter; with `raw-uart` also the receiver,
/// which takes the QEMU tests' session-end command ([`super::SessionEnd`]).
const CTRL_BITS: u32 = if cfg!(feature = "raw-uart") {
    0b11
} else {
    0b01
};

static TAKEN: AtomicBool = AtomicBool::new(false);
static READY: AtomicBool = AtomicBool::new(false);

fn send(bytes: &[u8]) {
    for &b in bytes {
        while STATE.read() & 1 != 0 {
            core::hint::spin_loop();
        }
        DATA.write(b as u32);
    }
}

#[defmt::global_logger]
struct Logger;

// SAFETY: the `defmt::Logger` contract — `acquire`/`release` pair up and
// `write`/`flush` only run between them — is what the critical section and
// `TAKEN` enforce; the state is not touched outside that window.
unsafe impl defmt::Logger for Logger {
    fn acquire() {
        // SAFETY: paired with the `release` in `Logger::release`.
        let restore = unsafe { critical_section::acquire() };
        if TAKEN.swap(true, Ordering::Relaxed) {
            // Re-entered (a log from a panic inside a log): drop this frame
            // rather than corrupt the one in progress.
            // SAFETY: releases the critical section just acquired.
            unsafe { critical_section::release(restore) };
            return;
        }
        if !READY.swap(true, Ordering::Relaxed) {
            BAUDDIV.write(CORE_HZ / 115_200);
            CTRL.write(CTRL_BITS);
        }
        // SAFETY: inside the critical section, exclusive (see `Cell`).
        let state = unsafe { &mut *STATE_CELL.0.get() };
        state.restore = restore;
        state.encoder.start_frame(send);
    }

    unsafe fn flush() {
        while STATE.read() & 1 != 0 {
            core::hint::spin_loop();
        }
    }

    unsafe fn release() {
        // SAFETY: called after `acquire`, inside its critical section.
        let state = unsafe { &mut *STATE_CELL.0.get() };
        state.encoder.end_frame(send);
        let restore = state.restore;
        TAKEN.store(false, Ordering::Relaxed);
        // SAFETY: pairs with the `acquire` above.
        unsafe { critical_section::release(restore) };
    }

    unsafe fn write(bytes: &[u8]) {
        // SAFETY: called between `acquire` and `release`.
        let state = unsafe { &mut *STATE_CELL.0.get() };
        state.encoder.write(bytes, send);
    }
}
