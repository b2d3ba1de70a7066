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
use crate::model::error::{source, ModelError, Source};
use crate::model::interval;
use crate::model::mdp::{Label, Mdp};
use crate::model::LoadOptions;

/// Storm's action name for choices without a label.
pub const NO_LABEL: &str = "__NOLABEL__";

struct Reader<'a> {
    text: &'a str,
    src: Source,
}

impl Reader<'_> {
    fn syntax(&self, message: impl Into<String>, start: usize, len: usize) -> ModelError {
        ModelError::Syntax {
            message: message.into(),
            src: self.src.clone(),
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

/// `TARGET : P` with a plain decimal `P` (no fraction, no interval):
/// `(target, p)`, or `None` for any other line (the general path reads or
/// refuses it).
#[inline]
fn simple_transition(t: &[u8]) -> Option<(u32, f64)> {
    let mut i = 0;
    let mut target: u64 = 0;
    while let Some(&d) = t.get(i).filter(|d| d.is_ascii_digit()) {
        target = target * 10 + u64::from(d - b'0');
        if target > u64::from(u32::MAX) {
            return None;
        }
        i += 1;
    }
    if i == 0 {
        return None;
    }
    while t.get(i) == Some(&b' ') {
        i += 1;
    }
    if t.get(i) != Some(&b':') {
        return None;
    }
    i += 1;
    while t.get(i) == Some(&b' ') {
        i += 1;
    }
    let value = t.get(i..)?;
    if value.is_empty()
        || value.iter().any(|&b| {
            !(b.is_ascii_digit() || b == b'.' || b == b'e' || b == b'E' || b == b'-' || b == b'+')
        })
    {
        return None;
    }
    let p: f64 = std::str::from_utf8(value).ok()?.parse().ok()?;
    Some((target as u32, p))
}

/// A choice being read: its span for diagnostics.
struct OpenChoice {
    start: usize,
    len: usize,
    state: u32,
    /// The choice's action.
    action: u32,
    /// `(target, lo, hi)` once the choice has an interval (its point
    /// transitions moved here as `[p, p]`); `None` for an exact choice.
    intervals: Option<Vec<(u32, f64, f64)>>,
}

/// Reads a DRN model from text; `name` names the file in diagnostics.
pub fn load_str(name: &str, text: &str, options: &LoadOptions) -> Result<Mdp, ModelError> {
    let r = Reader {
        text,
        src: source(name, text),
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
                src: r.src.clone(),
                span: (lines.header[model_start - 1].0, 6).into(),
                help: super::error::too_many_states_help(None),
            });
        }
    }
    let n = n as u32;
    let words = (n as usize).div_ceil(64);
    let mut b = MdpBuilder::new(Vec::new(), options.fix_deadlocks);
    b.reserve_states(n as usize + 1);
    let mut label_index: HashMap<String, usize> = HashMap::new();
    let mut labels: Vec<Label> = Vec::new();
    let mut add_label = |name: &str, s: u32, labels: &mut Vec<Label>| {
        let k = *label_index.entry(name.to_string()).or_insert_with(|| {
            labels.push(Label {
                name: name.to_string(),
                bits: vec![0; words],
            });
            labels.len() - 1
        });
        labels[k].bits[s as usize / 64] |= 1 << (s % 64);
    };
    let mut state: Option<u32> = None;
    let mut state_span = (0usize, 0usize);
    // The first state line that gives the reserved label "deadlock".
    let mut deadlock_line: Option<(usize, usize)> = None;
    let mut choice: Option<OpenChoice> = None;
    fn close_choice(
        r: &Reader,
        b: &mut MdpBuilder,
        c: &mut Option<OpenChoice>,
    ) -> Result<(), ModelError> {
        let Some(ch) = c.take() else {
            return Ok(());
        };
        if let Some(t) = ch.intervals {
            let checked =
                interval::check_choice(t).map_err(|message| ModelError::BadProbability {
                    message,
                    state: ch.state.to_string(),
                    src: r.src.clone(),
                    span: (ch.start, ch.len).into(),
                })?;
            return b.interval_choice(ch.action, checked);
        }
        b.close_distribution(ch.action)?
            .map_err(|BadSum { sum }| ModelError::BadProbability {
                message: format!("the probabilities of this choice sum to {sum}, not 1"),
                state: ch.state.to_string(),
                src: r.src.clone(),
                span: (ch.start, ch.len).into(),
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
                src: r.src.clone(),
                span: span.into(),
            })?;
        }
        Ok(())
    }
    // The header stopped at the `@model` line: the model's lines follow.
    debug_assert_eq!(lines.header.len(), model_start);
    while let Some((o, line)) = lines.next_line() {
        let t = line.trim();
        if t.is_empty() || t.starts_with("//") {
            continue;
        }
        let lead = line.len() - line.trim_start().len();
        let to = o + lead;
        // The common line, `TARGET : PROBABILITY` with a decimal, first:
        // anything else (a fraction, an interval, a bad value) takes the
        // general path below with its diagnostics.
        if let (Some(ch), Some((target, p))) = (&mut choice, simple_transition(t.as_bytes())) {
            if target < n && p >= 0.0 && p.is_finite() {
                ch.len = o + line.len() - ch.start;
                if let Some(list) = &mut ch.intervals {
                    list.push((target, p, p));
                } else if p > 0.0 {
                    b.transition(target, p);
                }
                continue;
            }
        }
        if let Some(rest) = t.strip_prefix("state ") {
            close_choice(&r, &mut b, &mut choice)?;
            close_state(&r, &mut b, state, state_span)?;
            let mut parts = rest.split_whitespace();
            let id_text = parts.next().unwrap_or("");
            let expected = state.map_or(0, |s| s + 1);
            let id: u32 = id_text
                .parse()
                .map_err(|_| r.syntax("expected a state number", to, t.len()))?;
            if id != expected {
                return Err(r.syntax(
                    format!(
                        "expected state {expected}, found state {id} (states must be in order)"
                    ),
                    to,
                    t.len(),
                ));
            }
            if id >= n {
                return Err(r.syntax(
                    format!("state {id} is beyond @nr_states = {n}"),
                    to,
                    t.len(),
                ));
            }
            // States are in order, so the file's index is the builder's.
            let begun = b.begin_state();
            debug_assert_eq!(begun, id);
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
                if let Some(why) = crate::names::refusal("label name", name) {
                    return Err(r.syntax(why, to, t.len()));
                }
                if name == "deadlock" && deadlock_line.is_none() {
                    deadlock_line = Some((to, t.len()));
                }
                add_label(name, id, &mut labels);
                rest = after.trim_start();
            }
        } else if let Some(rest) = t.strip_prefix("action ") {
            close_choice(&r, &mut b, &mut choice)?;
            let Some(s) = state else {
                return Err(r.syntax("action before the first state", to, t.len()));
            };
            let name = rest.split_whitespace().next().unwrap_or("");
            let name = if name == NO_LABEL {
                ""
            } else {
                name.trim_matches('"')
            };
            let a = match b.action(name) {
                Some(a) => a,
                None => {
                    if let Some(why) = crate::names::refusal("action name", name) {
                        return Err(r.syntax(why, to, t.len()));
                    }
                    b.add_action(name)
                }
            };
            if b.num_choices() >= u32::MAX as usize - 1 {
                return Err(ModelError::TooLarge { what: "choices" });
            }
            choice = Some(OpenChoice {
                start: to,
                len: t.len(),
                state: s,
                action: a,
                intervals: None,
            });
        } else if let Some((target, value)) = t.split_once(':') {
            let Some(ch) = &mut choice else {
                return Err(r.syntax("transition outside an action", to, t.len()));
            };
            ch.len = o + line.len() - ch.start;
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
                        src: r.src.clone(),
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
                    src: r.src.clone(),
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
    close_choice(&r, &mut b, &mut choice)?;
    close_state(&r, &mut b, state, state_span)?;
    let read = state.map_or(0, |s| s + 1);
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
