//! The game reader for PRISM-games `csg` (concurrent stochastic game)
//! models: the joint-action expansion of a model that the one PRISM front
//! end ([`crate::model::prism`]) parsed and compiled.
//!
//! The language is the MDP front end's (constants, formulas, renamed
//! modules, the whole expression language: `mod`, `pow`, `min`, `max`,
//! `floor`, `ceil`, `round`, `log`, …, with the same type checking and
//! spanned diagnostics) plus the `csg` keyword, `player P  m1, [a], …
//! endplayer` blocks naming the modules and actions a player controls, and
//! commands labelled with several actions, `[a1, a2] g -> …;` (a command
//! labelled with several actions synchronises on all of them). Refused in
//! a `csg`, with their spans: unlabelled commands, `global` variables and
//! `init … endinit` ([`compile::compile_game`]). Reward structures are
//! parsed and ignored, as for MDPs.
//!
//! Semantics, as in PRISM-games: each player owns the actions of its
//! modules (and those it lists); every action belongs to exactly one
//! player. In a state, a player's enabled actions are those labelling a
//! command whose guard holds; every player must have one. For a joint
//! action, each module executes its command whose labels are all in the
//! joint action and whose guard holds (at most one per module, otherwise
//! the model is refused as non-concurrent), or keeps its variables;
//! the modules' updates are independent, so their distributions multiply.
//! Zero-probability branches are dropped. The reachable state space is
//! explored from the initial values.
//!
//! Order (what makes the game tables reproducible): states are numbered
//! in breadth-first order from the initial state; a state's joint actions
//! are in [`super::game::joint_actions`] order; a joint action's branches
//! are the product of the firing modules' updates, modules in declaration
//! order, each module's updates in source order.

use std::collections::{HashMap, VecDeque};

use miette::SourceSpan;

use super::game::{Agent, Game, GameBuilder, MAX_AGENT_ACTIONS};
use super::MultiError;
use crate::model::error::{ModelError, Source};
use crate::model::prism::ast::{ModelFile, PlayerItem, Span};
use crate::model::prism::compile::{self, Program, VarInfo};
use crate::model::prism::expr::{DExpr, EvalError, Packed};
use crate::model::prism::kernel::{AssignKernel, Guard};

/// Why a PRISM-games file was refused by the game semantics (language
/// errors are [`MultiError::Prism`]).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(shieldc::multi::csg))]
pub struct CsgError {
    /// What is wrong.
    pub message: String,
    /// The file.
    #[source_code]
    pub src: Source,
    /// Where.
    #[label("here")]
    pub span: SourceSpan,
}

/// Largest number of states explored.
pub const MAX_STATES: usize = 1 << 24;

/// A game-semantics failure: message and span, made a [`CsgError`] with
/// the file by [`parse_with`].
type Fail = (String, Span);

/// Parses and explores a PRISM-games `csg` model; `name` is the file name
/// for diagnostics.
pub fn parse(name: &str, text: &str) -> Result<Game, MultiError> {
    parse_with(name, text, MAX_STATES)
}

/// [`parse`] with a state cap (`shieldc multi --max-states`; at most
/// [`MAX_STATES`]).
pub fn parse_with(name: &str, text: &str, max_states: usize) -> Result<Game, MultiError> {
    let boxed = |e: ModelError| MultiError::Prism(Box::new(e));
    let (file, src) = crate::model::prism::parse(name, text).map_err(boxed)?;
    let prog = compile::compile_game(&file, src.clone(), &[]).map_err(boxed)?;
    let reader = Reader::new(&file, &prog).map_err(|f| csg_error(&src, f))?;
    reader
        .explore(max_states.min(MAX_STATES))
        .map_err(|e| match e {
            Failure::Game(f) => csg_error(&src, f),
            Failure::Model(e) => boxed(e),
            Failure::Multi(e) => e,
        })
}

fn csg_error(src: &Source, (message, span): Fail) -> MultiError {
    MultiError::Csg(Box::new(CsgError {
        message,
        src: src.clone(),
        span: span.source_span(),
    }))
}

