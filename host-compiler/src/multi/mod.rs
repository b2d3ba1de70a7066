//! Multi-agent shields: coalition winning regions and decentralised
//! per-agent masks (the seed tutorial's "Shielding Multi-agent Systems").
//!
//! Joint actions `a = (a_1, …, a_n)`, a focal coalition `C` and the others
//! `C̄`. One module per step:
//!
//! 1. [`game`]: the concurrent stochastic game (CSR, choices = joint
//!    actions), read from JSON ([`json`]) or PRISM-games `csg` ([`csg`], on top of
//!    the PRISM front end of [`crate::model::prism`]).
//! 2. [`spec`] + [`product`]: the safety DFA and the reachable product.
//! 3. [`coalition`]: `W^C = νX. ¬bad ∩ CPre_C(X)` with the robust
//!    `CPre_C(X) = {s | ∃a_C ∀a_C̄: supp ⊆ X}`, linear-time worklist.
//! 4. [`rectangle`] + [`tables`]: centralised tables (winning coalition
//!    tuples) and decentralised per-agent masks (maximal safe rectangles),
//!    one `shield-core` table per agent.
//! 5. [`certificate`]: the check `∀a_C ∈ ∏M_i(s), ∀a_C̄: supp ⊆ W^C` from
//!    the tables alone.
//! 6. [`platoon`]: local views and assume-guarantee ordering for the
//!    seed's platoon.

pub mod certificate;
pub mod coalition;
pub mod csg;
pub mod game;
pub mod json;
pub mod pipeline;
pub mod platoon;
pub mod product;
pub mod rectangle;
pub mod spec;
pub mod tables;

use crate::ltl::Dfa;

pub use coalition::{Coalition, CoalitionRegion};
pub use game::{Agent, Game, GameBuilder};
pub use product::GameProduct;
pub use tables::Decentralised;

/// Why a multi-agent model, specification or table was refused.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum MultiError {
    /// The game's arrays are inconsistent, or a reader produced one that is.
    #[error("malformed game: {0}")]
    #[diagnostic(code(shieldc::multi::malformed))]
    Malformed(String),
    /// The coalition is not a set of agents of the game.
    #[error("invalid coalition: {0}")]
    #[diagnostic(code(shieldc::multi::coalition))]
    Coalition(String),
    /// The specification cannot be bound to the game.
    #[error("invalid specification: {0}")]
    #[diagnostic(code(shieldc::multi::spec))]
    Spec(String),
    /// The formula uses a proposition that is no label of the game.
    #[error("the proposition `{name}` is not a label of the game")]
    #[diagnostic(
        code(shieldc::multi::unknown_label),
        help("the game's labels are: {labels}")
    )]
    UnknownLabel {
        /// The proposition.
        name: String,
        /// The game's labels.
        labels: String,
    },
    /// An option names an action the agent does not have.
    #[error("agent `{agent}` has no action `{name}`")]
    #[diagnostic(code(shieldc::multi::unknown_action))]
    UnknownAction {
        /// The agent.
        agent: String,
        /// The action name given.
        name: String,
    },
    /// Too large for 32-bit indices.
    #[error("too large: {0}")]
    #[diagnostic(code(shieldc::multi::too_large))]
    TooLarge(String),
    /// The table format cannot hold this.
    #[error("the table format cannot hold this: {0}")]
    #[diagnostic(code(shieldc::multi::format_limit))]
    FormatLimit(String),
    /// A table does not fit the game (wrong sizes, agents, DFA).
    #[error("table mismatch: {0}")]
    #[diagnostic(code(shieldc::multi::table))]
    Table(String),
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    #[diagnostic(code(shieldc::multi::io))]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file extension names no game format.
    #[error(
        "cannot tell the game format of {0}: expected .json, or .prism / .csg for PRISM-games"
    )]
    #[diagnostic(code(shieldc::multi::format))]
    UnknownFormat(String),
    /// The JSON game file is invalid.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Json(#[from] Box<json::JsonError>),
    /// The PRISM-games file breaks the game semantics (players, actions,
    /// concurrency, probabilities, ranges).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Csg(#[from] Box<csg::CsgError>),
    /// The PRISM-games file is no valid PRISM model (syntax, names, types,
    /// an expression that fails to evaluate), as the one PRISM front end
    /// reports it.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Prism(Box<crate::model::error::ModelError>),
}

/// Loads a game, choosing the reader from the extension (`.json`: the
/// JSON joint-action format; `.prism`, `.csg`: PRISM-games `csg`).
pub fn load(path: &std::path::Path) -> Result<Game, MultiError> {
    load_with(path, None)
}

/// [`load`] refusing games with more than `max_states` states.
pub fn load_with(path: &std::path::Path, max_states: Option<u64>) -> Result<Game, MultiError> {
    let cap = max_states.map_or(usize::MAX, |n| usize::try_from(n).unwrap_or(usize::MAX));
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MultiError::Io {
        path: shown.clone(),
        source,
    })?;
    let game = match path.extension().and_then(|e| e.to_str()) {
        Some("json") => json::parse(&shown, &text)?,
        Some("prism") | Some("csg") => csg::parse_with(&shown, &text, cap)?,
        _ => return Err(MultiError::UnknownFormat(shown)),
    };
    // A JSON game lists its states: refuse it after reading.
    if game.num_states as usize > cap {
        return Err(MultiError::TooLarge(format!(
            "the game has {} states, more than --max-states {cap}",
            game.num_states
        )));
    }
    Ok(game)
}

/// Everything the multi-agent synthesis computed.
#[derive(Debug, Clone)]
pub struct MultiSynthesis {
    /// The coalition.
    pub coalition: Coalition,
    /// The reachable product.
    pub product: GameProduct,
    /// `W^C` and its winning tuples.
    pub region: CoalitionRegion,
    /// The per-agent masks (safe rectangles).
    pub decentralised: Decentralised,
}

impl MultiSynthesis {
    /// Whether every initial product state is in `W^C`.
    pub fn initial_winning(&self) -> bool {
        self.product
            .initial
            .iter()
            .all(|&p| self.region.winning[p as usize])
    }
}

/// Runs the multi-agent synthesis: product, coalition region, rectangles.
pub fn synthesize(
    game: &Game,
    dfa: &Dfa,
    coalition: Coalition,
) -> Result<MultiSynthesis, MultiError> {
    let product = GameProduct::explore(game, dfa)?;
    let region = CoalitionRegion::compute(game, &product, &coalition)?;
    let decentralised = Decentralised::compute(game, &product, &coalition, &region);
    Ok(MultiSynthesis {
        coalition,
        product,
        region,
        decentralised,
    })
}
