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
use crate::synth::product::{explore_reachable, Overflow};
use crate::synth::NoProgress;

use super::game::Game;
use super::spec::state_classes;
use super::MultiError;

/// Marks an unvisited `(s, q)` in [`GameProduct::index`] (the same marker as
/// the single-agent product's, whose exploration this one shares).
pub use crate::synth::product::UNVISITED;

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
        // One message for every malformation, as the game front end has
        // always reported it.
        dfa.validate()
            .map_err(|_| MultiError::Malformed("DFA arrays do not match its dimensions".into()))?;
        let state_class = state_classes(game, dfa)?;
        let mut r = explore_reachable(
            game.num_states,
            &game.initial,
            |s| first_trans(game, s),
            &game.succ,
            dfa,
            &state_class,
            false,
            &mut NoProgress,
        )
        .map_err(|e| {
            MultiError::TooLarge(match e {
                Overflow::Cells => "game states × DFA states exceed 2^32".into(),
                Overflow::Transitions => "more than 2^32 product transitions".into(),
            })
        })?;
        let (succ, index) = r.take_stored();
        Ok(GameProduct {
            dfa_states: dfa.num_states,
            state_class,
            game_state: r.model_state,
            dfa_state: r.dfa_state,
            bad: r.bad,
            trans_start: r.trans_start,
            succ,
            initial: r.initial,
            index,
        })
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
