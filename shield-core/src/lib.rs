//! # shield-core
//!
//! The run-time half of the shield: it loads a table compiled by `shieldc`
//! (the host compiler) and executes it on a microcontroller.
//!
//! * `#![no_std]`, no `alloc`, no `unsafe`.
//! * [`Table::from_bytes`] validates the whole table **once** (header, CRC,
//!   version, and every index bound), so the step path cannot panic or read
//!   out of range.
//! * The decision path — [`Shield::observe`] followed by [`Shield::filter`] —
//!   executes the same instruction sequence for every input of a given table:
//!   no data-dependent branches, early exits or data-dependent loop counts.
//! * A running shield ([`Shield`]) is 40 bytes on a 32-bit target: a
//!   reference to the immutable, validated [`Table`], cached copies of the
//!   two array descriptors and two dimensions the step reads, and 9 bytes of
//!   state (the current step record, the last state, the mode).
//! * One step is two table reads (`observe`: one 4-byte step record;
//!   `filter`: one byte of a decision row); on a Cortex-M4 the pair runs in
//!   a fixed number of instructions (`docs/benchmarks/runtime.md`).
//!
//! ```
//! use shield_core::{Shield, Table, Verdict};
//! # let bytes = shield_core::example_table();
//! // `bytes` is what `shieldc compile` wrote (on a target: a slice of flash).
//! let table = Table::from_bytes(&bytes)?;
//! let mut shield = Shield::new(&table);
//! shield.observe(0);                       // the abstract state just entered
//! let allowed = shield.allowed();          // pre-emptive shield
//! let decision = shield.filter(1);         // post-posed shield
//! assert!(allowed.contains(decision.action));
//! assert_eq!(decision.verdict(), Verdict::Safe);
//! # Ok::<(), shield_core::TableError>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod action;
pub mod binding;
mod bytes;
pub mod crc32;
pub mod dronecan;
#[cfg(feature = "signature")]
mod ed25519;
pub mod encoder;
mod error;
pub mod failsafe;
pub mod header;
pub mod mavlink;
pub mod security;
mod shield;
pub mod slcan;
pub mod slot;
pub mod table;
#[cfg(feature = "std")]
pub mod writer;

pub use action::{ActionId, ActionSet, MAX_ACTIONS};
pub use encoder::{Encoder, EncoderMap};
pub use error::TableError;
pub use header::{Header, HEADER_LEN};
pub use security::Security;
pub use shield::{Decision, Mode, Shield, Verdict};
pub use table::{
    AgentInfo, Body, Quant, Table, MASK_LOSING, MASK_UNKNOWN, MAX_DFA_STATES, MAX_MASKS,
};

/// A small valid table used by documentation examples and tests.
///
/// It is the shield of the tutorial's four-state winning-region example
/// compiled for one abstract state per model state: two actions `stay` (0)
/// and `go` (1); in state 0 only `stay` is allowed, state 1 is losing.
#[cfg(feature = "std")]
#[doc(hidden)]
pub fn example_table() -> std::vec::Vec<u8> {
    writer::example()
}
