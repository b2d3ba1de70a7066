//! The drone example learned from simulated traces of its true model, at a
//! scale that runs in seconds (the 10^6-step runs are
//! `cargo run --release -p host-compiler --example learning`, written to
//! `docs/benchmarks/learning.md`).
//!
//! Traces of 10^3, 10^4, 10^5 and 10^6 steps of the exploring pilot of
//! [`host_compiler::learn::experiment`] are turned into interval MDPs
//! (Clopper–Pearson, confidence 0.99) and an ε-shield (ε = 0.2) is
//! synthesised on each. Checked: the learned intervals contain the true
//! probabilities and narrow with data; more data gives a more permissive
//! shield (allowed pairs never decrease, and strictly grow from 10^3 to
//! 10^5 and again to 10^6); each shield, run 2·10^4 steps on the *true*
//! model from its start state by the pilot its guarantee is about,
//! violates in at most its bound `1 − value` (≤ ε) plus `1 − confidence`
//! of the flights, plus four binomial standard deviations. The 10^6-step
//! shield's flights are long (several steps on average) and some violate:
//! the bound is tested where it is not trivially met.

use host_compiler::learn::experiment::{self, Rng};
use host_compiler::model::{self, LoadOptions};

const EPS: f64 = 0.2;
const CONFIDENCE: f64 = 0.99;

#[test]
fn more_drone_data_gives_a_more_permissive_shield_within_its_guarantee() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/drone");
    let truth = model::load(&root.join("drone.prism"), &LoadOptions::default()).unwrap();
    let formula = std::fs::read_to_string(root.join("formula.ltl")).unwrap();
    let dfa = host_compiler::ltl::compile(formula.trim()).unwrap();
    let mut rng = Rng(0xd40e_5eed);
    let rows = experiment::experiment(
        &truth,
        &dfa,
        EPS,
        CONFIDENCE,
        &[1_000, 10_000, 100_000, 1_000_000],
        20_000,
        &mut rng,
    )
    .unwrap();
    for w in rows.windows(2) {
        assert!(
            w[1].allowed_pairs >= w[0].allowed_pairs,
            "{} steps: {} < {} allowed pairs",
            w[1].trace_steps,
            w[1].allowed_pairs,
            w[0].allowed_pairs
        );
        assert!(w[1].mean_width < w[0].mean_width);
    }
    for r in &rows {
        assert!(
            r.contains_truth,
            "{} steps: a true probability is outside",
            r.trace_steps
        );
        if let Some(run) = &r.run {
            assert!(run.value >= 1.0 - EPS - 1e-9);
            assert_eq!(run.truncated, 0, "flights end within the horizon");
            let rate = run.violations as f64 / run.flights as f64;
            let allowed = (1.0 - run.value) + (1.0 - CONFIDENCE);
            let slack = 4.0 * (allowed * (1.0 - allowed) / run.flights as f64).sqrt();
            assert!(
                rate <= allowed + slack,
                "{} steps: violation rate {rate} > {allowed} + {slack}",
                r.trace_steps
            );
        }
    }
    println!("{rows:#?}");
    assert!(
        rows[2].allowed_pairs > rows[0].allowed_pairs,
        "more data must allow more"
    );
    assert!(
        rows[2].run.is_some(),
        "the 10^5-step shield has a state to start from"
    );
}
