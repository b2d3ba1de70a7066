//! Board support of the shield firmware.
//!
//! One feature selects the board (and with it the `memory.x` that the linker
//! uses):
//!
//! | feature      | board                      | core        | target                   |
//! |--------------|----------------------------|-------------|--------------------------|
//! | `mps2-an386` | ARM MPS2 + AN386 (QEMU)    | Cortex-M4F  | `thumbv7em-none-eabihf`  |
//! | `mps2-an385` | ARM MPS2 + AN385 (QEMU)    | Cortex-M3   | `thumbv7m-none-eabi`     |
//! | `stm32f407`  | STM32F407 with bxCAN1      | Cortex-M4F  | `thumbv7em-none-eabihf`  |
//!
//! Every board provides the same things to the firmware: the two flash
//! slots of the shield table ([`regions::slot_a`], [`regions::slot_b`]), the
//! anti-rollback record ([`security_record`]), a monotonic millisecond clock with
//! an `embedded-hal` 1.0 `DelayNs` (MPS2: the FPGA counter; STM32: SysTick), an `OutputPin` for the intervention
//! indicator, and a CAN port of `embedded-can` frames (on the QEMU boards:
//! SLCAN over the CMSDK UART; on the STM32: bxCAN) for each of the two
//! buses; with the `raw-uart` feature (the MAVLink gateway) two raw byte
//! UARTs with the `embedded-hal-nb` serial traits instead (MPS2: UART0 and
//! UART2; STM32F407: USART2 and USART3).
#![no_std]

#[cfg(all(target_os = "none", any(feature = "mps2", feature = "stm32f407")))]
pub mod regions;

#[cfg(all(target_os = "none", any(feature = "mps2", feature = "stm32f407")))]
pub mod security_record;

#[cfg(all(target_os = "none", feature = "mps2"))]
pub mod mps2;

#[cfg(all(target_os = "none", feature = "stm32f407"))]
pub mod stm32f4;

#[cfg(all(target_os = "none", feature = "stm32f407"))]
pub mod clock;

/// Milliseconds since the board's clock started (for log time stamps).
#[cfg(all(target_os = "none", feature = "stm32f407", not(feature = "mps2")))]
pub use clock::millis;
/// Milliseconds since the board's clock started (for log time stamps).
#[cfg(all(target_os = "none", feature = "mps2"))]
pub use mps2::millis;

pub mod can;

#[cfg(all(target_os = "none", any(feature = "mps2", feature = "stm32f407")))]
pub mod stack;

/// The name of the board this crate was built for.
pub const BOARD: &str = if cfg!(feature = "mps2-an386") {
    "mps2-an386 (Cortex-M4F)"
} else if cfg!(feature = "mps2-an385") {
    "mps2-an385 (Cortex-M3)"
} else if cfg!(feature = "stm32f407") {
    "stm32f407 (Cortex-M4F, bxCAN)"
} else {
    "none"
};
