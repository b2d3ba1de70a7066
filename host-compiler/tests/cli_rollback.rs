//! Anti-rollback (issue 24) through the `shieldc` binary: `compile
//! --security-version` writes the signed security section, `inspect` shows
//! it and never claims an unverified signature, and the tables it writes
//! behave on the slots as the firmware's boot and `shieldc flash`'s plan
//! require: the newer security version boots over an older genuine table
//! with a higher (even the largest) sequence, and the older one is refused
//! at a floor of 2.

mod cli_support;

use cli_support::{shieldc, text, tmp};
use host_compiler::flash::plan::{self, SlotState};
use host_compiler::flash::FlashError;
use shield_core::crc32::crc32;
use shield_core::header::{flags, Header, HEADER_LEN};
use shield_core::security::{key_id, SECURITY_LEN};
use shield_core::slot::{self, SlotError, SlotId};
use shield_core::{Table, TableError};

const SUITE: &str = "cli_rollback";

const MODEL: &str = "mdp
module m
  x : [0..2] init 0;
  [go]   x<2 -> (x'=x+1);
  [stay] true -> true;
endmodule
label \"bad\" = x=2;
";

fn path(name: &str) -> String {
    tmp(SUITE, name).to_string_lossy().into_owned()
}

/// A key pair from `shieldc keygen`: (secret, public) file paths.
fn keygen(name: &str) -> (String, String) {
    let base = path(name);
    let o = shieldc(&["keygen", "-o", &base, "--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    (format!("{base}.secret"), format!("{base}.pub"))
}

/// `shieldc compile` of [`MODEL`] with `extra` options, into `name`.
fn compile(name: &str, extra: &[&str]) -> (String, Vec<u8>) {
    let model = path("m.prism");
    std::fs::write(&model, MODEL).unwrap();
    let out = path(name);
    let mut args = vec![
        "compile",
        "--model",
        &model,
        "--formula",
        "G !bad",
        "--fail-safe",
        "stay",
        "-o",
        &out,
    ];
    args.extend_from_slice(extra);
    let o = shieldc(&args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let bytes = std::fs::read(&out).unwrap();
    (out, bytes)
}

fn inspect_json(table: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let mut args = vec!["inspect", table, "--json"];
    args.extend_from_slice(extra);
    let o = shieldc(&args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let v = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
    (o.status.code(), v, text(&o))
}

/// The table with its security version changed to `version` and its CRCs
/// fixed, the signature left as it was: a forgery without the key.
fn forge(signed: &[u8], version: u32) -> Vec<u8> {
    let mut out = signed.to_vec();
    let h = Header::parse(&out).unwrap();
    let end = HEADER_LEN + h.body_len as usize;
    out[end - SECURITY_LEN..end - SECURITY_LEN + 4].copy_from_slice(&version.to_le_bytes());
    let body_crc = crc32(&out[HEADER_LEN..end]);
    out[12..16].copy_from_slice(&body_crc.to_le_bytes());
    let header_crc = crc32(&out[..28]);
    out[28..32].copy_from_slice(&header_crc.to_le_bytes());
    out
}

#[test]
fn compile_writes_the_signed_security_section_and_inspect_shows_it() {
    let (secret, public) = keygen("release");
    let (v2_path, v2) = compile(
        "v2.bin",
        &[
            "--security-version",
            "2",
            "--product-id",
            "7",
            "--sign",
            &secret,
        ],
    );
    let t = Table::from_bytes(&v2).unwrap();
    let pk = host_compiler::signing::read_public(std::path::Path::new(&public)).unwrap();
    let s = t.security().expect("a security section");
    assert_eq!((s.version, s.key_id, s.product_id), (2, key_id(&pk), 7));
    assert_eq!(t.verify_signature_by_id(&[pk]), Ok(()));

    let (code, v, all) = inspect_json(&v2_path, &[]);
    assert_eq!(code, Some(0), "{all}");
    assert_eq!(v["signed"], true, "{all}");
    assert_eq!(v["signature"], "not verified", "{all}");
    assert_eq!(v["security"]["version"], 2, "{all}");
    assert_eq!(v["security"]["product_id"], 7, "{all}");
    assert_eq!(
        v["security"]["key_id"],
        format!("{:08x}", key_id(&pk)),
        "{all}"
    );
    let (code, v, all) = inspect_json(&v2_path, &["--public-key", &public]);
    assert_eq!(code, Some(0), "{all}");
    assert_eq!(v["signature"], "verified", "{all}");
    let o = shieldc(&["inspect", &v2_path]);
    let all = text(&o);
    assert!(
        all.contains("security version 2, key id") && all.contains("product 7"),
        "{all}"
    );
    assert!(all.contains("not verified"), "{all}");

    // Without the options: no section, no flag, inspect says so.
    let (plain_path, plain) = compile("plain.bin", &[]);
    let h = Header::parse(&plain).unwrap();
    assert_eq!(h.flags & flags::SECURITY, 0);
    let (code, v, all) = inspect_json(&plain_path, &[]);
    assert_eq!(code, Some(0), "{all}");
    assert_eq!(v["security"], serde_json::Value::Null, "{all}");
    assert_eq!(
        (v["signed"].clone(), v["signature"].clone()),
        (false.into(), "none".into())
    );
    // The section is the only difference: the plain body is a prefix.
    let (_, unsigned_v0) = compile("v0.bin", &["--security-version", "0"]);
    assert_eq!(unsigned_v0.len(), plain.len() + SECURITY_LEN);
    assert_eq!(unsigned_v0[HEADER_LEN..plain.len()], plain[HEADER_LEN..]);
    // Product id 0 would mean "any": refused as an option value.
    let o = shieldc(&["compile", "--product-id", "0", "-o", &path("x.bin")]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn a_forged_signature_is_not_verified_without_a_key_and_bad_with_it() {
    let (secret, public) = keygen("forge");
    let (_, v1) = compile("f1.bin", &["--security-version", "1", "--sign", &secret]);
    let forged = forge(&v1, 5);
    let forged_path = path("forged.bin");
    std::fs::write(&forged_path, &forged).unwrap();
    // The CRCs are right, so the table loads; nothing is claimed about it.
    let (code, v, all) = inspect_json(&forged_path, &[]);
    assert_eq!(code, Some(0), "{all}");
    assert_eq!(v["signed"], true, "{all}");
    assert_eq!(v["signature"], "not verified", "{all}");
    assert_eq!(v["security"]["version"], 5, "{all}");
    // With the key: BAD, exit 2, and the report still printed.
    let (code, v, all) = inspect_json(&forged_path, &["--public-key", &public]);
    assert_eq!(code, Some(2), "{all}");
    assert_eq!(v["signature"], "BAD", "{all}");
    assert!(all.contains("BAD signature"), "{all}");
    let o = shieldc(&["inspect", &forged_path, "--public-key", &public]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(
        all.contains("signature        BAD: the signature does not verify"),
        "{all}"
    );
    // Another key than the table's: BAD, naming the key ids.
    let (_, other_public) = keygen("other");
    let v1_path = path("f1.bin");
    let o = shieldc(&["inspect", &v1_path, "--public-key", &other_public]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(2), "{all}");
    assert!(all.contains("the table names key id"), "{all}");
}

#[test]
fn the_newer_security_version_boots_and_the_older_is_refused() {
    let (secret, public) = keygen("boot");
    let pk = host_compiler::signing::read_public(std::path::Path::new(&public)).unwrap();
    let (_, v1) = compile("b1.bin", &["--security-version", "1", "--sign", &secret]);
    let (_, v2) = compile("b2.bin", &["--security-version", "2", "--sign", &secret]);
    // The device's boot: each slot at or above the floor and verified by
    // the key its table names, then the choice.
    let boot = |a: &[u8], b: &[u8], floor: u32| {
        let load = |r| {
            let (h, t) = slot::load_at_least(r, floor)?;
            t.verify_signature_by_id(&[pk]).map_err(SlotError::Table)?;
            Ok((h, t))
        };
        slot::choose(load(a), load(b)).map(|(id, h, t)| (id, h.sequence, t.security_version()))
    };
    // The older genuine table reinstalled with a higher sequence, then
    // with the largest: the newer one boots.
    for seq in [9, u32::MAX] {
        let (old, new) = (slot::image(seq, &v1), slot::image(3, &v2));
        assert_eq!(
            boot(&old, &new, 0),
            Some((SlotId::B, 3, 2)),
            "sequence {seq}"
        );
        assert_eq!(
            boot(&new, &old, 0),
            Some((SlotId::A, 3, 2)),
            "sequence {seq}"
        );
        // Alone at a floor of 2, the older one is refused.
        assert_eq!(boot(&old, &[0xFF; 64], 2), None);
        assert_eq!(
            slot::load_at_least(&old, 2).map(|_| ()),
            Err(SlotError::Table(TableError::RolledBack))
        );
    }
    // `shieldc flash`'s plan on the same slots: a u32::MAX sequence does
    // not pin the target (version 2 is written and wins), and writing
    // version 1 over a running version 2 is refused.
    let pinned = SlotState::of(&slot::image(u32::MAX, &v1));
    let erased = SlotState::of(&[0xFF; 64]);
    let c = plan::choose(&pinned, &erased, None, 2).unwrap();
    assert_eq!((c.slot, c.sequence), (SlotId::B, u32::MAX));
    let written = slot::image(c.sequence, &v2);
    assert_eq!(
        boot(&slot::image(u32::MAX, &v1), &written, 0),
        Some((SlotId::B, u32::MAX, 2))
    );
    let running = SlotState::of(&written);
    let e = plan::choose(&pinned, &running, None, 1).unwrap_err();
    assert!(
        matches!(
            e,
            FlashError::Rollback {
                table: 1,
                running: 2
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains(
            "refusing a rollback: the table has security version 1, below security version 2"
        ),
        "{e}"
    );
}
