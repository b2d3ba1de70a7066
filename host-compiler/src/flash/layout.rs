//! Where the two table slots and the firmware live on a board.
//!
//! A board layout is a fact about a firmware build (its `memory.x`), not
//! about the chip: the same STM32F407 could be partitioned differently.
//! Known boards are listed in [`BOARDS`]; `--slot-a`, `--slot-b` and
//! `--slot-size` override a board's slots, and `--firmware ELF` replaces its
//! firmware range with the ELF's loadable segments.

use shield_core::slot::SlotId;

use super::{fmt_range, overlaps, AddrRange, FlashError};

/// The flash layout of one known board (firmware build).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoardLayout {
    /// The name used with `--board`.
    pub name: &'static str,
    /// The probe-rs name of the board's chip.
    pub chip: &'static str,
    /// Start address of slot A.
    pub slot_a: u64,
    /// Start address of slot B.
    pub slot_b: u64,
    /// Size of each slot in bytes.
    pub slot_size: u64,
    /// The flash the firmware image may occupy (its `FLASH` region).
    pub firmware: AddrRange,
}

/// The boards whose layout is known.
///
/// `stm32f407-gateway`: the CAN gateway firmware on an STM32F407VG
/// (1 MiB flash in sectors of 16/16/16/16/64/128×7 KiB). The firmware gets
/// sectors 0–7 (512 KiB at 0x0800_0000), the vehicle's fail-safe record
/// sector 8 (`FAILSAFE`) and the anti-rollback record sector 9
/// (`SECURITY` in `memory.x`), protected together as 768 KiB;
/// slot A is sector 10 and slot B is sector 11, so each slot is erased by
/// exactly one sector erase that touches nothing else.
pub const BOARDS: &[BoardLayout] = &[BoardLayout {
    name: "stm32f407-gateway",
    chip: "STM32F407VGTx",
    slot_a: 0x080C_0000,
    slot_b: 0x080E_0000,
    slot_size: 0x2_0000,
    firmware: 0x0800_0000..0x080C_0000,
}];

/// The names of [`BOARDS`], comma separated (for messages).
pub fn known_boards() -> String {
    BOARDS.iter().map(|b| b.name).collect::<Vec<_>>().join(", ")
}

/// The board with this name.
pub fn board(name: &str) -> Result<&'static BoardLayout, FlashError> {
    BOARDS
        .iter()
        .find(|b| b.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| FlashError::UnknownBoard {
            board: name.to_string(),
            known: known_boards(),
        })
}

/// The default board of a chip (the first board built on it).
pub fn default_board(chip: &str) -> Option<&'static BoardLayout> {
    BOARDS.iter().find(|b| b.chip.eq_ignore_ascii_case(chip))
}

/// Checks a known board's own layout against its chip as probe-rs
/// describes it: each slot lies in flash on whole erase sectors and over
/// no part of the board's firmware region, the slots do not overlap, and
/// the firmware region is in flash. `shieldc flash --chip list` runs it for
/// every board; a table write runs the same checks on the layout in use.
pub fn check_board(bd: &'static BoardLayout) -> Result<(), FlashError> {
    let layout = SlotLayout::resolve(bd.chip, Some(bd), &Overrides::default())?;
    let target = super::target::lookup(bd.chip)?;
    for id in [SlotId::A, SlotId::B] {
        layout.check_firmware(id)?;
        super::target::check_slot(&target, id, layout.slot(id))?;
    }
    if !super::target::in_flash(&target, &bd.firmware) {
        return Err(FlashError::FirmwareOutsideFlash {
            board: bd.name.to_string(),
            range: fmt_range(&bd.firmware),
            chip: bd.chip.to_string(),
        });
    }
    Ok(())
}

/// A flash range the table must not overwrite, and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Protected {
    /// The addresses.
    pub range: AddrRange,
    /// "firmware region of board stm32f407-gateway" or "ELF fw.elf segment 0".
    pub source: String,
    /// The ELF program header index, for ranges from an ELF.
    pub segment: Option<usize>,
}

/// The resolved layout: both slots and the protected firmware ranges.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlotLayout {
    /// The board the layout started from, if any.
    pub board: Option<&'static str>,
    /// Slot A's addresses.
    pub a: AddrRange,
    /// Slot B's addresses.
    pub b: AddrRange,
    /// What must not be written.
    pub protected: Vec<Protected>,
}

