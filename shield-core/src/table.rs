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
use crate::header::{flags, Header};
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

/// The postcard-encoded body of a table, version 1.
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
    pub state_class: &'a [u8],
    /// `Q × C × u16`: `delta[q * C + c]`; the low 15 bits are the target
    /// state, bit 15 is set iff the target is bad.
    pub delta: &'a [u8],
    /// `Q × u8`: 1 iff the DFA state is bad (reached exactly by bad prefixes).
    pub dfa_bad: &'a [u8],
    /// `S × Q × u16`: mask id of product state `(s, q)` at index `s * Q + q`.
    pub product_mask: &'a [u8],
    /// `M × u32`: the mask dictionary. Entry 0 ([`MASK_UNKNOWN`]) and entry 1
    /// ([`MASK_LOSING`]) are empty; every other entry is a non-empty set of
    /// actions below `K`.
    pub masks: &'a [u8],
    /// `M × (K + 1) × u8`: `fallback[m * (K + 1) + p]` is the action emitted for
    /// an unsafe proposal `p` in a state of mask `m`: the first action of
    /// `fallback_order[p]` that mask `m` allows (the fail-safe for `m < 2`).
    /// Column `K` is used for proposals that are not actions (`p >= K`) and
    /// follows the fail-safe action's preference order.
    pub fallback: &'a [u8],
    /// `K × K × u8`: row `p` is the preference order of replacements for
    /// action `p`, a permutation of `0..K` starting with `p`.
    pub fallback_order: &'a [u8],
    /// The action names, `K` of them.
    pub action_names: heapless::Vec<&'a str, MAX_ACTIONS>,
    /// Optional quantitative section (flag [`flags::QUANT`]).
    pub quant: Option<Quant<'a>>,
    /// Optional agent section (flag [`flags::AGENT`]).
    pub agent: Option<AgentInfo<'a>>,
    /// Optional CAN binding section (flag [`flags::BINDING`]): a nested
    /// postcard blob interpreted by the binding layer.
    pub binding: Option<&'a [u8]>,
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
    pub(crate) signature: Option<&'a [u8]>,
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
        let body_end = crate::HEADER_LEN + header.body_len as usize;
        let body_bytes = &bytes[crate::HEADER_LEN..body_end];
        if crc32(body_bytes) != header.body_crc {
            return Err(TableError::BodyCrc);
        }
        let (body, rest): (Body<'a>, &[u8]) =
            postcard::take_from_bytes(body_bytes).map_err(|_| TableError::Malformed)?;
        if !rest.is_empty() {
            return Err(TableError::Malformed);
        }
        let signature = if header.flags & flags::SIGNED != 0 {
            Some(&bytes[body_end..])
        } else {
            None
        };
        let table = Table {
            s: body.num_states,
            c: body.num_classes,
            q: body.dfa_states,
            k: body.num_actions,
            header,
            body,
            signature,
            signed: &bytes[..body_end],
        };
        table.validate()?;
        Ok(table)
    }

    /// Checks every invariant the step path relies on. O(table size), no allocation.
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
        if b.masks.len() % 4 != 0 {
            return Err(TableError::BadDimensions);
        }
        let m = b.masks.len() / 4;
        if !(2..=1 << 16).contains(&m) {
            return Err(TableError::BadDimensions);
        }
        expect(b.fallback, m * (k + 1), 1)?;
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
            let row = &b.fallback_order[p * k..(p + 1) * k];
            let mut seen = 0u32;
            for &a in row {
                if a as usize >= k {
                    return Err(TableError::BadFallback);
                }
                seen |= 1 << a;
            }
            if seen != all || row[0] as usize != p {
                return Err(TableError::BadFallback);
            }
        }
        // Fallback entries are exactly the first allowed action of each order.
        for id in 0..m {
            let mask = u32_at(b.masks, id);
            for p in 0..=k {
                let got = u8_at(b.fallback, id * (k + 1) + p) as u32;
                let want = if id < 2 {
                    b.fail_safe
                } else {
                    let order_of = if p == k { b.fail_safe as usize } else { p };
                    let row = &b.fallback_order[order_of * k..(order_of + 1) * k];
                    match row.iter().find(|&&a| (mask >> a) & 1 == 1) {
                        Some(&a) => a as u32,
                        None => return Err(TableError::BadMask),
                    }
                };
                if got != want {
                    return Err(TableError::BadFallback);
                }
            }
        }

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
        use ed25519_compact::{PublicKey, Signature};
        let sig = self.signature.ok_or(TableError::Unsigned)?;
        let sig = Signature::from_slice(sig).map_err(|_| TableError::BadSignature)?;
        PublicKey::new(*public_key)
            .verify(self.signed, &sig)
            .map_err(|_| TableError::BadSignature)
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
