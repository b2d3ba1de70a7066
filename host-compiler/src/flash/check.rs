//! Every check `shieldc flash` makes before it touches a probe, in one
//! place: the table, the chip, the layout, the firmware, the slots.

use std::path::PathBuf;

use probe_rs::config::Target;
use shield_core::slot::{SlotId, SLOT_HEADER_LEN};
use shield_core::Table;

use super::layout::{self, Overrides, SlotLayout};
use super::plan::{Choice, FlashPlan, SlotState};
use super::target::{self, SlotOnChip};
use super::{firmware, fmt_range, FlashError};

/// What the user asked for.
#[derive(Debug, Clone)]
pub struct Request {
    /// The table file (output of `shieldc compile`).
    pub table: PathBuf,
    /// probe-rs chip name.
    pub chip: String,
    /// `--board`; default: the board of the chip in [`layout::BOARDS`].
    pub board: Option<String>,
    /// `--slot-a`, `--slot-b`, `--slot-size`.
    pub overrides: Overrides,
    /// `--firmware ELF`: protect its loadable segments instead of the
    /// board's firmware region.
    pub firmware: Option<PathBuf>,
    /// `--public-key`: the table's signature must verify with it.
    pub public_key: Option<PathBuf>,
}

/// A request that passed every check; ready to plan and write.
pub struct Checked {
    /// The chip, from probe-rs.
    pub target: Target,
    /// Slots and protected ranges.
    pub layout: SlotLayout,
    /// The table bytes.
    pub table: Vec<u8>,
    /// What the chip checks found for slot A and slot B.
    pub on_chip: [SlotOnChip; 2],
    /// The request.
    pub request: Request,
}

/// Runs all checks, in the order a user would fix them: the table, the
/// chip, the layout, the firmware, then both slots against the chip's flash
/// and the firmware, and the image size.
pub fn check(request: Request) -> Result<Checked, FlashError> {
    let table = std::fs::read(&request.table).map_err(|source| FlashError::Io {
        path: request.table.clone(),
        source,
    })?;
    // The loaded table borrows the bytes; only the verdict leaves this block.
    {
        let loaded = Table::from_bytes(&table).map_err(|reason| FlashError::Table {
            path: request.table.clone(),
            reason,
        })?;
        if let Some(key_path) = &request.public_key {
            let key = crate::signing::read_public(key_path)?;
            loaded
                .verify_signature(&key)
                .map_err(|reason| FlashError::Signature {
                    path: request.table.clone(),
                    key: key_path.clone(),
                    reason,
                })?;
        }
    }
    let target = target::lookup(&request.chip)?;
    let board = match &request.board {
        Some(name) => {
            let bd = layout::board(name)?;
            if !bd.chip.eq_ignore_ascii_case(&target.name) {
                return Err(FlashError::BoardChip {
                    board: bd.name.to_string(),
                    board_chip: bd.chip.to_string(),
                    chip: target.name.clone(),
                });
            }
            Some(bd)
        }
        None => layout::default_board(&target.name),
    };
    let mut layout = SlotLayout::resolve(&target.name, board, &request.overrides)?;
    if let Some(elf) = &request.firmware {
        // The ELF is the truth about where the firmware is; it replaces the
        // board's nominal firmware region.
        layout.protected = firmware::protected_ranges(elf)?;
        // An ELF whose code is not in this chip's flash was linked for
        // another board (e.g. the QEMU build at address 0): its ranges would
        // protect nothing, so the overlap check would be vacuous.
        if let Some(p) = layout
            .protected
            .iter()
            .find(|p| !target::in_flash(&target, &p.range))
        {
            return Err(FlashError::ElfNotForChip {
                path: elf.clone(),
                segment: p.segment.map(|i| i.to_string()).unwrap_or_default(),
                range: fmt_range(&p.range),
                chip: target.name.clone(),
            });
        }
    }
    let on_chip_a = target::check_slot(&target, SlotId::A, &layout.a)?;
    let on_chip_b = target::check_slot(&target, SlotId::B, &layout.b)?;
    layout.check_firmware(SlotId::A)?;
    layout.check_firmware(SlotId::B)?;
    let image = (SLOT_HEADER_LEN + table.len()) as u64;
    if image > layout.slot_size() {
        return Err(FlashError::TooLarge {
            image,
            table: table.len() as u64,
            slot_size: layout.slot_size(),
        });
    }
    Ok(Checked {
        target,
        layout,
        table,
        on_chip: [on_chip_a, on_chip_b],
        request,
    })
}

impl Checked {
    /// The table's signed security version (0 without a security section).
    pub fn security_version(&self) -> u32 {
        Table::from_bytes(&self.table).map_or(0, |t| t.security_version())
    }

    /// What the chip checks found for one slot.
    pub fn slot_on_chip(&self, id: SlotId) -> &SlotOnChip {
        match id {
            SlotId::A => &self.on_chip[0],
            SlotId::B => &self.on_chip[1],
        }
    }

    /// The plan for `choice`; `states` are the slots as read from the
    /// target (`None`: not read).
    pub fn plan(
        &self,
        choice: Choice,
        forced: bool,
        states: Option<(&SlotState, &SlotState)>,
    ) -> FlashPlan {
        let range = self.layout.slot(choice.slot);
        let on_chip = self.slot_on_chip(choice.slot);
        FlashPlan {
            chip: self.target.name.clone(),
            board: self.layout.board.map(str::to_string),
            table: self.request.table.display().to_string(),
            slot: format!("{:?}", choice.slot),
            slot_forced: forced,
            address: range.start,
            table_address: range.start + SLOT_HEADER_LEN as u64,
            slot_size: self.layout.slot_size(),
            table_bytes: self.table.len() as u64,
            image_bytes: (SLOT_HEADER_LEN + self.table.len()) as u64,
            sequence: choice.sequence,
            security_version: self.security_version(),
            slots_read: states.is_some(),
            slot_a: states.map(|(a, _)| a.describe()),
            slot_b: states.map(|(_, b)| b.describe()),
            erase: on_chip
                .sectors
                .iter()
                .map(|s| fmt_range(&s.range()))
                .collect(),
            algorithm: on_chip.algorithm.clone(),
            protected: self
                .layout
                .protected
                .iter()
                .map(|p| format!("{} ({})", fmt_range(&p.range), p.source))
                .collect(),
        }
    }
}
