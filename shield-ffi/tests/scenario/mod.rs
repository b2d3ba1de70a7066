//! The fixed scenario of the C interface's "same decisions" check, and the
//! lines the Rust API gives for it.
//!
//! Shared by `shield-ffi/tests/same_decisions.rs` (which runs it through
//! the `extern "C"` functions from Rust) and `cargo xtask ffi` (which
//! writes it into the C test program as an array, runs that program on the
//! host and under QEMU, and compares its output with [`rust_lines`] line
//! for line); the xtask includes this file with `#[path]`.
//!
//! Each step is one operation (nothing, observe an index, observe a
//! valuation, reset, set the mode) followed by the verdict, the allowed
//! mask and one proposal filtered. The line of a step is
//!
//! ```text
//! step 12: observe_valuation n=4 1 -2 0 5 -> 0; verdict safe; allowed 0x00000005; filter 3 -> 2 intervened; 0
//! ```
//!
//! with the status codes of `shield.h` (`-> 0` the operation's, the last
//! number `shield_filter`'s). Here they are computed from the Rust API's
//! own answers (`Table::row_of`, the dimensions), independently of
//! shield-ffi.
#![allow(dead_code)]

use shield_core::{Mode, Shield, Table, Verdict};

/// Step operation: nothing (report the current state).
pub const OP_NONE: u32 = 0;
/// Step operation: `observe(arg)` / `shield_observe_index`.
pub const OP_OBSERVE_INDEX: u32 = 1;
/// Step operation: `observe_valuation(values)` / `shield_observe_valuation`.
pub const OP_OBSERVE_VALUATION: u32 = 2;
/// Step operation: `reset()` / `shield_reset`.
pub const OP_RESET: u32 = 3;
/// Step operation: set the mode `arg` (0 enforce, 1 monitor, else invalid).
pub const OP_MODE: u32 = 4;

/// `SHIELD_STATUS_OK`.
pub const OK: u32 = 0;
/// `SHIELD_STATUS_STATE_OUT_OF_RANGE`.
pub const STATE_OUT_OF_RANGE: u32 = 7;
/// `SHIELD_STATUS_VALUATION_LENGTH`.
pub const VALUATION_LENGTH: u32 = 8;
/// `SHIELD_STATUS_UNKNOWN_VALUATION`.
pub const UNKNOWN_VALUATION: u32 = 9;
/// `SHIELD_STATUS_ACTION_OUT_OF_RANGE`.
pub const ACTION_OUT_OF_RANGE: u32 = 10;
/// `SHIELD_STATUS_INVALID_MODE`.
pub const INVALID_MODE: u32 = 11;

/// One step of the scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// One of the `OP_*` operations.
    pub op: u32,
    /// The state index (`OP_OBSERVE_INDEX`) or mode (`OP_MODE`).
    pub arg: u32,
    /// The valuation (`OP_OBSERVE_VALUATION`; its length may be wrong on
    /// purpose).
    pub values: Vec<i32>,
    /// The proposal filtered after the operation (may be `>= K`).
    pub proposed: u32,
}

/// A reproducible generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u32) -> u32 {
        (self.next() % n.max(1) as u64) as u32
    }
}

fn step(op: u32, arg: u32, values: Vec<i32>, proposed: u32) -> Step {
    Step {
        op,
        arg,
        values,
        proposed,
    }
}

/// A valuation of `table`'s encoder: mostly in range, each value just
/// outside its range one time in 24.
fn valuation(table: &Table<'_>, rng: &mut Rng) -> Vec<i32> {
    table
        .encoder()
        .variables()
        .map(|(_, lo, hi)| match rng.below(48) {
            0 => lo.saturating_sub(1),
            1 => hi.saturating_add(1),
            _ => {
                let span = (hi as i64 - lo as i64 + 1) as u64;
                (lo as i64 + (rng.next() % span) as i64) as i32
            }
        })
        .collect()
}

/// The scenario being built: the steps so far and a shield that has run
/// them, so that the builder can reset a shield that is out of the model
/// (which is sticky after an unknown state) before most observations.
struct Builder<'t, 'a> {
    steps: Vec<Step>,
    shield: Shield<'t, 'a>,
    rng: Rng,
}

impl Builder<'_, '_> {
    /// Adds `st`; before an observation, a reset first when the shield is
    /// out of the model, three times in four.
    fn push(&mut self, st: Step) {
        let observes = st.op == OP_OBSERVE_INDEX || st.op == OP_OBSERVE_VALUATION;
        if observes && self.shield.verdict() == Verdict::OutOfModel && self.rng.below(4) != 0 {
            let p = self.rng.below(self.shield.table().num_actions() + 1);
            self.push_raw(step(OP_RESET, 0, vec![], p));
        }
        self.push_raw(st);
    }

    fn push_raw(&mut self, st: Step) {
        match st.op {
            OP_OBSERVE_INDEX => self.shield.observe(st.arg),
            OP_OBSERVE_VALUATION => self.shield.observe_valuation(&st.values),
            OP_RESET => self.shield.reset(),
            OP_MODE if st.arg == 0 => self.shield.set_mode(Mode::Enforce),
            OP_MODE if st.arg == 1 => self.shield.set_mode(Mode::MonitorOnly),
            _ => {}
        }
        self.steps.push(st);
    }
}

