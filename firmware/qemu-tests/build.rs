//! Links the test binaries with cortex-m-rt's `link.x` (which includes the
//! board's `memory.x`, put on the search path by shield-boards).

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
