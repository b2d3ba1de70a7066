//! Installing what a fresh machine lacks.

use crate::util::{command_exists, Cmd};

/// Debian packages of the Arm build route: a Rust toolchain with the `core`
/// sources (for `-Zbuild-std`), the linker and the emulator.
const APT_PACKAGES: [&str; 5] = [
    "rustc-web",
    "cargo-web",
    "rust-web-src",
    "lld",
    "qemu-system-arm",
];

/// Installs the missing [`APT_PACKAGES`] when running as root on a Debian
/// machine; elsewhere it only says what is missing.
pub fn ensure_system_packages() -> Result<(), String> {
    if !command_exists("dpkg-query") {
        println!("setup: not a Debian system; install lld and qemu-system-arm yourself");
        return Ok(());
    }
    let missing: Vec<&str> = APT_PACKAGES
        .iter()
        .copied()
        .filter(|p| {
            let out = Cmd::new("dpkg-query")
                .args(["-W", "-f=${Status}", p])
                .output();
            !out.is_some_and(|s| s.contains("install ok installed"))
        })
        .collect();
    if missing.is_empty() {
        println!(
            "setup: system packages present ({})",
            APT_PACKAGES.join(", ")
        );
        return Ok(());
    }
    let root = Cmd::new("id")
        .args(["-u"])
        .output()
        .map(|s| s.trim() == "0");
    if root != Some(true) {
        return Err(format!(
            "missing packages {}: run `sudo apt-get install {}`",
            missing.join(" "),
            missing.join(" ")
        ));
    }
    println!("setup: installing {} with apt-get", missing.join(", "));
    let updated = Cmd::new("apt-get")
        .args(["update", "-qq"])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .status_ok();
    if !updated {
        return Err("apt-get update failed".into());
    }
    let ok = Cmd::new("apt-get")
        .args(["install", "-y", "-qq", "--no-install-recommends"])
        .args(&missing)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .status_ok();
    if ok {
        Ok(())
    } else {
        Err(format!("apt-get install {} failed", missing.join(" ")))
    }
}
