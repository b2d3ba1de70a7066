//! Writing tables (feature `std`): the host compiler's side of the format.
//!
//! [`OwnedBody`] holds the arrays as owned vectors in their final encoding;
//! [`OwnedBody::to_bytes`] derives the step records and decision rows (by
//! the definitions the loader checks them against) and adds the header and
//! CRCs. [`default_fallback_order`] is the default preference order.

use std::string::String;
use std::vec;
use std::vec::Vec;

use crate::encoder::{Encoder, EncoderMap};
use crate::header::{flags, Header, FORMAT_VERSION, HEADER_LEN};
use crate::table::{AgentInfo, Body, Quant};
use crate::{TableError, MAX_ACTIONS};

/// An owned table body, ready to be encoded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OwnedBody {
    /// `S`.
    pub num_states: u32,
    /// `C`.
    pub num_classes: u32,
    /// `Q`.
    pub dfa_states: u32,
    /// `q0`.
    pub dfa_initial: u32,
    /// The fail-safe action.
    pub fail_safe: u32,
    /// Letter class of each abstract state (`S` entries).
    pub state_class: Vec<u16>,
    /// `delta[q * C + c]` target states (`Q × C` entries, without the bad bit).
    pub delta: Vec<u16>,
    /// Bad DFA states (`Q` entries).
    pub dfa_bad: Vec<bool>,
    /// Mask id of each product state `s * Q + q` (`S × Q` entries).
    pub product_mask: Vec<u16>,
    /// The mask dictionary; entries 0 and 1 must be 0.
    pub masks: Vec<u32>,
    /// Preference order per action (`K` rows of `K`).
    pub fallback_order: Vec<Vec<u8>>,
    /// Action names (`K`).
    pub action_names: Vec<String>,
    /// Quantitative section: horizon and `S × Q × K` values.
    pub quant: Option<(u32, Vec<u16>)>,
    /// Agent section: (agent, number of agents, name).
    pub agent: Option<(u32, u32, String)>,
    /// CAN binding section.
    pub binding: Option<Vec<u8>>,
    /// The state encoder; `None`: one variable `state` over `0..S` whose
    /// value is the row ([`EncoderMap::Identity`]).
    pub encoder: Option<OwnedEncoder>,
}

/// An owned state encoder ([`Encoder`]), ready to be encoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnedEncoder {
    /// Variable names and ranges `(name, lo, hi)`, most significant digit first.
    pub variables: Vec<(String, i32, i32)>,
    /// The map from valuations to rows.
    pub map: OwnedEncoderMap,
}

/// The map of an [`OwnedEncoder`]; rows are `u32`, [`NO_ROW`] for none.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OwnedEncoderMap {
    /// The mixed-radix index is the row.
    Identity,
    /// One row per valuation of the mixed-radix space.
    Dense(Vec<u32>),
    /// A decision diagram: the root and `(level, lo, hi)` per node
    /// (terminals: level `L`, `lo` the row, `hi` 0).
    Diagram {
        /// The start node.
        root: u32,
        /// The nodes.
        nodes: Vec<[u32; 3]>,
    },
}

/// "No row" in an [`OwnedEncoderMap`] (written as all ones of the entry width).
pub const NO_ROW: u32 = u32::MAX;

impl OwnedEncoder {
    /// The default encoder of a table of `rows` rows: variable `state`, identity.
    pub fn identity(rows: u32) -> Self {
        OwnedEncoder {
            variables: vec![("state".into(), 0, rows.saturating_sub(1) as i32)],
            map: OwnedEncoderMap::Identity,
        }
    }

    /// The entry width (2 or 4 bytes) the map is written with: 2 when
    /// every row, node index and level fits below `0xffff`.
    pub fn width(&self) -> u8 {
        let fits = |x: u32| x < 0xffff || x == NO_ROW;
        let ok = match &self.map {
            OwnedEncoderMap::Identity => true,
            OwnedEncoderMap::Dense(e) => e.iter().all(|&r| fits(r)),
            OwnedEncoderMap::Diagram { nodes, .. } => {
                nodes.len() < 0xffff && nodes.iter().flatten().all(|&x| fits(x))
            }
        };
        if ok {
            2
        } else {
            4
        }
    }

