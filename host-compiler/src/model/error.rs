//! Errors of the model front end, with the source file and spans.

use std::sync::Arc;

use miette::{NamedSource, SourceSpan};

/// A model's source text with its file name, shared by all its diagnostics
/// (behind an `Arc` so that errors stay small and cheap to make).
pub type Source = Arc<NamedSource<Arc<str>>>;

/// Makes a [`Source`] from a file name and its text.
pub fn source(name: &str, text: &str) -> Source {
    Arc::new(NamedSource::new(name, Arc::<str>::from(text)))
}

/// A file's name and text, made into a [`Source`] only when a diagnostic
/// needs one: the source is a copy of the whole text, which for a model
/// of hundreds of megabytes costs as much as reading it.
pub struct LazySource<'a> {
    name: &'a str,
    text: &'a str,
    made: std::sync::OnceLock<Source>,
}

impl<'a> LazySource<'a> {
    /// The file `name` with contents `text`.
    pub fn new(name: &'a str, text: &'a str) -> Self {
        LazySource {
            name,
            text,
            made: std::sync::OnceLock::new(),
        }
    }

    /// The source (made at the first call).
    pub fn get(&self) -> Source {
        self.made
            .get_or_init(|| source(self.name, self.text))
            .clone()
    }
}

/// Why a model could not be loaded.
///
/// Every variant about the content of a file carries the file (`src`) and
/// the span of the construct at fault, so the rendered diagnostic shows the
/// file, line and column; [`ModelError::location`] gives them to programs.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    #[diagnostic(code(model::io))]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },

    /// The file extension names no known format.
    #[error("cannot tell the format of {path}: expected .prism, .nm, .pm, .drn, .json or .umb")]
    #[diagnostic(code(model::format))]
    UnknownFormat {
        /// The file.
        path: String,
    },

    /// The text does not follow the format's grammar.
    #[error("syntax error: {message}")]
    #[diagnostic(code(model::syntax))]
    Syntax {
        /// What is wrong.
        message: String,
        /// The file.
        #[source_code]
        src: Source,
        /// Where.
        #[label("here")]
        span: SourceSpan,
    },

    /// A name that is neither a constant, a variable nor a formula.
    #[error("undefined identifier `{name}`")]
    #[diagnostic(code(model::undefined))]
    Undefined {
        /// The name.
        name: String,
        /// The file.
        #[source_code]
        src: Source,
        /// Where it is used.
        #[label("not declared")]
        span: SourceSpan,
    },

    /// An expression of the wrong type.
    #[error("type error: {message}")]
    #[diagnostic(code(model::type_error))]
    Type {
        /// What is wrong.
        message: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The expression.
        #[label("here")]
        span: SourceSpan,
    },

    /// A declaration that breaks a rule of the format (duplicate names,
    /// empty ranges, writes to another module's variables, ...).
    #[error("invalid model: {message}")]
    #[diagnostic(code(model::invalid))]
    Invalid {
        /// What is wrong.
        message: String,
        /// The file.
        #[source_code]
        src: Source,
        /// Where.
        #[label("here")]
        span: SourceSpan,
    },

    /// A constant without a value in the file or on the command line.
    #[error("constant `{name}` has no value")]
    #[diagnostic(
        code(model::missing_constant),
        help("set it with --const {name}=VALUE")
    )]
    MissingConstant {
        /// The constant.
        name: String,
        /// The file.
        #[source_code]
        src: Source,
        /// Its declaration.
        #[label("declared without a value")]
        span: SourceSpan,
    },

    /// `--const` names a constant the model does not declare.
    #[error("--const {name}: the model declares no constant `{name}`")]
    #[diagnostic(code(model::unknown_constant))]
    UnknownConstant {
        /// The name given.
        name: String,
    },

    /// `--const` gives a value that does not fit the constant's type.
    #[error("--const {name}={value}: {message}")]
    #[diagnostic(code(model::bad_constant))]
    BadConstantValue {
        /// The constant.
        name: String,
        /// The text given.
        value: String,
        /// What is wrong.
        message: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The constant's declaration.
        #[label("declared here")]
        span: SourceSpan,
    },

    /// An update moves a variable outside its declared range.
    #[error("update sets `{var}` to {value}, outside its range [{low}..{high}], in state {state}")]
    #[diagnostic(code(model::out_of_bounds))]
    OutOfBounds {
        /// The variable.
        var: String,
        /// The value computed.
        value: i64,
        /// Declared low bound.
        low: i64,
        /// Declared high bound.
        high: i64,
        /// The source state's valuation.
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The assignment.
        #[label("this assignment")]
        span: SourceSpan,
    },

    /// A division or `mod` by zero while evaluating an expression.
    #[error("division by zero in state {state}")]
    #[diagnostic(code(model::division_by_zero))]
    DivisionByZero {
        /// The state's valuation (empty for constant expressions).
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The division.
        #[label("divisor is zero")]
        span: SourceSpan,
    },

    /// Another evaluation failure (integer overflow, non-finite values, ...).
    #[error("cannot evaluate: {message} in state {state}")]
    #[diagnostic(code(model::evaluation))]
    Evaluation {
        /// What went wrong.
        message: String,
        /// The state's valuation.
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The expression.
        #[label("here")]
        span: SourceSpan,
    },

    /// Probabilities that are negative, not finite or do not sum to 1.
    #[error("bad probabilities: {message} in state {state}")]
    #[diagnostic(code(model::probability))]
    BadProbability {
        /// What is wrong.
        message: String,
        /// The state (valuation or index).
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The command or choice.
        #[label("this choice")]
        span: SourceSpan,
    },

    /// A reachable state without any enabled choice.
    #[error("deadlock: state {state} has no enabled choice")]
    #[diagnostic(
        code(model::deadlock),
        help("use --fix-deadlocks to add a self-loop to such states, as PRISM does")
    )]
    Deadlock {
        /// The state.
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The model (type keyword, or the state's entry).
        #[label("in this model")]
        span: SourceSpan,
    },

    /// The model has more states than `--max-states` allows.
    #[error("the model has more than {limit} states (--max-states)")]
    #[diagnostic(code(model::too_many_states))]
    TooManyStates {
        /// The limit.
        limit: u64,
        /// The file.
        #[source_code]
        src: Source,
        /// The model.
        #[label("exploring this model")]
        span: SourceSpan,
        /// How to go on (with the declared valuations of a PRISM model).
        #[help]
        help: String,
    },

    /// One state has more choices (synchronised command combinations) or
    /// one choice more successors than the explorer builds
    /// ([`crate::model::prism::explore::MAX_CHOICES_PER_STATE`]).
    #[error("state {state} has {count} {what}, more than the {limit} a state may have")]
    #[diagnostic(
        code(model::too_many_choices),
        help("synchronising commands multiply: each combination of one enabled command per module is a choice, and each combination of one update per command a successor; merge commands or split the action")
    )]
    TooManyChoices {
        /// `"choices for action `a`"` or `"successors in one choice"`.
        what: String,
        /// How many there would be (saturated at `u64::MAX`).
        count: u64,
        /// The limit.
        limit: u64,
        /// The state (valuation).
        state: String,
        /// The file.
        #[source_code]
        src: Source,
        /// The model.
        #[label("exploring this model")]
        span: SourceSpan,
    },

    /// A UMB file (a binary tar archive, so without a text span) that
    /// cannot be read: `member` is the archive member at fault, if any.
    #[error("{name}{}: {message}", member.as_deref().map(|m| format!(": {m}")).unwrap_or_default())]
    #[diagnostic(code(model::umb))]
    Umb {
        /// The file.
        name: String,
        /// The member of the archive (`index.json`, `branch-to-target.bin`, ...).
        member: Option<String>,
        /// What is wrong.
        message: String,
        /// How to go on, if there is a way.
        #[help]
        help: Option<String>,
    },

    /// The model exceeds the 32-bit indices of the representation.
    #[error("the model is too large: more than 2^32 - 1 {what}")]
    #[diagnostic(code(model::too_large))]
    TooLarge {
        /// `"states"`, `"choices"` or `"transitions"`.
        what: &'static str,
    },
}

