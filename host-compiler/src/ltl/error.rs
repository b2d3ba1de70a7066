//! The diagnostics of the LTL front end.
//!
//! Every variant that concerns the formula text carries the text itself
//! (`src`) and a span, so that a `miette` report can underline the culprit.

use std::sync::Arc;

use miette::{Diagnostic, NamedSource, SourceSpan};

/// The formula text, shared (keeps the error small: it is returned by
/// value through every level of the recursive parser).
pub type Src = Arc<NamedSource<String>>;

/// Why a formula could not be turned into a DFA.
#[derive(Debug, thiserror::Error, Diagnostic)]
pub enum LtlError {
    /// The formula text is empty or blank.
    #[error("empty formula")]
    #[diagnostic(
        code(ltl::empty),
        help("write a safety formula, e.g. `G(request -> X grant)`")
    )]
    Empty {
        /// The formula text.
        #[source_code]
        src: Src,
        /// Where a formula was expected.
        #[label("expected a formula here")]
        span: SourceSpan,
    },

    /// A character or word that is not part of the language.
    #[error("unknown operator or character `{found}`")]
    #[diagnostic(code(ltl::unknown_token), help("{help}"))]
    UnknownToken {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The offending text.
        #[label("not understood")]
        span: SourceSpan,
        /// The offending text.
        found: String,
        /// What may have been meant.
        help: String,
    },

    /// A token in a place where the grammar does not allow it.
    #[error("expected {expected}, found {found}")]
    #[diagnostic(code(ltl::unexpected))]
    Unexpected {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The offending token.
        #[label("unexpected {found}")]
        span: SourceSpan,
        /// What the parser expected.
        expected: String,
        /// What it found.
        found: String,
    },

    /// An opening parenthesis without its closing one.
    #[error("unbalanced parentheses: `(` is never closed")]
    #[diagnostic(code(ltl::unclosed_paren), help("add a `)`"))]
    UnclosedParen {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The opening parenthesis.
        #[label("opened here")]
        open: SourceSpan,
        /// Where the closing parenthesis was expected.
        #[label("expected `)` here")]
        at: SourceSpan,
    },

    /// A closing parenthesis without an opening one.
    #[error("unbalanced parentheses: `)` without a matching `(`")]
    #[diagnostic(code(ltl::unmatched_paren))]
    UnmatchedParen {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The closing parenthesis.
        #[label("no matching `(`")]
        span: SourceSpan,
    },

    /// A quoted proposition without its closing quote.
    #[error("unterminated quoted proposition")]
    #[diagnostic(code(ltl::unterminated_string), help("close it with `\"`"))]
    UnterminatedString {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The opening quote onwards.
        #[label("starts here")]
        span: SourceSpan,
    },

    /// A malformed step interval of a bounded operator.
    #[error("invalid interval: {reason}")]
    #[diagnostic(
        code(ltl::interval),
        help("intervals are `[a,b]` (also `[a..b]`, `[a:b]`) with 0 <= a <= b < 2^31; `X[n]` takes one number")
    )]
    BadInterval {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The interval.
        #[label("here")]
        span: SourceSpan,
        /// What is wrong.
        reason: String,
    },

    /// The formula nests deeper than the parser allows.
    #[error("formula nested too deeply (more than {limit} levels)")]
    #[diagnostic(
        code(ltl::too_deep),
        help(
            "use bounded operators instead of long chains, e.g. `X[n] a` instead of `X X ... X a`"
        )
    )]
    TooDeep {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The operator that crossed the limit.
        #[label("nesting limit reached here")]
        span: SourceSpan,
        /// The limit.
        limit: usize,
    },

    /// More distinct atomic propositions than letters have bits.
    #[error("too many atomic propositions (at most {limit})")]
    #[diagnostic(code(ltl::too_many_aps))]
    TooManyAps {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The first proposition beyond the limit.
        #[label("proposition number {}", limit + 1)]
        span: SourceSpan,
        /// The limit.
        limit: usize,
    },

    /// More past-time operators than the monitor memory supports.
    #[error("too many past-time operators (at most {limit})")]
    #[diagnostic(code(ltl::too_many_past))]
    TooManyPast {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The first past operator beyond the limit.
        #[label("here")]
        span: SourceSpan,
        /// The limit.
        limit: usize,
    },

    /// A future-time operator under a past-time operator.
    #[error("future-time operator `{op}` inside the past-time operator `{past}`")]
    #[diagnostic(
        code(ltl::future_in_past),
        help("the operands of `Y`, `O`, `H` and `S` must be past-time formulas (propositions, Boolean operators and past operators)")
    )]
    FutureInPast {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The future operator.
        #[label("future operator")]
        span: SourceSpan,
        /// The past operator.
        #[label("inside this past operator")]
        past_span: SourceSpan,
        /// The future operator's name.
        op: String,
        /// The past operator's name.
        past: String,
    },

    /// The formula is not a safety property (decided exactly; `reason`
    /// gives the counterexample word).
    #[error("not a safety formula: {reason}")]
    #[diagnostic(code(ltl::not_safety), help("{suggestion}"))]
    NotSafety {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The operator responsible.
        #[label("{what}")]
        span: SourceSpan,
        /// What the operator is, e.g. "`F` (eventually) is a liveness operator".
        what: String,
        /// Why it cannot be shielded.
        reason: String,
        /// The suggested bounded form.
        suggestion: String,
        /// The word that violates the formula without a bad prefix.
        counterexample: Box<LassoWord>,
    },

    /// The DFA under construction grew past the configured limit.
    #[error("the automaton exceeds the limit of {limit} states")]
    #[diagnostic(
        code(ltl::state_limit),
        help("raise the limit (`--max-states`) or simplify the formula; bounded operators with large bounds need one state per step")
    )]
    StateLimit {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The whole formula.
        #[label("this formula")]
        span: SourceSpan,
        /// The limit.
        limit: usize,
    },

    /// The construction spent more work than the configured budget.
    #[error("building the automaton exceeds the work budget of {limit} formula operations")]
    #[diagnostic(
        code(ltl::work_limit),
        help("raise the budget (`--ltl-budget N`, default 500000000) or simplify the formula: many obligations that interleave (nested `W`/`R`/`U` over different propositions) make each automaton state expensive")
    )]
    WorkLimit {
        /// The formula text.
        #[source_code]
        src: Src,
        /// The whole formula.
        #[label("this formula")]
        span: SourceSpan,
        /// The budget.
        limit: u64,
    },
}

/// An infinite word `prefix · cycle^ω`; letter bit `i` is proposition `aps[i]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LassoWord {
    /// The propositions, sorted as in the DFA.
    pub aps: Vec<String>,
    /// The letters before the loop.
    pub prefix: Vec<u64>,
    /// The repeated letters (non-empty).
    pub cycle: Vec<u64>,
}

/// The formula text as a named miette source.
pub(crate) fn source(formula: &str) -> Src {
    Arc::new(NamedSource::new("formula", formula.to_string()))
}
