//! `shieldc flash`: write a table into the inactive A/B slot of a
//! microcontroller with probe-rs, and verify it.
//!
//! All checks (table, signature, chip, layout, sectors, firmware overlap,
//! size) run before any probe is opened; see `host_compiler::flash`.
//! Exit codes: 0 written (or dry run), 2 refused or failed (including "no
//! debug probe found" after all checks passed).

use std::path::PathBuf;
use std::process::ExitCode;

use host_compiler::flash::check::{self, Request};
use host_compiler::flash::layout::{check_board, parse_number, Overrides, BOARDS};
use host_compiler::flash::plan::{self, FlashPlan, SlotState};
use host_compiler::flash::probe::{self, Connection};
use host_compiler::flash::{fmt_range, FlashError};
use shield_core::slot::{self, SlotId};

/// A slot named on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SlotArg {
    /// Slot A.
    A,
    /// Slot B.
    B,
}

impl From<SlotArg> for SlotId {
    fn from(s: SlotArg) -> SlotId {
        match s {
            SlotArg::A => SlotId::A,
            SlotArg::B => SlotId::B,
        }
    }
}

fn number(text: &str) -> Result<u64, String> {
    parse_number(text).map_err(|e| e.to_string())
}

/// Arguments of `shieldc flash`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The table to write (output of `shieldc compile`; not with `--chip
    /// list`).
    pub table: Option<PathBuf>,
    /// The chip, as probe-rs names it (e.g. STM32F407VGTx), or `list`: the
    /// chips of the known boards, each board's layout checked against its
    /// chip.
    #[arg(long)]
    pub chip: String,
    /// The debug probe, `VID:PID[:SERIAL]` in hex (default: the only one connected).
    #[arg(long)]
    pub probe: Option<String>,
    /// The board layout (slots and firmware region); default: the board of the chip.
    #[arg(long)]
    pub board: Option<String>,
    /// Write this slot instead of the inactive one.
    #[arg(long, value_enum)]
    pub slot: Option<SlotArg>,
    /// Start address of slot A (overrides the board).
    #[arg(long, value_parser = number)]
    pub slot_a: Option<u64>,
    /// Start address of slot B (overrides the board).
    #[arg(long, value_parser = number)]
    pub slot_b: Option<u64>,
    /// Size of each slot in bytes (`131072`, `0x20000`, `128K`).
    #[arg(long, value_parser = number)]
    pub slot_size: Option<u64>,
    /// The firmware ELF: its loadable segments must not be overwritten
    /// (replaces the board's firmware region).
    #[arg(long)]
    pub firmware: Option<PathBuf>,
    /// Refuse the table unless its signature verifies with this public key.
    #[arg(long)]
    pub public_key: Option<PathBuf>,
    /// Check and print the plan; write nothing. Reads the slot headers when
    /// a probe is connected, otherwise assumes both slots erased.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the plan as JSON.
    #[arg(long)]
    pub json: bool,
    /// Do not reset the target after writing.
    #[arg(long)]
    pub no_reset: bool,
}

fn print_plan(plan: &FlashPlan, json: bool, result: &str) -> miette::Result<()> {
    if json {
        let mut v = serde_json::to_value(plan).map_err(|e| miette::miette!("{e}"))?;
        v["result"] = result.into();
        println!("{v:#}");
    } else {
        print!("{}", plan.to_text());
        println!("result    {result}");
    }
    Ok(())
}

/// `shieldc flash --chip list`: every known board with its chip and
/// layout, each checked against the chip (exit code 2 if one fails).
fn list_chips() -> ExitCode {
    let mut all_ok = true;
    println!("board              chip            firmware (protected)     slot A      slot B      slot size  layout");
    for bd in BOARDS {
        let verdict = match check_board(bd) {
            Ok(()) => "ok: slots on whole sectors, in flash, off the firmware".to_string(),
            Err(e) => {
                all_ok = false;
                format!("REFUSED: {e}")
            }
        };
        println!(
            "{:<18} {:<15} {:<24} {:#010x}  {:#010x}  {:>6} KiB  {verdict}",
            bd.name,
            bd.chip,
            fmt_range(&bd.firmware),
            bd.slot_a,
            bd.slot_b,
            bd.slot_size / 1024,
        );
    }
    println!(
        "other chips: give the layout with --slot-a/--slot-b/--slot-size and the firmware \
         with --firmware ELF"
    );
    if all_ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}

/// Runs `shieldc flash`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    if args.chip.eq_ignore_ascii_case("list") {
        return Ok(list_chips());
    }
    let chip = args.chip.clone();
    let Some(table) = args.table.clone() else {
        return Err(miette::miette!(
            "give the table to write (the output of `shieldc compile`), or `--chip list` \
             for the known chips"
        ));
    };
    // Parse the selector first: a typo must not wait for USB enumeration.
    let selector = args
        .probe
        .as_deref()
        .map(probe::parse_selector)
        .transpose()?;
    let forced = args.slot.map(SlotId::from);
    let checked = check::check(Request {
        table,
        chip,
        board: args.board.clone(),
        overrides: Overrides {
            slot_a: args.slot_a,
            slot_b: args.slot_b,
            slot_size: args.slot_size,
        },
        firmware: args.firmware.clone(),
        public_key: args.public_key.clone(),
    })?;

    let probe = match probe::open(selector.as_ref()) {
        Ok(p) => Some(p),
        Err(FlashError::NoProbe { .. }) if args.dry_run => None,
        Err(e) => return Err(e.into()),
    };
    let Some(probe) = probe else {
        let erased = SlotState::NoHeader(slot::SlotError::Empty);
        let choice = plan::choose(&erased, &erased, forced, checked.security_version())?;
        print_plan(
            &checked.plan(choice, forced.is_some(), None),
            args.json,
            "dry run (no probe: slots not read)",
        )?;
        return Ok(ExitCode::SUCCESS);
    };

    let mut conn = Connection::attach(probe, checked.target.clone())?;
    let a = SlotState::of(&conn.read_slot(&checked.layout.a)?);
    let b = SlotState::of(&conn.read_slot(&checked.layout.b)?);
    let choice = plan::choose(&a, &b, forced, checked.security_version())?;
    let plan = checked.plan(choice, forced.is_some(), Some((&a, &b)));
    if args.dry_run {
        print_plan(&plan, args.json, "dry run")?;
        return Ok(ExitCode::SUCCESS);
    }
    if forced.is_some() && choice.active == Some(choice.slot) {
        eprintln!(
            "warning: --slot {:?} overwrites the slot the firmware runs now; until the write completes the other slot is used",
            choice.slot
        );
    }
    let image = slot::image(choice.sequence, &checked.table);
    let range = checked.layout.slot(choice.slot).clone();
    let page_size = checked.slot_on_chip(choice.slot).page_size;
    conn.write_slot(choice.slot, &range, &image, page_size)?;
    if !args.no_reset {
        conn.reset()?;
    }
    print_plan(
        &plan,
        args.json,
        if args.no_reset {
            "written and verified"
        } else {
            "written and verified; target reset"
        },
    )?;
    Ok(ExitCode::SUCCESS)
}
