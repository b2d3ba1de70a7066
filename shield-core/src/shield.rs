//! The running shield: the constant-time step.

use crate::bytes::{min, select, u16_at, u32_at, u8_at};
use crate::{ActionId, ActionSet, Table};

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

const STATUS_SAFE: u32 = 0;
const STATUS_VIOLATED: u32 = 1;
const STATUS_OUT: u32 = 2;

fn verdict_of(status: u8) -> Verdict {
    match status as u32 {
        STATUS_SAFE => Verdict::Safe,
        STATUS_VIOLATED => Verdict::Violated,
        _ => Verdict::OutOfModel,
    }
}

/// The verdict code of a shield with `flags` in a product state of mask
/// `mask_id`: one read of [`STATUS`], whose index has at most six bits so
/// that the compiler proves it in range (no check, no branch).
#[inline(always)]
fn status_of(flags: u8, mask_id: u32) -> u32 {
    let class = min(mask_id, 2) as usize; // 0 unknown, 1 losing, 2 winning
    STATUS[(flags & 0xf) as usize | class << 4] as u32
}

/// [`status_of`] tabulated over the four flag bits and the mask class.
static STATUS: [u8; 64] = status_table();

/// Builds [`STATUS`]: out of model, violated or safe.
const fn status_table() -> [u8; 64] {
    let mut t = [STATUS_OUT as u8; 64];
    let mut i = 0;
    while i < 64 {
        let flags = (i & 0xf) as u8;
        let class = i >> 4;
        let monitor = flags & MONITOR != 0;
        let lost = flags & LOST != 0;
        let bad = flags & BAD != 0;
        let fresh = flags & FRESH != 0;
        // Enforce: unknown -> out, losing -> violated. Monitor: only the
        // DFA matters, except that an unknown state still means out of model.
        let out = lost || fresh || (class == 0 && !monitor);
        let violated = if monitor { bad } else { class == 1 };
        t[i] = if out {
            STATUS_OUT
        } else if violated {
            STATUS_VIOLATED
        } else {
            STATUS_SAFE
        } as u8;
        i += 1;
    }
    t
}

/// Flag bits of [`Shield::flags`].
const LOST: u8 = 1 << 0;
const BAD: u8 = 1 << 1;
const MONITOR: u8 = 1 << 2;
/// Set until the first observation.
const FRESH: u8 = 1 << 3;

/// A running shield: a reference to a validated [`Table`] and 12 bytes of
/// state (16 bytes in all on a 32-bit target).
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
    /// Current DFA state (has read the label of the last observed state).
    q: u16,
    /// LOST | BAD | MONITOR | FRESH.
    flags: u8,
    /// The verdict code of the current state in the current mode. It only
    /// changes when `observe`, `set_mode` or `reset` run, so they compute it
    /// and `filter` copies it: the status logic is off the proposal path.
    status: u8,
    /// Index `s * Q + q` of the current product state.
    product: u32,
    /// Mask id of the current product state (0 = unknown).
    mask_id: u32,
}

