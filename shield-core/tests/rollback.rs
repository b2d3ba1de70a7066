//! The rollback scenario of issue 24 on the host: a newer table (security
//! version 2) and a genuine, correctly signed older one (version 1) under
//! a higher, even the largest, slot sequence. The newer one boots; with the
//! device's floor at 2 the older one is refused; the security version is
//! covered by the signature; keys are selected by their id.

use shield_core::crc32::crc32;
use shield_core::header::{flags, Header, HEADER_LEN};
use shield_core::security::{key_id, Security, SECURITY_LEN};
use shield_core::slot::{self, SlotError, SlotHeader, SlotId};
use shield_core::{writer, Table, TableError};

/// A test signing key (fixed seed).
fn keypair(seed: u8) -> salty::Keypair {
    salty::Keypair::from(&[seed; 32])
}

fn public(k: &salty::Keypair) -> [u8; 32] {
    k.public.to_bytes()
}

/// The example table with a security section of `version` for product
/// `product`, signed with `key` (its key id in the section).
fn release(version: u32, product: u32, key: &salty::Keypair) -> Vec<u8> {
    let security = Security {
        version,
        key_id: key_id(&public(key)),
        product_id: product,
    };
    let t = writer::with_security(&shield_core::example_table(), security).unwrap();
    sign(&t, key)
}

fn sign(table: &[u8], key: &salty::Keypair) -> Vec<u8> {
    let payload = writer::signing_payload(table).unwrap();
    let sig = key.sign(&payload).to_bytes();
    writer::attach_signature(table, &sig).unwrap()
}

