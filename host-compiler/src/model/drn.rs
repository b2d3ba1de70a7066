//! Storm's explicit DRN format (`storm --exportbuild`, `stormpy.export_to_drn`).
//!
//! ```text
//! @type: MDP
//! @nr_states
//! 2
//! @nr_choices
//! 3
//! @model
//! state 0 init
//!     action a
//!         0 : 0.5
//!         1 : 0.5
//!     action __NOLABEL__
//!         1 : 1
//! state 1 goal
//!     action a
//!         1 : 1
//! ```
//!
//! Read: `@type` (`MDP` or `DTMC`), `@value_type`, `@parameters` (must be
//! empty), `@reward_models` (skipped, as are state/choice rewards in `[...]`
//! and valuations/observations in `{...}`), `@nr_states`, `@nr_choices`,
//! `@model`. States must come in order `0, 1, ...`, so the file's state
//! index is the internal one. Action `__NOLABEL__` is Storm's name for
//! unlabelled choices and becomes `""`; numeric action names (Storm's
//! choice indices when it had no choice labels) are kept as names.
//! Probabilities may be decimals or fractions `p/q`.
//!
//! Interval MDPs (`@value_type: double-interval`, as Storm reads and
//! writes them; `interval` is accepted too) give a
//! transition as `target : [lo, hi]`; a point value in such a file is the
//! interval `[p, p]`. The rules for interval choices are in
//! [`crate::model::interval`].

use std::collections::HashMap;
use std::fmt::Write as _;

use crate::model::builder::{BadSum, MdpBuilder};
use crate::model::error::{LazySource, ModelError, Source};
use crate::model::interval;
use crate::model::mdp::{Label, Mdp};
use crate::model::{number, LoadOptions};

/// Storm's action name for choices without a label.
pub const NO_LABEL: &str = "__NOLABEL__";

/// The file being read.
struct Reader<'a> {
    text: &'a str,
    src: LazySource<'a>,
}

impl Reader<'_> {
    /// The file as a diagnostic's source.
    fn src(&self) -> Source {
        self.src.get()
    }

    fn syntax(&self, message: impl Into<String>, start: usize, len: usize) -> ModelError {
        ModelError::Syntax {
            message: message.into(),
            src: self.src(),
            span: (start.min(self.text.len()), len).into(),
        }
    }
}

/// The file's lines with their byte offsets (line ends removed): the header
/// lines up to `@model` are kept for look-ahead, the model's lines are
/// handed out one by one and not stored.
struct Lines<'a> {
    rest: std::str::SplitInclusive<'a, char>,
    offset: usize,
    header: Vec<(usize, &'a str)>,
}

impl<'a> Lines<'a> {
    /// Header line `i`, read on demand.
    fn header_line(&mut self, i: usize) -> Option<(usize, &'a str)> {
        while self.header.len() <= i {
            let line = self.next_line()?;
            self.header.push(line);
        }
        self.header.get(i).copied()
    }

    /// The next line not yet read.
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        let line = self.rest.next()?;
        let at = self.offset;
        self.offset += line.len();
        Some((at, line.trim_end_matches(['\n', '\r'])))
    }
}

