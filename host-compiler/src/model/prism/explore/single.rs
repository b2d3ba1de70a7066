//! The explorer's fast path: choices of one command whose update
//! probabilities are constants, the common case of single-module models
//! (successors written directly, one-word states in stack arrays, sorted
//! in place and appended to the [`MdpBuilder`] with interned
//! probabilities), and the test for *simple* programs whose every choice
//! takes it.

use super::super::ast::ModelType;
use super::super::compile::Program;
use super::super::kernel::Guard;
use super::choices::{insertion_sort, SMALL_CHOICE};
use super::store::{copy_words, intern_successor, lookup, push_words, Interner};
use super::Explorer;
use crate::model::builder::MdpBuilder;
use crate::model::distribution;
use crate::model::error::ModelError;
use crate::model::probs::Interned;

impl<S: Interner> Explorer<'_, S> {
    /// [`Self::choice`] for a choice of one command whose probabilities are
    /// constants (see [`constant_probabilities`]), the common case of
    /// single-module models: each update writes its successor directly, with
    /// no write lists and no odometer over commands. Errors come out in the
    /// same order as in the general path: every update's assignments are
    /// evaluated and checked before any successor is looked up.
    pub(super) fn single_choice(
        &mut self,
        action: u32,
        c: u32,
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        let prog = self.prog;
        let Some(probs) = self.t.const_probs[c as usize].as_deref() else {
            return Ok(());
        };
        let small = prog.model_type == ModelType::Mdp && probs.len() <= SMALL_CHOICE;
        if small && prog.words == 1 && self.one_word {
            return self.single_choice_word(action, c);
        }
        let flat = &self.t.flat[c as usize];
        let cur = &self.cur[..];
        let succ = &mut self.sc.succ_states;
        let slots = &mut self.sc.succ_slots;
        succ.clear();
        slots.clear();
        let mut trans = std::mem::take(&mut self.sc.trans);
        trans.clear();
        for (u, h) in probs.iter().enumerate() {
            let p = h.value();
            if p <= 0.0 {
                continue;
            }
            let at = succ.len();
            push_words(succ, cur);
            let next = &mut succ[at..];
            // The successor's dense slot: each written field changes it by
            // (new - old) * stride. Wrapping arithmetic, because the terms
            // may be negative; the sum is the exact slot of `next`, which is
            // in range (every field was checked against its bounds).
            let mut slot = self.cur_slot;
            for a in flat.update(u) {
                let x = match a.value(prog, cur) {
                    Ok(x) => x,
                    Err(e) => {
                        self.sc.trans = trans;
                        return Err(e);
                    }
                };
                let field = (x - a.low) as u64;
                let word = &mut next[a.word as usize];
                let old = (*word >> a.shift) & a.mask;
                *word = (*word & !(a.mask << a.shift)) | (field << a.shift);
                slot = slot
                    .wrapping_add((field as usize).wrapping_mul(a.stride))
                    .wrapping_sub((old as usize).wrapping_mul(a.stride));
            }
            slots.push(slot);
            // The update's number, for `push_small_choice` (which reads it
            // back as a `usize`).
            trans.push((u as u32, p));
        }
        let w = prog.words;
        for (k, &slot) in self.sc.succ_slots.iter().enumerate() {
            self.store
                .touch_slot(slot, &self.sc.succ_states[k * w..k * w + w]);
        }
        let (store, recent, limit) = (&mut self.store, &mut self.recent, self.limit);
        let (succ_states, slots) = (&self.sc.succ_states, &self.sc.succ_slots);
        // Successor `k` of the scratch lists, interned.
        let mut intern = |k: usize| {
            let s = &succ_states[k * w..k * w + w];
            intern_successor(store, recent, slots[k], s, limit)
        };
        if small {
            let mut order = [(0u32, 0usize); SMALL_CHOICE];
            let mut full = false;
            for (k, o) in order[..trans.len()].iter_mut().enumerate() {
                let Ok(i) = intern(k) else {
                    full = true;
                    break;
                };
                *o = (i, trans[k].0 as usize);
            }
            let n = trans.len();
            self.sc.trans = trans;
            if full {
                return Err(self.too_many());
            }
            return push_small_choice(&mut self.b, action, &mut order[..n], probs);
        }
        let mut full = false;
        for (k, t) in trans.iter_mut().enumerate() {
            let Ok(i) = intern(k) else {
                full = true;
                break;
            };
            *t = (i, t.1);
        }
        if full {
            self.sc.trans = trans;
            return Err(self.too_many());
        }
        let result = self.finish_choice(action, &mut trans, dtmc_choices);
        self.sc.trans = trans;
        result
    }

    /// [`Self::single_choice`] for one-word states, an MDP and at most
    /// [`SMALL_CHOICE`] updates, the bulk of the work on grid-like models:
    /// the successors, their dense slots and update numbers stay in stack
    /// arrays, so no scratch vector is written. The same errors in the same
    /// order: all assignments first, then the lookups in update order.
    pub(super) fn single_choice_word(&mut self, action: u32, c: u32) -> Result<(), ModelError> {
        let prog = self.prog;
        let Some(probs) = self.t.const_probs[c as usize].as_deref() else {
            return Ok(());
        };
        let flat = &self.t.flat[c as usize];
        let cur = &self.cur[..];
        let mut next = [0u64; SMALL_CHOICE];
        let mut slots = [0usize; SMALL_CHOICE];
        let mut updates = [0usize; SMALL_CHOICE];
        let mut n = 0;
        // `probs.len() <= SMALL_CHOICE` (checked by the caller), so `n`
        // stays in range.
        for (u, h) in probs.iter().enumerate() {
            let p = h.value();
            if p <= 0.0 {
                continue;
            }
            let mut word = cur[0];
            let mut slot = self.cur_slot;
            for a in flat.update(u) {
                let x = a.value(prog, cur)?;
                // As in `single_choice`; one word, so `a.word == 0`.
                let field = (x - a.low) as u64;
                let old = (word >> a.shift) & a.mask;
                word = (word & !(a.mask << a.shift)) | (field << a.shift);
                slot = slot
                    .wrapping_add((field as usize).wrapping_mul(a.stride))
                    .wrapping_sub((old as usize).wrapping_mul(a.stride));
            }
            next[n] = word;
            slots[n] = slot;
            updates[n] = u;
            n += 1;
        }
        for k in 0..n {
            self.store
                .touch_slot(slots[k], std::slice::from_ref(&next[k]));
        }
        let mut order = [(0u32, 0usize); SMALL_CHOICE];
        for k in 0..n {
            let s = std::slice::from_ref(&next[k]);
            let i = intern_successor(&mut self.store, &mut self.recent, slots[k], s, self.limit);
            let Ok(i) = i else {
                return Err(self.too_many());
            };
            order[k] = (i, updates[k]);
        }
        push_small_choice(&mut self.b, action, &mut order[..n], probs)
    }
}

