//! Deflation of end components for the game of same-named choices (bounded
//! value iteration for stochastic games: Kelmendi, Krämer, Křetínský,
//! Weininger, CAV 2018; Eisentraut et al. 2022).
//!
//! In the game, the name chooser (who wants safety) picks a name and the
//! resolver (who wants to reach bad) picks one of its choices. The lower
//! bound `lo` of the safety value is `1 −` the resolver's upper bound on
//! reaching bad, and that is the bound that can stall: in a set of states
//! where the chooser can keep picking names and the resolver can keep
//! picking choices that stay inside, `lo` may sit at any common value
//! below the true one. A [`Deflation`] pass finds such sets and raises
//! `lo` on them to the best value the resolver can get by *leaving*:
//!
//! 1. In every undecided state `p`, keep the names that are optimal for
//!    the converging bound `hi`: `hi(p, a) ≥ max_b hi(p, b) − τ`, with the
//!    tolerance `τ` absorbing rounding.
//! 2. Compute the maximal end components of the graph of kept names and
//!    their choices that stay inside (the usual refinement: strongly
//!    connected components, drop the choices that leave their component and
//!    the states left without a choice, repeat until stable).
//! 3. For each component `T`: `bestExit(T)` is the minimum, over the kept
//!    names `a` of states `p ∈ T` that have a choice staying in `T` and over
//!    their choices `c` with a successor outside `T`, of
//!    `Σ_t P(t) · lo(succ t)`; raise `lo(p)` to `bestExit(T)` on `T`.
//!
//! Only the resolver's exits count. A name the chooser could take to leave
//! `T` (a name not kept, or one without a staying choice) only adds options
//! for the player who maximises, so it can only raise the value; counting
//! it would pin `bestExit` at the value of the worst such name (a name into
//! bad would keep `lo` at 0) and stop the iteration from converging.
//!
//! **Soundness** (for any set `T` of undecided states and any non-empty
//! name sets `K(p)`, whatever `hi` and `τ` are). Let `x` be the value,
//! which is the greatest fixed point of the Bellman operator `B` (1 on `W`,
//! 0 on bad), and `e = min` over the exit choices `c` of kept names of
//! `Σ P · x(succ)`. Suppose `m = min_T x < e` and let `T_m` be the states of
//! `T` where `x = m`. Raise `x` by a small `δ` on `T_m` to get `x'`. For
//! `p ∈ T_m` and a kept name `a`, an exit choice of `a` has value
//! `≥ e > m + δ`, and a staying choice has all successors in `T` where
//! `x' ≥ m + δ` (states of `T \ T_m` have `x > m`; take `δ` below that
//! margin). So `B(x')(p) ≥ m + δ = x'(p)`; elsewhere `B(x') ≥ B(x) = x =
//! x'`. Then `x' ≤ B(x')` and, `B` being monotone, `x'` lies below the
//! greatest fixed point `x`: a contradiction. Hence `x ≥ e` on `T`, and
//! with `lo ≤ x`, `x ≥ bestExit_lo(T)`: raising `lo` keeps it a lower
//! bound. (If `T` had no exit, `T` with its kept names would be a trap
//! without bad states, i.e. inside `W`; such a `T` is skipped.)
//!
//! **Convergence** is the theorem of Kelmendi et al.: with the chooser
//! restricted to the optimal names of the converging bound, the value is
//! constant on each maximal end component and equal to its best exit, so
//! repeated deflation between Bellman sweeps drives `lo` to the value. In
//! floating point the optimal names are those within `τ`; should the
//! iteration still stop moving (a name set that rounding made too small),
//! the caller widens `τ`, which soundness allows.
//!
//! **Cost.** Once `hi` has settled the components are reused and a pass
//! is about one sweep. Components whose exits lead into each other rise
//! together only geometrically, one step per pass (a 105-state random game
//! in `tests/quant_game.rs` takes 9,544 sweeps to 1e-9); nested components
//! rise one level per pass.

// Loops run over product-state ids that index several parallel arrays.
#![allow(clippy::needless_range_loop)]
use crate::model::Mdp;

use super::super::groups::ActionGroups;
use super::super::product::{first_trans, Product};
use super::group_values_by;

/// No component (state outside the candidate set).
pub(super) const NONE: u32 = u32::MAX;

/// The first tolerance for "optimal w.r.t. `hi`" (rounding of the sums).
pub(super) const FIRST_TOLERANCE: f64 = 1e-12;

