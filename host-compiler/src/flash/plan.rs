//! Which slot to write, with which sequence number, and the resulting plan.
//!
//! Pure functions of what was read from the target, so that the A/B
//! rule is tested without hardware. The firmware boots the valid slot with
//! the higher **signed security version**, the sequence deciding only
//! between equal security versions ([`shield_core::slot::choose`]), so:
//!
//! - the running slot is the one `slot::choose` picks; the slot to write
//!   is the *other* one (or slot A when neither is valid);
//! - a table whose security version is below the running slot's is refused
//!   ([`FlashError::Rollback`]): the firmware would refuse it (or keep
//!   running the newer table), and writing it would only replace the
//!   fallback slot with a rollback;
//! - the new sequence is one more than the highest sequence in any slot
//!   header that parses, *including* a header over a torn table: the new
//!   table must win over everything that might ever look valid. A header
//!   at `u32::MAX` does not pin the target: the new slot gets `u32::MAX`
//!   too and wins by its higher security version; only a table of the
//!   *same* security version as a slot left at `u32::MAX` cannot win, and
//!   is refused ([`FlashError::SequenceExhausted`]).

use serde::Serialize;
use shield_core::slot::{self, SlotError, SlotHeader, SlotId};

use super::FlashError;

/// What a slot holds, as read from the target.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SlotState {
    /// A valid header over a table that loads: the firmware may boot it.
    /// With the table's signed security version.
    Valid(SlotHeader, u32),
    /// A valid header over a table that does not load (a torn or
    /// corrupted write): the firmware ignores the slot.
    BrokenTable(SlotHeader, SlotError),
    /// No valid header (erased, or a damaged header).
    NoHeader(SlotError),
}

impl SlotState {
    /// Classifies the contents of a slot (at least its header and table).
    pub fn of(region: &[u8]) -> SlotState {
        match slot::load(region) {
            Ok((header, table)) => SlotState::Valid(header, table.security_version()),
            Err(e) => match SlotHeader::parse(region) {
                Ok(header) => SlotState::BrokenTable(header, e),
                Err(_) => SlotState::NoHeader(e),
            },
        }
    }

    /// The sequence of a valid slot.
    pub fn valid_sequence(&self) -> Option<u32> {
        self.valid().map(|(_, seq)| seq)
    }

    /// `(security version, sequence)` of a valid slot: what the firmware
    /// compares.
    pub fn valid(&self) -> Option<(u32, u32)> {
        match self {
            SlotState::Valid(h, security) => Some((*security, h.sequence)),
            _ => None,
        }
    }

    /// The sequence of any header that parses.
    pub fn header_sequence(&self) -> Option<u32> {
        match self {
            SlotState::Valid(h, _) | SlotState::BrokenTable(h, _) => Some(h.sequence),
            SlotState::NoHeader(_) => None,
        }
    }

    /// A short description: "valid, security version 2, sequence 3", "empty", ...
    pub fn describe(&self) -> String {
        match self {
            SlotState::Valid(h, security) => format!(
                "valid, security version {security}, sequence {}, {} bytes",
                h.sequence, h.table_len
            ),
            SlotState::BrokenTable(h, e) => format!("header sequence {} but {e}", h.sequence),
            SlotState::NoHeader(e) => e.to_string(),
        }
    }
}

/// The slot to write and its sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// The slot to write.
    pub slot: SlotId,
    /// The sequence number of the new slot header.
    pub sequence: u32,
    /// The slot the firmware boots now, if any.
    pub active: Option<SlotId>,
}

/// Chooses the slot to write (the inactive one, or `forced`) and the new
/// sequence number, from the states of slots A and B, for a table of
/// security version `security`; refuses a rollback below the running
/// slot's security version.
pub fn choose(
    a: &SlotState,
    b: &SlotState,
    forced: Option<SlotId>,
    security: u32,
) -> Result<Choice, FlashError> {
    // The firmware's rule (`slot::choose`): higher (security, sequence), A on a tie.
    let active = match (a.valid(), b.valid()) {
        (Some(ka), Some(kb)) => Some(if kb > ka { SlotId::B } else { SlotId::A }),
        (Some(_), None) => Some(SlotId::A),
        (None, Some(_)) => Some(SlotId::B),
        (None, None) => None,
    };
    let state = |id: SlotId| match id {
        SlotId::A => a,
        SlotId::B => b,
    };
    if let Some((running, _)) = active.and_then(|id| state(id).valid()) {
        if security < running {
            return Err(FlashError::Rollback {
                table: security,
                running,
            });
        }
    }
    let slot = forced.unwrap_or(match active {
        Some(id) => id.other(),
        None => SlotId::A,
    });
    let highest = a.header_sequence().max(b.header_sequence()).unwrap_or(0);
    let sequence = highest.saturating_add(1);
    // After the write the new slot competes with the one left in place;
    // below u32::MAX its sequence is higher, and its security version is
    // at least the running one (checked above), so it wins.
    if let Some(kept) = state(slot.other()).valid() {
        let wins =
            (security, sequence) > kept || ((security, sequence) == kept && slot == SlotId::A);
        if !wins {
            return Err(FlashError::SequenceExhausted {
                sequence: kept.1,
                security: kept.0,
            });
        }
    }
    Ok(Choice {
        slot,
        sequence,
        active,
    })
}

