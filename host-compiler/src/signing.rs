//! Ed25519 keys and signed tables.
//!
//! Key files are text, one line: `shield-ed25519-secret <64 hex digits>`
//! (the 32-byte seed) or `shield-ed25519-public <64 hex digits>`. The
//! firmware is built with the public key; `shieldc compile --sign` and
//! `shieldc sign` append the signature trailer of the table format.

use std::path::{Path, PathBuf};

use ed25519_compact::{KeyPair, Noise, Seed};

const SECRET_TAG: &str = "shield-ed25519-secret";
const PUBLIC_TAG: &str = "shield-ed25519-public";

/// Why a key could not be used.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum SigningError {
    /// A key file could not be read or written.
    #[error("{path}: {source}")]
    #[diagnostic(code(shieldc::key_io))]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A key file is not in the expected format.
    #[error("{path}: not a shield {kind} key (expected `{tag} <64 hex digits>`)")]
    #[diagnostic(code(shieldc::key_format))]
    Format {
        /// The file.
        path: PathBuf,
        /// "secret" or "public".
        kind: &'static str,
        /// The expected tag.
        tag: &'static str,
    },
    /// The table to sign is not a valid table.
    #[error("cannot sign: {0}")]
    #[diagnostic(code(shieldc::sign_table))]
    Table(#[from] shield_core::TableError),
}

