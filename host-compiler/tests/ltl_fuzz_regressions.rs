//! Inputs the fuzzer found (`fuzz/corpus/formula/regression-*`), kept as
//! tests so the fix cannot regress.

use host_compiler::ltl::{compile_with, CompileOptions};

/// Progression on this formula used to produce ever new equivalent states
/// (a libFuzzer timeout); with canonical normal forms it is a 6-state DFA.
#[test]
fn weak_until_of_releases_terminates() {
    let opts = CompileOptions {
        max_states: 2_000,
        ..CompileOptions::default()
    };
    let (dfa, _) = compile_with("a W (b R c)W (b R cG)", &opts).expect("a safety formula");
    assert_eq!(dfa.num_states, 6);
    assert_eq!(dfa.aps, ["a", "b", "c", "cG"]);
}

/// Open finding of the `formula` fuzz target (2026-12-13): this 83-byte
/// formula over ten propositions takes about 4 s in the optimised test
/// profile and more than libFuzzer's 10 s limit under instrumentation,
/// although the state limit is 2 000: the per-state work (cube splitting
/// and DNF canonicalisation) has no budget yet. Ignored until the LTL front
/// end bounds that work (answer or error within a second).
#[test]
#[ignore = "open fuzz finding: the LTL construction needs a work budget"]
fn nested_weak_untils_finish_or_fail_quickly() {
    let opts = CompileOptions {
        max_states: 2_000,
        ..CompileOptions::default()
    };
    let formula =
        "a W <>(b R j)W (b1cI W FI R\tF.m.&F.c)W (b1cG)W (b1cI W FI R\tF.F.&F.c)W (b1cG)W  cb.";
    let started = std::time::Instant::now();
    let _ = compile_with(formula, &opts);
    assert!(started.elapsed() < std::time::Duration::from_secs(1));
}