/// The layout overrides of the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--slot-a`.
    pub slot_a: Option<u64>,
    /// `--slot-b`.
    pub slot_b: Option<u64>,
    /// `--slot-size`.
    pub slot_size: Option<u64>,
}

impl SlotLayout {
    /// Resolves the layout from a board (if any) and the overrides. Without
    /// a board all three overrides are needed and nothing is protected yet
    /// (the caller adds `--firmware` segments).
    pub fn resolve(
        chip: &str,
        board: Option<&'static BoardLayout>,
        ov: &Overrides,
    ) -> Result<SlotLayout, FlashError> {
        let (a, b, size) = match board {
            Some(bd) => (
                ov.slot_a.unwrap_or(bd.slot_a),
                ov.slot_b.unwrap_or(bd.slot_b),
                ov.slot_size.unwrap_or(bd.slot_size),
            ),
            None => match (ov.slot_a, ov.slot_b, ov.slot_size) {
                (Some(a), Some(b), Some(s)) => (a, b, s),
                (None, None, None) => {
                    return Err(FlashError::NoLayout {
                        chip: chip.to_string(),
                        known: known_boards(),
                    })
                }
                (a, b, s) => {
                    let missing: Vec<&str> = [
                        (a.is_none(), "--slot-a"),
                        (b.is_none(), "--slot-b"),
                        (s.is_none(), "--slot-size"),
                    ]
                    .into_iter()
                    .filter_map(|(m, n)| m.then_some(n))
                    .collect();
                    return Err(FlashError::PartialLayout {
                        missing: missing.join(", "),
                    });
                }
            },
        };
        let range = |start: u64| -> Result<AddrRange, FlashError> {
            let end = start.checked_add(size).ok_or_else(|| FlashError::Number {
                text: format!("{start:#x} + {size:#x}"),
            })?;
            Ok(start..end)
        };
        if size == 0 {
            return Err(FlashError::Number {
                text: "slot size 0".to_string(),
            });
        }
        let layout = SlotLayout {
            board: board.map(|b| b.name),
            a: range(a)?,
            b: range(b)?,
            protected: board
                .map(|bd| Protected {
                    range: bd.firmware.clone(),
                    source: format!("firmware region of board {}", bd.name),
                    segment: None,
                })
                .into_iter()
                .collect(),
        };
        if overlaps(&layout.a, &layout.b) {
            return Err(FlashError::SlotsOverlap {
                a: fmt_range(&layout.a),
                b: fmt_range(&layout.b),
            });
        }
        Ok(layout)
    }

    /// The addresses of a slot.
    pub fn slot(&self, id: SlotId) -> &AddrRange {
        match id {
            SlotId::A => &self.a,
            SlotId::B => &self.b,
        }
    }

    /// The size of a slot (both are the same size).
    pub fn slot_size(&self) -> u64 {
        self.a.end - self.a.start
    }

    /// Refuses a slot that overlaps any protected (firmware) range.
    pub fn check_firmware(&self, id: SlotId) -> Result<(), FlashError> {
        let slot = self.slot(id);
        match self.protected.iter().find(|p| overlaps(slot, &p.range)) {
            Some(p) => Err(FlashError::OverlapsFirmware {
                slot: id,
                slot_range: fmt_range(slot),
                firmware: fmt_range(&p.range),
                source_name: p.source.clone(),
            }),
            None => Ok(()),
        }
    }
}

