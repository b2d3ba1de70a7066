//! CAN signal bindings: from frames to abstract states and from actions to
//! command frames (the table's binding section), and the [`Gateway`] that
//! runs a [`Shield`](crate::Shield) between a controller and the actuators.
//!
//! # Contract with the table
//!
//! The binding lists the model's variables in order, each with its range
//! `lo..=hi`. A valuation's *abstract index* is its mixed-radix number, the
//! first variable the most significant digit:
//! `index = (((v0 - lo0) * r1 + (v1 - lo1)) * r2 + ...)` with
//! `r_i = hi_i - lo_i + 1`. The table's abstract state observed is
//! `state_map[index]` (built by `shieldc` from the model's valuations; a
//! valuation that is no state of the model maps to [`NO_STATE`], which the
//! shield reports as out of model), or `index` itself when the binding has
//! no state map (then the table must have exactly `Π r_i` states).
//!
//! # Values
//!
//! The target never uses floating point. Signals are decoded to raw
//! integers ([`Layout`]); the host converts physical thresholds into raw
//! thresholds and folds DBC factors and offsets into fixed-point affine maps
//! ([`AffineSpec`]), so the host simulation and every target compute
//! bit-identical results.
//!
//! # Capacities
//!
//! [`MAX_MESSAGES`] messages, [`MAX_SIGNALS`] observed signals,
//! [`MAX_VARIABLES`] variables, [`MAX_AFFINE_MAPS`] affine maps of
//! [`AFFINE_DIM`] inputs and outputs, [`MAX_THRESHOLDS`] thresholds,
//! [`MAX_VALUATIONS`] valuations, 32 actions.

mod checksum;
mod decode;
mod error;
#[cfg(feature = "std")]
mod example;
mod frame;
mod gateway;
mod layout;
mod spec;
mod state;
#[cfg(test)]
mod tests;

pub use checksum::{ChecksumKind, ChecksumSpec};
pub use error::BindingError;
#[cfg(feature = "std")]
#[doc(hidden)]
pub use example::example;
pub use frame::{Frame, MAX_DLC, MAX_EXTENDED_ID, MAX_STANDARD_ID};
pub use gateway::{CommandEvent, Event, Gateway, Output, Stats};
pub use layout::{ByteOrder, Layout};
pub use spec::{
    AffineSpec, BindingSpec, CommandSpec, CounterMode, CounterSpec, MessageSpec, SignalSpec,
    Source, VariableSpec, AFFINE_DIM, AFFINE_FRAC, BINDING_VERSION, MAX_AFFINE_MAPS, MAX_MESSAGES,
    MAX_SIGNALS, MAX_THRESHOLDS, MAX_VALUATIONS, MAX_VARIABLES, NO_STATE, OPT_PASS_UNKNOWN,
    OPT_RESET_ON_RECOVERY,
};
pub use state::{abstract_index, table_state};