impl<'t, 'a> Shield<'t, 'a> {
    /// A shield in enforcing mode that has not observed anything yet.
    pub fn new(table: &'t Table<'a>) -> Self {
        Shield {
            table,
            q: table.body.dfa_initial as u16,
            flags: FRESH,
            status: STATUS_OUT as u8,
            product: 0,
            mask_id: crate::MASK_UNKNOWN as u32,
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
        match mode {
            Mode::Enforce => self.flags &= !MONITOR,
            Mode::MonitorOnly => self.flags |= MONITOR,
        }
        self.status = status_of(self.flags, self.mask_id) as u8;
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        if self.flags & MONITOR != 0 {
            Mode::MonitorOnly
        } else {
            Mode::Enforce
        }
    }

    /// Back to the initial DFA state with nothing observed (clears the sticky
    /// out-of-model flag); the mode is kept.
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
    /// Constant time: the same instructions run for every `s` and every
    /// current state. An `s` the table does not have makes the shield
    /// [`Verdict::OutOfModel`] until [`reset`](Shield::reset), since the DFA
    /// cannot know which letter it missed.
    #[inline(never)]
    pub fn observe(&mut self, s: u32) {
        let t = self.table;
        let b = &t.body;
        let in_range = (s < t.s) as u32;
        // Clamp so every read below is in range; the result is discarded
        // through `in_range` when `s` was not.
        let sc = min(s, t.s - 1);
        let cls = u16_at(b.state_class, sc as usize) as u32;
        let d = u16_at(b.delta, (self.q as u32 * t.c + cls) as usize) as u32;
        let q_new = d & 0x7fff;
        let bad = d >> 15;
        let product = sc * t.q + q_new;
        let id = u16_at(b.product_mask, product as usize) as u32;

        let lost = (self.flags & LOST) as u32 | (1 - in_range);
        let q = select(in_range, q_new, self.q as u32);
        let old_bad = ((self.flags & BAD) >> 1) as u32;
        let bad = select(in_range, bad, old_bad);
        self.q = q as u16;
        self.product = select(in_range, product, self.product);
        // A lost shield reports mask 0 (unknown) whatever it reads.
        let mask_id = select(lost, 0, id);
        let flags = (self.flags & MONITOR) | lost as u8 | ((bad as u8) << 1);
        self.mask_id = mask_id;
        self.flags = flags;
        self.status = status_of(flags, mask_id) as u8;
    }

    /// The actions allowed now (pre-emptive shield: let the policy choose
    /// among these). Empty when the verdict is not [`Verdict::Safe`] in
    /// enforcing mode.
    #[inline]
    pub fn allowed(&self) -> ActionSet {
        ActionSet::from_bits(u32_at(self.table.body.masks, self.mask_id as usize))
    }

    /// Post-posed shield: keeps `proposed` when it is allowed, otherwise
    /// returns the first allowed action in `proposed`'s fallback order
    /// (minimal interference). Without an allowed action the fail-safe goes
    /// out. A `proposed` that is not an action (`>= K`) is refused and
    /// replaced following the fail-safe action's order.
    ///
    /// In [`Mode::MonitorOnly`] every proposal that is an action passes.
    /// Constant time, like [`observe`](Shield::observe).
    #[inline(never)]
    pub fn filter(&self, proposed: u32) -> Decision {
        let t = self.table;
        let b = &t.body;
        let k = t.k;
        let is_action = (proposed < k) as u32;
        let p = min(proposed, k);
        let mask = u32_at(b.masks, self.mask_id as usize);
        let monitor = ((self.flags & MONITOR) >> 2) as u32;
        // Monitor mode lets every action through: it is the same as a mask
        // allowing everything, so one select serves both modes.
        let keep = (((mask >> (p & 31)) & 1) | monitor) & is_action;
        let fallback = u8_at(b.fallback, (self.mask_id * (k + 1) + p) as usize) as u32;
        let action = select(keep, p, fallback);
        Decision {
            action: action as u8,
            intervened: action != proposed,
            status: self.status,
        }
    }

    /// The verdict for the current state.
    pub fn verdict(&self) -> Verdict {
        verdict_of(self.status)
    }

    /// The current DFA state.
    pub fn dfa_state(&self) -> u32 {
        self.q as u32
    }

    /// Whether the DFA has read a bad prefix.
    pub fn bad_prefix_seen(&self) -> bool {
        self.flags & BAD != 0
    }

    /// The index `s * Q + q` of the current product state (meaningful once a
    /// state has been observed).
    pub fn product_index(&self) -> u32 {
        self.product
    }

    /// The allowed actions under a run-time risk threshold: every action
    /// whose stored safety value is at least `threshold / 65535`. Requires
    /// the quantitative section (otherwise [`allowed`](Shield::allowed) is
    /// returned). Loops over all `K` actions: constant time per table.
    pub fn allowed_at_least(&self, threshold: u16) -> ActionSet {
        let t = self.table;
        let Some(quant) = &t.body.quant else {
            return self.allowed();
        };
        let known = (self.mask_id != 0) as u32;
        let base = self.product as usize * t.k as usize;
        let mut bits = 0u32;
        for a in 0..t.k {
            let v = u16_at(quant.values, base + a as usize);
            bits |= ((v >= threshold) as u32 & known) << a;
        }
        ActionSet::from_bits(bits)
    }

    /// The allowed actions under a run-time relative threshold (Jansen et
    /// al.): every action whose value is at least `delta` times the best
    /// action's value, `delta = delta_q16 / 65535`. The best value is rounded
    /// up by one unit so that quantisation never admits an action the exact
    /// values would reject. Requires the quantitative section.
    pub fn allowed_relative(&self, delta_q16: u16) -> ActionSet {
        let t = self.table;
        let Some(quant) = &t.body.quant else {
            return self.allowed();
        };
        let base = self.product as usize * t.k as usize;
        let mut best = 0u32;
        for a in 0..t.k {
            let v = u16_at(quant.values, base + a as usize) as u32;
            best = select((v > best) as u32, v, best);
        }
        // ceil(delta * (best + 1)), the smallest stored value that proves
        // v >= delta * best_exact.
        let need = ((delta_q16 as u64 * (best as u64 + 1)).div_ceil(65535)) as u32;
        let known = (self.mask_id != 0) as u32;
        let mut bits = 0u32;
        for a in 0..t.k {
            let v = u16_at(quant.values, base + a as usize) as u32;
            bits |= ((v >= need) as u32 & known) << a;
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
        let monitor = ((self.flags & MONITOR) >> 2) as u32;
        let action = select(monitor & is_action, p, chosen);
        Decision {
            action: action as u8,
            intervened: action != proposed,
            status: self.status,
        }
    }
}
