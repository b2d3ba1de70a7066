//! `shieldc flash` end to end up to the probe: every check runs on the
//! host, and without a probe the command stops with "no debug probe found"
//! (exit 2) after they all passed; `--dry-run` prints the plan.
//!
//! The tests that would reach the probe step are skipped (with a visible
//! `SKIP:` line) when a debug probe is connected, so that running the suite
//! on a desk with a board attached never writes to it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use host_compiler::flash::firmware::synthetic_elf32;
use object::elf::PT_LOAD;

fn shieldc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shieldc"))
}

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shieldc-flash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A valid table file.
fn table_file(name: &str) -> PathBuf {
    let path = scratch(name);
    std::fs::write(&path, shield_core::example_table()).unwrap();
    path
}

fn flash(table: &Path, extra: &[&str]) -> Output {
    shieldc()
        .arg("flash")
        .arg(table)
        .args(["--chip", "STM32F407VGTx"])
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// True (and prints SKIP) when a debug probe is connected.
fn probe_connected(test: &str) -> bool {
    let probes = probe_rs::probe::list::Lister::new().list_all();
    if probes.is_empty() {
        return false;
    }
    println!(
        "SKIP: {test}: {} debug probe(s) connected; this test must not reach one",
        probes.len()
    );
    true
}

/// Asserts a refusal: exit code 2, the message, and that the probe step
/// was not reached.
fn assert_refused(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
    assert!(!err.contains("no debug probe found"), "{err}");
}

#[test]
fn without_a_probe_all_checks_pass_then_no_probe_exit_2() {
    if probe_connected("no probe error") {
        return;
    }
    let t = table_file("ok.bin");
    let o = flash(&t, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no debug probe found"), "{err}");
    assert!(err.contains("all checks passed"), "{err}");
    // With a selector the message names it.
    let o = flash(&t, &["--probe", "0483:374b:ABC123"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("no debug probe found matching 0483:374b:ABC123"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn dry_run_prints_the_plan_as_text_and_json() {
    if probe_connected("dry run") {
        return;
    }
    let t = table_file("dry.bin");
    let len = shield_core::example_table().len() as u64;
    let o = flash(&t, &["--dry-run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("chip      STM32F407VGTx"), "{text}");
    assert!(text.contains("board     stm32f407-gateway"), "{text}");
    assert!(
        text.contains("slot      A at 0x080c0000 (128 KiB)"),
        "{text}"
    );
    assert!(
        text.contains(&format!("write     {} bytes", len + 16)),
        "{text}"
    );
    assert!(text.contains("sequence  1 (assumed"), "{text}");
    assert!(text.contains("erase     0x080c0000..0x080e0000"), "{text}");
    assert!(text.contains("protected 0x08000000..0x080c0000"), "{text}");

    let o = flash(&t, &["--dry-run", "--json", "--slot", "b"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["chip"], "STM32F407VGTx");
    assert_eq!(v["slot"], "B");
    assert_eq!(v["slot_forced"], true);
    assert_eq!(v["address"], 0x080E_0000u64);
    assert_eq!(v["table_address"], 0x080E_0010u64);
    assert_eq!(v["table_bytes"], len);
    assert_eq!(v["image_bytes"], len + 16);
    assert_eq!(v["sequence"], 1);
    assert_eq!(v["slots_read"], false);
    assert_eq!(v["erase"], serde_json::json!(["0x080e0000..0x08100000"]));
}

#[test]
fn unknown_chip_is_refused_with_close_matches() {
    let t = table_file("chip.bin");
    let o = shieldc()
        .arg("flash")
        .arg(&t)
        .args(["--chip", "STM32F407VGZ6"])
        .output()
        .unwrap();
    assert_refused(&o, "unknown chip `STM32F407VGZ6`");
    assert!(stderr(&o).contains("STM32F407VGTx"), "{}", stderr(&o));
}

#[test]
fn chip_without_board_needs_a_layout() {
    let t = table_file("nolayout.bin");
    let o = shieldc()
        .arg("flash")
        .arg(&t)
        .args(["--chip", "STM32F103C8", "--dry-run"])
        .output()
        .unwrap();
    assert_refused(&o, "no board layout for chip STM32F103C8");
    let o = shieldc()
        .arg("flash")
        .arg(&t)
        .args(["--chip", "STM32F401RETx", "--board", "stm32f407-gateway"])
        .output()
        .unwrap();
    assert_refused(&o, "board `stm32f407-gateway` has a STM32F407VGTx");
}

#[test]
fn slot_over_the_firmware_region_is_refused() {
    let t = table_file("fw.bin");
    // Sector 9 (0x080a0000, 128 KiB) belongs to the board's firmware region.
    let o = flash(&t, &["--slot-a", "0x080A0000", "--dry-run"]);
    assert_refused(&o, "overlaps the firmware 0x08000000..0x080c0000");
    assert!(stderr(&o).contains("slot A"), "{}", stderr(&o));
}

#[test]
fn slot_over_an_elf_segment_is_refused() {
    let t = table_file("elf.bin");
    // A firmware that grew into sector 10: .text to 0x080c1000, and .data's
    // initial values stored in flash behind it.
    let big = scratch("big.elf");
    std::fs::write(
        &big,
        synthetic_elf32(&[
            (PT_LOAD, 0x0800_0000, 0x0800_0000, 0xC_1000),
            (PT_LOAD, 0x2000_0000, 0x080C_1000, 0x100),
            (PT_LOAD, 0x2000_0100, 0x2000_0100, 0),
        ]),
    )
    .unwrap();
    let o = flash(&t, &["--firmware", big.to_str().unwrap(), "--dry-run"]);
    assert_refused(&o, "overlaps the firmware 0x08000000..0x080c1000");
    assert!(stderr(&o).contains("segment 0"), "{}", stderr(&o));

    // Only the .data load image reaches into slot B.
    let data = scratch("data.elf");
    std::fs::write(
        &data,
        synthetic_elf32(&[
            (PT_LOAD, 0x0800_0000, 0x0800_0000, 0x1_0000),
            (PT_LOAD, 0x2000_0000, 0x080E_0000, 0x10),
        ]),
    )
    .unwrap();
    let o = flash(&t, &["--firmware", data.to_str().unwrap(), "--dry-run"]);
    assert_refused(
        &o,
        "slot B 0x080e0000..0x08100000 overlaps the firmware 0x080e0000..0x080e0010",
    );

    // A small firmware leaves room: slots may then start lower (whole 128 KiB sectors).
    if probe_connected("ELF dry run") {
        return;
    }
    let small = scratch("small.elf");
    std::fs::write(
        &small,
        synthetic_elf32(&[(PT_LOAD, 0x0800_0000, 0x0800_0000, 0x8000)]),
    )
    .unwrap();
    let o = flash(
        &t,
        &[
            "--firmware",
            small.to_str().unwrap(),
            "--slot-a",
            "0x08020000",
            "--dry-run",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["address"], 0x0802_0000u64);
    assert!(
        v["protected"][0]
            .as_str()
            .unwrap()
            .contains("0x08000000..0x08008000"),
        "{v}"
    );

    // A firmware linked for another board (the QEMU MPS2 build at 0x0).
    let qemu = scratch("qemu.elf");
    std::fs::write(
        &qemu,
        synthetic_elf32(&[(PT_LOAD, 0, 0, 0x400), (PT_LOAD, 0x400, 0x400, 0x8000)]),
    )
    .unwrap();
    let o = flash(&t, &["--firmware", qemu.to_str().unwrap(), "--dry-run"]);
    // (miette wraps long messages: match the code and the unwrapped start.)
    assert_refused(&o, "shieldc::flash::elf_chip");
    assert!(
        stderr(&o).contains("segment 0 0x00000000..0x00000400 is"),
        "{}",
        stderr(&o)
    );

    let junk = scratch("junk.elf");
    std::fs::write(&junk, b"#!/bin/sh\necho not an elf\n").unwrap();
    let o = flash(&t, &["--firmware", junk.to_str().unwrap(), "--dry-run"]);
    assert_refused(&o, "not a usable firmware ELF");
}

#[test]
fn slots_off_sector_boundaries_or_outside_flash_are_refused() {
    let t = table_file("align.bin");
    // Slot A is a whole 16 KiB sector; slot B starts 1 KiB into one.
    let o = flash(
        &t,
        &[
            "--slot-a",
            "0x08008000",
            "--slot-b",
            "0x0800C400",
            "--slot-size",
            "16K",
            "--dry-run",
        ],
    );
    assert_refused(
        &o,
        "slot B start 0x0800c400 is not on an erase-sector boundary",
    );
    let o = flash(&t, &["--slot-size", "64K", "--dry-run"]);
    assert_refused(
        &o,
        "slot A end 0x080d0000 is not on an erase-sector boundary",
    );
    let o = flash(&t, &["--slot-b", "0x08100000", "--dry-run"]);
    assert_refused(&o, "is not inside the flash of STM32F407VGTx");
    let o = flash(&t, &["--slot-b", "0x080D0000", "--dry-run"]);
    assert_refused(&o, "overlap");
}

#[test]
fn bad_tables_keys_and_selectors_are_refused_before_the_probe() {
    let t = table_file("good.bin");
    let mut bytes = shield_core::example_table();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x55;
    let bad = scratch("bad.bin");
    std::fs::write(&bad, &bytes).unwrap();
    let o = flash(&bad, &["--dry-run"]);
    assert_refused(&o, "is not a valid shield table");
    let o = flash(&scratch("missing.bin"), &[]);
    assert_refused(&o, "cannot read");

    // Unsigned table, and a table signed with another key.
    let owner = host_compiler::signing::generate();
    let other = host_compiler::signing::generate();
    let key = scratch("owner.pub");
    std::fs::write(&key, host_compiler::signing::public_key_text(&owner.pk)).unwrap();
    let o = flash(&t, &["--public-key", key.to_str().unwrap(), "--dry-run"]);
    assert_refused(&o, "signature check");
    let forged = scratch("forged.bin");
    std::fs::write(
        &forged,
        host_compiler::signing::sign_table(&shield_core::example_table(), &other).unwrap(),
    )
    .unwrap();
    let o = flash(
        &forged,
        &["--public-key", key.to_str().unwrap(), "--dry-run"],
    );
    assert_refused(&o, "signature check");
    if !probe_connected("signed dry run") {
        let signed = scratch("signed.bin");
        std::fs::write(
            &signed,
            host_compiler::signing::sign_table(&shield_core::example_table(), &owner).unwrap(),
        )
        .unwrap();
        let o = flash(
            &signed,
            &["--public-key", key.to_str().unwrap(), "--dry-run"],
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }

    let o = flash(&t, &["--probe", "not-a-probe"]);
    assert_refused(&o, "is not a probe selector");
}

#[test]
fn table_larger_than_a_slot_is_refused() {
    // The 40 x 40 grid world's table indexed by model states (about 29 KiB)
    // does not fit a 16 KiB slot.
    let table = scratch("grid40.bin");
    let model = repo().join("host-compiler/benches/models/grid.prism");
    let o = shieldc()
        .args(["compile", "--model"])
        .arg(&model)
        .args([
            "--const",
            "N=40",
            "--formula",
            "G !\"bad\"",
            "--quotient",
            "off",
            "-o",
        ])
        .arg(&table)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let len = std::fs::metadata(&table).unwrap().len();
    assert!(len + 16 > 16 * 1024, "{len}");
    // A 16 KiB firmware, slots in sectors 2 and 3 (16 KiB each).
    let fw = scratch("tiny.elf");
    std::fs::write(
        &fw,
        synthetic_elf32(&[(PT_LOAD, 0x0800_0000, 0x0800_0000, 0x4000)]),
    )
    .unwrap();
    let o = flash(
        &table,
        &[
            "--firmware",
            fw.to_str().unwrap(),
            "--slot-a",
            "0x08008000",
            "--slot-b",
            "0x0800C000",
            "--slot-size",
            "16K",
            "--dry-run",
        ],
    );
    assert_refused(&o, &format!("the slot image is {} bytes", len + 16));
    assert!(stderr(&o).contains("16384 bytes"), "{}", stderr(&o));
}

#[test]
fn chip_list_names_every_board_and_checks_its_layout() {
    let o = shieldc()
        .args(["flash", "--chip", "list"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for bd in host_compiler::flash::layout::BOARDS {
        let line = out
            .lines()
            .find(|l| l.starts_with(bd.name))
            .unwrap_or_else(|| panic!("{} is not listed:\n{out}", bd.name));
        assert!(line.contains(bd.chip), "{line}");
        assert!(line.contains("ok: slots on whole sectors"), "{line}");
    }
    // Without `list`, a table is needed.
    let o = shieldc()
        .args(["flash", "--chip", "STM32F407VGTx"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the known chips"), "{}", stderr(&o));
}

/// The `ORIGIN` and `LENGTH` of a region of a linker script.
fn region(script: &str, name: &str) -> (u64, u64) {
    let line = script
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{name} ")) && l.contains("ORIGIN"))
        .unwrap_or_else(|| panic!("no region {name}"));
    let field = |key: &str| {
        let rest = line
            .split(key)
            .nth(1)
            .unwrap()
            .trim_start_matches([' ', '=']);
        let word: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric())
            .collect();
        match word.strip_suffix('K') {
            Some(k) => k.parse::<u64>().unwrap() * 1024,
            None => u64::from_str_radix(word.trim_start_matches("0x"), 16).unwrap(),
        }
    };
    (field("ORIGIN"), field("LENGTH"))
}

/// The board table `shieldc flash` uses is the firmware's own memory map:
/// the protected region is FLASH, the FAILSAFE record and the SECURITY
/// record after it, and the slots are TABLE_A and TABLE_B
/// (`firmware/boards/memory/stm32f407.x`).
#[test]
fn the_gateway_board_is_the_firmware_memory_map() {
    let script =
        std::fs::read_to_string(repo().join("firmware/boards/memory/stm32f407.x")).unwrap();
    let bd = host_compiler::flash::layout::board("stm32f407-gateway").unwrap();
    let (flash, _) = region(&script, "FLASH");
    let (security, security_len) = region(&script, "SECURITY");
    let (a, a_len) = region(&script, "TABLE_A");
    let (b, b_len) = region(&script, "TABLE_B");
    assert_eq!(bd.firmware, flash..security + security_len);
    let (flash_start, flash_len) = (flash, region(&script, "FLASH").1);
    let (failsafe, failsafe_len) = region(&script, "FAILSAFE");
    assert_eq!(failsafe, flash_start + flash_len, "FAILSAFE follows FLASH");
    assert_eq!(
        failsafe + failsafe_len,
        security,
        "SECURITY follows FAILSAFE"
    );
    assert_eq!((bd.slot_a, bd.slot_b), (a, b));
    assert_eq!((bd.slot_size, bd.slot_size), (a_len, b_len));
}