/// Everything `shieldc flash` will do, printed by `--dry-run` and before a
/// write.
#[derive(Debug, Clone, Serialize)]
pub struct FlashPlan {
    /// probe-rs chip name.
    pub chip: String,
    /// Board layout used, if any.
    pub board: Option<String>,
    /// The table file.
    pub table: String,
    /// The slot to write, "A" or "B".
    pub slot: String,
    /// Whether the slot was chosen with `--slot`.
    pub slot_forced: bool,
    /// First address of the slot (where the slot header goes).
    pub address: u64,
    /// Address of the table (slot + 16).
    pub table_address: u64,
    /// Size of the slot.
    pub slot_size: u64,
    /// Table bytes.
    pub table_bytes: u64,
    /// Header + table bytes.
    pub image_bytes: u64,
    /// The new slot header's sequence number.
    pub sequence: u32,
    /// The table's signed security version.
    pub security_version: u32,
    /// Whether the sequence is known from the target's slot headers (false
    /// in a dry run without a probe: then both slots were assumed erased).
    pub slots_read: bool,
    /// State of slot A on the target (when read).
    pub slot_a: Option<String>,
    /// State of slot B on the target (when read).
    pub slot_b: Option<String>,
    /// Erase sectors (`0x080c0000..0x080e0000`), exactly the slot.
    pub erase: Vec<String>,
    /// The flash algorithm.
    pub algorithm: String,
    /// Ranges that must not be written, with their origin.
    pub protected: Vec<String>,
}

