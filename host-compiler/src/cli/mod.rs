//! The subcommands of `shieldc`, one module each. Every `run` returns the
//! process exit code: 0 success, 1 "no safe initial state", 2 bad input
//! (errors are reported by `main` and exit with 2).

pub mod check;
pub mod compile;
pub mod explain;
pub mod explore;
pub mod failsafe;
pub mod flash;
pub mod inspect;
pub mod keygen;
pub mod learn;
pub mod model_options;
pub mod monitor;
pub mod multi;
pub mod render;
pub mod sign;
pub mod simulate;
pub mod solve;
pub mod synth_inputs;
