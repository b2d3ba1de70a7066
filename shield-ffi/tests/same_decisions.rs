//! The C interface makes the same decisions as the Rust API: the scenario
//! of `tests/scenario` run through the `extern "C"` functions (called from
//! Rust, as C calls them) gives the same lines as `shield_core::Shield`.
//! `cargo xtask ffi` compares the C test program's lines (host and QEMU)
//! with the same [`scenario::rust_lines`].

mod scenario;

use scenario::*;
use shield_core::writer::{example_body, OwnedEncoder, OwnedEncoderMap, Provenance, NO_ROW};
use shield_core::Table;
use shield_ffi::*;

/// The lines of `steps` through the C interface.
fn ffi_lines(bytes: &[u8], steps: &[Step]) -> Vec<String> {
    let mut handle = ShieldHandle::new();
    let h: *mut ShieldHandle = &mut handle;
    // SAFETY: `bytes` outlives `handle`; `handle` is not moved while used.
    let st = unsafe { shield_load(bytes.as_ptr(), bytes.len(), h) };
    assert_eq!(st, ShieldStatus::Ok);
    let mut lines = Vec::new();
    for (i, s) in steps.iter().enumerate() {
        // SAFETY: `h` is loaded; `values` is a live slice of its length.
        let status = unsafe {
            match s.op {
                OP_NONE => ShieldStatus::Ok,
                OP_OBSERVE_INDEX => shield_observe_index(h, s.arg),
                OP_OBSERVE_VALUATION => {
                    shield_observe_valuation(h, s.values.as_ptr(), s.values.len())
                }
                OP_RESET => shield_reset(h),
                _ => shield_set_mode(h, s.arg),
            }
        };
        let mut verdict = ShieldVerdict::Safe;
        let mut mask = 0u32;
        let mut d = ShieldDecision {
            action: 99,
            intervened: false,
            verdict: ShieldVerdict::Safe,
        };
        // SAFETY: `h` is loaded; the out pointers are live locals.
        let fs = unsafe {
            assert_eq!(shield_verdict(h, &mut verdict), ShieldStatus::Ok);
            assert_eq!(shield_allowed_mask(h, &mut mask), ShieldStatus::Ok);
            shield_filter(h, s.proposed, &mut d)
        };
        assert_eq!(d.verdict, verdict, "step {i}: decision and shield verdicts");
        let name = match verdict {
            ShieldVerdict::Safe => "safe",
            ShieldVerdict::Violated => "violated",
            ShieldVerdict::OutOfModel => "out-of-model",
        };
        lines.push(line(
            i,
            s,
            status as u32,
            name,
            mask,
            d.action,
            d.intervened,
            fs as u32,
        ));
    }
    lines
}

fn check(bytes: &[u8]) {
    let table = Table::from_bytes(bytes).unwrap();
    let steps = steps(&table);
    let rust = rust_lines(&table, &steps);
    let ffi = ffi_lines(bytes, &steps);
    assert_eq!(rust.len(), steps.len());
    for (r, f) in rust.iter().zip(&ffi) {
        assert_eq!(r, f);
    }
    // The scenario visits every kind of status and verdict.
    let all = rust.join("\n");
    for needle in [
        "-> 7;",
        "-> 8;",
        "-> 9;",
        "-> 11;",
        "; 10",
        "verdict safe",
        "verdict out-of-model",
        " intervened",
    ] {
        assert!(all.contains(needle), "the scenario never gives `{needle}`");
    }
}

#[test]
fn example_table_same_decisions() {
    check(&shield_core::example_table());
}

/// The example with a two-variable dense encoder (some valuations without
/// a row).
#[test]
fn dense_encoder_same_decisions() {
    let body = shield_core::writer::OwnedBody {
        encoder: Some(OwnedEncoder {
            variables: vec![("x".into(), 0, 1), ("y".into(), -1, 1)],
            map: OwnedEncoderMap::Dense(vec![0, 1, NO_ROW, 1, 0, 0]),
        }),
        ..example_body()
    };
    let bytes = body.to_bytes(Provenance::default()).unwrap();
    check(&bytes);
}