impl FlashPlan {
    /// The plan as a few lines of text.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let read = if self.slots_read {
            "from the target's slot headers"
        } else {
            "assumed: slots not read (no probe), both taken as erased"
        };
        s.push_str(&format!("chip      {}\n", self.chip));
        if let Some(b) = &self.board {
            s.push_str(&format!("board     {b}\n"));
        }
        s.push_str(&format!(
            "slot      {}{} at {:#010x} ({} KiB)\n",
            self.slot,
            if self.slot_forced { " (--slot)" } else { "" },
            self.address,
            self.slot_size / 1024
        ));
        s.push_str(&format!(
            "write     {} bytes: table {} bytes at {:#010x}, then the 16-byte slot header at {:#010x}\n",
            self.image_bytes, self.table_bytes, self.table_address, self.address
        ));
        s.push_str(&format!("sequence  {} ({read})\n", self.sequence));
        s.push_str(&format!(
            "security  version {} (the firmware boots the higher security version; the sequence breaks ties)\n",
            self.security_version
        ));
        if let (Some(a), Some(b)) = (&self.slot_a, &self.slot_b) {
            s.push_str(&format!("target    slot A: {a}; slot B: {b}\n"));
        }
        s.push_str(&format!(
            "erase     {} ({})\n",
            self.erase.join(", "),
            self.algorithm
        ));
        for p in &self.protected {
            s.push_str(&format!("protected {p}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valid(sequence: u32) -> SlotState {
        versioned(0, sequence)
    }

    fn versioned(security: u32, sequence: u32) -> SlotState {
        SlotState::Valid(
            SlotHeader {
                sequence,
                table_len: 100,
            },
            security,
        )
    }

    fn torn(sequence: u32) -> SlotState {
        SlotState::BrokenTable(
            SlotHeader {
                sequence,
                table_len: 100,
            },
            SlotError::Table(shield_core::TableError::BodyCrc),
        )
    }

    fn empty() -> SlotState {
        SlotState::NoHeader(SlotError::Empty)
    }

    fn pick(a: SlotState, b: SlotState) -> (SlotId, u32, Option<SlotId>) {
        let c = choose(&a, &b, None, 0).unwrap();
        (c.slot, c.sequence, c.active)
    }

    #[test]
    fn fresh_chip_gets_slot_a_sequence_1() {
        assert_eq!(pick(empty(), empty()), (SlotId::A, 1, None));
        let bad = SlotState::NoHeader(SlotError::BadHeader);
        assert_eq!(pick(bad.clone(), bad), (SlotId::A, 1, None));
    }

    #[test]
    fn writes_the_inactive_slot_with_the_next_sequence() {
        assert_eq!(pick(valid(1), empty()), (SlotId::B, 2, Some(SlotId::A)));
        assert_eq!(pick(empty(), valid(4)), (SlotId::A, 5, Some(SlotId::B)));
        assert_eq!(pick(valid(7), valid(6)), (SlotId::B, 8, Some(SlotId::A)));
        assert_eq!(pick(valid(6), valid(7)), (SlotId::A, 8, Some(SlotId::B)));
        // A tie boots A (shield_core::slot::choose), so B is overwritten.
        assert_eq!(pick(valid(3), valid(3)), (SlotId::B, 4, Some(SlotId::A)));
    }

    #[test]
    fn torn_slot_is_rewritten_with_a_sequence_above_its_header() {
        // B's table is torn under a header with sequence 9: B is inactive,
        // and the new sequence must exceed 9, not only A's 3.
        assert_eq!(pick(valid(3), torn(9)), (SlotId::B, 10, Some(SlotId::A)));
        assert_eq!(pick(torn(2), valid(5)), (SlotId::A, 6, Some(SlotId::B)));
        assert_eq!(pick(torn(2), torn(4)), (SlotId::A, 5, None));
    }

    #[test]
    fn forced_slot_and_exhausted_sequence() {
        let c = choose(&valid(1), &empty(), Some(SlotId::A), 0).unwrap();
        assert_eq!(
            (c.slot, c.sequence, c.active),
            (SlotId::A, 2, Some(SlotId::A))
        );
        // The same security version as a slot kept at u32::MAX cannot win.
        let e = choose(&valid(u32::MAX), &empty(), None, 0).unwrap_err();
        assert!(
            matches!(
                e,
                FlashError::SequenceExhausted {
                    sequence: u32::MAX,
                    security: 0
                }
            ),
            "{e:?}"
        );
    }

    /// Issue 24: a genuine older table reinstalled with a huge sequence
    /// must not pin the target, and a rollback is refused.
    #[test]
    fn the_signed_security_version_decides_not_the_sequence() {
        // Slot A: version 1 pinned at u32::MAX; slot B erased. A version-2
        // table is written to B with sequence u32::MAX and wins by its
        // security version.
        let c = choose(&versioned(1, u32::MAX), &empty(), None, 2).unwrap();
        assert_eq!(
            (c.slot, c.sequence, c.active),
            (SlotId::B, u32::MAX, Some(SlotId::A))
        );
        // Version 2 runs in B (sequence 4) over version 1 in A (sequence
        // 9): B is the running slot, A is written, and the sequence still
        // rises above every header.
        let (a, b) = (versioned(1, 9), versioned(2, 4));
        let c = choose(&a, &b, None, 3).unwrap();
        assert_eq!(
            (c.slot, c.sequence, c.active),
            (SlotId::A, 10, Some(SlotId::B))
        );
        // Writing version 1 (or an unversioned table) below the running
        // version 2 is a rollback.
        for older in [1, 0] {
            let e = choose(&a, &b, None, older).unwrap_err();
            assert!(
                matches!(e, FlashError::Rollback { table, running: 2 } if table == older),
                "{e:?}"
            );
            assert!(e.to_string().contains("below"), "{e}");
        }
        // Also into a forced slot.
        assert!(choose(&a, &b, Some(SlotId::B), 1).is_err());
        // The same version as the running one is an ordinary update.
        assert_eq!(choose(&a, &b, None, 2).unwrap().slot, SlotId::A);
    }

    /// A slot region of erased flash with `image` at its start.
    fn region(image: &[u8]) -> Vec<u8> {
        let mut r = vec![0xFF; image.len() + 256];
        r[..image.len()].copy_from_slice(image);
        r
    }

    #[test]
    fn choice_from_slot_contents_outranks_everything() {
        let t = shield_core::example_table();
        let a = region(&slot::image(4, &t));
        // B: a newer write whose table was torn (last byte wrong).
        let mut torn = slot::image(7, &t);
        let last = torn.len() - 1;
        torn[last] ^= 1;
        let b = region(&torn);
        let c = choose(&SlotState::of(&a), &SlotState::of(&b), None, 0).unwrap();
        assert_eq!(
            (c.slot, c.sequence, c.active),
            (SlotId::B, 8, Some(SlotId::A))
        );
        // What would be written there is what the firmware then boots.
        let new = region(&slot::image(c.sequence, &t));
        let (id, header, _) = slot::choose(slot::load(&a), slot::load(&new)).unwrap();
        assert_eq!((id, header.sequence), (SlotId::B, 8));
    }

    #[test]
    fn states_from_bytes() {
        let table = shield_core::example_table();
        let mut region = vec![0xFF; 4096];
        assert_eq!(SlotState::of(&region), empty());
        let image = slot::image(5, &table);
        region[..image.len()].copy_from_slice(&image);
        assert_eq!(SlotState::of(&region).valid_sequence(), Some(5));
        // Tear the table: the header still parses.
        region[image.len() - 3..image.len()].fill(0xFF);
        let s = SlotState::of(&region);
        assert!(
            matches!(s, SlotState::BrokenTable(h, _) if h.sequence == 5),
            "{s:?}"
        );
        assert_eq!(s.valid_sequence(), None);
        assert!(s.describe().contains("sequence 5"), "{}", s.describe());
    }
}