impl<S: Interner> Explorer<'_, S> {
    /// The interned probability 1 of the choice made of
    /// `self.sc.selected` when [`Self::certain_choice`] may build it: an
    /// MDP, shortcuts on, and every selected command (at least one) with one
    /// update of constant probability; `None` otherwise.
    pub(super) fn certain_probability(&self) -> Option<Interned> {
        if !self.t.shortcuts || self.prog.model_type != ModelType::Mdp {
            return None;
        }
        let single = |c: &u32| match self.t.const_probs[*c as usize].as_deref() {
            Some(&[p]) => Some(p),
            _ => None,
        };
        let (first, rest) = self.sc.selected.split_first()?;
        let one = single(first)?;
        rest.iter().all(|c| single(c).is_some()).then_some(one)
    }

    /// [`Self::choice`] of an MDP for synchronised commands that each have
    /// one update of constant probability (1, after the rescaling of
    /// [`constant_probabilities`]): one successor of probability 1, written
    /// directly. The general path would compute the same: the product of
    /// the probabilities is 1, its odometer has one position, and its
    /// errors are those of the assignments, evaluated here in the same
    /// order (command by command, each in source order, all from the
    /// current state) before the one lookup. `one` is the interned 1 (see
    /// [`Self::certain_probability`]).
    pub(super) fn certain_choice(&mut self, action: u32, one: Interned) -> Result<(), ModelError> {
        debug_assert_eq!(one.value(), 1.0);
        let prog = self.prog;
        copy_words(&mut self.next, &self.cur);
        for &c in &self.sc.selected {
            for a in self.t.flat[c as usize].update(0) {
                let x = a.value(prog, &self.cur)?;
                let w = &mut self.next[a.word as usize];
                *w = (*w & !(a.mask << a.shift)) | (((x - a.low) as u64) << a.shift);
            }
        }
        let Ok(t) = lookup(&mut self.store, &mut self.recent, &self.next, self.limit) else {
            return Err(self.too_many());
        };
        self.b.transition_interned(t, one);
        self.b.close_choice(action)
    }
}

