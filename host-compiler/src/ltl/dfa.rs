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

    /// The minimal DFA of `G !label`: state 0 (no `label` seen yet) and
    /// the bad sink 1, one proposition and two letter classes.
    pub fn avoid(label: &str) -> Dfa {
        Dfa::avoid_sorted(vec![label.to_string()])
    }

    /// The two-state DFA of the invariant `G ¬(l_1 ∨ … ∨ l_k)` over the
    /// propositions `labels` (sorted and deduplicated), built directly so
    /// that "never enter these labels" needs no LTL front end. The error
    /// says why there is none: no label, or more than 64.
    pub fn avoid_any<S: AsRef<str>>(labels: &[S]) -> Result<Dfa, String> {
        let mut aps: Vec<String> = labels.iter().map(|l| l.as_ref().to_string()).collect();
        aps.sort();
        aps.dedup();
        if aps.is_empty() {
            return Err("no label to avoid was given".into());
        }
        if aps.len() > 64 {
            return Err(format!(
                "{} propositions; at most 64 are supported",
                aps.len()
            ));
        }
        Ok(Dfa::avoid_sorted(aps))
    }

    /// [`Self::avoid_any`] of 1 to 64 sorted, distinct propositions.
    ///
    /// State 0 is safe, state 1 the bad sink. Letter class 0 holds the
    /// letters with none of the propositions, class 1 the others: cube `i`
    /// of class 1 is "bit `i` set and bits `< i` clear", so the cubes are
    /// disjoint and cover every letter with some bit set, as
    /// [`LetterClasses`] requires.
    fn avoid_sorted(aps: Vec<String>) -> Dfa {
        let all = if aps.len() >= 64 {
            u64::MAX
        } else {
            (1u64 << aps.len()) - 1
        };
        let class1 = (0..aps.len().min(64))
            .map(|i| (((1u64 << i) << 1).wrapping_sub(1), 1u64 << i))
            .collect();
        Dfa {
            aps,
            num_states: 2,
            initial: 0,
            bad: vec![false, true],
            num_classes: 2,
            delta: vec![0, 1, 1, 1],
            classes: LetterClasses {
                cubes: vec![vec![(all, 0)], class1],
            },
        }
    }

    /// Checks the arrays that the product constructions index without
    /// further checks: at least one state and one class, `bad` and `delta`
    /// of the right lengths, the initial state, every successor and the
    /// number of classes in range. The error says which part is wrong.
    pub fn validate(&self) -> Result<(), &'static str> {
        let q = self.num_states as usize;
        let c = self.num_classes as usize;
        if q == 0
            || c == 0
            || self.bad.len() != q
            || self.delta.len() != q * c
            || self.initial as usize >= q
        {
            return Err("DFA arrays do not match its dimensions");
        }
        if self.delta.iter().any(|&t| t as usize >= q) || self.classes.cubes.len() != c {
            return Err("DFA transition or class out of range");
        }
        Ok(())
    }
}
