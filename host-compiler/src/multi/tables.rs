//! Centralised and decentralised shield tables of a coalition.
//!
//! Both kinds are ordinary `shield-core` tables over the game's states and
//! the DFA, so `shield-core` runs them unchanged with its constant-time step:
//!
//! * **Centralised** (one controller for the whole coalition): the table's
//!   actions are the coalition tuples over the agents' full action sets,
//!   numbered by [`Coalition::code`]; the mask of a product state is the set
//!   of its winning tuples. A table holds at most 32 actions, so this needs
//!   `∏_{i∈C} K_i ≤ 32`.
//! * **Decentralised** (one controller per agent): agent `i`'s table has
//!   agent `i`'s actions and, per product state, its local mask `M_i(s)`;
//!   the masks form a safe rectangle ([`super::rectangle`]). Each table
//!   carries the `agent` section (index in the coalition, coalition size,
//!   name).

use std::collections::HashMap;

use shield_core::writer::OwnedBody;
use shield_core::{MASK_LOSING, MASK_UNKNOWN, MAX_ACTIONS};

use crate::emit::fallback_orders;
use crate::ltl::Dfa;

use super::coalition::{Coalition, CoalitionRegion};
use super::game::{bits, Game};
use super::product::GameProduct;
use super::rectangle::{best_rectangle, TupleSet};
use super::MultiError;

/// Per-agent local masks of every product state.
#[derive(Debug, Clone)]
pub struct Decentralised {
    /// `masks[p * |C| + k]`: the action mask (over agent `C[k]`'s actions)
    /// of product state `p`; all zero outside `W^C`.
    pub masks: Vec<u32>,
    /// Winning states whose projection `∏ π_i(W(s))` was not inside `W(s)`
    /// (the unsound factorisation, refused).
    pub refused_projections: u64,
    /// Winning states whose rectangle came from the greedy search.
    pub greedy_states: u64,
    /// Σ over winning states of `|W(s)|` (centralised permissiveness).
    pub winning_tuples: u64,
    /// Σ over winning states of `∏ |M_i(s)|` (decentralised permissiveness).
    pub rectangle_tuples: u64,
}

impl Decentralised {
    /// Chooses a maximal safe rectangle in every winning product state.
    pub fn compute(
        game: &Game,
        product: &GameProduct,
        coalition: &Coalition,
        region: &CoalitionRegion,
    ) -> Decentralised {
        let nc = coalition.agents.len();
        let n = product.num_states() as usize;
        let mut out = Decentralised {
            masks: vec![0; n * nc],
            refused_projections: 0,
            greedy_states: 0,
            winning_tuples: 0,
            rectangle_tuples: 0,
        };
        for p in 0..n {
            if !region.winning[p] {
                continue;
            }
            let s = product.game_state[p];
            let radix: Vec<u32> = coalition
                .agents
                .iter()
                .map(|&i| game.enabled(s, i).count_ones())
                .collect();
            let lo = region.tuple_start[p] as usize;
            let hi = region.tuple_start[p + 1] as usize;
            let set = TupleSet {
                radix,
                member: region.alive[lo..hi].to_vec(),
            };
            out.winning_tuples += set.member.iter().filter(|&&m| m).count() as u64;
            let projection = set.projection();
            let rect = if set.contains_rectangle(&projection) {
                projection
            } else {
                out.refused_projections += 1;
                match best_rectangle(&set) {
                    Some(r) => {
                        out.greedy_states += u64::from(!r.exact);
                        r.masks
                    }
                    // A winning state has a winning tuple; unreachable.
                    None => continue,
                }
            };
            out.rectangle_tuples += rect.iter().map(|m| m.count_ones() as u64).product::<u64>();
            for (k, (&i, &rank_mask)) in coalition.agents.iter().zip(&rect).enumerate() {
                out.masks[p * nc + k] = ranks_to_actions(game.enabled(s, i), rank_mask);
            }
        }
        out
    }

    /// The mask of coalition member `k` in product state `p`.
    pub fn mask(&self, p: u32, k: usize, coalition_size: usize) -> u32 {
        self.masks[p as usize * coalition_size + k]
    }
}

