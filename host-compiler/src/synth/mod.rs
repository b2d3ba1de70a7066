//! Shield synthesis: product MDP, winning region, allowed actions.
//!
//! The pipeline, one module per step:
//!
//! 1. [`letters`]: bind the formula's atomic propositions to model labels
//!    and compute the DFA letter class of every model state.
//! 2. [`groups`]: group each model state's choices by action name (the
//!    shield restricts action *names*; see below).
//! 3. [`product`]: explore the reachable product `M ⊗ D` on the fly.
//! 4. [`winning`]: the almost-sure winning region of `G ¬bad` and the
//!    maximally permissive allowed actions, in time linear in the product.
//! 5. [`quant`]: optional per-action maximal safety probabilities
//!    (interval iteration, or exact finite-horizon iteration).
//! 6. [`quotient`]: the coarsest partition of model states that the table
//!    cannot tell apart, and the bisimulation quotient of the product.
//!
//! [`check`] re-verifies a written table independently of all of the above;
//! [`explain`] turns the winning-region ranks into readable counterexamples.
//!
//! # Action names and choices
//!
//! A shield allows or blocks *action names*. When a state has several
//! choices with the same name (PRISM's unlabelled commands of different
//! modules, say), the shield cannot tell them apart, so whoever executes the
//! name may end up in any of them. The engine therefore treats the
//! resolution among same-named choices as adversarial: a name is allowed in
//! a state only if **every** choice with that name keeps the whole support
//! inside the winning region, and its safety value is the **minimum** over
//! those choices. When every state has at most one choice per name (the
//! usual case for controlled models), this is exactly the MDP semantics.

pub mod check;
pub mod explain;
pub mod groups;
pub mod letters;
pub mod product;
pub mod quant;
pub mod quotient;
pub mod winning;

use std::time::{Duration, Instant};

use crate::ltl::Dfa;
use crate::model::{Mdp, ProbView};

pub use groups::ActionGroups;
pub use product::Product;
pub use quant::{QuantOptions, QuantResult, Threshold};
pub use winning::Winning;

/// Why synthesis failed (all of these are problems with the input).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum SynthError {
    /// The formula mentions a proposition that is not a label of the model.
    #[error("the formula's proposition `{name}` is not a label of the model")]
    #[diagnostic(
        code(shieldc::unknown_proposition),
        help("the model's labels are: {labels}")
    )]
    UnknownProposition {
        /// The proposition.
        name: String,
        /// The model's labels, comma separated.
        labels: String,
    },
    /// More than 64 atomic propositions.
    #[error("the formula has {0} atomic propositions; at most 64 are supported")]
    #[diagnostic(code(shieldc::too_many_propositions))]
    TooManyPropositions(usize),
    /// More action names than a table can hold.
    #[error("the model has {0} action names; a shield table holds at most 32")]
    #[diagnostic(
        code(shieldc::too_many_actions),
        help("merge actions in the model or split the shield")
    )]
    TooManyActions(usize),
    /// The model has no initial state.
    #[error("the model has no initial state")]
    #[diagnostic(code(shieldc::no_initial_state))]
    NoInitialState,
    /// The product (or its transition count) does not fit 32-bit indices.
    #[error("the product is too large: {0}")]
    #[diagnostic(code(shieldc::too_large))]
    TooLarge(String),
    /// The model or DFA arrays are inconsistent (a bug in a front end or a
    /// hand-built value).
    #[error("malformed input: {0}")]
    #[diagnostic(code(shieldc::malformed))]
    Malformed(String),
    /// A probability option is out of range.
    #[error("invalid option: {0}")]
    #[diagnostic(code(shieldc::invalid_option))]
    InvalidOption(String),
    /// Value iteration stopped short of the requested precision (a safety
    /// net: the sound iteration converges on every valid input in exact
    /// arithmetic; this reports a floating-point fixed point or the sweep
    /// cap instead of writing bounds).
    #[error("{0}")]
    #[diagnostic(
        code(shieldc::not_converged),
        help("a coarser --precision may be reachable; the computed bounds were not written")
    )]
    NotConverged(String),
    /// A finite-horizon iteration whose values still change would need more
    /// transition updates than `QuantOptions::max_horizon_work` allows.
    #[error("{0}")]
    #[diagnostic(
        code(shieldc::horizon_budget),
        help("a shorter --horizon, or a larger --horizon-budget; the iteration stops early by itself once the values stop changing")
    )]
    HorizonBudget(String),
}