/// Why the exploration stopped.
enum Failure {
    /// The game semantics refused the model.
    Game(Fail),
    /// An expression failed to evaluate (division by zero, overflow …).
    Model(ModelError),
    /// The game builder refused the result.
    Multi(MultiError),
}

impl From<Fail> for Failure {
    fn from(f: Fail) -> Self {
        Failure::Game(f)
    }
}

/// A command as the explorer runs it.
struct GameCommand {
    /// Its module.
    module: usize,
    /// `(player, action index)` of each of its labels.
    labels: Vec<(usize, u8)>,
    /// Its guard, flat.
    guard: Guard,
    /// Per update: its probability and its assignments (variable, value).
    updates: Vec<(DExpr, Vec<(usize, AssignKernel)>)>,
    /// The command in the source.
    span: Span,
}

/// An explored state's enabled masks and the distribution of each joint action.
type Row = (Vec<u32>, Vec<Vec<(u32, f64)>>);

/// The players resolved and the commands ready to run.
struct Reader<'p> {
    prog: &'p Program,
    agents: Vec<Agent>,
    /// Each player's name, for diagnostics.
    player_spans: Vec<Span>,
    commands: Vec<GameCommand>,
}

impl<'p> Reader<'p> {
    fn new(file: &ModelFile, prog: &'p Program) -> Result<Self, Fail> {
        let (agents, owner, player_spans) = players(file, prog)?;
        let mut commands = Vec::with_capacity(prog.commands.len());
        for c in &prog.commands {
            let mut labels: Vec<(usize, u8)> = vec![];
            for l in &c.actions {
                let &pl = owner
                    .get(&l.name)
                    .ok_or_else(|| (format!("action `{}` belongs to no player", l.name), l.span))?;
                if labels.iter().any(|&(q, _)| q == pl) {
                    return Err((
                        format!(
                            "a command names two actions of player `{}`",
                            agents[pl].name
                        ),
                        l.span,
                    ));
                }
                // Every owned action is in its owner's list (see `players`).
                let a = agents[pl]
                    .actions
                    .iter()
                    .position(|x| *x == l.name)
                    .unwrap_or(0) as u8;
                labels.push((pl, a));
            }
            let updates = c
                .updates
                .iter()
                .map(|u| {
                    let assigns = u
                        .assigns
                        .iter()
                        .map(|a| (a.var as usize, AssignKernel::new(&a.value)))
                        .collect();
                    (u.prob.clone(), assigns)
                })
                .collect();
            commands.push(GameCommand {
                module: c.module as usize,
                labels,
                guard: Guard::new(&c.guard),
                updates,
                span: c.span,
            });
        }
        Ok(Reader {
            prog,
            agents,
            player_spans,
            commands,
        })
    }

    /// The values of packed state `s`, in variable order.
    fn values(&self, s: &[u64]) -> Vec<i64> {
        let view = Packed(s);
        self.prog
            .vars
            .iter()
            .map(|v| crate::model::prism::expr::StateView::get(&view, &v.vref))
            .collect()
    }

    /// `(x=1, y=0)`: booleans as 0/1, as the tables' state encoders see them.
    fn show(&self, s: &[u64]) -> String {
        let parts: Vec<String> = self
            .prog
            .vars
            .iter()
            .zip(self.values(s))
            .map(|(v, x)| format!("{}={x}", v.name))
            .collect();
        format!("({})", parts.join(", "))
    }

    fn eval_failure(&self, e: EvalError, s: &[u64]) -> Failure {
        Failure::Model(compile::eval_error(&self.prog.src, e, self.show(s)))
    }

