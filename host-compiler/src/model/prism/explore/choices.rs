//! Choice generation of the PRISM explorer, the general path: the enabled
//! commands of a state (unlabelled, and every combination of one enabled
//! command per module for a synchronised action), the successor
//! distribution of a choice (every combination of one update per command),
//! interval choices, and the hand-over to the
//! [`MdpBuilder`](crate::model::MdpBuilder). The fast path
//! of single commands with constant probabilities is in
//! [`super::single`].

use super::super::ast::ModelType;
use super::super::compile::{eval_error, CCommand, CUpdate, Program};
use super::super::expr::Packed;
use super::guards::GuardIndex;
use super::guards::Write;
use super::single::is_simple;
use super::store::{lookup, Interner};
use super::{state_string, Explorer};
use crate::model::distribution;
use crate::model::error::ModelError;
use crate::model::interval::{self, Choice};

/// At most this many choices per state, and successors per choice, before
/// they are enumerated. Synchronising commands multiply: six modules of ten
/// commands on one action make 10^6 choices in every state, which would
/// fill gigabytes before `--max-states` could trip.
pub const MAX_CHOICES_PER_STATE: u64 = 100_000;

impl<S: Interner> Explorer<'_, S> {
    /// The command groups of a *simple* program, in the order
    /// [`Self::state_choices`] visits them (each module's unlabelled
    /// commands, then each action), with their action numbers; `None` when
    /// the program is not simple.
    ///
    /// Simple: an MDP in which every choice is made of one command (no
    /// action is shared by two modules), every command has constant
    /// probabilities (see [`constant_probabilities`]) and every guard is
    /// made of atoms only, so that it cannot fail. Then
    /// [`Self::simple_state_choices`] may build each choice as soon as its
    /// guard holds: `state_choices` evaluates all guards of an action
    /// before building its choices, which differs only in which error
    /// comes first, and guards have no errors.
    pub(super) fn simple_groups(&self) -> Option<Vec<(u32, GuardIndex)>> {
        let prog = self.prog;
        if !is_simple(prog) {
            return None;
        }
        let mut groups = Vec::new();
        for m in 0..prog.modules.len() as u32 {
            groups.push((0, GuardIndex::unlabelled(prog, m, self.t.shortcuts)));
        }
        for (a, mods) in prog.sync.iter().enumerate() {
            groups.push((
                a as u32 + 1,
                GuardIndex::new(prog, &mods[0], self.t.shortcuts),
            ));
        }
        Some(groups)
    }

    /// [`Self::state_choices`] of a simple program (see
    /// [`Self::simple_groups`]): one choice per command whose guard holds,
    /// in the same order.
    pub(super) fn simple_state_choices(
        &mut self,
        groups: &[(u32, GuardIndex)],
    ) -> Result<(), ModelError> {
        let mut unused = 0;
        let flat = &self.t.flat;
        for (action, g) in groups {
            let mut enabled = g.enabled(&self.cur);
            while let Some(c) = enabled.next(flat, &self.cur) {
                let c = c.map_err(|e| self.eval_err(e))?;
                self.single_choice(*action, c, &mut unused)?;
            }
        }
        Ok(())
    }

    /// Generates all choices of the current state.
    pub(super) fn state_choices(&mut self) -> Result<(), ModelError> {
        let prog = self.prog;
        self.sc.dtmc.clear();
        let mut dtmc_choices = 0usize;
        let t = self.t;
        self.unlabelled_choices(&t.unlabelled, &mut dtmc_choices)?;
        self.sync_choices(&t.sync, &mut dtmc_choices)?;
        if prog.model_type == ModelType::Dtmc && dtmc_choices > 0 {
            // PRISM/Storm: a DTMC picks uniformly among enabled commands.
            let mut all = std::mem::take(&mut self.sc.dtmc);
            let w = 1.0 / dtmc_choices as f64;
            all.iter_mut().for_each(|t| t.1 *= w);
            merge_sorted(&mut all);
            let r = self.push_choice(0, &mut all);
            self.sc.dtmc = all;
            r?;
        }
        Ok(())
    }

    pub(super) fn unlabelled_choices(
        &mut self,
        index: &[GuardIndex],
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        let flat = &self.t.flat;
        for g in index {
            let mut enabled = g.enabled(&self.cur);
            while let Some(c) = enabled.next(flat, &self.cur) {
                let c = c.map_err(|e| self.eval_err(e))?;
                self.sc.selected.clear();
                self.sc.selected.push(c);
                self.choice(0, dtmc_choices)?;
            }
        }
        Ok(())
    }

    pub(super) fn sync_choices(
        &mut self,
        index: &[Vec<GuardIndex>],
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        for (a, mods) in index.iter().enumerate() {
            let mut all = true;
            for (k, g) in mods.iter().enumerate() {
                self.sc.enabled[k].clear();
                let mut enabled = g.enabled(&self.cur);
                while let Some(c) = enabled.next(&self.t.flat, &self.cur) {
                    let c = c.map_err(|e| self.eval_err(e))?;
                    self.sc.enabled[k].push(c);
                }
                if self.sc.enabled[k].is_empty() {
                    all = false;
                    break;
                }
            }
            if !all {
                continue;
            }
            let m = mods.len();
            if m == 1 {
                // One participating module: one choice per enabled command.
                for j in 0..self.sc.enabled[0].len() {
                    let c = self.sc.enabled[0][j];
                    self.sc.selected.clear();
                    self.sc.selected.push(c);
                    self.choice(a as u32 + 1, dtmc_choices)?;
                }
                continue;
            }
            // Every combination of one enabled command per module: refused
            // before it is enumerated when there are too many.
            let combinations = self.sc.enabled[..m]
                .iter()
                .fold(1u128, |n, e| n.saturating_mul(e.len() as u128));
            if combinations > MAX_CHOICES_PER_STATE as u128 {
                let name = self.prog.actions.get(a).map_or("?", String::as_str);
                return Err(
                    self.too_many_choices(format!("choices for action `{name}`"), combinations)
                );
            }
            let mut odo = std::mem::take(&mut self.sc.odo);
            odo.clear();
            odo.resize(m, 0);
            loop {
                self.sc.selected.clear();
                for (k, &j) in odo.iter().enumerate() {
                    self.sc.selected.push(self.sc.enabled[k][j]);
                }
                self.choice(a as u32 + 1, dtmc_choices)?;
                let mut k = m;
                let mut done = true;
                while k > 0 {
                    k -= 1;
                    odo[k] += 1;
                    if odo[k] < self.sc.enabled[k].len() {
                        done = false;
                        break;
                    }
                    odo[k] = 0;
                }
                if done {
                    break;
                }
            }
            self.sc.odo = odo;
        }
        Ok(())
    }

    /// Builds the distribution of the choice made of `self.sc.selected`
    /// (one command per participating module) and appends it.
    pub(super) fn choice(
        &mut self,
        action: u32,
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        if let [c] = self.sc.selected[..] {
            if self.t.const_probs[c as usize].is_some() {
                return self.single_choice(action, c, dtmc_choices);
            }
        }
        if let Some(&ic) = self
            .sc
            .selected
            .iter()
            .find(|&&c| self.t.interval_cmds[c as usize])
        {
            return self.interval_choice(action, ic);
        }
        if let Some(one) = self.certain_probability() {
            return self.certain_choice(action, one);
        }
        let prog = self.prog;
        let sc = &mut self.sc;
        sc.probs.clear();
        sc.update_writes.clear();
        sc.writes.clear();
        sc.cmd_updates.clear();
        for &c in &sc.selected {
            let cmd = &prog.commands[c as usize];
            sc.cmd_updates.push(sc.probs.len());
            let fixed = self.t.const_probs[c as usize].as_deref();
            let mut sum = 0.0;
            for (k, u) in cmd.updates.iter().enumerate() {
                let p = match fixed {
                    Some(ps) => ps[k].value(),
                    None => update_probability(prog, cmd, u, &self.cur)?,
                };
                sum += p;
                sc.probs.push(p);
                let start = sc.writes.len() as u32;
                if p > 0.0 {
                    for a in self.t.flat[c as usize].update(k) {
                        let x = a.value(prog, &self.cur)?;
                        sc.writes.push(Write {
                            word: a.word,
                            clear: a.mask << a.shift,
                            set: ((x - a.low) as u64) << a.shift,
                        });
                    }
                }
                sc.update_writes.push((start, sc.writes.len() as u32));
            }
            if fixed.is_none() && !distribution::sums_to_one(sum) {
                return Err(ModelError::BadProbability {
                    message: format!("the probabilities of this command sum to {sum}, not 1"),
                    state: state_string(prog, &self.cur),
                    src: prog.src.clone(),
                    span: cmd.span.source_span(),
                });
            }
        }
        sc.cmd_updates.push(sc.probs.len());

        // Every combination of one update per command.
        let m = sc.selected.len();
        // One command has as many successors as its text has updates; only
        // synchronised commands multiply, so only they are counted (off
        // the single-module hot path).
        if m > 1 {
            let combinations = sc.cmd_updates[..=m]
                .windows(2)
                .fold(1u128, |n, w| n.saturating_mul((w[1] - w[0]) as u128));
            if combinations > MAX_CHOICES_PER_STATE as u128 {
                return Err(self.too_many_choices("successors in one choice".into(), combinations));
            }
        }
        let sc = &mut self.sc;
        sc.odo.clear();
        sc.odo.extend_from_slice(&sc.cmd_updates[..m]);
        let mut trans = std::mem::take(&mut sc.trans);
        trans.clear();
        // The successors first (into `succ_states`, their probabilities into
        // `trans`), then a touch of each one's index slot, then the lookups
        // in the same order: the slots' cache misses overlap instead of
        // following one another. Nothing here fails before the lookups, so
        // the first error is the same as with one lookup per successor.
        let w = self.prog.words;
        sc.succ_states.clear();
        loop {
            let mut p = 1.0;
            for &u in &sc.odo {
                p *= sc.probs[u];
            }
            if p > 0.0 {
                let at = sc.succ_states.len();
                sc.succ_states.extend_from_slice(&self.cur);
                let next = &mut sc.succ_states[at..at + w];
                for &u in &sc.odo {
                    let (a, b) = sc.update_writes[u];
                    for wr in &sc.writes[a as usize..b as usize] {
                        let x = &mut next[wr.word as usize];
                        *x = (*x & !wr.clear) | wr.set;
                    }
                }
                trans.push((0, p));
            }
            let mut k = m;
            let mut done = true;
            while k > 0 {
                k -= 1;
                sc.odo[k] += 1;
                if sc.odo[k] < sc.cmd_updates[k + 1] {
                    done = false;
                    break;
                }
                sc.odo[k] = sc.cmd_updates[k];
            }
            if done {
                break;
            }
        }
        let succ = &self.sc.succ_states;
        // A dense index has no miss worth hiding here (neighbours are near,
        // and the slots are not computed on this path); the slot argument
        // is unused by hashed indices.
        if !self.store.is_dense() {
            for s in succ.chunks_exact(w) {
                self.store.touch_slot(0, s);
            }
        }
        for (k, t) in trans.iter_mut().enumerate() {
            let s = &succ[k * w..k * w + w];
            let Ok(i) = lookup(&mut self.store, &mut self.recent, s, self.limit) else {
                self.sc.trans = trans;
                return Err(self.too_many());
            };
            t.0 = i;
        }
        let result = self.finish_choice(action, &mut trans, dtmc_choices);
        self.sc.trans = trans;
        result
    }

    /// [`Self::choice`] for a choice with the interval command `ic` among
    /// `self.sc.selected`: one interval choice of the model, whose bounds go
    /// to `self.patches`.
    ///
    /// Which products are representable. Alone, the interval command's
    /// set of distributions `{p : lo ≤ p ≤ hi, Σ p = 1}` over its updates
    /// is an interval choice; updates reaching the same state are merged
    /// by adding their bounds, which is exact (any mass in the summed
    /// bounds splits back into the updates' own bounds). Synchronised with
    /// commands of exact probabilities `q` (over their joint updates
    /// `j`), the choice's set is `{p ⊗ q}`. When `q` is a point mass
    /// (every other command has one update of positive probability), the
    /// set is `p` itself moved to the joint successors: exact. Otherwise
    /// the box `lo_i q_j ≤ P_ij ≤ hi_i q_j` that intervals could express is
    /// strictly larger (with `lo = 0`, `hi = 1` and `q = (½, ½)` it holds
    /// `P_11 = P_22 = ½`, which is no product), so the model is refused
    /// rather than silently made more pessimistic; two interval commands
    /// in one product are refused for the same reason.
    pub(super) fn interval_choice(&mut self, action: u32, ic: u32) -> Result<(), ModelError> {
        let prog = self.prog;
        let cannot = |c: u32, message: String| ModelError::Invalid {
            message: format!("cannot represent this synchronisation as an interval MDP: {message}"),
            src: prog.src.clone(),
            span: prog.commands[c as usize].span.source_span(),
        };
        let selected = std::mem::take(&mut self.sc.selected);
        let result = (|| {
            // The single update of positive probability of each exact command.
            let mut fixed: Vec<(u32, usize)> = Vec::with_capacity(selected.len());
            for &c in &selected {
                if c == ic {
                    continue;
                }
                if self.t.interval_cmds[c as usize] {
                    return Err(cannot(
                        c,
                        "two synchronising commands have interval probabilities, and the \
                         product of two interval distributions is not an interval distribution"
                            .into(),
                    ));
                }
                let cmd = &prog.commands[c as usize];
                let mut sum = 0.0;
                let mut positive = Vec::new();
                for (k, u) in cmd.updates.iter().enumerate() {
                    let p = update_probability(prog, cmd, u, &self.cur)?;
                    sum += p;
                    if p > 0.0 {
                        positive.push(k);
                    }
                }
                if !distribution::sums_to_one(sum) {
                    return Err(ModelError::BadProbability {
                        message: format!("the probabilities of this command sum to {sum}, not 1"),
                        state: state_string(prog, &self.cur),
                        src: prog.src.clone(),
                        span: cmd.span.source_span(),
                    });
                }
                match positive[..] {
                    [k] => fixed.push((c, k)),
                    _ => {
                        return Err(cannot(
                            c,
                            format!(
                                "in state {} this command has {} updates of positive probability \
                                 and synchronises with a command with interval probabilities; \
                                 the product of its distribution with an interval distribution \
                                 is not an interval distribution",
                                state_string(prog, &self.cur),
                                positive.len()
                            ),
                        ))
                    }
                }
            }
            let cmd = &prog.commands[ic as usize];
            let mut t: Vec<(u32, f64, f64)> = Vec::with_capacity(cmd.updates.len());
            for (k, u) in cmd.updates.iter().enumerate() {
                let view = Packed(&self.cur);
                let eval = |e: &super::super::expr::DExpr| {
                    e.eval(&view)
                        .map_err(|e| eval_error(&prog.src, e, state_string(prog, &self.cur)))
                };
                let lo = eval(&u.prob)?;
                let hi = match &u.upper {
                    Some(h) => eval(h)?,
                    None => lo,
                };
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 1.0) {
                    return Err(ModelError::BadProbability {
                        message: format!(
                            "update {} of this command has the interval [{lo}, {hi}], not within \
                             0 ≤ lo ≤ hi ≤ 1",
                            k + 1
                        ),
                        state: state_string(prog, &self.cur),
                        src: prog.src.clone(),
                        span: cmd.span.source_span(),
                    });
                }
                if hi == 0.0 {
                    continue;
                }
                self.next.copy_from_slice(&self.cur);
                for &(c, ku) in fixed.iter().chain(std::iter::once(&(ic, k))) {
                    for a in self.t.flat[c as usize].update(ku) {
                        let x = a.value(prog, &self.cur)?;
                        let w = &mut self.next[a.word as usize];
                        *w = (*w & !(a.mask << a.shift)) | (((x - a.low) as u64) << a.shift);
                    }
                }
                let Ok(succ) = lookup(&mut self.store, &mut self.recent, &self.next, self.limit)
                else {
                    return Err(self.too_many());
                };
                t.push((succ, lo, hi));
            }
            let checked =
                interval::check_choice(t).map_err(|message| ModelError::BadProbability {
                    message,
                    state: state_string(prog, &self.cur),
                    src: prog.src.clone(),
                    span: cmd.span.source_span(),
                })?;
            match checked {
                Choice::Exact(mut trans) => self.push_choice(action, &mut trans),
                Choice::Interval(t) => self.b.interval_choice(action, Choice::Interval(t)),
            }
        })();
        self.sc.selected = selected;
        result
    }

    /// Hands the successors of a finished choice on: merged into the
    /// state's single choice (DTMC) or sorted, merged and appended (MDP).
    pub(super) fn finish_choice(
        &mut self,
        action: u32,
        trans: &mut Vec<(u32, f64)>,
        dtmc_choices: &mut usize,
    ) -> Result<(), ModelError> {
        if self.prog.model_type == ModelType::Dtmc {
            *dtmc_choices += 1;
            self.sc.dtmc.extend_from_slice(trans);
            Ok(())
        } else {
            merge_sorted(trans);
            self.push_choice(action, trans)
        }
    }

    /// Appends a choice with its (sorted, merged) successors, rescaled to
    /// sum to 1 ([`distribution::renormalise`]; each command's sum was
    /// checked, a product of commands or a merge may still round above 1).
    pub(super) fn push_choice(
        &mut self,
        action: u32,
        trans: &mut [(u32, f64)],
    ) -> Result<(), ModelError> {
        distribution::renormalise(trans);
        self.b.push_choice(action, trans)
    }
}

