//! The table body and its validation.
//!
//! The body is a postcard encoding of [`Body`]. Its arrays are `&[u8]` that
//! borrow straight from the input (zero copy, so a table in flash stays in
//! flash); fixed-width entries are little-endian and read with
//! `from_le_bytes`. [`Table::from_bytes`] checks every invariant the step path
//! relies on, once.

use serde::{Deserialize, Serialize};

use crate::bytes::{u16_at, u32_at, u8_at};
use crate::crc32::crc32;
use crate::encoder::Encoder;
use crate::header::{flags, Header};
use crate::security::{Security, SECURITY_LEN};
use crate::{ActionSet, TableError, MAX_ACTIONS};

/// Mask id of a product state the table knows nothing about (not reachable
/// at compile time). Its mask is empty; the verdict is `OutOfModel`.
pub const MASK_UNKNOWN: u16 = 0;
/// Mask id of a losing product state (outside the winning region). Its mask
/// is empty; the verdict is `Violated`.
pub const MASK_LOSING: u16 = 1;

/// The largest number of DFA states (the top bit of a transition entry marks
/// bad targets).
pub const MAX_DFA_STATES: u32 = 1 << 15;

/// The largest mask dictionary: decision rows are numbered `0..M + 3` in
/// the 16-bit row field of a step record.
pub const MAX_MASKS: usize = (1 << 16) - 3;

/// Bytes of one decision row (see [`Body::rows`]).
pub const ROW_LEN: usize = 36;

/// The byte of a decision row that holds the verdict code.
pub const ROW_VERDICT: usize = 33;

/// The verdict codes of byte [`ROW_VERDICT`] of a decision row: part of
/// the table format (a table stores them), read by the shield's step.
pub(crate) mod verdict {
    /// The state is winning: the action was allowed or replaced.
    pub(crate) const SAFE: u8 = 0;
    /// The state is losing or bad: the property is or will be violated.
    pub(crate) const VIOLATED: u8 = 1;
    /// The state is outside the model (not reachable at compile time).
    pub(crate) const OUT: u8 = 2;
}

/// A row the step path falls back to only if an index the loader proved in
/// range were not (it cannot happen); it exists so the code has no panic
/// path. Fail-safe action 0 would be wrong, which is why it must stay
/// unreachable.
pub(crate) static UNREACHABLE_ROW: [u8; ROW_LEN] = {
    let mut row = [0u8; ROW_LEN];
    row[ROW_VERDICT] = verdict::OUT;
    row
};

