//! Reading a UMB file into an [`Mdp`] through the [`MdpBuilder`].

use std::collections::HashMap;

use super::arrays::{self, Prob};
use super::container;
use super::index::{self, Field, Index, StateValuations};
use super::Fail;
use crate::model::builder::{BadSum, MdpBuilder};
use crate::model::drn::NO_LABEL;
use crate::model::error::{source, too_many_states_help, ModelError};
use crate::model::interval;
use crate::model::mdp::{Label, Mdp, Valuations};
use crate::model::LoadOptions;

/// The largest index (`index.json`) read.
const MAX_INDEX: u64 = 16 << 20;
/// The largest string table (`strings.bin`) read.
const MAX_STRINGS: u64 = 256 << 20;

/// Member names.
const STATE_TO_CHOICES: &str = "state-to-choices.bin";
const STATE_IS_INITIAL: &str = "state-is-initial.bin";
const CHOICE_TO_BRANCHES: &str = "choice-to-branches.bin";
const BRANCH_TO_TARGET: &str = "branch-to-target.bin";
const BRANCH_TO_PROBABILITY: &str = "branch-to-probability.bin";
const ACTION_VALUES: &str = "actions/choices/values.bin";
const ACTION_MAPPING: &str = "actions/choices/string-mapping.bin";
const ACTION_STRINGS: &str = "actions/choices/strings.bin";
const VALUATIONS: &str = "valuations/states/valuations.bin";

/// The member of atomic proposition `id`.
pub(super) fn ap_member(id: &str) -> String {
    format!("annotations/aps/{id}/states/values.bin")
}

/// The largest size of each member the index calls for.
fn member_limits(ix: &Index) -> HashMap<String, u64> {
    let mut m = HashMap::new();
    m.insert(
        STATE_TO_CHOICES.to_string(),
        (ix.states + 1).saturating_mul(8),
    );
    m.insert(
        STATE_IS_INITIAL.to_string(),
        arrays::bitset_bytes(ix.states),
    );
    m.insert(
        CHOICE_TO_BRANCHES.to_string(),
        (ix.choices + 1).saturating_mul(8),
    );
    m.insert(BRANCH_TO_TARGET.to_string(), ix.branches.saturating_mul(8));
    m.insert(
        BRANCH_TO_PROBABILITY.to_string(),
        ix.branches.saturating_mul(ix.prob.bytes()),
    );
    if ix.choice_actions > 0 {
        m.insert(ACTION_VALUES.to_string(), ix.choices.saturating_mul(4));
        m.insert(
            ACTION_MAPPING.to_string(),
            (ix.choice_actions + 1).saturating_mul(8),
        );
        m.insert(ACTION_STRINGS.to_string(), MAX_STRINGS);
    }
    for ap in &ix.aps {
        m.insert(ap_member(&ap.id), arrays::bitset_bytes(ix.states));
    }
    if let Some(v) = &ix.valuations {
        m.insert(VALUATIONS.to_string(), ix.states.saturating_mul(v.bytes));
    }
    m
}

/// The byte span of `"key"` in the index text, for a diagnostic.
fn key_span(text: &str, key: &str) -> (usize, usize) {
    let quoted = format!("\"{key}\"");
    text.find(&quoted).map_or((0, 0), |at| (at, quoted.len()))
}

