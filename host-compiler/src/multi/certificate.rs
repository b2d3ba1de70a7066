//! The certificate check of multi-agent tables, from the tables alone.
//!
//! For decentralised tables `M_1 … M_m` of a coalition `C` the certificate is
//!
//! `∀ (s, q) ∈ W, ∀ a_C ∈ ∏ M_i(s, q), ∀ a_C̄ ∈ ∏ E_j(s): supp P(·|s, a) ⊆ W`
//!
//! where `W` is the set of product cells whose masks are non-empty in every
//! table, together with: every initial cell is in `W`, no cell of `W` has a
//! bad DFA state, every mask only holds enabled actions, and the tables
//! agree on which cells are in `W`. The check reads the DFA and the masks
//! from the tables (through `shield-core`'s own loader), so it is
//! independent of the synthesis that wrote them. The centralised check is
//! the same with the explicit set of tuples instead of a rectangle.

use shield_core::Table;

use crate::ltl::Dfa;

use super::coalition::Coalition;
use super::game::{bits, joint_actions, Game};
use super::MultiError;

/// What a successful check covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct CertificateReport {
    /// Cells `(s, q)` in the certified region.
    pub region_cells: u64,
    /// Joint actions checked (coalition tuple × completion, per cell).
    pub joint_actions: u64,
    /// Transitions checked.
    pub transitions: u64,
}

/// Why a certificate check failed: the first counterexample found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error, miette::Diagnostic)]
#[error("certificate check failed: {0}")]
#[diagnostic(code(shieldc::multi::certificate))]
pub struct CertificateError(pub String);

