//! [`MdpBuilder`]: the one place that builds the compressed sparse rows of
//! an [`Mdp`], state by state and choice by choice, for every reader (DRN,
//! JSON) and the PRISM explorer, as Storm's `SparseMatrixBuilder` serves
//! all of Storm's builders.
//!
//! A reader calls [`MdpBuilder::begin_state`], appends the state's choices
//! and calls [`MdpBuilder::end_state`]; states are numbered in that order.
//! A choice is appended either whole ([`MdpBuilder::push_choice`],
//! [`MdpBuilder::interval_choice`]) or transition by transition
//! ([`MdpBuilder::transition`], then [`MdpBuilder::close_choice`] to keep
//! the transitions as given or [`MdpBuilder::close_distribution`] to apply
//! the distribution rule of [`distribution`]). A state left without a
//! choice is a deadlock: refused, or given a self-loop under the
//! unlabelled action `""` with `--fix-deadlocks`. [`MdpBuilder::finish`]
//! adds the labels `"init"` and `"deadlock"` (first, in that order) and
//! the intervals.
//!
//! The builder checks sizes (at most `u32::MAX` transitions and
//! `u32::MAX - 1` choices) but not the contents of a distribution handed
//! over whole: each reader checks those with its own diagnostics, and the
//! builder's errors ([`Deadlock`], [`BadSum`]) carry what the reader needs
//! to point at its source.

use std::collections::HashMap;
use std::ops::Range;

use super::distribution;
use super::error::ModelError;
use super::interval::{self, Choice, Patches};
use super::mdp::{Label, Mdp};
use super::probs::{InternCache, Interned, Probabilities};

/// A state that had no choice and deadlocks were not to be fixed; the
/// reader reports it with its own span.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadlock {
    /// The state's index.
    pub state: u32,
}

/// The transitions of a choice closed with
/// [`MdpBuilder::close_distribution`] are no distribution: none, or
/// probabilities summing to `sum`, not 1 within
/// [`distribution::SUM_TOLERANCE`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BadSum {
    /// The sum of the choice's probabilities, in order.
    pub sum: f64,
}

/// Builds an [`Mdp`] state by state (see the module docs).
#[derive(Debug)]
pub struct MdpBuilder {
    /// The arrays built so far; `state_choices` and `choice_trans` end with
    /// the start of the open state and of the open choice.
    mdp: Mdp,
    /// Index of each action name (the first, where a name repeats).
    action_index: HashMap<String, u32>,
    /// States ended so far.
    states: u32,
    /// Give a state without a choice a self-loop instead of refusing it.
    fix_deadlocks: bool,
    /// The states that got such a self-loop.
    deadlocks: Vec<u32>,
    /// The bounds of the interval choices so far.
    patches: Patches,
}

impl MdpBuilder {
    /// An empty model whose actions are `action_names` (more may be added
    /// with [`Self::add_action`]).
    pub fn new(action_names: Vec<String>, fix_deadlocks: bool) -> Self {
        let mut action_index = HashMap::with_capacity(action_names.len());
        for (a, name) in action_names.iter().enumerate() {
            action_index.entry(name.clone()).or_insert(a as u32);
        }
        MdpBuilder {
            mdp: Mdp {
                state_choices: vec![0],
                choice_trans: vec![0],
                action_names,
                ..Mdp::default()
            },
            action_index,
            states: 0,
            fix_deadlocks,
            deadlocks: Vec::new(),
            patches: Patches::new(),
        }
    }

    /// A builder for a block of a model read in parallel: its states are
    /// numbered from `first` (so a fixed deadlock's self-loop and the
    /// states of [`Deadlock`] are the model's own numbers), its actions
    /// are its own, and [`Self::append`] adds it to the builder of the
    /// states before it.
    pub fn starting_at(first: u32, fix_deadlocks: bool) -> Self {
        MdpBuilder {
            states: first,
            ..Self::new(Vec::new(), fix_deadlocks)
        }
    }