/// Reads a UMB model from the bytes of a file; `name` names the file in
/// diagnostics.
pub fn load_bytes(name: &str, bytes: &[u8], options: &LoadOptions) -> Result<Mdp, ModelError> {
    let index_bytes =
        container::read_members(bytes, |m| (m == index::MEMBER).then_some(MAX_INDEX), 1)
            .map_err(|f| f.named(name))?
            .remove(index::MEMBER)
            .ok_or_else(|| {
                Fail::new("the archive has no index.json: it is not a UMB file").named(name)
            })?;
    let ix = index::parse(&index_bytes).map_err(|f| f.named(name))?;
    if let Some(limit) = options.max_states {
        if ix.states > limit {
            let text = String::from_utf8_lossy(&index_bytes).into_owned();
            let span = key_span(&text, "#states");
            return Err(ModelError::TooManyStates {
                limit,
                src: source(&format!("{name}: {}", index::MEMBER), &text),
                span: span.into(),
                help: too_many_states_help(None),
            });
        }
    }
    if ix.states >= u64::from(u32::MAX) {
        return Err(ModelError::TooLarge { what: "states" });
    }
    if ix.choices >= u64::from(u32::MAX) - 1 {
        return Err(ModelError::TooLarge { what: "choices" });
    }
    if ix.branches > u64::from(u32::MAX) {
        return Err(ModelError::TooLarge {
            what: "transitions",
        });
    }
    if ix.choice_actions > u64::from(u32::MAX) {
        return Err(ModelError::TooLarge { what: "actions" });
    }
    let limits = member_limits(&ix);
    let members = container::read_members(bytes, |m| limits.get(m).copied(), usize::MAX)
        .map_err(|f| f.named(name))?;
    build(&ix, &members, options).map_err(|f| f.named(name))
}

