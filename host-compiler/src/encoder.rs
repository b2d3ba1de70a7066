//! The table's state encoder: from the model's variables to table rows.
//!
//! Every table carries the map from each reachable valuation of the model's
//! variables to the table row its shield uses (`shield_core::encoder`), so a
//! system can report its variables and the table be a quotient (rows are
//! classes of model states) without any map outside the table. [`build`]
//! computes both forms the format offers and keeps the smaller one:
//!
//! * **dense**: one entry per valuation of the mixed-radix space of the
//!   variables' ranges (grows with the product of the ranges);
//! * **diagram**: a reduced ordered multi-terminal decision diagram over the
//!   bits of the digits, the first variable's most significant bit first,
//!   whose terminals are rows or "no row" (grows with the number of
//!   distinct sub-functions, small for regular layouts such as the grid's
//!   `mod` patterns).
//!
//! Models without valuations (DRN, JSON without `valuations`) get one
//! variable `state` whose value is the model state index; a table by model
//! states of such a model needs no map at all (the identity).

use rustc_hash::FxHashMap;
use shield_core::encoder::digit_bits;
use shield_core::writer::{OwnedEncoder, OwnedEncoderMap, NO_ROW};

use crate::model::{Mdp, Valuations};

/// The largest dense map [`build`] computes, in entries.
pub const MAX_DENSE_ENTRIES: u64 = 1 << 24;

/// The encoder chosen for a table and the sizes of the forms considered.
#[derive(Debug, Clone)]
pub struct EncoderChoice {
    /// The encoder written into the table.
    pub encoder: OwnedEncoder,
    /// Bytes of the dense map, when it was computed (`None`: its space has
    /// more than [`MAX_DENSE_ENTRIES`] valuations).
    pub dense_bytes: Option<usize>,
    /// Bytes of the decision diagram, when it was computed (`None`: more
    /// than 64 key bits, or the identity needs no map).
    pub diagram_bytes: Option<usize>,
    /// Why the variables are what they are, when they are not the model's
    /// (no valuations, duplicate valuations, too many variables).
    pub note: Option<String>,
}

impl EncoderChoice {
    /// One line for reports: the form, its size, the sizes of both forms
    /// and the variables, e.g. `diagram (294 B; dense 800 B, diagram 294 B)
    /// over x [0..19], y [0..19]`.
    pub fn describe(&self) -> String {
        let size = |b: Option<usize>| b.map_or("not computed".to_string(), |b| format!("{b} B"));
        let vars: Vec<String> = self
            .encoder
            .variables
            .iter()
            .map(|(n, lo, hi)| format!("{n} [{lo}..{hi}]"))
            .collect();
        format!(
            "{} ({} B; dense {}, diagram {}) over {}",
            self.form(),
            self.encoder.map_bytes(),
            size(self.dense_bytes),
            size(self.diagram_bytes),
            vars.join(", ")
        )
    }

    /// The name of the chosen form.
    pub fn form(&self) -> &'static str {
        match self.encoder.map {
            OwnedEncoderMap::Identity => "identity",
            OwnedEncoderMap::Dense(_) => "dense",
            OwnedEncoderMap::Diagram { .. } => "diagram",
        }
    }
}

/// The encoder of a table whose row for model state `s` is `row[s]`
/// (`row.len() == mdp.num_states`).
pub fn build(mdp: &Mdp, row: &[u32]) -> EncoderChoice {
    build_over(mdp.valuations.as_ref(), row)
}

/// The encoder of a table over `row.len()` states (of an MDP or a game)
/// with these valuations, whose row for state `s` is `row[s]`.
pub fn build_over(valuations: Option<&Valuations>, row: &[u32]) -> EncoderChoice {
    match model_variables(valuations, row) {
        Ok((vars, values)) => build_from(vars, values, row, None),
        Err(note) => build_state_index(row, note),
    }
}

/// [`build`] over the one variable `state` (the model state index).
fn build_state_index(row: &[u32], note: String) -> EncoderChoice {
    let n = row.len();
    let variables = vec![("state".to_string(), 0, n.saturating_sub(1) as i32)];
    if is_identity(row) {
        return EncoderChoice {
            encoder: OwnedEncoder {
                variables,
                map: OwnedEncoderMap::Identity,
            },
            dense_bytes: Some(0),
            diagram_bytes: None,
            note: Some(note),
        };
    }
    build_from(variables, (0..n as i32).collect(), row, Some(note))
}

