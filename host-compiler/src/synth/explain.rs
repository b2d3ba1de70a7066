//! Why an action is blocked: a shortest forced path to a violation.
//!
//! An action `a` is blocked in a winning product state because some choice
//! named `a` can move (with positive probability) to a losing state. Every
//! losing state has a removal rank `r` ([`super::winning`]): whatever action
//! is taken there, some successor has rank `< r`, and rank 0 is a bad (or
//! deadlocked) state. The explanation follows, after the blocked action,
//! the most delaying action at every step (the one whose worst successor
//! has the highest rank) and the environment's worst successor, so it is a
//! *shortest* path by which the environment can force a violation against
//! the best effort of the controller. Its probability is the product of the
//! transition probabilities along it.

use crate::model::Mdp;

use super::groups::ActionGroups;
use super::product::Product;
use super::winning::{Winning, NOT_REMOVED};

/// One step of an explanation path.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Step {
    /// Product state.
    pub product: u32,
    /// Model state.
    pub state: u32,
    /// DFA state (after reading the state's label).
    pub dfa_state: u32,
    /// The action taken from here (`None` at the last state).
    pub action: Option<u32>,
    /// Probability of the transition into the next step's state.
    pub prob: f64,
}

/// The outcome of [`explain`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Explanation {
    /// The action is allowed (the state is winning and the action safe).
    Allowed,
    /// The state has no choice with that action name.
    Unavailable,
    /// The state is already bad: a bad prefix has been read.
    AlreadyBad,
    /// The action is blocked; the path ends in a bad or deadlocked state.
    Blocked {
        /// The path, starting at the queried state with the blocked action.
        path: Vec<Step>,
        /// Product of the transition probabilities along the path.
        probability: f64,
        /// Whether the path ends in a deadlock (a state without actions)
        /// rather than a bad state.
        ends_in_deadlock: bool,
        /// Whether the queried state itself is losing (then every action is
        /// blocked and the path starts with the given one).
        state_losing: bool,
    },
}

/// The (successor product state, probability, rank) of the lowest-rank
/// successor over the choices of group `g` in product state `p`.
fn worst_successor(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    winning: &Winning,
    p: u32,
    g: usize,
) -> Option<(u32, f64, u32)> {
    let mut best: Option<(u32, f64, u32)> = None;
    for c in groups.choices(g) {
        for t in mdp.transitions(c) {
            let y = product.succ_of(mdp, p, t)?;
            let r = winning.rank[y as usize];
            let better = match best {
                None => true,
                Some((_, pr, br)) => r < br || (r == br && mdp.prob[t] > pr),
            };
            if better {
                best = Some((y, mdp.prob[t], r));
            }
        }
    }
    best
}

/// Explains why action `action` (a model action index) is blocked in
/// product state `p`.
pub fn explain(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    winning: &Winning,
    p: u32,
    action: u32,
) -> Explanation {
    let pi = p as usize;
    if product.bad[pi] {
        return Explanation::AlreadyBad;
    }
    let s = product.model_state[pi];
    let Some(g) = groups
        .of_state(mdp, s)
        .find(|&g| groups.action(mdp, g) == action)
    else {
        return Explanation::Unavailable;
    };
    if winning.winning[pi] && winning.allowed[pi] & (1 << action) != 0 {
        return Explanation::Allowed;
    }
    let mut path = Vec::new();
    let mut probability = 1.0;
    let mut cur = p;
    let mut group = g;
    loop {
        let ci = cur as usize;
        let Some((y, pr, _)) = worst_successor(mdp, groups, product, winning, cur, group) else {
            break;
        };
        path.push(Step {
            product: cur,
            state: product.model_state[ci],
            dfa_state: product.dfa_state[ci],
            action: Some(groups.action(mdp, group)),
            prob: pr,
        });
        probability *= pr;
        cur = y;
        let r = winning.rank[cur as usize];
        if r == 0 || r == NOT_REMOVED {
            break;
        }
        // The most delaying action: the group whose worst successor has the
        // highest rank (always rank r - 1, by the FIFO order of removal).
        let s2 = product.model_state[cur as usize];
        let mut choice = None;
        let (mut best_rank, mut best_prob) = (0, 0.0);
        for g2 in groups.of_state(mdp, s2) {
            if let Some((_, p2, r2)) = worst_successor(mdp, groups, product, winning, cur, g2) {
                // Ties: the action least likely to take the worst step.
                if choice.is_none() || r2 > best_rank || (r2 == best_rank && p2 < best_prob) {
                    choice = Some(g2);
                    best_rank = r2;
                    best_prob = p2;
                }
            }
        }
        match choice {
            Some(g2) => group = g2,
            None => break,
        }
    }
    let last = cur as usize;
    path.push(Step {
        product: cur,
        state: product.model_state[last],
        dfa_state: product.dfa_state[last],
        action: None,
        prob: 1.0,
    });
    Explanation::Blocked {
        path,
        probability,
        ends_in_deadlock: !product.bad[last],
        state_losing: !winning.winning[pi],
    }
}