/// The postcard-encoded body of a table, version 3.
///
/// Dimensions: `S = num_states` abstract states, `C = num_classes` letter
/// classes, `Q = dfa_states`, `K = num_actions`, `M` = number of masks in the
/// dictionary. Array entry widths are given per field.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Body<'a> {
    /// `S`: number of abstract (model) states.
    pub num_states: u32,
    /// `C`: number of letter classes of the DFA alphabet.
    pub num_classes: u32,
    /// `Q`: number of DFA states, at most 2^15.
    pub dfa_states: u32,
    /// The initial DFA state `q0` (before any letter is read).
    pub dfa_initial: u32,
    /// `K`: number of actions, `1..=32`.
    pub num_actions: u32,
    /// The fail-safe action, emitted whenever the shield has no winning action.
    pub fail_safe: u32,
    /// `S × u16`: the letter class of the label of each abstract state.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub state_class: &'a [u8],
    /// `Q × C × u16`: `delta[q * C + c]`; the low 15 bits are the target
    /// state, bit 15 is set iff the target is bad.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub delta: &'a [u8],
    /// `Q × u8`: 1 iff the DFA state is bad (reached exactly by bad prefixes).
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub dfa_bad: &'a [u8],
    /// `S × Q × u16`: mask id of product state `(s, q)` at index `s * Q + q`.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub product_mask: &'a [u8],
    /// `M × u32`: the mask dictionary. Entry 0 ([`MASK_UNKNOWN`]) and entry 1
    /// ([`MASK_LOSING`]) are empty; every other entry is a non-empty set of
    /// actions below `K`.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub masks: &'a [u8],
    /// `K × K × u8`: row `p` is the preference order of replacements for
    /// action `p`, a permutation of `0..K` starting with `p`.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub fallback_order: &'a [u8],
    /// `(S + 1) × (Q + 1) × u32`: the precomputed step, derived from the
    /// arrays above. Record `i = s · (Q + 1) + q` describes observing
    /// abstract state `s` in DFA state `q`: bits 0..16 hold the next DFA
    /// state `q' = delta[q][state_class[s]]`, bits 16..32 the decision row
    /// of product state `(s, q')`: mask id `m` when `q'` is not bad, `M + m`
    /// when it is (`m` is then 0 or 1). Column `q = Q` and row `s = S` are
    /// the *lost* state: every record there is `Q | (M + 2) << 16`, so an
    /// unknown abstract state (clamped to `S`) is sticky without a branch.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub step: &'a [u8],
    /// `2 × (M + 3) × ROW_LEN`: decision rows, first the `M + 3` rows of
    /// the enforcing shield, then those of the monitor-only shield. Byte
    /// `p ≤ 32` of a row is the action emitted for proposal `p` (entries
    /// `K..=32` serve proposals that are not actions, clamped to 32); byte
    /// [`ROW_VERDICT`] the verdict code; the rest is zero. Rows `0..M` are
    /// the masks of non-bad product states, `M` and `M + 1` bad product
    /// states of mask 0 and 1, `M + 2` the lost (or not yet started) shield.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub rows: &'a [u8],
    /// The action names, `K` of them.
    pub action_names: heapless::Vec<&'a str, MAX_ACTIONS>,
    /// The state encoder (format 3): the model's variables and the map from
    /// their valuations to rows (`0..S`), see [`crate::encoder`].
    #[serde(borrow)]
    pub encoder: Encoder<'a>,
    /// Optional quantitative section (flag [`flags::QUANT`]).
    pub quant: Option<Quant<'a>>,
    /// Optional agent section (flag [`flags::AGENT`]).
    pub agent: Option<AgentInfo<'a>>,
    /// Optional CAN binding section (flag [`flags::BINDING`]): a nested
    /// postcard blob interpreted by the binding layer.
    pub binding: Option<&'a [u8]>,
}

/// The step record the loader expects at `(s, q)` of [`Body::step`], for
/// `s <= S` and `q <= Q` (row `S` and column `Q` are the lost state). Needs a
/// body whose other arrays were validated.
pub(crate) fn step_record(b: &Body<'_>, s: usize, q: usize) -> u32 {
    let (n_s, n_q) = (b.num_states as usize, b.dfa_states as usize);
    let m = (b.masks.len() / 4) as u32;
    if s >= n_s || q >= n_q {
        return n_q as u32 | (m + 2) << 16;
    }
    let class = u16_at(b.state_class, s) as usize;
    let next = (u16_at(b.delta, q * b.num_classes as usize + class) & 0x7fff) as usize;
    let id = u16_at(b.product_mask, s * n_q + next) as u32;
    let row = if u8_at(b.dfa_bad, next) == 1 {
        m + id
    } else {
        id
    };
    next as u32 | row << 16
}

/// Decision row `r` of the enforcing (`monitor == false`) or monitor-only
/// shield, as [`Body::rows`] describes it; `None` when a winning mask allows
/// no action of a preference order (an invalid mask). Needs a body whose
/// other arrays were validated.
pub(crate) fn decision_row(b: &Body<'_>, r: usize, monitor: bool) -> Option<[u8; ROW_LEN]> {
    let m = b.masks.len() / 4;
    let k = b.num_actions as usize;
    let fail_safe = b.fail_safe as u8;
    // (mask id, bad) of the row; `None` for the lost row.
    let class = match r {
        r if r < m => Some((r, false)),
        r if r < m + 2 => Some((r - m, true)),
        _ => None,
    };
    let mut row = [0u8; ROW_LEN];
    let first_allowed = |order_of: usize, mask: u32| -> Option<u8> {
        let order = b.fallback_order.get(order_of * k..(order_of + 1) * k)?;
        order.iter().copied().find(|&a| (mask >> a) & 1 == 1)
    };
    for (p, entry) in row.iter_mut().enumerate().take(MAX_ACTIONS + 1) {
        let replacement = match class {
            Some((id, _)) if id >= 2 => {
                let mask = u32_at(b.masks, id);
                let order_of = if p < k { p } else { b.fail_safe as usize };
                first_allowed(order_of, mask)?
            }
            _ => fail_safe,
        };
        *entry = if monitor && p < k {
            p as u8
        } else {
            replacement
        };
    }
    row[ROW_VERDICT] = match (class, monitor) {
        (None, _) => verdict::OUT,
        (Some((_, true)), true) => verdict::VIOLATED,
        (Some(_), true) => verdict::SAFE,
        (Some((0, _)), false) => verdict::OUT,
        (Some((1, _)), false) => verdict::VIOLATED,
        (Some(_), false) => verdict::SAFE,
    };
    Some(row)
}

