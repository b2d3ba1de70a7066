//! The states whose safety value is 0, found exactly on the graph before
//! interval iteration (they get `lo = hi = 0` and are not iterated).
//!
//! * One choice per name (an MDP): value 0 exactly when the winning region
//!   `W` cannot be reached with positive probability
//!   ([`can_reach_winning`]).
//! * Same-named choices (a game): that test is wrong. A resolution that
//!   keeps the play away from `W` may also keep it away from bad, which is
//!   safe: in a state whose only name has a self-loop choice and a choice
//!   to `W` or bad with ½ each, `W` is avoidable but the value is ½ (the
//!   resolver must leave the loop to ever reach bad). The value is 0
//!   exactly when the resolver wins *reach bad* almost surely (in a finite
//!   turn-based stochastic game, value 1 is attained by a positional
//!   strategy, hence almost sure), which [`positive_in_game`] computes.

// Loops run over product-state ids that index several parallel arrays.
#![allow(clippy::needless_range_loop)]
use crate::model::Mdp;

use super::super::groups::ActionGroups;
use super::super::product::{first_trans, Product};
use super::super::winning::Winning;

/// Product choice instances (`pc`: an expanded product state and one choice
/// of its model state, numbered `pc_start[p] + (c - state_choices[s])`) with
/// reverse edges: `rev[rev_start[q]..rev_start[q + 1]]`
/// are the instances with a transition to product state `q` (once per
/// transition).
struct ReverseChoices {
    rev_start: Vec<usize>,
    rev: Vec<u32>,
    /// Product state of each instance.
    pc_state: Vec<u32>,
    /// Model choice of each instance.
    pc_choice: Vec<u32>,
}

impl ReverseChoices {
    fn new(mdp: &Mdp, product: &Product) -> Self {
        let n = product.num_states() as usize;
        let mut pc_start = Vec::with_capacity(n + 1);
        pc_start.push(0usize);
        for p in 0..n {
            let k = if product.bad[p] {
                0
            } else {
                mdp.choices(product.model_state[p]).len()
            };
            pc_start.push(pc_start[p] + k);
        }
        let npc = pc_start[n];
        let mut rev_start = vec![0usize; n + 1];
        for t in product.successors(mdp) {
            rev_start[t as usize + 1] += 1;
        }
        for i in 0..n {
            rev_start[i + 1] += rev_start[i];
        }
        let mut fill = rev_start.clone();
        let mut rev = vec![0u32; product.num_transitions()];
        let mut pc_state = vec![0u32; npc];
        let mut pc_choice = vec![0u32; npc];
        for p in 0..n {
            if product.bad[p] {
                continue;
            }
            let s = product.model_state[p];
            let first = first_trans(mdp, s);
            let c0 = mdp.state_choices[s as usize] as usize;
            let row = product.row(mdp, p as u32);
            for c in mdp.choices(s) {
                let pc = pc_start[p] + (c - c0);
                pc_state[pc] = p as u32;
                pc_choice[pc] = c as u32;
                for t in mdp.transitions(c) {
                    let target = row[t - first] as usize;
                    rev[fill[target]] = pc as u32;
                    fill[target] += 1;
                }
            }
        }
        ReverseChoices {
            rev_start,
            rev,
            pc_state,
            pc_choice,
        }
    }

    /// The instances with a transition into `q`.
    fn entering(&self, q: usize) -> &[u32] {
        &self.rev[self.rev_start[q]..self.rev_start[q + 1]]
    }
}

/// The states that can reach the winning region with positive probability
/// whatever the same-named choices do: the least `Z ⊇ W` closed under "some
/// name all of whose choices have a successor in `Z`". Naive rounds are not
/// needed: a worklist over reverse edges with a per-(state, choice) flag and
/// a per-group counter keeps it linear. With one choice per name, `Z` is
/// exactly the set of states of positive value.
pub(super) fn can_reach_winning(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    winning: &Winning,
) -> Vec<bool> {
    let n = product.num_states() as usize;
    let rc = ReverseChoices::new(mdp, product);
    let npc = rc.pc_state.len();
    // Per product group: choices not yet known to reach Z.
    let mut pending: std::collections::HashMap<(u32, u32), u32> = Default::default();
    let mut pc_hit = vec![false; npc];
    let mut in_z = vec![false; n];
    let mut queue: Vec<u32> = Vec::new();
    for p in 0..n {
        if winning.winning[p] {
            in_z[p] = true;
            queue.push(p as u32);
        }
    }
    let mut head = 0;
    while head < queue.len() {
        let x = queue[head] as usize;
        head += 1;
        for &pc in rc.entering(x) {
            let pc = pc as usize;
            if pc_hit[pc] {
                continue;
            }
            pc_hit[pc] = true;
            let p = rc.pc_state[pc];
            if in_z[p as usize] {
                continue;
            }
            let g = groups.group_of(rc.pc_choice[pc] as usize);
            let left = pending
                .entry((p, g))
                .or_insert(groups.choices(g as usize).len() as u32);
            *left -= 1;
            if *left == 0 {
                in_z[p as usize] = true;
                queue.push(p);
            }
        }
    }
    in_z
}

