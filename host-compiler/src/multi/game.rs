//! Concurrent stochastic games with joint actions, in compressed sparse rows.
//!
//! In every state each agent `i` has a non-empty set `E_i(s)` of enabled
//! actions, and every joint action of `∏_i E_i(s)` is a choice with its own
//! distribution over successors. The choices of a state are stored in
//! lexicographic order of the joint action (agent 0 varies slowest), so
//! "the choices of `s`" and "the joint actions of `∏ E_i(s)`" are the same
//! list and no joint action is ever missing: the quantifiers of the
//! controllable predecessor range over exactly these.

use crate::model::{distribution, Label};

use super::MultiError;

/// The largest number of actions of one agent (one bit each in a `u32`).
pub const MAX_AGENT_ACTIONS: usize = 32;

/// An agent (player) of a game.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Agent {
    /// The agent's name.
    pub name: String,
    /// The agent's action names; action `a` of the agent is `actions[a]`.
    pub actions: Vec<String>,
}

/// A labelled concurrent stochastic game.
///
/// Choices of state `s` are `state_choices[s]..state_choices[s + 1]`; choice
/// `c` plays the joint action `choice_joint[c * n .. (c + 1) * n]` (one
/// action index per agent, `n` agents) and its successors are
/// `choice_trans[c]..choice_trans[c + 1]` into `succ` / `prob`.
#[derive(Debug, Clone, PartialEq)]
pub struct Game {
    /// Number of states.
    pub num_states: u32,
    /// Initial states.
    pub initial: Vec<u32>,
    /// The agents, in the order of the joint action's components.
    pub agents: Vec<Agent>,
    /// `enabled[s * n + i]`: bit mask of the actions agent `i` may play in `s`.
    pub enabled: Vec<u32>,
    /// Choice ranges per state (`num_states + 1` entries).
    pub state_choices: Vec<u32>,
    /// The joint action of each choice, `n` entries per choice.
    pub choice_joint: Vec<u8>,
    /// Transition ranges per choice (`choices + 1` entries).
    pub choice_trans: Vec<u32>,
    /// Successor of each transition.
    pub succ: Vec<u32>,
    /// Probability of each transition.
    pub prob: Vec<f64>,
    /// State labels.
    pub labels: Vec<Label>,
    /// Optional human-readable state names (for diagnostics).
    pub state_names: Option<Vec<String>>,
    /// The state variables' values, when the game has variables (PRISM-games
    /// models, the platoon's local view): what a table's state encoder reads.
    pub valuations: Option<crate::model::Valuations>,
}

impl Game {
    /// Number of agents.
    pub fn num_agents(&self) -> usize {
        self.agents.len()
    }

    /// Number of choices (joint actions over all states).
    pub fn num_choices(&self) -> usize {
        self.choice_trans.len().saturating_sub(1)
    }

    /// Number of transitions.
    pub fn num_transitions(&self) -> usize {
        self.succ.len()
    }

    /// The choice range of state `s`.
    pub fn choices(&self, s: u32) -> std::ops::Range<usize> {
        self.state_choices[s as usize] as usize..self.state_choices[s as usize + 1] as usize
    }

    /// The transition range of choice `c`.
    pub fn transitions(&self, c: usize) -> std::ops::Range<usize> {
        self.choice_trans[c] as usize..self.choice_trans[c + 1] as usize
    }

    /// The joint action of choice `c`.
    pub fn joint(&self, c: usize) -> &[u8] {
        let n = self.num_agents();
        &self.choice_joint[c * n..(c + 1) * n]
    }

    /// The enabled-action mask of agent `i` in state `s`.
    pub fn enabled(&self, s: u32, i: usize) -> u32 {
        self.enabled[s as usize * self.num_agents() + i]
    }

    /// The label called `name`.
    pub fn label(&self, name: &str) -> Option<&Label> {
        self.labels.iter().find(|l| l.name == name)
    }

    /// The index of the agent called `name`.
    pub fn agent_index(&self, name: &str) -> Option<usize> {
        self.agents.iter().position(|a| a.name == name)
    }

    /// A readable name of state `s`.
    pub fn state_name(&self, s: u32) -> String {
        match &self.state_names {
            Some(names) => names
                .get(s as usize)
                .cloned()
                .unwrap_or_else(|| s.to_string()),
            None => s.to_string(),
        }
    }