/// The smaller of the dense map and the diagram of `row` over `variables`
/// (`values[s * V + i]`: variable `i` of model state `s`).
fn build_from(
    variables: Vec<(String, i32, i32)>,
    values: Vec<i32>,
    row: &[u32],
    note: Option<String>,
) -> EncoderChoice {
    let n = row.len();
    let v = variables.len();
    let radices: Vec<u64> = variables
        .iter()
        .map(|(_, lo, hi)| (*hi as i64 - *lo as i64 + 1) as u64)
        .collect();
    let space = radices
        .iter()
        .try_fold(1u64, |a, &r| a.checked_mul(r))
        .unwrap_or(u64::MAX);
    let digits = |s: usize| {
        values[s * v..(s + 1) * v]
            .iter()
            .zip(&variables)
            .map(|(&x, (_, lo, _))| (x as i64 - *lo as i64) as u64)
    };
    let dense = (space <= MAX_DENSE_ENTRIES.min(u32::MAX as u64)).then(|| {
        let mut entries = vec![NO_ROW; space as usize];
        for (s, &r) in row.iter().enumerate() {
            let index = digits(s).zip(&radices).fold(0u64, |i, (d, &r)| i * r + d);
            entries[index as usize] = r;
        }
        OwnedEncoder {
            variables: variables.clone(),
            map: OwnedEncoderMap::Dense(entries),
        }
    });
    let bits: Vec<u32> = radices.iter().map(|&r| digit_bits(r as u32)).collect();
    let key_bits: u32 = bits.iter().sum();
    let diagram = (key_bits <= shield_core::encoder::MAX_KEY_BITS).then(|| {
        let mut items: Vec<(u64, u32)> = (0..n)
            .map(|s| {
                let key = digits(s).zip(&bits).fold(0u64, |k, (d, &b)| (k << b) | d);
                (key, row[s])
            })
            .collect();
        items.sort_unstable();
        let (root, nodes) = Diagram::build(&items, key_bits);
        OwnedEncoder {
            variables: variables.clone(),
            map: OwnedEncoderMap::Diagram { root, nodes },
        }
    });
    let dense_bytes = dense.as_ref().map(OwnedEncoder::map_bytes);
    let diagram_bytes = diagram.as_ref().map(OwnedEncoder::map_bytes);
    let encoder = match (dense, diagram) {
        (Some(d), Some(g)) => {
            if g.map_bytes() < d.map_bytes() {
                g
            } else {
                d
            }
        }
        (Some(d), None) => d,
        (None, Some(g)) => g,
        // Neither fits: fall back to the state index, whose diagram always
        // exists (at most 32 key bits).
        (None, None) => {
            return build_state_index(
                row,
                format!(
                    "the {v} variables span {space} valuations and {key_bits} key bits; \
                     the encoder uses the state index instead"
                ),
            )
        }
    };
    EncoderChoice {
        encoder,
        dense_bytes,
        diagram_bytes,
        note,
    }
}

fn is_identity(row: &[u32]) -> bool {
    row.iter().enumerate().all(|(s, &r)| r == s as u32)
}

/// The model's variables with the ranges their values span, and the
/// values; `Err` with the reason when the state index must be used.
#[allow(clippy::type_complexity)]
fn model_variables(
    valuations: Option<&Valuations>,
    row: &[u32],
) -> Result<(Vec<(String, i32, i32)>, Vec<i32>), String> {
    let Some(val) = valuations else {
        return Err(
            "the model has no variable valuations: the one variable is the state index".into(),
        );
    };
    let v = val.names.len();
    let n = row.len();
    if v == 0 || val.values.len() != v * n || n == 0 {
        return Err(
            "the model's valuations are empty or ragged: the one variable is the state index"
                .into(),
        );
    }
    if v > shield_core::encoder::MAX_ENCODER_VARIABLES {
        return Err(format!(
            "the model has {v} variables (a table holds at most {}): the one variable is the state index",
            shield_core::encoder::MAX_ENCODER_VARIABLES
        ));
    }
    let mut vars: Vec<(String, i32, i32)> = val
        .names
        .iter()
        .map(|n| (n.clone(), i32::MAX, i32::MIN))
        .collect();
    for s in 0..n {
        for (i, var) in vars.iter_mut().enumerate() {
            let x = val.values[s * v + i];
            var.1 = var.1.min(x);
            var.2 = var.2.max(x);
        }
    }
    if vars
        .iter()
        .any(|(_, lo, hi)| *hi as i64 - *lo as i64 >= 1 << 31)
    {
        return Err(
            "a variable spans more than 2^31 values: the one variable is the state index".into(),
        );
    }
    // Two states with one valuation but different rows cannot be told
    // apart from their variables.
    // Sized for every state up front: growing by rehashing costs more than
    // the check itself and holds two tables at once while it copies.
    let mut seen: FxHashMap<&[i32], u32> =
        FxHashMap::with_capacity_and_hasher(n, Default::default());
    for (key, &r_s) in val.values.chunks_exact(v).zip(row) {
        if let Some(&r) = seen.get(key) {
            if r != r_s {
                return Err(format!(
                    "two model states share the valuation {key:?} but not their table row: \
                     the one variable is the state index"
                ));
            }
        }
        seen.insert(key, r_s);
    }
    Ok((vars, val.values.clone()))
}

