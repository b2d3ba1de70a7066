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
//! state). Each product group is alive until one of its transitions is found
//! to lead to a removed state; each product state counts its live groups.
//! The worklist starts with the bad and the deadlocked (choice-less) product
//! states; removing a state walks its reverse edges, kills the groups they
//! belong to (each group dies once) and removes a predecessor when its last
//! group dies (each state is removed once). Every product transition is
//! thus visited at most once forwards (building the reverse CSR) and once
//! backwards, so the phase is `O(states + transitions)`.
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

/// Reverse edges: for each product state, the product groups with a
/// transition into it.
struct Reverse {
    start: Vec<u32>,
    group: Vec<u32>,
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

        // Product groups: `pg_start[p] + (g - state_groups[s])`.
        let mut pg_start = Vec::with_capacity(n + 1);
        pg_start.push(0u32);
        let mut total = 0u64;
        for p in 0..n {
            if !product.bad[p] {
                total += groups.of_state(product.model_state[p]).len() as u64;
            }
            if total >= u32::MAX as u64 {
                return Err(SynthError::TooLarge("more than 2^32 product groups".into()));
            }
            pg_start.push(total as u32);
        }
        let mut pg_state = vec![0u32; total as usize];
        let mut alive = vec![0u8; n];
        for p in 0..n {
            let (a, b) = (pg_start[p] as usize, pg_start[p + 1] as usize);
            pg_state[a..b].fill(p as u32);
            // At most 32 names per state (checked before synthesis).
            alive[p] = (b - a) as u8;
        }
        let rev = Self::reverse(mdp, groups, product, &pg_start);

        let mut dead = vec![false; total as usize];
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
            let edges = &rev.group[rev.start[x] as usize..rev.start[x + 1] as usize];
            walked += edges.len() as u64;
            for &pg in edges {
                let pg = pg as usize;
                if dead[pg] {
                    continue;
                }
                dead[pg] = true;
                killed += 1;
                let p = pg_state[pg] as usize;
                alive[p] -= 1;
                if alive[p] == 0 && rank[p] == NOT_REMOVED {
                    rank[p] = r + 1;
                    queue.push(p as u32);
                }
            }
            if head % 65536 == 0 {
                progress.update(head as u64);
            }
        }

        let mut allowed = vec![0u32; n];
        let mut winning = vec![false; n];
        for p in 0..n {
            if rank[p] != NOT_REMOVED {
                continue;
            }
            winning[p] = true;
            let gs = groups.of_state(product.model_state[p]);
            let base = pg_start[p] as usize;
            for (i, g) in gs.enumerate() {
                if !dead[base + i] {
                    allowed[p] |= 1 << groups.group_action[g];
                }
            }
        }
        progress.finish();
        Ok(Winning {
            winning,
            allowed,
            rank,
            groups_killed: killed,
            edges_walked: walked,
        })
    }

    /// Builds the reverse edges by counting sort over the successors.
    fn reverse(mdp: &Mdp, groups: &ActionGroups, product: &Product, pg_start: &[u32]) -> Reverse {
        let n = product.num_states() as usize;
        let mut start = vec![0u32; n + 1];
        for &t in &product.succ {
            start[t as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut group = vec![0u32; product.succ.len()];
        for p in 0..n {
            if product.bad[p] {
                continue;
            }
            let s = product.model_state[p];
            let first = first_trans(mdp, s);
            let g0 = groups.state_groups[s as usize];
            let base = product.trans_start[p] as usize;
            for c in mdp.choices(s) {
                let pg = pg_start[p] + (groups.choice_group[c] - g0);
                for t in mdp.transitions(c) {
                    let target = product.succ[base + (t - first)] as usize;
                    group[fill[target] as usize] = pg;
                    fill[target] += 1;
                }
            }
        }
        Reverse { start, group }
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