    /// Bytes of the encoded map array (entries or nodes), as written.
    pub fn map_bytes(&self) -> usize {
        let w = self.width() as usize;
        match &self.map {
            OwnedEncoderMap::Identity => 0,
            OwnedEncoderMap::Dense(e) => e.len() * w,
            OwnedEncoderMap::Diagram { nodes, .. } => nodes.len() * 3 * w,
        }
    }

    /// The names and ranges arrays and the map array, in their final encoding.
    fn arrays(&self) -> (String, Vec<u8>, Vec<u8>, u8) {
        let mut names = String::new();
        let mut ranges = Vec::new();
        for (n, lo, hi) in &self.variables {
            names.push_str(n);
            names.push('\n');
            ranges.extend_from_slice(&lo.to_le_bytes());
            ranges.extend_from_slice(&hi.to_le_bytes());
        }
        let w = self.width();
        let put = |out: &mut Vec<u8>, x: u32| {
            let x = if x == NO_ROW {
                crate::encoder::no_row(w)
            } else {
                x
            };
            if w == 2 {
                out.extend_from_slice(&(x as u16).to_le_bytes());
            } else {
                out.extend_from_slice(&x.to_le_bytes());
            }
        };
        let mut map = Vec::new();
        match &self.map {
            OwnedEncoderMap::Identity => {}
            OwnedEncoderMap::Dense(e) => e.iter().for_each(|&r| put(&mut map, r)),
            OwnedEncoderMap::Diagram { nodes, .. } => {
                nodes.iter().flatten().for_each(|&x| put(&mut map, x))
            }
        }
        (names, ranges, map, w)
    }
}

/// What the header carries besides the body.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Provenance {
    /// Fingerprint of the sources (model, formula, options).
    pub fingerprint: u64,
    /// Compiler version `(major, minor, patch)`.
    pub compiler_version: (u8, u8, u16),
}

/// The default preference order for replacing action `p` among `k`
/// actions: `p` first, then the others by distance `|a - p|`, the lower
/// index first on ties. Suits actions that are ordered levels (accelerations,
/// steering angles); override it per table for anything else.
///
/// ```
/// assert_eq!(shield_core::writer::default_fallback_order(4, 2), vec![2, 1, 3, 0]);
/// ```
pub fn default_fallback_order(k: usize, p: usize) -> Vec<u8> {
    let mut v: Vec<u8> = (0..k as u8).collect();
    v.sort_by_key(|&a| ((a as isize - p as isize).unsigned_abs(), a));
    v
}

