//! Writing shield tables from synthesis results.
//!
//! [`build_body`] lays a [`Synthesis`] out in the table format of
//! `shield-core` (see `shield_core::table::Body`): per model state its
//! letter class, the DFA transition table, per product cell `s * Q + q` a
//! mask id (0 = unreachable at compile time, 1 = losing, `≥ 2` = an entry
//! of the deduplicated mask dictionary), the action names, the fail-safe
//! action, the fallback orders and, when asked, the quantised per-action
//! safety values. [`write_table`] adds the header; `OwnedBody::to_bytes`
//! re-loads the result with the target's own validator before returning.

use std::collections::HashMap;

use shield_core::writer::{default_fallback_order, OwnedBody, Provenance};
use shield_core::TableError;

use crate::fingerprint::Fingerprint;
use crate::ltl::Dfa;
use crate::model::Mdp;
use crate::synth::quotient::Partition;
use crate::synth::Synthesis;

/// Why a table could not be written.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum EmitError {
    /// `--fail-safe` or `--fallback` names an action the model does not have.
    #[error("`{name}` is not an action of the model")]
    #[diagnostic(
        code(shieldc::unknown_action),
        help("the model's actions are: {actions}")
    )]
    UnknownAction {
        /// The name given.
        name: String,
        /// The model's action names.
        actions: String,
    },
    /// A table needs at least one action.
    #[error("the model has no actions")]
    #[diagnostic(code(shieldc::no_actions))]
    NoActions,
    /// More distinct allowed sets than mask ids.
    #[error("{0} distinct allowed-action sets exceed the 65534 mask ids of the format")]
    #[diagnostic(code(shieldc::too_many_masks))]
    TooManyMasks(usize),
    /// The DFA or the alphabet is too large for the format.
    #[error("the table format cannot hold this: {0}")]
    #[diagnostic(code(shieldc::format_limit))]
    FormatLimit(String),
    /// Two table actions share a name (the target and the checker look
    /// actions up by name, so they would be one action to them).
    #[error("the table would have two actions named `{0}`")]
    #[diagnostic(code(shieldc::duplicate_action))]
    DuplicateAction(String),
    /// The writer or the validator refused the body (a bug if it happens).
    #[error("the table failed validation: {0}")]
    #[diagnostic(code(shieldc::invalid_table))]
    Table(TableError),
}

/// Table options that do not influence synthesis.
#[derive(Debug, Clone, Default)]
pub struct EmitOptions {
    /// The fail-safe action's name; default: the first `fallback` entry, or
    /// action 0.
    pub fail_safe: Option<String>,
    /// A global preference order of replacement actions (names). The order
    /// for proposal `p` is `p`, then these, then the remaining actions by
    /// index distance. Empty: [`default_fallback_order`] for every action.
    pub fallback: Vec<String>,
    /// Store the quantised per-action values (run-time thresholds).
    pub runtime_values: bool,
}

/// The displayed name of an action (`""` is PRISM's unlabelled action).
pub fn display_action(name: &str) -> String {
    if name.is_empty() {
        "\"\" (unlabelled)".to_string()
    } else {
        name.to_string()
    }
}

/// Rewrites a mask over model action indices into table action indices.
pub fn remap_mask(mask: u32, used: &[u32]) -> u32 {
    used.iter()
        .enumerate()
        .fold(0, |m, (i, &a)| m | (((mask >> a) & 1) << i))
}

