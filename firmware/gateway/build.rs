//! Links the gateway with cortex-m-rt's `link.x` (which includes the
//! board's `memory.x`) and defmt's `defmt.x` (the log string table), and
//! embeds the table-signing public keys and the product id.
//!
//! `SHIELD_PUBLIC_KEY` names one or more public key files written by
//! `shieldc keygen` (one line each, `shield-ed25519-public <64 hex
//! digits>`; absolute paths, or relative to `firmware/gateway`), separated
//! like `PATH` (`:` on Unix). With them the gateway accepts only tables
//! signed with a matching secret key: a table with a security section is
//! verified with the key its key id names, one without with the first key
//! (key rotation: list the new key with the old one, then drop the old
//! one). Without any (a development build) signatures are not checked and
//! the gateway says so at boot. The keys land in `$OUT_DIR/public_key.rs`
//! as `PUBLIC_KEYS: &[[u8; 32]]`.
//!
//! `SHIELD_PRODUCT_ID` (a decimal `u32`, not 0) makes the gateway refuse
//! tables for another product (a security section whose product id is
//! neither 0 nor this one): `PRODUCT_ID: Option<u32>`.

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
    println!("cargo:rerun-if-env-changed=SHIELD_PRODUCT_ID");
    let mut keys = Vec::new();
    if let Some(list) = std::env::var_os("SHIELD_PUBLIC_KEY").filter(|v| !v.is_empty()) {
        for path in std::env::split_paths(&list) {
            println!("cargo:rerun-if-changed={}", path.display());
            match read_public_key(&path) {
                Ok(k) => keys.push(k),
                Err(e) => fail(&format!("SHIELD_PUBLIC_KEY={}: {e}", path.display())),
            }
        }
    }
    let product = match std::env::var("SHIELD_PRODUCT_ID") {
        Ok(v) if !v.is_empty() => match v.trim().parse::<u32>() {
            Ok(0) | Err(_) => fail(&format!(
                "SHIELD_PRODUCT_ID={v}: expected a decimal product id from 1 to {}",
                u32::MAX
            )),
            Ok(p) => format!("Some({p})"),
        },
        _ => "None".to_string(),
    };
    let list: Vec<String> = keys.iter().map(|k| format!("{k:?}")).collect();
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let text = format!(
        "/// The Ed25519 public keys tables must be signed with \
         (`SHIELD_PUBLIC_KEY` at build time); empty: signatures not checked.\n\
         pub const PUBLIC_KEYS: &[[u8; 32]] = &[{}];\n\
         /// The product id tables must be for (`SHIELD_PRODUCT_ID`); `None`: any.\n\
         pub const PRODUCT_ID: Option<u32> = {product};\n",
        list.join(", ")
    );
    std::fs::write(out.join("public_key.rs"), text).expect("write public_key.rs");
}

/// Stops the build with `message`.
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1)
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