    fn explore(&self, max_states: usize) -> Result<Game, Failure> {
        let prog = self.prog;
        let n_agents = self.agents.len();
        let n_modules = prog.modules.len();
        let mut init = vec![0u64; prog.words];
        for v in &prog.vars {
            // `compile_game` refuses `init … endinit`, so every variable
            // has its initial value.
            set(&mut init, v, v.init.unwrap_or(v.low));
        }
        let mut index: HashMap<Vec<u64>, u32> = HashMap::new();
        let mut states: Vec<Vec<u64>> = vec![init.clone()];
        index.insert(init, 0);
        let mut rows: Vec<Row> = vec![];
        let mut queue = VecDeque::from([0u32]);
        while let Some(si) = queue.pop_front() {
            let st = states[si as usize].clone();
            let mut enabled_cmds = vec![];
            for (ci, c) in self.commands.iter().enumerate() {
                if c.guard.eval(&st).map_err(|e| self.eval_failure(e, &st))? {
                    enabled_cmds.push(ci);
                }
            }
            let mut enabled = vec![0u32; n_agents];
            for &ci in &enabled_cmds {
                for &(pl, a) in &self.commands[ci].labels {
                    enabled[pl] |= 1 << a;
                }
            }
            if let Some(pl) = enabled.iter().position(|&m| m == 0) {
                return Err(Failure::Game((
                    format!(
                        "player `{}` has no enabled action in state {}",
                        self.agents[pl].name,
                        self.show(&st)
                    ),
                    self.player_spans[pl],
                )));
            }
            let mut dists = vec![];
            for joint in super::game::joint_actions(&enabled) {
                let dist = self.joint_distribution(&st, &joint, &enabled_cmds, n_modules)?;
                let mut out = Vec::with_capacity(dist.len());
                for (t, pr) in dist {
                    let id = match index.get(&t) {
                        Some(&id) => id,
                        None => {
                            let id = states.len() as u32;
                            if states.len() >= max_states {
                                return Err(Failure::Game((
                                    format!(
                                        "more than {max_states} states (raise the cap with \
                                         `--max-states N`, at most {MAX_STATES})"
                                    ),
                                    Span::default(),
                                )));
                            }
                            index.insert(t.clone(), id);
                            states.push(t);
                            queue.push_back(id);
                            id
                        }
                    };
                    out.push((id, pr));
                }
                dists.push(out);
            }
            rows.push((enabled, dists));
        }
        self.build(&states, &rows)
    }

    /// The successor distribution of `joint` in `st` (before merging equal
    /// successors), `enabled_cmds` being the commands whose guard holds.
    fn joint_distribution(
        &self,
        st: &[u64],
        joint: &[u8],
        enabled_cmds: &[usize],
        n_modules: usize,
    ) -> Result<Vec<(Vec<u64>, f64)>, Failure> {
        let prog = self.prog;
        // The firing command of each module.
        let mut firing: Vec<Option<usize>> = vec![None; n_modules];
        for &ci in enabled_cmds {
            let c = &self.commands[ci];
            if c.labels.iter().all(|&(pl, a)| joint[pl] == a) {
                if firing[c.module].is_some() {
                    return Err(Failure::Game((
                        format!(
                            "module `{}` has two commands for one joint action in state {}",
                            prog.modules[c.module],
                            self.show(st)
                        ),
                        c.span,
                    )));
                }
                firing[c.module] = Some(ci);
            }
        }
        let mut dist: Vec<(Vec<u64>, f64)> = vec![(st.to_vec(), 1.0)];
        for ci in firing.into_iter().flatten() {
            let c = &self.commands[ci];
            let mut next = vec![];
            let mut total = 0.0;
            for (prob, assigns) in &c.updates {
                let pr = prob
                    .eval(&Packed(st))
                    .map_err(|e| self.eval_failure(e, st))?;
                if !(0.0..=1.0 + 1e-12).contains(&pr) {
                    return Err(Failure::Game((
                        format!("probability {pr} outside [0, 1]"),
                        c.span,
                    )));
                }
                total += pr;
                if pr == 0.0 {
                    continue;
                }
                let mut vals = Vec::with_capacity(assigns.len());
                for (vi, k) in assigns {
                    let v = k.eval(st).map_err(|e| self.eval_failure(e, st))?;
                    let var = &prog.vars[*vi];
                    if !(var.low..=var.high).contains(&v) {
                        return Err(Failure::Game((
                            format!(
                                "`{}` would become {v}, outside [{}..{}], in state {}",
                                var.name,
                                var.low,
                                var.high,
                                self.show(st)
                            ),
                            c.span,
                        )));
                    }
                    vals.push((var, v));
                }
                for (base, bp) in &dist {
                    let mut t = base.clone();
                    for &(var, v) in &vals {
                        set(&mut t, var, v);
                    }
                    next.push((t, bp * pr));
                }
            }
            if !crate::model::distribution::sums_to_one(total) {
                return Err(Failure::Game((
                    format!("probabilities sum to {total} in state {}", self.show(st)),
                    c.span,
                )));
            }
            dist = next;
        }
        Ok(dist)
    }

