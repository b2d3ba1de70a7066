//! The almost-sure winning region of `G ¬bad` and the maximally permissive
//! allowed actions.
//!
//! `W = νX. (S⊗ \ F⊗) ∩ CPre(X)`, where (with the name semantics of the
//! [module docs](super)) `CPre(X)` holds the states with an action name all
//! of whose choices keep their whole support in `X`. Almost-sure and sure
//! winning coincide for safety on finite MDPs, so only supports matter.
//!
//! # Sweeps first, then the linear-time worklist
//!
//! The fixed point is computed in *layers*: rank 0 holds the bad and the
//! deadlocked (choice-less) product states, and rank `r + 1` the live
//! states all of whose groups have a transition into a state of rank at
//! most `r`. A forward *sweep* finds the next layer by reading every
//! transition of the live states once, in order, with no memory beyond the
//! per-state arrays; most shields' attractors are a few layers deep (the
//! 10^6-state grid's is one), so the fixed point often ends after a sweep
//! or two without reverse edges. After [`MAX_SWEEPS`] sweeps it goes on with the
//! worklist below from the last layer found, which walks each transition
//! once more at most, so deep attractors stay linear. Both compute the
//! same layers, so the ranks (and all the rest) do not depend on where the
//! hand-over happens; a property test compares every split.
//!
//! # The linear-time worklist
//!
//! A *product group* is a pair (product state, action name of its model
//! state); the groups of a product state are numbered `0..k` (`k ≤ 32`, the
//! order of [`ActionGroups::of_state`]), so the dead groups of a state fit
//! one `u32` bit mask. Each product group is alive until one of its
//! transitions is found to lead to a removed state; each product state
//! counts its live groups. The worklist starts with the bad and the
//! deadlocked (choice-less) product states; removing a state walks its
//! reverse edges, kills the groups they belong to (each group dies once)
//! and removes a predecessor when its last group dies (each state is
//! removed once). Every product transition is thus visited at most once
//! forwards (building the reverse CSR) and once backwards, so the phase is
//! `O(states + transitions)`.
//!
//! # Memory layout of the worklist
//!
//! A reverse edge is one packed word `p << bits | i` (source product state
//! `p`, its group `i`, `bits` wide enough for the largest group count): a
//! `u32` when that fits, which is the usual case (4 bytes per transition),
//! and a `u64` otherwise. The worklist then touches only arrays indexed by
//! product state (dead masks, live counts, ranks), which the breadth-first
//! numbering of the product keeps close together, instead of a separate
//! per-group array with a random access per edge. The reverse CSR is built
//! by counting sort in place (no second cursor array).
//!
//! The worklist is FIFO, so states leave in non-decreasing *rank*: rank 0
//! for bad and deadlocked states, and `1 + r` for a state whose last live
//! group died through a successor of rank `r`. The rank is the number of
//! steps within which the environment can force a violation (the attractor
//! layer), which [`super::explain`] uses for shortest counterexamples.

// Loops run over product-state ids that index several parallel arrays.
#![allow(clippy::needless_range_loop)]
use crate::model::Mdp;

use super::groups::ActionGroups;
use super::product::{first_trans, Product};
use super::{Progress, SynthError};

/// Rank of a winning state (never removed).
pub const NOT_REMOVED: u32 = u32::MAX;

/// The winning region and allowed actions of a product.
#[derive(Debug, Clone, Default)]
pub struct Winning {
    /// Whether each product state is winning.
    pub winning: Vec<bool>,
    /// Allowed-action mask (bit = action index) of each product state;
    /// non-empty exactly on winning states.
    pub allowed: Vec<u32>,
    /// Removal rank of each losing state ([`NOT_REMOVED`] for winning ones).
    pub rank: Vec<u32>,
    /// Number of product groups that died (have a transition into a
    /// removed state).
    pub groups_killed: u64,
    /// Number of forward sweeps run (see the module docs).
    pub sweeps: u32,
    /// Whether the fixed point went on over reverse edges after
    /// [`MAX_SWEEPS`] sweeps.
    pub reverse_edges: bool,
}

/// Forward sweeps before the fixed point builds reverse edges. A sweep
/// reads the transitions of the live states once, in order and without
/// extra memory; the reverse edges cost 4–8 bytes per transition. Measured
/// (`perf`, 2026-12-24): on the 10^6-state grid (depth 1) one sweep took
/// about 25 ms where the reverse edges and the worklist had taken about
/// 68 ms; on firewire (1.9·10^6 states, empty winning region, deep) a
/// sweep took about 6 ms and the reverse edges with the worklist about
/// 135 ms. Two sweeps cover the shallow attractors and cost a deep one at
/// most two sweeps more than the worklist alone.
pub const MAX_SWEEPS: u32 = 2;

