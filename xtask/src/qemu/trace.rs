//! Counting the instructions of single calls in a QEMU execution trace.
//!
//! QEMU runs with `-singlestep -d exec,nochain`: every translation block is
//! one guest instruction and is logged each time it executes, as
//! `Trace 0: 0x... [00000000/<pc>/<flags>/<cflags>] <symbol>`. The
//! instructions of one call of a leaf function are the consecutive lines
//! whose pc lies inside the function, starting at its entry address.

use super::elf::Range;

/// Instruction counts of every call of each traced function, in call order.
#[derive(Debug, Default)]
pub struct Calls {
    /// One entry per function passed to [`count_calls`], same order.
    pub counts: Vec<Vec<u64>>,
}

/// The guest pc of one `-d exec` line.
fn pc_of(line: &str) -> Option<u64> {
    let rest = line.strip_prefix("Trace ")?;
    let inside = rest.split_once('[')?.1;
    let pc = inside.split('/').nth(1)?;
    u64::from_str_radix(pc.trim(), 16).ok()
}

/// Splits the trace `log` into calls of the functions `fns` and counts the
/// instructions executed in each call.
pub fn count_calls(log: &str, fns: &[Range]) -> Calls {
    let mut calls = Calls {
        counts: vec![Vec::new(); fns.len()],
    };
    // (function index, instructions so far) of the call in progress.
    let mut current: Option<(usize, u64)> = None;
    for pc in log.lines().filter_map(pc_of) {
        let inside = fns.iter().position(|r| r.contains(pc));
        match (inside, current) {
            (Some(f), Some((g, n))) if f == g && pc != fns[f].start => {
                current = Some((g, n + 1));
            }
            (Some(f), prev) => {
                if let Some((g, n)) = prev {
                    calls.counts[g].push(n);
                }
                // Entering a function anywhere but its entry would mean a
                // call we cannot delimit; count it anyway so the totals
                // disagree and the check fails loudly.
                current = Some((f, 1));
            }
            (None, Some((g, n))) => {
                calls.counts[g].push(n);
                current = None;
            }
            (None, None) => {}
        }
    }
    if let Some((g, n)) = current {
        calls.counts[g].push(n);
    }
    calls
}

/// Counts the instructions of every call of the functions `fns` made from
/// the function `home`, callees included: a call starts at a function's
/// entry address and lasts until execution is back in `home` (which must
/// not be one of `fns`). So a function that calls others (`observe_valuation`
/// calls `observe` and the encoder's helpers) is counted with everything
/// it executes, which [`count_calls`] would split into pieces.
pub fn count_calls_from(log: &str, fns: &[Range], home: Range) -> Calls {
    let mut calls = Calls {
        counts: vec![Vec::new(); fns.len()],
    };
    let mut current: Option<(usize, u64)> = None;
    for pc in log.lines().filter_map(pc_of) {
        if home.contains(pc) {
            if let Some((g, n)) = current.take() {
                calls.counts[g].push(n);
            }
            continue;
        }
        match (fns.iter().position(|r| r.start == pc), current) {
            // A measured function entered from within a measured call (a
            // recursive or nested call): part of the call in progress.
            (_, Some((g, n))) => current = Some((g, n + 1)),
            (Some(f), None) => current = Some((f, 1)),
            (None, None) => {}
        }
    }
    if let Some((g, n)) = current {
        calls.counts[g].push(n);
    }
    calls
}

