//! The running shield: the constant-time step.

use crate::bytes::{min, select, u16_at, u8_at};
use crate::table::{ROW_LEN, ROW_VERDICT, UNREACHABLE_ROW};
use crate::{ActionId, ActionSet, Table, MAX_ACTIONS};

/// What the shield concluded about the current product state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Verdict {
    /// Inside the winning region (shield mode) or no bad prefix seen
    /// (monitor mode).
    Safe,
    /// Shield mode: the product state is outside the winning region (which
    /// includes a bad prefix having been read); monitor mode: a bad prefix
    /// has been read. The fail-safe action goes out.
    Violated,
    /// The shield does not know where the system is: no state observed yet,
    /// an abstract state index the table does not have (sticky until
    /// [`Shield::reset`]), or a product state that was unreachable at compile
    /// time. The fail-safe action goes out.
    OutOfModel,
}

/// Whether the shield enforces or only watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Mode {
    /// Unsafe proposals are replaced (post-posed shield).
    Enforce,
    /// Proposals that are actions pass unchanged; only the verdict is computed.
    MonitorOnly,
}

/// The outcome of [`Shield::filter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Decision {
    /// The action to execute.
    pub action: ActionId,
    /// Whether `action` differs from the proposal.
    pub intervened: bool,
    /// Verdict code, see [`Decision::verdict`]; kept as a number so the step
    /// path does not branch to build the enum.
    status: u8,
}

impl Decision {
    /// The verdict for the state in which the decision was made.
    pub fn verdict(&self) -> Verdict {
        verdict_of(self.status)
    }
}

/// The verdict of a decision row's code ([`crate::table::verdict`]).
fn verdict_of(status: u8) -> Verdict {
    use crate::table::verdict;
    match status {
        verdict::SAFE => Verdict::Safe,
        verdict::VIOLATED => Verdict::Violated,
        _ => Verdict::OutOfModel,
    }
}

/// A running shield: a reference to a validated [`Table`], copies of the
/// two array descriptors the step path reads, and 17 bytes of state (four
/// `u32` and the mode flag): 40 bytes on a 32-bit MCU (checked at compile
/// time for 32-bit targets below; 64 bytes on a 64-bit host).
///
/// The run-time protocol is: [`observe`](Shield::observe) the abstract state
/// just entered, then ask [`allowed`](Shield::allowed) (pre-emptive shield) or
/// [`filter`](Shield::filter) a proposal (post-posed shield). Before the
/// first observation the verdict is [`Verdict::OutOfModel`].
///
/// ```
/// use shield_core::{Shield, Table, Verdict};
/// let bytes = shield_core::example_table();
/// let table = Table::from_bytes(&bytes).unwrap();
/// let mut shield = Shield::new(&table);
/// assert_eq!(shield.verdict(), Verdict::OutOfModel);
/// shield.observe(0);
/// let d = shield.filter(1); // propose `go`, which leaves the winning region
/// assert_eq!((d.action, d.intervened), (0, true)); // replaced by `stay`
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Shield<'t, 'a> {
    table: &'t Table<'a>,
    /// The table's step records, `(S + 1) × (Q + 1)` (copied out of the
    /// table so that `observe` loads the descriptor from `self` directly).
    step: &'a [[u8; 4]],
    /// The decision rows of the current mode, `R` of them.
    rows: &'a [[u8; ROW_LEN]],
    /// `S`: the clamp bound of abstract states; row `S` of `step` is the
    /// lost row, so an unknown state needs no branch.
    last_state: u32,
    /// `Q + 1`: the row length of `step`.
    columns: u32,
    /// The current step record: DFA state in bits 0..16, decision row in
    /// bits 16..32 (see [`crate::table::Body::step`]).
    record: u32,
    /// The last observed abstract state, clamped to `S`.
    state: u32,
    /// Whether `rows` is the monitor-only half.
    monitor: bool,
}

// The size docs/firmware.md and the README state for a 32-bit MCU: five
// words (the table reference and the two slice descriptors), four `u32`,
// the flag, padded to a word. `cargo xtask cross` builds this for every
// Cortex-M target, so a change of the struct that changes the size fails
// there (and the host test `runtime_state_is_small` checks the formula).
#[cfg(target_pointer_width = "32")]
const _: () = assert!(core::mem::size_of::<Shield<'static, 'static>>() == 40);

impl<'t, 'a> Shield<'t, 'a> {
    /// A shield in enforcing mode that has not observed anything yet.
    pub fn new(table: &'t Table<'a>) -> Self {
        Shield {
            table,
            step: table.step,
            rows: table.rows_enforce(),
            last_state: table.s,
            columns: table.q + 1,
            record: table.initial_record(),
            state: 0,
            monitor: false,
        }
    }

    /// A shield in the given mode.
    pub fn with_mode(table: &'t Table<'a>, mode: Mode) -> Self {
        let mut s = Self::new(table);
        s.set_mode(mode);
        s
    }

