//! Interval MDPs learned from traces (`shieldc learn`).
//!
//! A *skeleton* model says which transitions are possible (its support;
//! its probabilities are ignored). Traces are steps `(state, action,
//! next)`. For each choice `(s, a)` visited `n` times, with `k_t` steps to
//! successor `t`, the learned interval of `t` is
//!
//! ```text
//! CP(n, k_t, α_n / 2),   α_n = α / (K n (n + 1)),
//! ```
//!
//! the Clopper–Pearson interval of `k_t` successes in `n` trials with
//! `α_n / 2` in each tail ([`binomial::clopper_pearson`]), where `K` is the
//! number of (state, action, successor) triples of the skeleton and
//! `α = 1 − confidence`; a choice never visited gets `[0, 1]` on each of
//! its possible successors, and impossible successors (not in the
//! skeleton) get nothing. The exact binomial tails make it uniform over
//! the number of visits (a union bound over `n` with weights `1/(n(n+1))`,
//! which sum to 1) and simultaneous over all triples (a union bound over
//! `K`): with probability at least `confidence`, every true transition
//! probability lies in its interval, however the visits were scheduled
//! (the successors of the visits of one choice are i.i.d. draws by the
//! Markov property, consumed in order from one infinite i.i.d. sequence
//! per choice; the uniformity over `n` makes a random, data-dependent
//! number of visits harmless). Clopper–Pearson rather than Hoeffding
//! because its width follows the variance `p(1 − p)`: for the small and
//! near-1 probabilities of abstract models it is several times narrower
//! at the same confidence. [`hoeffding_radius`] is kept for the
//! comparison in `docs/guarantees.md`.

pub mod binomial;
pub mod experiment;

use std::collections::HashMap;

use crate::model::interval::{self, Patches};
use crate::model::Mdp;

/// Why learning failed (all are problems of the input).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum LearnError {
    /// A trace line that cannot be read or does not fit the skeleton.
    #[error("{file}:{line}: {message}")]
    #[diagnostic(code(shieldc::learn::trace))]
    Trace {
        /// The trace file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A learned choice broke the interval rule (the empirical
    /// distribution lies inside its intervals, so this is a rounding
    /// corner case, reported rather than written).
    #[error("learned intervals rejected: {0}")]
    #[diagnostic(code(shieldc::learn::intervals))]
    Intervals(String),
    /// The confidence is not in (0, 1).
    #[error("--confidence {0} must be in (0, 1)")]
    #[diagnostic(code(shieldc::learn::confidence))]
    Confidence(f64),
}

/// One step of a trace, with states as internal indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The state the action was taken in.
    pub state: u32,
    /// The action index (into the skeleton's action names).
    pub action: u32,
    /// The state reached.
    pub next: u32,
}

/// Transition counts per skeleton transition, and visits per choice.
#[derive(Debug, Clone)]
pub struct Counts {
    /// Steps per transition (parallel to `mdp.succ`).
    pub trans: Vec<u64>,
    /// Visits per choice.
    pub choice: Vec<u64>,
}

impl Counts {
    /// No observations for `mdp`.
    pub fn new(mdp: &Mdp) -> Self {
        Counts {
            trans: vec![0; mdp.num_transitions()],
            choice: vec![0; mdp.num_choices()],
        }
    }

    /// Counts one step; the error says why it does not fit the skeleton.
    pub fn add(&mut self, mdp: &Mdp, step: Step) -> Result<(), String> {
        let name = |a: u32| {
            mdp.action_names
                .get(a as usize)
                .map_or("?", String::as_str)
                .to_string()
        };
        let mut found = None;
        for c in mdp.choices(step.state) {
            if mdp.choice_action[c] == step.action {
                if found.is_some() {
                    return Err(format!(
                        "state {} has several choices named `{}`; a trace cannot tell them apart",
                        step.state,
                        name(step.action)
                    ));
                }
                found = Some(c);
            }
        }
        let Some(c) = found else {
            return Err(format!(
                "the skeleton has no action `{}` in state {}",
                name(step.action),
                step.state
            ));
        };
        let Some(t) = mdp.transitions(c).find(|&t| mdp.succ[t] == step.next) else {
            return Err(format!(
                "the skeleton says state {} is impossible after `{}` in state {}",
                step.next,
                name(step.action),
                step.state
            ));
        };
        self.trans[t] += 1;
        self.choice[c] += 1;
        Ok(())
    }
}

/// The Hoeffding radius `r(n) = sqrt(ln(2 K n (n + 1) / α) / (2 n))` with
/// the same union bounds, for `K = triples` and `alpha = 1 − confidence`
/// (what the intervals would be with Hoeffding's inequality instead of
/// Clopper–Pearson; for comparison).
pub fn hoeffding_radius(n: u64, triples: u64, alpha: f64) -> f64 {
    let n = n as f64;
    ((2.0 * triples as f64 * n * (n + 1.0) / alpha).ln() / (2.0 * n)).sqrt()
}

