//! The reachable product `G ⊗ D` of a game and a bad-prefix DFA.
//!
//! Same conventions and layout as the single-agent product
//! ([`crate::synth::product`]): a product state `(s, q)` has `q` after
//! reading `L(s)`, the initial states are `(s0, δ(q0, L(s0)))`, bad product
//! states are absorbing and not expanded, and the successors of `p = (s, q)`
//! are one block in the order of the game's transitions of `s`, so game
//! transition `t` of `s` is product transition
//! `trans_start[p] + (t - first_trans(s))`.

use crate::ltl::Dfa;

use super::game::Game;
use super::spec::{state_classes, validate_dfa};
use super::MultiError;

/// Marks an unvisited `(s, q)` in [`GameProduct::index`].
pub const UNVISITED: u32 = u32::MAX;

/// The reachable product of a game and a DFA.
#[derive(Debug, Clone, Default)]
pub struct GameProduct {
    /// Number of DFA states `Q`.
    pub dfa_states: u32,
    /// Letter class of every game state.
    pub state_class: Vec<u32>,
    /// Game state of each product state.
    pub game_state: Vec<u32>,
    /// DFA state of each product state.
    pub dfa_state: Vec<u32>,
    /// Whether each product state's DFA state is bad.
    pub bad: Vec<bool>,
    /// Successor block ranges (`num_states + 1` entries); empty for bad states.
    pub trans_start: Vec<u32>,
    /// Product successor of each product transition.
    pub succ: Vec<u32>,
    /// The product state of each initial game state.
    pub initial: Vec<u32>,
    /// Dense map `s * Q + q` to the product state, or [`UNVISITED`].
    pub index: Vec<u32>,
}

/// The first transition index of game state `s`.
pub fn first_trans(game: &Game, s: u32) -> usize {
    game.choice_trans[game.state_choices[s as usize] as usize] as usize
}

impl GameProduct {
    /// Explores the product reachable from the game's initial states,
    /// breadth first. Validates the game and the DFA first.
    pub fn explore(game: &Game, dfa: &Dfa) -> Result<GameProduct, MultiError> {
        game.validate()?;
        validate_dfa(dfa)?;
        let state_class = state_classes(game, dfa)?;
        let q_n = dfa.num_states as usize;
        let c_n = dfa.num_classes as usize;
        let cells = (game.num_states as usize)
            .checked_mul(q_n)
            .filter(|&n| n < UNVISITED as usize)
            .ok_or_else(|| MultiError::TooLarge("game states × DFA states exceed 2^32".into()))?;
        let mut p = GameProduct {
            dfa_states: dfa.num_states,
            index: vec![UNVISITED; cells],
            trans_start: vec![0],
            ..Default::default()
        };
        let visit = |p: &mut GameProduct, s: u32, q: u32| -> u32 {
            let cell = s as usize * q_n + q as usize;
            if p.index[cell] != UNVISITED {
                return p.index[cell];
            }
            let id = p.game_state.len() as u32;
            p.index[cell] = id;
            p.game_state.push(s);
            p.dfa_state.push(q);
            p.bad.push(dfa.bad[q as usize]);
            id
        };
        for &s0 in &game.initial {
            let q = dfa.delta[dfa.initial as usize * c_n + state_class[s0 as usize] as usize];
            let id = visit(&mut p, s0, q);
            p.initial.push(id);
        }
        // Breadth first: ids are assigned in visiting order, so the queue is
        // the id range itself.
        let mut next = 0usize;
        while next < p.game_state.len() {
            let (s, q) = (p.game_state[next], p.dfa_state[next]);
            if !p.bad[next] {
                let (lo, hi) = (first_trans(game, s), first_trans(game, s + 1));
                let row = q as usize * c_n;
                for t in lo..hi {
                    let s2 = game.succ[t];
                    let q2 = dfa.delta[row + state_class[s2 as usize] as usize];
                    let id = visit(&mut p, s2, q2);
                    p.succ.push(id);
                }
                if p.succ.len() >= u32::MAX as usize {
                    return Err(MultiError::TooLarge(
                        "more than 2^32 product transitions".into(),
                    ));
                }
            }
            p.trans_start.push(p.succ.len() as u32);
            next += 1;
        }
        p.state_class = state_class;
        Ok(p)
    }

    /// Number of reachable product states.
    pub fn num_states(&self) -> u32 {
        self.game_state.len() as u32
    }

    /// The product state `(s, q)`, if reachable.
    pub fn id(&self, s: u32, q: u32) -> Option<u32> {
        if q >= self.dfa_states {
            return None;
        }
        let cell = (s as usize).checked_mul(self.dfa_states as usize)? + q as usize;
        match self.index.get(cell) {
            Some(&id) if id != UNVISITED => Some(id),
            _ => None,
        }
    }

    /// The product successors of game choice `c` taken in product state `p`
    /// (empty for bad, unexpanded states).
    pub fn successors<'a>(
        &'a self,
        game: &'a Game,
        p: u32,
        c: usize,
    ) -> impl Iterator<Item = u32> + 'a {
        let s = self.game_state[p as usize];
        let base = self.trans_start[p as usize] as usize;
        let first = first_trans(game, s);
        let expanded = !self.bad[p as usize];
        game.transitions(c)
            .filter(move |_| expanded)
            .map(move |t| self.succ[base + (t - first)])
    }
}
