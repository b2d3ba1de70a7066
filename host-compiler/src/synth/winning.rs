//! The almost-sure winning region of `G ¬bad` and the maximally permissive
//! allowed actions.
//!
//! `W = νX. (S⊗ \ F⊗) ∩ CPre(X)`, where (with the name semantics of the
//! [module docs](super)) `CPre(X)` holds the states with an action name all
//! of whose choices keep their whole support in `X`. Almost-sure and sure
//! winning coincide for safety on finite MDPs, so only supports matter.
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
//! # Memory layout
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
    /// Number of product groups the worklist killed.
    pub groups_killed: u64,
    /// Number of reverse edges the worklist walked.
    pub edges_walked: u64,
}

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
        let n = product.num_states() as usize;
        progress.start("winning region", Some(n as u64));
        // Live groups per state; at most 32 names per state (checked before
        // synthesis), so a `u8` count and a `u32` dead mask suffice.
        let mut alive = vec![0u8; n];
        let mut widest = 0usize;
        for p in 0..n {
            if !product.bad[p] {
                let k = groups.of_state(product.model_state[p]).len();
                if k > 32 {
                    return Err(SynthError::TooManyActions(k));
                }
                alive[p] = k as u8;
                widest = widest.max(k);
            }
        }
        let bits = usize::BITS - widest.saturating_sub(1).leading_zeros();
        let w = if (n as u64) << bits <= 1u64 << 32 {
            Self::solve::<u32>(mdp, groups, product, alive, bits, progress)
        } else {
            Self::solve::<u64>(mdp, groups, product, alive, bits, progress)
        };
        progress.finish();
        Ok(w)
    }

    /// The worklist and the allowed masks, with reverse edges of type `E`.
    fn solve<E: Edge>(
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        mut alive: Vec<u8>,
        bits: u32,
        progress: &mut dyn Progress,
    ) -> Winning {
        let n = product.num_states() as usize;
        let rev = Self::reverse::<E>(mdp, groups, product, bits);
        let mut dead = vec![0u32; n];
        let mut rank = vec![NOT_REMOVED; n];
        let mut queue: Vec<u32> = Vec::new();
        for p in 0..n {
            if product.bad[p] || alive[p] == 0 {
                rank[p] = 0;
                queue.push(p as u32);
            }
        }
        let mut head = 0;
        let (mut killed, mut walked) = (0u64, 0u64);
        while head < queue.len() {
            let x = queue[head] as usize;
            head += 1;
            let r = rank[x];
            let edges = &rev.edges[rev.start[x] as usize..rev.start[x + 1] as usize];
            walked += edges.len() as u64;
            for &e in edges {
                let (p, i) = e.unpack(bits);
                let bit = 1u32 << i;
                if dead[p] & bit != 0 {
                    continue;
                }
                dead[p] |= bit;
                killed += 1;
                alive[p] -= 1;
                if alive[p] == 0 && rank[p] == NOT_REMOVED {
                    rank[p] = r + 1;
                    queue.push(p as u32);
                }
            }
            if head.is_multiple_of(65536) {
                progress.update(head as u64);
            }
        }
        drop(rev);

        let mut allowed = vec![0u32; n];
        let mut winning = vec![false; n];
        for p in 0..n {
            if rank[p] != NOT_REMOVED {
                continue;
            }
            winning[p] = true;
            let gs = groups.of_state(product.model_state[p]);
            for (i, g) in gs.enumerate() {
                if dead[p] & (1 << i) == 0 {
                    allowed[p] |= 1 << groups.group_action[g];
                }
            }
        }
        Winning {
            winning,
            allowed,
            rank,
            groups_killed: killed,
            edges_walked: walked,
        }
    }

    /// Builds the reverse edges by counting sort over the successors.
    ///
    /// `start` has `n + 2` entries: the in-degree of `x` is counted at
    /// `x + 2`, so after the prefix sum `start[x + 1]` is where the edges
    /// into `x` begin and serves as the fill cursor; after the fill it has
    /// advanced to the end of `x`'s block, which is where `x + 1`'s begins,
    /// so `start[..=n]` is the finished CSR index.
    fn reverse<E: Edge>(
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        bits: u32,
    ) -> Reverse<E> {
        let n = product.num_states() as usize;
        let mut start = vec![0u32; n + 2];
        for &t in &product.succ {
            start[t as usize + 2] += 1;
        }
        for i in 2..n + 2 {
            start[i] += start[i - 1];
        }
        let mut edges = vec![E::default(); product.succ.len()];
        for p in 0..n {
            if product.bad[p] {
                continue;
            }
            let s = product.model_state[p];
            let first = first_trans(mdp, s);
            let g0 = groups.state_groups[s as usize];
            let base = product.trans_start[p] as usize;
            for c in mdp.choices(s) {
                let e = E::pack(p, groups.group_of(c) - g0, bits);
                for t in mdp.transitions(c) {
                    let cursor = &mut start[product.succ[base + (t - first)] as usize + 1];
                    edges[*cursor as usize] = e;
                    *cursor += 1;
                }
            }
        }
        start.truncate(n + 1);
        Reverse { start, edges }
    }
    /// Whether product state `p` is winning.
    pub fn is_winning(&self, p: u32) -> bool {
        self.winning[p as usize]
    }

    /// Number of winning states.
    pub fn num_winning(&self) -> usize {
        self.winning.iter().filter(|&&w| w).count()
    }
}
