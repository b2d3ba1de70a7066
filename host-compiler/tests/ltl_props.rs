//! Property tests: the DFA's verdicts equal those of the independent
//! reference evaluator (`ltl::reference`) on random formulas and words.

use host_compiler::ltl::{self, reference, LtlError};
use proptest::prelude::*;

/// Pure-past formulas over `a`, `b`.
fn past_formula() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![Just("a"), Just("b"), Just("!a"), Just("true")].prop_map(String::from);
    leaf.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|x| format!("Y({x})")),
            inner.clone().prop_map(|x| format!("O({x})")),
            inner.clone().prop_map(|x| format!("H({x})")),
            (inner.clone(), inner.clone()).prop_map(|(x, y)| format!("({x}) S ({y})")),
            (inner.clone(), inner).prop_map(|(x, y)| format!("({x}) & ({y})")),
        ]
    })
}

/// Formulas with every operator of the language, liveness ones included
/// (those must be rejected or proven safe).
fn formula() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        4 => prop_oneof![Just("a"), Just("b"), Just("!a"), Just("!b"), Just("true"), Just("false")]
            .prop_map(String::from),
        1 => past_formula(),
    ];
    leaf.prop_recursive(4, 16, 2, |inner| {
        let un = |op: &'static str| inner.clone().prop_map(move |x| format!("{op}({x})"));
        let bin = |op: &'static str| {
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| format!("({x}) {op} ({y})"))
        };
        prop_oneof![
            un("!"),
            un("X"),
            un("G"),
            un("X[2]"),
            un("G[0,2]"),
            un("F[1,2]"),
            un("F"),
            bin("&"),
            bin("|"),
            bin("->"),
            bin("<->"),
            bin("xor"),
            bin("W"),
            bin("R"),
            bin("U[0,2]"),
            bin("U"),
            bin("M"),
        ]
    })
}

/// Letters over `a` (bit 0) and `b` (bit 1), mapped to the DFA's letters.
fn to_dfa_letter(dfa: &ltl::Dfa, l: u64) -> u64 {
    dfa.aps.iter().enumerate().fold(0, |acc, (i, ap)| {
        let bit = match ap.as_str() {
            "a" => l & 1,
            _ => (l >> 1) & 1,
        };
        acc | (bit << i)
    })
}

/// Compiles `f`; `None` when it is (correctly) rejected as liveness.
fn compile_or_liveness(f: &str) -> Option<ltl::Dfa> {
    match ltl::compile(f) {
        Ok(d) => Some(d),
        Err(LtlError::NotSafety { .. }) => None,
        Err(e) => panic!("{f}: unexpected error {e:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, ..ProptestConfig::default() })]

    /// On an infinite lasso word the formula holds iff the DFA never reaches
    /// a bad state (checked over enough unrollings to revisit a state).
    #[test]
    fn lasso_verdicts_match_the_reference(
        f in formula(),
        prefix in prop::collection::vec(0u64..4, 0..4),
        cycle in prop::collection::vec(0u64..4, 1..4),
    ) {
        let Some(dfa) = compile_or_liveness(&f) else { return Ok(()) };
        let ast = ltl::parse(&f).unwrap();
        let dp: Vec<u64> = prefix.iter().map(|&l| to_dfa_letter(&dfa, l)).collect();
        let dc: Vec<u64> = cycle.iter().map(|&l| to_dfa_letter(&dfa, l)).collect();
        let want = reference::holds_on_lasso(&ast, &dfa.aps, reference::Lasso { prefix: &dp, cycle: &dc });
        let mut q = dfa.initial;
        let mut hit_bad = dfa.bad[q as usize];
        let word = dp.iter().chain(dc.iter().cycle().take(dc.len() * (dfa.num_states as usize + 1)));
        for &l in word {
            q = dfa.step(q, l);
            hit_bad |= dfa.bad[q as usize];
        }
        prop_assert_eq!(!hit_bad, want, "formula {} on {:?}({:?})^w", f, prefix, cycle);
    }

    /// A finite word is a bad prefix for the DFA iff the reference finds no
    /// satisfying continuation.
    #[test]
    fn bad_prefix_verdicts_match_the_reference(
        f in formula(),
        word in prop::collection::vec(0u64..4, 0..5),
    ) {
        let Some(dfa) = compile_or_liveness(&f) else { return Ok(()) };
        let good = dfa.bad.iter().filter(|&&b| !b).count();
        // The reference's search bound: a satisfying continuation exists
        // within `good` letters if one exists at all (see `reference`).
        prop_assume!(good <= 4 && dfa.aps.len() <= 2);
        let ast = ltl::parse(&f).unwrap();
        let w: Vec<u64> = word.iter().map(|&l| to_dfa_letter(&dfa, l)).collect();
        let want = reference::is_bad_prefix(&ast, &dfa.aps, &w, good);
        prop_assert_eq!(dfa.is_bad_prefix(&w), want, "formula {} on {:?}", f, word);
    }

    /// Bad states are closed: once bad, always bad.
    #[test]
    fn bad_prefixes_are_extension_closed(
        f in formula(),
        word in prop::collection::vec(0u64..4, 0..6),
        more in prop::collection::vec(0u64..4, 0..4),
    ) {
        let Some(dfa) = compile_or_liveness(&f) else { return Ok(()) };
        let w: Vec<u64> = word.iter().map(|&l| to_dfa_letter(&dfa, l)).collect();
        if dfa.is_bad_prefix(&w) {
            let mut longer = w.clone();
            longer.extend(more.iter().map(|&l| to_dfa_letter(&dfa, l)));
            prop_assert!(dfa.is_bad_prefix(&longer));
        }
    }

    /// Printing and re-parsing gives the same DFA.
    #[test]
    fn display_round_trips_to_the_same_dfa(f in formula()) {
        let ast = ltl::parse(&f).unwrap();
        let printed = ast.to_string();
        let again = ltl::parse(&printed).unwrap();
        prop_assert_eq!(again.to_string(), printed.clone());
        if let Some(d1) = compile_or_liveness(&f) {
            let d2 = ltl::compile(&printed).unwrap();
            prop_assert_eq!(d1, d2);
        }
    }
}

/// The generator is not vacuous: most formulas compile, some are rejected
/// as liveness, and the DFAs are not all trivial.
#[test]
fn generator_covers_safety_and_liveness() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let (mut compiled, mut rejected, mut nontrivial) = (0, 0, 0);
    for _ in 0..300 {
        let f = formula().new_tree(&mut runner).unwrap().current();
        match compile_or_liveness(&f) {
            Some(d) => {
                compiled += 1;
                if d.num_states > 2 {
                    nontrivial += 1;
                }
            }
            None => rejected += 1,
        }
    }
    println!("compiled {compiled}, rejected {rejected}, non-trivial {nontrivial}");
    assert!(compiled >= 150, "compiled {compiled}");
    assert!(rejected >= 10, "rejected {rejected}");
    assert!(nontrivial >= 50, "non-trivial {nontrivial}");
}
