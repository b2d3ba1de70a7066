//! Binding a safety specification to a game: the DFA and the letter class
//! of every game state.

use crate::ltl::dfa::{Dfa, LetterClasses};

use super::game::Game;
use super::MultiError;

/// The two-state DFA of the invariant `G ¬(b_1 ∨ … ∨ b_k)` over the
/// propositions `avoid` (label names), built directly so that the common
/// "never enter these labels" specification needs no LTL front end.
///
/// State 0 is safe, state 1 the bad sink. Letter class 0 holds the letters
/// with none of the propositions, class 1 the others: cube `i` of class 1
/// is "bit `i` set and bits `< i` clear", so the cubes are disjoint and
/// cover every letter with some bit set, as [`LetterClasses`] requires.
pub fn invariant_dfa(avoid: &[String]) -> Result<Dfa, MultiError> {
    let mut aps: Vec<String> = avoid.to_vec();
    aps.sort();
    aps.dedup();
    if aps.is_empty() {
        return Err(MultiError::Spec("no label to avoid was given".into()));
    }
    if aps.len() > 64 {
        return Err(MultiError::Spec(format!(
            "{} propositions; at most 64 are supported",
            aps.len()
        )));
    }
    let all = if aps.len() == 64 {
        u64::MAX
    } else {
        (1u64 << aps.len()) - 1
    };
    let class1 = (0..aps.len())
        .map(|i| (((1u64 << i) << 1).wrapping_sub(1), 1u64 << i))
        .collect();
    Ok(Dfa {
        aps,
        num_states: 2,
        initial: 0,
        bad: vec![false, true],
        num_classes: 2,
        delta: vec![0, 1, 1, 1],
        classes: LetterClasses {
            cubes: vec![vec![(all, 0)], class1],
        },
    })
}

/// The DFA letter class of every game state: bit `i` of a state's letter
/// is set iff the state carries the label `dfa.aps[i]` (quotes ignored).
pub fn state_classes(game: &Game, dfa: &Dfa) -> Result<Vec<u32>, MultiError> {
    if dfa.aps.len() > 64 {
        return Err(MultiError::Spec(format!(
            "{} propositions; at most 64 are supported",
            dfa.aps.len()
        )));
    }
    let labels = dfa
        .aps
        .iter()
        .map(|ap| {
            let name = ap.trim_matches('"');
            game.label(name).ok_or_else(|| MultiError::UnknownLabel {
                name: name.to_string(),
                labels: game
                    .labels
                    .iter()
                    .map(|l| format!("\"{}\"", l.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((0..game.num_states)
        .map(|s| {
            let letter = labels
                .iter()
                .enumerate()
                .fold(0u64, |l, (i, lab)| l | ((lab.contains(s) as u64) << i));
            dfa.class_of(letter)
        })
        .collect())
}

/// Checks the DFA arrays the product indexes without further checks.
pub fn validate_dfa(dfa: &Dfa) -> Result<(), MultiError> {
    let q = dfa.num_states as usize;
    let c = dfa.num_classes as usize;
    if q == 0
        || c == 0
        || dfa.bad.len() != q
        || dfa.delta.len() != q * c
        || dfa.initial as usize >= q
        || dfa.delta.iter().any(|&t| t as usize >= q)
        || dfa.classes.cubes.len() != c
    {
        return Err(MultiError::Malformed(
            "DFA arrays do not match its dimensions".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invariant_dfa_classes_are_exact() {
        let dfa = invariant_dfa(&["b".into(), "a".into(), "c".into()]).unwrap();
        assert_eq!(dfa.aps, vec!["a", "b", "c"]);
        for letter in 0..8u64 {
            let want = u32::from(letter != 0);
            assert_eq!(dfa.class_of(letter), want, "letter {letter:03b}");
            // Exactly one cube of all classes matches every letter.
            let hits: usize = dfa
                .classes
                .cubes
                .iter()
                .flatten()
                .filter(|&&(care, value)| letter & care == value)
                .count();
            assert_eq!(hits, 1, "letter {letter:03b}");
        }
        assert!(dfa.is_bad_prefix(&[0, 0, 2]));
        assert!(!dfa.is_bad_prefix(&[0, 0, 0]));
    }
}
