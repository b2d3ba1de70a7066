//! The drone example learned from simulated traces of its true model.
//!
//! Traces of a uniformly random pilot (restarted at the initial state when
//! a flight ends) of 10^3, 10^4 and 10^5 steps are turned into interval
//! MDPs by `learn` (confidence 0.99), and an ε-shield (ε = 0.2) is
//! synthesised on each. Checked: more data gives a more permissive shield
//! (allowed pairs never decrease, and strictly grow overall); each shield
//! that allows a state outside the winning region, run on the *true* model
//! from there by the pilot its guarantee is about (the allowed action of
//! the best robust value), violates the formula in at most its bound
//! `1 − value` (≤ ε) plus `1 − confidence` of 2 000 flights, plus a
//! statistical margin; and the learned intervals contain the true
//! probabilities.

use host_compiler::learn::{self, Counts, Step};
use host_compiler::model::{self, LoadOptions, Mdp};
use host_compiler::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis, Threshold};

const EPS: f64 = 0.2;
const CONFIDENCE: f64 = 0.99;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A successor transition of choice `c` sampled from the true model.
fn sample(m: &Mdp, c: usize, rng: &mut Rng) -> usize {
    let mut u = rng.unit();
    let r = m.transitions(c);
    for t in r.clone() {
        u -= m.prob[t];
        if u < 0.0 {
            return t;
        }
    }
    r.end - 1
}

/// Whether state `s` ends a flight (only the absorbing self-loop left).
fn over(m: &Mdp, s: u32) -> bool {
    m.choices(s)
        .all(|c| m.transitions(c).all(|t| m.succ[t] == s))
}

fn traces(m: &Mdp, steps: u64, rng: &mut Rng) -> Counts {
    let mut counts = Counts::new(m);
    let mut s = m.initial[0];
    for _ in 0..steps {
        if over(m, s) {
            s = m.initial[0];
        }
        let cs = m.choices(s);
        let c = cs.start + (rng.next() % cs.len() as u64) as usize;
        let t = sample(m, c, rng);
        counts
            .add(
                m,
                Step {
                    state: s,
                    action: m.choice_action[c],
                    next: m.succ[t],
                },
            )
            .unwrap();
        s = m.succ[t];
    }
    counts
}

fn shield(m: &Mdp, dfa: &host_compiler::ltl::Dfa) -> Synthesis {
    let opts = Options {
        quant: Some(QuantOptions {
            threshold: Threshold::Absolute(EPS),
            ..Default::default()
        }),
    };
    synthesize(m, dfa, &opts, &mut NoProgress).unwrap()
}

/// Runs `flights` flights of the true model `truth` under the shield of the
/// learned model `learned` (same states), from the first product state the
/// shield allows outside the winning region (the initial state if the
/// shield allows it), with the pilot the guarantee is about: the allowed
/// action of the best robust value. Returns the start's value bound and
/// the violating flights, or `None` when there is no such state.
fn run(
    truth: &Mdp,
    learned: &Mdp,
    syn: &Synthesis,
    flights: u32,
    rng: &mut Rng,
) -> Option<(f64, u32)> {
    let q = syn.quant.as_ref()?;
    let n = syn.product.num_states();
    let p0 = syn.product.initial[0];
    let start = std::iter::once(p0)
        .chain(0..n)
        .find(|&p| syn.table_mask(p) != 0 && !syn.winning.winning[p as usize])?;
    let best = |p: u32| -> Option<(u32, f64)> {
        let mask = syn.table_mask(p);
        (0..learned.action_names.len() as u32)
            .filter(|&a| mask & (1 << a) != 0)
            .filter_map(|a| {
                q.action_value(&syn.groups, &syn.product, p, a)
                    .map(|v| (a, v.0))
            })
            .max_by(|x, y| x.1.total_cmp(&y.1))
    };
    let (_, value) = best(start)?;
    let mut bad = 0;
    for _ in 0..flights {
        let mut p = start;
        for _ in 0..200 {
            let s = syn.product.model_state[p as usize];
            if syn.product.bad[p as usize] {
                bad += 1;
                break;
            }
            if over(truth, s) {
                break;
            }
            // Outside the table's states any action (none meets 1 − ε).
            let a = match best(p) {
                Some((a, _)) => a,
                None => learned.choice_action[learned.choices(s).start],
            };
            let Some(c) = learned.choices(s).find(|&c| learned.choice_action[c] == a) else {
                break;
            };
            let next = truth.succ[sample(truth, c, rng)];
            let t = learned.transitions(c).find(|&t| learned.succ[t] == next)?;
            p = syn.product.succ_of(learned, p, t)?;
        }
    }
    Some((value, bad))
}

#[test]
fn more_drone_data_gives_a_more_permissive_shield_within_its_guarantee() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/drone");
    let truth = model::load(&root.join("drone.prism"), &LoadOptions::default()).unwrap();
    let formula = std::fs::read_to_string(root.join("formula.ltl")).unwrap();
    let dfa = host_compiler::ltl::compile(formula.trim()).unwrap();
    let mut rng = Rng(0xd40e_5eed);
    let mut rows = Vec::new();
    let mut last = 0u64;
    for steps in [1_000u64, 10_000, 100_000] {
        let counts = traces(&truth, steps, &mut rng);
        let learned = learn::learn(&truth, &counts, CONFIDENCE).unwrap();
        let iv = learned.intervals.as_ref().unwrap();
        for t in 0..truth.num_transitions() {
            assert!(
                iv.lo[t] <= truth.prob[t] + 1e-12 && truth.prob[t] <= iv.hi[t] + 1e-12,
                "{steps} steps: transition {t} outside its interval"
            );
        }
        let syn = shield(&learned, &dfa);
        let pairs = syn.summary(&learned, &dfa).allowed_pairs;
        assert!(
            pairs >= last,
            "{steps} steps: {pairs} < {last} allowed pairs"
        );
        last = pairs;
        let flights = 2_000;
        let violations = run(&truth, &learned, &syn, flights, &mut rng);
        if let Some((value, v)) = violations {
            let rate = v as f64 / flights as f64;
            // The start's guarantee is 1 − value ≤ ε (if the true model is
            // inside the intervals, probability ≥ confidence); allow 4
            // standard deviations of a binomial at that rate.
            assert!(value >= 1.0 - EPS);
            let allowed = (1.0 - value) + (1.0 - CONFIDENCE);
            let slack = 4.0 * (allowed * (1.0 - allowed) / flights as f64).sqrt();
            assert!(
                rate <= allowed + slack,
                "{steps} steps: violation rate {rate}"
            );
        }
        rows.push((steps, pairs, violations));
    }
    println!("steps, allowed pairs, (start value, violating flights of 2000): {rows:?}");
    assert!(rows[2].1 > rows[0].1, "more data must allow more");
    assert!(
        rows[2].2.is_some(),
        "the 10^5-step shield allows a state outside W to test"
    );
}
