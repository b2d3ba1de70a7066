//! The certificate checker: re-verifies a table against the model and the
//! formula, independently of the synthesis code path.
//!
//! A table plus its model is its own certificate of safety. The checker
//! shares no code with [`super::product`], [`super::winning`] or
//! [`crate::emit`]: it reads the table through `shield-core`'s validated
//! [`Table`] API (the same lookups the target performs), evaluates labels
//! itself, steps the formula's DFA with [`Dfa::step`], and explores the
//! triples `(model state, table DFA state, formula DFA state)` with its own
//! hash map. It then checks:
//!
//! 1. **Consistency**: on every reachable triple the table's DFA and the
//!    formula's DFA agree on badness, and the table knows every model state
//!    and action name.
//! 2. **Initial**: every initial state's product cell is allowed (its mask is
//!    non-empty).
//! 3. **Closure**: in every reachable allowed cell, every allowed action is
//!    available, and every successor of every choice with that name is a
//!    non-bad, allowed cell. By induction no shielded run ever reaches a bad
//!    prefix (safety, for every resolution of the choices).
//! 4. **Maximality** (optional): the allowed cells are exactly the winning
//!    ones and each allowed set is exactly the set of names all of whose
//!    choices stay winning. The winning set is recomputed here by plain
//!    Kleene iteration of the greatest fixed point (a different algorithm
//!    from the engine's worklist): `O(rounds × transitions)`.

use std::collections::HashMap;

use shield_core::Table;

use crate::ltl::Dfa;
use crate::model::Mdp;

/// One way in which a table fails to certify safety.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Violation {
    /// Model state (internal index).
    pub state: u32,
    /// The table's DFA state.
    pub dfa_state: u32,
    /// What is wrong.
    pub what: String,
}

/// The checker's findings.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CheckReport {
    /// Reachable triples explored.
    pub explored: u64,
    /// Reachable allowed cells.
    pub allowed_cells: u64,
    /// Whether every initial state is allowed.
    pub initial_allowed: bool,
    /// Whether maximality was checked.
    pub maximality_checked: bool,
    /// Every violation found (capped at [`MAX_VIOLATIONS`]).
    pub violations: Vec<Violation>,
    /// How many violations there were in all.
    pub violation_count: u64,
}

/// At most this many violations are kept in the report.
pub const MAX_VIOLATIONS: usize = 100;

impl CheckReport {
    /// Whether the table passed every check.
    pub fn ok(&self) -> bool {
        self.violation_count == 0 && self.initial_allowed
    }

    fn push(&mut self, state: u32, dfa_state: u32, what: String) {
        self.violation_count += 1;
        if self.violations.len() < MAX_VIOLATIONS {
            self.violations.push(Violation {
                state,
                dfa_state,
                what,
            });
        }
    }
}

/// Why the checker could not even start.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum CheckError {
    /// The table's dimensions do not fit the model.
    #[error("the table does not fit the model: {0}")]
    #[diagnostic(code(shieldc::check::mismatch))]
    Mismatch(String),
    /// A formula proposition is not a model label.
    #[error("the formula's proposition `{0}` is not a label of the model")]
    #[diagnostic(code(shieldc::unknown_proposition))]
    UnknownProposition(String),
}

/// Checks `table` against `mdp` and `dfa` (the formula's DFA), for a table
/// indexed by model states.
pub fn check(
    table: &Table<'_>,
    mdp: &Mdp,
    dfa: &Dfa,
    maximal: bool,
) -> Result<CheckReport, CheckError> {
    if table.num_states() != mdp.num_states {
        return Err(CheckError::Mismatch(format!(
            "the table has {} abstract states, the model {}",
            table.num_states(),
            mdp.num_states
        )));
    }
    check_mapped(table, mdp, dfa, maximal, None)
}

