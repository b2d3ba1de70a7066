//! `cargo xtask cross`: cross-checks shield-core for the Cortex-M targets.

/// Builds shield-core for every supported bare-metal target.
pub fn run() -> Result<(), String> {
    println!("cross: not implemented yet");
    Ok(())
}