/// What a device with `keys` and `floor` boots from slot images `a`, `b`:
/// each slot loaded at or above the floor and verified with the key its
/// table names, then `slot::choose`.
fn boot(a: &[u8], b: &[u8], floor: u32, keys: &[[u8; 32]]) -> Option<(SlotId, u32, u32)> {
    let load = |r| {
        let (h, t) = slot::load_at_least(r, floor)?;
        t.verify_signature_by_id(keys).map_err(SlotError::Table)?;
        Ok::<(SlotHeader, Table<'_>), SlotError>((h, t))
    };
    slot::choose(load(a), load(b)).map(|(id, h, t)| (id, h.sequence, t.security_version()))
}

#[test]
fn the_newer_security_version_boots_over_a_higher_sequence() {
    let key = keypair(1);
    let keys = [public(&key)];
    let (v1, v2) = (release(1, 0, &key), release(2, 0, &key));
    // The older, genuine table was reinstalled with a higher sequence.
    let (old, new) = (slot::image(5, &v1), slot::image(4, &v2));
    assert_eq!(boot(&old, &new, 0, &keys), Some((SlotId::B, 4, 2)));
    assert_eq!(boot(&new, &old, 0, &keys), Some((SlotId::A, 4, 2)));
    // Among equal security versions the sequence decides, as before.
    let newer_seq = slot::image(6, &v2);
    assert_eq!(boot(&new, &newer_seq, 0, &keys), Some((SlotId::B, 6, 2)));
    assert_eq!(
        boot(&newer_seq, &newer_seq, 0, &keys),
        Some((SlotId::A, 6, 2))
    );
}

#[test]
fn a_maximal_sequence_does_not_pin_an_old_table() {
    let key = keypair(1);
    let keys = [public(&key)];
    let (v1, v2) = (release(1, 0, &key), release(2, 0, &key));
    let pinned = slot::image(u32::MAX, &v1);
    let update = slot::image(1, &v2);
    assert_eq!(boot(&pinned, &update, 0, &keys), Some((SlotId::B, 1, 2)));
    assert_eq!(boot(&update, &pinned, 0, &keys), Some((SlotId::A, 1, 2)));
    // An unversioned table (security version 0) loses too.
    let plain = slot::image(u32::MAX, &sign(&shield_core::example_table(), &key));
    assert_eq!(boot(&plain, &update, 0, &keys), Some((SlotId::B, 1, 2)));
}

#[test]
fn the_older_table_is_refused_at_the_persisted_floor() {
    let key = keypair(1);
    let keys = [public(&key)];
    let (v1, v2) = (release(1, 0, &key), release(2, 0, &key));
    let old = slot::image(u32::MAX, &v1);
    assert_eq!(
        slot::load_at_least(&old, 2).map(|_| ()),
        Err(SlotError::Table(TableError::RolledBack))
    );
    // Alone (the newer slot erased or torn), it is still not booted: no
    // table at all rather than a rollback.
    let erased = [0xFFu8; 64];
    assert_eq!(boot(&old, &erased, 2, &keys), None);
    let mut torn = slot::image(7, &v2);
    let n = torn.len();
    torn[n - 3] ^= 1;
    assert_eq!(boot(&torn, &old, 2, &keys), None);
    // At the floor itself a table is accepted.
    assert_eq!(
        boot(&old, &slot::image(1, &v2), 2, &keys),
        Some((SlotId::B, 1, 2))
    );
    assert_eq!(
        boot(&old, &erased, 1, &keys),
        Some((SlotId::A, u32::MAX, 1))
    );
}

/// The table with its security version set to `version` and every CRC
/// fixed, the signature kept: what a forger without the key can make.
fn forge_version(signed: &[u8], version: u32) -> Vec<u8> {
    let mut out = signed.to_vec();
    let header = Header::parse(&out).unwrap();
    let body_end = HEADER_LEN + header.body_len as usize;
    let at = body_end - SECURITY_LEN;
    out[at..at + 4].copy_from_slice(&version.to_le_bytes());
    let crc = crc32(&out[HEADER_LEN..body_end]);
    out[12..16].copy_from_slice(&crc.to_le_bytes());
    let hcrc = crc32(&out[..28]);
    out[28..32].copy_from_slice(&hcrc.to_le_bytes());
    out
}

#[test]
fn the_security_version_is_signed() {
    let key = keypair(1);
    let keys = [public(&key)];
    let v1 = release(1, 0, &key);
    let forged = forge_version(&v1, 3);
    let t = Table::from_bytes(&forged).expect("the CRCs are right");
    assert_eq!(t.security_version(), 3);
    assert_eq!(
        t.verify_signature_by_id(&keys),
        Err(TableError::BadSignature)
    );
    // So a forged version cannot win the slot choice on a device that
    // verifies signatures.
    let v2 = slot::image(1, &release(2, 0, &key));
    assert_eq!(
        boot(&slot::image(9, &forged), &v2, 0, &keys),
        Some((SlotId::B, 1, 2))
    );
}

#[test]
fn keys_are_selected_by_their_id() {
    let (old_key, new_key, stranger) = (keypair(1), keypair(2), keypair(3));
    let keys = [public(&old_key), public(&new_key)];
    let by_new = release(2, 0, &new_key);
    let by_old = release(2, 0, &old_key);
    for t in [&by_new, &by_old] {
        assert_eq!(
            Table::from_bytes(t).unwrap().verify_signature_by_id(&keys),
            Ok(())
        );
    }
    // The old key retired: its tables are refused by id.
    let t = Table::from_bytes(&by_old).unwrap();
    assert_eq!(
        t.verify_signature_by_id(&keys[1..]),
        Err(TableError::UnknownKey)
    );
    // A stranger's table names a key the device does not have.
    let t = release(2, 0, &stranger);
    let t = Table::from_bytes(&t).unwrap();
    assert_eq!(t.verify_signature_by_id(&keys), Err(TableError::UnknownKey));
    // Naming a trusted key's id does not help without its secret: the
    // stranger signs a section that claims the new key.
    let claim = Security {
        version: 2,
        key_id: key_id(&keys[1]),
        product_id: 0,
    };
    let t = writer::with_security(&shield_core::example_table(), claim).unwrap();
    let t = sign(&t, &stranger);
    assert_eq!(
        Table::from_bytes(&t).unwrap().verify_signature_by_id(&keys),
        Err(TableError::BadSignature)
    );
    // A table without a section (from before key ids) uses the first key.
    let plain = sign(&shield_core::example_table(), &old_key);
    let t = Table::from_bytes(&plain).unwrap();
    assert_eq!(t.verify_signature_by_id(&keys), Ok(()));
    assert_eq!(
        t.verify_signature_by_id(&keys[1..]),
        Err(TableError::BadSignature)
    );
    assert_eq!(t.verify_signature_by_id(&[]), Err(TableError::UnknownKey));
}

#[test]
fn product_ids_are_checked() {
    let key = keypair(1);
    let for_7 = Table::from_bytes(&release(2, 7, &key)).map(|t| t.security());
    assert_eq!(for_7.unwrap().map(|s| s.product_id), Some(7));
    let bytes = release(2, 7, &key);
    let t = Table::from_bytes(&bytes).unwrap();
    assert_eq!(t.check_product(7), Ok(()));
    assert_eq!(t.check_product(8), Err(TableError::WrongProduct));
    // Product 0: any product.
    let any = release(2, 0, &key);
    assert_eq!(Table::from_bytes(&any).unwrap().check_product(8), Ok(()));
}

#[test]
fn tables_without_a_section_are_unchanged_and_sections_are_strict() {
    let plain = shield_core::example_table();
    let h = Header::parse(&plain).unwrap();
    assert_eq!(h.flags & flags::SECURITY, 0);
    let t = Table::from_bytes(&plain).unwrap();
    assert_eq!((t.security(), t.security_version()), (None, 0));
    // Adding a section appends exactly 12 bytes to the body; the bytes
    // before them are the plain body.
    let s = Security {
        version: 1,
        key_id: 0,
        product_id: 0,
    };
    let with = writer::with_security(&plain, s).unwrap();
    assert_eq!(with.len(), plain.len() + SECURITY_LEN);
    assert_eq!(with[HEADER_LEN..plain.len()], plain[HEADER_LEN..]);
    // Replacing a section keeps one section.
    let again = writer::with_security(&with, Security { version: 5, ..s }).unwrap();
    assert_eq!(again.len(), with.len());
    assert_eq!(Table::from_bytes(&again).unwrap().security_version(), 5);
    // The flag without the section, or the section without the flag.
    let set_flag = |bytes: &[u8], on: bool| {
        let mut h = Header::parse(bytes).unwrap();
        h.flags = if on {
            h.flags | flags::SECURITY
        } else {
            h.flags & !flags::SECURITY
        };
        let mut out = bytes.to_vec();
        out[..HEADER_LEN].copy_from_slice(&h.to_bytes());
        out
    };
    assert_eq!(
        Table::from_bytes(&set_flag(&plain, true)).unwrap_err(),
        TableError::SectionMismatch
    );
    assert_eq!(
        Table::from_bytes(&set_flag(&with, false)).unwrap_err(),
        TableError::Malformed
    );
}
