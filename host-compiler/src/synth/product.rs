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

impl Product {
    /// Explores the product reachable from the initial states, breadth first.
    pub fn explore(
        mdp: &Mdp,
        dfa: &Dfa,
        state_class: &[u32],
        progress: &mut dyn Progress,
    ) -> Result<Product, SynthError> {
        let q_n = dfa.num_states as usize;
        let c_n = dfa.num_classes as usize;
        let cells = (mdp.num_states as usize)
            .checked_mul(q_n)
            .filter(|&n| n < UNVISITED as usize)
            .ok_or_else(|| {
                SynthError::TooLarge(format!(
                    "{} model states × {} DFA states exceed 2^32",
                    mdp.num_states, q_n
                ))
            })?;
        let mut p = Product {
            dfa_states: dfa.num_states,
            index: vec![UNVISITED; cells],
            trans_start: vec![0],
            ..Default::default()
        };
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
        for &s0 in &mdp.initial {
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
                let (lo, hi) = (first_trans(mdp, s), first_trans(mdp, s + 1));
                let row = q as usize * c_n;
                for t in lo..hi {
                    let s2 = mdp.succ[t];
                    let q2 = dfa.delta[row + state_class[s2 as usize] as usize];
                    let id = visit(&mut p, s2, q2);
                    p.succ.push(id);
                }
                if p.succ.len() >= u32::MAX as usize {
                    return Err(SynthError::TooLarge(
                        "more than 2^32 product transitions".to_string(),
                    ));
                }
            }
            p.trans_start.push(p.succ.len() as u32);
            next += 1;
            if next % 65536 == 0 {
                progress.update(next as u64);
            }
        }
        progress.finish();
        Ok(p)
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