    /// Switches between enforcing and monitoring; the state is kept.
    pub fn set_mode(&mut self, mode: Mode) {
        self.monitor = mode == Mode::MonitorOnly;
        self.rows = if self.monitor {
            self.table.rows_monitor()
        } else {
            self.table.rows_enforce()
        };
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        if self.monitor {
            Mode::MonitorOnly
        } else {
            Mode::Enforce
        }
    }

    /// Back to the initial DFA state with nothing observed (clears the sticky
    /// out-of-model state); the mode is kept.
    pub fn reset(&mut self) {
        let mode = self.mode();
        *self = Shield::with_mode(self.table, mode);
    }

    /// The table this shield runs.
    pub fn table(&self) -> &'t Table<'a> {
        self.table
    }

    /// Advances the monitor: the system has entered abstract state `s`; the
    /// DFA reads the label of `s`.
    ///
    /// One table read: the step record at `min(s, S) · (Q + 1) + q` holds the
    /// next DFA state and the decision row of the product state entered
    /// (`docs/table-format.md`). Constant time: the same instructions run
    /// for every `s` and every current state. An `s` the table does not have
    /// reads row `S`, whose records all lead to the lost column `Q`, which
    /// only leads to itself: the shield is [`Verdict::OutOfModel`] until
    /// [`reset`](Shield::reset), since the DFA cannot know which letter it
    /// missed.
    #[inline(never)]
    pub fn observe(&mut self, s: u32) {
        // The loader proved `step.len() == (S + 1) · (Q + 1)` and every
        // record's DFA field `<= Q`, so with `s <= S` the index is in range
        // and cannot overflow; `get` still checks, which costs one compare
        // and keeps the code free of panics. The `None` arm is unreachable.
        let s = s.min(self.last_state);
        let q = self.record & 0xffff;
        let i = s.wrapping_mul(self.columns).wrapping_add(q);
        self.record = match self.step.get(i as usize) {
            Some(r) => u32::from_le_bytes(*r),
            None => self.record,
        };
        self.state = s;
    }

    /// Advances the monitor from a valuation of the model's variables (one
    /// value per variable of the table's encoder, in order): the row the
    /// table's encoder gives it, then [`observe`](Shield::observe). A
    /// valuation that is out of range or was not reachable at compile time
    /// is observed as the lost row `S`: [`Verdict::OutOfModel`] until
    /// [`reset`](Shield::reset). Constant time: the encoder runs the same
    /// instructions for every valuation ([`crate::encoder`]).
    ///
    /// ```
    /// # let bytes = shield_core::example_table();
    /// # let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// let mut shield = shield_core::Shield::new(&table);
    /// shield.observe_valuation(&[0]); // the example's variable `state` = 0
    /// assert_eq!(shield.verdict(), shield_core::Verdict::Safe);
    /// shield.observe_valuation(&[7]); // out of range
    /// assert_eq!(shield.verdict(), shield_core::Verdict::OutOfModel);
    /// ```
    #[inline(never)]
    pub fn observe_valuation(&mut self, values: &[i32]) {
        let s = self.table.encode(values);
        self.observe(s);
    }

