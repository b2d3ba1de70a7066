//! Robust values of interval MDPs: the agent picks an action name to
//! maximise `P[G ¬bad]`, and nature picks, at every step, the worst
//! distribution within the transition intervals (and, as for exact
//! models, the worst of same-named choices).
//!
//! The Bellman operator `B` is the one of the [module docs](super) with
//! each choice's expectation replaced by nature's minimum over its
//! interval set, [`worst_expectation`] (the greedy fill: every successor
//! its `lo`, the rest of the mass to the successors in increasing order of
//! value, each up to its `hi`). Nature's minimum over a polytope is
//! attained at a vertex, so this is the Bellman operator of the finite
//! turn-based stochastic game in which nature picks one vertex of the
//! polytope of each choice, and the soundness and convergence arguments of
//! the exact game case carry over:
//!
//! * `hi` starts at 1 outside bad states and only decreases; `1 − hi` is
//!   value iteration from below for reaching bad in that game, which
//!   converges to the value.
//! * `lo` starts at 0 outside the winning region and only increases. It can
//!   stall on sets where the agent's optimal names and nature's vertices can
//!   both stay; [`Deflation`] raises it there to nature's best *leaving*
//!   vertex, the vertex version of the existing deflation (Kelmendi et
//!   al., CAV 2018): a choice has a staying vertex iff every successor
//!   with `lo > 0` is inside and the `hi` of the inside successors sum to
//!   at least 1, and the best leaving vertex of a choice is found exactly
//!   by [`worst_leaving_vertex`]. The soundness proof of
//!   `deflate`'s module docs goes through word for word with "choice"
//!   read as "vertex of a choice" (every option of a kept name is either a
//!   staying vertex, all of whose mass is inside, or an exit counted in
//!   `bestExit`).
//!
//! The qualitative winning region needs nothing new: every successor with
//! `hi > 0` is a transition of the model (the readers drop `hi = 0`), so
//! the support-based passes treat it as possible.
//!
//! Unlike the exact path, there is no graph pre-pass for value-0 states:
//! `hi` reaches them by iteration. And sweeps run on one thread, in
//! place (Gauss–Seidel, descending ids).

#![allow(clippy::needless_range_loop)]

use crate::model::interval::{worst_expectation, worst_leaving_vertex};
use crate::model::{Intervals, Mdp};

use super::super::groups::ActionGroups;
use super::super::product::{first_trans, Product};
use super::super::winning::Winning;
use super::super::{Progress, SynthError};
use super::deflate::{Tarjan, FIRST_TOLERANCE, NONE};
use super::{DeflationSchedule, QuantOptions};

/// Above this many successors, a staying choice's best leaving vertex is
/// bounded by nature's unconstrained minimum instead (sound: a smaller
/// exit value raises less; the `O(m³)` exact search is skipped).
const EXACT_EXIT_MAX_SUCCESSORS: usize = 64;

/// The model, intervals and product a robust iteration reads.
#[derive(Clone, Copy)]
pub(super) struct Robust<'a> {
    /// The interval MDP.
    pub mdp: &'a Mdp,
    /// Its bounds.
    pub iv: &'a Intervals,
    /// Choices by name.
    pub groups: &'a ActionGroups,
    /// The product.
    pub product: &'a Product,
}

impl Robust<'_> {
    /// The robust value of each group of expanded product state `p` under
    /// state values `x`, into `out`.
    pub(super) fn group_values(
        &self,
        p: usize,
        x: &[f64],
        out: &mut Vec<f64>,
        scratch: &mut Vec<(f64, f64, f64)>,
    ) {
        out.clear();
        let s = self.product.model_state[p];
        let first = first_trans(self.mdp, s);
        let row = self.product.row(self.mdp, p as u32);
        for g in self.groups.of_state(self.mdp, s) {
            let mut v = f64::INFINITY;
            for c in self.groups.choices(g) {
                scratch.clear();
                for t in self.mdp.transitions(c) {
                    let q = row[t - first] as usize;
                    scratch.push((x[q], self.iv.lo[t], self.iv.hi[t]));
                }
                v = v.min(worst_expectation(scratch));
            }
            out.push(v);
        }
    }
}

/// What the robust iteration returns to [`super::compute`].
pub(super) struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub sweeps: u64,
    pub deflations: u64,
}

