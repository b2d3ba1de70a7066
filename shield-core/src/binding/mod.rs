//! CAN signal bindings: from frames to abstract states and from actions to
//! command frames (the table's binding section), and the [`Gateway`] that
//! runs a [`Shield`](crate::Shield) between a controller and the actuators.
//!
//! # Contract with the table
//!
//! The binding lists the variables of the table's state encoder
//! ([`crate::encoder`]), in the encoder's order (the host compiler checks
//! the names and reorders the binding file's variables), each with the
//! range `lo..=hi` its bins or affine map produce. On every command frame
//! the gateway computes each variable's value (`lo + digit`) from the
//! latest signals and the table's encoder maps the valuation to the row
//! the shield observes (`Table::row_of`): the same path as
//! [`Shield::observe_valuation`](crate::Shield::observe_valuation), so the
//! firmware has one path from variables to rows. A valuation that is no
//! row (outside the encoder's ranges or not a reachable model state) is
//! reported as [`NO_STATE`] and the shield as out of model.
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
//! [`AFFINE_DIM`] inputs and outputs, [`MAX_THRESHOLDS`] thresholds, 32
//! actions.

mod checksum;
mod decode;
mod dronecan_link;
mod error;
#[cfg(feature = "std")]
mod example;
mod frame;
mod gateway;
mod layout;
#[cfg(test)]
mod link_tests;
mod mavlink_link;
mod spec;
mod state;
#[cfg(test)]
mod tests;

pub use checksum::{
    ChecksumKind, ChecksumSpec, DataIdMode, CRC8_H2F_POLY, CRC8_SAE_J1850_POLY, DATA_ID_LIST_LEN,
};
pub use dronecan_link::{DroneCanEvent, DroneCanLink, MAX_HELD_FRAMES, STREAMS};
pub use error::BindingError;
#[cfg(feature = "std")]
#[doc(hidden)]
pub use example::{example, example_for};
pub use frame::{Frame, MAX_DLC, MAX_EXTENDED_ID, MAX_STANDARD_ID};
pub use gateway::{CommandEvent, Event, Forward, Gateway, MessageOutput, Output, Stats};
pub use layout::{ByteOrder, Layout};
pub use mavlink_link::{LinkStats, MavlinkEvent, MavlinkLink, Side};
pub use spec::{
    AffineSpec, BindingSpec, CommandSpec, CounterMode, CounterSpec, MessageSpec, SignalSpec,
    Source, Transport, VariableSpec, AFFINE_DIM, AFFINE_FRAC, BINDING_VERSION, MAX_AFFINE_MAPS,
    MAX_BLOCKED, MAX_COMMAND_SETS, MAX_DRONECAN_PAYLOAD, MAX_MESSAGES, MAX_MESSAGE_LEN,
    MAX_SIGNALS, MAX_THRESHOLDS, MAX_VARIABLES, NO_STATE, OPT_PASS_UNKNOWN, OPT_RESET_ON_RECOVERY,
};
pub use state::variable_values;