/// A packed reverse edge `p << bits | i` (see the module docs).
trait Edge: Copy + Default + Send {
    /// Packs source state `p` and group `i` (`i < 2^bits`).
    fn pack(p: usize, i: u32, bits: u32) -> Self;
    /// The source state and the group.
    fn unpack(self, bits: u32) -> (usize, u32);
}

impl Edge for u32 {
    #[inline]
    fn pack(p: usize, i: u32, bits: u32) -> Self {
        ((p as u32) << bits) | i
    }
    #[inline]
    fn unpack(self, bits: u32) -> (usize, u32) {
        ((self >> bits) as usize, self & ((1u32 << bits) - 1))
    }
}

impl Edge for u64 {
    #[inline]
    fn pack(p: usize, i: u32, bits: u32) -> Self {
        ((p as u64) << bits) | u64::from(i)
    }
    #[inline]
    fn unpack(self, bits: u32) -> (usize, u32) {
        (
            (self >> bits) as usize,
            (self & ((1u64 << bits) - 1)) as u32,
        )
    }
}

/// Reverse edges: for each product state `x`, the (state, group) pairs with
/// a transition into `x`, `edges[start[x]..start[x + 1]]`.
struct Reverse<E> {
    start: Vec<u32>,
    edges: Vec<E>,
}

impl Winning {
    /// Computes the winning region of `product` (explored from `mdp`).
    pub fn compute(
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        progress: &mut dyn Progress,
    ) -> Result<Winning, SynthError> {
        Self::compute_with(mdp, groups, product, MAX_SWEEPS, progress)
    }

    /// [`Winning::compute`] with at most `max_sweeps` forward sweeps before
    /// the reverse edges (0: reverse edges from the start, `u32::MAX`:
    /// sweeps only). Every choice gives the same result; this one is for
    /// tests and measurements.
    pub fn compute_with(
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        max_sweeps: u32,
        progress: &mut dyn Progress,
    ) -> Result<Winning, SynthError> {
        let n = product.num_states() as usize;
        progress.start("winning region", Some(n as u64));
        // Live groups per state; at most 32 names per state (checked before
        // synthesis), so a `u8` count and a `u32` dead mask suffice.
        let mut alive = vec![0u8; n];
        let mut widest = 0usize;
        for p in 0..n {
            if !product.bad[p] {
                let k = groups.of_state(mdp, product.model_state[p]).len();
                if k > 32 {
                    return Err(SynthError::TooManyActions(k));
                }
                alive[p] = k as u8;
                widest = widest.max(k);
            }
        }
        let mut fp = Fixpoint {
            dead: vec![0u32; n],
            rank: vec![NOT_REMOVED; n],
            alive,
            killed: 0,
        };
        let mut layer: Vec<u32> = Vec::new();
        for p in 0..n {
            if product.bad[p] || fp.alive[p] == 0 {
                fp.rank[p] = 0;
                layer.push(p as u32);
            }
        }
        let mut sweeps = 0u32;
        let mut reverse_edges = false;
        let mut r = 0u32;
        while !layer.is_empty() {
            if sweeps == max_sweeps {
                let bits = usize::BITS - widest.saturating_sub(1).leading_zeros();
                if (n as u64) << bits <= 1u64 << 32 {
                    fp.worklist::<u32>(mdp, groups, product, bits, layer, progress);
                } else {
                    fp.worklist::<u64>(mdp, groups, product, bits, layer, progress);
                }
                reverse_edges = true;
                break;
            }
            layer = fp.sweep(mdp, groups, product, r);
            sweeps += 1;
            r += 1;
            progress.update(u64::from(sweeps));
        }
        let Fixpoint {
            dead, rank, killed, ..
        } = fp;
        let mut allowed = vec![0u32; n];
        let mut winning = vec![false; n];
        for p in 0..n {
            if rank[p] != NOT_REMOVED {
                continue;
            }
            winning[p] = true;
            let gs = groups.of_state(mdp, product.model_state[p]);
            for (i, g) in gs.enumerate() {
                if dead[p] & (1 << i) == 0 {
                    allowed[p] |= 1 << groups.action(mdp, g);
                }
            }
        }
        progress.finish();
        Ok(Winning {
            winning,
            allowed,
            rank,
            groups_killed: killed,
            sweeps,
            reverse_edges,
        })
    }
}

