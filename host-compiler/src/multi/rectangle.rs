//! Safe rectangles: per-agent local masks `M_i` with `∏ M_i ⊆ W`.
//!
//! The coalition's winning tuples `W ⊆ ∏_{i∈C} E_i` in one state need not be
//! a product set: the seed's example `W = {(L,L), (R,R)}` projects to
//! `{L,R} × {L,R}`, which contains the colliding `(L,R)`. Agents that choose
//! independently from their own masks are only safe when every combination
//! is winning, so the masks must form a rectangle inside `W`.
//!
//! [`best_rectangle`] returns a rectangle with every `M_i` non-empty that is
//! *maximal* (no `M_i` can grow) and, when the search is exact, of largest
//! product size `∏ |M_i|` (a largest one is always maximal, since growing any
//! non-empty factor grows the product).
//!
//! * **Exact** when `∏_{k<last} (2^{|E_k|} - 1) ≤` [`EXACT_BUDGET`]: every
//!   combination of non-empty masks of all agents but the last is tried;
//!   the last agent's mask is then determined (the actions compatible with
//!   the whole prefix), so the search covers all rectangles.
//! * **Greedy** otherwise: from each of up to [`GREEDY_SEEDS`] winning
//!   tuples, actions are added in index order while the rectangle stays in
//!   `W`, until none can be added. The result is maximal and contains its
//!   seed; its size is at least 1 and at least that of the largest
//!   "line" through any tried seed, but no optimality is claimed.

/// Largest number of prefix mask combinations of the exact search.
pub const EXACT_BUDGET: u64 = 1 << 14;

/// Number of seeds the greedy search tries.
pub const GREEDY_SEEDS: usize = 256;

/// A rectangle inside a set of winning tuples, in *rank* space: agent `k`'s
/// actions are its enabled actions numbered `0..r_k`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rectangle {
    /// Rank mask of each agent.
    pub masks: Vec<u32>,
    /// Whether the search was exact (the product size is the largest).
    pub exact: bool,
}

impl Rectangle {
    /// The product size `∏ |M_k|`.
    pub fn size(&self) -> u64 {
        self.masks.iter().map(|m| m.count_ones() as u64).product()
    }
}

/// The winning tuples of one state: `radix[k] = r_k` and `member[idx]` for
/// the mixed-radix index of a tuple of ranks (agent 0 slowest).
#[derive(Debug, Clone)]
pub struct TupleSet {
    /// Number of enabled actions of each agent.
    pub radix: Vec<u32>,
    /// Membership of every tuple.
    pub member: Vec<bool>,
}

impl TupleSet {
    fn index(&self, tuple: &[u32]) -> usize {
        tuple
            .iter()
            .zip(&self.radix)
            .fold(0usize, |acc, (&a, &r)| acc * r as usize + a as usize)
    }

    /// Whether every tuple of `∏ masks` is a member.
    pub fn contains_rectangle(&self, masks: &[u32]) -> bool {
        let mut tuple = vec![0u32; masks.len()];
        self.all_in(masks, 0, &mut tuple)
    }

    fn all_in(&self, masks: &[u32], k: usize, tuple: &mut Vec<u32>) -> bool {
        if k == masks.len() {
            return self.member[self.index(tuple)];
        }
        for a in 0..self.radix[k] {
            if (masks[k] >> a) & 1 == 1 {
                tuple[k] = a;
                if !self.all_in(masks, k + 1, tuple) {
                    return false;
                }
            }
        }
        true
    }

    /// The projection of the set on each agent (`π_k(W)`).
    pub fn projection(&self) -> Vec<u32> {
        let n = self.radix.len();
        let mut out = vec![0u32; n];
        for (idx, _) in self.member.iter().enumerate().filter(|(_, &m)| m) {
            let mut rest = idx;
            for k in (0..n).rev() {
                let r = self.radix[k] as usize;
                out[k] |= 1 << (rest % r);
                rest /= r;
            }
        }
        out
    }
}

/// A maximal rectangle of largest size found (see the module docs), or
/// `None` when `set` has no member.
pub fn best_rectangle(set: &TupleSet) -> Option<Rectangle> {
    if !set.member.iter().any(|&m| m) || set.radix.is_empty() {
        return None;
    }
    let n = set.radix.len();
    let combos = set.radix[..n - 1]
        .iter()
        .try_fold(1u64, |acc, &r| acc.checked_mul((1u64 << r) - 1));
    match combos {
        Some(c) if c <= EXACT_BUDGET => Some(exact(set)),
        _ => Some(greedy(set)),
    }
}