/// Deflation state kept between passes: the name masks of the last pass
/// and the end components computed from them (reused while the masks do
/// not change, which is the common case once `hi` has settled).
pub(super) struct Deflation {
    /// Current tolerance `τ`.
    pub tolerance: f64,
    /// Kept-name mask per product state (bit `i`: the `i`-th group of the
    /// state's model state); 0 outside the undecided states.
    kept: Vec<u32>,
    /// Component of each product state, [`NONE`] outside every component.
    block: Vec<u32>,
    /// The states in some component.
    members: Vec<u32>,
    /// Whether `block` was computed from the current `kept`.
    valid: bool,
    /// Scratch: group values.
    buf: Vec<f64>,
}

impl Deflation {
    /// A deflation over `n` product states.
    pub fn new(n: usize) -> Self {
        Deflation {
            tolerance: FIRST_TOLERANCE,
            kept: vec![0; n],
            block: vec![NONE; n],
            members: Vec::new(),
            valid: false,
            buf: Vec::new(),
        }
    }

    /// One pass over the undecided states `maybe`: raises `lo` on every
    /// maximal end component of the `hi`-optimal names to its best exit.
    /// Returns whether some `lo` rose.
    pub fn run(
        &mut self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        maybe: &[usize],
        lo: &mut [f64],
        hi: &[f64],
    ) -> bool {
        let mut masks_changed = !self.valid;
        for &p in maybe {
            group_values_by(mdp, groups, product, p, |q| hi[q], &mut self.buf);
            let best = self.buf.iter().copied().fold(0.0, f64::max);
            let mut mask = 0u32;
            for (i, &v) in self.buf.iter().enumerate() {
                if v >= best - self.tolerance {
                    mask |= 1 << i;
                }
            }
            if self.kept[p] != mask {
                self.kept[p] = mask;
                masks_changed = true;
            }
        }
        if masks_changed {
            self.end_components(mdp, groups, product, maybe);
            self.valid = true;
        }
        self.raise(mdp, groups, product, lo)
    }

    /// Whether choice `c` taken in product state `p` has all its successors
    /// in `p`'s current block.
    #[inline]
    fn stays(&self, mdp: &Mdp, product: &Product, p: usize, c: usize) -> bool {
        let s = product.model_state[p];
        let first = first_trans(mdp, s);
        let row = product.row(mdp, p as u32);
        let b = self.block[p];
        mdp.transitions(c)
            .all(|t| self.block[row[t - first] as usize] == b)
    }

    /// The maximal end components of the kept names (into `block`).
    fn end_components(
        &mut self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        maybe: &[usize],
    ) {
        let n = self.block.len();
        self.block.fill(NONE);
        self.members.clear();
        for &p in maybe {
            if self.kept[p] != 0 {
                self.block[p] = 0;
                self.members.push(p as u32);
            }
        }
        let mut blocks = 1usize;
        // Edge range of each member in `adj` (indexed by product state).
        let mut adj_range = vec![(0u32, 0u32); n];
        let mut adj: Vec<u32> = Vec::new();
        let mut scc = Tarjan::new(n);
        loop {
            // Edges of the choices (of kept names) that stay in their block.
            adj.clear();
            let mut removed = false;
            for i in 0..self.members.len() {
                let p = self.members[i] as usize;
                let s = product.model_state[p];
                let first = first_trans(mdp, s);
                let row = product.row(mdp, p as u32);
                let start = adj.len();
                for (k, g) in groups.of_state(mdp, s).enumerate() {
                    if self.kept[p] & (1 << k) == 0 {
                        continue;
                    }
                    for c in groups.choices(g) {
                        if self.stays(mdp, product, p, c) {
                            adj.extend(mdp.transitions(c).map(|t| row[t - first]));
                        }
                    }
                }
                adj_range[p] = (start as u32, adj.len() as u32);
                if adj.len() == start {
                    self.block[p] = NONE;
                    removed = true;
                }
            }
            self.members.retain(|&p| self.block[p as usize] != NONE);
            // Edges into removed states are skipped by the search.
            let comps = scc.run(&self.members, &adj_range, &adj, &self.block);
            let stable = !removed && comps == blocks;
            for &p in &self.members {
                self.block[p as usize] = scc.comp[p as usize];
            }
            blocks = comps;
            if stable || self.members.is_empty() {
                break;
            }
        }
    }

