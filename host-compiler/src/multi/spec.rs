//! Binding a safety specification to a game: the DFA and the letter class
//! of every game state.

use crate::ltl::dfa::Dfa;

use super::game::Game;
use super::MultiError;

/// The two-state DFA of the invariant `G ¬(b_1 ∨ … ∨ b_k)` over the
/// propositions `avoid` (label names): [`Dfa::avoid_any`].
pub fn invariant_dfa(avoid: &[String]) -> Result<Dfa, MultiError> {
    Dfa::avoid_any(avoid).map_err(MultiError::Spec)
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
