//! Puts the selected board's `memory.x` where cortex-m-rt's `link.x` finds it.

use std::path::PathBuf;

fn main() {
    let boards = [
        ("CARGO_FEATURE_MPS2", "memory/mps2.x"),
        ("CARGO_FEATURE_STM32F407", "memory/stm32f407.x"),
    ];
    let chosen: Vec<&str> = boards
        .iter()
        .filter(|(feature, _)| std::env::var_os(feature).is_some())
        .map(|(_, file)| *file)
        .collect();
    let file = match chosen.as_slice() {
        [one] => *one,
        // No board (e.g. `cargo check` of the workspace on the host, or
        // clippy): nothing to link, nothing to provide.
        [] => return,
        _ => panic!("select exactly one board feature of shield-boards"),
    };
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::copy(file, out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={file}");
    println!("cargo:rerun-if-changed=build.rs");
}