    /// Raises `lo` on every component to its best exit.
    fn raise(&self, mdp: &Mdp, groups: &ActionGroups, product: &Product, lo: &mut [f64]) -> bool {
        let blocks = self
            .members
            .iter()
            .map(|&p| self.block[p as usize] as usize + 1)
            .max()
            .unwrap_or(0);
        let mut best = vec![f64::INFINITY; blocks];
        for &p in &self.members {
            let p = p as usize;
            let s = product.model_state[p];
            let first = first_trans(mdp, s);
            let row = product.row(mdp, p as u32);
            let b = self.block[p] as usize;
            for (i, g) in groups.of_state(mdp, s).enumerate() {
                if self.kept[p] & (1 << i) == 0 {
                    continue;
                }
                let cs = groups.choices(g);
                // Only names with a choice inside the component are its
                // names at `p` (the others are the chooser's exits).
                if !cs.clone().any(|c| self.stays(mdp, product, p, c)) {
                    continue;
                }
                for c in cs {
                    if self.stays(mdp, product, p, c) {
                        continue;
                    }
                    let mut sum = 0.0;
                    for t in mdp.transitions(c) {
                        sum += mdp.prob[t] * lo[row[t - first] as usize];
                    }
                    best[b] = best[b].min(sum);
                }
            }
        }
        let mut raised = false;
        for &p in &self.members {
            let p = p as usize;
            let e = best[self.block[p] as usize];
            // No exit: a trap without bad states, impossible outside W.
            if e.is_finite() && e > lo[p] {
                lo[p] = e.min(1.0);
                raised = true;
            }
        }
        raised
    }
}

/// Iterative Tarjan over a CSR graph restricted to the states of one block
/// each (an edge counts only within its source's block).
pub(super) struct Tarjan {
    index: Vec<u32>,
    low: Vec<u32>,
    on_stack: Vec<bool>,
    /// Component of each visited state.
    pub(super) comp: Vec<u32>,
    stack: Vec<u32>,
    /// Call stack: (state, next edge position).
    calls: Vec<(u32, u32)>,
}

impl Tarjan {
    pub(super) fn new(n: usize) -> Self {
        Tarjan {
            index: vec![NONE; n],
            low: vec![0; n],
            on_stack: vec![false; n],
            comp: vec![NONE; n],
            stack: Vec::new(),
            calls: Vec::new(),
        }
    }

    /// Numbers the strongly connected components of the graph on `nodes`
    /// (edges `adj[adj_range[p].0..adj_range[p].1]`, kept only when both
    /// ends are in the same `block`) from 0; returns their number.
    pub(super) fn run(
        &mut self,
        nodes: &[u32],
        adj_range: &[(u32, u32)],
        adj: &[u32],
        block: &[u32],
    ) -> usize {
        for &p in nodes {
            self.index[p as usize] = NONE;
            self.on_stack[p as usize] = false;
        }
        let mut next_index = 0u32;
        let mut comps = 0u32;
        for &root in nodes {
            if self.index[root as usize] != NONE {
                continue;
            }
            self.open(root, &mut next_index, adj_range);
            while let Some(&(v, pos)) = self.calls.last() {
                let vu = v as usize;
                if pos < adj_range[vu].1 {
                    if let Some(top) = self.calls.last_mut() {
                        top.1 += 1;
                    }
                    let w = adj[pos as usize];
                    let wu = w as usize;
                    if block[wu] != block[vu] {
                        continue;
                    }
                    if self.index[wu] == NONE {
                        self.open(w, &mut next_index, adj_range);
                    } else if self.on_stack[wu] {
                        self.low[vu] = self.low[vu].min(self.index[wu]);
                    }
                    continue;
                }
                self.calls.pop();
                if let Some(&(u, _)) = self.calls.last() {
                    self.low[u as usize] = self.low[u as usize].min(self.low[vu]);
                }
                if self.low[vu] == self.index[vu] {
                    while let Some(w) = self.stack.pop() {
                        self.on_stack[w as usize] = false;
                        self.comp[w as usize] = comps;
                        if w == v {
                            break;
                        }
                    }
                    comps += 1;
                }
            }
        }
        comps as usize
    }