/// Observes long phases (for progress bars). All methods default to no-ops.
pub trait Progress {
    /// A phase starts; `total` is its expected amount of work, if known.
    fn start(&mut self, _phase: &'static str, _total: Option<u64>) {}
    /// `done` units of the current phase are finished.
    fn update(&mut self, _done: u64) {}
    /// The current phase is over.
    fn finish(&mut self) {}
}

/// A [`Progress`] that shows nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {}

/// What to compute besides the qualitative winning region.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Probabilistic shield settings; `None` for the qualitative shield.
    pub quant: Option<QuantOptions>,
}

/// Wall-clock time of each phase.
#[derive(Debug, Clone, Default)]
pub struct Timings {
    /// Binding propositions, letter classes and action groups.
    pub prepare: Duration,
    /// Product exploration.
    pub product: Duration,
    /// Winning region and allowed actions.
    pub winning: Duration,
    /// Value iteration (zero without a probabilistic shield).
    pub quant: Duration,
}

/// Everything synthesis computed, enough to emit, dump or explain a shield.
#[derive(Debug, Clone)]
pub struct Synthesis {
    /// Letter class of every model state.
    pub state_class: Vec<u32>,
    /// Choices grouped by action name.
    pub groups: ActionGroups,
    /// The reachable product.
    pub product: Product,
    /// Winning region, allowed masks and removal ranks.
    pub winning: Winning,
    /// Probabilistic values and thresholded masks, when asked for.
    pub quant: Option<QuantResult>,
    /// Time per phase.
    pub timings: Timings,
}

/// Summary numbers of a synthesis run (what `compile` and `solve` print).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Summary {
    /// DFA states.
    pub dfa_states: u32,
    /// Model states.
    pub model_states: u32,
    /// Model transitions.
    pub model_transitions: u64,
    /// Reachable product states.
    pub product_states: u64,
    /// Product transitions (of expanded, non-bad states).
    pub product_transitions: u64,
    /// Product states in the qualitative (almost-sure) winning region.
    pub winning_states: u64,
    /// (qualitatively winning product state, qualitatively allowed action)
    /// pairs: the maximally permissive qualitative shield's.
    pub winning_pairs: u64,
    /// Product states whose table mask is non-empty: with a threshold
    /// (`--risk`, `--relative`) the states with an action meeting it, a
    /// superset of the winning region; without one, `winning_states`.
    pub allowed_states: u64,
    /// (product state, action) pairs the table allows.
    pub allowed_pairs: u64,
    /// Number of actions of the table (names some choice uses).
    pub actions: u32,
    /// Whether every initial product state is in the qualitative winning
    /// region.
    pub initial_winning: bool,
    /// Whether the table allows an action in every initial product state
    /// (the exit code of `solve`/`compile`); `initial_winning` without a
    /// threshold.
    pub initial_allowed: bool,
}

impl Synthesis {
    /// The allowed-action mask of product state `p` as the table will store
    /// it: the thresholded probabilistic mask when a threshold is set,
    /// otherwise the maximally permissive winning mask.
    pub fn table_mask(&self, p: u32) -> u32 {
        match &self.quant {
            Some(q) if q.masks.is_some() => q.masks.as_ref().map_or(0, |m| m[p as usize]),
            _ => self.winning.allowed[p as usize],
        }
    }

