//! The multi-agent pipeline `shieldc multi compile` and `multi check`
//! call: a game file, a coalition and a specification in; the loaded
//! problem ([`load_problem`]) and the encoded tables ([`compile_tables`])
//! out. Nothing here prints.

use std::path::Path;

use crate::emit;
use crate::ltl::{self, Dfa};
use crate::pipeline::{PipelineError, QuotientMode};

use super::spec::invariant_dfa;
use super::tables::{agent_bodies, centralised_body, index_by_classes, Indexing, TableOptions};
use super::{Coalition, Game, MultiSynthesis};

/// What the coalition must guarantee.
#[derive(Debug, Clone, Copy)]
pub enum Spec<'a> {
    /// A safety LTL formula over the game's labels.
    Formula(&'a str),
    /// `G !(l1 | l2 | …)`: never a state with one of these labels.
    Avoid(&'a [String]),
}

/// A multi-agent problem: the game, who cooperates, and the specification.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// The game file (PRISM-games `csg` or game JSON).
    pub model: &'a Path,
    /// Refuse games with more states than this.
    pub max_states: Option<u64>,
    /// The coalition's agents by name; empty: every agent.
    pub coalition: &'a [String],
    /// The specification.
    pub spec: Spec<'a>,
}

/// A loaded problem.
pub struct LoadedProblem {
    /// The game.
    pub game: Game,
    /// The coalition.
    pub coalition: Coalition,
    /// The specification's DFA.
    pub dfa: Dfa,
    /// The fingerprint every table of this problem carries (model bytes,
    /// specification, coalition).
    pub fingerprint: u64,
}

/// Loads the game, resolves the coalition and builds the specification's
/// DFA.
pub fn load_problem(p: &Problem<'_>) -> Result<LoadedProblem, PipelineError> {
    let game = super::load_with(p.model, p.max_states)?;
    let coalition = if p.coalition.is_empty() {
        Coalition::new(&game, (0..game.num_agents()).collect())?
    } else {
        Coalition::by_names(&game, p.coalition)?
    };
    let (dfa, spec) = match p.spec {
        Spec::Formula(f) => (ltl::compile(f)?, f.to_string()),
        Spec::Avoid(labels) => (
            invariant_dfa(labels)?,
            format!("avoid {}", labels.join(",")),
        ),
    };
    let bytes = std::fs::read(p.model).map_err(|source| crate::model::ModelError::Io {
        path: p.model.display().to_string(),
        source,
    })?;
    let options = format!("multi coalition={:?}", coalition.agents);
    Ok(LoadedProblem {
        fingerprint: emit::fingerprint(&bytes, &spec, &options),
        game,
        coalition,
        dfa,
    })
}

/// How [`compile_tables`] writes the tables.
#[derive(Debug, Clone, Default)]
pub struct GameTableRequest {
    /// Fail-safe actions per agent.
    pub tables: TableOptions,
    /// When to index by classes of game states.
    pub quotient: QuotientMode,
    /// Also write the coalition's centralised table.
    pub centralised: bool,
}

/// The tables of a problem.
pub struct GameTables {
    /// The synthesis (product, coalition region, rectangles).
    pub synthesis: MultiSynthesis,
    /// Each coalition agent's name and table bytes, in coalition order.
    pub agents: Vec<(String, Vec<u8>)>,
    /// How the agents' tables are indexed.
    pub agent_indexing: Indexing,
    /// The centralised coalition table and its indexing, when asked.
    pub centralised: Option<(Vec<u8>, Indexing)>,
}

/// Synthesises the coalition's shields and encodes the per-agent
/// (decentralised) tables and, if asked, the centralised one.
pub fn compile_tables(
    l: &LoadedProblem,
    request: &GameTableRequest,
) -> Result<GameTables, PipelineError> {
    let synthesis = super::synthesize(&l.game, &l.dfa, l.coalition.clone())?;
    let options = &request.tables;
    let mut bodies = agent_bodies(
        &l.game,
        &l.dfa,
        &synthesis.product,
        &l.coalition,
        &synthesis.decentralised,
        options,
    )?;
    let agent_indexing = index_by_classes(&l.game, &mut bodies, request.quotient)?;
    let mut agents = Vec::with_capacity(bodies.len());
    for (k, body) in bodies.iter().enumerate() {
        let name = l.game.agents[l.coalition.agents[k]].name.clone();
        agents.push((name, emit::write_table(body, l.fingerprint)?));
    }
    let centralised = if request.centralised {
        let mut body = centralised_body(
            &l.game,
            &l.dfa,
            &synthesis.product,
            &l.coalition,
            &synthesis.region,
            options,
        )?;
        let indexing =
            index_by_classes(&l.game, std::slice::from_mut(&mut body), request.quotient)?;
        Some((emit::write_table(&body, l.fingerprint)?, indexing))
    } else {
        None
    };
    Ok(GameTables {
        synthesis,
        agents,
        agent_indexing,
        centralised,
    })
}
