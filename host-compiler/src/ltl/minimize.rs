//! Hopcroft's DFA minimisation over letter classes.
//!
//! Partition refinement with a worklist of splitters `(block, class)`:
//! `O(k n log n)` for `n` states and `k` classes. States are kept in one
//! array, each block a contiguous segment; splitting moves the states that
//! have a successor in the splitter to the front of their segment.

/// The coarsest partition of the states compatible with `bad` and the
/// transitions `delta[q * k + c]`. Returns the block of every state and the
/// number of blocks.
pub fn hopcroft(n: usize, k: usize, delta: &[u32], bad: &[bool]) -> (Vec<u32>, usize) {
    if n == 0 {
        return (Vec::new(), 0);
    }
    // Inverse transitions, per class and target: CSR over (c * n + t).
    let mut start = vec![0u32; k * n + 1];
    for q in 0..n {
        for c in 0..k {
            start[c * n + delta[q * k + c] as usize + 1] += 1;
        }
    }
    for i in 0..k * n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut sources = vec![0u32; k * n];
    for q in 0..n {
        for c in 0..k {
            let slot = &mut fill[c * n + delta[q * k + c] as usize];
            sources[*slot as usize] = q as u32;
            *slot += 1;
        }
    }

    // Initial partition: good states, then bad states.
    let mut elems: Vec<u32> = (0..n as u32).filter(|&q| !bad[q as usize]).collect();
    let n_good = elems.len();
    elems.extend((0..n as u32).filter(|&q| bad[q as usize]));
    let mut pos = vec![0u32; n];
    for (i, &q) in elems.iter().enumerate() {
        pos[q as usize] = i as u32;
    }
    let mut block_of = vec![0u32; n];
    let mut bounds: Vec<(u32, u32)> = Vec::new();
    if n_good > 0 {
        bounds.push((0, n_good as u32));
    }
    if n_good < n {
        let b = bounds.len() as u32;
        for &q in &elems[n_good..] {
            block_of[q as usize] = b;
        }
        bounds.push((n_good as u32, n as u32));
    }

    let mut in_work: Vec<bool> = vec![false; bounds.len() * k];
    let mut work: Vec<(u32, u32)> = Vec::new();
    // With two blocks, one of them (the smaller) suffices as splitter.
    let first = if bounds.len() == 2 && bounds[1].1 - bounds[1].0 < bounds[0].1 - bounds[0].0 {
        1
    } else {
        0
    };
    for c in 0..k {
        work.push((first, c as u32));
        in_work[first as usize * k + c] = true;
    }

    let mut marked = vec![0u32; bounds.len()];
    let mut touched: Vec<u32> = Vec::new();
    let mut splitter: Vec<u32> = Vec::new();
    while let Some((b, c)) = work.pop() {
        in_work[b as usize * k + c as usize] = false;
        let (lo, hi) = bounds[b as usize];
        // Marking swaps states inside blocks, possibly inside `b` itself,
        // so iterate over a copy of the splitter's states.
        splitter.clear();
        splitter.extend_from_slice(&elems[lo as usize..hi as usize]);
        // Mark every state with a `c`-successor in block `b`.
        for &t in &splitter {
            let t = t as usize;
            let idx = c as usize * n + t;
            for s in &sources[start[idx] as usize..start[idx + 1] as usize] {
                let s = *s as usize;
                let sb = block_of[s] as usize;
                let (slo, _) = bounds[sb];
                let m = marked[sb];
                let p = pos[s];
                if p >= slo + m {
                    // Move `s` to the marked front of its block.
                    let j = slo + m;
                    let other = elems[j as usize];
                    elems.swap(p as usize, j as usize);
                    pos[other as usize] = p;
                    pos[s] = j;
                    if m == 0 {
                        touched.push(sb as u32);
                    }
                    marked[sb] = m + 1;
                }
            }
        }
        for sb in touched.drain(..) {
            let sb = sb as usize;
            let m = marked[sb];
            marked[sb] = 0;
            let (slo, shi) = bounds[sb];
            if m == shi - slo {
                continue;
            }
            // Split: the marked part becomes a new block.
            let nb = bounds.len() as u32;
            bounds.push((slo, slo + m));
            bounds[sb] = (slo + m, shi);
            marked.push(0);
            in_work.extend(std::iter::repeat_n(false, k));
            for i in slo..slo + m {
                block_of[elems[i as usize] as usize] = nb;
            }
            let new_size = m;
            let old_size = shi - slo - m;
            for c2 in 0..k {
                if in_work[sb * k + c2] {
                    work.push((nb, c2 as u32));
                    in_work[nb as usize * k + c2] = true;
                } else {
                    let smaller = if new_size <= old_size { nb } else { sb as u32 };
                    work.push((smaller, c2 as u32));
                    in_work[smaller as usize * k + c2] = true;
                }
            }
        }
    }
    (block_of, bounds.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merges_equivalent_states() {
        // States 0,1,2 over one class: 0 -> 1 -> 2 -> 2, 2 bad; plus state 3
        // equivalent to 1 (3 -> 2).
        let delta = [1, 2, 2, 2];
        let bad = [false, false, true, false];
        let (block, n) = hopcroft(4, 1, &delta, &bad);
        assert_eq!(n, 3);
        assert_eq!(block[1], block[3]);
        assert_ne!(block[0], block[1]);
    }

    #[test]
    fn chain_needs_all_states() {
        // 0 -> 1 -> ... -> 9 -> 9 with 9 bad: all distinct.
        let delta: Vec<u32> = (0..10).map(|q| (q + 1).min(9)).collect();
        let mut bad = vec![false; 10];
        bad[9] = true;
        assert_eq!(hopcroft(10, 1, &delta, &bad).1, 10);
    }
}
