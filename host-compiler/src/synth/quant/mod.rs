//! Probabilistic shields: per product state and action name, the maximal
//! probability of staying safe after taking that action.
//!
//! With the name semantics of the [module docs](super), the value of name
//! `a` in product state `p` is `min_{c ∈ a} Σ_t P(t) · x(succ t)` and the
//! state value is `x(p) = max_a value(p, a)`, with `x = 1` on the winning
//! region and `x = 0` on bad states. With one choice per name this is
//! `Pmax[G ¬bad]` of the product MDP after the action.
//!
//! # Soundness
//!
//! * **Unbounded** (`G ¬bad`): interval iteration. `lo` starts at 0 and `hi`
//!   at 1 outside the winning region `W`; both are updated in place
//!   (Gauss–Seidel, which keeps them monotone). Every update applies the
//!   Bellman operator `B` (monotone, with the value `x` as a fixed point),
//!   so `lo ≤ x ≤ hi` holds throughout. States of value 0 are found exactly
//!   by a graph pass first (submodule `zero`).
//!   `hi` converges to `x` because `1 − hi` is value iteration from below
//!   for *reach bad*, which converges to its value in MDPs and in
//!   stochastic games alike. Iteration stops when `hi − lo ≤ precision` on
//!   every state.
//! * **One choice per name** (an MDP): `lo` converges to the least fixed
//!   point of `B`, which is `x` because every bottom component of a play
//!   that never reaches bad lies in `W` (a safe end component is
//!   almost-surely winning, hence in `W`).
//! * **Same-named choices** (a turn-based stochastic game: the name chooser
//!   maximises safety, the resolver of same-named choices reaches for bad):
//!   a set of states that both can stay in gives `lo` spurious fixed points
//!   below `x`. Between sweeps, the submodule `deflate` raises `lo` on the maximal end
//!   components of the `hi`-optimal names to the best value the resolver
//!   can get by leaving them (bounded value iteration for stochastic games,
//!   Kelmendi et al., CAV 2018). That raise is sound for any set of states
//!   and names (proof there), and with the optimal names it makes
//!   `lo` converge (their theorem). A pass runs every few sweeps and
//!   whenever a sweep moves nothing; if a pass moves nothing either, the
//!   tolerance for "optimal" is widened, and only when that cannot help
//!   (or after `max_sweeps`) does the iteration report an error, a safety
//!   net for floating-point fixed points that exact sums would not have.
//! * **Finite horizon** `G≤H ¬bad`: `H` exact backward steps.
//! * Floating-point rounding: every computed lower bound is lowered and every
//!   upper bound raised by [`ROUNDING_MARGIN`]; values known exactly by the
//!   graph analysis (1 for an allowed action of a winning state, 0 for bad
//!   states) are stored exactly.
//!
//! # Thresholds
//!
//! * [`Threshold::Absolute`] `ε`: allow `a` iff `lo(p, a) ≥ 1 − ε`.
//! * [`Threshold::Relative`] `δ` (Jansen et al.): allow `a` iff
//!   `lo(p, a) ≥ δ · max_b hi(p, b)`, and always the actions with the best
//!   lower bound (so a relative shield never leaves a state without action).
//!
//! Both decisions use the lower bound of the action and the upper bound of
//! the comparison value, so an imprecise solution can only block more.
//!
//! # Interval MDPs
//!
//! A model with probability intervals ([`Mdp::intervals`]) is solved by
//! the submodule `robust`: nature picks the worst distribution within the
//! intervals at every step, with its own interval iteration and
//! deflation; the per-group values, rounding margins, quantisation and
//! thresholds below are shared. Exact models never enter it.

// Loops run over product-state ids that index several parallel arrays.
#![allow(clippy::needless_range_loop)]
mod deflate;
mod robust;
mod sweep;
mod zero;

use sweep::*;

use crate::model::{Mdp, ProbView};