/// Choices up to this many successors are sorted by insertion.
pub(super) const SMALL_CHOICE: usize = 8;

/// Sorts a few `(successor, payload)` pairs by successor (stable, so
/// duplicates keep their order and their probabilities are summed in the
/// same order on every path; the payload is a probability or an update
/// number).
#[inline]
pub(super) fn insertion_sort<T: Copy>(t: &mut [(u32, T)]) {
    for i in 1..t.len() {
        let x = t[i];
        let mut j = i;
        while j > 0 && t[j - 1].0 > x.0 {
            t[j] = t[j - 1];
            j -= 1;
        }
        t[j] = x;
    }
}

/// Sorts successors by state and sums the probabilities of duplicates.
pub(super) fn merge_sorted(t: &mut Vec<(u32, f64)>) {
    if t.len() <= 1 {
        return;
    }
    if t.len() <= SMALL_CHOICE {
        insertion_sort(t);
    } else {
        t.sort_unstable_by_key(|x| x.0);
    }
    let mut w = 0;
    for r in 1..t.len() {
        if t[r].0 == t[w].0 {
            t[w].1 += t[r].1;
        } else {
            w += 1;
            t[w] = t[r];
        }
    }
    t.truncate(w + 1);
}

/// The probability of update `u` of `cmd` in the state `cur`, evaluated
/// and checked to be non-negative and finite (the sum is checked by the
/// caller, over the whole command).
fn update_probability(
    prog: &Program,
    cmd: &CCommand,
    u: &CUpdate,
    cur: &[u64],
) -> Result<f64, ModelError> {
    let p = u
        .prob
        .eval(&Packed(cur))
        .map_err(|e| eval_error(&prog.src, e, state_string(prog, cur)))?;
    if !(p >= 0.0 && p.is_finite()) {
        return Err(ModelError::BadProbability {
            message: format!("an update of this command has probability {p}"),
            state: state_string(prog, cur),
            src: prog.src.clone(),
            span: cmd.span.source_span(),
        });
    }
    Ok(p)
}