/// Checks `table` against `mdp` and `dfa`, where `table_state[s]` is the
/// table state the system reports in model state `s` (a quotient table:
/// the map `shieldc compile --quotient-map` writes, or the one a CAN
/// binding's state map implies); `None` means the identity.
///
/// Every lookup the target makes goes through the map, so the report
/// certifies exactly what the deployed shield decides. A reachable model
/// state that the map sends outside the table is an error
/// ([`CheckError::Mismatch`]), since the target would only report
/// `OutOfModel` there.
pub fn check_mapped(
    table: &Table<'_>,
    mdp: &Mdp,
    dfa: &Dfa,
    maximal: bool,
    table_state: Option<&[u32]>,
) -> Result<CheckReport, CheckError> {
    if let Some(m) = table_state {
        if m.len() != mdp.num_states as usize {
            return Err(CheckError::Mismatch(format!(
                "the state map covers {} model states, the model has {}",
                m.len(),
                mdp.num_states
            )));
        }
    }
    let row = |s: u32| table_state.map_or(s, |m| m[s as usize]);
    // Actions are matched by name, so a name that two actions share (in
    // the table or in the model) would make the check certify one of them
    // for both: refused.
    let table_names: Vec<&str> = (0..table.num_actions())
        .filter_map(|a| u8::try_from(a).ok().and_then(|a| table.action_name(a)))
        .collect();
    if let Some(name) = super::duplicate_name(&table_names) {
        return Err(CheckError::Mismatch(format!(
            "the table has two actions named `{name}`"
        )));
    }
    if let Some(name) = super::duplicate_name(&mdp.action_names) {
        return Err(CheckError::Mismatch(format!(
            "the model has two actions named `{name}`"
        )));
    }
    // Model action index -> table action id, by name.
    let mut to_table = Vec::with_capacity(mdp.action_names.len());
    let mut used = vec![false; mdp.action_names.len()];
    for &a in &mdp.choice_action {
        used[a as usize] = true;
    }
    for (i, name) in mdp.action_names.iter().enumerate() {
        match table.action_by_name(name) {
            Some(a) => to_table.push(a as u32),
            // A name no choice uses need not be in the table.
            None if !used[i] => to_table.push(u32::MAX),
            None => {
                return Err(CheckError::Mismatch(format!(
                    "the model's action `{name}` is not in the table"
                )))
            }
        }
    }
    // Labels, evaluated here from the model's label bit sets.
    let mut label_bits = Vec::new();
    for ap in &dfa.aps {
        let name = ap.trim_matches('"');
        match mdp.labels.iter().find(|l| l.name == name) {
            Some(l) => label_bits.push(l),
            None => return Err(CheckError::UnknownProposition(name.to_string())),
        }
    }
    let letter = |s: u32| -> u64 {
        label_bits
            .iter()
            .enumerate()
            .fold(0u64, |acc, (i, l)| acc | ((l.contains(s) as u64) << i))
    };

    let mut report = CheckReport {
        maximality_checked: maximal,
        initial_allowed: true,
        ..Default::default()
    };
    // Explore triples under all actions.
    type Triple = (u32, u32, u32);
    let mut index: HashMap<Triple, u32> = HashMap::new();
    let mut triples: Vec<Triple> = Vec::new();
    let mut add = |t: Triple, triples: &mut Vec<Triple>| -> u32 {
        *index.entry(t).or_insert_with(|| {
            triples.push(t);
            triples.len() as u32 - 1
        })
    };
    let mut initial = Vec::new();
    for &s0 in &mdp.initial {
        let qt = table
            .dfa_step(table.body().dfa_initial, row(s0))
            .ok_or_else(|| {
                CheckError::Mismatch(format!("initial state {s0} unknown to the table"))
            })?;
        let qf = dfa.step(dfa.initial, letter(s0));
        initial.push(add((s0, qt, qf), &mut triples));
    }
    // Successor triples per (triple, choice), flattened.
    let mut edges: Vec<Vec<Vec<u32>>> = Vec::new();
    let mut next = 0;
    while next < triples.len() {
        let (s, qt, qf) = triples[next];
        let mut per_choice = Vec::new();
        if !dfa.bad[qf as usize] {
            for c in mdp.choices(s) {
                let mut succ = Vec::new();
                for t in mdp.transitions(c) {
                    let s2 = mdp.succ[t];
                    let qt2 = table.dfa_step(qt, row(s2)).ok_or_else(|| {
                        CheckError::Mismatch(format!("state {s2} unknown to the table"))
                    })?;
                    let qf2 = dfa.step(qf, letter(s2));
                    succ.push(add((s2, qt2, qf2), &mut triples));
                }
                per_choice.push(succ);
            }
        }
        edges.push(per_choice);
        next += 1;
    }
    report.explored = triples.len() as u64;
    let mask = |t: &Triple| table.allowed_in(row(t.0), t.1).bits();

    for (i, t) in triples.iter().enumerate() {
        if table.is_bad(t.1) != dfa.bad[t.2 as usize] {
            report.push(
                t.0,
                t.1,
                format!(
                    "the table's DFA state {} and the formula's DFA state {} disagree on badness",
                    t.1, t.2
                ),
            );
        }
        let m = mask(t);
        if m == 0 {
            continue;
        }
        report.allowed_cells += 1;
        if dfa.bad[t.2 as usize] {
            // Not expanded: the formula is already violated here.
            report.push(
                t.0,
                t.1,
                "allows actions although the formula is already violated".into(),
            );
            continue;
        }
        let choices: Vec<usize> = mdp.choices(t.0).collect();
        for a in 0..32u32 {
            if m & (1 << a) == 0 {
                continue;
            }
            let named: Vec<usize> = (0..choices.len())
                .filter(|&j| to_table[mdp.choice_action[choices[j]] as usize] == a)
                .collect();
            let name = table.action_name(a as u8).unwrap_or("?");
            if named.is_empty() {
                report.push(
                    t.0,
                    t.1,
                    format!("allows `{name}`, which the state does not have"),
                );
                continue;
            }
            for j in named {
                for &y in &edges[i][j] {
                    let ty = triples[y as usize];
                    if dfa.bad[ty.2 as usize] {
                        report.push(
                            t.0,
                            t.1,
                            format!("allows `{name}`, which can reach bad state {}", ty.0),
                        );
                    } else if mask(&ty) == 0 {
                        report.push(
                            t.0,
                            t.1,
                            format!("allows `{name}`, which can reach state {} outside the allowed region", ty.0),
                        );
                    }
                }
            }
        }
    }
    for &i in &initial {
        let t = triples[i as usize];
        if mask(&t) == 0 {
            report.initial_allowed = false;
            report.push(t.0, t.1, "the initial state is not allowed".to_string());
        }
    }

    if maximal {
        // Greatest fixed point by Kleene iteration over the explored triples.
        let n = triples.len();
        let mut win: Vec<bool> = triples.iter().map(|t| !dfa.bad[t.2 as usize]).collect();
        let safe_names = |i: usize, win: &[bool]| -> u32 {
            let choices: Vec<usize> = mdp.choices(triples[i].0).collect();
            let mut present = 0u32;
            let mut broken = 0u32;
            for (j, &c) in choices.iter().enumerate() {
                let a = to_table[mdp.choice_action[c] as usize];
                present |= 1 << a;
                if edges[i][j].iter().any(|&y| !win[y as usize]) {
                    broken |= 1 << a;
                }
            }
            present & !broken
        };
        loop {
            let mut changed = false;
            for i in 0..n {
                if win[i] && safe_names(i, &win) == 0 {
                    win[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for (i, t) in triples.iter().enumerate() {
            let want = if win[i] { safe_names(i, &win) } else { 0 };
            let got = mask(t);
            if got != want {
                report.push(
                    t.0,
                    t.1,
                    format!(
                        "not maximal: allows {}, the maximally permissive set is {}",
                        mask_names(table, got),
                        mask_names(table, want)
                    ),
                );
            }
        }
    }
    Ok(report)
}

/// An action mask as the table's action names, `{north, south}` (`{}`:
/// nothing allowed).
fn mask_names(table: &Table<'_>, mask: u32) -> String {
    let names: Vec<String> = (0..32u8)
        .filter(|&a| mask & (1 << a) != 0)
        .map(|a| match table.action_name(a) {
            Some("") => "\"\" (unlabelled)".to_string(),
            Some(n) => n.to_string(),
            None => format!("#{a}"),
        })
        .collect();
    format!("{{{}}}", names.join(", "))
}