/// A fresh key pair from the operating system's random number generator.
pub fn generate() -> KeyPair {
    KeyPair::from_seed(Seed::generate())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex32(s: &str) -> Option<[u8; 32]> {
    let s = s.trim();
    if s.len() != 64 || !s.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

/// The text of a secret key file.
pub fn secret_key_text(pair: &KeyPair) -> String {
    format!("{SECRET_TAG} {}\n", hex(pair.sk.seed().as_ref()))
}

/// The text of a public key file.
pub fn public_key_text(public: &[u8; 32]) -> String {
    format!("{PUBLIC_TAG} {}\n", hex(public))
}

fn read(path: &Path) -> Result<String, SigningError> {
    std::fs::read_to_string(path).map_err(|source| SigningError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn parse_tagged(text: &str, tag: &str) -> Option<[u8; 32]> {
    let rest = text.trim().strip_prefix(tag)?;
    unhex32(rest)
}

/// Reads a secret key file.
pub fn read_secret(path: &Path) -> Result<KeyPair, SigningError> {
    let seed = parse_tagged(&read(path)?, SECRET_TAG).ok_or(SigningError::Format {
        path: path.to_path_buf(),
        kind: "secret",
        tag: SECRET_TAG,
    })?;
    Ok(KeyPair::from_seed(Seed::new(seed)))
}

/// Reads a public key file (a secret key file is accepted too: its public half is used).
pub fn read_public(path: &Path) -> Result<[u8; 32], SigningError> {
    let text = read(path)?;
    if let Some(pk) = parse_tagged(&text, PUBLIC_TAG) {
        return Ok(pk);
    }
    if text.trim_start().starts_with(SECRET_TAG) {
        return Ok(*read_secret(path)?.pk);
    }
    Err(SigningError::Format {
        path: path.to_path_buf(),
        kind: "public",
        tag: PUBLIC_TAG,
    })
}

/// A key id ([`shield_core::security::key_id`]) as `shieldc` prints it:
/// 8 hex digits.
pub fn key_id_text(id: u32) -> String {
    format!("{id:08x}")
}

/// A security section as JSON: `{"version", "key_id", "product_id"}`
/// (key id as 8 hex digits, `null` while unsigned; product id `null` for
/// any product).
pub fn security_json(s: &shield_core::Security) -> serde_json::Value {
    serde_json::json!({
        "version": s.version,
        "key_id": (s.key_id != 0).then(|| key_id_text(s.key_id)),
        "product_id": (s.product_id != 0).then_some(s.product_id),
    })
}

/// A security section as one line of text.
pub fn security_text(s: &shield_core::Security) -> String {
    format!(
        "security version {}, key id {}, product {}",
        s.version,
        if s.key_id == 0 {
            "none (unsigned)".to_string()
        } else {
            key_id_text(s.key_id)
        },
        if s.product_id == 0 {
            "any".to_string()
        } else {
            s.product_id.to_string()
        }
    )
}

/// Signs a table: sets the SIGNED flag and appends the signature trailer.
/// A table that is already signed is re-signed. A table with a security
/// section gets the key's id ([`shield_core::security::key_id`]) in it
/// first, so that a device trusting several keys picks this one.
pub fn sign_table(table: &[u8], pair: &KeyPair) -> Result<Vec<u8>, SigningError> {
    let loaded = shield_core::Table::from_bytes(table)?;
    let unsigned = &table[..shield_core::HEADER_LEN + loaded.header().body_len as usize];
    let with_id;
    let unsigned = match loaded.security() {
        Some(security) => {
            let key_id = shield_core::security::key_id(&pair.pk);
            // `with_security` takes the whole table and drops a signature.
            with_id = shield_core::writer::with_security(
                table,
                shield_core::Security { key_id, ..security },
            )?;
            &with_id[..]
        }
        None => unsigned,
    };
    let payload = shield_core::writer::signing_payload(unsigned)?;
    let signature = pair.sk.sign(&payload, Some(Noise::generate()));
    let mut out = payload;
    out.extend_from_slice(signature.as_ref());
    shield_core::Table::from_bytes_signed(&out, &pair.pk)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_table_verifies_and_tampering_is_caught() {
        let table = shield_core::example_table();
        let pair = generate();
        let signed = sign_table(&table, &pair).unwrap();
        let t = shield_core::Table::from_bytes(&signed).unwrap();
        assert!(t.verify_signature(&pair.pk).is_ok());
        // Another key is refused.
        let other = generate();
        assert_eq!(
            t.verify_signature(&other.pk),
            Err(shield_core::TableError::BadSignature)
        );
        // Any single changed byte is refused (CRC or signature).
        for i in 0..signed.len() {
            let mut bad = signed.clone();
            bad[i] ^= 0x5a;
            assert!(
                shield_core::Table::from_bytes_signed(&bad, &pair.pk).is_err(),
                "byte {i}"
            );
        }
        // Re-signing a signed table works.
        assert!(sign_table(&signed, &other).is_ok());
    }

    #[test]
    fn signing_writes_the_key_id_into_the_security_section() {
        let plain = shield_core::example_table();
        let security = shield_core::Security {
            version: 4,
            key_id: 0,
            product_id: 9,
        };
        let table = shield_core::writer::with_security(&plain, security).unwrap();
        let (first, second) = (generate(), generate());
        let signed = sign_table(&table, &first).unwrap();
        let t = shield_core::Table::from_bytes(&signed).unwrap();
        let want = shield_core::Security {
            key_id: shield_core::security::key_id(&first.pk),
            ..security
        };
        assert_eq!(t.security(), Some(want));
        assert_eq!(t.verify_signature_by_id(&[*second.pk, *first.pk]), Ok(()));
        // Re-signed with another key: that key's id.
        let resigned = sign_table(&signed, &second).unwrap();
        let t = shield_core::Table::from_bytes(&resigned).unwrap();
        assert_eq!(
            t.security().map(|s| s.key_id),
            Some(shield_core::security::key_id(&second.pk))
        );
        assert_eq!(t.verify_signature_by_id(&[*first.pk, *second.pk]), Ok(()));
        // A table without the section is signed as before (no section added).
        let t = sign_table(&plain, &first).unwrap();
        assert_eq!(shield_core::Table::from_bytes(&t).unwrap().security(), None);
        assert_eq!(t.len(), plain.len() + 64);
    }

    #[test]
    fn key_files_round_trip() {
        let pair = generate();
        let dir = std::env::temp_dir().join(format!("shieldc-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let sk = dir.join("k.secret");
        let pk = dir.join("k.pub");
        std::fs::write(&sk, secret_key_text(&pair)).unwrap();
        std::fs::write(&pk, public_key_text(&pair.pk)).unwrap();
        assert_eq!(*read_secret(&sk).unwrap().pk, *pair.pk);
        assert_eq!(read_public(&pk).unwrap(), *pair.pk);
        assert_eq!(read_public(&sk).unwrap(), *pair.pk);
        std::fs::write(&pk, "nonsense").unwrap();
        assert!(matches!(read_public(&pk), Err(SigningError::Format { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }
}
