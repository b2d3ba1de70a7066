//! The drone example learned from simulated traces of its true model, at a
//! scale that runs in seconds (the full runs, 10^6 steps on the true model
//! per trace length, are `cargo run --release -p host-compiler --example
//! learning`, written to `docs/benchmarks/learning.md`).
//!
//! Traces of 10^3, 10^4 and 10^5 steps of the mission pilot of
//! [`host_compiler::learn::experiment`] (every episode from the initial
//! state; the simulated model's ε-shield's best action, or with
//! probability 0.1 the least-tried one) are turned into interval MDPs
//! (Clopper–Pearson, confidence 0.99) and an ε-shield (ε = 0.2) is
//! synthesised on each. Checked: the learned intervals contain the true
//! probabilities; allowed pairs strictly grow from 10^3 to 10^4 to 10^5
//! steps; the 10^5-step shield allows the mission's initial state; each
//! shield, run 2·10^5 steps on the *true* model from its start state by
//! the pilot its guarantee is about, violates in at most its bound
//! `1 − value` (≤ ε) of the flights plus a statistical margin of four
//! binomial standard deviations of that bound (the truth lies in the
//! intervals, checked first, so the guarantee applies with no
//! `1 − confidence` term; four deviations leave a false alarm below 10^-4
//! per row, and the runs are deterministic with a fixed seed).

use host_compiler::learn::experiment::{self, Pilot, Rng};
use host_compiler::model::{self, LoadOptions};

const EPS: f64 = 0.2;
const CONFIDENCE: f64 = 0.99;
const EXPLORE: f64 = 0.1;

#[test]
fn more_drone_data_gives_a_more_permissive_shield_within_its_guarantee() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/drone");
    let truth = model::load(&root.join("drone.prism"), &LoadOptions::default()).unwrap();
    let formula = std::fs::read_to_string(root.join("formula.ltl")).unwrap();
    let dfa = host_compiler::ltl::compile(formula.trim()).unwrap();
    let reference = experiment::shield(&truth, &dfa, EPS).unwrap();
    let pilot = Pilot::Mission {
        reference: &reference,
        explore: EXPLORE,
    };
    let mut rng = Rng(0xd40e_5eed);
    let rows = experiment::experiment(
        &truth,
        &dfa,
        pilot,
        EPS,
        CONFIDENCE,
        &[1_000, 10_000, 100_000],
        200_000,
        &mut rng,
    )
    .unwrap();
    println!("{rows:#?}");
    for r in &rows {
        assert!(
            r.contains_truth,
            "{} steps: a true probability is outside its interval",
            r.trace_steps
        );
    }
    for w in rows.windows(2) {
        assert!(
            w[1].allowed_pairs > w[0].allowed_pairs,
            "{} steps: {} allowed pairs, not more than {} at {} steps",
            w[1].trace_steps,
            w[1].allowed_pairs,
            w[0].allowed_pairs,
            w[0].trace_steps
        );
    }
    let mut runs = 0;
    for r in &rows {
        let Some(run) = &r.run else { continue };
        runs += 1;
        assert!(run.value >= 1.0 - EPS - 1e-9);
        assert_eq!(run.truncated, 0, "flights end within the horizon");
        assert!(run.flights > 0);
        let rate = run.violations as f64 / run.flights as f64;
        let bound = 1.0 - run.value;
        let margin = 4.0 * (bound * (1.0 - bound) / run.flights as f64).sqrt();
        assert!(
            rate <= bound + margin,
            "{} steps: violation rate {rate} > bound {bound} + margin {margin}",
            r.trace_steps
        );
    }
    assert!(runs >= 2, "the 10^4- and 10^5-step shields allow a start");
    let last = rows[2].run.as_ref().unwrap();
    assert!(
        last.initial,
        "the 10^5-step shield allows the mission's initial state"
    );
    assert!(
        last.violations > 0,
        "the 10^5-step missions are long enough that some violate: the bound is tested"
    );
}
