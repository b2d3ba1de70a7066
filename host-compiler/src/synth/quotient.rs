//! Safety abstraction: how far the shield can be shrunk without changing
//! what it decides.
//!
//! Two partitions, for two different questions:
//!
//! * [`bisimulation`]: the coarsest partition of the *product* states that
//!   preserves the winning region and the allowed-action sets under the
//!   transition structure (signature refinement: states stay together while
//!   they agree on winning, allowed mask, and, per action name, on the set
//!   of blocks their successors fall into). It measures how much of the
//!   product is redundant; it is reported.
//! * [`table_rows`]: the table indexes *model* states × DFA states, because
//!   the run-time shield observes model (abstract) states. Two model states
//!   whose label class and whole mask row (one mask per DFA state) agree are
//!   indistinguishable to the shield, so a table over these row classes
//!   makes exactly the same decisions, provided the system reports the row
//!   class of its state instead of the state itself. That is the quotient
//!   `shieldc compile --quotient-map FILE` writes (with the map); without
//!   that flag the table stays indexed by model states, since the observer
//!   on the target produces model-state indices.

use std::collections::HashMap;

use crate::model::Mdp;

use super::groups::ActionGroups;
use super::product::{first_trans, Product};
use super::Synthesis;

/// The result of a partition: a block per element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Partition {
    /// Block of each element.
    pub block: Vec<u32>,
    /// Number of blocks.
    pub blocks: u32,
    /// Refinement rounds (0 for a one-pass partition).
    pub rounds: u32,
}

/// The coarsest bisimulation of the reachable product that preserves the
/// winning region and the table masks.
pub fn bisimulation(mdp: &Mdp, groups: &ActionGroups, synth: &Synthesis) -> Partition {
    let product: &Product = &synth.product;
    let n = product.num_states() as usize;
    // Initial partition: (bad, table mask). Losing states all share mask 0.
    let mut ids: HashMap<(bool, u32), u32> = HashMap::new();
    let mut block: Vec<u32> = (0..n)
        .map(|p| {
            let key = (product.bad[p], synth.table_mask(p as u32));
            let next = ids.len() as u32;
            *ids.entry(key).or_insert(next)
        })
        .collect();
    let mut blocks = ids.len() as u32;
    let mut rounds = 0;
    let mut sig: Vec<u32> = Vec::new();
    let mut succ_blocks: Vec<u32> = Vec::new();
    loop {
        rounds += 1;
        let mut table: HashMap<Vec<u32>, u32> = HashMap::with_capacity(blocks as usize * 2);
        let mut next_block = vec![0u32; n];
        for p in 0..n {
            sig.clear();
            sig.push(block[p]);
            if !product.bad[p] {
                let s = product.model_state[p];
                let first = first_trans(mdp, s);
                let row = product.row(mdp, p as u32);
                for g in groups.of_state(mdp, s) {
                    succ_blocks.clear();
                    for c in groups.choices(g) {
                        for t in mdp.transitions(c) {
                            succ_blocks.push(block[row[t - first] as usize]);
                        }
                    }
                    succ_blocks.sort_unstable();
                    succ_blocks.dedup();
                    // Separator so (a, [x, y]) and (a, [x]), (y, ..) differ.
                    sig.push(u32::MAX);
                    sig.push(groups.action(mdp, g));
                    sig.extend_from_slice(&succ_blocks);
                }
            }
            let next = table.len() as u32;
            next_block[p] = *table.entry(sig.clone()).or_insert(next);
        }
        let new_blocks = table.len() as u32;
        block = next_block;
        // Refinement only splits blocks, so an unchanged count means stable.
        if new_blocks == blocks {
            break;
        }
        blocks = new_blocks;
    }
    Partition {
        block,
        blocks,
        rounds,
    }
}

/// The partition of model states by (label class, table mask row over all
/// DFA states); unreachable cells count as "unknown" and must agree too.
pub fn table_rows(mdp: &Mdp, synth: &Synthesis, row_mask: impl Fn(u32, u32) -> u16) -> Partition {
    let q = synth.product.dfa_states;
    // One lookup per model state (10^6 and more): FxHash, and the row is
    // copied only when it opens a new class.
    let mut ids: rustc_hash::FxHashMap<Vec<u32>, u32> = Default::default();
    let mut row = Vec::with_capacity(q as usize + 1);
    let block = (0..mdp.num_states)
        .map(|s| {
            row.clear();
            row.push(synth.state_class[s as usize]);
            row.extend((0..q).map(|qi| row_mask(s, qi) as u32));
            if let Some(&b) = ids.get(&row) {
                return b;
            }
            let next = ids.len() as u32;
            ids.insert(row.clone(), next);
            next
        })
        .collect();
    Partition {
        block,
        blocks: ids.len() as u32,
        rounds: 0,
    }
}

/// The file `shieldc compile --quotient-map FILE` writes and
/// `shieldc check --quotient-map FILE` reads: `{"blocks": n, "map": [...]}`,
/// the table row (class) of every model state in internal state order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct QuotientMap {
    /// Number of classes, i.e. table rows.
    pub blocks: u32,
    /// The class of each model state.
    pub map: Vec<u32>,
}

impl QuotientMap {
    /// The map of a table-row partition.
    pub fn of(rows: &Partition) -> Self {
        QuotientMap {
            blocks: rows.blocks,
            map: rows.block.clone(),
        }
    }

    /// Parses a map file's JSON text and checks that every class is below
    /// `blocks`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let m: QuotientMap = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if let Some((s, &b)) = m.map.iter().enumerate().find(|(_, &b)| b >= m.blocks) {
            return Err(format!(
                "model state {s} is mapped to class {b}, but there are {} classes",
                m.blocks
            ));
        }
        Ok(m)
    }
}