use super::groups::ActionGroups;
use super::product::{first_trans, Product};
use super::winning::Winning;
use super::{Progress, SynthError};

/// Subtracted from computed lower bounds (added to upper bounds) to absorb
/// floating-point rounding of the sums.
pub const ROUNDING_MARGIN: f64 = 1e-12;

/// How the probabilistic shield turns values into allowed sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// Compute the values only (for `solve --quantitative` and the run-time
    /// section); the allowed sets stay the qualitative ones.
    None,
    /// Allow the actions whose value is at least `1 − ε`.
    Absolute(f64),
    /// Allow the actions whose value is at least `δ ×` the best action's.
    Relative(f64),
}

/// Settings of the probabilistic computation.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantOptions {
    /// Threshold for the allowed sets.
    pub threshold: Threshold,
    /// `Some(H)` for `Pmax[G≤H ¬bad]`, `None` for `G ¬bad`.
    pub horizon: Option<u32>,
    /// Absolute precision `hi − lo` at which interval iteration stops.
    pub precision: f64,
    /// Give up (with an error) after this many sweeps.
    pub max_sweeps: u64,
    /// Most work units of a finite-horizon iteration (steps times the states
    /// a step updates and their transitions) before it gives up
    /// with [`SynthError::HorizonBudget`]; see [`DEFAULT_MAX_HORIZON_WORK`].
    pub max_horizon_work: u64,
}

/// The default of [`QuantOptions::max_horizon_work`]: 2·10^9 work units
/// (one per state a step updates and one per transition of it, ten per
/// step), about 14 s at the 1.4–1.5·10^8 units per second measured on the
/// project's machine; the rates
/// measured on the project's machine are in `docs/reliability.md`.
pub const DEFAULT_MAX_HORIZON_WORK: u64 = 2_000_000_000;

impl Default for QuantOptions {
    fn default() -> Self {
        QuantOptions {
            threshold: Threshold::None,
            horizon: None,
            precision: 1e-6,
            max_sweeps: 1_000_000,
            max_horizon_work: DEFAULT_MAX_HORIZON_WORK,
        }
    }
}

/// Values per product group (product state × action name of its model
/// state, indexed like [`Winning`]'s groups: `group_start[p] + i` for the
/// `i`-th group of `p`'s model state).
#[derive(Debug, Clone, Default)]
pub struct QuantResult {
    /// Group ranges per product state (`num_states + 1` entries).
    pub group_start: Vec<u32>,
    /// Lower bound of each group's value.
    pub lo: Vec<f64>,
    /// Upper bound of each group's value.
    pub hi: Vec<f64>,
    /// Lower bound of each product state's value.
    pub state_lo: Vec<f64>,
    /// Upper bound of each product state's value.
    pub state_hi: Vec<f64>,
    /// Thresholded allowed masks, when a threshold was set.
    pub masks: Option<Vec<u32>>,
    /// The horizon (`None`: unbounded).
    pub horizon: Option<u32>,
    /// Sweeps (unbounded) or steps (finite horizon) performed.
    pub sweeps: u64,
    /// End-component deflations that raised a lower bound (only with
    /// same-named choices; see the module docs).
    pub deflations: u64,
    /// Sweeps whose two blocks ran on two threads (the rest ran on the
    /// calling thread; the values are the same either way).
    pub parallel_sweeps: u64,
    /// The largest `hi − lo` over all states at the end.
    pub max_gap: f64,
}

impl QuantResult {
    /// The value bounds of action `a` in product state `p`, `None` when `p`'s
    /// model state has no choice named `a` (or `p` is bad).
    pub fn action_value(
        &self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        p: u32,
        a: u32,
    ) -> Option<(f64, f64)> {
        let s = product.model_state[p as usize];
        let base = self.group_start[p as usize] as usize;
        let len = self.group_start[p as usize + 1] as usize - base;
        let gs = groups.of_state(mdp, s);
        gs.take(len)
            .enumerate()
            .find(|&(_, g)| groups.action(mdp, g) == a)
            .map(|(i, _)| (self.lo[base + i], self.hi[base + i]))
    }

