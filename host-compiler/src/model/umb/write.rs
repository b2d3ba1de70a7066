//! Writing an [`Mdp`] as a UMB file.

use super::arrays;
use super::container;
use super::index::{self, Written};
use super::read::ap_member;
use crate::model::drn::NO_LABEL;
use crate::model::mdp::Mdp;

/// An atomic proposition identifier for the label `name`: its lower-case
/// letters, digits, `_` and `-`, other characters as `_` (the name itself
/// is the alias), made unique with a `-2`, `-3`, ... suffix.
fn ap_id(name: &str, taken: &[(String, String)]) -> String {
    let mut base: String = name
        .chars()
        .map(|c| {
            let c = c.to_ascii_lowercase();
            if c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if base.is_empty() {
        base.push('_');
    }
    let free = |id: &str| !taken.iter().any(|(t, _)| t == id);
    if free(&base) {
        return base;
    }
    (2u64..)
        .map(|k| format!("{base}-{k}"))
        .find(|id| free(id))
        .unwrap_or(base)
}

/// `mdp` as a UMB file (gzip-compressed tar): probabilities as `double`
/// (`double-interval` for an interval MDP) bit for bit, the action names
/// (`""` as `__NOLABEL__`),
/// the labels but `init` (the initial states) as atomic propositions
/// (`deadlock` only when some state has it), and the valuations of a
/// PRISM model as 32-bit `int` variables. Reading the file back gives
/// the same [`Mdp`] (the DRN/JSON file index aside).
pub fn write(mdp: &Mdp) -> Vec<u8> {
    let n = u64::from(mdp.num_states);
    let mut aps: Vec<(String, String)> = Vec::new();
    let mut ap_bits = Vec::new();
    for l in &mdp.labels {
        if l.name == "init" || (l.name == "deadlock" && l.count() == 0) {
            continue;
        }
        let id = ap_id(&l.name, &aps);
        aps.push((id, l.name.clone()));
        ap_bits.push(arrays::put_bitset(&l.bits, n));
    }
    let valuations = mdp
        .valuations
        .as_ref()
        .filter(|v| !v.names.is_empty() && v.values.len() == v.names.len() * n as usize);
    let has_actions = !mdp.action_names.is_empty();
    let json = index::to_json(&Written {
        states: n,
        initial_states: mdp.initial.len() as u64,
        choices: mdp.num_choices() as u64,
        choice_actions: if has_actions {
            mdp.action_names.len() as u64
        } else {
            0
        },
        branches: mdp.num_transitions() as u64,
        interval: mdp.intervals.is_some(),
        aps: &aps,
        valuations: valuations.map(|v| v.names.as_slice()),
    });
    let mut initial = vec![0u64; n.div_ceil(64) as usize];
    for &s in &mdp.initial {
        if let Some(w) = initial.get_mut(s as usize / 64) {
            *w |= 1 << (s % 64);
        }
    }
    let probabilities = match &mdp.intervals {
        Some(iv) => arrays::put_f64s(iv.lo.iter().zip(&iv.hi).flat_map(|(&l, &h)| [l, h])),
        None => arrays::put_f64s(mdp.prob.iter()),
    };
    let mut members: Vec<(String, Vec<u8>)> = vec![
        (index::MEMBER.into(), json),
        (
            "state-is-initial.bin".into(),
            arrays::put_bitset(&initial, n),
        ),
        (
            "state-to-choices.bin".into(),
            arrays::put_u64s(mdp.state_choices.iter().map(|&c| u64::from(c))),
        ),
        (
            "choice-to-branches.bin".into(),
            arrays::put_u64s(mdp.choice_trans.iter().map(|&t| u64::from(t))),
        ),
        (
            "branch-to-target.bin".into(),
            arrays::put_u64s(mdp.succ.iter().map(|&s| u64::from(s))),
        ),
        ("branch-to-probability.bin".into(), probabilities),
    ];
    if has_actions {
        // `""` (unlabelled) as Storm's `__NOLABEL__`, as the DRN writer
        // does (the reader maps it back): tools need not tell an empty
        // string from a missing one (umbi reads a table of empty strings
        // as no table).
        let (mapping, strings) = arrays::put_strings(mdp.action_names.iter().map(|a| {
            if a.is_empty() {
                NO_LABEL
            } else {
                a.as_str()
            }
        }));
        members.push((
            "actions/choices/values.bin".into(),
            arrays::put_u32s(mdp.choice_action.iter().copied()),
        ));
        members.push(("actions/choices/string-mapping.bin".into(), mapping));
        members.push(("actions/choices/strings.bin".into(), strings));
    }
    for ((id, _), bits) in aps.iter().zip(ap_bits) {
        members.push((ap_member(id), bits));
    }
    if let Some(v) = valuations {
        members.push((
            "valuations/states/valuations.bin".into(),
            v.values.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ));
    }
    container::write_members(&members)
}
