//! The learning experiment: simulate traces of a true model, learn an
//! interval MDP from them, synthesise its ε-shield and run the shield on
//! the true model (the drone experiment of `docs/benchmarks/learning.md`,
//! also its fast test `tests/learn_drone.rs`).
//!
//! Data collection (documented in `docs/guarantees.md`), by a [`Pilot`]:
//! the experiment's is [`Pilot::Mission`], an operator flying the mission
//! from the model's initial state with the simulated model's own ε-shield
//! (its best action) and taking the least-tried choice of the current
//! state with a small probability; [`Pilot::Explore`] (the least-tried
//! choice at every step, episodes from the initial state or a uniformly
//! random one) is kept for the comparison on the learning page. An episode
//! ends in an absorbing state. Either policy is adaptive, which the
//! learning bound allows (see [`super`]); the learner sees only the counts.

use crate::learn::{self, Counts, Step};
use crate::ltl::Dfa;
use crate::model::Mdp;
use crate::synth::{synthesize, NoProgress, Options, QuantOptions, Synthesis, Threshold};

/// A small deterministic generator (xorshift64*); the seed must not be 0.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    /// The next value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// A uniform value in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A uniform value in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
}

/// A transition of choice `c` of `m` sampled from its probabilities.
pub fn sample(m: &Mdp, c: usize, rng: &mut Rng) -> usize {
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

/// Whether state `s` is absorbing (every choice loops on `s`).
pub fn absorbing(m: &Mdp, s: u32) -> bool {
    m.choices(s)
        .all(|c| m.transitions(c).all(|t| m.succ[t] == s))
}

/// The data-collection pilot (see the module docs).
#[derive(Debug, Clone, Copy)]
pub enum Pilot<'a> {
    /// Exploration: a fraction `random_start` (in `[0, 1]`) of the
    /// episodes start in a uniformly random non-absorbing state, the others
    /// in the model's initial state; every step takes the least-tried
    /// choice of the current state (ties at random).
    Explore {
        /// The fraction of episodes started anywhere.
        random_start: f64,
    },
    /// Missions: every episode starts in the model's initial state, where
    /// the mission (and the shield) starts; each step takes, with
    /// probability `explore`, the least-tried choice of the current state,
    /// and otherwise the action of the best value in `reference` (a
    /// synthesis on the simulated model: the logs of an operator flying the
    /// mission well, with some exploration).
    Mission {
        /// The synthesis whose best action the operator takes.
        reference: &'a Synthesis,
        /// The probability of an exploring step.
        explore: f64,
    },
}

/// The action of the best value of `syn` in product state `p` of model
/// `m` (the model `syn` was synthesised on, or one with the same states
/// and choices), with that value; `None` without quantitative values.
pub fn best_action(syn: &Synthesis, m: &Mdp, p: u32) -> Option<(u32, f64)> {
    let q = syn.quant.as_ref()?;
    (0..m.action_names.len() as u32)
        .filter_map(|a| {
            q.action_value(m, &syn.groups, &syn.product, p, a)
                .map(|v| (a, v.0))
        })
        .max_by(|x, y| x.1.total_cmp(&y.1))
}

/// Counts of `steps` simulated steps of `truth` under `pilot`; an episode
/// ends in an absorbing state. `truth` has at least one state that is not
/// absorbing (otherwise no step is counted).
pub fn collect(truth: &Mdp, steps: u64, pilot: Pilot<'_>, rng: &mut Rng) -> Counts {
    let mut counts = Counts::new(truth);
    let anywhere: Vec<u32> = (0..truth.num_states)
        .filter(|&s| !absorbing(truth, s))
        .collect();
    if anywhere.is_empty() {
        return counts;
    }
    // An absorbing initial state would end every episode at once, so those
    // episodes start anywhere instead.
    let initial = truth
        .initial
        .iter()
        .copied()
        .find(|&s| !absorbing(truth, s));
    let (random_start, reference, explore) = match pilot {
        Pilot::Explore { random_start } => (random_start, None, 1.0),
        Pilot::Mission { reference, explore } => (0.0, Some(reference), explore),
    };
    let start = |rng: &mut Rng| match initial {
        Some(s0) if random_start < 1.0 && rng.unit() >= random_start => s0,
        _ => anywhere[rng.below(anywhere.len() as u64) as usize],
    };
    // The reference's product state (model state, formula DFA state),
    // tracked along a mission episode; `None` once off its product (a
    // start other than the initial state, or a violation, after which the
    // product has no successors).
    let p_start = |s: u32| {
        let r = reference?;
        let p0 = *r.product.initial.first()?;
        (r.product.model_state[p0 as usize] == s).then_some(p0)
    };
    let mut s = start(rng);
    let mut p = p_start(s);
    for _ in 0..steps {
        if absorbing(truth, s) {
            s = start(rng);
            p = p_start(s);
        }
        let cs = truth.choices(s);
        let guided = match (reference, p) {
            (Some(r), Some(p)) if rng.unit() >= explore => best_action(r, truth, p)
                .and_then(|(a, _)| cs.clone().find(|&c| truth.choice_action[c] == a)),
            _ => None,
        };
        let c = match guided {
            Some(c) => c,
            None => {
                let least = cs.clone().map(|c| counts.choice[c]).min().unwrap_or(0);
                let ties: Vec<usize> = cs.filter(|&c| counts.choice[c] == least).collect();
                ties[rng.below(ties.len() as u64) as usize]
            }
        };
        let t = sample(truth, c, rng);
        // The step is a transition of `truth` itself, so it fits.
        let _ = counts.add(
            truth,
            Step {
                state: s,
                action: truth.choice_action[c],
                next: truth.succ[t],
            },
        );
        p = match (reference, p) {
            (Some(r), Some(p)) => r.product.succ_of(truth, p, t),
            _ => None,
        };
        s = truth.succ[t];
    }
    counts
}