    /// An empty builder for states built apart (e.g. on another thread)
    /// and copied back state by state with [`Self::transition_from`] and
    /// [`Self::close_choice`]: its states are numbered from `first` (so a
    /// fixed deadlock's self-loop has the model's number), it has the same
    /// actions, and its probabilities are kept by value
    /// ([`Probabilities::raw`]), so that handles interned here are valid
    /// there. Interval choices are not copied back by those methods.
    pub fn fragment(&self, first: u32) -> MdpBuilder {
        MdpBuilder {
            mdp: Mdp {
                state_choices: vec![0],
                choice_trans: vec![0],
                action_names: self.mdp.action_names.clone(),
                prob: Probabilities::raw(),
                ..Mdp::default()
            },
            action_index: self.action_index.clone(),
            states: first,
            fix_deadlocks: self.fix_deadlocks,
            deadlocks: Vec::new(),
            patches: Patches::new(),
        }
    }

    /// Empties a builder made by [`Self::fragment`] (keeping its
    /// allocations and actions) for states numbered from `first`.
    pub fn reuse_fragment(&mut self, first: u32) {
        let mdp = &mut self.mdp;
        mdp.state_choices.truncate(1);
        mdp.choice_trans.truncate(1);
        mdp.choice_action.clear();
        mdp.succ.clear();
        mdp.prob.clear();
        self.states = first;
        self.deadlocks.clear();
        self.patches.clear();
    }

    /// Appends a transition to `succ` with the probability of transition
    /// `t` of `fragment` (a builder made by [`Self::fragment`]), looked up
    /// through `cache` (see [`Probabilities::push_cached`]).
    #[inline]
    pub fn transition_from(
        &mut self,
        succ: u32,
        fragment: &MdpBuilder,
        t: usize,
        cache: &mut InternCache,
    ) {
        self.mdp.succ.push(succ);
        self.mdp.prob.push_cached(fragment.mdp.prob[t], cache);
    }

    /// Room for `n` states without reallocating the state array.
    pub fn reserve_states(&mut self, n: usize) {
        self.mdp.state_choices.reserve(n);
    }

    /// Room for `choices` more choices and `transitions` more transitions.
    pub fn reserve(&mut self, choices: usize, transitions: usize) {
        self.mdp.choice_action.reserve(choices);
        self.mdp.choice_trans.reserve(choices);
        self.mdp.succ.reserve(transitions);
        self.mdp.prob.reserve(transitions);
    }

    /// Appends the states of `block`, a builder made by
    /// [`Self::starting_at`] with the number of the next state here. The
    /// result is the model one builder would have built from this
    /// builder's input followed by the block's: actions are matched by
    /// name (new names are added in the block's order, which is their
    /// order of first appearance), choice and transition offsets are
    /// shifted, and probabilities are re-interned in transition order.
    pub fn append(&mut self, block: MdpBuilder) -> Result<(), ModelError> {
        debug_assert!(self.pending().is_empty() && block.pending().is_empty());
        debug_assert_eq!(
            block.states - (block.mdp.state_choices.len() as u32 - 1),
            self.states,
            "the block starts at the next state"
        );
        let MdpBuilder {
            mdp: part,
            states,
            deadlocks,
            patches,
            ..
        } = block;
        let mdp = &mut self.mdp;
        if mdp.succ.len() + part.succ.len() > u32::MAX as usize {
            return Err(ModelError::TooLarge {
                what: "transitions",
            });
        }
        if mdp.choice_action.len() + part.choice_action.len() >= u32::MAX as usize - 1 {
            return Err(ModelError::TooLarge { what: "choices" });
        }
        let mut actions = Vec::with_capacity(part.action_names.len());
        for name in &part.action_names {
            actions.push(match self.action_index.get(name) {
                Some(&a) => a,
                None => {
                    let a = mdp.action_names.len() as u32;
                    mdp.action_names.push(name.clone());
                    self.action_index.insert(name.clone(), a);
                    a
                }
            });
        }
        let (choices, transitions) = (mdp.choice_action.len() as u32, mdp.succ.len() as u32);
        mdp.choice_action
            .extend(part.choice_action.iter().map(|&a| actions[a as usize]));
        mdp.state_choices
            .extend(part.state_choices[1..].iter().map(|&c| c + choices));
        mdp.choice_trans
            .extend(part.choice_trans[1..].iter().map(|&t| t + transitions));
        mdp.succ.extend_from_slice(&part.succ);
        mdp.prob.append(&part.prob);
        self.patches.extend(
            patches
                .into_iter()
                .map(|(start, bounds)| (start + transitions as usize, bounds)),
        );
        self.deadlocks.extend(deadlocks);
        self.states = states;
        Ok(())
    }

