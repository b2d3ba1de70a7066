//! The `transitions` array read straight into flat arrays, without a tree
//! of spanned values: the common shape of a large JSON model, at a speed
//! set by the bytes, not by allocations.
//!
//! The shape read is `[state, ...]` with `state = [entry, ...]`, `entry =
//! null | [] | dist | [dist, ...]`, `dist = [[successor, probability],
//! ...]` (not empty), a successor a decimal integer below 2^32 and a
//! probability a plain decimal. Anything else (an interval, a number
//! spelt otherwise, a string where a number belongs, broken syntax) makes
//! [`parse`] give up, and the reader parses the value with the spanned
//! parser instead, whose diagnostics point at the fault; likewise
//! [`build`] gives up on any value the model refuses. So this path either
//! gives the model the tree path gives, or nothing.

use super::*;
use crate::model::number::ValueCache;
use crate::model::probs::Interned;

/// The `transitions` array as compressed rows: states → entries (one per
/// action index) → distributions → `(successor, probability)` pairs.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Compact {
    /// State `s`'s entries are `states[s]..states[s + 1]`.
    states: Vec<u32>,
    /// Entry `e`'s distributions are `entries[e]..entries[e + 1]`.
    entries: Vec<u32>,
    /// Distribution `d`'s pairs are `dists[d]..dists[d + 1]`.
    dists: Vec<u32>,
    succ: Vec<u32>,
    /// Pair `t`'s probability is `values[prob[t]]`: a value is parsed
    /// once per block (when the cache misses) and interned once per
    /// model, not once per pair.
    prob: Vec<u32>,
    values: Vec<f64>,
}

impl Compact {
    /// No states.
    fn empty() -> Self {
        Compact {
            states: vec![0],
            entries: vec![0],
            dists: vec![0],
            ..Compact::default()
        }
    }

    /// Appends the states of `other` (offsets shifted); `None` past 2^32
    /// entries, distributions or pairs.
    fn append(&mut self, other: Compact) -> Option<()> {
        let max = u32::MAX as usize;
        if self.entries.len() + other.entries.len() > max
            || self.dists.len() + other.dists.len() > max
            || self.succ.len() + other.succ.len() > max
        {
            return None;
        }
        if self.values.len() + other.values.len() > max {
            return None;
        }
        let (e, d, t, v) = (
            self.entries.len() as u32 - 1,
            self.dists.len() as u32 - 1,
            self.succ.len() as u32,
            self.values.len() as u32,
        );
        self.states.extend(other.states[1..].iter().map(|&x| x + e));
        self.entries
            .extend(other.entries[1..].iter().map(|&x| x + d));
        self.dists.extend(other.dists[1..].iter().map(|&x| x + t));
        self.succ.extend_from_slice(&other.succ);
        self.prob.extend(other.prob.iter().map(|&x| x + v));
        self.values.extend_from_slice(&other.values);
        Some(())
    }

    /// Number of states (entries of `transitions`).
    pub(super) fn num_states(&self) -> usize {
        self.states.len() - 1
    }

    /// The most entries any state has.
    pub(super) fn widest(&self) -> usize {
        self.states
            .windows(2)
            .map(|w| (w[1] - w[0]) as usize)
            .max()
            .unwrap_or(0)
    }
}

/// A cursor over the bytes.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
    /// Token → index into the block's `values`.
    cache: ValueCache<u32>,
}

impl<'a> Cursor<'a> {
    fn new(b: &'a [u8], pos: usize) -> Self {
        Cursor {
            b,
            pos,
            cache: ValueCache::new(),
        }
    }

    #[inline]
    fn ws(&mut self) {
        while self.b.get(self.pos).is_some_and(u8::is_ascii_whitespace) {
            self.pos += 1;
        }
    }

