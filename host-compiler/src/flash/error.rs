//! Why `shieldc flash` refused or failed.

use std::path::PathBuf;

use shield_core::slot::{SlotError, SlotId};

/// Why a flash operation was refused (before the probe) or failed (at it).
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum FlashError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    #[diagnostic(code(shieldc::flash::io))]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file to flash is not a valid shield table.
    #[error("{path} is not a valid shield table: {reason}")]
    #[diagnostic(
        code(shieldc::flash::table),
        help("flash the output of `shieldc compile` (not a slot image or a firmware)")
    )]
    Table {
        /// The table file.
        path: PathBuf,
        /// What `Table::from_bytes` reported.
        reason: shield_core::TableError,
    },
    /// `--public-key` was given and the table's signature does not verify.
    #[error("{path}: signature check with {key} failed: {reason}")]
    #[diagnostic(
        code(shieldc::flash::signature),
        help("the firmware built with this public key would refuse the table; sign it with `shieldc sign --key <secret>`")
    )]
    Signature {
        /// The table file.
        path: PathBuf,
        /// The public key file.
        key: PathBuf,
        /// `Unsigned` or `BadSignature`.
        reason: shield_core::TableError,
    },
    /// The public key could not be read.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Key(#[from] crate::signing::SigningError),
    /// probe-rs does not know the chip.
    #[error("unknown chip `{chip}` (not in probe-rs' target database)")]
    #[diagnostic(code(shieldc::flash::unknown_chip), help("{}", suggest(suggestions)))]
    UnknownChip {
        /// The name given.
        chip: String,
        /// Known chips whose names are closest.
        suggestions: Vec<String>,
    },
    /// The chip name matches several chips.
    #[error("chip name `{chip}` is ambiguous: it matches {matches}")]
    #[diagnostic(
        code(shieldc::flash::ambiguous_chip),
        help("give the full name, e.g. STM32F407VGTx")
    )]
    AmbiguousChip {
        /// The name given.
        chip: String,
        /// The matching names, as probe-rs lists them.
        matches: String,
    },
    /// A known board's firmware region is not in its chip's flash.
    #[error("the firmware region {range} of board {board} is not in the flash of {chip}")]
    #[diagnostic(code(shieldc::flash::firmware_outside_flash))]
    FirmwareOutsideFlash {
        /// The board.
        board: String,
        /// Its firmware region.
        range: String,
        /// The chip.
        chip: String,
    },
    /// `--board` names no known board.
    #[error("unknown board `{board}`")]
    #[diagnostic(code(shieldc::flash::unknown_board), help("known boards: {known}"))]
    UnknownBoard {
        /// The name given.
        board: String,
        /// The known board names.
        known: String,
    },
    /// The board's layout is for another chip.
    #[error("board `{board}` has a {board_chip}, not a {chip}")]
    #[diagnostic(code(shieldc::flash::board_chip))]
    BoardChip {
        /// The board.
        board: String,
        /// Its chip.
        board_chip: String,
        /// The chip given.
        chip: String,
    },
    /// No board layout is known for the chip and the slots were not given.
    #[error("no board layout for chip {chip}: the slot addresses are unknown")]
    #[diagnostic(
        code(shieldc::flash::no_layout),
        help("pass --slot-a ADDR --slot-b ADDR --slot-size N (and --firmware ELF), or --board NAME; known boards: {known}")
    )]
    NoLayout {
        /// The chip.
        chip: String,
        /// The known board names.
        known: String,
    },
    /// Only some of `--slot-a`, `--slot-b`, `--slot-size` were given
    /// without a board to take the rest from.
    #[error("incomplete slot layout: {missing} missing")]
    #[diagnostic(code(shieldc::flash::partial_layout))]
    PartialLayout {
        /// The missing options.
        missing: String,
    },
    /// A number on the command line could not be parsed.
    #[error("`{text}` is not an address or size (decimal, 0x hex, or with K/KiB/M suffix)")]
    #[diagnostic(code(shieldc::flash::number))]
    Number {
        /// The text given.
        text: String,
    },
    /// The two slots overlap.
    #[error("slot A {a} and slot B {b} overlap")]
    #[diagnostic(code(shieldc::flash::slots_overlap))]
    SlotsOverlap {
        /// Slot A's range.
        a: String,
        /// Slot B's range.
        b: String,
    },
    /// A slot is not inside one flash (NVM) region of the chip.
    #[error("slot {slot:?} {range} is not inside the flash of {chip}")]
    #[diagnostic(
        code(shieldc::flash::outside_nvm),
        help("flash regions of {chip}: {regions}")
    )]
    OutsideNvm {
        /// The slot.
        slot: SlotId,
        /// Its range.
        range: String,
        /// The chip.
        chip: String,
        /// The chip's NVM regions.
        regions: String,
    },
    /// No flash algorithm of the chip covers the slot.
    #[error("no flash algorithm of {chip} covers slot {slot:?} {range}")]
    #[diagnostic(code(shieldc::flash::no_algorithm))]
    NoAlgorithm {
        /// The slot.
        slot: SlotId,
        /// Its range.
        range: String,
        /// The chip.
        chip: String,
    },
    /// A slot boundary is not an erase-sector boundary, so erasing the slot
    /// would erase bytes outside it.
    #[error("slot {slot:?} {which} {addr:#010x} is not on an erase-sector boundary of {chip} (the sector there is {sector})")]
    #[diagnostic(
        code(shieldc::flash::sector_alignment),
        help("a slot must start and end on sector boundaries: erasing it must not erase anything else")
    )]
    SectorAlignment {
        /// The slot.
        slot: SlotId,
        /// "start" or "end".
        which: &'static str,
        /// The misaligned address.
        addr: u64,
        /// The chip.
        chip: String,
        /// The sector containing the address.
        sector: String,
    },
    /// The slot image (header + table) is larger than the slot.
    #[error("the slot image is {image} bytes (16-byte header + {table}-byte table) but a slot holds {slot_size} bytes")]
    #[diagnostic(code(shieldc::flash::too_large))]
    TooLarge {
        /// Header + table.
        image: u64,
        /// The table alone.
        table: u64,
        /// The slot size.
        slot_size: u64,
    },
    /// Writing the slot would overwrite (part of) the firmware.
    #[error("slot {slot:?} {slot_range} overlaps the firmware {firmware} ({source_name})")]
    #[diagnostic(
        code(shieldc::flash::overlaps_firmware),
        help("the table slots must lie outside the firmware image; check the board layout, --slot-a/--slot-b, or the firmware's memory.x")
    )]
    OverlapsFirmware {
        /// The slot.
        slot: SlotId,
        /// Its range.
        slot_range: String,
        /// The overlapping firmware range.
        firmware: String,
        /// Where the firmware range came from (board layout or ELF segment).
        source_name: String,
    },
    /// The firmware ELF could not be read.
    #[error("{path}: not a usable firmware ELF: {reason}")]
    #[diagnostic(code(shieldc::flash::elf))]
    Elf {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A loadable segment of the firmware ELF is outside the chip's flash:
    /// the ELF was linked for another board or chip.
    #[error("{path}: segment {segment} {range} is outside the flash of {chip}: this firmware is not linked for this chip")]
    #[diagnostic(
        code(shieldc::flash::elf_chip),
        help("pass the ELF of the firmware that runs on this board (e.g. the STM32 build, not the QEMU one)")
    )]
    ElfNotForChip {
        /// The file.
        path: PathBuf,
        /// "0 (ELF program header index)".
        segment: String,
        /// The segment's load range.
        range: String,
        /// The chip.
        chip: String,
    },
    /// `--probe` is not `VID:PID[:SERIAL]`.
    #[error("`{text}` is not a probe selector: {reason}")]
    #[diagnostic(
        code(shieldc::flash::probe_selector),
        help("use VID:PID or VID:PID:SERIAL in hex, e.g. 0483:374b")
    )]
    ProbeSelector {
        /// The text given.
        text: String,
        /// The parse error.
        reason: String,
    },
    /// No debug probe is connected (all checks before it passed).
    #[error("no debug probe found{}", selector.as_ref().map(|s| format!(" matching {s}")).unwrap_or_default())]
    #[diagnostic(
        code(shieldc::flash::no_probe),
        help("all checks passed; connect an ST-Link, J-Link or CMSIS-DAP v2 probe (and check USB permissions / udev rules), or use --dry-run to see the plan")
    )]
    NoProbe {
        /// The `--probe` selector, if one was given.
        selector: Option<String>,
        /// Probes that are connected but do not match the selector.
        others: Vec<String>,
    },
    /// Several probes are connected and none was selected.
    #[error("{} debug probes are connected; choose one with --probe", probes.len())]
    #[diagnostic(code(shieldc::flash::several_probes), help("connected: {}", probes.join(", ")))]
    SeveralProbes {
        /// The connected probes (`VID:PID:SERIAL name`).
        probes: Vec<String>,
    },
    /// probe-rs failed to open the probe, attach, read or write.
    #[error("probe-rs: {what}: {reason}")]
    #[diagnostic(code(shieldc::flash::probe))]
    Probe {
        /// The step that failed.
        what: &'static str,
        /// probe-rs' error, rendered.
        reason: String,
    },
    /// The bytes read back after the write differ from the image.
    #[error("verify failed: slot {slot:?} differs from the image at {addr:#010x} (wrote {wrote:#04x}, read {read:#04x})")]
    #[diagnostic(
        code(shieldc::flash::verify),
        help("the slot header was not written, or is wrong: the firmware keeps the other slot; retry, and check the flash and the probe connection")
    )]
    Verify {
        /// The slot.
        slot: SlotId,
        /// The first differing address.
        addr: u64,
        /// The byte written.
        wrote: u8,
        /// The byte read.
        read: u8,
    },
    /// The slot read back does not load as the firmware would load it.
    #[error("verify failed: slot {slot:?} read back does not load: {reason}")]
    #[diagnostic(code(shieldc::flash::verify_load))]
    VerifyLoad {
        /// The slot.
        slot: SlotId,
        /// What `slot::load` reported.
        reason: SlotError,
    },
    /// The slot left in place has the largest sequence number and the
    /// table's security version: the new table could not win the boot.
    #[error("the slot kept on the target has sequence {sequence}, the largest possible, and security version {security}, the table's: the new table would never boot")]
    #[diagnostic(
        code(shieldc::flash::sequence),
        help("compile the table with a higher `--security-version` (it then wins whatever the sequence), or erase both slots (e.g. `probe-rs erase`)")
    )]
    SequenceExhausted {
        /// The kept slot's sequence.
        sequence: u32,
        /// The kept slot's security version.
        security: u32,
    },
    /// The table's signed security version is below the running slot's.
    #[error("refusing a rollback: the table has security version {table}, below security version {running} of the table the target runs")]
    #[diagnostic(
        code(shieldc::flash::rollback),
        help("the firmware refuses tables below the highest security version it has accepted; flash a table compiled with `--security-version {running}` or higher")
    )]
    Rollback {
        /// The table's security version.
        table: u32,
        /// The running slot's security version.
        running: u32,
    },
}

fn suggest(suggestions: &[String]) -> String {
    if suggestions.is_empty() {
        "run `probe-rs chip list` for the known chips".to_string()
    } else {
        format!("did you mean: {}", suggestions.join(", "))
    }
}