    /// The index of the action called `name`, if there is one.
    #[inline]
    pub fn action(&self, name: &str) -> Option<u32> {
        self.action_index.get(name).copied()
    }

    /// Adds the action `name` (which must be new) and returns its index.
    pub fn add_action(&mut self, name: &str) -> u32 {
        self.mdp.action_names.push(name.to_string());
        let a = self.mdp.action_names.len() as u32 - 1;
        self.action_index.insert(name.to_string(), a);
        a
    }

    /// The action names so far.
    pub fn action_names(&self) -> &[String] {
        &self.mdp.action_names
    }

    /// The model built so far: the ended states are complete (their
    /// choice ranges are valid); the labels, intervals and `num_states`
    /// are only set by [`Self::finish`].
    pub fn mdp(&self) -> &Mdp {
        &self.mdp
    }

    /// The probabilities, to intern values for
    /// [`Self::transition_interned`] before any is appended.
    pub fn probabilities_mut(&mut self) -> &mut super::Probabilities {
        &mut self.mdp.prob
    }

    /// Number of choices so far (closed ones).
    #[inline]
    pub fn num_choices(&self) -> usize {
        self.mdp.choice_action.len()
    }

    /// The states given a self-loop because they had no choice.
    pub fn fixed_deadlocks(&self) -> &[u32] {
        &self.deadlocks
    }

    /// Number of states ended so far.
    #[inline]
    pub fn num_states(&self) -> u32 {
        self.states
    }

    /// Opens the next state and returns its index.
    #[inline]
    pub fn begin_state(&mut self) -> u32 {
        debug_assert!(self.pending().is_empty(), "a choice is still open");
        self.states
    }

    /// Appends a transition to the open choice.
    #[inline]
    pub fn transition(&mut self, succ: u32, p: f64) {
        self.mdp.succ.push(succ);
        self.mdp.prob.push(p);
    }

    /// [`Self::transition`] with a probability interned beforehand
    /// (no hashing).
    #[inline]
    pub fn transition_interned(&mut self, succ: u32, p: Interned) {
        self.mdp.succ.push(succ);
        self.mdp.prob.push_interned(p);
    }

    /// The transitions of the open choice (indices into `succ` / `prob`).
    #[inline]
    pub fn pending(&self) -> Range<usize> {
        let start = self.mdp.choice_trans.last().map_or(0, |&t| t as usize);
        start..self.mdp.succ.len()
    }

    /// The successors of the open choice.
    pub fn pending_succ(&self) -> &[u32] {
        &self.mdp.succ[self.pending()]
    }

