//! Scripts for the `shield-check` firmware: the host runs each step on its
//! own shield-core and records the result the target must reproduce.
//!
//! The byte format and the result encodings are those of
//! `firmware/qemu-tests/src/lib.rs` (the firmware side); the two must agree.

use shield_core::{Decision, Mode, Shield, Table, Verdict};

use super::tables::Rng;

const MAGIC: &[u8; 4] = b"SCRP";

/// Operation codes of `qemu_tests::Op`.
#[derive(Debug, Clone, Copy)]
pub enum Op {
    Reset = 1,
    Observe = 2,
    Filter = 3,
    Allowed = 4,
    SetMode = 5,
    AllowedAtLeast = 6,
    /// One value of the valuation the next `ObserveValuation` passes.
    Value = 7,
    /// `observe_valuation` of the values pushed; `arg` = their number.
    ObserveValuation = 8,
}

fn verdict_code(v: Verdict) -> u32 {
    match v {
        Verdict::Safe => 0,
        Verdict::Violated => 1,
        _ => 2,
    }
}

/// What the target checks after an `observe` or `observe_valuation`.
pub fn observe_code(shield: &Shield<'_, '_>) -> u32 {
    verdict_code(shield.verdict())
        | (shield.bad_prefix_seen() as u32) << 8
        | shield.dfa_state() << 16
}

/// What the target checks after a `filter`.
pub fn decision_code(d: &Decision) -> u32 {
    d.action as u32 | (d.intervened as u32) << 8 | verdict_code(d.verdict()) << 16
}

/// The records of a script, with their expected results given by the
/// caller (for scripts whose expectations come from another table than
/// the one the target runs, `qemu::valuations`).
#[derive(Debug, Default)]
pub struct Records {
    bytes: Vec<u8>,
    n: u32,
}

impl Records {
    /// Appends one record.
    pub fn push(&mut self, op: Op, arg: u32, expect: u32) {
        self.bytes.extend_from_slice(&[op as u8, 0, 0, 0]);
        self.bytes.extend_from_slice(&arg.to_le_bytes());
        self.bytes.extend_from_slice(&expect.to_le_bytes());
        self.n += 1;
    }

    /// Appends an `observe_valuation` of `values` expecting `expect`: one
    /// `Value` record per value, then the call.
    pub fn observe_valuation(&mut self, values: &[i32], expect: u32) {
        for &x in values {
            self.push(Op::Value, x as u32, 0);
        }
        self.push(Op::ObserveValuation, values.len() as u32, expect);
    }

    /// The number of records so far.
    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// The script bytes and the number of records.
    pub fn finish(self) -> (Vec<u8>, u32) {
        let mut out = Vec::with_capacity(8 + self.bytes.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&self.n.to_le_bytes());
        out.extend_from_slice(&self.bytes);
        (out, self.n)
    }
}

/// A script under construction, driving a host shield alongside.
struct Builder<'t, 'a> {
    shield: Shield<'t, 'a>,
    records: Records,
}

impl<'t, 'a> Builder<'t, 'a> {
    fn push(&mut self, op: Op, arg: u32, expect: u32) {
        self.records.push(op, arg, expect);
    }

    fn reset(&mut self) {
        self.shield.reset();
        self.push(Op::Reset, 0, 0);
    }

    fn mode(&mut self, monitor: bool) {
        self.shield.set_mode(if monitor {
            Mode::MonitorOnly
        } else {
            Mode::Enforce
        });
        self.push(Op::SetMode, monitor as u32, 0);
    }

    fn observe(&mut self, s: u32) {
        self.shield.observe(s);
        let e = observe_code(&self.shield);
        self.push(Op::Observe, s, e);
    }

    fn filter(&mut self, p: u32) {
        let e = decision_code(&self.shield.filter(p));
        self.push(Op::Filter, p, e);
    }

    fn allowed(&mut self) {
        let e = self.shield.allowed().bits();
        self.push(Op::Allowed, 0, e);
    }

    fn allowed_at_least(&mut self, threshold: u16) {
        let e = self.shield.allowed_at_least(threshold).bits();
        self.push(Op::AllowedAtLeast, threshold as u32, e);
    }

    fn finish(self) -> (Vec<u8>, u32) {
        self.records.finish()
    }
}

/// A script for `table` of at most `max_steps` records: in both modes, every
/// pair of consecutive abstract states (plus out-of-range ones) with every
/// proposal when the table is small enough, else a random walk of the same
/// kinds of steps. Returns the script bytes and the number of steps.
pub fn build(table: &Table<'_>, seed: u64, max_steps: usize) -> (Vec<u8>, u32) {
    let s = table.num_states();
    let k = table.num_actions();
    let quant = table.body().quant.is_some();
    // Inputs beyond the table: the next index, and the largest u32.
    let states: Vec<u32> = (0..s).chain([s, u32::MAX]).collect();
    let proposals: Vec<u32> = (0..k).chain([k, k + 1, u32::MAX]).collect();
    let mut b = Builder {
        shield: Shield::new(table),
        records: Records::default(),
    };
    // Fresh shield: out of model until the first observation.
    b.allowed();
    b.filter(0);
    let per_pair = 4 + proposals.len() + quant as usize * 3;
    let exhaustive = 2 * states.len() * states.len() * per_pair <= max_steps;
    let mut rng = Rng::new(seed);
    let thresholds = [0u16, 32768, u16::MAX];
    if exhaustive {
        for monitor in [false, true] {
            for &s1 in &states {
                for &s2 in &states {
                    b.reset();
                    b.mode(monitor);
                    b.observe(s1);
                    b.observe(s2);
                    b.allowed();
                    for &p in &proposals {
                        b.filter(p);
                    }
                    if quant {
                        for t in thresholds {
                            b.allowed_at_least(t);
                        }
                    }
                }
            }
        }
    } else {
        b.reset();
        while b.records.len() + 8 < max_steps {
            match rng.below(100) {
                0 => b.reset(),
                1 => b.mode(rng.below(2) == 1),
                2..=4 => b.observe(states[rng.below(states.len() as u32) as usize]),
                5..=40 => b.observe(rng.below(s)),
                41..=50 => b.allowed(),
                51..=55 if quant => b.allowed_at_least(rng.next_u64() as u16),
                _ => b.filter(proposals[rng.below(proposals.len() as u32) as usize]),
            }
        }
    }
    b.finish()
}