/// Robust interval iteration (unbounded) or `H` robust backward steps.
pub(super) fn iterate(
    r: Robust<'_>,
    winning: &Winning,
    options: &QuantOptions,
    progress: &mut dyn Progress,
) -> Result<Bounds, SynthError> {
    let product = r.product;
    let n = product.num_states() as usize;
    let (mut lo, mut hi) = (vec![0.0f64; n], vec![0.0f64; n]);
    let (mut buf, mut scratch) = (Vec::new(), Vec::new());
    let mut sweeps = 0u64;
    let mut deflations = 0u64;
    if let Some(h) = options.horizon {
        progress.start("robust finite-horizon iteration", Some(h as u64));
        for p in 0..n {
            lo[p] = if product.bad[p] { 0.0 } else { 1.0 };
        }
        let mut next = lo.clone();
        for _ in 1..h {
            for p in 0..n {
                if product.bad[p] || winning.winning[p] {
                    continue;
                }
                r.group_values(p, &lo, &mut buf, &mut scratch);
                next[p] = buf.iter().copied().fold(0.0, f64::max);
            }
            std::mem::swap(&mut lo, &mut next);
            sweeps += 1;
            progress.update(sweeps);
        }
        hi.clone_from(&lo);
        progress.finish();
        return Ok(Bounds {
            lo,
            hi,
            sweeps,
            deflations,
        });
    }
    let mut maybe = Vec::new();
    for p in 0..n {
        if winning.winning[p] {
            (lo[p], hi[p]) = (1.0, 1.0);
        } else if !product.bad[p] {
            hi[p] = 1.0;
            maybe.push(p);
        }
    }
    maybe.reverse();
    progress.start("robust interval iteration", None);
    let mut deflation = Deflation::new(n);
    let mut schedule = DeflationSchedule::default();
    loop {
        let (mut gap, mut changed) = (0.0f64, false);
        for &p in &maybe {
            r.group_values(p, &lo, &mut buf, &mut scratch);
            let l = buf.iter().copied().fold(0.0, f64::max);
            r.group_values(p, &hi, &mut buf, &mut scratch);
            let h = buf.iter().copied().fold(0.0, f64::max);
            // Monotone by construction; the max/min guard against rounding.
            let (l, h) = (lo[p].max(l), hi[p].min(h));
            changed |= l != lo[p] || h != hi[p];
            (lo[p], hi[p]) = (l, h);
            gap = gap.max(h - l);
        }
        sweeps += 1;
        progress.update(sweeps);
        if gap <= options.precision {
            break;
        }
        let mut moved = changed;
        if !changed || schedule.due() {
            let raised = deflation.run(r, &maybe, &mut lo, &hi);
            deflations += raised as u64;
            schedule.done(raised);
            moved |= raised;
            if !moved && deflation.tolerance < 1.0 {
                deflation.tolerance = (deflation.tolerance * 1e3).min(1.0);
                moved = true;
            }
        }
        if !moved {
            return Err(SynthError::NotConverged(format!(
                "robust interval iteration reached a floating-point fixed point at gap {gap} \
                 (> precision {}) after {sweeps} sweeps",
                options.precision
            )));
        }
        if sweeps >= options.max_sweeps {
            return Err(SynthError::NotConverged(format!(
                "robust interval iteration did not reach precision {} in {} sweeps (gap {gap})",
                options.precision, sweeps
            )));
        }
    }
    progress.finish();
    Ok(Bounds {
        lo,
        hi,
        sweeps,
        deflations,
    })
}

/// End-component deflation for nature's vertices (see the module docs):
/// the kept names of the last pass and their components.
struct Deflation {
    tolerance: f64,
    kept: Vec<u32>,
    block: Vec<u32>,
    members: Vec<u32>,
    valid: bool,
    buf: Vec<f64>,
    scratch: Vec<(f64, f64, f64)>,
}