/// Per-action safety values for run-time adjustable probabilistic shields.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Quant<'a> {
    /// Horizon `H` of `Pmax[G<=H !bad]`; 0 means unbounded (`G !bad`).
    pub horizon: u32,
    /// `S × Q × K × u16`: `floor(v * 65535)` where `v` is a lower bound on the
    /// maximal probability of staying safe after taking action `a` in
    /// product state `(s, q)`, at index `(s * Q + q) * K + a`. Rounding down
    /// makes run-time thresholds conservative.
    #[serde(serialize_with = "crate::bytes::serialize")]
    pub values: &'a [u8],
}

/// Identifies a per-agent table of a decentralised multi-agent shield.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentInfo<'a> {
    /// This agent's index in the coalition.
    pub agent: u32,
    /// Number of agents in the coalition.
    pub num_agents: u32,
    /// This agent's name.
    pub name: &'a str,
}

/// A validated table, borrowing its arrays from the bytes it was loaded from.
///
/// Construct it with [`Table::from_bytes`]; run it with
/// [`Shield`](crate::Shield). A `Table` is immutable: on a target it can be
/// built once at boot and shared by reference.
#[derive(Debug, Clone)]
pub struct Table<'a> {
    pub(crate) header: Header,
    pub(crate) body: Body<'a>,
    /// `S`, `C`, `Q`, `K` as `u32` for the step path.
    pub(crate) s: u32,
    pub(crate) c: u32,
    pub(crate) q: u32,
    pub(crate) k: u32,
    /// `M`, the size of the mask dictionary.
    pub(crate) m: u32,
    /// `step` as 4-byte records.
    pub(crate) step: &'a [[u8; 4]],
    /// `rows` as rows, both modes.
    pub(crate) rows: &'a [[u8; ROW_LEN]],
    pub(crate) signature: Option<&'a [u8]>,
    /// The security section's bytes (flag [`flags::SECURITY`]), decoded
    /// on demand: a reference keeps `Table` small.
    pub(crate) security: Option<&'a [u8; SECURITY_LEN]>,
    /// Header and body: what a signature covers.
    pub(crate) signed: &'a [u8],
}

