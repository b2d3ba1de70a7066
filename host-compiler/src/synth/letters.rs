//! Binding the formula's atomic propositions to model labels.

use crate::ltl::Dfa;
use crate::model::{Label, Mdp};

use super::SynthError;

/// The model label that proposition `ap` stands for. Propositions are label
/// names, written bare (`bad`) or quoted (`"bad"`); the quotes are ignored.
pub fn label_of<'m>(mdp: &'m Mdp, ap: &str) -> Result<&'m Label, SynthError> {
    let name = ap.trim_matches('"');
    mdp.label(name)
        .ok_or_else(|| SynthError::UnknownProposition {
            name: name.to_string(),
            labels: label_list(mdp),
        })
}

/// The model's label names, comma separated (for diagnostics).
pub fn label_list(mdp: &Mdp) -> String {
    if mdp.labels.is_empty() {
        return "(none)".to_string();
    }
    mdp.labels
        .iter()
        .map(|l| format!("\"{}\"", l.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The letter (bit `i` iff `dfa.aps[i]` holds) of every model state.
pub fn state_letters(mdp: &Mdp, dfa: &Dfa) -> Result<Vec<u64>, SynthError> {
    if dfa.aps.len() > 64 {
        return Err(SynthError::TooManyPropositions(dfa.aps.len()));
    }
    let labels = dfa
        .aps
        .iter()
        .map(|ap| label_of(mdp, ap))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((0..mdp.num_states)
        .map(|s| {
            labels
                .iter()
                .enumerate()
                .fold(0u64, |l, (i, lab)| l | ((lab.contains(s) as u64) << i))
        })
        .collect())
}

/// The DFA letter class of every model state's label.
pub fn state_classes(mdp: &Mdp, dfa: &Dfa) -> Result<Vec<u32>, SynthError> {
    Ok(state_letters(mdp, dfa)?
        .into_iter()
        .map(|l| dfa.class_of(l))
        .collect())
}