    fn open(&mut self, v: u32, next_index: &mut u32, adj_range: &[(u32, u32)]) {
        let vu = v as usize;
        self.index[vu] = *next_index;
        self.low[vu] = *next_index;
        *next_index += 1;
        self.stack.push(v);
        self.on_stack[vu] = true;
        self.calls.push((v, adj_range[vu].0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tarjan_numbers_components_within_blocks() {
        // 0 ⇄ 1 → 2 ⇄ 3, 4 alone; the edge 1 → 2 crosses no block but the
        // edge 3 → 4 does (4 is in block 1) and is ignored.
        let edges: [&[u32]; 5] = [&[1], &[0, 2], &[3], &[2, 4], &[4]];
        let mut adj = Vec::new();
        let mut range = Vec::new();
        for e in edges {
            let start = adj.len() as u32;
            adj.extend_from_slice(e);
            range.push((start, adj.len() as u32));
        }
        let block = [0, 0, 0, 0, 1];
        let mut t = Tarjan::new(5);
        assert_eq!(t.run(&[0, 1, 2, 3, 4], &range, &adj, &block), 3);
        assert_eq!(t.comp[0], t.comp[1]);
        assert_eq!(t.comp[2], t.comp[3]);
        assert_ne!(t.comp[0], t.comp[2]);
        assert_ne!(t.comp[4], t.comp[0]);
        assert_ne!(t.comp[4], t.comp[2]);
    }

    /// One state's choices: (action, [(successor, probability)]).
    type StateSpec<'a> = &'a [(u32, &'a [(u32, f64)])];

    /// The cycle game of `tests/quant_game.rs`: `p0 ⇄ p1` under `go`, with
    /// resolver exits (bad 0.3 from `p0`, 0.2 from `p1`, else the goal 2)
    /// and the chooser's own exit `risky` (bad 0.5) from `p0`; bad is 3.
    fn cycle() -> (Mdp, Product, ActionGroups) {
        let mut m = Mdp {
            num_states: 4,
            initial: vec![0],
            state_choices: vec![0],
            choice_trans: vec![0],
            action_names: vec!["go".into(), "risky".into()],
            ..Default::default()
        };
        let states: [StateSpec<'_>; 4] = [
            &[
                (0, &[(1, 1.0)]),
                (0, &[(2, 0.7), (3, 0.3)]),
                (1, &[(2, 0.5), (3, 0.5)]),
            ],
            &[(0, &[(0, 1.0)]), (0, &[(2, 0.8), (3, 0.2)])],
            &[(0, &[(2, 1.0)])],
            &[(0, &[(3, 1.0)])],
        ];
        for choices in states {
            for &(a, succ) in choices {
                m.choice_action.push(a);
                for &(t, p) in succ {
                    m.succ.push(t);
                    m.prob.push(p);
                }
                m.choice_trans.push(m.succ.len() as u32);
            }
            m.state_choices.push(m.choice_action.len() as u32);
        }
        let (product, groups) =
            crate::synth::quant::tests::product_of_globally_not_bad(&mut m, vec![1 << 3]);
        (m, product, groups)
    }

    /// The bounds where plain interval iteration stalls: `lo` at `risky`'s
    /// 0.5, `hi` at the value 0.7. Returns the ids of `p0`, `p1` and the
    /// bounds.
    fn stalled(product: &Product) -> ([usize; 2], Vec<f64>, Vec<f64>) {
        let p0 = product.id(0, 0).unwrap() as usize;
        let p1 = product.id(1, 0).unwrap() as usize;
        let goal = product.id(2, 0).unwrap() as usize;
        let n = product.num_states() as usize;
        let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
        (lo[goal], hi[goal]) = (1.0, 1.0);
        for p in [p0, p1] {
            (lo[p], hi[p]) = (0.5, 0.7);
        }
        ([p0, p1], lo, hi)
    }

    #[test]
    fn deflation_lifts_the_stalled_cycle_to_its_best_resolver_exit() {
        let (m, product, groups) = cycle();
        let ([p0, p1], mut lo, hi) = stalled(&product);
        let mut d = Deflation::new(product.num_states() as usize);
        assert!(d.run(&m, &groups, &product, &[p1, p0], &mut lo, &hi));
        // min(0.7 from p0's exit, 0.8 from p1's exit).
        assert_eq!((lo[p0], lo[p1]), (0.7, 0.7));
        // A fixed point now: a second pass (reusing the components) raises
        // nothing.
        assert!(!d.run(&m, &groups, &product, &[p1, p0], &mut lo, &hi));
    }

    #[test]
    fn the_choosers_own_exits_do_not_count() {
        let (m, product, groups) = cycle();
        let ([p0, p1], mut lo, hi) = stalled(&product);
        let mut d = Deflation::new(product.num_states() as usize);
        // Every name kept: `risky` (0.5) is kept at p0 but has no choice
        // staying in the cycle, so it is the chooser's exit and does not
        // lower the best exit.
        d.tolerance = 1.0;
        assert!(d.run(&m, &groups, &product, &[p1, p0], &mut lo, &hi));
        assert_eq!((lo[p0], lo[p1]), (0.7, 0.7));
    }
}