/// Reads a DRN model from text; `name` names the file in diagnostics.
pub fn load_str(name: &str, text: &str, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let r = Reader {
        text,
        src: LazySource::new(name, text),
    };
    let mut lines = Lines {
        rest: text.split_inclusive('\n'),
        offset: 0,
        header: Vec::new(),
    };
    let mut i = 0;
    let mut nr_states: Option<u64> = None;
    let mut nr_choices: Option<u64> = None;
    let mut dtmc = false;
    let mut model_start = None;
    fn next_value<'t>(
        r: &Reader<'_>,
        lines: &mut Lines<'t>,
        i: &mut usize,
        what: &str,
        at: usize,
    ) -> Result<(usize, &'t str), ModelError> {
        *i += 1;
        match lines.header_line(*i) {
            Some((o, l)) => Ok((o, l)),
            None => Err(r.syntax(format!("missing value after {what}"), at, 1)),
        }
    }
    while let Some((o, line)) = lines.header_line(i) {
        let t = line.trim();
        if t.is_empty() || t.starts_with("//") {
            i += 1;
            continue;
        }
        if let Some(ty) = t.strip_prefix("@type:") {
            match ty.trim() {
                "MDP" => dtmc = false,
                "DTMC" => dtmc = true,
                other => {
                    return Err(r.syntax(
                        format!("model type {other} is not supported (only MDP and DTMC)"),
                        o,
                        line.len(),
                    ))
                }
            }
        } else if let Some(vt) = t.strip_prefix("@value_type:") {
            if !matches!(vt.trim(), "double" | "interval" | "double-interval") {
                return Err(r.syntax(
                    format!(
                        "value type {} is not supported (only double and double-interval)",
                        vt.trim()
                    ),
                    o,
                    line.len(),
                ));
            }
        } else if t == "@parameters" {
            let (po, p) = next_value(&r, &mut lines, &mut i, "@parameters", o)?;
            if !p.trim().is_empty() {
                return Err(r.syntax("parametric models are not supported", po, p.len()));
            }
        } else if t == "@reward_models" {
            next_value(&r, &mut lines, &mut i, "@reward_models", o)?;
        } else if t == "@nr_states" || t == "@nr_choices" {
            let (vo, v) = next_value(&r, &mut lines, &mut i, t, o)?;
            let n: u64 = v
                .trim()
                .parse()
                .map_err(|_| r.syntax("expected a number", vo, v.len()))?;
            if n >= u64::from(u32::MAX) {
                return Err(ModelError::TooLarge {
                    what: if t == "@nr_states" {
                        "states"
                    } else {
                        "choices"
                    },
                });
            }
            if t == "@nr_states" {
                nr_states = Some(n);
            } else {
                nr_choices = Some(n);
            }
        } else if t == "@model" {
            model_start = Some(i + 1);
            break;
        } else if t.starts_with("@placeholders") {
            return Err(r.syntax("parametric models are not supported", o, line.len()));
        } else {
            return Err(r.syntax(format!("unexpected line `{t}`"), o, line.len()));
        }
        i += 1;
    }
    let Some(model_start) = model_start else {
        return Err(r.syntax("missing @model section", text.len(), 0));
    };
    let Some(n) = nr_states else {
        return Err(r.syntax("missing @nr_states", 0, 0));
    };
    if let Some(limit) = options.max_states {
        if n > limit {
            return Err(ModelError::TooManyStates {
                limit,
                src: r.src(),
                span: (lines.header[model_start - 1].0, 6).into(),
                help: super::error::too_many_states_help(None),
            });
        }
    }
    let n = n as u32;
    let body = lines.offset..text.len();
    let blocks = read_blocks(&r, body, n, options.fix_deadlocks)?;
    let (b, labels, deadlock_line, label_index) = merge(blocks, n)?;
    let read = b.num_states();
    if read != n {
        return Err(r.syntax(
            format!("@nr_states is {n} but {read} states are given"),
            text.len(),
            0,
        ));
    }
    if let Some(c) = nr_choices {
        if c != b.num_choices() as u64 && b.fixed_deadlocks().is_empty() {
            return Err(r.syntax(
                format!(
                    "@nr_choices is {c} but {} choices are given",
                    b.num_choices()
                ),
                text.len(),
                0,
            ));
        }
    }
    let mdp = b.mdp();
    if dtmc && mdp.state_choices.windows(2).any(|w| w[1] - w[0] > 1) {
        return Err(r.syntax("a DTMC state has more than one action", text.len(), 0));
    }
    // "deadlock" is reserved: it means "had no choice and got a self-loop
    // from --fix-deadlocks". Storm writes it in its exports with that
    // meaning, so a file may give it, but only on states that are such a
    // self-loop (one choice, one successor: the state itself); on any
    // other state the label would make `G !deadlock` mean something else.
    if let (Some(&k), Some((at, len))) = (label_index.get("deadlock"), deadlock_line) {
        let not_fixed = (0..n).find(|&s| {
            labels[k].contains(s) && {
                let cs = mdp.choices(s);
                !(cs.len() == 1 && {
                    let ts = mdp.transitions(cs.start);
                    ts.len() == 1 && mdp.succ[ts.start] == s
                })
            }
        });
        if let Some(s) = not_fixed {
            return Err(r.syntax(
                format!(
                    "label \"deadlock\" is reserved for states whose only choice is a \
                     self-loop (a fixed deadlock, as Storm exports it), but state {s} has it \
                     and is not one; rename the label"
                ),
                at,
                len,
            ));
        }
    }
    // "init" and "deadlock" first, then the file's labels in order of appearance.
    let mdp = b.finish(labels);
    if mdp.initial.is_empty() && n > 0 {
        return Err(r.syntax("no state has the label init", text.len(), 0));
    }
    Ok(mdp)
}

