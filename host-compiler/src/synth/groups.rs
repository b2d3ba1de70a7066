//! Choices grouped by action name, per model state.
//!
//! The shield allows names, not choices (see the [module docs](super)), so
//! the engine works on *groups*: the choices of one state that share an
//! action name. Groups are numbered globally; the groups of state `s` are
//! `state_groups[s]..state_groups[s + 1]`, sorted by action index.

use crate::model::Mdp;

/// The action-name groups of a model.
///
/// When every group is a single choice and the groups are in choice order
/// (no state has two choices of one name and each state's choices come in
/// increasing action order, which is what the PRISM explorer produces for
/// models without shared names), group `g` *is* choice `g`: nothing is
/// stored then (16 bytes per choice and 4 per state saved) and the
/// accessors answer from the model's own choice arrays, which is why they
/// take the model the groups were made from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ActionGroups {
    /// Whether group `g` is choice `g` (all other fields empty).
    identity: bool,
    /// Group ranges per state (`num_states + 1` entries).
    state_groups: Vec<u32>,
    /// Action index of each group.
    group_action: Vec<u32>,
    /// Choice ranges per group into `group_choices` (`groups + 1` entries).
    group_start: Vec<u32>,
    /// The choices of each group, in model order.
    group_choices: Vec<u32>,
    /// The group of each choice.
    choice_group: Vec<u32>,
}

impl ActionGroups {
    /// Groups the choices of every state of `mdp` (which must be valid, see
    /// [`super::validate`]).
    pub fn new(mdp: &Mdp) -> Self {
        let sorted = (0..mdp.num_states).all(|s| {
            let r = mdp.choices(s);
            mdp.choice_action[r].windows(2).all(|w| w[0] < w[1])
        });
        if sorted {
            return ActionGroups {
                identity: true,
                ..Default::default()
            };
        }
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

    /// Whether group `g` is choice `g` for every `g` (see the type docs).
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    /// The group of choice `c`.
    #[inline]
    pub fn group_of(&self, c: usize) -> u32 {
        match self.choice_group.get(c) {
            Some(&g) => g,
            None => c as u32,
        }
    }

    /// Number of groups of `mdp`.
    pub fn num_groups(&self, mdp: &Mdp) -> usize {
        if self.identity {
            return mdp.num_choices();
        }
        self.group_action.len()
    }

    /// The group range of state `s` of `mdp`.
    #[inline]
    pub fn of_state(&self, mdp: &Mdp, s: u32) -> std::ops::Range<usize> {
        let starts = if self.identity {
            &mdp.state_choices
        } else {
            &self.state_groups
        };
        starts[s as usize] as usize..starts[s as usize + 1] as usize
    }

    /// The action index of group `g` of `mdp`.
    #[inline]
    pub fn action(&self, mdp: &Mdp, g: usize) -> u32 {
        if self.identity {
            return mdp.choice_action[g];
        }
        self.group_action[g]
    }

    /// The choices of group `g`, in model order.
    #[inline]
    pub fn choices(&self, g: usize) -> GroupChoices<'_> {
        if self.identity {
            return GroupChoices {
                listed: [].iter(),
                single: Some(g),
            };
        }
        let r = self.group_start[g] as usize..self.group_start[g + 1] as usize;
        GroupChoices {
            listed: self.group_choices[r].iter(),
            single: None,
        }
    }

    /// Whether some state has two choices with the same action name.
    pub fn has_shared_names(&self) -> bool {
        self.group_choices.len() != self.group_action.len()
    }
}

/// The choices of one group ([`ActionGroups::choices`]), as choice indices.
#[derive(Debug, Clone)]
pub struct GroupChoices<'a> {
    /// The listed choices (groups of several choices or out of order).
    listed: std::slice::Iter<'a, u32>,
    /// The one choice of an identity group, until it is taken.
    single: Option<usize>,
}

impl Iterator for GroupChoices<'_> {
    type Item = usize;

    #[inline]
    fn next(&mut self) -> Option<usize> {
        match self.single.take() {
            Some(c) => Some(c),
            None => self.listed.next().map(|&c| c as usize),
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.listed.len() + usize::from(self.single.is_some());
        (n, Some(n))
    }
}

impl ExactSizeIterator for GroupChoices<'_> {}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model whose state `i` has one choice (a self-loop to state 0) per
    /// entry of `actions[i]`, with that action.
    fn mdp(actions: &[&[u32]]) -> Mdp {
        let mut m = Mdp {
            num_states: actions.len() as u32,
            initial: vec![0],
            state_choices: vec![0],
            choice_trans: vec![0],
            action_names: vec!["".into(), "a".into(), "b".into()],
            ..Default::default()
        };
        for acts in actions {
            for &a in *acts {
                m.choice_action.push(a);
                m.succ.push(0);
                m.prob.push(1.0);
                m.choice_trans.push(m.succ.len() as u32);
            }
            m.state_choices.push(m.choice_action.len() as u32);
        }
        m
    }

    #[test]
    fn identity_groups_are_the_choices() {
        let m = mdp(&[&[1, 2], &[0, 2]]);
        let g = ActionGroups::new(&m);
        assert!(g.is_identity());
        assert!(!g.has_shared_names());
        for s in 0..m.num_states {
            assert_eq!(g.of_state(&m, s), m.choices(s));
        }
        assert_eq!(g.num_groups(&m), m.num_choices());
        for c in 0..m.num_choices() {
            assert_eq!(g.group_of(c), c as u32);
            assert_eq!(g.choices(c).collect::<Vec<_>>(), vec![c]);
            assert_eq!(g.choices(c).len(), 1);
            assert_eq!(g.action(&m, c), m.choice_action[c]);
        }
    }

    #[test]
    fn unsorted_and_shared_names_are_grouped() {
        let m = mdp(&[&[1, 2], &[2, 0, 2]]);
        let g = ActionGroups::new(&m);
        assert!(!g.is_identity());
        assert!(g.has_shared_names());
        assert_eq!((g.of_state(&m, 0), g.of_state(&m, 1)), (0..2, 2..4));
        assert_eq!(
            (0..4).map(|k| g.action(&m, k)).collect::<Vec<_>>(),
            vec![1, 2, 0, 2]
        );
        assert_eq!(g.choices(2).collect::<Vec<_>>(), vec![3]);
        assert_eq!(g.choices(3).collect::<Vec<_>>(), vec![2, 4]);
        assert_eq!(g.choices(3).len(), 2);
        assert_eq!(
            (0..5).map(|c| g.group_of(c)).collect::<Vec<_>>(),
            vec![0, 1, 3, 2, 3]
        );
    }
}