    /// `floor(lo · 65535)` of action `a` in product state `p` (0 when the
    /// action is not available): the table's conservative quantised value.
    pub fn quantised(
        &self,
        mdp: &Mdp,
        groups: &ActionGroups,
        product: &Product,
        p: u32,
        a: u32,
    ) -> u16 {
        self.action_value(mdp, groups, product, p, a)
            .map_or(0, |(lo, _)| quantise_down(lo))
    }
}

/// `floor(v · 65535)`, clamped to `0..=65535`.
pub fn quantise_down(v: f64) -> u16 {
    (v.clamp(0.0, 1.0) * 65535.0).floor() as u16
}

/// The value of each group of expanded product state `p` under state values
/// `x`, written to `out` (one entry per group).
fn group_values(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    p: usize,
    x: &[f64],
    out: &mut Vec<f64>,
) {
    group_values_by(mdp, groups, product, p, |q| x[q], out);
}

/// [`group_values`] with the state values read through `x`.
#[inline]
fn group_values_by(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    p: usize,
    x: impl Fn(usize) -> f64,
    out: &mut Vec<f64>,
) {
    // The storage of the probabilities is resolved once per state, not per
    // transition: one copy of the loop per representation.
    match mdp.prob.view() {
        ProbView::Table { values, index } => group_values_with(
            mdp,
            groups,
            product,
            p,
            |t| values[index[t] as usize],
            x,
            out,
        ),
        ProbView::Raw(v) => group_values_with(mdp, groups, product, p, |t| v[t], x, out),
    }
}

/// [`group_values_by`] with the probability of transition `t` read
/// through `prob`.
#[inline(always)]
fn group_values_with(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    p: usize,
    prob: impl Fn(usize) -> f64,
    x: impl Fn(usize) -> f64,
    out: &mut Vec<f64>,
) {
    out.clear();
    let s = product.model_state[p];
    let first = first_trans(mdp, s);
    let row = product.row(mdp, p as u32);
    for g in groups.of_state(mdp, s) {
        let mut v = f64::INFINITY;
        for c in groups.choices(g) {
            let mut sum = 0.0;
            for t in mdp.transitions(c) {
                sum += prob(t) * x(row[t - first] as usize);
            }
            v = v.min(sum);
        }
        out.push(v);
    }
}

/// When to deflate end components between sweeps (games only): after the
/// first [`DEFLATE_EVERY`] sweeps, again after the next sweep while passes
/// raise bounds (raised components often feed each other's exits, and
/// only deflation moves their lower bounds), backing off from
/// [`DEFLATE_EVERY`] up to [`DEFLATE_EVERY_MAX`] sweeps while they do not,
/// and always when a sweep moved nothing. A pass costs about one sweep
/// once the components are known. (On random games of 20–220 states, one
/// pass per sweep while productive instead of one per 8 halved the total
/// sweeps and cut the slowest case from 14,947 sweeps to 2,550.)
#[derive(Debug)]
struct DeflationSchedule {
    interval: u64,
    since: u64,
}

/// The first deflation interval and the shortest back-off, in sweeps.
const DEFLATE_EVERY: u64 = 8;
/// The longest deflation interval, in sweeps.
const DEFLATE_EVERY_MAX: u64 = 256;

impl Default for DeflationSchedule {
    fn default() -> Self {
        DeflationSchedule {
            interval: DEFLATE_EVERY,
            since: 0,
        }
    }
}

impl DeflationSchedule {
    /// Counts a sweep; whether a periodic pass is due.
    fn due(&mut self) -> bool {
        self.since += 1;
        self.since >= self.interval
    }

