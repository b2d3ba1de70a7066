//! Links the gateway with cortex-m-rt's `link.x` (which includes the
//! board's `memory.x`) and defmt's `defmt.x` (the log string table).

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