/// Checks that the tables share their rows and DFA and returns the row of
/// every game state, read through the tables' own state encoder (from the
/// game's valuations; the state index when the game has none), as a
/// controller observing the game's variables would get it.
fn structural(game: &Game, tables: &[&Table<'_>]) -> Result<Vec<u32>, MultiError> {
    let first = tables
        .first()
        .ok_or_else(|| MultiError::Table("no table given".into()))?;
    let q_n = first.dfa_states();
    let n = game.num_states as usize;
    let row = crate::encoder::rows_of_states(first, game.valuations.as_ref(), n)
        .map_err(MultiError::Table)?;
    if let Some(s) = row.iter().position(|&r| r >= first.num_states()) {
        return Err(MultiError::Table(format!(
            "the table's state encoder gives no row for state {}",
            game.state_name(s as u32)
        )));
    }
    for t in tables {
        let b = t.body();
        if t.num_states() != first.num_states()
            || t.dfa_states() != q_n
            || b.state_class != first.body().state_class
            || b.delta != first.body().delta
            || b.dfa_initial != first.body().dfa_initial
            || b.encoder != first.body().encoder
        {
            return Err(MultiError::Table(
                "the tables do not share the same rows, state encoder and DFA".into(),
            ));
        }
    }
    Ok(row)
}

/// Checks that the table's monitor recognises the specification's bad
/// prefixes on every word of game-state labels: a breadth-first walk of
/// the pairs (table DFA state, specification DFA state) reachable by
/// reading the labels of game states, which must agree on badness. Without
/// this a table with a wrong (say, never-bad) monitor would pass the
/// region check vacuously.
pub fn check_monitor(
    game: &Game,
    table: &Table<'_>,
    row: &[u32],
    spec: &Dfa,
) -> Result<(), CertificateError> {
    let classes = super::spec::state_classes(game, spec)
        .map_err(|e| CertificateError(format!("the specification does not fit the game: {e}")))?;
    let c_n = spec.num_classes as usize;
    let q_t = table.dfa_states() as usize;
    let mut seen = vec![false; q_t * spec.num_states as usize];
    let start = (table.body().dfa_initial, spec.initial);
    let mut queue = std::collections::VecDeque::from([start]);
    seen[start.0 as usize * spec.num_states as usize + start.1 as usize] = true;
    while let Some((qt, qs)) = queue.pop_front() {
        for s in 0..game.num_states {
            let nt = table.dfa_step(qt, row[s as usize]).unwrap_or(0);
            let ns = spec.delta[qs as usize * c_n + classes[s as usize] as usize];
            if table.is_bad(nt) != spec.bad[ns as usize] {
                return Err(CertificateError(format!(
                    "the table's monitor and the specification disagree on whether entering \
                     state {} is a violation (table q{nt}, specification q{ns})",
                    game.state_name(s)
                )));
            }
            let cell = nt as usize * spec.num_states as usize + ns as usize;
            if !seen[cell] {
                seen[cell] = true;
                queue.push_back((nt, ns));
            }
        }
    }
    Ok(())
}

/// Walks the region: `allowed(r, q)` gives the coalition tuples the tables
/// allow in row `r` and DFA state `q` (`None` = not in the region), and
/// every joint action they permit in a game state of that row must keep the
/// support in the region. `row[s]` is game state `s`'s row.
fn check_region(
    game: &Game,
    coalition: &Coalition,
    table: &Table<'_>,
    row: &[u32],
    allowed: &dyn Fn(u32, u32) -> Result<Option<Vec<Vec<u8>>>, CertificateError>,
) -> Result<CertificateReport, CertificateError> {
    let (s_n, q_n) = (game.num_states, table.dfa_states());
    let allowed = |s: u32, q: u32| allowed(row[s as usize], q);
    let q0 = table.body().dfa_initial;
    let mut report = CertificateReport {
        region_cells: 0,
        joint_actions: 0,
        transitions: 0,
    };
    for &s0 in &game.initial {
        let q = table.dfa_step(q0, row[s0 as usize]).unwrap_or(0);
        if allowed(s0, q)?.is_none() {
            return Err(CertificateError(format!(
                "initial state {} is not in the shielded region",
                game.state_name(s0)
            )));
        }
    }
    let others: Vec<usize> = (0..game.num_agents())
        .filter(|&i| !coalition.contains(i))
        .collect();
    for s in 0..s_n {
        for q in 0..q_n {
            let Some(tuples) = allowed(s, q)? else {
                continue;
            };
            report.region_cells += 1;
            if table.is_bad(q) {
                return Err(CertificateError(format!(
                    "cell ({}, q{q}) allows actions but its DFA state is bad",
                    game.state_name(s)
                )));
            }
            let other_masks: Vec<u32> = others.iter().map(|&j| game.enabled(s, j)).collect();
            let completions = joint_actions(&other_masks);
            for tuple in &tuples {
                for (&i, &a) in coalition.agents.iter().zip(tuple) {
                    if (game.enabled(s, i) >> a) & 1 == 0 {
                        return Err(CertificateError(format!(
                            "in state {} agent `{}` is allowed `{}`, which is not enabled",
                            game.state_name(s),
                            game.agents[i].name,
                            game.agents[i].actions[a as usize]
                        )));
                    }
                }
                for completion in &completions {
                    let mut joint = vec![0u8; game.num_agents()];
                    for (&i, &a) in coalition.agents.iter().zip(tuple) {
                        joint[i] = a;
                    }
                    for (&j, &a) in others.iter().zip(completion) {
                        joint[j] = a;
                    }
                    let c = find_choice(game, s, &joint).ok_or_else(|| {
                        CertificateError(format!(
                            "state {} has no choice for ({})",
                            game.state_name(s),
                            game.joint_name(&joint)
                        ))
                    })?;
                    report.joint_actions += 1;
                    for t in game.transitions(c) {
                        report.transitions += 1;
                        let s2 = game.succ[t];
                        let q2 = table.dfa_step(q, row[s2 as usize]).unwrap_or(0);
                        if allowed(s2, q2)?.is_none() {
                            return Err(CertificateError(format!(
                                "in state {} (q{q}) the allowed joint action ({}) may lead to \
                                 state {} (q{q2}), which is outside the shielded region",
                                game.state_name(s),
                                game.joint_name(&joint),
                                game.state_name(s2)
                            )));
                        }
                    }
                }
            }
        }
    }
    Ok(report)
}

/// The choice of `s` playing `joint` (choices are in lexicographic order of
/// the enabled joint actions, so this is a mixed-radix index).
pub fn find_choice(game: &Game, s: u32, joint: &[u8]) -> Option<usize> {
    let mut idx = 0usize;
    for (i, &a) in joint.iter().enumerate() {
        let m = game.enabled(s, i);
        if (m >> a) & 1 == 0 {
            return None;
        }
        idx = idx * m.count_ones() as usize + (m & ((1u32 << a) - 1)).count_ones() as usize;
    }
    let range = game.choices(s);
    (idx < range.len()).then_some(range.start + idx)
}

/// Checks decentralised tables, `tables[k]` being coalition member `k`'s,
/// against the game and the specification's DFA.
pub fn check_decentralised(
    game: &Game,
    spec: &Dfa,
    coalition: &Coalition,
    tables: &[&Table<'_>],
) -> Result<Result<CertificateReport, CertificateError>, MultiError> {
    if tables.len() != coalition.agents.len() {
        return Err(MultiError::Table(format!(
            "{} tables for a coalition of {}",
            tables.len(),
            coalition.agents.len()
        )));
    }
    let row = structural(game, tables)?;
    for (k, (&i, t)) in coalition.agents.iter().zip(tables).enumerate() {
        if t.num_actions() as usize != game.agents[i].actions.len() {
            return Err(MultiError::Table(format!(
                "table {k} has {} actions but agent `{}` has {}",
                t.num_actions(),
                game.agents[i].name,
                game.agents[i].actions.len()
            )));
        }
        if let Some(info) = &t.body().agent {
            if info.name != game.agents[i].name {
                return Err(MultiError::Table(format!(
                    "table {k} is agent `{}`'s, expected `{}`",
                    info.name, game.agents[i].name
                )));
            }
        }
    }
    let allowed = |r: u32, q: u32| -> Result<Option<Vec<Vec<u8>>>, CertificateError> {
        let masks: Vec<u32> = tables.iter().map(|t| t.allowed_in(r, q).bits()).collect();
        let nonempty = masks.iter().filter(|&&m| m != 0).count();
        if nonempty == 0 {
            return Ok(None);
        }
        if nonempty != masks.len() {
            return Err(CertificateError(format!(
                "in table row {r} (q{q}) some agents have actions and others none"
            )));
        }
        Ok(Some(joint_actions(&masks)))
    };
    if let Err(e) = check_monitor(game, tables[0], &row, spec) {
        return Ok(Err(e));
    }
    Ok(check_region(game, coalition, tables[0], &row, &allowed))
}

/// Checks a centralised table whose actions are coalition tuple codes,
/// against the game and the specification's DFA.
pub fn check_centralised(
    game: &Game,
    spec: &Dfa,
    coalition: &Coalition,
    table: &Table<'_>,
) -> Result<Result<CertificateReport, CertificateError>, MultiError> {
    let row = structural(game, &[table])?;
    if table.num_actions() as u64 != coalition.num_codes(game) {
        return Err(MultiError::Table(format!(
            "the table has {} actions but the coalition has {} joint actions",
            table.num_actions(),
            coalition.num_codes(game)
        )));
    }
    let allowed = |s: u32, q: u32| -> Result<Option<Vec<Vec<u8>>>, CertificateError> {
        let m = table.allowed_in(s, q).bits();
        Ok((m != 0).then(|| bits(m).map(|c| coalition.decode(game, c as u32)).collect()))
    };
    if let Err(e) = check_monitor(game, table, &row, spec) {
        return Ok(Err(e));
    }
    Ok(check_region(game, coalition, table, &row, &allowed))
}