    /// The summary numbers.
    pub fn summary(&self, mdp: &Mdp, dfa: &Dfa) -> Summary {
        let n = self.product.num_states();
        let (mut winning_states, mut winning_pairs) = (0u64, 0u64);
        let (mut allowed_states, mut allowed_pairs) = (0u64, 0u64);
        for p in 0..n {
            if self.winning.winning[p as usize] {
                winning_states += 1;
                winning_pairs += self.winning.allowed[p as usize].count_ones() as u64;
            }
            let m = self.table_mask(p);
            if m != 0 {
                allowed_states += 1;
                allowed_pairs += m.count_ones() as u64;
            }
        }
        Summary {
            dfa_states: dfa.num_states,
            model_states: mdp.num_states,
            model_transitions: mdp.num_transitions() as u64,
            product_states: n as u64,
            product_transitions: self.product.num_transitions() as u64,
            winning_states,
            winning_pairs,
            allowed_states,
            allowed_pairs,
            actions: mdp.used_actions().len() as u32,
            initial_winning: self
                .product
                .initial
                .iter()
                .all(|&p| self.winning.winning[p as usize]),
            initial_allowed: self.initial_allowed(),
        }
    }

    /// Whether every initial product state has a non-empty table mask
    /// (`Summary::initial_allowed`; with a threshold this is not the
    /// qualitative `Summary::initial_winning`).
    pub fn initial_allowed(&self) -> bool {
        self.product
            .initial
            .iter()
            .all(|&p| self.table_mask(p) != 0)
    }
}

/// Runs the whole synthesis: letters, groups, product, winning region and,
/// when `options.quant` is set, the probabilistic values.
///
/// ```
/// use host_compiler::{ltl, model, synth};
///
/// // From x=0, `go` may reach x=1 (bad) or stay; `stay` stays.
/// let text = "mdp\nmodule m x : [0..1] init 0;\n\
///             [go] x=0 -> 0.5 : (x'=1) + 0.5 : true;\n\
///             [stay] true -> true;\nendmodule\nlabel \"bad\" = x=1;\n";
/// let mdp = model::prism::load_str("m.prism", text, &model::LoadOptions::default()).unwrap();
/// let dfa = ltl::compile("G !bad").unwrap();
/// let syn = synth::synthesize(&mdp, &dfa, &synth::Options::default(), &mut synth::NoProgress)
///     .unwrap();
/// let summary = syn.summary(&mdp, &dfa);
/// // Only `stay` is allowed in the initial state; x=1 is bad.
/// assert!(summary.initial_winning);
/// assert_eq!(summary.winning_pairs, 1);
/// ```
pub fn synthesize(
    mdp: &Mdp,
    dfa: &Dfa,
    options: &Options,
    progress: &mut dyn Progress,
) -> Result<Synthesis, SynthError> {
    let t0 = Instant::now();
    validate(mdp, dfa)?;
    if mdp.action_names.len() > shield_core::MAX_ACTIONS {
        return Err(SynthError::TooManyActions(mdp.action_names.len()));
    }
    let state_class = letters::state_classes(mdp, dfa)?;
    let groups = ActionGroups::new(mdp);
    let prepare = t0.elapsed();

    let t1 = Instant::now();
    let product = Product::explore(mdp, dfa, &state_class, progress)?;
    let product_time = t1.elapsed();

    let t2 = Instant::now();
    let winning = Winning::compute(mdp, &groups, &product, progress)?;
    let winning_time = t2.elapsed();

    let t3 = Instant::now();
    let quant = match &options.quant {
        Some(q) => Some(quant::compute(
            mdp, &groups, &product, &winning, q, progress,
        )?),
        None => None,
    };
    let quant_time = t3.elapsed();

    Ok(Synthesis {
        state_class,
        groups,
        product,
        winning,
        quant,
        timings: Timings {
            prepare,
            product: product_time,
            winning: winning_time,
            quant: quant_time,
        },
    })
}