/// The states of positive value in the game of same-named choices: the
/// complement of the resolver's almost-sure *reach bad* region
/// `νY. μX. bad ∪ Pre(Y, X)`, where a non-bad state is in `Pre(Y, X)` when
/// **every** name has **some** choice whose support stays in `Y` and meets
/// `X` (the standard nested fixed point for almost-sure reachability of
/// the player who resolves choices; a state without choices is in it, as
/// its value is 0). The inner least fixed point is a worklist attractor
/// over reverse edges (linear); the outer loop shrinks `Y` and usually
/// stops after two or three rounds (at most one per state).
pub(super) fn positive_in_game(mdp: &Mdp, groups: &ActionGroups, product: &Product) -> Vec<bool> {
    let n = product.num_states() as usize;
    let rc = ReverseChoices::new(mdp, product);
    let npc = rc.pc_state.len();
    // Product groups: `pg_start[p] + i` for the `i`-th group of `p`.
    let mut pg_start = Vec::with_capacity(n + 1);
    pg_start.push(0usize);
    for p in 0..n {
        let k = if product.bad[p] {
            0
        } else {
            groups.of_state(mdp, product.model_state[p]).len()
        };
        pg_start.push(pg_start[p] + k);
    }
    let mut in_y = vec![true; n];
    let mut usable = vec![false; npc];
    let mut pc_hit = vec![false; npc];
    let mut pg_done = vec![false; pg_start[n]];
    let mut names_left = vec![0u32; n];
    let mut in_x = vec![false; n];
    let mut queue: Vec<u32> = Vec::new();
    loop {
        // Choices whose whole support stays in Y.
        for pc in 0..npc {
            let p = rc.pc_state[pc] as usize;
            let c = rc.pc_choice[pc] as usize;
            usable[pc] = in_y[p]
                && mdp.transitions(c).all(|t| {
                    product
                        .succ_of(mdp, p as u32, t)
                        .is_some_and(|q| in_y[q as usize])
                });
        }
        pc_hit.fill(false);
        pg_done.fill(false);
        in_x.fill(false);
        queue.clear();
        for p in 0..n {
            names_left[p] = (pg_start[p + 1] - pg_start[p]) as u32;
            // Bad states, and states without choices (value 0), start X.
            if in_y[p] && (product.bad[p] || names_left[p] == 0) {
                in_x[p] = true;
                queue.push(p as u32);
            }
        }
        let mut head = 0;
        while head < queue.len() {
            let x = queue[head] as usize;
            head += 1;
            for &pc in rc.entering(x) {
                let pc = pc as usize;
                if !usable[pc] || pc_hit[pc] {
                    continue;
                }
                pc_hit[pc] = true;
                let p = rc.pc_state[pc] as usize;
                if in_x[p] {
                    continue;
                }
                let s = product.model_state[p];
                let g = groups.group_of(rc.pc_choice[pc] as usize) as usize;
                let pg = pg_start[p] + (g - groups.of_state(mdp, s).start);
                if pg_done[pg] {
                    continue;
                }
                pg_done[pg] = true;
                names_left[p] -= 1;
                if names_left[p] == 0 {
                    in_x[p] = true;
                    queue.push(p as u32);
                }
            }
        }
        // X ⊆ Y; the outer fixed point is reached when they are equal.
        if in_x == in_y {
            break;
        }
        std::mem::swap(&mut in_x, &mut in_y);
    }
    in_y.iter().map(|&sure_bad| !sure_bad).collect()
}