/// Whether `prog` is simple (see [`Explorer::simple_groups`]).
pub(super) fn is_simple(prog: &Program) -> bool {
    let fits = |c: &u32| {
        let cmd = &prog.commands[*c as usize];
        constant_probabilities(cmd).is_some() && Guard::new(&cmd.guard).cannot_fail()
    };
    prog.model_type == ModelType::Mdp
        && prog.sync.iter().all(|mods| mods.len() == 1)
        && prog.unlabelled.iter().all(fits)
        && prog.sync.iter().flatten().flatten().all(fits)
}

/// The update probabilities of `cmd` when they are all constants that
/// [`Explorer::choice`] would accept in every state (so it may skip both
/// their evaluation and their checks); `None` otherwise.
pub(super) fn constant_probabilities(cmd: &super::super::compile::CCommand) -> Option<Box<[f64]>> {
    use super::super::expr::DExpr;
    // Interval commands take `Explorer::interval_choice`, which checks
    // their bounds per state.
    if cmd.updates.iter().any(|u| u.upper.is_some()) {
        return None;
    }
    let ps: Vec<f64> = cmd
        .updates
        .iter()
        .map(|u| match u.prob {
            DExpr::Const(p) if p >= 0.0 && p.is_finite() => Some(p),
            _ => None,
        })
        .collect::<Option<_>>()?;
    // The same summation order as `choice`, so the check is identical.
    let sum: f64 = ps.iter().fold(0.0, |a, &p| a + p);
    if !distribution::sums_to_one(sum) {
        return None;
    }
    // Rescaled once here, so that the choices of this command usually sum
    // to exactly 1 and need no rescaling of their own (`push_choice`).
    let mut ps: Vec<(usize, f64)> = ps.into_iter().enumerate().collect();
    distribution::renormalise(&mut ps);
    Some(ps.into_iter().map(|x| x.1).collect())
}

/// Appends an MDP choice of at most [`SMALL_CHOICE`] successors given as
/// `(successor, update number)` pairs, with the result of
/// `Explorer::finish_choice` on the same successors: sorted stably by
/// successor, duplicates summed in that order, the same size checks. A
/// successor reached by one update appends the update's interned
/// probability (`probs[u]`) without hashing it; a sum is interned.
pub(super) fn push_small_choice(
    b: &mut MdpBuilder,
    action: u32,
    order: &mut [(u32, usize)],
    probs: &[Interned],
) -> Result<(), ModelError> {
    insertion_sort(order);
    let n = order.len();
    let mut sum = 0.0;
    let mut r = 0;
    while r < n {
        let (s, u) = order[r];
        let mut end = r + 1;
        if end < n && order[end].0 == s {
            let mut p = probs[u].value();
            while end < n && order[end].0 == s {
                p += probs[order[end].1].value();
                end += 1;
            }
            sum += p;
            b.transition(s, p);
        } else {
            sum += probs[u].value();
            b.transition_interned(s, probs[u]);
        }
        r = end;
    }
    // The rare case: the command's rescaled constants still sum to a
    // little off 1, or a merge rounded (as `Explorer::push_choice` does).
    if sum != 1.0 {
        b.renormalise_pending();
    }
    b.close_choice(action)
}
