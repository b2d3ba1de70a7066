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
//!
//! # Products that are the model
//!
//! For the usual shield formula (`G !bad`, and any DFA whose state after a
//! letter does not depend on the state before it) every model state is
//! reached with one DFA state only, and the breadth-first product numbers
//! its states exactly as the model does (the model is explored breadth
//! first too). Then product state `p` is model state `p` and its
//! successors are the model's: storing them again would copy the model's
//! largest array. The exploration therefore stores nothing while every
//! product state it assigns gets the number of its model state
//! ([`Product::is_model`]); at the first state that does not, it copies
//! the successor blocks of the states expanded so far and goes on storing.
//! The dense `(s, q)` index is not built either: `(s, q)` is state `s`
//! when `q` is its DFA state. Readers go through [`Product::row`] and
//! [`Product::successors`], which answer the same in both cases. When,
//! moreover, the DFA state after a letter does not depend on the state
//! before it, a successor that already has its number takes no DFA step at
//! all: only new states read their letter class (on the 10^6 grid this
//! drops two scattered loads per transition, ≈ 45 ms of 0.52 s).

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
    /// Product successor of each product transition; empty when the product
    /// is the model ([`Product::is_model`]): read it through [`Product::row`].
    succ: Vec<u32>,
    /// The product state of each initial model state, in `mdp.initial` order.
    pub initial: Vec<u32>,
    /// Dense map `s * Q + q` to the product state id, or [`UNVISITED`];
    /// empty when the product is the model.
    index: Vec<u32>,
    /// Whether product state `p` is model state `p` for every `p`, with the
    /// model's successors (see the module docs).
    is_model: bool,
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
/// With `may_be_model` false the successors are always stored (callers
/// that read [`Product`]'s arrays themselves).
#[allow(clippy::too_many_arguments)]
pub(crate) fn explore_reachable(
    num_states: u32,
    initial: &[u32],
    first_trans: impl Fn(u32) -> usize,
    succ: &[u32],
    dfa: &Dfa,
    state_class: &[u32],
    may_be_model: bool,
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
        succ: Vec::new(),
        initial: Vec::with_capacity(initial.len()),
        index: if may_be_model {
            Vec::new()
        } else {
            vec![UNVISITED; cells]
        },
        is_model: may_be_model,
    };
    p.trans_start.push(0);
    // While the product is the model, state `(s, q)` has number `s` and the
    // dense index is not built: `(s, q)` is known iff `s` is below the
    // number of states and `q` is its DFA state, and a new one gets number
    // `s` iff `s` is the next number. Any other new state leaves that mode:
    // the index of the states so far is built and the general path goes on.
    let visit = |p: &mut Product, s: u32, q: u32| -> u32 {
        let len = p.model_state.len() as u32;
        if p.is_model {
            if s < len && p.dfa_state[s as usize] == q {
                return s;
            }
            if s == len {
                p.model_state.push(s);
                p.dfa_state.push(q);
                p.bad.push(dfa.bad[q as usize]);
                return s;
            }
            p.is_model = false;
            p.index = vec![UNVISITED; cells];
            for (x, &qx) in p.dfa_state.iter().enumerate() {
                p.index[x * q_n + qx as usize] = x as u32;
            }
        }
        let cell = s as usize * q_n + q as usize;
        let id = p.index[cell];
        if id != UNVISITED {
            return id;
        }
        p.index[cell] = len;
        p.model_state.push(s);
        p.dfa_state.push(q);
        p.bad.push(dfa.bad[q as usize]);
        len
    };
    for &s0 in initial {
        let q = dfa.delta[dfa.initial as usize * c_n + state_class[s0 as usize] as usize];
        let id = visit(&mut p, s0, q);
        p.initial.push(id);
    }
    if !p.is_model {
        p.succ.reserve(succ.len());
    }
    // Whether the DFA's state after a letter never depends on the state
    // before it, among the states that are expanded (not bad). Then, while
    // the product is the model, a successor `s2` already numbered needs no
    // DFA step: its DFA state was set to `δ(q, L(s2))` for some non-bad `q`
    // (or the initial state, which is not bad when anything is expanded),
    // which is the same for every non-bad `q`, so `visit` would return `s2`.
    // Only new states (`s2` at the next number, or past it) take `visit`.
    let letter_determined = {
        let mut rows = (0..q_n)
            .filter(|&q| !dfa.bad[q])
            .map(|q| &dfa.delta[q * c_n..(q + 1) * c_n]);
        let first = rows.next();
        first.is_some_and(|r0| rows.all(|r| r == r0))
    };
    // Product transitions so far (the successors stored, unless the product
    // is still the model).
    let mut transitions = 0usize;
    progress.start("exploring the product", None);
    // Breadth first: product ids are assigned in visiting order, so the
    // queue is the id range itself.
    let mut next = 0usize;
    while next < p.model_state.len() {
        let (s, q) = (p.model_state[next], p.dfa_state[next]);
        if !p.bad[next] {
            let row = q as usize * c_n;
            let model_row = &succ[first_trans(s)..first_trans(s + 1)];
            for (k, &s2) in model_row.iter().enumerate() {
                if letter_determined && p.is_model && (s2 as usize) < p.model_state.len() {
                    continue;
                }
                let q2 = dfa.delta[row + state_class[s2 as usize] as usize];
                let was_model = p.is_model;
                let id = visit(&mut p, s2, q2);
                if was_model && !p.is_model {
                    // The first state numbered apart from its model state.
                    // Until here every expanded state `x` was model state
                    // `x` with the model's successors: copy them.
                    p.succ.reserve(succ.len());
                    for x in 0..next {
                        if !p.bad[x] {
                            let x = x as u32;
                            p.succ
                                .extend_from_slice(&succ[first_trans(x)..first_trans(x + 1)]);
                        }
                    }
                    p.succ.extend_from_slice(&model_row[..k]);
                }
                if !p.is_model {
                    p.succ.push(id);
                }
            }
            transitions += model_row.len();
            if transitions >= u32::MAX as usize {
                return Err(Overflow::Transitions);
            }
        }
        p.trans_start.push(transitions as u32);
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
        Self::explore_with(mdp, dfa, state_class, true, progress)
    }

    /// [`Product::explore`], storing the successors even when the product
    /// is the model (`share_model` false): the same product, for tests and
    /// measurements.
    pub fn explore_with(
        mdp: &Mdp,
        dfa: &Dfa,
        state_class: &[u32],
        share_model: bool,
        progress: &mut dyn Progress,
    ) -> Result<Product, SynthError> {
        explore_reachable(
            mdp.num_states,
            &mdp.initial,
            |s| first_trans(mdp, s),
            &mdp.succ,
            dfa,
            state_class,
            share_model,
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
        self.trans_start.last().map_or(0, |&t| t as usize)
    }

    /// Whether product state `p` is model state `p` for every `p`, with the
    /// model's successors, so that none are stored (see the module docs).
    pub fn is_model(&self) -> bool {
        self.is_model
    }

    /// The product state `(s, q)`, if reachable.
    pub fn id(&self, s: u32, q: u32) -> Option<u32> {
        if q >= self.dfa_states {
            return None;
        }
        if self.is_model {
            return (self.dfa_state.get(s as usize) == Some(&q)).then_some(s);
        }
        let cell = (s as usize).checked_mul(self.dfa_states as usize)? + q as usize;
        match self.index.get(cell) {
            Some(&id) if id != UNVISITED => Some(id),
            _ => None,
        }
    }

    /// The product successors of product state `p` (explored from `mdp`),
    /// one per transition of its model state `s`: model transition `t` leads
    /// to `row(mdp, p)[t - first_trans(mdp, s)]`. Empty for bad
    /// (unexpanded) states.
    #[inline]
    pub fn row<'a>(&'a self, mdp: &'a Mdp, p: u32) -> &'a [u32] {
        let p = p as usize;
        if self.bad[p] {
            return &[];
        }
        if self.is_model {
            return &mdp.succ[first_trans(mdp, p as u32)..first_trans(mdp, p as u32 + 1)];
        }
        &self.succ[self.trans_start[p] as usize..self.trans_start[p + 1] as usize]
    }

    /// Every product transition's successor, in product-transition order
    /// (the rows of the states one after the other).
    pub fn successors<'a>(&'a self, mdp: &'a Mdp) -> impl Iterator<Item = u32> + 'a {
        let stored = (!self.is_model).then(|| self.succ.iter().copied());
        let rows = self
            .is_model
            .then(|| (0..self.num_states()).flat_map(move |p| self.row(mdp, p).iter().copied()));
        stored
            .into_iter()
            .flatten()
            .chain(rows.into_iter().flatten())
    }

    /// The product successor of model transition `t` taken in product state
    /// `p` (whose model state is `s`); `None` for bad (unexpanded) states.
    pub fn succ_of(&self, mdp: &Mdp, p: u32, t: usize) -> Option<u32> {
        let s = *self.model_state.get(p as usize)?;
        self.row(mdp, p)
            .get(t.checked_sub(first_trans(mdp, s))?)
            .copied()
    }

    /// The stored arrays, for products whose successors are always stored
    /// (`may_be_model` false in [`explore_reachable`]).
    pub(crate) fn take_stored(&mut self) -> (Vec<u32>, Vec<u32>) {
        debug_assert!(!self.is_model);
        (
            std::mem::take(&mut self.succ),
            std::mem::take(&mut self.index),
        )
    }
}
