//! `cargo xtask qemu`: on-target tests under QEMU.

/// Runs the on-target test suites under QEMU.
pub fn run() -> Result<(), String> {
    println!("qemu: not implemented yet");
    Ok(())
}