/// The fixed point's state: which groups are dead, how many are alive, and
/// the removal rank of each product state.
struct Fixpoint {
    dead: Vec<u32>,
    alive: Vec<u8>,
    rank: Vec<u32>,
    killed: u64,
}

impl Fixpoint {
    /// One forward sweep: every group of a live state with a transition
    /// into a state of rank at most `r` dies, and a state whose last group
    /// dies gets rank `r + 1` (the states of rank `r + 1` are returned).
    /// States removed in this sweep have rank `r + 1 > r`, so they do not
    /// count within it: the sweep computes exactly the next layer.
    fn sweep(&mut self, mdp: &Mdp, groups: &ActionGroups, product: &Product, r: u32) -> Vec<u32> {
        let mut layer = Vec::new();
        for p in 0..self.rank.len() {
            if self.rank[p] != NOT_REMOVED {
                continue;
            }
            let s = product.model_state[p];
            let first = first_trans(mdp, s);
            let g0 = groups.of_state(mdp, s).start as u32;
            let row = product.row(mdp, p as u32);
            let mut dead = self.dead[p];
            for c in mdp.choices(s) {
                let bit = 1u32 << (groups.group_of(c) - g0);
                if dead & bit == 0
                    && mdp
                        .transitions(c)
                        .any(|t| self.rank[row[t - first] as usize] <= r)
                {
                    dead |= bit;
                    self.killed += 1;
                    self.alive[p] -= 1;
                }
            }
            self.dead[p] = dead;
            if self.alive[p] == 0 {
                layer.push(p as u32);
            }
        }
        for &p in &layer {
            self.rank[p as usize] = r + 1;
        }
        layer
    }

    /// The worklist over reverse edges of type `E`, from the states of the
    /// last layer found (`queue`): every state of a lower rank has been
    /// removed with all its edges' groups dead, so the worklist goes on
    /// where the sweeps stopped and ends with the same ranks.
    fn worklist<E: Edge>(
        &mut self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        bits: u32,
        mut queue: Vec<u32>,
        progress: &mut dyn Progress,
    ) {
        let rev = reverse::<E>(mdp, groups, product, bits);
        let mut head = 0;
        while head < queue.len() {
            let x = queue[head] as usize;
            head += 1;
            let r = self.rank[x];
            for &e in &rev.edges[rev.start[x] as usize..rev.start[x + 1] as usize] {
                let (p, i) = e.unpack(bits);
                let bit = 1u32 << i;
                if self.dead[p] & bit != 0 {
                    continue;
                }
                self.dead[p] |= bit;
                self.killed += 1;
                self.alive[p] -= 1;
                if self.alive[p] == 0 && self.rank[p] == NOT_REMOVED {
                    self.rank[p] = r + 1;
                    queue.push(p as u32);
                }
            }
            if head.is_multiple_of(65536) {
                progress.update(head as u64);
            }
        }
    }
}

impl Winning {
    /// Whether product state `p` is winning.
    pub fn is_winning(&self, p: u32) -> bool {
        self.winning[p as usize]
    }

    /// Number of winning states.
    pub fn num_winning(&self) -> usize {
        self.winning.iter().filter(|&&w| w).count()
    }
}

/// Builds the reverse edges by counting sort over the successors.
///
/// `start` has `n + 2` entries: the in-degree of `x` is counted at
/// `x + 2`, so after the prefix sum `start[x + 1]` is where the edges
/// into `x` begin and serves as the fill cursor; after the fill it has
/// advanced to the end of `x`'s block, which is where `x + 1`'s begins,
/// so `start[..=n]` is the finished CSR index.
fn reverse<E: Edge>(mdp: &Mdp, groups: &ActionGroups, product: &Product, bits: u32) -> Reverse<E> {
    let n = product.num_states() as usize;
    let mut start = vec![0u32; n + 2];
    for t in product.successors(mdp) {
        start[t as usize + 2] += 1;
    }
    for i in 2..n + 2 {
        start[i] += start[i - 1];
    }
    let mut edges = vec![E::default(); product.num_transitions()];
    for p in 0..n {
        if product.bad[p] {
            continue;
        }
        let s = product.model_state[p];
        let first = first_trans(mdp, s);
        let g0 = groups.of_state(mdp, s).start as u32;
        let row = product.row(mdp, p as u32);
        for c in mdp.choices(s) {
            let e = E::pack(p, groups.group_of(c) - g0, bits);
            for t in mdp.transitions(c) {
                let cursor = &mut start[row[t - first] as usize + 1];
                edges[*cursor as usize] = e;
                *cursor += 1;
            }
        }
    }
    start.truncate(n + 1);
    Reverse { start, edges }
}