/// Maps a mask over the ranks of the enabled actions to a mask over actions.
fn ranks_to_actions(enabled: u32, rank_mask: u32) -> u32 {
    bits(enabled)
        .enumerate()
        .filter(|(r, _)| (rank_mask >> r) & 1 == 1)
        .fold(0u32, |m, (_, a)| m | (1 << a))
}

/// Table options of the multi-agent tables.
#[derive(Debug, Clone, Default)]
pub struct TableOptions {
    /// Fail-safe action name per agent (`agent name → action name`); default
    /// the agent's action 0. For the centralised table, the tuple whose
    /// components are these.
    pub fail_safe: HashMap<String, String>,
}

fn fail_safe_of(game: &Game, agent: usize, options: &TableOptions) -> Result<u8, MultiError> {
    let a = &game.agents[agent];
    match options.fail_safe.get(&a.name) {
        None => Ok(0),
        Some(name) => a
            .actions
            .iter()
            .position(|n| n == name)
            .map(|i| i as u8)
            .ok_or_else(|| MultiError::UnknownAction {
                agent: a.name.clone(),
                name: name.clone(),
            }),
    }
}

/// Lays out a table over the game's states: `mask_of(p)` is the action mask
/// of product state `p` (0 = losing).
fn body(
    game: &Game,
    dfa: &Dfa,
    product: &GameProduct,
    action_names: Vec<String>,
    fail_safe: u32,
    mask_of: impl Fn(u32) -> u32,
) -> Result<OwnedBody, MultiError> {
    let k = action_names.len();
    if k == 0 || k > MAX_ACTIONS {
        return Err(MultiError::FormatLimit(format!(
            "{k} table actions (1 to 32)"
        )));
    }
    // The format's limits: 2^15 DFA states (bit 15 of a transition entry
    // marks bad targets) and 2^16 letter classes.
    if dfa.num_states > 1 << 15 || dfa.num_classes > 1 << 16 {
        return Err(MultiError::FormatLimit(
            "the DFA is too large for a table".into(),
        ));
    }
    let q_n = dfa.num_states as usize;
    let cells = game.num_states as usize * q_n;
    let mut dict: HashMap<u32, u16> = HashMap::new();
    let mut masks = vec![0u32, 0u32];
    let mut product_mask = vec![MASK_UNKNOWN; cells];
    for p in 0..product.num_states() {
        let cell =
            product.game_state[p as usize] as usize * q_n + product.dfa_state[p as usize] as usize;
        let mask = mask_of(p);
        product_mask[cell] = if mask == 0 {
            MASK_LOSING
        } else if let Some(&id) = dict.get(&mask) {
            id
        } else {
            let id = u16::try_from(masks.len())
                .map_err(|_| MultiError::FormatLimit("more than 65534 distinct masks".into()))?;
            masks.push(mask);
            dict.insert(mask, id);
            id
        };
    }
    Ok(OwnedBody {
        num_states: game.num_states,
        num_classes: dfa.num_classes,
        dfa_states: dfa.num_states,
        dfa_initial: dfa.initial,
        fail_safe,
        state_class: product.state_class.iter().map(|&c| c as u16).collect(),
        delta: dfa.delta.iter().map(|&t| t as u16).collect(),
        dfa_bad: dfa.bad.clone(),
        product_mask,
        masks,
        fallback_order: fallback_orders(k, &[]),
        action_names,
        quant: None,
        agent: None,
        binding: None,
        encoder: None,
    })
}

/// The centralised table: actions are the coalition tuples (named
/// `a1|a2|…`), masks the winning tuples. Refused when `∏ K_i > 32`.
pub fn centralised_body(
    game: &Game,
    dfa: &Dfa,
    product: &GameProduct,
    coalition: &Coalition,
    region: &CoalitionRegion,
    options: &TableOptions,
) -> Result<OwnedBody, MultiError> {
    let codes = coalition.num_codes(game);
    if codes > MAX_ACTIONS as u64 {
        return Err(MultiError::FormatLimit(format!(
            "the coalition has {codes} joint actions; a centralised table holds at most 32 \
             (use the decentralised per-agent tables)"
        )));
    }
    let names = (0..codes as u32)
        .map(|c| coalition.tuple_name(game, &coalition.decode(game, c)))
        .collect();
    let fs: Vec<u8> = coalition
        .agents
        .iter()
        .map(|&i| fail_safe_of(game, i, options))
        .collect::<Result<_, _>>()?;
    let fail_safe = coalition.code(game, &fs);
    body(game, dfa, product, names, fail_safe, |p| {
        let s = product.game_state[p as usize];
        region.winning_tuples(p).fold(0u32, |m, t| {
            m | 1 << coalition.code(game, &coalition.tuple_at(game, s, t))
        })
    })
}