fn action_index(mdp: &Mdp, used: &[u32], name: &str) -> Result<u32, EmitError> {
    used.iter()
        .position(|&a| mdp.action_names[a as usize] == name)
        .map(|i| i as u32)
        .ok_or_else(|| EmitError::UnknownAction {
            name: name.to_string(),
            actions: used
                .iter()
                .map(|&a| display_action(&mdp.action_names[a as usize]))
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// The preference orders for `k` actions given the global order `prefer`.
pub fn fallback_orders(k: usize, prefer: &[u32]) -> Vec<Vec<u8>> {
    (0..k)
        .map(|p| {
            let mut row = vec![p as u8];
            for &a in prefer {
                if !row.contains(&(a as u8)) {
                    row.push(a as u8);
                }
            }
            for a in default_fallback_order(k, p) {
                if !row.contains(&a) {
                    row.push(a);
                }
            }
            row
        })
        .collect()
}

/// Fingerprint of a table's sources: the model file's bytes, the formula
/// text and a canonical rendering of the options.
pub fn fingerprint(model_bytes: &[u8], formula: &str, options: &str) -> u64 {
    Fingerprint::new()
        .part(model_bytes)
        .part(formula.as_bytes())
        .part(options.as_bytes())
        .finish()
}

/// This compiler's version for the header.
pub fn compiler_version() -> (u8, u8, u16) {
    let v = |s: &str| s.parse::<u16>().unwrap_or(0);
    (
        v(env!("CARGO_PKG_VERSION_MAJOR")) as u8,
        v(env!("CARGO_PKG_VERSION_MINOR")) as u8,
        v(env!("CARGO_PKG_VERSION_PATCH")),
    )
}

/// Lays out the table body. With `rows`, abstract state `b` of the table is
/// row class `b` of the partition (see [`crate::synth::quotient::table_rows`]).
pub fn build_body(
    mdp: &Mdp,
    dfa: &Dfa,
    synth: &Synthesis,
    options: &EmitOptions,
    rows: Option<&Partition>,
) -> Result<OwnedBody, EmitError> {
    let used = mdp.used_actions();
    let k = used.len();
    if k == 0 {
        return Err(EmitError::NoActions);
    }
    if k > shield_core::MAX_ACTIONS {
        return Err(EmitError::FormatLimit(format!("{k} actions (at most 32)")));
    }
    if dfa.num_states > shield_core::table::MAX_DFA_STATES {
        return Err(EmitError::FormatLimit(format!(
            "{} DFA states (at most 32768)",
            dfa.num_states
        )));
    }
    if dfa.num_classes > 1 << 16 {
        return Err(EmitError::FormatLimit(format!(
            "{} letter classes (at most 65536)",
            dfa.num_classes
        )));
    }
    let prefer = options
        .fallback
        .iter()
        .map(|n| action_index(mdp, &used, n))
        .collect::<Result<Vec<_>, _>>()?;
    let fail_safe = match &options.fail_safe {
        Some(n) => action_index(mdp, &used, n)?,
        None => prefer.first().copied().unwrap_or(0),
    };
    let q_n = dfa.num_states as usize;
    let s_n = rows.map_or(mdp.num_states, |r| r.blocks) as usize;
    let cells = s_n
        .checked_mul(q_n)
        .ok_or_else(|| EmitError::FormatLimit("S × Q overflows".into()))?;

    let mut dict: HashMap<u32, u16> = HashMap::new();
    let mut masks = vec![0u32, 0u32];
    let mut product_mask = vec![shield_core::MASK_UNKNOWN; cells];
    let product = &synth.product;
    for p in 0..product.num_states() {
        let s = product.model_state[p as usize];
        let q = product.dfa_state[p as usize] as usize;
        let row = rows.map_or(s, |r| r.block[s as usize]) as usize;
        let mask = remap_mask(synth.table_mask(p), &used);
        let id = if mask == 0 {
            shield_core::MASK_LOSING
        } else {
            match dict.get(&mask) {
                Some(&id) => id,
                None => {
                    let id = u16::try_from(masks.len())
                        .map_err(|_| EmitError::TooManyMasks(masks.len() - 1))?;
                    masks.push(mask);
                    dict.insert(mask, id);
                    id
                }
            }
        };
        product_mask[row * q_n + q] = id;
    }

    let mut state_class = vec![0u16; s_n];
    for s in 0..mdp.num_states as usize {
        let row = rows.map_or(s, |r| r.block[s] as usize);
        state_class[row] = synth.state_class[s] as u16;
    }
    let quant = match (&synth.quant, options.runtime_values) {
        (Some(qr), true) => {
            let mut values = vec![0u16; cells * k];
            for p in 0..product.num_states() {
                let s = product.model_state[p as usize];
                let q = product.dfa_state[p as usize] as usize;
                let row = rows.map_or(s, |r| r.block[s as usize]) as usize;
                for (i, &a) in used.iter().enumerate() {
                    values[(row * q_n + q) * k + i] =
                        qr.quantised(mdp, &synth.groups, product, p, a);
                }
            }
            Some((qr.horizon.unwrap_or(0), values))
        }
        _ => None,
    };
    Ok(OwnedBody {
        num_states: s_n as u32,
        num_classes: dfa.num_classes,
        dfa_states: dfa.num_states,
        dfa_initial: dfa.initial,
        fail_safe,
        state_class,
        delta: dfa.delta.iter().map(|&t| t as u16).collect(),
        dfa_bad: dfa.bad.clone(),
        product_mask,
        masks,
        fallback_order: fallback_orders(k, &prefer),
        action_names: used
            .iter()
            .map(|&a| mdp.action_names[a as usize].clone())
            .collect(),
        quant,
        agent: None,
        binding: None,
        encoder: None,
    })
}

/// Computes the state encoder of a table laid out by [`build_body`] with
/// the same `rows` (model states when `None`) and stores it in `body`:
/// every model state's valuation maps to its row. Returns the choice made
/// and the sizes of the forms considered ([`crate::encoder::build`]).
pub fn attach_encoder(
    body: &mut OwnedBody,
    mdp: &Mdp,
    rows: Option<&Partition>,
) -> crate::encoder::EncoderChoice {
    let row: Vec<u32> = match rows {
        Some(p) => p.block.clone(),
        None => (0..mdp.num_states).collect(),
    };
    let choice = crate::encoder::build(mdp, &row);
    body.encoder = Some(choice.encoder.clone());
    choice
}

/// Encodes `body` with a header carrying `fingerprint` and this compiler's
/// version; the bytes are validated by `shield-core` before they are returned.
/// Refused when two actions share a name ([`EmitError::DuplicateAction`]).
pub fn write_table(body: &OwnedBody, fingerprint: u64) -> Result<Vec<u8>, EmitError> {
    if let Some(name) = crate::synth::duplicate_name(&body.action_names) {
        return Err(EmitError::DuplicateAction(display_action(name)));
    }
    body.to_bytes(Provenance {
        fingerprint,
        compiler_version: compiler_version(),
    })
    .map_err(EmitError::Table)
}
