//! The coalition winning region with the robust controllable predecessor
//!
//! `CPre_C(X) = { s | ∃ a_C ∀ a_C̄ : supp P(·|s, a_C, a_C̄) ⊆ X }`
//!
//! and `W^C = νX. ¬bad ∩ CPre_C(X)`. The coalition commits to its tuple
//! `a_C` without seeing the others' simultaneous choice `a_C̄` (the seed's
//! quantifier order), so a tuple is winning only if it is safe against
//! *every* completion. Safety needs supports only (sure and almost-sure
//! winning coincide on finite games for safety objectives).
//!
//! # The linear-time worklist
//!
//! A *tuple* is a pair (product state, coalition action tuple enabled
//! there). A tuple is alive until some completion of it has a successor that
//! was removed; each product state counts its live tuples and is removed
//! when the count reaches zero. Removing a state walks its reverse edges
//! (one per product transition into it, tagged with the tuple the
//! transition belongs to), so each product transition is visited once
//! forwards and at most once backwards: `O(states + transitions)`. The
//! FIFO order gives every losing state its rank (the number of steps in
//! which the others can force a violation).

use super::game::{bits, Game};
use super::product::GameProduct;
use super::MultiError;

/// Rank of a state that is never removed.
pub const NOT_REMOVED: u32 = u32::MAX;

/// A focal coalition `C`: sorted, distinct agent indices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Coalition {
    /// The coalition's agents, in increasing index order.
    pub agents: Vec<usize>,
}

impl Coalition {
    /// The coalition of `agents` (sorted, deduplicated); at least one agent,
    /// all indices below `game.num_agents()`.
    pub fn new(game: &Game, mut agents: Vec<usize>) -> Result<Coalition, MultiError> {
        agents.sort_unstable();
        agents.dedup();
        if agents.is_empty() {
            return Err(MultiError::Coalition("the coalition is empty".into()));
        }
        if let Some(&i) = agents.iter().find(|&&i| i >= game.num_agents()) {
            return Err(MultiError::Coalition(format!(
                "agent index {i} is out of range"
            )));
        }
        Ok(Coalition { agents })
    }