    /// The next byte after blanks (not consumed).
    #[inline]
    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.b.get(self.pos).copied()
    }

    #[inline]
    fn eat(&mut self, c: u8) -> Option<()> {
        (self.peek()? == c).then(|| self.pos += 1)
    }

    /// `,` (true) or the closing `close` (false).
    #[inline]
    fn more(&mut self, close: u8) -> Option<bool> {
        match self.peek()? {
            b',' => {
                self.pos += 1;
                Some(true)
            }
            c if c == close => {
                self.pos += 1;
                Some(false)
            }
            _ => None,
        }
    }

    /// A successor: decimal digits only, below 2^32.
    #[inline]
    fn successor(&mut self) -> Option<u32> {
        self.ws();
        let start = self.pos;
        let mut v: u64 = 0;
        while let Some(&d) = self.b.get(self.pos).filter(|d| d.is_ascii_digit()) {
            v = v * 10 + u64::from(d - b'0');
            if v > u64::from(u32::MAX) {
                return None;
            }
            self.pos += 1;
        }
        // The tree parser's number token goes on over these bytes too.
        let token_ends = !matches!(self.b.get(self.pos), Some(b'-' | b'+' | b'.' | b'e' | b'E'));
        (self.pos > start && token_ends).then_some(v as u32)
    }

    /// A probability, as the tree parser reads the same token: its index
    /// into `values`, where a value is added when the cache misses.
    #[inline]
    fn probability(&mut self, values: &mut Vec<f64>) -> Option<u32> {
        self.ws();
        let start = self.pos;
        // The tree parser's token: the longest run of these bytes.
        let mut end = start;
        while self
            .b
            .get(end)
            .is_some_and(|c| matches!(c, b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9'))
        {
            end += 1;
        }
        // The cache validates a token when it first sees it (a hit is a
        // token equal to one that was valid).
        let p = self.cache.get_in(self.b, start, end, |p| {
            values.push(p);
            values.len() as u32 - 1
        })?;
        self.pos = end;
        Some(p)
    }
}

/// The array is read in parallel blocks of states, one per core, when
/// what follows its start is at least this long.
const PARALLEL_FROM: usize = 4 << 20;

/// Reads the `transitions` array at `pos` of `b`: the rows and the
/// position after the array, or `None` if it is not of the shape this
/// path reads.
///
/// A long array is read in blocks that start at guessed state boundaries
/// (a line whose first non-blank byte is `[`, as writers put one state per
/// line). A guess is only used when the block before it, which started
/// at a real boundary, ends exactly there after a `,`: then it is a real
/// boundary too. A block that does not reach its successor's start
/// exactly reads on to the end of the array itself, and the guesses after
/// it are dropped, so the rows are those of one sequential read.
pub(super) fn parse(b: &[u8], pos: usize) -> Option<(Compact, usize)> {
    let mut c = Cursor::new(b, pos);
    c.eat(b'[')?;
    if c.peek()? == b']' {
        return Some((Compact::empty(), c.pos + 1));
    }
    let first = c.pos;
    let cuts = guess_cuts(b, first);
    if cuts.is_empty() {
        let part = states(b, first, usize::MAX)?;
        return Some((part.rows, part.end));
    }
    let starts: Vec<usize> = std::iter::once(first).chain(cuts.iter().copied()).collect();
    let stops: Vec<usize> = cuts.iter().copied().chain([usize::MAX]).collect();
    let mut parts: Vec<Option<Part>> = std::thread::scope(|scope| {
        let handles: Vec<_> = starts
            .iter()
            .zip(&stops)
            .map(|(&start, &stop)| scope.spawn(move || states(b, start, stop)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut whole = parts.first_mut()?.take()?;
    let mut next = 1;
    while whole.stopped {
        let part = parts.get_mut(next)?.take()?;
        whole.rows.append(part.rows)?;
        whole.stopped = part.stopped;
        whole.end = part.end;
        next += 1;
    }
    Some((whole.rows, whole.end))
}

/// Guessed state boundaries after `first`: one per further core, each the
/// `[` that starts a line, found from an even share of the bytes on.
fn guess_cuts(b: &[u8], first: usize) -> Vec<usize> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(8);
    let len = b.len() - first;
    let mut cuts = Vec::new();
    if threads < 2 || len < PARALLEL_FROM {
        return cuts;
    }
    for k in 1..threads {
        let mut at = first + len / threads * k;
        // A few lines on at most: a file without line breaks has none.
        for _ in 0..64 {
            let Some(nl) = memchr::memchr(b'\n', &b[at..]) else {
                break;
            };
            at += nl + 1;
            while b.get(at).is_some_and(|&c| c == b' ' || c == b'\t') {
                at += 1;
            }
            if b.get(at) == Some(&b'[') {
                if cuts.last().is_none_or(|&last| at > last) {
                    cuts.push(at);
                }
                break;
            }
        }
    }
    cuts
}

/// The states read by [`states`] from one start.
struct Part {
    rows: Compact,
    /// The read stopped at the given stop, the start of a state.
    stopped: bool,
    /// Where the read ended: the stop, or just after the array's `]`.
    end: usize,
}

/// Reads states from `start` (the `[` of a state) up to `stop` (if a
/// state starts exactly there) or the array's closing `]`.
fn states(b: &[u8], start: usize, stop: usize) -> Option<Part> {
    let mut c = Cursor::new(b, start);
    let mut rows = Compact::empty();
    // A pair is at least 8 bytes (`[0, 1], `); address space only until
    // used.
    let room = (stop.min(b.len()) - start) / 8;
    rows.succ.reserve(room);
    rows.prob.reserve(room);
    let offset = |v: usize| u32::try_from(v).ok();
    loop {
        if c.pos == stop {
            return Some(Part {
                rows,
                stopped: true,
                end: c.pos,
            });
        }
        // A state: its entries.
        c.eat(b'[')?;
        if c.peek()? == b']' {
            c.pos += 1;
        } else {
            loop {
                read_entry(&mut c, &mut rows)?;
                rows.entries.push(offset(rows.dists.len() - 1)?);
                if !c.more(b']')? {
                    break;
                }
            }
        }
        rows.states.push(offset(rows.entries.len() - 1)?);
        if !c.more(b']')? {
            return Some(Part {
                rows,
                stopped: false,
                end: c.pos,
            });
        }
        c.ws();
    }
}

/// One entry: `null`, `[]`, a distribution or a list of them.
#[inline]
fn read_entry(c: &mut Cursor<'_>, out: &mut Compact) -> Option<()> {
    match c.peek()? {
        b'n' if c.b[c.pos..].starts_with(b"null") => {
            c.pos += 4;
            return Some(());
        }
        b'[' => c.pos += 1,
        _ => return None,
    }
    match c.peek()? {
        b']' => {
            c.pos += 1;
            Some(())
        }
        // `[[`: the first pair of one distribution, or `[[[`: a list.
        b'[' => {
            let at = c.pos;
            c.pos += 1;
            if c.peek()? == b'[' {
                c.pos = at;
                loop {
                    c.eat(b'[')?;
                    read_pairs(c, out)?;
                    if !c.more(b']')? {
                        return Some(());
                    }
                }
            }
            c.pos = at;
            read_pairs(c, out)
        }
        _ => None,
    }
}

/// The pairs of one distribution after its `[`, through its `]`.
#[inline]
fn read_pairs(c: &mut Cursor<'_>, out: &mut Compact) -> Option<()> {
    loop {
        c.eat(b'[')?;
        let s = c.successor()?;
        c.eat(b',')?;
        let p = c.probability(&mut out.values)?;
        c.eat(b']')?;
        out.succ.push(s);
        out.prob.push(p);
        if !c.more(b']')? {
            break;
        }
    }
    out.dists.push(u32::try_from(out.succ.len()).ok()?);
    Some(())
}

/// The states of `c` built as the tree path builds them (see
/// `build_tree`), or `None` wherever that path would report an error
/// (the caller then takes it, for its diagnostic).
pub(super) fn build(
    c: &Compact,
    n: u64,
    action_names: Vec<String>,
    fix_deadlocks: bool,
) -> Option<MdpBuilder> {
    let mut b = MdpBuilder::new(action_names, fix_deadlocks);
    b.reserve_states(c.num_states() + 1);
    b.reserve(c.dists.len(), c.succ.len());
    // Each value interned when first used (so in the order one
    // transition-by-transition build interns them), `None` for one the
    // model refuses.
    let mut interned: Vec<Option<Option<Interned>>> = vec![None; c.values.len()];
    for s in c.states.windows(2) {
        b.begin_state();
        for (a, e) in (s[0]..s[1]).enumerate() {
            let e = e as usize;
            for d in c.entries[e]..c.entries[e + 1] {
                let d = d as usize;
                for t in c.dists[d] as usize..c.dists[d + 1] as usize {
                    let (succ, i) = (c.succ[t], c.prob[t] as usize);
                    let h = *interned[i].get_or_insert_with(|| {
                        let p = c.values[i];
                        (p >= 0.0 && p.is_finite()).then(|| b.probabilities_mut().intern(p))
                    });
                    if u64::from(succ) >= n {
                        return None;
                    }
                    let h = h?;
                    if h.value() > 0.0 {
                        b.transition_interned(succ, h);
                    }
                }
                b.close_distribution(a as u32).ok()?.ok()?;
            }
        }
        b.end_state().ok()?.ok()?;
    }
    Some(b)
}

/// The root object's `valuations` as flat rows of integers: `[[v, ...],
/// ...]` with each `v` a decimal integer of at most ten digits or `true`
/// / `false` (as 1 / 0); anything else is left to the tree parser.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct IntRows {
    /// Row `r` is `values[rows[r]..rows[r + 1]]`.
    rows: Vec<u32>,
    values: Vec<i64>,
}

impl IntRows {
    /// The values as `n` rows of `width` 32-bit integers, as the tree
    /// path would accept them, or `None` where it reports an error.
    pub(super) fn checked(&self, n: u64, width: usize) -> Option<Vec<i32>> {
        if self.rows.len() as u64 != n + 1
            || self
                .rows
                .windows(2)
                .any(|w| (w[1] - w[0]) as usize != width)
        {
            return None;
        }
        self.values.iter().map(|&v| i32::try_from(v).ok()).collect()
    }
}

/// Reads `valuations` at `pos`: the rows and the position after them, or
/// `None` if they are not of the shape [`IntRows`] holds.
pub(super) fn parse_int_rows(b: &[u8], pos: usize) -> Option<(IntRows, usize)> {
    let mut c = Cursor::new(b, pos);
    let mut out = IntRows {
        rows: vec![0],
        values: Vec::new(),
    };
    c.eat(b'[')?;
    if c.peek()? == b']' {
        return Some((out, c.pos + 1));
    }
    loop {
        c.eat(b'[')?;
        if c.peek()? == b']' {
            c.pos += 1;
        } else {
            loop {
                let v = match c.peek()? {
                    b't' if c.b[c.pos..].starts_with(b"true") => {
                        c.pos += 4;
                        1
                    }
                    b'f' if c.b[c.pos..].starts_with(b"false") => {
                        c.pos += 5;
                        0
                    }
                    _ => c.integer()?,
                };
                out.values.push(v);
                if !c.more(b']')? {
                    break;
                }
            }
        }
        out.rows.push(u32::try_from(out.values.len()).ok()?);
        if !c.more(b']')? {
            return Some((out, c.pos));
        }
    }
}

impl Cursor<'_> {
    /// `-?digits`, at most ten digits, ending where the tree parser's
    /// number token ends.
    fn integer(&mut self) -> Option<i64> {
        let negative = self.b.get(self.pos) == Some(&b'-');
        let start = self.pos + usize::from(negative);
        let mut end = start;
        let mut v: i64 = 0;
        while let Some(&d) = self.b.get(end).filter(|d| d.is_ascii_digit()) {
            v = v * 10 + i64::from(d - b'0');
            end += 1;
            if end - start > 10 {
                return None;
            }
        }
        let token_ends = !matches!(self.b.get(end), Some(b'-' | b'+' | b'.' | b'e' | b'E'));
        if end == start || !token_ends {
            return None;
        }
        self.pos = end;
        Some(if negative { -v } else { v })
    }
}