fn exact(set: &TupleSet) -> Rectangle {
    let n = set.radix.len();
    let last = set.radix[n - 1];
    let mut prefix = vec![1u32; n - 1];
    let mut best: Option<(u64, Vec<u32>)> = None;
    loop {
        // The last agent's mask: actions compatible with the whole prefix.
        let mut masks = prefix.clone();
        masks.push(0);
        let mut m_last = 0u32;
        for b in 0..last {
            masks[n - 1] = 1 << b;
            if set.contains_rectangle(&masks) {
                m_last |= 1 << b;
            }
        }
        if m_last != 0 {
            masks[n - 1] = m_last;
            let size: u64 = masks.iter().map(|m| m.count_ones() as u64).product();
            if best.as_ref().is_none_or(|(s, _)| size > *s) {
                best = Some((size, masks));
            }
        }
        // Next combination of non-empty prefix masks (odometer).
        let mut k = 0;
        loop {
            if k == n - 1 {
                let masks = best.map(|(_, m)| m).unwrap_or_default();
                return Rectangle { masks, exact: true };
            }
            let full = (1u32 << set.radix[k]) - 1;
            if prefix[k] < full {
                prefix[k] += 1;
                break;
            }
            prefix[k] = 1;
            k += 1;
        }
    }
}

fn greedy(set: &TupleSet) -> Rectangle {
    let n = set.radix.len();
    let mut best: Option<(u64, Vec<u32>)> = None;
    let seeds = set
        .member
        .iter()
        .enumerate()
        .filter(|(_, &m)| m)
        .map(|(i, _)| i)
        .take(GREEDY_SEEDS);
    for idx in seeds {
        let mut masks = vec![0u32; n];
        let mut rest = idx;
        for k in (0..n).rev() {
            let r = set.radix[k] as usize;
            masks[k] = 1 << (rest % r);
            rest /= r;
        }
        let mut grew = true;
        while grew {
            grew = false;
            for k in 0..n {
                for a in 0..set.radix[k] {
                    if (masks[k] >> a) & 1 == 0 {
                        masks[k] |= 1 << a;
                        if set.contains_rectangle(&masks) {
                            grew = true;
                        } else {
                            masks[k] &= !(1 << a);
                        }
                    }
                }
            }
        }
        let size: u64 = masks.iter().map(|m| m.count_ones() as u64).product();
        if best.as_ref().is_none_or(|(s, _)| size > *s) {
            best = Some((size, masks));
        }
    }
    Rectangle {
        masks: best.map(|(_, m)| m).unwrap_or_default(),
        exact: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(radix: Vec<u32>, members: &[&[u32]]) -> TupleSet {
        let size = radix.iter().product::<u32>() as usize;
        let mut s = TupleSet {
            radix,
            member: vec![false; size],
        };
        for t in members {
            let i = s.index(t);
            s.member[i] = true;
        }
        s
    }

    #[test]
    fn diagonal_gives_a_single_tuple() {
        // W = {(L,L),(R,R)}: the projection {L,R}² is unsound.
        let w = set(vec![2, 2], &[&[0, 0], &[1, 1]]);
        assert_eq!(w.projection(), vec![0b11, 0b11]);
        assert!(!w.contains_rectangle(&w.projection()));
        let r = best_rectangle(&w).unwrap();
        assert_eq!(r.size(), 1);
        assert!(w.contains_rectangle(&r.masks));
        assert!(r.exact);
    }

    #[test]
    fn exact_finds_the_largest_and_greedy_a_maximal_one() {
        // 3×3 minus (0,2), (2,0): largest rectangles have 4 tuples... and
        // {0,1}×{0,1,...}: check by brute force over all rectangles.
        let w = set(
            vec![3, 3],
            &[
                &[0, 0],
                &[0, 1],
                &[1, 0],
                &[1, 1],
                &[1, 2],
                &[2, 1],
                &[2, 2],
            ],
        );
        let r = best_rectangle(&w).unwrap();
        let mut best = 0;
        for a in 1..8u32 {
            for b in 1..8u32 {
                if w.contains_rectangle(&[a, b]) {
                    best = best.max(a.count_ones() * b.count_ones());
                }
            }
        }
        assert_eq!(r.size(), best as u64);
        let g = greedy(&w);
        assert!(w.contains_rectangle(&g.masks));
        for k in 0..2 {
            for a in 0..3 {
                if (g.masks[k] >> a) & 1 == 0 {
                    let mut m = g.masks.clone();
                    m[k] |= 1 << a;
                    assert!(!w.contains_rectangle(&m), "greedy result is not maximal");
                }
            }
        }
    }

    #[test]
    fn large_action_sets_use_the_greedy_search_and_stay_maximal() {
        // (2^8 - 1)^2 prefix combinations exceed the exact budget.
        let mut rng = crate::multi::platoon::SplitMix64(7);
        for _ in 0..20 {
            let radix = vec![8, 8, 3];
            let member: Vec<bool> = (0..8 * 8 * 3).map(|_| rng.below(10) < 8).collect();
            let w = TupleSet { radix, member };
            let r = best_rectangle(&w).unwrap();
            assert!(!r.exact);
            assert!(r.masks.iter().all(|&m| m != 0));
            assert!(w.contains_rectangle(&r.masks));
            for k in 0..3 {
                for a in 0..w.radix[k] {
                    if (r.masks[k] >> a) & 1 == 0 {
                        let mut m = r.masks.clone();
                        m[k] |= 1 << a;
                        assert!(!w.contains_rectangle(&m), "greedy result is not maximal");
                    }
                }
            }
        }
    }
}