    /// The decision row of the current state.
    #[inline(always)]
    fn row(&self) -> &'a [u8; ROW_LEN] {
        // Row indices were proven `< R` by the loader; the `None` arm is
        // unreachable and exists so that there is no panic path.
        match self.rows.get((self.record >> 16) as usize) {
            Some(row) => row,
            None => &UNREACHABLE_ROW,
        }
    }

    /// The actions allowed now (pre-emptive shield: let the policy choose
    /// among these). Empty when the shield does not know the state or the
    /// state is outside the winning region (in both modes: the mode only
    /// changes what [`filter`](Shield::filter) lets through).
    #[inline]
    pub fn allowed(&self) -> ActionSet {
        ActionSet::from_bits(self.table.row_mask((self.record >> 16) as usize))
    }

    /// Post-posed shield: keeps `proposed` when it is allowed, otherwise
    /// returns the first allowed action in `proposed`'s fallback order
    /// (minimal interference). Without an allowed action the fail-safe goes
    /// out. A `proposed` that is not an action (`>= K`) is refused and
    /// replaced following the fail-safe action's order.
    ///
    /// In [`Mode::MonitorOnly`] every proposal that is an action passes.
    ///
    /// One table read: entry `min(proposed, 32)` of the current decision
    /// row, precomputed by the compiler for both modes. Constant time, like
    /// [`observe`](Shield::observe).
    #[inline(never)]
    pub fn filter(&self, proposed: u32) -> Decision {
        let row = self.row();
        // `p <= 32 < ROW_LEN`: the compiler proves this read in range.
        let p = proposed.min(MAX_ACTIONS as u32) as usize;
        let action = row[p];
        Decision {
            action,
            intervened: action as u32 != proposed,
            status: row[ROW_VERDICT],
        }
    }

    /// The verdict for the current state.
    pub fn verdict(&self) -> Verdict {
        verdict_of(self.row()[ROW_VERDICT])
    }

    /// The current DFA state; `Q` (one past the last state) once the shield
    /// is lost after an unknown abstract state.
    pub fn dfa_state(&self) -> u32 {
        self.record & 0xffff
    }

    /// Whether the DFA is in a bad state (has read a bad prefix). Bad states
    /// of a safety DFA are a sink, so this stays true until
    /// [`reset`](Shield::reset) — except after an unknown abstract state,
    /// when the DFA state itself is unknown and this is `false`
    /// ([`verdict`](Shield::verdict) is then [`Verdict::OutOfModel`]).
    pub fn bad_prefix_seen(&self) -> bool {
        let q = self.dfa_state();
        q < self.table.q && self.table.is_bad(q)
    }

    /// The index `s · Q + q` of the current product state, or `None` before
    /// the first observation and once the shield is lost.
    pub fn product_index(&self) -> Option<u32> {
        let q = self.dfa_state();
        let fresh_or_lost = (self.record >> 16) as usize == self.table.lost_row();
        (self.state < self.table.s && q < self.table.q && !fresh_or_lost)
            .then(|| self.state * self.table.q + q)
    }

    /// The stored safety values of the current product state, if the table
    /// has the quantitative section and the state is known.
    fn quant_values(&self) -> Option<(&'a [u8], usize)> {
        let t = self.table;
        let quant = t.body.quant.as_ref()?;
        let mask_id = t.row_mask_id((self.record >> 16) as usize)?;
        if mask_id == crate::MASK_UNKNOWN as usize {
            return None;
        }
        let product = self.product_index()?;
        Some((quant.values, product as usize * t.k as usize))
    }

    /// The allowed actions under a run-time risk threshold: every action
    /// whose stored safety value is at least `threshold / 65535`. Requires
    /// the quantitative section (otherwise [`allowed`](Shield::allowed) is
    /// returned); empty when the state is unknown. Loops over all `K`
    /// actions: constant time per table.
    pub fn allowed_at_least(&self, threshold: u16) -> ActionSet {
        let t = self.table;
        if t.body.quant.is_none() {
            return self.allowed();
        }
        let Some((values, base)) = self.quant_values() else {
            return ActionSet::EMPTY;
        };
        let mut bits = 0u32;
        for a in 0..t.k {
            let v = u16_at(values, base + a as usize);
            bits |= ((v >= threshold) as u32) << a;
        }
        ActionSet::from_bits(bits)
    }

    /// The allowed actions under a run-time relative threshold (Jansen et
    /// al.): every action whose value is at least `delta` times the best
    /// action's value, `delta = delta_q16 / 65535`. The best value is rounded
    /// up by one unit so that quantisation never admits an action the exact
    /// values would reject. Requires the quantitative section; empty when
    /// the state is unknown.
    pub fn allowed_relative(&self, delta_q16: u16) -> ActionSet {
        let t = self.table;
        if t.body.quant.is_none() {
            return self.allowed();
        }
        let Some((values, base)) = self.quant_values() else {
            return ActionSet::EMPTY;
        };
        let mut best = 0u32;
        for a in 0..t.k {
            let v = u16_at(values, base + a as usize) as u32;
            best = select((v > best) as u32, v, best);
        }
        // ceil(delta * (best + 1)), the smallest stored value that proves
        // v >= delta * best_exact.
        let need = ((delta_q16 as u64 * (best as u64 + 1)).div_ceil(65535)) as u32;
        let mut bits = 0u32;
        for a in 0..t.k {
            let v = u16_at(values, base + a as usize) as u32;
            bits |= ((v >= need) as u32) << a;
        }
        ActionSet::from_bits(bits)
    }

    /// Post-posed filtering against an arbitrary allowed set (for example
    /// from [`allowed_at_least`](Shield::allowed_at_least)): `proposed` when
    /// in `allowed`, else the first member of its fallback order, else the
    /// fail-safe. Loops over `K`: constant time per table.
    pub fn filter_in(&self, proposed: u32, allowed: ActionSet) -> Decision {
        let t = self.table;
        let k = t.k;
        let is_action = (proposed < k) as u32;
        let p = min(proposed, k);
        let order_of = select(is_action, p, t.body.fail_safe) as usize;
        // Walk the order backwards so the earliest allowed action wins.
        let mut chosen = t.body.fail_safe;
        for i in (0..k as usize).rev() {
            let a = u8_at(t.body.fallback_order, order_of * k as usize + i) as u32;
            let ok = (allowed.bits() >> (a & 31)) & 1;
            chosen = select(ok, a, chosen);
        }
        let action = select(self.monitor as u32 & is_action, p, chosen);
        Decision {
            action: action as u8,
            intervened: action != proposed,
            status: self.row()[ROW_VERDICT],
        }
    }
}
