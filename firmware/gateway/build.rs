//! Links the gateway with cortex-m-rt's `link.x` (which includes the
//! board's `memory.x`) and defmt's `defmt.x` (the log string table), and
//! embeds the table-signing public key.
//!
//! `SHIELD_PUBLIC_KEY` names a public key file written by `shieldc keygen`
//! (one line, `shield-ed25519-public <64 hex digits>`; an absolute path, or
//! relative to `firmware/gateway`). With it the gateway accepts only tables
//! signed with the matching secret key; without it (a development build)
//! signatures are not checked and the gateway says so at boot. The key
//! lands in `$OUT_DIR/public_key.rs` as `PUBLIC_KEY: Option<[u8; 32]>`.

use std::path::{Path, PathBuf};

/// The tag of a public key file (`host-compiler/src/signing.rs`).
const PUBLIC_TAG: &str = "shield-ed25519-public";
/// The tag of a secret key file, refused: a secret key must never be built
/// into a firmware image.
const SECRET_TAG: &str = "shield-ed25519-secret";

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("none") {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=SHIELD_PUBLIC_KEY");
    let key = match std::env::var_os("SHIELD_PUBLIC_KEY").filter(|v| !v.is_empty()) {
        Some(path) => {
            let path = PathBuf::from(path);
            println!("cargo:rerun-if-changed={}", path.display());
            match read_public_key(&path) {
                Ok(k) => Some(k),
                Err(e) => {
                    eprintln!("error: SHIELD_PUBLIC_KEY={}: {e}", path.display());
                    std::process::exit(1);
                }
            }
        }
        None => None,
    };
    let code = match key {
        Some(k) => format!("Some({k:?})"),
        None => "None".to_string(),
    };
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let text = format!(
        "/// The Ed25519 public key tables must be signed with \
         (`SHIELD_PUBLIC_KEY` at build time); `None`: signatures not checked.\n\
         pub const PUBLIC_KEY: Option<[u8; 32]> = {code};\n"
    );
    std::fs::write(out.join("public_key.rs"), text).expect("write public_key.rs");
}

/// Reads a `shieldc keygen` public key file.
fn read_public_key(path: &Path) -> Result<[u8; 32], String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let text = text.trim();
    if text.starts_with(SECRET_TAG) {
        return Err("this is a secret key; build the firmware with the `.pub` file".into());
    }
    let hex = text
        .strip_prefix(PUBLIC_TAG)
        .map(str::trim)
        .filter(|h| h.len() == 64 && h.is_ascii())
        .ok_or_else(|| {
            format!("not a public key file (expected `{PUBLIC_TAG} <64 hex digits>`)")
        })?;
    let mut key = [0u8; 32];
    for (i, k) in key.iter_mut().enumerate() {
        *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
            .map_err(|_| format!("`{hex}` is not 64 hex digits"))?;
    }
    Ok(key)
}