    /// A pass ran; `raised`: whether it moved a bound.
    fn done(&mut self, raised: bool) {
        self.since = 0;
        self.interval = if raised {
            1
        } else {
            (self.interval * 2).clamp(DEFLATE_EVERY, DEFLATE_EVERY_MAX)
        };
    }
}

/// Computes the values and, with a threshold, the allowed masks.
pub fn compute(
    mdp: &Mdp,
    groups: &ActionGroups,
    product: &Product,
    winning: &Winning,
    options: &QuantOptions,
    progress: &mut dyn Progress,
) -> Result<QuantResult, SynthError> {
    if !(options.precision > 0.0 && options.precision < 1.0) {
        return Err(SynthError::InvalidOption(format!(
            "precision {} must be in (0, 1)",
            options.precision
        )));
    }
    match options.threshold {
        Threshold::Absolute(e) if !(0.0..=1.0).contains(&e) => {
            return Err(SynthError::InvalidOption(format!(
                "risk {e} must be in [0, 1]"
            )))
        }
        Threshold::Relative(d) if !(0.0..=1.0).contains(&d) => {
            return Err(SynthError::InvalidOption(format!(
                "relative threshold {d} must be in [0, 1]"
            )))
        }
        _ => {}
    }
    if options.horizon == Some(0) {
        return Err(SynthError::InvalidOption(
            "the horizon must be at least 1".into(),
        ));
    }
    if let Some(iv) = &mdp.intervals {
        let r = robust::Robust {
            mdp,
            iv,
            groups,
            product,
        };
        let b = robust::iterate(r, winning, options, progress)?;
        let mut scratch = Vec::new();
        let counts = (b.sweeps, b.deflations, 0);
        return Ok(finish(
            (mdp, groups, product),
            winning,
            options,
            (b.lo, b.hi),
            counts,
            |p, x, out| r.group_values(p, x, out, &mut scratch),
        ));
    }
    let n = product.num_states() as usize;
    let mut lo = vec![0.0f64; n];
    let mut hi = vec![0.0f64; n];
    let mut sweeps = 0u64;
    let mut deflations = 0u64;
    let mut parallel_sweeps = 0u64;
    let mut buf = Vec::new();

    match options.horizon {
        None => {
            // The game of same-named choices needs its own zero states and
            // end-component deflation; MDPs keep the plain iteration.
            let game = groups.has_shared_names();
            let positive = if game {
                zero::positive_in_game(mdp, groups, product)
            } else {
                zero::can_reach_winning(mdp, groups, product, winning)
            };
            let mut maybe = Vec::new();
            for p in 0..n {
                if winning.winning[p] {
                    lo[p] = 1.0;
                    hi[p] = 1.0;
                } else if !product.bad[p] && positive[p] {
                    hi[p] = 1.0;
                    maybe.push(p);
                }
            }
            // Successors usually have larger ids (breadth-first numbering),
            // so a descending sweep propagates values backwards quickly.
            maybe.reverse();
            progress.start("interval iteration", None);
            let mut sweep = Sweep::new(&maybe, &lo, &hi);
            let mut deflation = game.then(|| deflate::Deflation::new(n));
            let mut schedule = DeflationSchedule::default();
            loop {
                let (gap, changed) = sweep.run(mdp, groups, product);
                sweeps += 1;
                progress.update(sweeps);
                if gap <= options.precision {
                    break;
                }
                let mut moved = changed;
                if let Some(d) = deflation.as_mut() {
                    if !changed || schedule.due() {
                        let (lo, hi) = sweep.bounds_mut();
                        let raised = d.run(mdp, groups, product, &maybe, lo, hi);
                        deflations += raised as u64;
                        schedule.done(raised);
                        moved |= raised;
                        if !moved && d.tolerance < 1.0 {
                            // Sound for any name set (see `deflate`): widen
                            // the optimal names when rounding made them too
                            // few for the components to form.
                            d.tolerance = (d.tolerance * 1e3).min(1.0);
                            moved = true;
                        }
                    }
                }
                if !moved {
                    // A floating-point fixed point with a gap: the
                    // iteration cannot progress further (the convergence
                    // arguments of the module docs are for exact sums).
                    return Err(SynthError::NotConverged(format!(
                        "interval iteration reached a floating-point fixed point at gap {gap} \
                         (> precision {}) after {sweeps} sweeps",
                        options.precision
                    )));
                }
                if sweeps >= options.max_sweeps {
                    return Err(SynthError::NotConverged(format!(
                        "interval iteration did not reach precision {} in {} sweeps (gap {gap})",
                        options.precision, sweeps
                    )));
                }
            }
            parallel_sweeps = sweep.parallel_sweeps();
            (lo, hi) = sweep.into_bounds();
            progress.finish();
        }
        Some(h) => {
            progress.start("finite-horizon iteration", Some(h as u64));
            // V_0 = 1 on non-bad states; V_k = max_a value under V_{k-1}.
            for p in 0..n {
                lo[p] = if product.bad[p] { 0.0 } else { 1.0 };
            }
            let mut next = lo.clone();
            // Work of one step: one unit per state it updates and one per
            // transition of those states, plus 10 for the step itself (its
            // fixed cost, about 70 ns, measured on a two-state model).
            let per_step: u64 = 10
                + (0..n)
                    .filter(|&p| !product.bad[p] && !winning.winning[p])
                    .map(|p| 1 + (product.trans_start[p + 1] - product.trans_start[p]) as u64)
                    .sum::<u64>();
            let started = std::time::Instant::now();
            for step in 1..h {
                if (step as u64).saturating_mul(per_step) > options.max_horizon_work {
                    let remaining = ((h - step) as u64).saturating_mul(per_step);
                    // The time estimate is this run's own rate so far.
                    let rate =
                        (step as u64 * per_step) as f64 / started.elapsed().as_secs_f64().max(1e-9);
                    return Err(SynthError::HorizonBudget(format!(
                        "the finite-horizon iteration stopped after {step} of {h} steps: its \
                         values still change, and the remaining steps need about {remaining} \
                         work units ({per_step} per step: a state and its transitions), past \
                         the budget of {}; at this run's rate of {rate:.2e} units per second \
                         they would take about {:.0} s",
                        options.max_horizon_work,
                        remaining as f64 / rate
                    )));
                }
                for p in 0..n {
                    if product.bad[p] || winning.winning[p] {
                        continue;
                    }
                    group_values(mdp, groups, product, p, &lo, &mut buf);
                    next[p] = buf.iter().copied().fold(0.0, f64::max);
                }
                std::mem::swap(&mut lo, &mut next);
                sweeps += 1;
                progress.update(sweeps);
                // A step is a fixed function of the previous values: once
                // a step changes no value (bit for bit), every later step
                // gives the same values again, so stopping here gives
                // exactly the values of all `h` steps.
                if lo
                    .iter()
                    .zip(&next)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
                {
                    break;
                }
            }
            hi.clone_from(&lo);
            progress.finish();
        }
    }

    Ok(finish(
        (mdp, groups, product),
        winning,
        options,
        (lo, hi),
        (sweeps, deflations, parallel_sweeps),
        |p, x, out| group_values(mdp, groups, product, p, x, out),
    ))
}