    /// The probabilities of the open choice, in order.
    pub fn pending_probs(&self) -> impl Iterator<Item = f64> + '_ {
        self.mdp.prob.range(self.pending())
    }

    /// Removes the transitions of the open choice (a reader that moves
    /// them elsewhere, e.g. into an interval choice).
    pub fn drop_pending(&mut self) {
        let start = self.pending().start;
        self.mdp.succ.truncate(start);
        self.mdp.prob.truncate(start);
    }

    /// Rescales the probabilities of the open choice to sum to 1
    /// ([`distribution::renormalise`]): the rare case of a choice whose
    /// probabilities, already merged, sum to a little off 1.
    #[cold]
    #[inline(never)]
    pub fn renormalise_pending(&mut self) {
        let r = self.pending();
        let mut t: Vec<(u32, f64)> = r
            .clone()
            .map(|k| (self.mdp.succ[k], self.mdp.prob[k]))
            .collect();
        distribution::renormalise(&mut t);
        self.mdp.prob.truncate(r.start);
        self.mdp.prob.extend(t.into_iter().map(|x| x.1));
    }

    /// Closes the open choice with its transitions as appended (the caller
    /// has sorted, merged and checked them) under `action`.
    #[inline]
    pub fn close_choice(&mut self, action: u32) -> Result<(), ModelError> {
        let mdp = &mut self.mdp;
        if mdp.succ.len() > u32::MAX as usize {
            return Err(ModelError::TooLarge {
                what: "transitions",
            });
        }
        if mdp.choice_action.len() >= u32::MAX as usize - 1 {
            return Err(ModelError::TooLarge { what: "choices" });
        }
        mdp.choice_action.push(action);
        mdp.choice_trans.push(mdp.succ.len() as u32);
        Ok(())
    }

    /// Closes the open choice under `action` by the distribution rule of
    /// [`distribution`]: its probabilities must sum to 1 within the
    /// tolerance ([`BadSum`] otherwise, also for a choice without
    /// transitions); duplicate successors are merged and the result
    /// rescaled. Successors strictly increasing with a sum of exactly 1
    /// (as Storm writes them) are kept as appended: merging and rescaling
    /// would change nothing. Zero probabilities must not be appended.
    pub fn close_distribution(&mut self, action: u32) -> Result<Result<(), BadSum>, ModelError> {
        let range = self.pending();
        let mdp = &mut self.mdp;
        let sum: f64 = mdp.prob.range(range.clone()).sum();
        if sum == 1.0 && mdp.succ[range.clone()].windows(2).all(|w| w[0] < w[1]) {
            return self.close_choice(action).map(Ok);
        }
        if range.is_empty() || !distribution::sums_to_one(sum) {
            return Ok(Err(BadSum { sum }));
        }
        let mut t: Vec<(u32, f64)> = range.clone().map(|k| (mdp.succ[k], mdp.prob[k])).collect();
        distribution::merge_and_renormalise(&mut t);
        mdp.succ.truncate(range.start);
        mdp.prob.truncate(range.start);
        for (s, p) in t {
            mdp.succ.push(s);
            mdp.prob.push(p);
        }
        self.close_choice(action).map(Ok)
    }

    /// Appends a whole choice whose transitions are sorted, merged and
    /// checked.
    #[inline]
    pub fn push_choice(&mut self, action: u32, trans: &[(u32, f64)]) -> Result<(), ModelError> {
        debug_assert!(self.pending().is_empty(), "a choice is still open");
        if self.mdp.succ.len() + trans.len() > u32::MAX as usize {
            return Err(ModelError::TooLarge {
                what: "transitions",
            });
        }
        self.mdp.succ.extend(trans.iter().map(|t| t.0));
        self.mdp.prob.extend(trans.iter().map(|t| t.1));
        self.close_choice(action)
    }

    /// Appends a choice checked by [`interval::check_choice`]: an exact
    /// one as it is, an interval one with its nominal distribution and its
    /// bounds (which [`Self::finish`] turns into [`Mdp::intervals`]).
    pub fn interval_choice(&mut self, action: u32, choice: Choice) -> Result<(), ModelError> {
        debug_assert!(self.pending().is_empty(), "a choice is still open");
        interval::push_choice(&mut self.mdp, choice, &mut self.patches);
        self.close_choice(action)
    }

    /// Ends the open state. Without a choice it is a deadlock: with
    /// `fix_deadlocks` it gets a self-loop under the action `""` (added if
    /// the model has none) and the label `"deadlock"`; otherwise
    /// [`Deadlock`] (the state is not ended).
    #[inline]
    pub fn end_state(&mut self) -> Result<Result<(), Deadlock>, ModelError> {
        let s = self.states;
        if self.mdp.choice_action.len() == *self.mdp.state_choices.last().unwrap_or(&0) as usize {
            if !self.fix_deadlocks {
                return Ok(Err(Deadlock { state: s }));
            }
            self.fix_deadlock(s)?;
        }
        self.mdp
            .state_choices
            .push(self.mdp.choice_action.len() as u32);
        self.states += 1;
        Ok(Ok(()))
    }

    /// The self-loop of a fixed deadlock `s`.
    #[cold]
    fn fix_deadlock(&mut self, s: u32) -> Result<(), ModelError> {
        self.deadlocks.push(s);
        let a = match self.action("") {
            Some(a) => a,
            None => self.add_action(""),
        };
        self.push_choice(a, &[(s, 1.0)])
    }

    /// The model: the states ended, `labels` with `"init"` and
    /// `"deadlock"` first (either added empty when not among `labels`; the
    /// fixed deadlocks are added to `"deadlock"`), the other labels in
    /// their order, `initial` the states labelled `"init"` and the
    /// intervals of the interval choices. Every label must have a bit per
    /// state (`num_states.div_ceil(64)` words).
    pub fn finish(self, mut labels: Vec<Label>) -> Mdp {
        let MdpBuilder {
            mut mdp,
            states,
            deadlocks,
            patches,
            ..
        } = self;
        mdp.num_states = states;
        let words = (states as usize).div_ceil(64);
        for name in ["init", "deadlock"] {
            if !labels.iter().any(|l| l.name == name) {
                labels.push(Label {
                    name: name.into(),
                    bits: vec![0; words],
                });
            }
        }
        // Stable: the model's own labels keep their order.
        labels.sort_by_key(|l| match l.name.as_str() {
            "init" => 0,
            "deadlock" => 1,
            _ => 2,
        });
        for s in deadlocks {
            labels[1].bits[s as usize / 64] |= 1 << (s % 64);
        }
        mdp.initial = (0..states).filter(|&s| labels[0].contains(s)).collect();
        mdp.labels = labels;
        interval::assemble(&mut mdp, patches);
        mdp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(n: u32, states: &[u32]) -> Vec<u64> {
        let mut b = vec![0; (n as usize).div_ceil(64)];
        for &s in states {
            b[s as usize / 64] |= 1 << (s % 64);
        }
        b
    }

    #[test]
    fn builds_rows_labels_and_fixed_deadlocks() {
        let mut b = MdpBuilder::new(vec!["a".into()], true);
        assert_eq!(b.begin_state(), 0);
        b.transition(1, 0.25);
        b.transition(1, 0.5);
        b.transition(0, 0.25);
        assert_eq!(b.close_distribution(0).unwrap(), Ok(()));
        b.end_state().unwrap().unwrap();
        assert_eq!(b.begin_state(), 1);
        b.end_state().unwrap().unwrap();
        let mdp = b.finish(vec![
            Label {
                name: "goal".into(),
                bits: bits(2, &[1]),
            },
            Label {
                name: "init".into(),
                bits: bits(2, &[0]),
            },
        ]);
        assert_eq!(mdp.num_states, 2);
        assert_eq!(mdp.state_choices, vec![0, 1, 2]);
        assert_eq!(mdp.succ, vec![0, 1, 1]);
        assert_eq!(mdp.prob.iter().collect::<Vec<_>>(), vec![0.25, 0.75, 1.0]);
        assert_eq!(mdp.action_names, vec!["a", ""]);
        assert_eq!(mdp.choice_action, vec![0, 1]);
        assert_eq!(mdp.initial, vec![0]);
        let names: Vec<&str> = mdp.labels.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, vec!["init", "deadlock", "goal"]);
        assert!(mdp.labels[1].contains(1) && !mdp.labels[1].contains(0));
    }

    #[test]
    fn deadlocks_and_bad_sums_are_reported() {
        let mut b = MdpBuilder::new(vec![], false);
        b.begin_state();
        assert_eq!(b.end_state().unwrap(), Err(Deadlock { state: 0 }));
        b.transition(0, 0.5);
        assert_eq!(b.close_distribution(0).unwrap(), Err(BadSum { sum: 0.5 }));
        let mut b = MdpBuilder::new(vec!["a".into()], false);
        b.begin_state();
        assert_eq!(b.close_distribution(0).unwrap(), Err(BadSum { sum: 0.0 }));
    }
}