/// The decentralised tables, one per coalition member (in coalition order),
/// each with its `agent` section.
pub fn agent_bodies(
    game: &Game,
    dfa: &Dfa,
    product: &GameProduct,
    coalition: &Coalition,
    dec: &Decentralised,
    options: &TableOptions,
) -> Result<Vec<OwnedBody>, MultiError> {
    let nc = coalition.agents.len();
    coalition
        .agents
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let agent = &game.agents[i];
            let fail_safe = fail_safe_of(game, i, options)? as u32;
            let mut b = body(game, dfa, product, agent.actions.clone(), fail_safe, |p| {
                dec.mask(p, k, nc)
            })?;
            b.agent = Some((k as u32, nc as u32, agent.name.clone()));
            Ok(b)
        })
        .collect()
}

/// How [`index_by_classes`] laid out a coalition's tables.
#[derive(Debug, Clone)]
pub struct Indexing {
    /// The row (class) of every game state; `row[s] == s` when the tables
    /// stay indexed by game states.
    pub row: Vec<u32>,
    /// Number of rows of the tables.
    pub rows: u32,
    /// Whether the tables are indexed by classes.
    pub by_classes: bool,
    /// The state encoder every table carries, and the forms considered.
    pub encoder: crate::encoder::EncoderChoice,
}

/// Indexes the tables of one coalition (all over the game's states and one
/// DFA) by row classes when that is smaller, and gives each the state
/// encoder from the game's variables to its rows.
///
/// Two game states share a row when they have the same label class and, in
/// every table, the same mask in every DFA state (unreachable cells
/// included), so every table decides them alike. The classes are common to
/// all the tables: the certificate check walks one region through all of
/// them, and a controller observes the same valuation in each.
pub fn index_by_classes(
    game: &Game,
    bodies: &mut [OwnedBody],
    mode: crate::pipeline::QuotientMode,
) -> Result<Indexing, MultiError> {
    let first = bodies
        .first()
        .ok_or_else(|| MultiError::Malformed("no table to index".into()))?;
    let n = game.num_states as usize;
    let q_n = first.dfa_states as usize;
    if bodies
        .iter()
        .any(|b| b.num_states as usize != n || b.product_mask.len() != n * q_n)
    {
        return Err(MultiError::Malformed(
            "the tables are not laid out over the game's states".into(),
        ));
    }
    let mut ids: rustc_hash::FxHashMap<Vec<u16>, u32> = Default::default();
    let mut key = Vec::with_capacity(1 + bodies.len() * q_n);
    let mut representative = Vec::new();
    let classes: Vec<u32> = (0..n)
        .map(|s| {
            key.clear();
            key.push(first.state_class[s]);
            for b in bodies.iter() {
                key.extend_from_slice(&b.product_mask[s * q_n..(s + 1) * q_n]);
            }
            if let Some(&c) = ids.get(&key) {
                return c;
            }
            let c = ids.len() as u32;
            ids.insert(key.clone(), c);
            representative.push(s);
            c
        })
        .collect();
    let rows = ids.len() as u32;
    let by_classes = mode == crate::pipeline::QuotientMode::Auto && (rows as usize) < n;
    let row: Vec<u32> = if by_classes {
        classes
    } else {
        (0..n as u32).collect()
    };
    if by_classes {
        for b in bodies.iter_mut() {
            b.num_states = rows;
            b.state_class = representative.iter().map(|&s| b.state_class[s]).collect();
            b.product_mask = representative
                .iter()
                .flat_map(|&s| b.product_mask[s * q_n..(s + 1) * q_n].to_vec())
                .collect();
        }
    }
    let encoder = crate::encoder::build_over(game.valuations.as_ref(), &row);
    for b in bodies.iter_mut() {
        b.encoder = Some(encoder.encoder.clone());
    }
    Ok(Indexing {
        rows: if by_classes { rows } else { n as u32 },
        row,
        by_classes,
        encoder,
    })
}