/// The per-tail error of one triple's interval after `n` visits:
/// `α / (2 K n (n + 1))` (see the module docs).
pub fn tail(n: u64, triples: u64, alpha: f64) -> f64 {
    let n = n as f64;
    alpha / (2.0 * triples as f64 * n * (n + 1.0))
}

/// The interval MDP learned from `counts` on `skeleton` with the given
/// confidence: the skeleton's states, labels and valuations, with the
/// intervals of the module docs (and a nominal distribution inside them).
pub fn learn(skeleton: &Mdp, counts: &Counts, confidence: f64) -> Result<Mdp, LearnError> {
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(LearnError::Confidence(confidence));
    }
    let alpha = 1.0 - confidence;
    let triples = skeleton.num_transitions().max(1) as u64;
    let mut m = Mdp {
        succ: Vec::with_capacity(skeleton.num_transitions()),
        choice_trans: vec![0],
        intervals: None,
        prob: Default::default(),
        ..skeleton.clone()
    };
    let mut patches: Patches = Vec::new();
    for c in 0..skeleton.num_choices() {
        let n = counts.choice[c];
        let t: Vec<(u32, f64, f64)> = skeleton
            .transitions(c)
            .map(|t| {
                let s = skeleton.succ[t];
                if n == 0 {
                    return (s, 0.0, 1.0);
                }
                let (lo, hi) =
                    binomial::clopper_pearson(n, counts.trans[t], tail(n, triples, alpha));
                (s, lo, hi)
            })
            .collect();
        // The empirical distribution lies inside every Clopper–Pearson
        // interval (lo ≤ k/n ≤ hi), so Σ lo ≤ 1 ≤ Σ hi.
        let checked = interval::check_choice(t).map_err(LearnError::Intervals)?;
        interval::push_choice(&mut m, checked, &mut patches);
        m.choice_trans.push(m.succ.len() as u32);
    }
    interval::assemble(&mut m, patches);
    Ok(m)
}

/// Maps trace states to internal indices: a state number (the file's own
/// index for DRN and JSON) or a valuation `{"x": 2, ...}` (PRISM).
pub struct StateIndex {
    by_file: HashMap<u32, u32>,
    by_valuation: HashMap<Vec<i32>, u32>,
    names: Vec<String>,
}

impl StateIndex {
    /// The index of `mdp`'s states.
    pub fn new(mdp: &Mdp) -> Self {
        let by_file = (0..mdp.num_states)
            .map(|s| (mdp.file_index.as_ref().map_or(s, |f| f[s as usize]), s))
            .collect();
        let (by_valuation, names) = match &mdp.valuations {
            Some(v) if !v.names.is_empty() => (
                (0..mdp.num_states)
                    .map(|s| {
                        let k = v.names.len();
                        (v.values[s as usize * k..(s as usize + 1) * k].to_vec(), s)
                    })
                    .collect(),
                v.names.clone(),
            ),
            _ => (HashMap::new(), Vec::new()),
        };
        StateIndex {
            by_file,
            by_valuation,
            names,
        }
    }

    /// The state numbered `n` in the model file.
    pub fn by_number(&self, n: u64) -> Result<u32, String> {
        u32::try_from(n)
            .ok()
            .and_then(|n| self.by_file.get(&n).copied())
            .ok_or_else(|| format!("the skeleton has no state {n}"))
    }

    /// The state with the valuation `vars` (every variable given).
    pub fn by_valuation(
        &self,
        vars: &serde_json::Map<String, serde_json::Value>,
    ) -> Result<u32, String> {
        if self.names.is_empty() {
            return Err("the skeleton has no variables; give state numbers".into());
        }
        let mut key = Vec::with_capacity(self.names.len());
        for name in &self.names {
            let v = match vars.get(name) {
                Some(serde_json::Value::Bool(b)) => *b as i32,
                Some(x) => x
                    .as_i64()
                    .and_then(|x| i32::try_from(x).ok())
                    .ok_or_else(|| format!("variable `{name}` is not a 32-bit integer"))?,
                None => return Err(format!("variable `{name}` is missing")),
            };
            key.push(v);
        }
        self.by_valuation
            .get(&key)
            .copied()
            .ok_or_else(|| "no state of the skeleton has this valuation".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radius_shrinks_with_data_and_grows_with_confidence() {
        assert!(hoeffding_radius(100, 10, 0.01) > hoeffding_radius(1000, 10, 0.01));
        assert!(hoeffding_radius(100, 10, 0.001) > hoeffding_radius(100, 10, 0.01));
        // n = 100, K = 10, α = 0.01: sqrt(ln(2·10·100·101/0.01)/200).
        assert!((hoeffding_radius(100, 10, 0.01) - 0.290010).abs() < 1e-6);
    }

    #[test]
    fn clopper_pearson_is_narrower_than_hoeffding_away_from_one_half() {
        let (n, k) = (1000, 50);
        let (lo, hi) = binomial::clopper_pearson(n, k, tail(n, 100, 0.01));
        let r = hoeffding_radius(n, 100, 0.01);
        assert!(lo <= 0.05 && 0.05 <= hi);
        assert!(hi - lo < r, "CP width {} vs Hoeffding {}", hi - lo, 2.0 * r);
    }
}