impl ModelError {
    /// The file, 1-based line and 1-based column (in characters) of the
    /// error, for the variants that point into a file.
    pub fn location(&self) -> Option<(String, usize, usize)> {
        let (src, span) = match self {
            ModelError::Syntax { src, span, .. }
            | ModelError::Undefined { src, span, .. }
            | ModelError::Type { src, span, .. }
            | ModelError::Invalid { src, span, .. }
            | ModelError::MissingConstant { src, span, .. }
            | ModelError::BadConstantValue { src, span, .. }
            | ModelError::OutOfBounds { src, span, .. }
            | ModelError::DivisionByZero { src, span, .. }
            | ModelError::Evaluation { src, span, .. }
            | ModelError::BadProbability { src, span, .. }
            | ModelError::Deadlock { src, span, .. }
            | ModelError::TooManyStates { src, span, .. }
            | ModelError::TooManyChoices { src, span, .. } => (src, span),
            _ => return None,
        };
        let text: &str = src.inner();
        let offset = span.offset().min(text.len());
        let before = text.get(..offset).unwrap_or(text);
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let col = before[line_start..].chars().count() + 1;
        Some((src.name().to_string(), line, col))
    }
}

/// The help of [`ModelError::TooManyStates`]: how to raise the cap, with
/// the number of valuations a PRISM model's variable ranges declare.
pub fn too_many_states_help(declared: Option<f64>) -> String {
    let raise = "raise the cap with `--max-states N` or lift it with `--max-states off` \
                 (the exploration then runs until `--max-memory`)";
    match declared {
        Some(d) => format!(
            "this model declares up to {} valuations of its variables (the product of their ranges); {raise}",
            approx_count(d)
        ),
        None => raise.to_string(),
    }
}

/// A count for a message: exact below 10^6, else `4.6·10^18`.
pub fn approx_count(n: f64) -> String {
    if !n.is_finite() {
        return "more than 10^308".to_string();
    }
    if n < 1e6 {
        return format!("{}", n.round() as u64);
    }
    let exp = n.log10().floor() as i32;
    let mut mantissa = n / 10f64.powi(exp);
    let mut exp = exp;
    // Rounding 9.96 to one decimal gives 10.0: carry into the exponent.
    if (mantissa * 10.0).round() >= 100.0 {
        mantissa /= 10.0;
        exp += 1;
    }
    format!("{mantissa:.1}·10^{exp}")
}