/// Parses an address or size: decimal, `0x` hex, `_` separators, an
/// optional `K`/`KiB` (×1024) or `M`/`MiB` (×1024²) suffix.
pub fn parse_number(text: &str) -> Result<u64, FlashError> {
    let err = || FlashError::Number {
        text: text.to_string(),
    };
    let t = text.trim().replace('_', "");
    let (digits, scale) = if let Some(d) = t.strip_suffix("KiB").or_else(|| t.strip_suffix('K')) {
        (d, 1024)
    } else if let Some(d) = t.strip_suffix("MiB").or_else(|| t.strip_suffix('M')) {
        (d, 1024 * 1024)
    } else {
        (t.as_str(), 1)
    };
    let value = match digits
        .strip_prefix("0x")
        .or_else(|| digits.strip_prefix("0X"))
    {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => digits.parse::<u64>(),
    }
    .map_err(|_| err())?;
    value.checked_mul(scale).ok_or_else(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        assert_eq!(parse_number("0x080C0000").unwrap(), 0x080C_0000);
        assert_eq!(parse_number("0x0800_0000").unwrap(), 0x0800_0000);
        assert_eq!(parse_number("131072").unwrap(), 128 * 1024);
        assert_eq!(parse_number("128K").unwrap(), 128 * 1024);
        assert_eq!(parse_number("128KiB").unwrap(), 128 * 1024);
        assert_eq!(parse_number("1M").unwrap(), 1 << 20);
        assert!(parse_number("0xZZ").is_err());
        assert!(parse_number("").is_err());
        assert!(parse_number("-1").is_err());
        assert!(parse_number("99999999999999999999K").is_err());
    }

    #[test]
    fn gateway_board_layout() {
        let bd = default_board("stm32f407vgtx").unwrap();
        assert_eq!(bd.name, "stm32f407-gateway");
        let l = SlotLayout::resolve(bd.chip, Some(bd), &Overrides::default()).unwrap();
        assert_eq!(l.a, 0x080C_0000..0x080E_0000);
        assert_eq!(l.b, 0x080E_0000..0x0810_0000);
        assert_eq!(l.slot_size(), 128 * 1024);
        l.check_firmware(SlotId::A).unwrap();
        l.check_firmware(SlotId::B).unwrap();
        assert!(default_board("STM32F103C8").is_none());
        assert!(matches!(
            board("nope"),
            Err(FlashError::UnknownBoard { .. })
        ));
    }

    /// A board whose own layout is wrong is refused by the check that
    /// `--chip list` runs.
    #[test]
    fn board_layouts_are_checked_against_their_chip() {
        assert!(BOARDS.iter().all(|bd| check_board(bd).is_ok()));
        const GOOD: BoardLayout = BoardLayout {
            name: "test",
            chip: "STM32F407VGTx",
            slot_a: 0x080C_0000,
            slot_b: 0x080E_0000,
            slot_size: 0x2_0000,
            firmware: 0x0800_0000..0x080C_0000,
        };
        static GOOD_BOARD: BoardLayout = GOOD;
        assert!(check_board(&GOOD_BOARD).is_ok());
        static OVER_FIRMWARE: BoardLayout = BoardLayout {
            firmware: 0x0800_0000..0x080D_0000,
            ..GOOD
        };
        assert!(matches!(
            check_board(&OVER_FIRMWARE),
            Err(FlashError::OverlapsFirmware { .. })
        ));
        static OFF_SECTOR: BoardLayout = BoardLayout {
            slot_a: 0x080C_1000,
            slot_size: 0x1_0000,
            ..GOOD
        };
        assert!(check_board(&OFF_SECTOR).is_err());
    }

    #[test]
    fn slot_over_firmware_is_refused() {
        let bd = board("stm32f407-gateway").unwrap();
        let ov = Overrides {
            slot_a: Some(0x080A_0000),
            ..Overrides::default()
        };
        let l = SlotLayout::resolve(bd.chip, Some(bd), &ov).unwrap();
        let e = l.check_firmware(SlotId::A).unwrap_err();
        assert!(
            matches!(
                &e,
                FlashError::OverlapsFirmware {
                    slot: SlotId::A,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("0x080a0000..0x080c0000"), "{e}");
        l.check_firmware(SlotId::B).unwrap();
        // One byte of overlap is enough.
        let ov = Overrides {
            slot_a: Some(0x080B_FFFF),
            slot_b: Some(0x080E_0000),
            slot_size: Some(0x100),
        };
        let l = SlotLayout::resolve(bd.chip, Some(bd), &ov).unwrap();
        assert!(l.check_firmware(SlotId::A).is_err());
    }

    #[test]
    fn layouts_without_board_need_all_three() {
        let ov = Overrides {
            slot_a: Some(0x0800_8000),
            ..Overrides::default()
        };
        let e = SlotLayout::resolve("X", None, &ov).unwrap_err();
        assert!(e.to_string().contains("--slot-b, --slot-size"), "{e}");
        assert!(matches!(
            SlotLayout::resolve("X", None, &Overrides::default()),
            Err(FlashError::NoLayout { .. })
        ));
        let ov = Overrides {
            slot_a: Some(0x1000),
            slot_b: Some(0x1800),
            slot_size: Some(0x1000),
        };
        assert!(matches!(
            SlotLayout::resolve("X", None, &ov),
            Err(FlashError::SlotsOverlap { .. })
        ));
    }
}