    /// The coalition of the agents called `names`.
    pub fn by_names(game: &Game, names: &[String]) -> Result<Coalition, MultiError> {
        let agents = names
            .iter()
            .map(|n| {
                game.agent_index(n).ok_or_else(|| {
                    MultiError::Coalition(format!(
                        "`{n}` is not an agent of the game; its agents are: {}",
                        game.agents
                            .iter()
                            .map(|a| a.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Coalition::new(game, agents)
    }

    /// Whether agent `i` is in the coalition.
    pub fn contains(&self, i: usize) -> bool {
        self.agents.binary_search(&i).is_ok()
    }

    /// Number of coalition tuples enabled in game state `s`: `∏_{i∈C} |E_i(s)|`.
    pub fn num_tuples(&self, game: &Game, s: u32) -> u32 {
        self.agents
            .iter()
            .map(|&i| game.enabled(s, i).count_ones())
            .product()
    }

    /// The index, among the coalition tuples of `s` in lexicographic order,
    /// of the coalition part of `joint` (mixed radix over the ranks of each
    /// coalition agent's action within its enabled set).
    pub fn tuple_index(&self, game: &Game, s: u32, joint: &[u8]) -> u32 {
        self.agents.iter().fold(0u32, |acc, &i| {
            let m = game.enabled(s, i);
            let rank = (m & ((1u32 << joint[i]) - 1)).count_ones();
            acc * m.count_ones() + rank
        })
    }

    /// The coalition tuple (one action per coalition agent) with index `idx`
    /// among the tuples of `s`.
    pub fn tuple_at(&self, game: &Game, s: u32, mut idx: u32) -> Vec<u8> {
        let mut out = vec![0u8; self.agents.len()];
        for (k, &i) in self.agents.iter().enumerate().rev() {
            let m = game.enabled(s, i);
            let r = m.count_ones();
            let rank = idx % r;
            idx /= r;
            out[k] = bits(m).nth(rank as usize).unwrap_or(0);
        }
        out
    }

    /// Number of coalition tuples over the agents' full action sets,
    /// `∏_{i∈C} K_i` (the action count of a centralised table).
    pub fn num_codes(&self, game: &Game) -> u64 {
        self.agents
            .iter()
            .map(|&i| game.agents[i].actions.len() as u64)
            .product()
    }

    /// The code of a coalition tuple over the full action sets (mixed radix,
    /// first coalition agent slowest): the action index of a centralised table.
    pub fn code(&self, game: &Game, tuple: &[u8]) -> u32 {
        self.agents.iter().zip(tuple).fold(0u32, |acc, (&i, &a)| {
            acc * game.agents[i].actions.len() as u32 + a as u32
        })
    }

    /// The tuple of a code (inverse of [`Coalition::code`]).
    pub fn decode(&self, game: &Game, mut code: u32) -> Vec<u8> {
        let mut out = vec![0u8; self.agents.len()];
        for (k, &i) in self.agents.iter().enumerate().rev() {
            let r = game.agents[i].actions.len() as u32;
            out[k] = (code % r) as u8;
            code /= r;
        }
        out
    }

    /// A readable name of a coalition tuple, `L|R`.
    pub fn tuple_name(&self, game: &Game, tuple: &[u8]) -> String {
        self.agents
            .iter()
            .zip(tuple)
            .map(|(&i, &a)| game.agents[i].actions[a as usize].clone())
            .collect::<Vec<_>>()
            .join("|")
    }
}

/// The coalition winning region of a product and its winning tuples.
#[derive(Debug, Clone, Default)]
pub struct CoalitionRegion {
    /// Whether each product state is in `W^C`.
    pub winning: Vec<bool>,
    /// Tuple ranges per product state (`num_states + 1` entries; bad states
    /// have none). Tuple `tuple_start[p] + j` is the `j`-th coalition tuple
    /// of the game state of `p` (see [`Coalition::tuple_at`]).
    pub tuple_start: Vec<u32>,
    /// Whether each tuple is winning (safe against every completion).
    pub alive: Vec<bool>,
    /// Removal rank of each losing state ([`NOT_REMOVED`] for winning ones).
    pub rank: Vec<u32>,
}

impl CoalitionRegion {
    /// Computes `W^C` of `product` (explored from `game`) in
    /// `O(states + transitions)`.
    pub fn compute(
        game: &Game,
        product: &GameProduct,
        coalition: &Coalition,
    ) -> Result<CoalitionRegion, MultiError> {
        let n = product.num_states() as usize;
        let mut tuple_start = Vec::with_capacity(n + 1);
        tuple_start.push(0u32);
        let mut total = 0u64;
        for p in 0..n {
            if !product.bad[p] {
                total += coalition.num_tuples(game, product.game_state[p]) as u64;
            }
            if total >= u32::MAX as u64 {
                return Err(MultiError::TooLarge(
                    "more than 2^32 coalition tuples".into(),
                ));
            }
            tuple_start.push(total as u32);
        }
        let nt = total as usize;
        let mut owner = vec![0u32; nt];
        for (p, w) in tuple_start.windows(2).enumerate() {
            owner[w[0] as usize..w[1] as usize].fill(p as u32);
        }
        let mut live: Vec<u32> = (0..n)
            .map(|p| tuple_start[p + 1] - tuple_start[p])
            .collect();

        // Reverse edges, CSR by target: counting pass, then filling pass.
        let mut rev_start = vec![0u32; n + 1];
        for &t in &product.succ {
            rev_start[t as usize + 1] += 1;
        }
        for i in 0..n {
            rev_start[i + 1] += rev_start[i];
        }
        let mut fill = rev_start.clone();
        let mut rev_tuple = vec![0u32; product.succ.len()];
        for (p, &first_tuple) in tuple_start.iter().enumerate().take(n) {
            if product.bad[p] {
                continue;
            }
            let s = product.game_state[p];
            for c in game.choices(s) {
                let tup = first_tuple + coalition.tuple_index(game, s, game.joint(c));
                for target in product.successors(game, p as u32, c) {
                    let slot = &mut fill[target as usize];
                    rev_tuple[*slot as usize] = tup;
                    *slot += 1;
                }
            }
        }

        let mut alive = vec![true; nt];
        let mut rank = vec![NOT_REMOVED; n];
        let mut queue: std::collections::VecDeque<u32> = std::collections::VecDeque::new();
        for p in 0..n {
            // Bad states, and (defensively) states without any tuple.
            if product.bad[p] || live[p] == 0 {
                rank[p] = 0;
                queue.push_back(p as u32);
            }
        }
        while let Some(p2) = queue.pop_front() {
            let r = rank[p2 as usize];
            let edges = rev_start[p2 as usize] as usize..rev_start[p2 as usize + 1] as usize;
            for &tup in &rev_tuple[edges] {
                if !alive[tup as usize] {
                    continue;
                }
                alive[tup as usize] = false;
                let p = owner[tup as usize] as usize;
                live[p] -= 1;
                if live[p] == 0 && rank[p] == NOT_REMOVED {
                    rank[p] = r + 1;
                    queue.push_back(p as u32);
                }
            }
        }
        let winning = rank.iter().map(|&r| r == NOT_REMOVED).collect();
        Ok(CoalitionRegion {
            winning,
            tuple_start,
            alive,
            rank,
        })
    }

    /// The winning tuple indices (within the game state's tuples) of `p`.
    pub fn winning_tuples(&self, p: u32) -> impl Iterator<Item = u32> + '_ {
        let lo = self.tuple_start[p as usize];
        let hi = self.tuple_start[p as usize + 1];
        (lo..hi)
            .filter(move |&t| self.alive[t as usize] && self.winning[p as usize])
            .map(move |t| t - lo)
    }

    /// Number of winning product states.
    pub fn num_winning(&self) -> usize {
        self.winning.iter().filter(|&&w| w).count()
    }
}