/// The per-group bounds, state bounds and thresholded masks from the final
/// state bounds `(lo, hi)`; `values(p, x, out)` writes the group values of
/// product state `p` under state values `x` (exact or robust). `counts`:
/// sweeps, deflations and parallel sweeps.
fn finish(
    (mdp, groups, product): (&Mdp, &ActionGroups, &Product),
    winning: &Winning,
    options: &QuantOptions,
    (lo, hi): (Vec<f64>, Vec<f64>),
    (sweeps, deflations, parallel_sweeps): (u64, u64, u64),
    mut values: impl FnMut(usize, &[f64], &mut Vec<f64>),
) -> QuantResult {
    let n = product.num_states() as usize;
    let (mut buf, mut buf2) = (Vec::new(), Vec::new());
    // Per-group values from the final state values.
    let mut group_start = Vec::with_capacity(n + 1);
    group_start.push(0u32);
    let mut glo = Vec::new();
    let mut ghi = Vec::new();
    for p in 0..n {
        if !product.bad[p] {
            let s = product.model_state[p];
            values(p, &lo, &mut buf);
            values(p, &hi, &mut buf2);
            for (i, g) in groups.of_state(mdp, s).enumerate() {
                let a = groups.action(mdp, g);
                if winning.winning[p] && winning.allowed[p] & (1 << a) != 0 {
                    // Known exactly: the action keeps the play inside W.
                    glo.push(1.0);
                    ghi.push(1.0);
                } else {
                    glo.push((buf[i] - ROUNDING_MARGIN).clamp(0.0, 1.0));
                    ghi.push((buf2[i] + ROUNDING_MARGIN).clamp(0.0, 1.0));
                }
            }
        }
        group_start.push(glo.len() as u32);
    }
    let mut state_lo = vec![0.0; n];
    let mut state_hi = vec![0.0; n];
    for p in 0..n {
        let r = group_start[p] as usize..group_start[p + 1] as usize;
        state_lo[p] = glo[r.clone()].iter().copied().fold(0.0, f64::max);
        state_hi[p] = ghi[r].iter().copied().fold(0.0, f64::max);
    }
    let max_gap = (0..n)
        .map(|p| state_hi[p] - state_lo[p])
        .fold(0.0, f64::max);

    let masks = match options.threshold {
        Threshold::None => None,
        t => Some(
            (0..n)
                .map(|p| {
                    let r = group_start[p] as usize..group_start[p + 1] as usize;
                    let gs = groups.of_state(mdp, product.model_state[p]);
                    threshold_mask(
                        t,
                        &glo[r.clone()],
                        &ghi[r],
                        gs.map(|g| groups.action(mdp, g)),
                    )
                })
                .collect(),
        ),
    };
    QuantResult {
        group_start,
        lo: glo,
        hi: ghi,
        state_lo,
        state_hi,
        masks,
        horizon: options.horizon,
        sweeps,
        deflations,
        parallel_sweeps,
        max_gap,
    }
}