/// The model of a checked index and its members.
fn build(
    ix: &Index,
    members: &HashMap<String, Vec<u8>>,
    options: &LoadOptions,
) -> Result<Mdp, Fail> {
    let get = |m: &str| members.get(m).map(Vec::as_slice);
    let need = |m: &str, why: &str| {
        get(m).ok_or_else(|| Fail::new(format!("the archive has no {m} ({why})")))
    };
    let (n, nc, nb) = (ix.states, ix.choices, ix.branches);
    // The branch arrays first: what is allocated below is bounded by data
    // present (every choice needs a branch; a missing state-to-choices.bin
    // means one choice per state).
    if nc > nb {
        return Err(Fail::new(format!(
            "#choices is {nc} but #branches only {nb}: every choice needs a branch"
        ))
        .member(index::MEMBER));
    }
    if ix.initial_states == 0 {
        return Err(
            Fail::new("the model has no initial state (#initial-states is 0)")
                .member(index::MEMBER),
        );
    }
    let (t, p) = if nb > 0 {
        (
            need(BRANCH_TO_TARGET, "the branches' target states")?,
            need(BRANCH_TO_PROBABILITY, "the branches' probabilities")?,
        )
    } else {
        (&[][..], &[][..])
    };
    let targets = arrays::indices_u64(BRANCH_TO_TARGET, t, nb, n, "states")?;
    let probs = arrays::probabilities(BRANCH_TO_PROBABILITY, p, nb, ix.prob)?;
    let state_choices = match get(STATE_TO_CHOICES) {
        Some(b) => arrays::csr(STATE_TO_CHOICES, b, n, nc, "state")?,
        None if nc == n => (0..=n as u32).collect(),
        None => {
            return Err(Fail::new(format!(
                "the archive has no {STATE_TO_CHOICES}, so every state has one choice, \
                 but #choices is {nc} and #states {n}"
            )))
        }
    };
    if ix.players == 0 {
        if let Some(s) = (0..n as usize).find(|&s| state_choices[s + 1] - state_choices[s] > 1) {
            return Err(Fail::new(format!(
                "state {s} of this DTMC (#players 0) has more than one choice"
            ))
            .member(STATE_TO_CHOICES));
        }
    }
    let choice_branches = match get(CHOICE_TO_BRANCHES) {
        Some(b) => arrays::csr(CHOICE_TO_BRANCHES, b, nc, nb, "choice")?,
        None if nb == nc => (0..=nc as u32).collect(),
        None => {
            return Err(Fail::new(format!(
                "the archive has no {CHOICE_TO_BRANCHES}, so every choice has one branch, \
                 but #branches is {nb} and #choices {nc}"
            )))
        }
    };
    // Initial states.
    let init_bits = arrays::bitset(
        STATE_IS_INITIAL,
        need(STATE_IS_INITIAL, "#initial-states is not 0")?,
        n,
    )?;
    let initial_count: u64 = init_bits.iter().map(|w| u64::from(w.count_ones())).sum();
    if initial_count != ix.initial_states {
        return Err(Fail::new(format!(
            "{initial_count} states are initial, but #initial-states is {}",
            ix.initial_states
        ))
        .member(STATE_IS_INITIAL));
    }
    // Actions.
    let mut b = MdpBuilder::new(Vec::new(), options.fix_deadlocks);
    b.reserve_states(n as usize + 1);
    let (action_of_file, choice_action): (Vec<u32>, Vec<u32>) = if ix.choice_actions > 0 {
        let na = ix.choice_actions;
        let names: Vec<String> = match (get(ACTION_MAPPING), get(ACTION_STRINGS)) {
            (Some(m), Some(s)) => arrays::strings(ACTION_MAPPING, m, ACTION_STRINGS, s, na)?,
            (None, None) => (0..na).map(|a| a.to_string()).collect(),
            (Some(_), None) => {
                return Err(Fail::new(format!(
                    "the archive has {ACTION_MAPPING} but no {ACTION_STRINGS}"
                )))
            }
            (None, Some(_)) => {
                return Err(Fail::new(format!(
                    "the archive has {ACTION_STRINGS} but no {ACTION_MAPPING}"
                )))
            }
        };
        let mut map = Vec::with_capacity(names.len());
        for name in &names {
            let name = if name == NO_LABEL { "" } else { name.as_str() };
            if let Some(why) = crate::names::refusal("action name", name) {
                return Err(Fail::new(why).member(ACTION_STRINGS));
            }
            map.push(match b.action(name) {
                Some(a) => a,
                None => b.add_action(name),
            });
        }
        let values = match get(ACTION_VALUES) {
            Some(v) => arrays::indices_u32(ACTION_VALUES, v, nc, na, "choice actions")?,
            None => vec![0; nc as usize],
        };
        (map, values)
    } else {
        if nc > 0 {
            b.add_action("");
        }
        (vec![0], vec![0; nc as usize])
    };
    // States, choices, branches.
    for s in 0..n as u32 {
        b.begin_state();
        let cs = state_choices[s as usize] as usize..state_choices[s as usize + 1] as usize;
        for c in cs {
            let action = action_of_file[choice_action[c] as usize];
            let bs = choice_branches[c] as usize..choice_branches[c + 1] as usize;
            let at = |message: String| {
                Fail::new(format!("state {s}, choice {c}: {message}")).member(BRANCH_TO_PROBABILITY)
            };
            if ix.prob.is_interval() {
                let mut t = Vec::with_capacity(bs.len());
                for k in bs {
                    let (lo, hi) = match probs.get(k).map_err(|e| at(format!("branch {k}: {e}")))? {
                        Prob::Interval(lo, hi) => (lo, hi),
                        Prob::Point(p) => (p, p),
                    };
                    t.push((targets.get(k), lo, hi));
                }
                if t.is_empty() {
                    return Err(at("the choice has no branches".into()));
                }
                let checked = interval::check_choice(t).map_err(at)?;
                b.interval_choice(action, checked)
                    .map_err(|e| Fail::new(e.to_string()))?;
            } else {
                for k in bs {
                    let Prob::Point(p) =
                        probs.get(k).map_err(|e| at(format!("branch {k}: {e}")))?
                    else {
                        return Err(at("an interval in an exact model".into()));
                    };
                    if !(p >= 0.0 && p.is_finite()) {
                        return Err(at(format!("branch {k} has the probability {p}")));
                    }
                    if p > 0.0 {
                        b.transition(targets.get(k), p);
                    }
                }
                b.close_distribution(action)
                    .map_err(|e| Fail::new(e.to_string()))?
                    .map_err(|BadSum { sum }| {
                        if choice_branches[c] == choice_branches[c + 1] {
                            at("the choice has no branches".into())
                        } else {
                            at(format!("the probabilities sum to {sum}, not 1"))
                        }
                    })?;
            }
        }
        b.end_state()
            .map_err(|e| Fail::new(e.to_string()))?
            .map_err(|_| {
                Fail::new(format!("deadlock: state {s} has no choice"))
                    .member(STATE_TO_CHOICES)
                    .help("use --fix-deadlocks to add a self-loop to such states, as PRISM does")
            })?;
    }
    // Labels: "init" from the initial states, then the propositions.
    let mut labels = vec![Label {
        name: "init".into(),
        bits: init_bits,
    }];
    for ap in &ix.aps {
        let member = ap_member(&ap.id);
        let bits = arrays::bitset(
            &member,
            need(&member, "the states of an atomic proposition")?,
            n,
        )?;
        if ap.name == "init" {
            if bits != labels[0].bits {
                return Err(Fail::new(
                    "the atomic proposition \"init\" differs from the initial states \
                     (state-is-initial.bin); rename it",
                )
                .member(&member));
            }
            continue;
        }
        if ap.name == "deadlock" {
            check_deadlock_label(b.mdp(), &bits, n as u32).map_err(|e| e.member(&member))?;
        }
        labels.push(Label {
            name: ap.name.clone(),
            bits,
        });
    }
    let valuations = match &ix.valuations {
        Some(v) => valuations(
            v,
            need(VALUATIONS, "the index describes state valuations")?,
            n,
        )?,
        None => None,
    };
    let mut mdp = b.finish(labels);
    mdp.valuations = valuations;
    Ok(mdp)
}

