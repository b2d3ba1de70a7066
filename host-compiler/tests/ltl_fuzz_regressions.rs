//! Inputs the fuzzer found (`fuzz/corpus/formula/regression-*`), kept as
//! tests so the fix cannot regress.

use host_compiler::ltl::{compile_with, CompileOptions, LtlError};

/// The options of the `formula` fuzz target (`fuzz/fuzz_targets/formula.rs`).
const FUZZ: CompileOptions = CompileOptions {
    max_states: 2_000,
    max_depth: host_compiler::ltl::parser::DEFAULT_MAX_DEPTH,
    max_work: 1_000_000,
};

/// Progression on this formula used to produce ever new equivalent states
/// (a libFuzzer timeout); with canonical normal forms it is a 6-state DFA.
#[test]
fn weak_until_of_releases_terminates() {
    let (dfa, _) = compile_with("a W (b R c)W (b R cG)", &FUZZ).expect("a safety formula");
    assert_eq!(dfa.num_states, 6);
    assert_eq!(dfa.aps, ["a", "b", "c", "cG"]);
}

/// Timeout finding of the `formula` fuzz target (2026-12-13): an 83-byte
/// formula over ten propositions whose progression automaton has only
/// 1 090 states but about 200 distinct successors per state, 460 000
/// transition cubes in all. It took 4 s optimised (more than libFuzzer's
/// 10 s limit instrumented) because the per-state work had no bound and
/// restriction, splitting and the canonical DNF were recomputed for every
/// cube. Now restriction and DNF are memoised across states, equal cubes
/// are merged during the split (228 000 cubes), and the work budget
/// (`CompileOptions::max_work`) stops the construction deterministically.
const NESTED_WEAK_UNTILS: &str =
    "a W <>(b R j)W (b1cI W FI R\tF.m.&F.c)W (b1cG)W (b1cI W FI R\tF.F.&F.c)W (b1cG)W  cb.";

/// Under the fuzz target's budget the construction stops with the work
/// limit diagnostic (not the state limit, which it never reaches).
#[test]
fn nested_weak_untils_stop_at_the_work_budget() {
    match compile_with(NESTED_WEAK_UNTILS, &FUZZ) {
        Err(e @ LtlError::WorkLimit { limit, .. }) => {
            assert_eq!(limit, 1_000_000);
            let report = format!("{:?}", miette::Report::new(e));
            assert!(report.contains("--ltl-budget"), "{report}");
        }
        other => panic!("expected the work limit, got {other:?}"),
    }
}

/// With the default budget the bad-prefix DFA is built (about 12 million
/// work units), but the exact safety decision (emptiness of the DFA's good
/// part against a tableau of the negation) does not finish within the
/// default budget: the construction stops with the work-limit diagnostic,
/// which says the budget ran out (it claims no verdict), never a hang.
#[test]
fn nested_weak_untils_stop_within_the_default_budget() {
    match compile_with(NESTED_WEAK_UNTILS, &CompileOptions::default()) {
        Err(LtlError::WorkLimit { limit, .. }) => {
            assert_eq!(limit, CompileOptions::default().max_work)
        }
        other => panic!("expected the default work limit, got {other:?}"),
    }
}
