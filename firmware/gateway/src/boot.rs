//! Choosing the table at boot: both slots are loaded and (with a built-in
//! public key) their signatures checked, once; the gateway runs the valid
//! slot with the highest sequence (`shield_core::slot::choose`), so a torn
//! or rejected update leaves the previous shield running.

use defmt::{error, info, warn};
use shield_core::slot::{self, SlotError, SlotHeader, SlotId};
use shield_core::{Table, TableError};

use crate::status::{BootInfo, Fault, SlotState};

include!(concat!(env!("OUT_DIR"), "/public_key.rs"));

/// What the boot found.
pub struct Boot {
    /// The chosen slot and its table; `None`: no usable table.
    pub table: Option<(SlotId, SlotHeader, Table<'static>)>,
    /// For the status frame.
    pub info: BootInfo,
    /// Why there is no table ([`Fault::None`] when there is one).
    pub fault: Fault,
}

/// Loads and checks both slots and chooses one. O(table size) plus one
/// signature verification per non-empty slot; never called again.
#[inline(never)]
pub fn boot() -> Boot {
    if PUBLIC_KEY.is_none() {
        warn!("built without a public key (SHIELD_PUBLIC_KEY): table signatures are not checked");
    }
    // Checking (structure and signature) and choosing are separate frames:
    // the two loaded tables that `choose` compares are not on the stack
    // while the Ed25519 verifier runs.
    let checked = [
        check(SlotId::A, shield_boards::regions::slot_a()),
        check(SlotId::B, shield_boards::regions::slot_b()),
    ];
    select(&checked)
}

/// Chooses among the slots that passed [`check`]: they are loaded again
/// (structure only; the flash cannot have changed since the signature was
/// verified) and `slot::choose` picks the highest sequence.
#[inline(never)]
fn select(checked: &[Result<SlotHeader, SlotError>; 2]) -> Boot {
    let slots = [state(&checked[0]), state(&checked[1])];
    let again = |c: &Result<SlotHeader, SlotError>, region| match c {
        Ok(_) => slot::load(region),
        Err(e) => Err(*e),
    };
    let table = slot::choose(
        again(&checked[0], shield_boards::regions::slot_a()),
        again(&checked[1], shield_boards::regions::slot_b()),
    );
    let (active, sequence) = match &table {
        Some((id, header, _)) => {
            info!("running slot {} (sequence {=u32})", id, header.sequence);
            (
                match id {
                    SlotId::A => 1,
                    SlotId::B => 2,
                },
                header.sequence,
            )
        }
        None => (0, 0),
    };
    // Without a table, name the most specific reason among the two slots.
    let fault = if table.is_some() {
        Fault::None
    } else if slots.contains(&SlotState::SignatureRejected) {
        Fault::BadSignature
    } else if slots.contains(&SlotState::Corrupt) {
        Fault::CorruptTable
    } else {
        Fault::NoTable
    };
    Boot {
        table,
        info: BootInfo {
            slots,
            active,
            signatures_checked: PUBLIC_KEY.is_some(),
            sequence,
        },
        fault,
    }
}

/// Loads one slot and verifies its signature, logging the outcome.
#[inline(never)]
fn check(id: SlotId, region: &'static [u8]) -> Result<SlotHeader, SlotError> {
    let loaded = load(region).and_then(|(header, table)| {
        verify(&table).map_err(SlotError::Table)?;
        Ok((header, table))
    });
    match &loaded {
        Ok((header, table)) => info!(
            "slot {}: sequence {=u32}, {=u32} B, fingerprint {=u64:#x}{=str}",
            id,
            header.sequence,
            header.table_len,
            table.header().fingerprint,
            if PUBLIC_KEY.is_some() {
                ", signature verified"
            } else {
                ""
            }
        ),
        Err(SlotError::Empty) => info!("slot {}: empty", id),
        Err(e) => error!("slot {} rejected: {}", id, e),
    }
    loaded.map(|(header, _)| header)
}

/// Checks the table's signature against the built-in key (no key: nothing
/// to check). Not inlined: the frames of the Ed25519 steps (up to 3.7 KiB
/// on the Cortex-M3, `shield_core::table`'s `ed25519` module) must not add
/// to the table loader's.
#[inline(never)]
fn verify(table: &Table<'_>) -> Result<(), TableError> {
    match &PUBLIC_KEY {
        Some(key) => table.verify_signature(key),
        None => Ok(()),
    }
}

/// `slot::load`, in its own frame (see [`verify`]).
#[inline(never)]
fn load(region: &'static [u8]) -> Result<(SlotHeader, Table<'static>), SlotError> {
    slot::load(region)
}

/// The status nibble of a slot.
fn state(loaded: &Result<SlotHeader, SlotError>) -> SlotState {
    match loaded {
        Ok(_) => SlotState::Valid,
        Err(SlotError::Empty) => SlotState::Empty,
        Err(SlotError::Table(TableError::Unsigned | TableError::BadSignature)) => {
            SlotState::SignatureRejected
        }
        Err(_) => SlotState::Corrupt,
    }
}
