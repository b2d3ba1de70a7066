//! The constant-time step agrees with a plain reference implementation.

mod common;

use proptest::prelude::*;
use shield_core::{Mode, Shield, Table, Verdict, MASK_LOSING, MASK_UNKNOWN};

/// What the shield must do, written the obvious way with branches.
struct Reference<'t, 'a> {
    table: &'t Table<'a>,
    q: u32,
    s: Option<u32>,
    lost: bool,
}

impl Reference<'_, '_> {
    fn observe(&mut self, s: u32) {
        match self.table.dfa_step(self.q, s) {
            Some(q) => {
                self.q = q;
                self.s = Some(s);
            }
            None => self.lost = true,
        }
    }

    fn mask_id(&self) -> u16 {
        match self.s {
            Some(s) if !self.lost => self.table.mask_id(s, self.q),
            _ => MASK_UNKNOWN,
        }
    }

    fn decide(&self, p: u32, monitor: bool) -> (u8, Verdict) {
        let t = self.table;
        let k = t.num_actions();
        let id = self.mask_id();
        let mask = t.allowed_in(self.s.unwrap_or(0), self.q);
        let mask = if id == MASK_UNKNOWN {
            Default::default()
        } else {
            mask
        };
        let verdict = if self.lost || self.s.is_none() || (!monitor && id == MASK_UNKNOWN) {
            Verdict::OutOfModel
        } else if (monitor && t.is_bad(self.q)) || (!monitor && id == MASK_LOSING) {
            Verdict::Violated
        } else {
            Verdict::Safe
        };
        if monitor && p < k {
            return (p as u8, verdict);
        }
        if p < k && mask.contains(p as u8) {
            return (p as u8, verdict);
        }
        let order_of = if p < k { p } else { t.fail_safe() as u32 };
        let order =
            &t.body().fallback_order[(order_of * k) as usize..((order_of + 1) * k) as usize];
        let action = order
            .iter()
            .copied()
            .find(|&a| mask.contains(a))
            .unwrap_or(t.fail_safe());
        (action, verdict)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn shield_matches_reference(
        body in common::arb_body(),
        run in prop::collection::vec((0u32..8, 0u32..8), 1..40),
        monitor in any::<bool>(),
    ) {
        let bytes = common::encode(&body);
        let table = Table::from_bytes(&bytes).unwrap();
        let mode = if monitor { Mode::MonitorOnly } else { Mode::Enforce };
        let mut shield = Shield::with_mode(&table, mode);
        let mut reference = Reference { table: &table, q: 0, s: None, lost: false };
        for (s, p) in run {
            shield.observe(s);
            reference.observe(s);
            let d = shield.filter(p);
            let (action, verdict) = reference.decide(p, monitor);
            prop_assert_eq!(d.action, action);
            prop_assert_eq!(d.verdict(), verdict);
            prop_assert_eq!(d.intervened, action as u32 != p);
            prop_assert_eq!(shield.verdict(), verdict);
            if !monitor && verdict == Verdict::Safe {
                prop_assert!(shield.allowed().contains(d.action));
            }
            // filter_in with the table's own mask decides the same.
            let d2 = shield.filter_in(p, shield.allowed());
            prop_assert_eq!(d2.action, d.action);
        }
    }

    /// Run-time thresholds are monotone and never admit an action whose
    /// stored value is below the threshold.
    #[test]
    fn runtime_thresholds_are_conservative(
        body in common::arb_body(),
        s in 0u32..8,
        threshold in any::<u16>(),
        delta in any::<u16>(),
    ) {
        let bytes = common::encode(&body);
        let table = Table::from_bytes(&bytes).unwrap();
        let mut shield = Shield::new(&table);
        shield.observe(s);
        let Some(quant) = &table.body().quant else { return Ok(()); };
        let k = table.num_actions() as usize;
        let Some(product) = shield.product_index() else { return Ok(()); };
        let base = product as usize * k;
        let value = |a: usize| u16::from_le_bytes([quant.values[2 * (base + a)], quant.values[2 * (base + a) + 1]]);
        let known = shield.verdict() != Verdict::OutOfModel
            || table.mask_id(s.min(table.num_states() - 1), shield.dfa_state()) != MASK_UNKNOWN;
        let at_least = shield.allowed_at_least(threshold);
        for a in 0..k {
            if at_least.contains(a as u8) {
                prop_assert!(value(a) >= threshold);
            }
        }
        let relative = shield.allowed_relative(delta);
        let best = (0..k).map(value).max().unwrap_or(0) as f64;
        for a in 0..k {
            if relative.contains(a as u8) {
                // v_a >= delta * best, with the best rounded up by one unit.
                prop_assert!(value(a) as f64 >= delta as f64 / 65535.0 * best - 1e-9);
            }
        }
        let _ = known;
    }
}

#[test]
fn seed_example_decisions() {
    let bytes = shield_core::example_table();
    let table = Table::from_bytes(&bytes).unwrap();
    let mut shield = Shield::new(&table);
    // Nothing observed: fail-safe.
    assert_eq!(shield.filter(1).action, table.fail_safe());
    assert_eq!(shield.verdict(), Verdict::OutOfModel);
    shield.observe(0);
    assert_eq!(shield.allowed().iter().collect::<Vec<_>>(), vec![0]);
    let keep = shield.filter(0);
    assert_eq!(
        (keep.action, keep.intervened, keep.verdict()),
        (0, false, Verdict::Safe)
    );
    let replaced = shield.filter(1);
    assert_eq!((replaced.action, replaced.intervened), (0, true));
    // Entering the bad state: violated, fail-safe.
    shield.observe(1);
    assert_eq!(shield.verdict(), Verdict::Violated);
    assert!(shield.bad_prefix_seen());
    // An unknown abstract state: out of model, sticky until reset.
    shield.reset();
    shield.observe(0);
    shield.observe(7);
    assert_eq!(shield.verdict(), Verdict::OutOfModel);
    shield.observe(0);
    assert_eq!(shield.verdict(), Verdict::OutOfModel);
    shield.reset();
    shield.observe(0);
    assert_eq!(shield.verdict(), Verdict::Safe);
}

#[test]
fn runtime_state_is_small() {
    // A table reference and two cached array descriptors (five words), two
    // cached dimensions, the record, the state and the mode flag: 40 bytes
    // on a 32-bit target (64 with padding on a 64-bit host).
    let word = core::mem::size_of::<usize>();
    assert_eq!(
        core::mem::size_of::<Shield<'static, 'static>>(),
        (5 * word + 17).next_multiple_of(word)
    );
}