fn le16(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl OwnedBody {
    /// The number of actions `K`.
    pub fn num_actions(&self) -> usize {
        self.action_names.len()
    }

    /// Encodes the body with a header. The result is checked by loading it
    /// with [`Table::from_bytes`](crate::Table::from_bytes), so a writer bug
    /// surfaces here rather than on the target.
    pub fn to_bytes(&self, provenance: Provenance) -> Result<Vec<u8>, TableError> {
        let k = self.num_actions();
        if k == 0 || k > MAX_ACTIONS {
            return Err(TableError::BadDimensions);
        }
        let delta: Vec<u16> = self
            .delta
            .iter()
            .map(|&t| {
                let bad = self.dfa_bad.get(t as usize).copied().unwrap_or(false);
                t | if bad { 0x8000 } else { 0 }
            })
            .collect();
        let dfa_bad: Vec<u8> = self.dfa_bad.iter().map(|&b| b as u8).collect();
        let masks: Vec<u8> = self.masks.iter().flat_map(|m| m.to_le_bytes()).collect();
        let order: Vec<u8> = self.fallback_order.iter().flatten().copied().collect();
        let state_class = le16(&self.state_class);
        let delta = le16(&delta);
        let product_mask = le16(&self.product_mask);
        let quant_values = self.quant.as_ref().map(|(_, v)| le16(v));
        let mut names = heapless::Vec::<&str, MAX_ACTIONS>::new();
        for n in &self.action_names {
            names
                .push(n.as_str())
                .map_err(|_| TableError::BadDimensions)?;
        }
        let encoder = self
            .encoder
            .clone()
            .unwrap_or_else(|| OwnedEncoder::identity(self.num_states));
        let (enc_names, enc_ranges, enc_map, enc_width) = encoder.arrays();
        let body = Body {
            encoder: Encoder {
                names: &enc_names,
                ranges: &enc_ranges,
                map: match &encoder.map {
                    OwnedEncoderMap::Identity => EncoderMap::Identity,
                    OwnedEncoderMap::Dense(_) => EncoderMap::Dense {
                        width: enc_width,
                        entries: &enc_map,
                    },
                    OwnedEncoderMap::Diagram { root, .. } => EncoderMap::Diagram {
                        width: enc_width,
                        root: *root,
                        nodes: &enc_map,
                    },
                },
            },
            num_states: self.num_states,
            num_classes: self.num_classes,
            dfa_states: self.dfa_states,
            dfa_initial: self.dfa_initial,
            num_actions: k as u32,
            fail_safe: self.fail_safe,
            state_class: &state_class,
            delta: &delta,
            dfa_bad: &dfa_bad,
            product_mask: &product_mask,
            masks: &masks,
            fallback_order: &order,
            step: &[],
            rows: &[],
            action_names: names,
            quant: self.quant.as_ref().map(|(h, _)| Quant {
                horizon: *h,
                values: quant_values.as_deref().unwrap_or(&[]),
            }),
            agent: self.agent.as_ref().map(|(a, n, name)| AgentInfo {
                agent: *a,
                num_agents: *n,
                name,
            }),
            binding: self.binding.as_deref(),
        };
        // The derived arrays are computed from the body itself, by the same
        // definitions the loader checks them against.
        let step = derive_step(&body);
        let rows = derive_rows(&body)?;
        let body = Body {
            step: &step,
            rows: &rows,
            ..body
        };
        let bytes = encode(&body, provenance)?;
        crate::Table::from_bytes(&bytes)?;
        Ok(bytes)
    }
}

/// The step records of `body` ([`Body::step`]).
fn derive_step(body: &Body<'_>) -> Vec<u8> {
    let (s, q) = (body.num_states as usize, body.dfa_states as usize);
    let mut out = Vec::with_capacity((s + 1) * (q + 1) * 4);
    for si in 0..=s {
        for qi in 0..=q {
            out.extend_from_slice(&crate::table::step_record(body, si, qi).to_le_bytes());
        }
    }
    out
}

/// The decision rows of `body` ([`Body::rows`]), enforcing then monitor-only.
fn derive_rows(body: &Body<'_>) -> Result<Vec<u8>, TableError> {
    let r = body.masks.len() / 4 + 3;
    let mut out = Vec::with_capacity(2 * r * crate::table::ROW_LEN);
    for monitor in [false, true] {
        for i in 0..r {
            let row = crate::table::decision_row(body, i, monitor).ok_or(TableError::BadMask)?;
            out.extend_from_slice(&row);
        }
    }
    Ok(out)
}

/// Encodes a borrowed body with its header (flags derived from the sections present).
pub fn encode(body: &Body<'_>, provenance: Provenance) -> Result<Vec<u8>, TableError> {
    let body_bytes = postcard::to_stdvec(body).map_err(|_| TableError::Malformed)?;
    let mut fl = 0;
    if body.quant.is_some() {
        fl |= flags::QUANT;
    }
    if body.agent.is_some() {
        fl |= flags::AGENT;
    }
    if body.binding.is_some() {
        fl |= flags::BINDING;
    }
    let header = Header {
        version: FORMAT_VERSION,
        flags: fl,
        body_len: u32::try_from(body_bytes.len()).map_err(|_| TableError::BadDimensions)?,
        body_crc: crate::crc32::crc32(&body_bytes),
        fingerprint: provenance.fingerprint,
        compiler_version: provenance.compiler_version,
    };
    let mut out = Vec::with_capacity(HEADER_LEN + body_bytes.len());
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(&body_bytes);
    Ok(out)
}

/// Appends an Ed25519 (or any 64-byte) signature trailer: sets the SIGNED
/// flag, recomputes the header CRC and appends `signature`, which must be
/// over the returned table's first `len - 64` bytes. Use
/// [`signing_payload`] to get the bytes to sign.
pub fn attach_signature(table: &[u8], signature: &[u8; 64]) -> Result<Vec<u8>, TableError> {
    let mut out = signing_payload(table)?;
    out.extend_from_slice(signature);
    Ok(out)
}

/// The bytes a signature covers: the table's header with the SIGNED flag
/// set (and its CRC recomputed) followed by the body.
pub fn signing_payload(table: &[u8]) -> Result<Vec<u8>, TableError> {
    let mut header = Header::parse(table)?;
    let end = HEADER_LEN + header.body_len as usize;
    let body = table.get(HEADER_LEN..end).ok_or(TableError::Truncated)?;
    header.flags |= flags::SIGNED;
    let mut out = Vec::with_capacity(end + 64);
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(body);
    Ok(out)
}

/// `table` with the security section `security` ([`crate::security`]):
/// flag [`flags::SECURITY`] set, the section appended to the body (an
/// existing one replaced), body length and CRCs recomputed. A signature is
/// dropped (the signed bytes change): sign the result.
///
/// ```
/// use shield_core::{security::Security, Table};
/// let plain = shield_core::example_table();
/// let s = Security { version: 3, key_id: 0, product_id: 0 };
/// let v3 = shield_core::writer::with_security(&plain, s)?;
/// assert_eq!(Table::from_bytes(&v3)?.security(), Some(s));
/// assert_eq!(v3.len(), plain.len() + shield_core::security::SECURITY_LEN);
/// # Ok::<(), shield_core::TableError>(())
/// ```
pub fn with_security(
    table: &[u8],
    security: crate::security::Security,
) -> Result<Vec<u8>, TableError> {
    let loaded = crate::Table::from_bytes(table)?;
    let mut header = *loaded.header();
    let mut body = table
        .get(HEADER_LEN..HEADER_LEN + header.body_len as usize)
        .ok_or(TableError::Truncated)?
        .to_vec();
    if loaded.security().is_some() {
        body.truncate(body.len().saturating_sub(crate::security::SECURITY_LEN));
    }
    body.extend_from_slice(&security.to_bytes());
    header.flags = (header.flags | flags::SECURITY) & !flags::SIGNED;
    header.body_len = u32::try_from(body.len()).map_err(|_| TableError::BadDimensions)?;
    header.body_crc = crate::crc32::crc32(&body);
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(&header.to_bytes());
    out.extend_from_slice(&body);
    crate::Table::from_bytes(&out)?;
    Ok(out)
}

/// The body of the documentation example: the tutorial's four-state
/// winning-region example reduced to two abstract states, actions `stay`
/// and `go`, for tests and tools that need a small valid table to change.
///
/// ```
/// let mut body = shield_core::writer::example_body();
/// body.action_names[1] = "move".into();
/// let bytes = body.to_bytes(Default::default()).unwrap();
/// assert!(shield_core::Table::from_bytes(&bytes).is_ok());
/// ```
pub fn example_body() -> OwnedBody {
    // DFA of `G !bad` over one proposition: q0 --bad--> q1 (sink).
    // Abstract state 0 is labelled {}, state 1 is labelled {bad}.
    OwnedBody {
        num_states: 2,
        num_classes: 2,
        dfa_states: 2,
        dfa_initial: 0,
        fail_safe: 0,
        state_class: vec![0, 1],
        delta: vec![0, 1, 1, 1],
        dfa_bad: vec![false, true],
        // (0, q0) allows {stay}; (1, q1) is losing; others unreachable.
        product_mask: vec![2, 0, 0, 1],
        masks: vec![0, 0, 0b01],
        fallback_order: vec![vec![0, 1], vec![1, 0]],
        action_names: vec!["stay".into(), "go".into()],
        ..Default::default()
    }
}

/// The documentation example's table ([`example_body`]).
pub(crate) fn example() -> Vec<u8> {
    example_body()
        .to_bytes(Provenance::default())
        .expect("the example table is valid")
}