/// The model section is read in blocks of whole states, one per core,
/// when it is at least this long (smaller files are read as one block:
/// starting threads would cost more than it saves).
const PARALLEL_FROM: usize = 4 << 20;

/// The states of one block of the model section, read on its own.
///
/// Blocks start at a line that begins with `state `, so every line of the
/// file belongs to exactly one block and each block is read exactly as
/// the one sequential reader would read those lines, given the number of
/// its first state. That number is not known before the blocks before it
/// are read, so a block takes its first state's number from its first
/// line and [`merge`] checks that it continues the previous block; every
/// error a block finds lies after everything the blocks before it read,
/// so reporting the first block's error reports the error the sequential
/// reader would have stopped at.
struct Block {
    /// The states, choices and transitions (`None`: no state line, only
    /// blank lines and comments).
    builder: Option<MdpBuilder>,
    /// The first state line's number and span.
    first: Option<(u32, (usize, usize))>,
    /// The block's labels in order of first appearance, with their states.
    labels: Vec<(String, Vec<u32>)>,
    /// The first state line that gives the reserved label "deadlock".
    deadlock_line: Option<(usize, usize)>,
}

/// Reads the model section `body` of `r.text`: in parallel blocks when it
/// is long, else as one block.
fn read_blocks(
    r: &Reader<'_>,
    body: std::ops::Range<usize>,
    n: u32,
    fix_deadlocks: bool,
) -> Result<Vec<Block>, ModelError> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(8);
    let bytes = r.text.as_bytes();
    let mut cuts = vec![body.start];
    if threads > 1 && body.len() >= PARALLEL_FROM {
        let finder = memchr::memmem::Finder::new(b"\nstate ");
        for k in 1..threads {
            let guess = body.start + body.len() / threads * k;
            let from = guess.max(*cuts.last().unwrap_or(&body.start));
            if let Some(at) = finder.find(&bytes[from..body.end]) {
                cuts.push(from + at + 1);
            }
        }
    }
    cuts.push(body.end);
    cuts.dedup();
    let ranges: Vec<_> = cuts.windows(2).map(|w| w[0]..w[1]).collect();
    if ranges.len() == 1 {
        return Ok(vec![read_block(
            r,
            ranges[0].clone(),
            true,
            n,
            fix_deadlocks,
        )?]);
    }
    let results: Vec<Result<Block, ModelError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = ranges
            .iter()
            .enumerate()
            .map(|(k, range)| {
                let range = range.clone();
                scope.spawn(move || read_block(r, range, k == 0, n, fix_deadlocks))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    // The first error in file order: a block's own errors come after the
    // line that starts it, whose state number must continue the blocks
    // before it (a block after the first starts with a state line).
    let mut blocks = Vec::with_capacity(results.len());
    let mut next = 0;
    for (k, (block, range)) in results.into_iter().zip(&ranges).enumerate() {
        if k > 0 {
            let line_end =
                memchr::memchr(b'\n', &bytes[range.clone()]).map_or(range.end, |i| range.start + i);
            let line = r.text[range.start..line_end].trim();
            let id = line
                .strip_prefix("state ")
                .and_then(|rest| rest.split_whitespace().next())
                .and_then(|id| id.parse::<u32>().ok());
            if let Some(id) = id.filter(|&id| id != next) {
                return Err(state_order(r, next, id, (range.start, line.len())));
            }
        }
        let block = block?;
        if let Some(b) = &block.builder {
            next = b.num_states();
        }
        blocks.push(block);
    }
    Ok(blocks)
}

/// The builder of the whole model from its blocks, with the labels as
/// bit sets, the first "deadlock" label line and the label index.
#[allow(clippy::type_complexity)]
fn merge(
    blocks: Vec<Block>,
    n: u32,
) -> Result<
    (
        MdpBuilder,
        Vec<Label>,
        Option<(usize, usize)>,
        HashMap<String, usize>,
    ),
    ModelError,
> {
    let words = (n as usize).div_ceil(64);
    let mut label_index: HashMap<String, usize> = HashMap::new();
    let mut labels: Vec<Label> = Vec::new();
    let mut deadlock_line = None;
    let mut whole: Option<MdpBuilder> = None;
    for block in blocks {
        for (name, states) in block.labels {
            let k = *label_index.entry(name).or_insert_with_key(|name| {
                labels.push(Label {
                    name: name.clone(),
                    bits: vec![0; words],
                });
                labels.len() - 1
            });
            for s in states {
                labels[k].bits[s as usize / 64] |= 1 << (s % 64);
            }
        }
        deadlock_line = deadlock_line.or(block.deadlock_line);
        let Some(builder) = block.builder else {
            continue;
        };
        match &mut whole {
            None => whole = Some(builder),
            Some(w) => w.append(builder)?,
        }
    }
    let b = whole.unwrap_or_else(|| MdpBuilder::new(Vec::new(), false));
    Ok((b, labels, deadlock_line, label_index))
}

/// A choice being read: its span for diagnostics.
struct OpenChoice {
    start: usize,
    /// The end of its last line.
    end: usize,
    state: u32,
    /// The choice's action.
    action: u32,
    /// `(target, lo, hi)` once the choice has an interval (its point
    /// transitions moved here as `[p, p]`); `None` for an exact choice.
    intervals: Option<Vec<(u32, f64, f64)>>,
}

/// `TARGET : P` at `bytes[i..]` (after the indentation), with `P` a plain
/// decimal and nothing but blanks after it on the line: the target, the
/// bytes of `P` and the position of the line's end. `None` for any other
/// line (the general path of [`read_block`] reads or refuses it).
#[inline]
fn transition_line(bytes: &[u8], mut i: usize, end: usize) -> Option<(u32, (usize, usize), usize)> {
    let mut target: u64 = 0;
    let digits = i;
    while i < end && bytes[i].is_ascii_digit() {
        target = target * 10 + u64::from(bytes[i] - b'0');
        if target > u64::from(u32::MAX) {
            return None;
        }
        i += 1;
    }
    if i == digits {
        return None;
    }
    while i < end && bytes[i] == b' ' {
        i += 1;
    }
    if i >= end || bytes[i] != b':' {
        return None;
    }
    i += 1;
    while i < end && bytes[i] == b' ' {
        i += 1;
    }
    let value = i;
    i += number::scan_decimal(&bytes[i..end]);
    if i == value {
        return None;
    }
    let value_end = i;
    while i < end && matches!(bytes[i], b' ' | b'\t' | b'\r') {
        i += 1;
    }
    if i < end && bytes[i] != b'\n' {
        return None;
    }
    Some((target as u32, (value, value_end), i))
}

/// Reads the lines of `range` (whole lines; `first` if the block starts
/// the model section, so that its first state must be state 0).
fn read_block(
    r: &Reader<'_>,
    range: std::ops::Range<usize>,
    first: bool,
    n: u32,
    fix_deadlocks: bool,
) -> Result<Block, ModelError> {
    let text = r.text;
    let bytes = text.as_bytes();
    let mut block = Block {
        builder: None,
        first: None,
        labels: Vec::new(),
        deadlock_line: None,
    };
    let mut label_index: rustc_hash::FxHashMap<&str, usize> = Default::default();
    let mut action_index: rustc_hash::FxHashMap<&str, u32> = Default::default();
    let mut values = number::ValueCache::new();
    let mut state: Option<u32> = None;
    let mut state_span = (0usize, 0usize);
    let mut choice: Option<OpenChoice> = None;
    // The builder starts at the block's first state line (state 0 in the
    // first block, which the order check ensures).
    let mut b: Option<MdpBuilder> = None;
    let reserve_len = range.len();
    fn close_choice(
        r: &Reader,
        b: &mut MdpBuilder,
        c: &mut Option<OpenChoice>,
    ) -> Result<(), ModelError> {
        let Some(ch) = c.take() else {
            return Ok(());
        };
        let span = (ch.start, ch.end - ch.start);
        if let Some(t) = ch.intervals {
            let checked =
                interval::check_choice(t).map_err(|message| ModelError::BadProbability {
                    message,
                    state: ch.state.to_string(),
                    src: r.src(),
                    span: span.into(),
                })?;
            return b.interval_choice(ch.action, checked);
        }
        b.close_distribution(ch.action)?
            .map_err(|BadSum { sum }| ModelError::BadProbability {
                message: format!("the probabilities of this choice sum to {sum}, not 1"),
                state: ch.state.to_string(),
                src: r.src(),
                span: span.into(),
            })
    }
    fn close_state(
        r: &Reader,
        b: &mut MdpBuilder,
        s: Option<u32>,
        span: (usize, usize),
    ) -> Result<(), ModelError> {
        if let Some(s) = s {
            b.end_state()?.map_err(|_| ModelError::Deadlock {
                state: s.to_string(),
                src: r.src(),
                span: span.into(),
            })?;
        }
        Ok(())
    }
    let mut pos = range.start;
    while pos < range.end {
        let mut lead = pos;
        while lead < range.end && matches!(bytes[lead], b' ' | b'\t') {
            lead += 1;
        }
        // The common line, `TARGET : PROBABILITY` with a decimal, first:
        // anything else (a fraction, an interval, a bad value) takes the
        // general path below with its diagnostics.
        if let (Some(ch), Some(b)) = (&mut choice, &mut b) {
            if ch.intervals.is_none() {
                if let Some((target, (v0, v1), line_end)) = transition_line(bytes, lead, range.end)
                {
                    if let Some(p) =
                        values.get_in(bytes, v0, v1, |p| b.probabilities_mut().intern(p))
                    {
                        if target < n && p.value() >= 0.0 && p.value().is_finite() {
                            ch.end = line_end;
                            if p.value() > 0.0 {
                                b.transition_interned(target, p);
                            }
                            pos = line_end + 1;
                            continue;
                        }
                    }
                }
            }
        }
        let line_end = memchr::memchr(b'\n', &bytes[pos..range.end]).map_or(range.end, |i| pos + i);
        let o = pos;
        let line = text[pos..line_end].trim_end_matches('\r');
        pos = line_end + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with("//") {
            continue;
        }
        let to = o + (line.len() - line.trim_start().len());
        if let Some(rest) = t.strip_prefix("state ") {
            if let Some(b) = &mut b {
                close_choice(r, b, &mut choice)?;
                close_state(r, b, state, state_span)?;
            }
            let mut parts = rest.split_whitespace();
            let id_text = parts.next().unwrap_or("");
            let id: u32 = id_text
                .parse()
                .map_err(|_| r.syntax("expected a state number", to, t.len()))?;
            let expected = match state {
                Some(s) => s + 1,
                None if first => 0,
                None => id,
            };
            if id != expected {
                return Err(state_order(r, expected, id, (to, t.len())));
            }
            if id >= n {
                return Err(r.syntax(
                    format!("state {id} is beyond @nr_states = {n}"),
                    to,
                    t.len(),
                ));
            }
            let b = b.get_or_insert_with(|| {
                let mut b = MdpBuilder::starting_at(id, fix_deadlocks);
                // A transition line is at least 8 bytes (`\t\t0 : 1\n`);
                // the reservation is address space, touched only as used.
                b.reserve(reserve_len / 24, reserve_len / 8);
                b
            });
            // States are in order, so the file's index is the builder's.
            let begun = b.begin_state();
            debug_assert_eq!(begun, id);
            if state.is_none() {
                block.first = Some((id, (to, t.len())));
            }
            state = Some(id);
            state_span = (to, t.len());
            // Labels: the words after the index, skipping [rewards], {valuations} and !rates.
            let mut rest = rest.trim_start()[id_text.len()..].trim();
            while !rest.is_empty() {
                if let Some(close) = match rest.as_bytes()[0] {
                    b'[' => Some(']'),
                    b'{' => Some('}'),
                    _ => None,
                } {
                    let end = rest
                        .find(close)
                        .ok_or_else(|| r.syntax(format!("missing `{close}`"), to, t.len()))?;
                    rest = rest[end + 1..].trim_start();
                    continue;
                }
                if rest.starts_with('!') {
                    let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
                    rest = rest[end..].trim_start();
                    continue;
                }
                let (name, after) = if let Some(q) = rest.strip_prefix('"') {
                    let end = q
                        .find('"')
                        .ok_or_else(|| r.syntax("unterminated label", to, t.len()))?;
                    (&q[..end], &q[end + 1..])
                } else {
                    let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
                    (&rest[..end], &rest[end..])
                };
                let k = match label_index.get(name) {
                    Some(&k) => k,
                    None => {
                        // A name is checked where it first occurs: in the
                        // whole file, that is in the first block that has it.
                        if let Some(why) = crate::names::refusal("label name", name) {
                            return Err(r.syntax(why, to, t.len()));
                        }
                        block.labels.push((name.to_string(), Vec::new()));
                        label_index.insert(name, block.labels.len() - 1);
                        block.labels.len() - 1
                    }
                };
                if name == "deadlock" && block.deadlock_line.is_none() {
                    block.deadlock_line = Some((to, t.len()));
                }
                block.labels[k].1.push(id);
                rest = after.trim_start();
            }
        } else if let Some(rest) = t.strip_prefix("action ") {
            let (Some(s), Some(b)) = (state, &mut b) else {
                return Err(r.syntax("action before the first state", to, t.len()));
            };
            close_choice(r, b, &mut choice)?;
            let name = rest.split_whitespace().next().unwrap_or("");
            let name = if name == NO_LABEL {
                ""
            } else {
                name.trim_matches('"')
            };
            let a = match action_index.get(name) {
                Some(&a) => a,
                None => {
                    if let Some(why) = crate::names::refusal("action name", name) {
                        return Err(r.syntax(why, to, t.len()));
                    }
                    let a = b.action(name).unwrap_or_else(|| b.add_action(name));
                    action_index.insert(name, a);
                    a
                }
            };
            if b.num_choices() >= u32::MAX as usize - 1 {
                return Err(ModelError::TooLarge { what: "choices" });
            }
            choice = Some(OpenChoice {
                start: to,
                end: o + line.len(),
                state: s,
                action: a,
                intervals: None,
            });
        } else if let Some((target, value)) = t.split_once(':') {
            let (Some(ch), Some(b)) = (&mut choice, &mut b) else {
                return Err(r.syntax("transition outside an action", to, t.len()));
            };
            ch.end = o + line.len();
            let target: u32 = target
                .trim()
                .parse()
                .map_err(|_| r.syntax("expected a target state number", to, t.len()))?;
            if target >= n {
                return Err(r.syntax(
                    format!("target state {target} is beyond @nr_states = {n}"),
                    to,
                    t.len(),
                ));
            }
            if value.trim_start().starts_with('[') {
                let (lo, hi) = interval::parse_interval(value, parse_prob).ok_or_else(|| {
                    r.syntax(
                        "expected an interval [lo, hi] of probabilities",
                        to,
                        t.len(),
                    )
                })?;
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 1.0) {
                    return Err(ModelError::BadProbability {
                        message: format!("interval [{lo}, {hi}] is not within 0 ≤ lo ≤ hi ≤ 1"),
                        state: ch.state.to_string(),
                        src: r.src(),
                        span: (to, t.len()).into(),
                    });
                }
                let list = match &mut ch.intervals {
                    Some(list) => list,
                    None => {
                        // The choice's point transitions so far become
                        // point intervals.
                        let moved = b
                            .pending_succ()
                            .iter()
                            .zip(b.pending_probs())
                            .map(|(&s, p)| (s, p, p))
                            .collect();
                        b.drop_pending();
                        ch.intervals.insert(moved)
                    }
                };
                list.push((target, lo, hi));
                continue;
            }
            let p = parse_prob(value.trim())
                .ok_or_else(|| r.syntax("expected a probability (decimal or p/q)", to, t.len()))?;
            if !(p >= 0.0 && p.is_finite()) {
                return Err(ModelError::BadProbability {
                    message: format!("probability {p}"),
                    state: ch.state.to_string(),
                    src: r.src(),
                    span: (to, t.len()).into(),
                });
            }
            if let Some(list) = &mut ch.intervals {
                list.push((target, p, p));
            } else if p > 0.0 {
                b.transition(target, p);
            }
        } else {
            return Err(r.syntax(format!("unexpected line `{t}`"), to, t.len()));
        }
    }
    if let Some(b) = &mut b {
        close_choice(r, b, &mut choice)?;
        close_state(r, b, state, state_span)?;
    }
    block.builder = b;
    Ok(block)
}

