//! A corrupted table is rejected with the right error, never a panic.

mod common;

use proptest::prelude::*;
use shield_core::header::{Header, HEADER_LEN};
use shield_core::{Shield, Table, TableError};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Any single flipped bit is detected: the magic, the header CRC or
    /// the body CRC catches it.
    #[test]
    fn every_single_bit_flip_is_rejected(body in common::arb_body()) {
        let bytes = common::encode(&body);
        prop_assert!(Table::from_bytes(&bytes).is_ok());
        for bit in 0..bytes.len() * 8 {
            let mut bad = bytes.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            let err = Table::from_bytes(&bad).unwrap_err();
            let byte = bit / 8;
            let want = if byte < 4 {
                TableError::BadMagic
            } else if byte < HEADER_LEN {
                TableError::HeaderCrc
            } else {
                TableError::BodyCrc
            };
            prop_assert_eq!(err, want, "bit {}", bit);
        }
    }

    /// Every truncation is `Truncated`; extra bytes are `TrailingBytes`
    /// (and accepted by `from_prefix`).
    #[test]
    fn truncation_and_trailing_bytes(body in common::arb_body(), extra in 1usize..8) {
        let bytes = common::encode(&body);
        for len in 0..bytes.len() {
            prop_assert_eq!(Table::from_bytes(&bytes[..len]).unwrap_err(), TableError::Truncated);
        }
        let mut longer = bytes.clone();
        longer.extend(std::iter::repeat_n(0xFF, extra));
        prop_assert_eq!(Table::from_bytes(&longer).unwrap_err(), TableError::TrailingBytes);
        prop_assert!(Table::from_prefix(&longer).is_ok());
    }

    /// Body bytes changed behind a recomputed CRC (a buggy or hostile
    /// writer) never panic the loader; when the loader accepts them, the
    /// step path stays in range for every state and proposal.
    #[test]
    fn resealed_garbage_never_panics(
        body in common::arb_body(),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
    ) {
        let bytes = common::encode(&body);
        let mut bad = bytes.clone();
        let body_len = bad.len() - HEADER_LEN;
        for (at, v) in edits {
            bad[HEADER_LEN + at % body_len] = v;
        }
        let mut header = Header::parse(&bad).unwrap();
        header.body_crc = shield_core::crc32::crc32(&bad[HEADER_LEN..]);
        bad[..HEADER_LEN].copy_from_slice(&header.to_bytes());
        let loaded = Table::from_bytes(&bad);
        if let Ok(table) = &loaded {
            let k = table.num_actions();
            let mut shield = Shield::new(table);
            for s in 0..table.num_states() + 2 {
                shield.observe(s);
                for p in 0..k + 2 {
                    let d = shield.filter(p);
                    prop_assert!((d.action as u32) < k);
                }
            }
        }
    }
}

#[test]
fn wrong_version_is_reported() {
    let bytes = shield_core::example_table();
    // Version 1 (the layout before the precomputed step) and a future
    // version are both refused.
    for version in [1, shield_core::header::FORMAT_VERSION + 1] {
        let mut header = Header::parse(&bytes).unwrap();
        header.version = version;
        let mut bad = bytes.clone();
        bad[..HEADER_LEN].copy_from_slice(&header.to_bytes());
        assert_eq!(
            Table::from_bytes(&bad).unwrap_err(),
            TableError::UnsupportedVersion(version)
        );
    }
}

#[test]
fn unknown_flags_are_reported() {
    let bytes = shield_core::example_table();
    let mut header = Header::parse(&bytes).unwrap();
    header.flags |= 1 << 9;
    let mut bad = bytes.clone();
    bad[..HEADER_LEN].copy_from_slice(&header.to_bytes());
    assert_eq!(
        Table::from_bytes(&bad).unwrap_err(),
        TableError::UnsupportedFlags(1 << 9)
    );
}

#[test]
fn flag_without_section_is_reported() {
    let bytes = shield_core::example_table();
    let mut header = Header::parse(&bytes).unwrap();
    header.flags |= shield_core::header::flags::QUANT;
    let mut bad = bytes.clone();
    bad[..HEADER_LEN].copy_from_slice(&header.to_bytes());
    assert_eq!(
        Table::from_bytes(&bad).unwrap_err(),
        TableError::SectionMismatch
    );
}

#[test]
fn errors_display() {
    assert_eq!(TableError::BodyCrc.to_string(), "body checksum mismatch");
    let e: &dyn core::error::Error = &TableError::Truncated;
    assert_eq!(e.to_string(), "table is truncated");
}
