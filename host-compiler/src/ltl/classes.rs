//! Letter classes: the coarsest partition of `2^AP` that refines every
//! state's transition partition, kept symbolic as lists of disjoint cubes.

use rustc_hash::FxHashSet;

/// A cube `(care, value)`: the letters `l` with `l & care == value`.
pub type Cube = (u64, u64);

/// The intersection of two cubes, if not empty.
pub fn intersect(a: Cube, b: Cube) -> Option<Cube> {
    if (a.1 ^ b.1) & a.0 & b.0 != 0 {
        None
    } else {
        Some((a.0 | b.0, a.1 | b.1))
    }
}

/// Longest cube list [`merge_cubes`] compacts.
const MAX_MERGE: usize = 256;

/// Merges cubes that differ in exactly one cared-for bit (`x&y | x&!y = x`),
/// until no pair merges; the union of letters is unchanged.
pub fn merge_cubes(cubes: &mut Vec<Cube>) {
    // Merging is only a compaction and each round is quadratic: leave
    // long lists as they are.
    if cubes.len() > MAX_MERGE {
        cubes.sort_unstable();
        return;
    }
    loop {
        let mut merged = false;
        'outer: for i in 0..cubes.len() {
            for j in i + 1..cubes.len() {
                let (a, b) = (cubes[i], cubes[j]);
                let diff = a.1 ^ b.1;
                if a.0 == b.0 && diff.count_ones() == 1 {
                    cubes[i] = (a.0 & !diff, a.1 & !diff);
                    cubes.swap_remove(j);
                    merged = true;
                    break 'outer;
                }
            }
        }
        if !merged {
            break;
        }
    }
    cubes.sort_unstable();
}

/// The coarsest common refinement of `partitions` (each a list of blocks,
/// each block a list of disjoint cubes; the blocks of a partition cover all
/// letters). Identical partitions are refined once. Every cube
/// intersection and merge comparison adds to `work`; `None` as soon as it
/// exceeds `budget` (the refinement can be far larger than its inputs).
pub fn refine<'p>(
    partitions: impl IntoIterator<Item = &'p Vec<Vec<Cube>>>,
    work: &mut u64,
    budget: u64,
) -> Option<Vec<Vec<Cube>>> {
    let mut seen: FxHashSet<&Vec<Vec<Cube>>> = FxHashSet::default();
    let mut classes: Vec<Vec<Cube>> = vec![vec![(0, 0)]];
    for p in partitions {
        if p.len() <= 1 || !seen.insert(p) {
            continue;
        }
        let mut next = Vec::with_capacity(classes.len() * 2);
        for k in &classes {
            for block in p {
                *work += (k.len() * block.len()) as u64;
                if *work > budget {
                    return None;
                }
                let mut cubes: Vec<Cube> = Vec::new();
                for &x in k {
                    for &y in block {
                        if let Some(z) = intersect(x, y) {
                            cubes.push(z);
                        }
                    }
                }
                if !cubes.is_empty() {
                    // A merge round is quadratic and merges at least one pair.
                    let n = cubes.len().min(MAX_MERGE) as u64;
                    *work += n * n;
                    merge_cubes(&mut cubes);
                    next.push(cubes);
                }
            }
        }
        classes = next;
    }
    Some(classes)
}

/// Whether `letter` lies in one of `cubes`.
pub fn contains(cubes: &[Cube], letter: u64) -> bool {
    cubes.iter().any(|&(care, value)| letter & care == value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refinement_is_the_common_refinement() {
        // a vs !a, and b vs !b: four classes.
        let pa = vec![vec![(1, 0)], vec![(1, 1)]];
        let pb = vec![vec![(2, 0)], vec![(2, 2)]];
        let mut work = 0;
        let classes = refine([&pa, &pb, &pa], &mut work, u64::MAX).unwrap();
        assert!(work > 0);
        assert!(refine([&pa, &pb], &mut 0, 1).is_none());
        assert_eq!(classes.len(), 4);
        for letter in 0..4u64 {
            let hits = classes.iter().filter(|c| contains(c, letter)).count();
            assert_eq!(hits, 1, "letter {letter} in exactly one class");
        }
    }

    #[test]
    fn merging_keeps_the_letters() {
        let mut cubes = vec![(3, 0), (3, 1), (3, 2)];
        merge_cubes(&mut cubes);
        for l in 0..4u64 {
            assert_eq!(contains(&cubes, l), l != 3);
        }
        assert_eq!(cubes.len(), 2);
    }
}