    /// The game of the explored `states` (in id order) and their `rows`.
    fn build(&self, states: &[Vec<u64>], rows: &[Row]) -> Result<Game, Failure> {
        let n = states.len() as u32;
        let mut b = GameBuilder::new(self.agents.clone(), n);
        for (enabled, dists) in rows {
            let mut it = dists.iter();
            b.state(enabled, |_| Ok(it.next().cloned().unwrap_or_default()))
                .map_err(Failure::Multi)?;
        }
        for (lname, x) in &self.prog.labels {
            let mut member = vec![false; n as usize];
            for (i, st) in states.iter().enumerate() {
                member[i] = x.eval(&Packed(st)).map_err(|e| self.eval_failure(e, st))?;
            }
            b.label(lname, |s| member[s as usize]);
        }
        b.initial(vec![0]);
        b.state_names(states.iter().map(|st| self.show(st)).collect());
        // The variables a table's encoder reads; the compiler keeps every
        // range within `i32`, so the values always fit.
        let values: Option<Vec<i32>> = states
            .iter()
            .flat_map(|st| self.values(st).into_iter().map(|x| i32::try_from(x).ok()))
            .collect();
        if let Some(values) = values {
            b.valuations(crate::model::Valuations {
                names: self.prog.vars.iter().map(|v| v.name.clone()).collect(),
                values,
            });
        }
        b.finish().map_err(Failure::Multi)
    }
}

/// Writes value `x` (within the variable's range) into packed state `s`.
fn set(s: &mut [u64], v: &VarInfo, x: i64) {
    let r = &v.vref;
    let field = ((x - r.low) as u64) & r.mask;
    let w = &mut s[r.word as usize];
    *w = (*w & !(r.mask << r.shift)) | (field << r.shift);
}

/// The players as agents, the owner of every action, and each player's
/// name span.
type Players = (Vec<Agent>, HashMap<String, usize>, Vec<Span>);

/// Resolves the `player` blocks: a player owns the actions it lists and
/// those of its modules' commands (in command order) that no other player
/// lists explicitly (a module's multi-action commands also name the other
/// players' actions) and no earlier player owns.
fn players(file: &ModelFile, prog: &Program) -> Result<Players, Fail> {
    let mut owner: HashMap<String, usize> = HashMap::new();
    let mut agents: Vec<Agent> = vec![];
    let mut spans = vec![];
    if file.players.is_empty() {
        return Err((
            "a csg needs `player … endplayer` blocks".into(),
            file.type_span,
        ));
    }
    for (pi, p) in file.players.iter().enumerate() {
        if agents.iter().any(|a| a.name == p.name.name) {
            return Err((
                format!("player `{}` is declared twice", p.name.name),
                p.name.span,
            ));
        }
        let listed_elsewhere = |a: &str| {
            file.players.iter().enumerate().any(|(pj, q)| {
                pj != pi
                    && q.items
                        .iter()
                        .any(|it| matches!(it, PlayerItem::Action(x) if x.name == a))
            })
        };
        let mut actions: Vec<String> = vec![];
        for item in &p.items {
            let (new, span): (Vec<String>, Span) = match item {
                PlayerItem::Action(a) => (vec![a.name.clone()], a.span),
                PlayerItem::Module(m) => {
                    let mi = prog
                        .modules
                        .iter()
                        .position(|n| *n == m.name)
                        .ok_or_else(|| (format!("`{}` is not a module", m.name), m.span))?;
                    let mut acts: Vec<String> = vec![];
                    for c in prog.commands.iter().filter(|c| c.module as usize == mi) {
                        for l in &c.actions {
                            if !acts.contains(&l.name) && !owner.contains_key(&l.name) {
                                acts.push(l.name.clone());
                            }
                        }
                    }
                    acts.retain(|a| !listed_elsewhere(a));
                    (acts, m.span)
                }
            };
            for a in new {
                if let Some(&other) = owner.get(&a) {
                    if other != pi {
                        return Err((format!("action `{a}` belongs to two players"), span));
                    }
                    continue;
                }
                owner.insert(a.clone(), pi);
                actions.push(a);
            }
        }
        if actions.is_empty() || actions.len() > MAX_AGENT_ACTIONS {
            return Err((
                format!(
                    "player `{}` has {} actions (1 to {MAX_AGENT_ACTIONS})",
                    p.name.name,
                    actions.len()
                ),
                p.name.span,
            ));
        }
        agents.push(Agent {
            name: p.name.name.clone(),
            actions,
        });
        spans.push(p.name.span);
    }
    Ok((agents, owner, spans))
}

