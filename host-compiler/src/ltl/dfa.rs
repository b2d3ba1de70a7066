//! The deterministic finite automaton of a formula's bad prefixes.

/// A complete DFA over the letters `2^AP`, with the alphabet compressed into
/// letter classes.
///
/// A letter is a bit set over [`Dfa::aps`]: bit `i` is set iff `aps[i]`
/// holds. A state is bad iff the word read so far is a bad prefix of the
/// formula; bad states are closed under every letter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dfa {
    /// The atomic propositions, sorted; letter bit `i` stands for `aps[i]`.
    pub aps: Vec<String>,
    /// Number of states.
    pub num_states: u32,
    /// The initial state (before any letter).
    pub initial: u32,
    /// `bad[q]`: whether `q` is reached exactly by bad prefixes.
    pub bad: Vec<bool>,
    /// Number of letter classes.
    pub num_classes: u32,
    /// `delta[q * num_classes + c]`: the successor of `q` on any letter of class `c`.
    pub delta: Vec<u32>,
    /// Maps letters to classes.
    pub classes: LetterClasses,
}

/// The partition of the letters `2^AP` into classes of letters on which
/// every state behaves the same.
///
/// Each class is a disjunction of cubes; a cube is `(care, value)`: a letter
/// `l` is in the cube iff `l & care == value`. The cubes of all classes are
/// disjoint and cover every letter, so classifying needs no `2^|AP|` table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LetterClasses {
    /// `cubes[c]`: the cubes of class `c`.
    pub cubes: Vec<Vec<(u64, u64)>>,
}

impl LetterClasses {
    /// The class of `letter`.
    pub fn class_of(&self, letter: u64) -> u32 {
        for (c, cubes) in self.cubes.iter().enumerate() {
            if cubes.iter().any(|&(care, value)| letter & care == value) {
                return c as u32;
            }
        }
        // The cubes cover all letters by construction; class 0 is a
        // harmless answer for a malformed value, not a panic.
        0
    }
}

impl Dfa {
    /// The class of `letter`.
    pub fn class_of(&self, letter: u64) -> u32 {
        self.classes.class_of(letter)
    }

    /// The successor of `q` on `letter`.
    pub fn step(&self, q: u32, letter: u64) -> u32 {
        self.delta[(q * self.num_classes + self.class_of(letter)) as usize]
    }

    /// Whether the word (a sequence of letters) is a bad prefix.
    pub fn is_bad_prefix(&self, word: &[u64]) -> bool {
        let q = word.iter().fold(self.initial, |q, &l| self.step(q, l));
        self.bad[q as usize]
    }
}
