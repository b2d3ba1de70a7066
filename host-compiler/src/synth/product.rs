//! The reachable product `M ⊗ D`, explored on the fly.
//!
//! Seed convention: a product state `(s, q)` has `q` after reading `L(s)`.
//! The initial product states are `(s0, δ(q0, L(s0)))`, one per initial
//! model state, and a transition `s -a-> s'` of the model becomes
//! `(s, q) -a-> (s', δ(q, L(s')))`. Product states with a bad DFA state are
//! absorbing violations: they are recorded but not expanded.
//!
//! Storage (CSR, no per-choice copies): the product shares the model's
//! choice and probability arrays. The transitions of model state `s` are
//! contiguous in the model (`first_trans(s)..first_trans(s + 1)`), so the
//! product successors of `p = (s, q)` are stored as one block
//! `succ[trans_start[p]..trans_start[p + 1]]` in the same order: model
//! transition `t` of `s` corresponds to product transition
//! `trans_start[p] + (t - first_trans(s))`. That is 4 bytes per product
//! transition plus 16 bytes per product state.

use crate::ltl::Dfa;
use crate::model::Mdp;

use super::{Progress, SynthError};

/// Marks an unvisited `(s, q)` in [`Product::index`].
pub const UNVISITED: u32 = u32::MAX;

/// The reachable product.
#[derive(Debug, Clone, Default)]
pub struct Product {
    /// Number of DFA states `Q`.
    pub dfa_states: u32,
    /// Model state of each product state.
    pub model_state: Vec<u32>,
    /// DFA state of each product state.
    pub dfa_state: Vec<u32>,
    /// Whether the DFA state of each product state is bad.
    pub bad: Vec<bool>,
    /// Successor block ranges (`num_states + 1` entries); empty for bad states.
    pub trans_start: Vec<u32>,
    /// Product successor of each product transition.
    pub succ: Vec<u32>,
    /// The product state of each initial model state, in `mdp.initial` order.
    pub initial: Vec<u32>,
    /// Dense map `s * Q + q` to the product state id, or [`UNVISITED`].
    pub index: Vec<u32>,
}

/// The first transition index of model state `s` (its transitions are
/// contiguous because choices and their transitions are).
pub fn first_trans(mdp: &Mdp, s: u32) -> usize {
    mdp.choice_trans[mdp.state_choices[s as usize] as usize] as usize
}

/// Which 32-bit index of a product would overflow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Overflow {
    /// States × DFA states (the dense index).
    Cells,
    /// Product transitions.
    Transitions,
}

/// Explores the product of a transition system in CSR form and `dfa` from
/// `initial`, breadth first, with the conventions of the module docs (shared
/// by [`Product::explore`] and [`crate::multi::product::GameProduct`], whose
/// first component is a game). The
/// transitions of state `s` are `first_trans(s)..first_trans(s + 1)` with
/// targets `succ[t]`; `state_class` is the letter class of every state.
pub(crate) fn explore_reachable(
    num_states: u32,
    initial: &[u32],
    first_trans: impl Fn(u32) -> usize,
    succ: &[u32],
    dfa: &Dfa,
    state_class: &[u32],
    progress: &mut dyn Progress,
) -> Result<Product, Overflow> {
    let q_n = dfa.num_states as usize;
    let c_n = dfa.num_classes as usize;
    let cells = (num_states as usize)
        .checked_mul(q_n)
        .filter(|&n| n < UNVISITED as usize)
        .ok_or(Overflow::Cells)?;
    // The usual product of a safety formula has about one DFA state per
    // model state: reserving the model's sizes avoids the growth copies (and
    // the untouched slack costs no resident memory).
    let n0 = num_states as usize;
    let mut p = Product {
        dfa_states: dfa.num_states,
        model_state: Vec::with_capacity(n0),
        dfa_state: Vec::with_capacity(n0),
        bad: Vec::with_capacity(n0),
        trans_start: Vec::with_capacity(n0 + 1),
        succ: Vec::with_capacity(succ.len()),
        initial: Vec::with_capacity(initial.len()),
        index: vec![UNVISITED; cells],
    };
    p.trans_start.push(0);
    let visit = |p: &mut Product, s: u32, q: u32| -> u32 {
        let cell = s as usize * q_n + q as usize;
        let id = p.index[cell];
        if id != UNVISITED {
            return id;
        }
        let id = p.model_state.len() as u32;
        p.index[cell] = id;
        p.model_state.push(s);
        p.dfa_state.push(q);
        p.bad.push(dfa.bad[q as usize]);
        id
    };
    for &s0 in initial {
        let q = dfa.delta[dfa.initial as usize * c_n + state_class[s0 as usize] as usize];
        let id = visit(&mut p, s0, q);
        p.initial.push(id);
    }
    progress.start("exploring the product", None);
    // Breadth first: product ids are assigned in visiting order, so the
    // queue is the id range itself.
    let mut next = 0usize;
    while next < p.model_state.len() {
        let (s, q) = (p.model_state[next], p.dfa_state[next]);
        if !p.bad[next] {
            let row = q as usize * c_n;
            for &s2 in &succ[first_trans(s)..first_trans(s + 1)] {
                let q2 = dfa.delta[row + state_class[s2 as usize] as usize];
                let id = visit(&mut p, s2, q2);
                p.succ.push(id);
            }
            if p.succ.len() >= u32::MAX as usize {
                return Err(Overflow::Transitions);
            }
        }
        p.trans_start.push(p.succ.len() as u32);
        next += 1;
        if next.is_multiple_of(65536) {
            progress.update(next as u64);
        }
    }
    progress.finish();
    Ok(p)
}

impl Product {
    /// Explores the product reachable from the initial states, breadth first.
    pub fn explore(
        mdp: &Mdp,
        dfa: &Dfa,
        state_class: &[u32],
        progress: &mut dyn Progress,
    ) -> Result<Product, SynthError> {
        explore_reachable(
            mdp.num_states,
            &mdp.initial,
            |s| first_trans(mdp, s),
            &mdp.succ,
            dfa,
            state_class,
            progress,
        )
        .map_err(|e| {
            SynthError::TooLarge(match e {
                Overflow::Cells => format!(
                    "{} model states × {} DFA states exceed 2^32",
                    mdp.num_states, dfa.num_states
                ),
                Overflow::Transitions => "more than 2^32 product transitions".to_string(),
            })
        })
    }

    /// Number of reachable product states.
    pub fn num_states(&self) -> u32 {
        self.model_state.len() as u32
    }

    /// Number of product transitions.
    pub fn num_transitions(&self) -> usize {
        self.succ.len()
    }

    /// The product state `(s, q)`, if reachable.
    pub fn id(&self, s: u32, q: u32) -> Option<u32> {
        let cell = (s as usize).checked_mul(self.dfa_states as usize)? + q as usize;
        match self.index.get(cell) {
            Some(&id) if id != UNVISITED && q < self.dfa_states => Some(id),
            _ => None,
        }
    }

    /// The product successor of model transition `t` taken in product state
    /// `p` (whose model state is `s`); `None` for bad (unexpanded) states.
    pub fn succ_of(&self, mdp: &Mdp, p: u32, t: usize) -> Option<u32> {
        if self.bad[p as usize] {
            return None;
        }
        let s = self.model_state[p as usize];
        let i = self.trans_start[p as usize] as usize + (t - first_trans(mdp, s));
        self.succ.get(i).copied()
    }
}