/// The error for a state line whose number does not continue the states
/// before it.
fn state_order(r: &Reader<'_>, expected: u32, id: u32, span: (usize, usize)) -> ModelError {
    r.syntax(
        format!("expected state {expected}, found state {id} (states must be in order)"),
        span.0,
        span.1,
    )
}

/// Parses `0.25`, `1`, `1e-3` or `1/4`.
fn parse_prob(s: &str) -> Option<f64> {
    match s.split_once('/') {
        Some((a, b)) => {
            let (a, b): (f64, f64) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
            (b != 0.0).then_some(a / b)
        }
        None => s.parse().ok(),
    }
}

/// Writes `mdp` in DRN. Labels are written per state, so labels no state
/// has are lost; `""` actions are written as `__NOLABEL__`. Probabilities
/// use Rust's shortest round-trip formatting, so reading the file back
/// gives the same `f64`s.
pub fn write(mdp: &Mdp) -> String {
    let mut out = String::new();
    let value_type = if mdp.intervals.is_some() {
        "double-interval"
    } else {
        "double"
    };
    let _ = write!(
        out,
        "// Exported by shieldc\n@type: MDP\n@value_type: {value_type}\n@parameters\n\n@reward_models\n\n"
    );
    let _ = writeln!(
        out,
        "@nr_states\n{}\n@nr_choices\n{}\n@model",
        mdp.num_states,
        mdp.num_choices()
    );
    for s in 0..mdp.num_states {
        let _ = write!(out, "state {s}");
        for l in &mdp.labels {
            if l.contains(s) {
                if l.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
                    && !l.name.is_empty()
                {
                    let _ = write!(out, " {}", l.name);
                } else {
                    let _ = write!(out, " \"{}\"", l.name);
                }
            }
        }
        out.push('\n');
        for c in mdp.choices(s) {
            let name = mdp
                .action_names
                .get(mdp.choice_action[c] as usize)
                .map_or("", String::as_str);
            let _ = writeln!(
                out,
                "\taction {}",
                if name.is_empty() { NO_LABEL } else { name }
            );
            for t in mdp.transitions(c) {
                match &mdp.intervals {
                    Some(iv) => {
                        let _ = writeln!(
                            out,
                            "\t\t{} : [{:?}, {:?}]",
                            mdp.succ[t], iv.lo[t], iv.hi[t]
                        );
                    }
                    None => {
                        let _ = writeln!(out, "\t\t{} : {:?}", mdp.succ[t], mdp.prob[t]);
                    }
                }
            }
        }
    }
    out
}
