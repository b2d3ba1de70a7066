//! Volatile access to the memory-mapped registers of the MPS2 peripherals.

/// A 32-bit register at a fixed address.
#[derive(Clone, Copy)]
pub(crate) struct Reg(usize);

impl Reg {
    /// The register at `base + offset`.
    pub(crate) const fn at(base: usize, offset: usize) -> Self {
        Reg(base + offset)
    }

    pub(crate) fn read(self) -> u32 {
        // SAFETY: every `Reg` is built from a peripheral base address of the
        // MPS2 memory map (AN385/AN386 application notes) plus a register
        // offset of that peripheral: a valid, aligned, always-mapped device
        // register. Volatile, because reads have side effects (the UART's
        // data register pops the receive buffer).
        unsafe { core::ptr::read_volatile(core::ptr::with_exposed_provenance::<u32>(self.0)) }
    }

    pub(crate) fn write(self, value: u32) {
        // SAFETY: as in `read`; writes to these device registers only affect
        // the peripheral, never memory Rust owns.
        unsafe {
            core::ptr::write_volatile(core::ptr::with_exposed_provenance_mut::<u32>(self.0), value)
        }
    }
}