impl Deflation {
    fn new(n: usize) -> Self {
        Deflation {
            tolerance: FIRST_TOLERANCE,
            kept: vec![0; n],
            block: vec![NONE; n],
            members: Vec::new(),
            valid: false,
            buf: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// One pass: raises `lo` on every end component of the `hi`-optimal
    /// names and nature's staying vertices to its best leaving vertex.
    fn run(&mut self, r: Robust<'_>, maybe: &[usize], lo: &mut [f64], hi: &[f64]) -> bool {
        let mut masks_changed = !self.valid;
        for &p in maybe {
            r.group_values(p, hi, &mut self.buf, &mut self.scratch);
            let best = self.buf.iter().copied().fold(0.0, f64::max);
            let mut mask = 0u32;
            for (i, &v) in self.buf.iter().enumerate() {
                if v >= best - self.tolerance {
                    mask |= 1 << i;
                }
            }
            if self.kept[p] != mask {
                self.kept[p] = mask;
                masks_changed = true;
            }
        }
        if masks_changed {
            self.end_components(r, maybe);
            self.valid = true;
        }
        self.raise(r, lo)
    }

    /// Whether choice `c` in product state `p` has a vertex with all its
    /// mass in `p`'s block: every successor with `lo > 0` is inside, and
    /// the inside successors' `hi` sum to at least 1.
    fn stays(&self, r: Robust<'_>, p: usize, c: usize) -> bool {
        let s = r.product.model_state[p];
        let first = first_trans(r.mdp, s);
        let row = r.product.row(r.mdp, p as u32);
        let b = self.block[p];
        let mut inside_hi = 0.0;
        for t in r.mdp.transitions(c) {
            let q = row[t - first] as usize;
            if self.block[q] == b {
                inside_hi += r.iv.hi[t];
            } else if r.iv.lo[t] > 0.0 {
                return false;
            }
        }
        inside_hi >= 1.0
    }

    /// The maximal end components (into `block`): the refinement of
    /// `deflate`, with a choice's staying edges its inside successors.
    fn end_components(&mut self, r: Robust<'_>, maybe: &[usize]) {
        let n = self.block.len();
        self.block.fill(NONE);
        self.members.clear();
        for &p in maybe {
            if self.kept[p] != 0 {
                self.block[p] = 0;
                self.members.push(p as u32);
            }
        }
        let mut blocks = 1usize;
        let mut adj_range = vec![(0u32, 0u32); n];
        let mut adj: Vec<u32> = Vec::new();
        let mut scc = Tarjan::new(n);
        loop {
            adj.clear();
            let mut removed = false;
            for i in 0..self.members.len() {
                let p = self.members[i] as usize;
                let s = r.product.model_state[p];
                let first = first_trans(r.mdp, s);
                let row = r.product.row(r.mdp, p as u32);
                let start = adj.len();
                for (k, g) in r.groups.of_state(r.mdp, s).enumerate() {
                    if self.kept[p] & (1 << k) == 0 {
                        continue;
                    }
                    for c in r.groups.choices(g) {
                        if self.stays(r, p, c) {
                            let b = self.block[p];
                            adj.extend(
                                r.mdp
                                    .transitions(c)
                                    .map(|t| row[t - first])
                                    .filter(|&q| self.block[q as usize] == b),
                            );
                        }
                    }
                }
                adj_range[p] = (start as u32, adj.len() as u32);
                if adj.len() == start {
                    self.block[p] = NONE;
                    removed = true;
                }
            }
            self.members.retain(|&p| self.block[p as usize] != NONE);
            let comps = scc.run(&self.members, &adj_range, &adj, &self.block);
            let stable = !removed && comps == blocks;
            for &p in &self.members {
                self.block[p as usize] = scc.comp[p as usize];
            }
            blocks = comps;
            if stable || self.members.is_empty() {
                break;
            }
        }
    }

    /// Raises `lo` on every component to nature's best leaving vertex.
    fn raise(&mut self, r: Robust<'_>, lo: &mut [f64]) -> bool {
        let blocks = self
            .members
            .iter()
            .map(|&p| self.block[p as usize] as usize + 1)
            .max()
            .unwrap_or(0);
        let mut best = vec![f64::INFINITY; blocks];
        let mut sorted: Vec<(f64, f64, f64, bool)> = Vec::new();
        let mut outside: Vec<bool> = Vec::new();
        for &p in &self.members {
            let p = p as usize;
            let s = r.product.model_state[p];
            let first = first_trans(r.mdp, s);
            let row = r.product.row(r.mdp, p as u32);
            let b = self.block[p] as usize;
            for (i, g) in r.groups.of_state(r.mdp, s).enumerate() {
                if self.kept[p] & (1 << i) == 0 {
                    continue;
                }
                let cs = r.groups.choices(g);
                if !cs.clone().any(|c| self.stays(r, p, c)) {
                    continue;
                }
                for c in cs {
                    sorted.clear();
                    for t in r.mdp.transitions(c) {
                        let q = row[t - first] as usize;
                        sorted.push((lo[q], r.iv.lo[t], r.iv.hi[t], self.block[q] as usize != b));
                    }
                    sorted.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
                    self.scratch.clear();
                    self.scratch.extend(sorted.iter().map(|x| (x.0, x.1, x.2)));
                    let exit = if !self.stays(r, p, c) || sorted.len() > EXACT_EXIT_MAX_SUCCESSORS {
                        Some(worst_expectation(&mut self.scratch))
                    } else {
                        outside.clear();
                        outside.extend(sorted.iter().map(|x| x.3));
                        worst_leaving_vertex(&self.scratch, &outside)
                    };
                    if let Some(e) = exit {
                        best[b] = best[b].min(e);
                    }
                }
            }
        }
        let mut raised = false;
        for &p in &self.members {
            let p = p as usize;
            let e = best[self.block[p] as usize];
            if e.is_finite() && e > lo[p] {
                lo[p] = e.min(1.0);
                raised = true;
            }
        }
        raised
    }
}