    /// A readable joint action, `A=L, B=R`.
    pub fn joint_name(&self, joint: &[u8]) -> String {
        joint
            .iter()
            .zip(&self.agents)
            .map(|(&a, agent)| {
                let name = agent.actions.get(a as usize).map_or("?", |s| s.as_str());
                format!("{}={}", agent.name, name)
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Checks every structural invariant the algorithms index without
    /// further checks: CSR monotonicity and sizes, non-empty enabled sets,
    /// choices listing exactly `∏ E_i(s)` in lexicographic order,
    /// successors in range, distributions summing to 1.
    pub fn validate(&self) -> Result<(), MultiError> {
        let bad = |m: String| Err(MultiError::Malformed(m));
        let n = self.num_agents();
        let ns = self.num_states as usize;
        if n == 0 {
            return bad("a game needs at least one agent".into());
        }
        for a in &self.agents {
            if a.actions.is_empty() || a.actions.len() > MAX_AGENT_ACTIONS {
                return bad(format!(
                    "agent `{}` has {} actions (1 to {MAX_AGENT_ACTIONS} supported)",
                    a.name,
                    a.actions.len()
                ));
            }
        }
        if self.initial.is_empty() {
            return bad("the game has no initial state".into());
        }
        if self.initial.iter().any(|&s| s as usize >= ns) {
            return bad("an initial state is out of range".into());
        }
        if self.enabled.len() != ns * n {
            return bad("`enabled` must have num_states × agents entries".into());
        }
        if self.state_choices.len() != ns + 1 || self.state_choices.first() != Some(&0) {
            return bad("state_choices must have num_states + 1 entries starting at 0".into());
        }
        let nc = *self.state_choices.last().unwrap_or(&0) as usize;
        if self.choice_trans.len() != nc + 1
            || self.choice_joint.len() != nc * n
            || self.choice_trans.first() != Some(&0)
        {
            return bad("choice arrays do not match state_choices".into());
        }
        if self.state_choices.windows(2).any(|w| w[0] > w[1])
            || self.choice_trans.windows(2).any(|w| w[0] >= w[1])
        {
            return bad("choice ranges are not monotone (or a choice has no successor)".into());
        }
        let nt = self.choice_trans[nc] as usize;
        if self.succ.len() != nt || self.prob.len() != nt {
            return bad("transition arrays do not match choice_trans".into());
        }
        if self.succ.iter().any(|&t| t as usize >= ns) {
            return bad("a successor is out of range".into());
        }
        if let Some(t) = self.prob.iter().position(|&p| !(p > 0.0 && p <= 1.0)) {
            // Name the state and joint action (the readers refuse such
            // games with their own diagnostics first).
            let c = self.choice_trans.partition_point(|&x| x as usize <= t) - 1;
            let s = self.state_choices.partition_point(|&x| x as usize <= c) - 1;
            return bad(format!(
                "the transition of ({}) in state {} to state {} has probability {}, not in (0, 1]",
                self.joint_name(self.joint(c)),
                self.state_name(s as u32),
                self.succ[t],
                self.prob[t]
            ));
        }
        for s in 0..self.num_states {
            let masks: Vec<u32> = (0..n).map(|i| self.enabled(s, i)).collect();
            for (i, &m) in masks.iter().enumerate() {
                let k = self.agents[i].actions.len();
                let all = if k == 32 { u32::MAX } else { (1u32 << k) - 1 };
                if m == 0 || m & !all != 0 {
                    return bad(format!(
                        "agent `{}` has no valid enabled action in state {}",
                        self.agents[i].name,
                        self.state_name(s)
                    ));
                }
            }
            let expected = joint_actions(&masks);
            let range = self.choices(s);
            if range.len() != expected.len() {
                return bad(format!(
                    "state {} has {} choices but its enabled sets give {} joint actions",
                    self.state_name(s),
                    range.len(),
                    expected.len()
                ));
            }
            for (c, want) in range.zip(&expected) {
                if self.joint(c) != want.as_slice() {
                    return bad(format!(
                        "the choices of state {} are not the joint actions of its enabled sets in order",
                        self.state_name(s)
                    ));
                }
                let sum: f64 = self.transitions(c).map(|t| self.prob[t]).sum();
                if !distribution::sums_to_one(sum) {
                    return bad(format!(
                        "the distribution of ({}) in state {} sums to {sum}",
                        self.joint_name(want),
                        self.state_name(s)
                    ));
                }
            }
        }
        for l in &self.labels {
            if l.bits.len() != ns.div_ceil(64) {
                return bad(format!("label `{}` has the wrong number of words", l.name));
            }
        }
        Ok(())
    }
}

/// All joint actions of the enabled masks `masks[i]`, in lexicographic
/// order (component 0 varies slowest).
pub fn joint_actions(masks: &[u32]) -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = vec![Vec::new()];
    for &m in masks {
        let mut next = Vec::with_capacity(out.len() * m.count_ones() as usize);
        for prefix in &out {
            for a in bits(m) {
                let mut t = prefix.clone();
                t.push(a);
                next.push(t);
            }
        }
        out = next;
    }
    out
}

/// The set bits of `m`, in increasing order.
pub fn bits(m: u32) -> impl Iterator<Item = u8> {
    (0..32u8).filter(move |&a| (m >> a) & 1 == 1)
}

/// Builds a [`Game`] state by state.
///
/// Call [`GameBuilder::state`] once per state in index order, giving each
/// agent's enabled mask and a function that yields the distribution of
/// every joint action; labels are set with [`GameBuilder::label`].
#[derive(Debug, Clone)]
pub struct GameBuilder {
    game: Game,
}

impl GameBuilder {
    /// A builder for a game with these agents and `num_states` states.
    pub fn new(agents: Vec<Agent>, num_states: u32) -> Self {
        GameBuilder {
            game: Game {
                num_states,
                initial: Vec::new(),
                agents,
                enabled: Vec::new(),
                state_choices: vec![0],
                choice_joint: Vec::new(),
                choice_trans: vec![0],
                succ: Vec::new(),
                prob: Vec::new(),
                labels: Vec::new(),
                state_names: None,
                valuations: None,
            },
        }
    }

    /// Adds the next state: `enabled[i]` is agent `i`'s enabled mask and
    /// `dist(joint)` the successor distribution of a joint action (pairs of
    /// successor and probability; equal successors are merged and the result rescaled to sum to 1, see
    /// [`distribution::merge_and_renormalise`]; the caller checked the sum).
    pub fn state<F>(&mut self, enabled: &[u32], mut dist: F) -> Result<(), MultiError>
    where
        F: FnMut(&[u8]) -> Result<Vec<(u32, f64)>, MultiError>,
    {
        let g = &mut self.game;
        g.enabled.extend_from_slice(enabled);
        for joint in joint_actions(enabled) {
            let mut d = dist(&joint)?;
            distribution::merge_and_renormalise(&mut d);
            for (t, p) in d {
                g.succ.push(t);
                g.prob.push(p);
            }
            g.choice_joint.extend_from_slice(&joint);
            g.choice_trans.push(g.succ.len() as u32);
        }
        g.state_choices.push(g.choice_trans.len() as u32 - 1);
        Ok(())
    }

    /// Adds a label from a membership predicate over state indices.
    pub fn label(&mut self, name: &str, member: impl Fn(u32) -> bool) {
        let n = self.game.num_states;
        let mut bits = vec![0u64; (n as usize).div_ceil(64)];
        for s in 0..n {
            if member(s) {
                bits[s as usize / 64] |= 1 << (s % 64);
            }
        }
        self.game.labels.push(Label {
            name: name.to_string(),
            bits,
        });
    }

    /// Sets the initial states.
    pub fn initial(&mut self, initial: Vec<u32>) {
        self.game.initial = initial;
    }

    /// Sets readable state names.
    pub fn state_names(&mut self, names: Vec<String>) {
        self.game.state_names = Some(names);
    }

    /// Sets the state variables' values (`names.len()` values per state).
    pub fn valuations(&mut self, valuations: crate::model::Valuations) {
        self.game.valuations = Some(valuations);
    }

    /// The finished game, validated.
    pub fn finish(self) -> Result<Game, MultiError> {
        if self.game.state_choices.len() != self.game.num_states as usize + 1 {
            return Err(MultiError::Malformed(format!(
                "{} of {} states were added",
                self.game.state_choices.len() - 1,
                self.game.num_states
            )));
        }
        self.game.validate()?;
        Ok(self.game)
    }
}
