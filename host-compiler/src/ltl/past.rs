//! The past-time observer: pure-past formulas and the memory that
//! evaluates them online.
//!
//! A pure-past formula's value at position `i` depends only on the letters
//! `0..=i`. Each temporal past node (`Y φ`, `φ S ψ`) owns one memory bit:
//! for `Y φ` the value of `φ` at the previous position, for `φ S ψ` its own
//! value at the previous position (both `false` before position 0, which
//! makes `Y` false at position 0, `O φ = true S φ` and
//! `H φ = !(true S !φ)`). Given the memory, every past formula at the
//! current position is a Boolean function of the current letter, which the
//! construction substitutes into the future formula.

use rustc_hash::FxHashMap;

use super::formula::{FId, FormulaArena};

/// The id of a past formula in a [`PastArena`].
pub type PId = u32;

/// A node of a pure-past formula.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum PastNode {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A proposition.
    Ap(u32),
    /// Negation.
    Not(PId),
    /// Conjunction.
    And(Vec<PId>),
    /// Disjunction.
    Or(Vec<PId>),
    /// `Y φ` with its memory bit.
    Yesterday(PId, u32),
    /// `φ S ψ` with its memory bit.
    Since(PId, PId, u32),
}

/// The store of past formulas and their memory bits.
#[derive(Debug, Default)]
pub struct PastArena {
    nodes: Vec<PastNode>,
    masks: Vec<u64>,
    ids: FxHashMap<PastNode, PId>,
    /// `bits[k]`: the temporal node owning memory bit `k`.
    pub bits: Vec<PId>,
}

/// Most temporal past nodes per formula (one memory bit each).
pub const MAX_PAST_BITS: usize = 64;

impl PastArena {
    /// Interns `n`; `None` when a new temporal node would exceed [`MAX_PAST_BITS`].
    pub fn intern(&mut self, n: PastNode) -> Option<PId> {
        if let Some(&id) = self.ids.get(&n) {
            return Some(id);
        }
        let id = self.nodes.len() as PId;
        let mask = match &n {
            PastNode::True | PastNode::False | PastNode::Ap(_) => 0,
            PastNode::Not(a) => self.masks[*a as usize],
            PastNode::And(v) | PastNode::Or(v) => {
                v.iter().fold(0, |m, a| m | self.masks[*a as usize])
            }
            PastNode::Yesterday(..) | PastNode::Since(..) => 0,
        };
        self.nodes.push(n.clone());
        self.masks.push(mask);
        self.ids.insert(n, id);
        Some(id)
    }

    /// Interns `Y a` with a fresh memory bit (or the existing node).
    pub fn yesterday(&mut self, a: PId) -> Option<PId> {
        self.temporal(|bit| PastNode::Yesterday(a, bit), &[a])
    }

    /// Interns `a S b` with a fresh memory bit (or the existing node).
    pub fn since(&mut self, a: PId, b: PId) -> Option<PId> {
        self.temporal(|bit| PastNode::Since(a, b, bit), &[a, b])
    }

    fn temporal(&mut self, make: impl Fn(u32) -> PastNode, args: &[PId]) -> Option<PId> {
        // The bit is part of the node, so look the node up by its operands
        // first: an existing node keeps its bit.
        for (k, &owner) in self.bits.iter().enumerate() {
            if self.nodes[owner as usize] == make(k as u32) {
                return Some(owner);
            }
        }
        if self.bits.len() >= MAX_PAST_BITS {
            return None;
        }
        let bit = self.bits.len() as u32;
        let id = self.nodes.len() as PId;
        let mask = args
            .iter()
            .fold(1u64 << bit, |m, a| m | self.masks[*a as usize]);
        let n = make(bit);
        self.nodes.push(n.clone());
        self.masks.push(mask);
        self.ids.insert(n, id);
        self.bits.push(id);
        Some(id)
    }

    /// The memory bits that formula `p` reads (transitively).
    pub fn mask(&self, p: PId) -> u64 {
        self.masks[p as usize]
    }

    /// Number of past formulas.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether there are no past formulas.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The value of `p` at the current position as a Boolean formula over
    /// the current letter, given the memory `mem`.
    pub fn value(
        &self,
        p: PId,
        mem: u64,
        arena: &mut FormulaArena,
        memo: &mut FxHashMap<PId, FId>,
    ) -> FId {
        if let Some(&v) = memo.get(&p) {
            return v;
        }
        let v = match &self.nodes[p as usize] {
            PastNode::True => FormulaArena::TRUE,
            PastNode::False => FormulaArena::FALSE,
            PastNode::Ap(a) => arena.lit(*a, true),
            PastNode::Not(a) => {
                let x = self.value(*a, mem, arena, memo);
                arena.negate_boolean(x)
            }
            PastNode::And(v) => {
                let xs: Vec<FId> = v.iter().map(|&a| self.value(a, mem, arena, memo)).collect();
                arena.and(xs)
            }
            PastNode::Or(v) => {
                let xs: Vec<FId> = v.iter().map(|&a| self.value(a, mem, arena, memo)).collect();
                arena.or(xs)
            }
            PastNode::Yesterday(_, bit) => constant(mem >> bit & 1 == 1),
            PastNode::Since(a, b, bit) => {
                let (xa, xb) = (
                    self.value(*a, mem, arena, memo),
                    self.value(*b, mem, arena, memo),
                );
                let stay = arena.and([xa, constant(mem >> bit & 1 == 1)]);
                arena.or([xb, stay])
            }
        };
        memo.insert(p, v);
        v
    }

    /// The new value of memory bit `k` (a Boolean formula over the current
    /// letter) given the memory `mem`.
    pub fn update(
        &self,
        k: u32,
        mem: u64,
        arena: &mut FormulaArena,
        memo: &mut FxHashMap<PId, FId>,
    ) -> FId {
        let owner = self.bits[k as usize];
        match &self.nodes[owner as usize] {
            PastNode::Yesterday(a, _) => self.value(*a, mem, arena, memo),
            _ => self.value(owner, mem, arena, memo),
        }
    }
}

fn constant(b: bool) -> FId {
    if b {
        FormulaArena::TRUE
    } else {
        FormulaArena::FALSE
    }
}