/// The scenario for `table`: the state before any observation, every
/// state in turn (with every proposal, `K` included), an out-of-range
/// state (sticky), monitor mode and an invalid mode, valuations
/// (reachable, out-of-range, of the wrong lengths), then a random run
/// mixing all of them; out of the model, most observations are preceded
/// by a reset, so that most steps decide in a known state.
pub fn steps(table: &Table<'_>) -> Vec<Step> {
    let s = table.num_states();
    let k = table.num_actions();
    let v = table.encoder().num_variables();
    let mut b = Builder {
        steps: Vec::new(),
        shield: Shield::new(table),
        rng: Rng(0x5eed_0019_ff1c_0de5),
    };
    b.push_raw(step(OP_NONE, 0, vec![], 0));
    for st in 0..s {
        b.push_raw(step(OP_OBSERVE_INDEX, st, vec![], st % (k + 1)));
    }
    b.push_raw(step(OP_RESET, 0, vec![], 0));
    b.push_raw(step(OP_OBSERVE_INDEX, 0, vec![], 0));
    b.push_raw(step(OP_OBSERVE_INDEX, s, vec![], 0));
    b.push_raw(step(OP_OBSERVE_INDEX, 0, vec![], k.min(1)));
    b.push_raw(step(OP_RESET, 0, vec![], k));
    b.push_raw(step(OP_MODE, 1, vec![], k - 1));
    for _ in 0..4 {
        let st = b.rng.below(s);
        let p = b.rng.below(k + 1);
        b.push(step(OP_OBSERVE_INDEX, st, vec![], p));
    }
    b.push_raw(step(OP_MODE, 7, vec![], 0));
    b.push_raw(step(OP_MODE, 0, vec![], 0));
    b.push_raw(step(OP_RESET, 0, vec![], 0));
    for _ in 0..40 {
        let values = valuation(table, &mut b.rng);
        let p = b.rng.below(k + 1);
        b.push(step(OP_OBSERVE_VALUATION, 0, values, p));
    }
    for n in [v + 1, v.saturating_sub(1), 0] {
        b.push_raw(step(OP_RESET, 0, vec![], 0));
        b.push_raw(step(OP_OBSERVE_VALUATION, 0, vec![0; n], 0));
    }
    b.push_raw(step(OP_RESET, 0, vec![], 0));
    for _ in 0..80 {
        let p = b.rng.below(k + 1);
        let st = match b.rng.below(16) {
            0 => step(OP_RESET, 0, vec![], p),
            1 => step(OP_MODE, b.rng.below(2), vec![], p),
            2 => step(OP_OBSERVE_INDEX, s + b.rng.below(3), vec![], p),
            3..=9 => step(OP_OBSERVE_INDEX, b.rng.below(s), vec![], p),
            _ => step(OP_OBSERVE_VALUATION, 0, valuation(table, &mut b.rng), p),
        };
        b.push(st);
    }
    b.steps
}

/// The name of a verdict in the lines.
pub fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Safe => "safe",
        Verdict::Violated => "violated",
        _ => "out-of-model",
    }
}

/// The line of step `i`.
#[allow(clippy::too_many_arguments)]
pub fn line(
    i: usize,
    step: &Step,
    status: u32,
    verdict: &str,
    mask: u32,
    action: u32,
    intervened: bool,
    filter_status: u32,
) -> String {
    let op = match step.op {
        OP_NONE => "none".to_string(),
        OP_OBSERVE_INDEX => format!("observe_index {}", step.arg),
        OP_OBSERVE_VALUATION => {
            let mut s = format!("observe_valuation n={}", step.values.len());
            for x in &step.values {
                s.push_str(&format!(" {x}"));
            }
            s
        }
        OP_RESET => "reset".to_string(),
        _ => format!("mode {}", step.arg),
    };
    format!(
        "step {i}: {op} -> {status}; verdict {verdict}; allowed 0x{mask:08x}; filter {} -> {action}{}; {filter_status}",
        step.proposed,
        if intervened { " intervened" } else { "" }
    )
}

/// The lines the Rust API (`shield_core::Shield`) gives for `steps` on
/// `table`.
pub fn rust_lines(table: &Table<'_>, steps: &[Step]) -> Vec<String> {
    let s = table.num_states();
    let k = table.num_actions();
    let v = table.encoder().num_variables();
    let mut shield = Shield::new(table);
    let mut lines = Vec::with_capacity(steps.len());
    for (i, st) in steps.iter().enumerate() {
        let status = match st.op {
            OP_NONE => OK,
            OP_OBSERVE_INDEX => {
                shield.observe(st.arg);
                if st.arg < s {
                    OK
                } else {
                    STATE_OUT_OF_RANGE
                }
            }
            OP_OBSERVE_VALUATION => {
                let status = if st.values.len() != v {
                    VALUATION_LENGTH
                } else if table.row_of(&st.values).is_some() {
                    OK
                } else {
                    UNKNOWN_VALUATION
                };
                shield.observe_valuation(&st.values);
                status
            }
            OP_RESET => {
                shield.reset();
                OK
            }
            _ => match st.arg {
                0 => {
                    shield.set_mode(Mode::Enforce);
                    OK
                }
                1 => {
                    shield.set_mode(Mode::MonitorOnly);
                    OK
                }
                _ => INVALID_MODE,
            },
        };
        let verdict = verdict_name(shield.verdict());
        let mask = shield.allowed().bits();
        let d = shield.filter(st.proposed);
        let filter_status = if st.proposed < k {
            OK
        } else {
            ACTION_OUT_OF_RANGE
        };
        lines.push(line(
            i,
            st,
            status,
            verdict,
            mask,
            d.action as u32,
            d.intervened,
            filter_status,
        ));
    }
    lines
}
