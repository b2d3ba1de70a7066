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
