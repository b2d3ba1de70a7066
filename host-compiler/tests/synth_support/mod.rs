//! Hand-built MDPs and DFAs for the synthesis tests.
#![allow(dead_code)]

use host_compiler::ltl::dfa::{Dfa, LetterClasses};
use host_compiler::model::{Label, Mdp};

/// A small deterministic generator (xorshift64*) for the random-model
/// tests; the seed must not be 0.
pub struct Rng(pub u64);

impl Rng {
    /// The next value.
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// A value in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// One choice: (action name, [(successor, probability)]).
pub type Choice<'a> = (&'a str, Vec<(u32, f64)>);

/// Builds an MDP from per-state choice lists, an initial state and labels
/// given as (name, states).
pub fn mdp(states: &[Vec<Choice<'_>>], initial: u32, labels: &[(&str, &[u32])]) -> Mdp {
    let mut m = Mdp {
        num_states: states.len() as u32,
        initial: vec![initial],
        state_choices: vec![0],
        choice_trans: vec![0],
        ..Default::default()
    };
    for choices in states {
        for (name, succ) in choices {
            let a = match m.action_names.iter().position(|n| n == name) {
                Some(a) => a,
                None => {
                    m.action_names.push(name.to_string());
                    m.action_names.len() - 1
                }
            };
            m.choice_action.push(a as u32);
            for &(s, p) in succ {
                m.succ.push(s);
                m.prob.push(p);
            }
            m.choice_trans.push(m.succ.len() as u32);
        }
        m.state_choices.push(m.choice_action.len() as u32);
    }
    let words = states.len().div_ceil(64);
    for (name, members) in labels {
        let mut bits = vec![0u64; words];
        for &s in *members {
            bits[s as usize / 64] |= 1 << (s % 64);
        }
        m.labels.push(Label {
            name: name.to_string(),
            bits,
        });
    }
    m
}

/// The minimal DFA of `G !ap` ([`Dfa::avoid`]).
pub fn globally_not(ap: &str) -> Dfa {
    Dfa::avoid(ap)
}

/// A DFA over one proposition with one class per letter (`letter = class`),
/// from an explicit transition table `delta[q * 2 + letter]`.
pub fn dfa_one_ap(ap: &str, initial: u32, bad: Vec<bool>, delta: Vec<u32>) -> Dfa {
    Dfa {
        aps: vec![ap.to_string()],
        num_states: bad.len() as u32,
        initial,
        bad,
        num_classes: 2,
        delta,
        classes: LetterClasses {
            cubes: vec![vec![(1, 0)], vec![(1, 1)]],
        },
    }
}

/// The seed's four-state example: `x0` can `stay` (self-loop) or `go` to
/// `x1`/`x2`; from `x1` and `x2` every action can reach the bad `x3`.
/// Expected: `W = {x0}` and `W_A(x0) = {stay}`.
pub fn four_state() -> Mdp {
    mdp(
        &[
            vec![("stay", vec![(0, 1.0)]), ("go", vec![(1, 0.5), (2, 0.5)])],
            vec![("stay", vec![(1, 0.9), (3, 0.1)]), ("go", vec![(3, 1.0)])],
            vec![("stay", vec![(3, 1.0)]), ("go", vec![(1, 1.0)])],
            vec![("stay", vec![(3, 1.0)])],
        ],
        0,
        &[("bad", &[3])],
    )
}
