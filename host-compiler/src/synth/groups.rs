//! Choices grouped by action name, per model state.
//!
//! The shield allows names, not choices (see the [module docs](super)), so
//! the engine works on *groups*: the choices of one state that share an
//! action name. Groups are numbered globally; the groups of state `s` are
//! `state_groups[s]..state_groups[s + 1]`, sorted by action index.

use crate::model::Mdp;

/// The action-name groups of a model.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ActionGroups {
    /// Group ranges per state (`num_states + 1` entries).
    pub state_groups: Vec<u32>,
    /// Action index of each group.
    pub group_action: Vec<u32>,
    /// Choice ranges per group into `group_choices` (`groups + 1` entries).
    pub group_start: Vec<u32>,
    /// The choices of each group, in model order.
    pub group_choices: Vec<u32>,
    /// The group of each choice.
    pub choice_group: Vec<u32>,
}

impl ActionGroups {
    /// Groups the choices of every state of `mdp` (which must be valid, see
    /// [`super::validate`]).
    pub fn new(mdp: &Mdp) -> Self {
        let mut g = ActionGroups {
            state_groups: Vec::with_capacity(mdp.num_states as usize + 1),
            choice_group: vec![0; mdp.num_choices()],
            ..Default::default()
        };
        g.state_groups.push(0);
        g.group_start.push(0);
        let mut order: Vec<(u32, u32)> = Vec::new();
        for s in 0..mdp.num_states {
            order.clear();
            order.extend(mdp.choices(s).map(|c| (mdp.choice_action[c], c as u32)));
            // Sorting by (action, choice) keeps model order within a group.
            order.sort_unstable();
            let mut last = None;
            for &(a, c) in &order {
                if last != Some(a) {
                    if last.is_some() {
                        g.group_start.push(g.group_choices.len() as u32);
                    }
                    g.group_action.push(a);
                    last = Some(a);
                }
                g.choice_group[c as usize] = g.group_action.len() as u32 - 1;
                g.group_choices.push(c);
            }
            if last.is_some() {
                g.group_start.push(g.group_choices.len() as u32);
            }
            g.state_groups.push(g.group_action.len() as u32);
        }
        g
    }

    /// Number of groups.
    pub fn num_groups(&self) -> usize {
        self.group_action.len()
    }

    /// The group range of state `s`.
    pub fn of_state(&self, s: u32) -> std::ops::Range<usize> {
        self.state_groups[s as usize] as usize..self.state_groups[s as usize + 1] as usize
    }

    /// The choices of group `g`.
    pub fn choices(&self, g: usize) -> &[u32] {
        &self.group_choices[self.group_start[g] as usize..self.group_start[g + 1] as usize]
    }

    /// Whether some state has two choices with the same action name.
    pub fn has_shared_names(&self) -> bool {
        self.group_choices.len() != self.group_action.len()
    }
}