/// The distinct values of `counts`, sorted.
pub fn distinct(counts: &[u64]) -> Vec<u64> {
    let mut v = counts.to_vec();
    v.sort_unstable();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_qemu_exec_lines() {
        let line = "Trace 0: 0x7f5a6c000100 [00000000/000004c8/00000110/ff200000] main";
        assert_eq!(pc_of(line), Some(0x4c8));
        assert_eq!(pc_of("IN: main"), None);
    }

    #[test]
    fn splits_calls_at_entries_and_exits() {
        let f = Range {
            start: 0x100,
            end: 0x110,
        };
        let g = Range {
            start: 0x200,
            end: 0x204,
        };
        let line = |pc: u64| format!("Trace 0: 0x1 [00000000/{pc:08x}/00000110/ff200000] x\n");
        let mut log = String::new();
        for pc in [
            0x50, 0x100, 0x102, 0x104, 0x60, 0x200, 0x202, 0x100, 0x102, 0x70,
        ] {
            log.push_str(&line(pc));
        }
        let calls = count_calls(&log, &[f, g]);
        assert_eq!(calls.counts[0], vec![3, 2]);
        assert_eq!(calls.counts[1], vec![2]);
        assert_eq!(distinct(&[3, 2, 3]), vec![2, 3]);
    }

    #[test]
    fn counts_calls_with_their_callees_until_back_home() {
        let home = Range {
            start: 0x50,
            end: 0x80,
        };
        let f = Range {
            start: 0x100,
            end: 0x110,
        };
        let g = Range {
            start: 0x200,
            end: 0x204,
        };
        let line = |pc: u64| format!("Trace 0: 0x1 [00000000/{pc:08x}/00000110/ff200000] x\n");
        let mut log = String::new();
        // f calls g (0x200, 0x202) and a helper outside both (0x300),
        // returns home; then g alone; then code outside everything.
        for pc in [
            0x50, 0x100, 0x102, 0x200, 0x202, 0x104, 0x300, 0x106, 0x54, 0x200, 0x202, 0x58, 0x300,
            0x5c,
        ] {
            log.push_str(&line(pc));
        }
        let calls = count_calls_from(&log, &[f, g], home);
        assert_eq!(calls.counts[0], vec![7]);
        assert_eq!(calls.counts[1], vec![2]);
    }
}

/// The instructions of every call of `root` in an execution trace of
/// `root` and its callees: a call starts at `root`'s entry and ends with
/// the last instruction inside `root` before its next entry (its return),
/// so what the caller executes in between (logged when it runs one of the
/// callees too) is not counted. Also returns the number of trace lines
/// outside every call (0 when the caller never runs a traced function).
pub fn count_root_calls(log: &str, root: Range) -> (Vec<u64>, u64) {
    let mut calls = Vec::new();
    // Lines since the entry, and lines up to the last one inside `root`.
    let mut current: Option<(u64, u64)> = None;
    let mut outside = 0u64;
    let close = |c: Option<(u64, u64)>, calls: &mut Vec<u64>, outside: &mut u64| {
        if let Some((all, upto)) = c {
            calls.push(upto);
            *outside += all - upto;
        }
    };
    for pc in log.lines().filter_map(pc_of) {
        if pc == root.start {
            close(current.take(), &mut calls, &mut outside);
            current = Some((1, 1));
            continue;
        }
        match current.as_mut() {
            Some((all, upto)) => {
                *all += 1;
                if root.contains(pc) {
                    *upto = *all;
                }
            }
            None => outside += 1,
        }
    }
    close(current, &mut calls, &mut outside);
    (calls, outside)
}

#[cfg(test)]
mod root_tests {
    use super::*;

    #[test]
    fn counts_a_root_call_up_to_its_return() {
        let root = Range {
            start: 0x100,
            end: 0x110,
        };
        let line = |pc: u64| format!("Trace 0: 0x1 [00000000/{pc:08x}/00000110/ff200000] x\n");
        let mut log = String::new();
        // Before the first call (2 lines outside), a call into a callee and
        // back, returning; the caller then runs the callee (outside); a
        // second call.
        for pc in [
            0x300, 0x302, 0x100, 0x102, 0x300, 0x302, 0x104, 0x106, 0x300, 0x100, 0x102,
        ] {
            log.push_str(&line(pc));
        }
        let (calls, outside) = count_root_calls(&log, root);
        assert_eq!(calls, vec![6, 2]);
        assert_eq!(outside, 3);
    }
}
