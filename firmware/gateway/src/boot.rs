//! Choosing the table at boot: both slots are loaded, refused below the
//! security version floor (the highest security version the gateway has
//! accepted, kept in its record region: anti-rollback), checked for the
//! product and (with built-in public keys) their signatures verified with
//! the key each table names, once; the gateway runs the valid slot with
//! the higher signed security version, the sequence deciding between
//! equal ones (`shield_core::slot::choose`), so a torn or rejected update
//! leaves the previous shield running and a reinstalled older table never
//! wins. A chosen table above the floor raises it.

use defmt::{error, info, warn};
use shield_boards::security_record as record_region;
use shield_core::failsafe::{FailSafeError, FailSafeRecord};
use shield_core::security::record;
use shield_core::slot::{self, SlotError, SlotHeader, SlotId};
use shield_core::{Table, TableError};

use crate::status::{BootInfo, Fault, SlotState};

include!(concat!(env!("OUT_DIR"), "/public_key.rs"));

/// What the boot found.
pub struct Boot {
    /// The chosen slot and its table; `None`: no usable table.
    pub table: Option<(SlotId, SlotHeader, Table<'static>)>,
    /// For the status frame.
    #[cfg_attr(feature = "mavlink", allow(dead_code))] // the status frame's (CAN builds)
    pub info: BootInfo,
    /// Why there is no table ([`Fault::None`] when there is one).
    pub fault: Fault,
    /// The vehicle's fail-safe record, checked at boot (signature
    /// included) in this shallow frame so that the Ed25519 verifier's stack
    /// does not add to the service loop's; used only without a valid
    /// table ([`crate::failsafe`]).
    pub failsafe: Result<FailSafeRecord<'static>, FailSafeError>,
}

/// Loads and checks both slots and chooses one. O(table size) plus one
/// signature verification per non-empty slot; never called again.
#[inline(never)]
pub fn boot() -> Boot {
    if PUBLIC_KEYS.is_empty() {
        warn!("built without a public key (SHIELD_PUBLIC_KEY): table signatures are not checked");
    }
    let record = record_region::read(record::scan);
    let floor = record.floor;
    info!("security version floor {=u32}", floor);
    // Checking (structure and signature) and choosing are separate frames:
    // the two loaded tables that `choose` compares are not on the stack
    // while the Ed25519 verifier runs.
    let checked = [
        check(SlotId::A, shield_boards::regions::slot_a(), floor),
        check(SlotId::B, shield_boards::regions::slot_b(), floor),
    ];
    let mut boot = select(&checked);
    #[cfg(feature = "table-in-ram")]
    {
        boot.table = boot
            .table
            .map(|(id, header, table)| (id, header, crate::table_ram::place(table)));
    }
    boot.failsafe = crate::failsafe::check_region();
    // Only a verified signature makes a security version trustworthy: a
    // development build (no keys) refuses tables below the floor but never
    // raises it.
    if let (Some((_, _, table)), false) = (&boot.table, PUBLIC_KEYS.is_empty()) {
        raise(record, table.security_version());
    }
    boot
}

/// Raises the floor to `version` when it is higher: a record written into
/// the region's first erased cell and read back (`write_cell`). The older
/// tables it locks out were already refused by the choice (lower security
/// versions lose it).
fn raise(record: record::Scan, version: u32) {
    if version <= record.floor {
        return;
    }
    let written = record
        .free
        .is_some_and(|i| record_region::write_cell(i, &record::encode(version)));
    if written {
        info!(
            "security version floor raised from {=u32} to {=u32}",
            record.floor, version
        );
    } else {
        error!("security version floor not raised (record region full or not writable)");
    }
}

/// Chooses among the slots that passed [`check`]: they are loaded again
/// (structure only; the flash cannot have changed since the signature was
/// verified) and `slot::choose` picks the higher security version, then
/// the higher sequence.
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
        Some((id, header, t)) => {
            info!(
                "running slot {} (security version {=u32}, sequence {=u32})",
                id,
                t.security_version(),
                header.sequence
            );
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
    } else if slots.contains(&SlotState::RolledBack) {
        Fault::RolledBack
    } else if slots.contains(&SlotState::WrongProduct) {
        Fault::WrongProduct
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
            signatures_checked: !PUBLIC_KEYS.is_empty(),
            sequence,
        },
        fault,
        failsafe: Err(FailSafeError::Missing),
    }
}

/// Loads one slot at or above `floor`, checks its product and verifies its
/// signature, logging the outcome.
#[inline(never)]
fn check(id: SlotId, region: &'static [u8], floor: u32) -> Result<SlotHeader, SlotError> {
    let loaded = load(region).and_then(|(header, table)| {
        // `slot::load_at_least`, split: the table is loaded in its own frame.
        table.check_floor(floor)?;
        if let Some(product) = PRODUCT_ID {
            table.check_product(product)?;
        }
        verify(&table).map_err(SlotError::Table)?;
        Ok((header, table))
    });
    match &loaded {
        Ok((header, table)) => info!(
            "slot {}: security version {=u32}, sequence {=u32}, {=u32} B, fingerprint {=u64:#x}{=str}",
            id,
            table.security_version(),
            header.sequence,
            header.table_len,
            table.header().fingerprint,
            if PUBLIC_KEYS.is_empty() {
                ""
            } else {
                ", signature verified"
            }
        ),
        Err(SlotError::Empty) => info!("slot {}: empty", id),
        Err(e) => error!("slot {} rejected: {}", id, e),
    }
    loaded.map(|(header, _)| header)
}

/// Checks the table's signature with the built-in key it names (no keys:
/// nothing to check). Not inlined: the frames of the Ed25519 steps (up to
/// 3.7 KiB on the Cortex-M3, `shield_core::table`'s `ed25519` module) must
/// not add to the table loader's.
#[inline(never)]
fn verify(table: &Table<'_>) -> Result<(), TableError> {
    if PUBLIC_KEYS.is_empty() {
        Ok(())
    } else {
        table.verify_signature_by_id(PUBLIC_KEYS)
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
        Err(SlotError::Table(
            TableError::Unsigned | TableError::BadSignature | TableError::UnknownKey,
        )) => SlotState::SignatureRejected,
        Err(SlotError::Table(TableError::RolledBack)) => SlotState::RolledBack,
        Err(SlotError::Table(TableError::WrongProduct)) => SlotState::WrongProduct,
        Err(_) => SlotState::Corrupt,
    }
}
