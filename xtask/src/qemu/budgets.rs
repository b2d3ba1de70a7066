//! The firmware budgets the qemu stage enforces: flash and RAM of the test
//! firmware and of the gateway image (signature verification included),
//! and the step path's code size.

use super::*;
/// Prints the flash/RAM footprint of the test firmware.
pub(super) fn report_footprint(board: Board) -> Result<String, String> {
    let path: PathBuf = toolchain::firmware_binary(board.target, "shield-check");
    let fp = elf::footprint(&elf::read(&path)?)?;
    Ok(format!(
        "shield-check: flash {} B, static RAM {} B",
        fp.flash, fp.static_ram
    ))
}

/// Flash budget of the whole gateway image (without the table), Ed25519
/// signature verification included. It was 32 KiB (issue 24's target)
/// until the gateway became a two-bus interposer (issue 23): the second
/// port, the per-bus queues and the health frame, the CMSDK watchdog and
/// bus-off counting do not fit into the 36 B the M4F image had left
/// (32 732 B), so the budget is 40 KiB, which leaves room for the
/// data-driven fail-safe record the same issue adds. Every board the
/// gateway targets has far more flash (STM32F407: 1 MiB; the gateway's
/// FLASH region is 640 KiB), so this guards growth, not a device limit.
pub(super) const GATEWAY_FLASH_MAX: u64 = 40 * 1024;
/// Flash budget of the gateway built with its `dronecan` feature (CAN and
/// DroneCAN bindings; the car image's budget is [`GATEWAY_FLASH_MAX`]):
/// the CAN image plus the DroneCAN link (reassembly router, transfer CRC,
/// re-splitting of rewritten commands) and its service path: 44.5 KiB
/// measured with the first DroneCAN gateway (issue 19), so 48 KiB.
pub(super) const DRONECAN_FLASH_MAX: u64 = 48 * 1024;
/// Flash budget of the gateway built with its `mavlink` feature (MAVLink
/// tables only, two raw byte UARTs instead of the CAN ports, the MAVLink
/// parser and writer, `MavlinkLink`): measured with the first MAVLink
/// gateway (issue 19) at 39 632 B on the M4F and 38 984 B on the M3
/// (about the CAN image's size: the SLCAN ports, status and health frames
/// and the CAN fail-safe replacer are left out), so 44 KiB: about 14 %
/// over the larger. Its RAM budget is [`GATEWAY_RAM_MAX`] (measured peak
/// 8 292 B on the M4F, 8 372 B on the M3).
pub(super) const MAVLINK_FLASH_MAX: u64 = 44 * 1024;
/// Symbols of the signature verifier (mangled-name fragments): salty, its
/// Cortex-M4 assembly field arithmetic (`fe25519_*`), shield-core's
/// `ed25519` module and the gateway's `boot::verify`, into which LTO
/// inlines the rest of it.
pub(super) const VERIFIER_SYMBOLS: &[&str] = &[
    "5salty",
    "fe25519_",
    "11shield_core7ed25519",
    "4boot6verify",
];
/// RAM budget of the gateway: static RAM plus the stack high-water mark,
/// at boot (table, signature and binding checked) and in service. It was
/// 8 KiB until issue 23: binding format 3's message descriptors (AUTOSAR
/// data-ID lists, counter-check state: +456 B of `Gateway`), the four
/// per-bus queues and the boot-time check of the signed fail-safe record
/// took the Cortex-M3 boot peak to 8.4 KiB (M4F: 7.2 KiB), so the budget is
/// 12 KiB. The boards have 64 KiB (MPS2) and 128 KiB (STM32F407) of RAM:
/// this guards growth, not a device limit.
pub(super) const GATEWAY_RAM_MAX: u64 = 12 * 1024;
/// Code budget of the step path (`observe` + `filter`).
pub(super) const STEP_CODE_MAX: u64 = 2 * 1024;

/// The gateway's flash/RAM and the step path's code size, against budgets
/// (`peak_ram`: the largest RAM use measured by the gateway tests).
pub(super) fn gateway_footprint(elf_path: &Path, peak_ram: u64) -> Result<String, String> {
    let bytes = elf::read(elf_path)?;
    let fp = elf::footprint(&bytes)?;
    let observe = elf::function(&bytes, "6Shield7observe")?;
    let filter = elf::function(&bytes, "6Shield6filter")?;
    let step = observe.len() + filter.len();
    let verifier = elf::symbols_size(&bytes, VERIFIER_SYMBOLS)?;
    let summary = format!(
        "flash {} B (budget {GATEWAY_FLASH_MAX}) including Ed25519 verification ({verifier} B), \
         RAM {} B peak (static {} + stack; budget {GATEWAY_RAM_MAX}), step path {} B \
         (observe {} + filter {}, budget {STEP_CODE_MAX})",
        fp.flash,
        peak_ram,
        fp.static_ram,
        step,
        observe.len(),
        filter.len()
    );
    println!("  gateway size: {summary}");
    if fp.flash > GATEWAY_FLASH_MAX
        || verifier == 0
        || peak_ram > GATEWAY_RAM_MAX
        || peak_ram == 0
        || step > STEP_CODE_MAX
    {
        Err(format!("over budget: {summary}"))
    } else {
        Ok(summary)
    }
}
