//! `shieldc flash`: writing a table into one of the two A/B table slots of
//! a microcontroller with the `probe-rs` library.
//!
//! The work is split so that everything that can go wrong before a probe
//! is touched is checked by pure code, testable without hardware:
//!
//! - [`layout`]: where the two slots and the firmware live on a board (a
//!   small table of known boards, overridable on the command line);
//! - [`target`]: the chip's description from probe-rs' built-in target
//!   database, and the checks that a slot lies in its flash (an NVM region)
//!   and on erase-sector boundaries of its flash algorithm;
//! - [`firmware`]: the loadable segments of a firmware ELF, so that a slot
//!   that would overwrite code is refused;
//! - [`plan`]: which slot to write and with which sequence number, given the
//!   slot headers read from the target, and the resulting [`plan::FlashPlan`];
//! - [`probe`]: the only module that talks to hardware: it opens the probe,
//!   reads the slots, writes the table and then the slot header, and reads
//!   everything back.
//!
//! The slot format itself (16-byte header, then the table) is
//! [`shield_core::slot`], the same code the firmware boots with.

pub mod check;
pub mod error;
pub mod firmware;
pub mod layout;
pub mod plan;
pub mod probe;
pub mod target;

pub use error::FlashError;

/// A half-open address range `start..end` on the target.
pub type AddrRange = std::ops::Range<u64>;

/// Whether two half-open ranges share at least one address.
pub fn overlaps(a: &AddrRange, b: &AddrRange) -> bool {
    a.start < b.end && b.start < a.end && !a.is_empty() && !b.is_empty()
}

/// `0x080c0000..0x080e0000`, the way addresses are printed everywhere.
pub fn fmt_range(r: &AddrRange) -> String {
    format!("{:#010x}..{:#010x}", r.start, r.end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_is_half_open() {
        assert!(overlaps(&(0..10), &(9..20)));
        assert!(!overlaps(&(0..10), &(10..20)));
        assert!(!overlaps(&(10..20), &(0..10)));
        assert!(overlaps(&(5..6), &(0..10)));
        assert!(!overlaps(&(5..5), &(0..10)));
        assert_eq!(
            fmt_range(&(0x0800_0000..0x080C_0000)),
            "0x08000000..0x080c0000"
        );
    }
}
