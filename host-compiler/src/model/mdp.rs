//! The one in-memory representation of a labelled MDP: compressed sparse
//! rows, states → choices → successors.

use super::{Intervals, Probabilities};

/// A labelled MDP.
///
/// Choices of state `s` are `state_choices[s]..state_choices[s + 1]`;
/// successors of choice `c` are `choice_trans[c]..choice_trans[c + 1]`
/// into `succ` / `prob`. 6 bytes per transition (`u32` successor and a
/// `u16` index into the distinct probabilities, see [`Probabilities`]; 12
/// for models with more than 65 536 distinct values) plus 8 bytes per
/// choice.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mdp {
    /// Number of states.
    pub num_states: u32,
    /// Initial states.
    pub initial: Vec<u32>,
    /// Choice ranges per state (`num_states + 1` entries).
    pub state_choices: Vec<u32>,
    /// Action index of each choice, into `action_names`.
    pub choice_action: Vec<u32>,
    /// Transition ranges per choice (`choices + 1` entries).
    pub choice_trans: Vec<u32>,
    /// Successor state of each transition.
    pub succ: Vec<u32>,
    /// Probability of each transition.
    pub prob: Probabilities,
    /// Action names; PRISM's unlabelled commands have the name `""`.
    pub action_names: Vec<String>,
    /// State labels.
    pub labels: Vec<Label>,
    /// Variable valuations (PRISM models).
    pub valuations: Option<Valuations>,
    /// The file's own index of each state (DRN, JSON), when it differs from
    /// the internal index.
    pub file_index: Option<Vec<u32>>,
    /// Probability intervals per transition, for an interval MDP (`None`
    /// for an exact MDP, and for an interval file whose intervals are all
    /// points). `prob` then holds a nominal distribution inside them; see
    /// [`super::interval`].
    pub intervals: Option<Intervals>,
}

/// A named set of states.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Label {
    /// The label's name (`"init"`, `"deadlock"` and the model's own labels).
    pub name: String,
    /// Membership bit set, one bit per state (`(num_states + 63) / 64` words).
    pub bits: Vec<u64>,
}

impl Label {
    /// Whether state `s` has this label.
    pub fn contains(&self, s: u32) -> bool {
        self.bits
            .get(s as usize / 64)
            .is_some_and(|w| (w >> (s % 64)) & 1 == 1)
    }

    /// Number of states with this label.
    pub fn count(&self) -> u64 {
        self.bits.iter().map(|w| w.count_ones() as u64).sum()
    }
}

/// Variable valuations of explored states: `values[s * names.len() + v]`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Valuations {
    /// Variable names in declaration order.
    pub names: Vec<String>,
    /// Values (booleans as 0/1).
    pub values: Vec<i32>,
}

impl Mdp {
    /// Number of choices.
    pub fn num_choices(&self) -> usize {
        self.choice_action.len()
    }

    /// Number of transitions.
    pub fn num_transitions(&self) -> usize {
        self.succ.len()
    }

    /// The choice range of state `s`.
    pub fn choices(&self, s: u32) -> std::ops::Range<usize> {
        self.state_choices[s as usize] as usize..self.state_choices[s as usize + 1] as usize
    }

    /// The transition range of choice `c`.
    pub fn transitions(&self, c: usize) -> std::ops::Range<usize> {
        self.choice_trans[c] as usize..self.choice_trans[c + 1] as usize
    }

    /// Whether the model has probability intervals (robust synthesis).
    pub fn is_interval(&self) -> bool {
        self.intervals.is_some()
    }

    /// The label called `name`.
    pub fn label(&self, name: &str) -> Option<&Label> {
        self.labels.iter().find(|l| l.name == name)
    }

    /// The action indices that label at least one choice, in model order:
    /// a shield table's actions (table action `i` is model action
    /// `used[i]`). Names no choice uses (PRISM's `""` when every command
    /// is labelled) are left out, so that they can neither be allowed nor
    /// become the fail-safe.
    pub fn used_actions(&self) -> Vec<u32> {
        let mut used = vec![false; self.action_names.len()];
        for &a in &self.choice_action {
            // An index out of range is refused by `synth::validate`.
            if let Some(u) = used.get_mut(a as usize) {
                *u = true;
            }
        }
        (0..used.len() as u32)
            .filter(|&a| used[a as usize])
            .collect()
    }
}