#[cfg(test)]
mod tests {
    use super::*;

    const COORD: &str = r#"
csg
player a  ma endplayer
player b  mb endplayer
module ma
  [aL] true -> true;
  [aR] true -> true;
endmodule
module mb
  [bL] true -> true;
  [bR] true -> true;
endmodule
module road
  s : [0..3] init 0;
  [aL,bL] s=0 -> (s'=1);
  [aR,bR] s=0 -> (s'=2);
  [aL,bR] s=0 -> (s'=3);
  [aR,bL] s=0 -> 0.5:(s'=3) + 0.5:(s'=0);
  [aL] s=1 | s=2 -> (s'=0);
  [aR] s=1 | s=2 -> (s'=0);
endmodule
label "crash" = s=3;
"#;

    #[test]
    fn reads_players_actions_and_joint_commands() {
        let g = parse("coord.prism", COORD).unwrap();
        assert_eq!(g.agents[0].actions, vec!["aL", "aR"]);
        assert_eq!(g.agents[1].actions, vec!["bL", "bR"]);
        assert_eq!(g.num_states, 4);
        let names = g.state_names.clone().unwrap();
        let crash = names.iter().position(|n| n == "(s=3)").unwrap() as u32;
        for s in 0..4 {
            assert_eq!(g.label("crash").unwrap().contains(s), s == crash);
        }
        // (aR, bL) in s=0: crash or back, one half each.
        let c = crate::multi::certificate::find_choice(&g, 0, &[1, 0]).unwrap();
        let mut d: Vec<(u32, f64)> = g.transitions(c).map(|t| (g.succ[t], g.prob[t])).collect();
        d.sort_by_key(|x| x.0);
        assert_eq!(d, vec![(0, 0.5), (crash, 0.5)]);
        g.validate().unwrap();
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let text = format!(
            "csg\nconst int X = {}1{};",
            "(".repeat(100_000),
            ")".repeat(100_000)
        );
        match parse("deep.prism", &text) {
            Err(MultiError::Prism(e)) => assert!(e.to_string().contains("deeper"), "{e}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn errors_point_at_the_source() {
        let bad = COORD.replace("s : [0..3] init 0;", "s : [0..2] init 0;");
        match parse("coord.prism", &bad) {
            Err(MultiError::Csg(e)) => {
                assert!(e.message.contains("outside [0..2]"), "{}", e.message);
                let at = e.span.offset();
                assert!(bad[at..].starts_with("[aL,bR]"), "{}", &bad[at..]);
            }
            other => panic!("{other:?}"),
        }
        match parse(
            "x.prism",
            "csg\nplayer p m endplayer\nmodule m x : [0..1] init 0; [a] x=0 -> (y'=1); endmodule",
        ) {
            Err(MultiError::Prism(e)) => {
                assert!(e.to_string().contains("`y`"), "{e}")
            }
            other => panic!("{other:?}"),
        }
    }
}
