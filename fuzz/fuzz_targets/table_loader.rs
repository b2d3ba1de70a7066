//! `Table::from_bytes` on arbitrary bytes, and on arbitrary bodies behind a
//! valid header (random bytes almost never pass the CRCs, so the second
//! form is what exercises the postcard decoder and the validation). Never
//! panics; whatever it accepts, the step path runs on for every state and
//! proposal without leaving the action range.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shield_core::header::{Header, FORMAT_VERSION};
use shield_core::{Shield, Table};

fn exercise(table: &Table<'_>) {
    let _ = table.verify_signature(&[7; 32]);
    // The security section: a table at or below its own version passes
    // the floor check, and above it is refused.
    let version = table.security_version();
    assert!(table.check_floor(version).is_ok());
    if version < u32::MAX {
        assert!(table.check_floor(version + 1).is_err());
    }
    let k = table.num_actions();
    let mut shield = Shield::new(table);
    for s in 0..table.num_states().min(64) + 1 {
        shield.observe(s);
        for p in 0..k + 1 {
            assert!((shield.filter(p).action as u32) < k);
            let _ = shield.allowed_at_least(p as u16 * 1000);
        }
    }
    // The encoder: every row it gives is a row of the table.
    let v = table.encoder().num_variables();
    for x in [-1, 0, 1, 2, 1000, i32::MIN, i32::MAX] {
        let values = [x; 32];
        for len in [v, v + 1] {
            let vals = &values[..len.min(32)];
            if let Some(r) = table.row_of(vals) {
                assert!(r < table.num_states());
            }
            shield.observe_valuation(vals);
            assert!((shield.filter(0).action as u32) < k);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = Table::from_bytes(data) {
        exercise(&t);
    }
    if let Ok(t) = Table::from_prefix(data) {
        exercise(&t);
    }
    // The same bytes as a body, sealed with a correct header; the first
    // byte chooses the flags so every optional section gets decoded.
    let Some((&flags, body)) = data.split_first() else {
        return;
    };
    let header = Header {
        version: FORMAT_VERSION,
        // QUANT, AGENT, BINDING and SECURITY (a signature needs a trailer).
        flags: (flags & 0x17) as u16,
        body_len: body.len() as u32,
        body_crc: shield_core::crc32::crc32(body),
        fingerprint: 0,
        compiler_version: (0, 0, 0),
    };
    let mut sealed = header.to_bytes().to_vec();
    sealed.extend_from_slice(body);
    let loaded = Table::from_bytes(&sealed);
    if let Ok(t) = &loaded {
        exercise(t);
    }
});
