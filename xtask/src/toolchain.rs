//! Choosing how to build for bare-metal Arm targets (owned by the firmware work).
