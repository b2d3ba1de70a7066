//! `cargo xtask cross`: builds shield-core for every supported Cortex-M
//! target, and the gateway firmware for the real board (STM32F407 with
//! bxCAN), so that the no_std crate is known to compile for each core and
//! the firmware for a real controller.

use crate::toolchain;

/// The bare-metal targets shield-core supports: Cortex-M0/M0+ (v6-M),
/// M3 (v7-M), M4F/M7F (v7E-M with FPU) and M33F (v8-M Mainline with FPU).
pub const TARGETS: [&str; 4] = [
    "thumbv6m-none-eabi",
    "thumbv7m-none-eabi",
    "thumbv7em-none-eabihf",
    "thumbv8m.main-none-eabihf",
];

/// Builds shield-core for [`TARGETS`] and the gateway for the STM32F407.
///
/// shield-core is built as a dependency package of the firmware workspace
/// (so that `core`, compiled from source on the Debian route, is shared with
/// the QEMU tests); its `defmt` feature is exercised by the gateway builds,
/// which enable it.
pub fn run() -> Result<(), String> {
    for target in TARGETS {
        println!(
            "cross: shield-core for {target} ({:?} route)",
            toolchain::route_for(target)
        );
        let mut cmd = toolchain::cargo_build(target)?;
        cmd.args(["--release", "-p", "shield-core"]);
        toolchain::run(&mut cmd)?;
    }
    build_real_board()?;
    println!("cross: shield-core builds for {}", TARGETS.join(", "));
    Ok(())
}

/// The gateway for the real board: STM32F407 (bxCAN1), Cortex-M4F; first
/// with `table-in-ram` (the table copied into the CCM RAM), then with
/// `dronecan` (the DroneCAN gateway mode, on the same two bxCAN ports),
/// then with `mavlink` (the MAVLink gateway mode: USART2 and USART3
/// instead of the CAN ports), then the default build, which is the one
/// left in the target directory.
pub fn build_real_board() -> Result<(), String> {
    let target = "thumbv7em-none-eabihf";
    for features in [
        "stm32f407,table-in-ram",
        "stm32f407,dronecan",
        "stm32f407,mavlink",
        "stm32f407",
    ] {
        println!("cross: gateway firmware for stm32f407, features {features}");
        let mut cmd = toolchain::cargo_build(target)?;
        cmd.args([
            "--release",
            "-p",
            "shield-gateway",
            "--no-default-features",
            "--features",
            features,
        ]);
        toolchain::run(&mut cmd)?;
        let elf = toolchain::firmware_binary(target, "shield-gateway");
        let fp = crate::qemu::elf::footprint(&crate::qemu::elf::read(&elf)?)?;
        println!(
            "cross: stm32f407 gateway ({features}): flash {} B, static RAM {} B",
            fp.flash, fp.static_ram
        );
    }
    Ok(())
}