impl<'a> Table<'a> {
    /// Loads and validates a table that occupies all of `bytes`.
    ///
    /// Checks, in order: the header (length, magic, header CRC, version,
    /// flags), the length, the body CRC, the postcard decoding of the body,
    /// and every array size and index stored in it. On success the step
    /// path ([`Shield`](crate::Shield)) cannot read out of range.
    ///
    /// ```
    /// use shield_core::{Table, TableError};
    /// let bytes = shield_core::example_table();
    /// assert!(Table::from_bytes(&bytes).is_ok());
    /// assert_eq!(Table::from_bytes(&bytes[..10]).unwrap_err(), TableError::Truncated);
    /// let mut bad = bytes.clone();
    /// bad[40] ^= 1;
    /// assert_eq!(Table::from_bytes(&bad).unwrap_err(), TableError::BodyCrc);
    /// ```
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Table<'a>, TableError> {
        let header = Header::parse(bytes)?;
        if bytes.len() < header.table_len() {
            return Err(TableError::Truncated);
        }
        if bytes.len() > header.table_len() {
            return Err(TableError::TrailingBytes);
        }
        Self::from_prefix(bytes)
    }

    /// Loads and validates a table at the start of `region`, ignoring the
    /// bytes after it (for example erased flash after a table in its slot).
    pub fn from_prefix(region: &'a [u8]) -> Result<Table<'a>, TableError> {
        let header = Header::parse(region)?;
        let end = header.table_len();
        let Some(bytes) = region.get(..end) else {
            return Err(TableError::Truncated);
        };
        // Checked splits, not indexing: on a 32-bit target a header whose
        // body length is close to `u32::MAX` makes `table_len` (and
        // `body_end`) wrap, so `body_end < HEADER_LEN` is possible here and
        // indexing would panic (found by the C interface's no-panic check,
        // `cargo xtask ffi`). Header and body, then the signature.
        let body_end = crate::HEADER_LEN.wrapping_add(header.body_len as usize);
        let Some((signed, signature)) = bytes.split_at_checked(body_end) else {
            return Err(TableError::Truncated);
        };
        let Some(body_bytes) = signed.get(crate::HEADER_LEN..) else {
            return Err(TableError::Truncated);
        };
        if crc32(body_bytes) != header.body_crc {
            return Err(TableError::BodyCrc);
        }
        let (body, rest): (Body<'a>, &[u8]) =
            postcard::take_from_bytes(body_bytes).map_err(|_| TableError::Malformed)?;
        // The security section is fixed-width after the postcard encoding
        // (so that tables without it stay byte-identical): exactly
        // SECURITY_LEN bytes with the flag, none without.
        let security = match (header.flags & flags::SECURITY != 0, rest.len()) {
            (false, 0) => None,
            (true, SECURITY_LEN) => rest.try_into().ok(),
            (true, 0) => return Err(TableError::SectionMismatch),
            _ => return Err(TableError::Malformed),
        };
        let signature = if header.flags & flags::SIGNED != 0 {
            Some(signature)
        } else {
            None
        };
        let table = Table {
            s: body.num_states,
            c: body.num_classes,
            q: body.dfa_states,
            k: body.num_actions,
            m: (body.masks.len() / 4) as u32,
            step: body.step.as_chunks::<4>().0,
            rows: body.rows.as_chunks::<ROW_LEN>().0,
            header,
            body,
            signature,
            security,
            signed,
        };
        table.validate()?;
        Ok(table)
    }

    /// Checks every invariant the step path relies on. O(table size), no allocation.
    ///
    /// Called once, from [`Table::from_prefix`]; inlined there (as LLVM did
    /// on its own before the loader lost its panic paths): out of line it
    /// costs the gateway 76 B of flash, over its 32 KiB budget on M4F.
    #[inline(always)]
    fn validate(&self) -> Result<(), TableError> {
        let b = &self.body;
        let fl = self.header.flags;
        if (fl & flags::QUANT != 0) != b.quant.is_some()
            || (fl & flags::AGENT != 0) != b.agent.is_some()
            || (fl & flags::BINDING != 0) != b.binding.is_some()
        {
            return Err(TableError::SectionMismatch);
        }
        let (s, c, q, k) = (
            self.s as usize,
            self.c as usize,
            self.q as usize,
            self.k as usize,
        );
        if s == 0
            || c == 0
            || q == 0
            || self.q > MAX_DFA_STATES
            || s >= u32::MAX as usize
            || c > 1 << 16
            || k == 0
            || k > MAX_ACTIONS
            || b.action_names.len() != k
        {
            return Err(TableError::BadDimensions);
        }
        if b.dfa_initial >= self.q || b.fail_safe >= self.k {
            return Err(TableError::IndexOutOfRange);
        }
        let sq = s.checked_mul(q).ok_or(TableError::BadDimensions)?;
        let qc = q.checked_mul(c).ok_or(TableError::BadDimensions)?;
        let expect = |arr: &[u8], n: usize, width: usize| -> Result<(), TableError> {
            match n.checked_mul(width) {
                Some(len) if len == arr.len() => Ok(()),
                _ => Err(TableError::BadDimensions),
            }
        };
        expect(b.state_class, s, 2)?;
        expect(b.delta, qc, 2)?;
        expect(b.dfa_bad, q, 1)?;
        expect(b.product_mask, sq, 2)?;
        if !b.masks.len().is_multiple_of(4) {
            return Err(TableError::BadDimensions);
        }
        let m = b.masks.len() / 4;
        if !(2..=MAX_MASKS).contains(&m) {
            return Err(TableError::BadDimensions);
        }
        expect(b.fallback_order, k * k, 1)?;

        // Letter classes and DFA transitions.
        if (0..s).any(|i| u16_at(b.state_class, i) as usize >= c) {
            return Err(TableError::IndexOutOfRange);
        }
        if (0..q).any(|i| u8_at(b.dfa_bad, i) > 1) {
            return Err(TableError::BadState);
        }
        for i in 0..qc {
            let d = u16_at(b.delta, i);
            let target = (d & 0x7fff) as usize;
            if target >= q {
                return Err(TableError::IndexOutOfRange);
            }
            if (d >> 15) as u8 != u8_at(b.dfa_bad, target) {
                return Err(TableError::BadState);
            }
        }

        // Mask dictionary: reserved entries empty, others non-empty within K.
        let all = if k == 32 { u32::MAX } else { (1u32 << k) - 1 };
        for i in 0..m {
            let mask = u32_at(b.masks, i);
            let ok = if i < 2 {
                mask == 0
            } else {
                mask != 0 && mask & !all == 0
            };
            if !ok {
                return Err(TableError::BadMask);
            }
        }
        for si in 0..s {
            for qi in 0..q {
                let id = u16_at(b.product_mask, si * q + qi) as usize;
                if id >= m {
                    return Err(TableError::IndexOutOfRange);
                }
                if u8_at(b.dfa_bad, qi) == 1 && id >= 2 {
                    return Err(TableError::BadState);
                }
            }
        }

        // Preference orders are permutations starting with their own action.
        for p in 0..k {
            // `get`: the length was checked above, but indexing would leave
            // a panic path in the loader (the C interface links none).
            let Some(row) = b.fallback_order.get(p * k..(p + 1) * k) else {
                return Err(TableError::BadDimensions);
            };
            let mut seen = 0u32;
            for &a in row {
                if a as usize >= k {
                    return Err(TableError::BadFallback);
                }
                seen |= 1 << a;
            }
            if seen != all || row.first().map(|&a| a as usize) != Some(p) {
                return Err(TableError::BadFallback);
            }
        }
        // The derived arrays are exactly what the arrays above imply; the
        // step path trusts them instead of re-deriving anything.
        // The step path indexes records with `u32` arithmetic.
        let records = (s + 1)
            .checked_mul(q + 1)
            .filter(|&n| n <= u32::MAX as usize)
            .ok_or(TableError::BadDimensions)?;
        expect(b.step, records, 4)?;
        expect(b.rows, 2 * (m + 3), ROW_LEN)?;
        for si in 0..=s {
            for qi in 0..=q {
                let got = u32_at(b.step, si * (q + 1) + qi);
                if got != step_record(b, si, qi) {
                    return Err(TableError::BadStep);
                }
            }
        }
        for (i, row) in b.rows.chunks_exact(ROW_LEN).enumerate() {
            let monitor = i >= m + 3;
            let want = decision_row(b, i % (m + 3), monitor).ok_or(TableError::BadMask)?;
            if row != want {
                return Err(TableError::BadFallback);
            }
        }

        b.encoder.validate(self.s)?;

        if let Some(quant) = &b.quant {
            let n = sq.checked_mul(k).ok_or(TableError::BadDimensions)?;
            expect(quant.values, n, 2)?;
        }
        if let Some(agent) = &b.agent {
            if agent.num_agents == 0 || agent.agent >= agent.num_agents {
                return Err(TableError::IndexOutOfRange);
            }
        }
        Ok(())
    }

    /// The table's header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The decoded body (dimensions, arrays and sections).
    pub fn body(&self) -> &Body<'a> {
        &self.body
    }

    /// The decision rows of the enforcing shield.
    pub(crate) fn rows_enforce(&self) -> &'a [[u8; ROW_LEN]] {
        self.rows.get(..self.m as usize + 3).unwrap_or(&[])
    }

    /// The decision rows of the monitor-only shield.
    pub(crate) fn rows_monitor(&self) -> &'a [[u8; ROW_LEN]] {
        self.rows.get(self.m as usize + 3..).unwrap_or(&[])
    }

    /// The decision row of a shield that is lost or has not observed anything.
    pub(crate) fn lost_row(&self) -> usize {
        self.m as usize + 2
    }

    /// The step record of a shield that has not observed anything: the
    /// initial DFA state and the lost row.
    pub(crate) fn initial_record(&self) -> u32 {
        self.body.dfa_initial | (self.m + 2) << 16
    }

    /// The mask id behind decision row `r`; `None` for the lost row.
    pub(crate) fn row_mask_id(&self, r: usize) -> Option<usize> {
        let m = self.m as usize;
        match r {
            r if r < m => Some(r),
            r if r < m + 2 => Some(r - m),
            _ => None,
        }
    }

    /// The allowed actions of decision row `r` (empty unless a winning mask).
    pub(crate) fn row_mask(&self, r: usize) -> u32 {
        self.row_mask_id(r)
            .map_or(0, |id| u32_at(self.body.masks, id))
    }

    /// The state encoder: the model's variables and their map to rows.
    pub fn encoder(&self) -> &Encoder<'a> {
        &self.body.encoder
    }

    /// The row (abstract state, `< S`) of a valuation of the model's
    /// variables (one value per variable of [`Table::encoder`], in order),
    /// or `None` when it has the wrong length, a value out of its range, or
    /// is not a reachable state of the model. Constant time: the same
    /// instructions for every valuation (see [`crate::encoder`]).
    ///
    /// ```
    /// # let bytes = shield_core::example_table();
    /// let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// assert_eq!(table.row_of(&[1]), Some(1));
    /// assert_eq!(table.row_of(&[2]), None);
    /// ```
    pub fn row_of(&self, values: &[i32]) -> Option<u32> {
        let r = self.encode(values);
        (r < self.s).then_some(r)
    }

    /// [`Table::row_of`] with `S` for no row: what the step path observes.
    #[inline(always)]
    pub(crate) fn encode(&self, values: &[i32]) -> u32 {
        self.body.encoder.row(values, self.s)
    }

    /// Number of abstract states `S`.
    pub fn num_states(&self) -> u32 {
        self.s
    }

    /// Number of DFA states `Q`.
    pub fn dfa_states(&self) -> u32 {
        self.q
    }

    /// Number of actions `K`.
    pub fn num_actions(&self) -> u32 {
        self.k
    }

    /// The fail-safe action.
    pub fn fail_safe(&self) -> u8 {
        self.body.fail_safe as u8
    }

    /// The name of action `a`, if it exists.
    pub fn action_name(&self, a: u8) -> Option<&'a str> {
        self.body.action_names.get(a as usize).copied()
    }

    /// The index of the action called `name`.
    pub fn action_by_name(&self, name: &str) -> Option<u8> {
        self.body
            .action_names
            .iter()
            .position(|n| *n == name)
            .map(|i| i as u8)
    }

    /// The mask id of product state `(s, q)`; [`MASK_UNKNOWN`] when out of range.
    pub fn mask_id(&self, s: u32, q: u32) -> u16 {
        if s >= self.s || q >= self.q {
            return MASK_UNKNOWN;
        }
        u16_at(
            self.body.product_mask,
            s as usize * self.q as usize + q as usize,
        )
    }

    /// The allowed actions of product state `(s, q)` (empty when out of range).
    pub fn allowed_in(&self, s: u32, q: u32) -> ActionSet {
        ActionSet::from_bits(u32_at(self.body.masks, self.mask_id(s, q) as usize))
    }

    /// The DFA successor of `q` on the label of abstract state `s`, or `None`
    /// when either is out of range.
    pub fn dfa_step(&self, q: u32, s: u32) -> Option<u32> {
        if s >= self.s || q >= self.q {
            return None;
        }
        let cls = u16_at(self.body.state_class, s as usize) as usize;
        Some((u16_at(self.body.delta, q as usize * self.c as usize + cls) & 0x7fff) as u32)
    }

    /// Whether DFA state `q` is bad.
    pub fn is_bad(&self, q: u32) -> bool {
        u8_at(self.body.dfa_bad, q as usize) == 1
    }

    /// The security section, when the table has one (flag
    /// [`flags::SECURITY`]).
    pub fn security(&self) -> Option<Security> {
        self.security.and_then(|b| Security::parse(b))
    }

    /// The signed security version: the section's, 0 without a section.
    pub fn security_version(&self) -> u32 {
        self.security_field(0)
    }

    /// The `u32` at byte `at` of the security section (0 without one):
    /// the version at 0, the key id at 4, the product id at 8.
    fn security_field(&self, at: usize) -> u32 {
        match self.security.and_then(|b| b.get(at..at + 4)) {
            Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
            _ => 0,
        }
    }

    /// Refuses a table whose security version is below `floor`, the
    /// highest security version the device has accepted (which the
    /// application persists and passes in; 0 accepts every table).
    ///
    /// ```
    /// # let bytes = shield_core::example_table();
    /// let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// assert_eq!(table.check_floor(0), Ok(()));
    /// assert!(table.check_floor(1).is_err()); // no section: version 0
    /// ```
    pub fn check_floor(&self, floor: u32) -> Result<(), TableError> {
        let version = self.security_version();
        if version < floor {
            Err(TableError::RolledBack)
        } else {
            Ok(())
        }
    }

    /// Refuses a table for another product: one whose product id is
    /// neither `product_id` (the device's) nor 0 (any product).
    pub fn check_product(&self, product_id: u32) -> Result<(), TableError> {
        match self.security_field(8) {
            0 => Ok(()),
            p if p == product_id => Ok(()),
            _ => Err(TableError::WrongProduct),
        }
    }

    /// The signature trailer, when the table is signed.
    pub fn signature(&self) -> Option<&'a [u8]> {
        self.signature
    }

    /// The bytes a signature covers: header and body.
    pub fn signed_bytes(&self) -> &'a [u8] {
        self.signed
    }

    /// Checks the table's Ed25519 signature against `public_key`
    /// (feature `signature`). Done once at load time, never in the step.
    ///
    /// ```
    /// # let bytes = shield_core::example_table();
    /// let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// assert_eq!(table.verify_signature(&[0; 32]), Err(shield_core::TableError::Unsigned));
    /// ```
    #[cfg(feature = "signature")]
    pub fn verify_signature(&self, public_key: &[u8; 32]) -> Result<(), TableError> {
        let sig = self.signature.ok_or(TableError::Unsigned)?;
        crate::ed25519::verify(public_key, self.signed, sig)
    }

    /// Checks the signature with the trusted key the table names: the key
    /// of `keys` whose [`key_id`](crate::security::key_id) is the
    /// section's key id, or the first key for a table without a security
    /// section (tables from before key ids). A key id that no key has is
    /// [`TableError::UnknownKey`] (also for any table when `keys` is
    /// empty); then [`Table::verify_signature`] with the selected key.
    ///
    /// ```
    /// # let bytes = shield_core::example_table();
    /// let table = shield_core::Table::from_bytes(&bytes).unwrap();
    /// let keys = [[0u8; 32]];
    /// assert_eq!(table.verify_signature_by_id(&keys), Err(shield_core::TableError::Unsigned));
    /// ```
    #[cfg(feature = "signature")]
    pub fn verify_signature_by_id(&self, keys: &[[u8; 32]]) -> Result<(), TableError> {
        let id = self.security_field(4);
        let key = match self.security {
            Some(_) => keys.iter().find(|k| crate::security::key_id(k) == id),
            None => keys.first(),
        };
        let key = key.ok_or(TableError::UnknownKey)?;
        self.verify_signature(key)
    }

    /// Loads a table and requires a valid signature by `public_key`.
    #[cfg(feature = "signature")]
    pub fn from_bytes_signed(
        bytes: &'a [u8],
        public_key: &[u8; 32],
    ) -> Result<Table<'a>, TableError> {
        let table = Table::from_bytes(bytes)?;
        table.verify_signature(public_key)?;
        Ok(table)
    }
}