/// The label `deadlock` is reserved (see the DRN reader): a file may give
/// it only to states whose only choice is a self-loop.
fn check_deadlock_label(mdp: &Mdp, bits: &[u64], n: u32) -> Result<(), Fail> {
    let has = |s: u32| (bits[s as usize / 64] >> (s % 64)) & 1 == 1;
    let not_fixed = (0..n).find(|&s| {
        has(s) && {
            let cs = mdp.choices(s);
            !(cs.len() == 1 && {
                let ts = mdp.transitions(cs.start);
                ts.len() == 1 && mdp.succ[ts.start] == s
            })
        }
    });
    match not_fixed {
        Some(s) => Err(Fail::new(format!(
            "label \"deadlock\" is reserved for states whose only choice is a self-loop \
             (a fixed deadlock), but state {s} has it and is not one; rename the label"
        ))),
        None => Ok(()),
    }
}

/// The state valuations, or `None` when a value does not fit an `i32`
/// (they are informative: the model is read without them).
fn valuations(v: &StateValuations, bytes: &[u8], n: u64) -> Result<Option<Valuations>, Fail> {
    arrays::check_len(
        VALUATIONS,
        bytes,
        n.saturating_mul(v.bytes),
        &format!("{n} valuations of {} bytes", v.bytes),
    )?;
    let names: Vec<String> = v
        .fields
        .iter()
        .filter_map(|f| match f {
            Field::Var { name, .. } => Some(name.clone()),
            Field::Padding(_) => None,
        })
        .collect();
    if names.is_empty() {
        return Ok(None);
    }
    let mut values = Vec::with_capacity(names.len() * n as usize);
    for state in bytes.chunks_exact(v.bytes as usize) {
        let mut pos = 0usize;
        for f in &v.fields {
            match *f {
                Field::Padding(p) => pos += p as usize,
                Field::Var {
                    signed,
                    bits,
                    offset,
                    ..
                } => {
                    let raw = arrays::bits(state, pos, bits as usize);
                    pos += bits as usize;
                    let value = if signed && bits < 64 && (raw >> (bits - 1)) & 1 == 1 {
                        i128::from(raw) - (1i128 << bits)
                    } else if signed {
                        i128::from(raw as i64)
                    } else {
                        i128::from(raw)
                    } + i128::from(offset);
                    let Ok(value) = i32::try_from(value) else {
                        return Ok(None);
                    };
                    values.push(value);
                }
            }
        }
    }
    Ok(Some(Valuations { names, values }))
}