/// The first name that occurs twice in `names`, if any.
pub fn duplicate_name<S: AsRef<str>>(names: &[S]) -> Option<&str> {
    let mut seen = std::collections::HashSet::new();
    names
        .iter()
        .map(AsRef::as_ref)
        .find(|name| !seen.insert(*name))
}

/// Checks the structural invariants of the CSR arrays and the DFA that the
/// engine indexes without further checks.
pub fn validate(mdp: &Mdp, dfa: &Dfa) -> Result<(), SynthError> {
    let bad = |m: &str| Err(SynthError::Malformed(m.to_string()));
    let n = mdp.num_states as usize;
    if mdp.initial.is_empty() {
        return Err(SynthError::NoInitialState);
    }
    if mdp.state_choices.len() != n + 1 || mdp.state_choices.first() != Some(&0) {
        return bad("state_choices must have num_states + 1 entries starting at 0");
    }
    if mdp.state_choices.windows(2).any(|w| w[0] > w[1]) {
        return bad("state_choices is not monotone");
    }
    let nc = mdp.choice_action.len();
    if mdp.state_choices[n] as usize != nc || mdp.choice_trans.len() != nc + 1 {
        return bad("choice arrays do not match state_choices");
    }
    if mdp.choice_trans.first() != Some(&0) || mdp.choice_trans.windows(2).any(|w| w[0] > w[1]) {
        return bad("choice_trans is not monotone from 0");
    }
    let nt = mdp.succ.len();
    if mdp.choice_trans[nc] as usize != nt || mdp.prob.len() != nt {
        return bad("transition arrays do not match choice_trans");
    }
    // A max reduction (which vectorises) rather than a short-circuit scan.
    let largest = |v: &[u32]| v.iter().copied().fold(0, u32::max);
    if !mdp.succ.is_empty() && largest(&mdp.succ) >= mdp.num_states
        || largest(&mdp.initial) >= mdp.num_states
    {
        return bad("a successor or initial state is out of range");
    }
    let out_of_range = |p: f64| !(p > 0.0 && p <= 1.0);
    let bad_probability = match mdp.prob.view() {
        ProbView::Table { values, index } => {
            // One flag per table slot (64 KiB, in cache), then one load per
            // transition instead of a read of the 512 KiB value table.
            let bad_slot: Vec<bool> = values.iter().map(|&p| out_of_range(p)).collect();
            index
                .iter()
                .fold(false, |any, &i| any | bad_slot[i as usize])
        }
        ProbView::Raw(v) => v.iter().any(|&p| out_of_range(p)),
    };
    if bad_probability {
        // The rare error path: find the first offending transition, so the
        // message names its state and choice (the readers refuse such
        // models with a span first; this is for models built in code).
        let at = (0..mdp.num_states)
            .flat_map(|s| mdp.choices(s).map(move |c| (s, c)))
            .find_map(|(s, c)| {
                mdp.transitions(c)
                    .find(|&t| out_of_range(mdp.prob[t]))
                    .map(|t| (s, c, t))
            });
        let Some((s, c, t)) = at else {
            return bad("a transition probability is not in (0, 1]");
        };
        let action = mdp
            .choice_action
            .get(c)
            .and_then(|&a| mdp.action_names.get(a as usize))
            .map_or("?", String::as_str);
        return Err(SynthError::Malformed(format!(
            "the transition of state {s}, choice {c} (action `{action}`) to state {} has probability {}, not in (0, 1]",
            mdp.succ[t], mdp.prob[t]
        )));
    }
    if mdp
        .choice_action
        .iter()
        .any(|&a| a as usize >= mdp.action_names.len())
    {
        return bad("a choice's action index is out of range");
    }
    if let Some(name) = duplicate_name(&mdp.action_names) {
        // Choices are grouped, allowed and written by action index, but the
        // table and its checker speak names: two actions with one name
        // would be allowed separately and then read back as one.
        return Err(SynthError::Malformed(format!(
            "two actions are named `{name}`"
        )));
    }
    dfa.validate().or_else(bad)
}