/// The ε-shield (absolute threshold `eps`) of `m` for `dfa`.
pub fn shield(m: &Mdp, dfa: &Dfa, eps: f64) -> Result<Synthesis, crate::synth::SynthError> {
    let opts = Options {
        quant: Some(QuantOptions {
            threshold: Threshold::Absolute(eps),
            ..Default::default()
        }),
    };
    synthesize(m, dfa, &opts, &mut NoProgress)
}

/// The outcome of running a learned shield on the true model.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The product state flights start in: the initial one if the shield
    /// allows an action there, else the first allowed state outside the
    /// winning region.
    pub start: u32,
    /// Whether [`Run::start`] is the initial product state (the flights
    /// are whole missions).
    pub initial: bool,
    /// The learned robust value of the start (the best allowed action).
    pub value: f64,
    /// Flights run (each ends absorbed, violating, or at the horizon).
    pub flights: u64,
    /// Flights that violated the formula.
    pub violations: u64,
    /// Flights cut at the horizon (counted as not violating).
    pub truncated: u64,
    /// Steps run in all.
    pub steps: u64,
}

/// Steps after which a flight is cut (the drone's battery ends every
/// flight well before).
pub const HORIZON: u32 = 1000;

/// Runs the shield `syn` of the learned model `learned` on the true model
/// `truth` (same states and choices) for `steps` steps in all, flight after
/// flight from [`Run::start`], with the pilot the guarantee is about: the
/// action of the best learned robust value in every state (an allowed one
/// wherever the table allows any). `None` when the shield allows no state to start
/// from.
pub fn run(truth: &Mdp, learned: &Mdp, syn: &Synthesis, steps: u64, rng: &mut Rng) -> Option<Run> {
    syn.quant.as_ref()?;
    let n = syn.product.num_states();
    let p0 = *syn.product.initial.first()?;
    let start = std::iter::once(p0)
        .chain(0..n)
        .find(|&p| syn.table_mask(p) != 0 && (p == p0 || !syn.winning.winning[p as usize]))?;
    // The pilot the guarantee is about follows a robust-optimal strategy
    // everywhere: the action of the best learned robust value. Where the
    // table allows an action, the best one is allowed (the ε-shield allows
    // every action of value ≥ 1 − ε); where it allows none (a bad outcome
    // led below the threshold), any other choice would not be the strategy
    // whose value `1 − value` bounds, so the best is taken there too.
    let best = |p: u32| best_action(syn, learned, p);
    let (_, value) = best(start)?;
    let mut out = Run {
        start,
        initial: start == p0,
        value,
        flights: 0,
        violations: 0,
        truncated: 0,
        steps: 0,
    };
    while out.steps < steps {
        out.flights += 1;
        let mut p = start;
        let mut len = 0;
        loop {
            let s = syn.product.model_state[p as usize];
            if syn.product.bad[p as usize] {
                out.violations += 1;
                break;
            }
            if absorbing(truth, s) {
                break;
            }
            if len == HORIZON {
                out.truncated += 1;
                break;
            }
            let a = match best(p) {
                Some((a, _)) => a,
                None => learned.choice_action[learned.choices(s).start],
            };
            let c = learned
                .choices(s)
                .find(|&c| learned.choice_action[c] == a)?;
            let next = truth.succ[sample(truth, c, rng)];
            let t = learned.transitions(c).find(|&t| learned.succ[t] == next)?;
            p = syn.product.succ_of(learned, p, t)?;
            len += 1;
            out.steps += 1;
        }
    }
    Some(out)
}

/// One row of the experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Trace length.
    pub trace_steps: u64,
    /// Allowed (product state, action) pairs of the learned ε-shield.
    pub allowed_pairs: u64,
    /// Mean width `hi − lo` of the learned intervals.
    pub mean_width: f64,
    /// Whether every true probability lies in its learned interval.
    pub contains_truth: bool,
    /// The shielded run on the true model.
    pub run: Option<Run>,
}

/// Learns `truth` from traces of each length in `lengths` (one fresh
/// trace per length, from `rng`), synthesises the ε-shields and runs each
/// `run_steps` steps on `truth`.
#[allow(clippy::too_many_arguments)]
pub fn experiment(
    truth: &Mdp,
    dfa: &Dfa,
    pilot: Pilot<'_>,
    eps: f64,
    confidence: f64,
    lengths: &[u64],
    run_steps: u64,
    rng: &mut Rng,
) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for &len in lengths {
        let counts = collect(truth, len, pilot, rng);
        let learned = learn::learn(truth, &counts, confidence).map_err(|e| e.to_string())?;
        let (mean_width, contains_truth) = match &learned.intervals {
            Some(iv) => {
                let k = truth.num_transitions().max(1) as f64;
                let w = iv.lo.iter().zip(&iv.hi).map(|(l, h)| h - l).sum::<f64>() / k;
                let inside = (0..truth.num_transitions()).all(|t| {
                    iv.lo[t] <= truth.prob[t] + 1e-12 && truth.prob[t] <= iv.hi[t] + 1e-12
                });
                (w, inside)
            }
            None => (0.0, true),
        };
        let syn = shield(&learned, dfa, eps).map_err(|e| e.to_string())?;
        let allowed_pairs = syn.summary(&learned, dfa).allowed_pairs;
        let run = run(truth, &learned, &syn, run_steps, rng);
        rows.push(Row {
            trace_steps: len,
            allowed_pairs,
            mean_width,
            contains_truth,
            run,
        });
    }
    Ok(rows)
}