/// A reduced ordered decision diagram under construction.
struct Diagram {
    key_bits: u32,
    nodes: Vec<[u32; 3]>,
    unique: FxHashMap<[u32; 3], u32>,
}

impl Diagram {
    /// The diagram of the function `key -> row` given by `items` (sorted by
    /// key, keys unique; keys not listed map to no row), over `key_bits`
    /// bits. Returns the root and the nodes.
    fn build(items: &[(u64, u32)], key_bits: u32) -> (u32, Vec<[u32; 3]>) {
        // A reduced diagram has about one node per item or fewer (one leaf
        // per row and the nodes that tell the items apart): sized for that
        // up front instead of rehashing as it grows.
        let mut d = Diagram {
            key_bits,
            nodes: Vec::with_capacity(items.len()),
            unique: FxHashMap::with_capacity_and_hasher(items.len(), Default::default()),
        };
        let root = d.node(items, 0);
        (root, d.nodes)
    }

    fn intern(&mut self, node: [u32; 3]) -> u32 {
        if let Some(&i) = self.unique.get(&node) {
            return i;
        }
        let i = self.nodes.len() as u32;
        self.nodes.push(node);
        self.unique.insert(node, i);
        i
    }

    /// The node of the items that share the key bits above `level`.
    fn node(&mut self, items: &[(u64, u32)], level: u32) -> u32 {
        let l = self.key_bits;
        match items {
            [] => return self.intern([l, NO_ROW, 0]),
            // Several items at the last level: one valuation of several
            // model states, which `model_variables` checked share a row.
            [(_, r), ..] if level == l => return self.intern([l, *r, 0]),
            _ => {}
        }
        let bit = l - 1 - level;
        let split = items.partition_point(|&(k, _)| (k >> bit) & 1 == 0);
        let lo = self.node(&items[..split], level + 1);
        let hi = self.node(&items[split..], level + 1);
        if lo == hi {
            return lo;
        }
        self.intern([level, lo, hi])
    }
}

/// The valuation of every model state in the order of `encoder`'s
/// variables (looked up by name among the model's variables; an encoder
/// over the one variable `state` that the model does not have reads the
/// state index), flattened: `V` values per model state.
pub fn valuations_for(encoder: &shield_core::Encoder<'_>, mdp: &Mdp) -> Result<Vec<i32>, String> {
    valuations_over(encoder, mdp.valuations.as_ref(), mdp.num_states as usize)
}

/// [`valuations_for`] over `n` states (of an MDP or a game) with these
/// valuations.
pub fn valuations_over(
    encoder: &shield_core::Encoder<'_>,
    valuations: Option<&Valuations>,
    n: usize,
) -> Result<Vec<i32>, String> {
    let names: Vec<&str> = encoder.variables().map(|(n, _, _)| n).collect();
    let model_names: &[String] = valuations.map_or(&[][..], |v| v.names.as_slice());
    if names == ["state"] && !model_names.iter().any(|m| m == "state") {
        return Ok((0..n as i32).collect());
    }
    let val = valuations.ok_or_else(|| {
        format!(
            "the table's encoder reads the variables {} but the model has no valuations",
            names.join(", ")
        )
    })?;
    let cols = names
        .iter()
        .map(|name| {
            val.names.iter().position(|m| m == name).ok_or_else(|| {
                format!(
                    "the table's encoder reads the variable `{name}`, which the model does not have (its variables: {})",
                    val.names.join(", ")
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let w = val.names.len();
    let mut out = Vec::with_capacity(n * cols.len());
    for s in 0..n {
        out.extend(cols.iter().map(|&c| val.values[s * w + c]));
    }
    Ok(out)
}

/// The table row the table's own encoder (`Table::row_of`, the target's
/// code) gives every model state's valuation; `u32::MAX` where it gives
/// none. What `shieldc check` certifies the table through.
pub fn rows_of_model(table: &shield_core::Table<'_>, mdp: &Mdp) -> Result<Vec<u32>, String> {
    rows_of_states(table, mdp.valuations.as_ref(), mdp.num_states as usize)
}

/// [`rows_of_model`] over `n` states (of an MDP or a game) with these
/// valuations.
pub fn rows_of_states(
    table: &shield_core::Table<'_>,
    valuations: Option<&Valuations>,
    n: usize,
) -> Result<Vec<u32>, String> {
    let values = valuations_over(table.encoder(), valuations, n)?;
    let v = table.encoder().num_variables();
    Ok((0..n)
        .map(|s| {
            table
                .row_of(&values[s * v..(s + 1) * v])
                .unwrap_or(u32::MAX)
        })
        .collect())
}