/// The allowed mask of one state from its groups' bounds.
fn threshold_mask(t: Threshold, lo: &[f64], hi: &[f64], actions: impl Iterator<Item = u32>) -> u32 {
    let best_hi = hi.iter().copied().fold(0.0, f64::max);
    let best_lo = lo.iter().copied().fold(0.0, f64::max);
    let mut mask = 0;
    // `take` guards bad (unexpanded) states, which have no group values.
    for (i, a) in actions.take(lo.len()).enumerate() {
        let ok = match t {
            Threshold::None => false,
            Threshold::Absolute(eps) => lo[i] >= 1.0 - eps,
            Threshold::Relative(delta) => lo[i] >= delta * best_hi || lo[i] == best_lo,
        };
        if ok {
            mask |= 1 << a;
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::dfa::Dfa;
    use crate::model::Label;
    use crate::synth::{letters, NoProgress};

    /// A biased walk on `0..=n` (`+1` w.p. 0.6, `-1` w.p. 0.39, into the
    /// bad state `n + 1` w.p. 0.01; `n` is absorbing and safe), with `G
    /// !bad`: every state below `n` is undecided.
    fn walk(n: u32) -> (Mdp, Product, ActionGroups) {
        let mut m = Mdp {
            num_states: n + 2,
            initial: vec![0],
            state_choices: vec![0],
            choice_trans: vec![0],
            action_names: vec!["go".into()],
            ..Default::default()
        };
        for x in 0..n + 2 {
            m.choice_action.push(0);
            let succ: Vec<(u32, f64)> = if x < n {
                vec![(x + 1, 0.6), (x.saturating_sub(1), 0.39), (n + 1, 0.01)]
            } else {
                vec![(x, 1.0)]
            };
            for (t, p) in succ {
                m.succ.push(t);
                m.prob.push(p);
            }
            m.choice_trans.push(m.succ.len() as u32);
            m.state_choices.push(m.choice_action.len() as u32);
        }
        let mut bits = vec![0u64; (n as usize + 2).div_ceil(64)];
        bits[(n as usize + 1) / 64] |= 1 << ((n + 1) % 64);
        let (product, groups) = product_of_globally_not_bad(&mut m, bits);
        (m, product, groups)
    }

    /// Labels `bits` as `bad` in `m` and returns the product with the DFA
    /// of `G !bad`, and the action groups: the set-up of the quant tests.
    pub(crate) fn product_of_globally_not_bad(
        m: &mut Mdp,
        bits: Vec<u64>,
    ) -> (Product, ActionGroups) {
        m.labels.push(Label {
            name: "bad".into(),
            bits,
        });
        let dfa = Dfa::avoid("bad");
        let classes = letters::state_classes(m, &dfa).unwrap();
        let product = Product::explore(m, &dfa, &classes, &mut NoProgress).unwrap();
        (product, ActionGroups::new(m))
    }

    #[test]
    fn two_blocks_give_the_same_bounds_on_one_thread_and_on_two() {
        let n = PARALLEL_MIN_MAYBE as u32 + 100;
        let (m, product, groups) = walk(n);
        let states = product.num_states() as usize;
        let goal = product.id(n, 0).unwrap() as usize;
        let bad = product.id(n + 1, 1).unwrap() as usize;
        let (mut lo, mut hi) = (vec![0.0; states], vec![1.0; states]);
        (lo[goal], hi[bad]) = (1.0, 0.0);
        let mut maybe: Vec<usize> = (0..states).filter(|&p| p != goal && p != bad).collect();
        maybe.reverse();
        let run = |forced: bool| {
            let mut sweep = Sweep::new(&maybe, &lo, &hi);
            assert_eq!(sweep.blocks.len(), 2, "above the threshold: two blocks");
            sweep.threads.forced = Some(forced);
            for _ in 0..12 {
                sweep.run(&m, &groups, &product);
            }
            assert_eq!(sweep.parallel_sweeps(), if forced { 12 } else { 0 });
            sweep.into_bounds()
        };
        let (one, two) = (run(false), run(true));
        // Bit for bit: each block reads the other's previous-sweep values
        // whether they run concurrently or one after the other.
        assert!(one
            .0
            .iter()
            .zip(&two.0)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(one
            .1
            .iter()
            .zip(&two.1)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        // And the sweeps did move the bounds.
        assert!(one.0.iter().any(|&v| v > 0.0 && v < 1.0));
        assert!(one.1.iter().any(|&v| v > 0.0 && v < 1.0));
    }

    #[test]
    fn the_faster_mode_is_kept_and_the_other_re_timed() {
        use std::time::Duration;
        let mut t = ThreadChoice::default();
        assert!(t.next_parallel(), "the first sweep runs on two threads");
        t.record(true, Duration::from_millis(10));
        assert!(!t.next_parallel(), "the second on one");
        t.record(false, Duration::from_millis(4));
        for _ in 2..ThreadChoice::REPROBE {
            assert!(!t.next_parallel(), "one thread was faster");
            t.record(false, Duration::from_millis(4));
        }
        assert!(
            t.next_parallel(),
            "every REPROBE sweeps the other mode is timed"
        );
        t.record(true, Duration::from_millis(2));
        assert!(t.next_parallel(), "and kept when it is now faster");
    }
}
