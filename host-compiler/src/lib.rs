//! # host-compiler
//!
//! The library behind `shieldc`: it reads a safety LTL formula ([`ltl`]) and
//! an abstract labelled MDP ([`model`]), computes the product, the
//! almost-sure winning region and the maximally permissive allowed actions
//! ([`synth`]), and writes a shield table in the format that `shield-core`
//! loads ([`emit`]).

pub mod binding;
pub mod candump;
pub mod emit;
pub mod encoder;
pub mod fingerprint;
pub mod flash;
pub mod learn;
pub mod ltl;
pub mod model;
pub mod multi;
pub mod names;
pub mod pipeline;
pub mod propositions;
pub mod signing;
pub mod synth;
pub mod tlog;
