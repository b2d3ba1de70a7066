//! `cargo xtask qemu`: on-target tests under QEMU, on the Cortex-M4F
//! (`mps2-an386`) and the Cortex-M3 (`mps2-an385`).
//!
//! For each board it
//! 1. builds the test firmware (`firmware/qemu-tests`) for the board;
//! 2. generates tables with `shield_core::writer` (valid ones of several
//!    shapes and corrupted images), and for each valid one a script whose
//!    expected results the host computes with its own shield-core;
//! 3. runs `shield-check` once per table, the table placed in the board's
//!    slot A flash region and the script in `SCRIPT` by `-device loader`,
//!    and checks that the target loaded (or rejected) the table as the host
//!    did and reproduced every result;
//! 4. runs `step-count` under an instruction trace and checks that every
//!    call of `Shield::observe` and of `Shield::filter` executes the same
//!    number of instructions (constant time), printing the counts; then
//!    the same for `Shield::observe_valuation` + `filter` on tables of
//!    every encoder form (`step-count-valuation`, [`valuations`]), whose
//!    decisions through the encoder step 3 also compares with the tables
//!    by model states for random models and the examples;
//! 5. prints the firmware's flash and RAM footprint;
//! 6. runs the gateway (built with a test public key) on the simulated CAN
//!    bus: the end-to-end trace, A/B slot selection (a torn newer slot, a
//!    newer valid slot, a newer slot signed with another key), every fault
//!    case (no table, corrupt, unsigned, foreign key, stale signal, unknown
//!    state, outside the winning region) and tables with single bytes
//!    changed, comparing every emitted frame with the host gateway, and
//!    checking the status frames, the defmt log and the RAM/flash budgets
//!    (32 KiB flash for the whole image, signature verification included;
//!    8 KiB RAM);
//! 7. runs the gateway's example trace once more under the instruction
//!    trace and repeats the constant-time check of step 4 on the gateway
//!    image itself, printing its counts.
//!
//! It prints `N passed, N failed` per board and in total, and fails when
//! any test failed.

pub(crate) mod elf;
pub(crate) mod gateway;
mod script;
pub(crate) mod tables;
mod trace;
pub(crate) mod valuations;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shield_core::Table;

use crate::toolchain;

/// A QEMU board the tests run on.
#[derive(Debug, Clone, Copy)]
pub struct Board {
    /// QEMU machine and the firmware feature of the same name.
    pub machine: &'static str,
    /// QEMU `-cpu`.
    pub cpu: &'static str,
    /// Rust target.
    pub target: &'static str,
}

/// The QEMU boards: Cortex-M4F first (the default), then Cortex-M3.
pub const BOARDS: [Board; 2] = [
    Board {
        machine: "mps2-an386",
        cpu: "cortex-m4",
        target: "thumbv7em-none-eabihf",
    },
    Board {
        machine: "mps2-an385",
        cpu: "cortex-m3",
        target: "thumbv7m-none-eabi",
    },
];

/// `TABLE_A` (slot A) in `firmware/boards/memory/mps2.x`; the shield-core
/// tests place a bare table there.
pub const TABLE_ADDR: u32 = 0x0003_0000;
/// Length of each table slot.
pub const TABLE_LEN: usize = 64 * 1024;
/// `TABLE_B` (slot B) in `firmware/boards/memory/mps2.x`.
pub const SLOT_B_ADDR: u32 = 0x0004_0000;
/// `SECURITY` (the gateway's anti-rollback record) in
/// `firmware/boards/memory/mps2.x`.
pub const SECURITY_ADDR: u32 = 0x0009_0000;
/// `SCRIPT` in `firmware/boards/memory/mps2.x`.
const SCRIPT_ADDR: u32 = 0x0005_0000;
/// Length of the `SCRIPT` region.
const SCRIPT_LEN: usize = 256 * 1024;
/// The most records a script in the `SCRIPT` region can have.
const MAX_SCRIPT_RECORDS: usize = (SCRIPT_LEN - 8) / 12;
/// The most instructions `observe` + `filter` may take on Cortex-M4 (issue
/// 2); table format 2 takes 40 (docs/benchmarks/runtime.md attributes every
/// instruction). Exceeding it fails the test.
const STEP_TARGET_M4: u64 = 40;
/// Longest a single QEMU run may take.
const QEMU_TIMEOUT: Duration = Duration::from_secs(60);

/// The outcome of one test.
struct Outcome {
    name: String,
    result: Result<String, String>,
}

/// Runs every on-target test on every board.
pub fn run() -> Result<(), String> {
    let started = Instant::now();
    ensure_qemu()?;
    let work = toolchain::firmware_target_dir().join("qemu-work");
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    let mut cases = cases()?;
    let encoder_cases = valuations::cases(&work, MAX_SCRIPT_RECORDS)?;
    cases.extend(encoder_cases.check);
    // The gateway is built with the test public key: its tables must be
    // signed (gateway tests).
    let keys = gateway::TestKeys::new();
    let key_file = keys.write_public(&work)?;
    let (mut passed, mut failed) = (0usize, 0usize);
    // SHIELD_QEMU_BOARDS=mps2-an386 restricts the run (for quick iteration).
    let only = std::env::var("SHIELD_QEMU_BOARDS").ok();
    for board in BOARDS {
        if only
            .as_deref()
            .is_some_and(|o| !o.split(',').any(|b| b == board.machine))
        {
            continue;
        }
        println!("\n==> qemu: {} ({})", board.machine, board.target);
        build_tests(board, &key_file)?;
        let dir = work.join(board.machine);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut outcomes = Vec::new();
        for case in &cases {
            outcomes.push(Outcome {
                name: format!("shield-check: {}", case.name),
                result: run_check(board, &dir, case),
            });
        }
        for case in cases.iter().filter(|c| c.count_steps) {
            outcomes.push(Outcome {
                name: format!("step-count: {}", case.name),
                result: run_step_count(board, &dir, case),
            });
        }
        for case in &encoder_cases.count {
            outcomes.push(Outcome {
                name: format!("step-count-valuation: {}", case.name),
                result: valuations::run_step_count(board, &dir, case),
            });
        }
        outcomes.push(Outcome {
            name: "footprint of the test firmware".into(),
            result: report_footprint(board),
        });
        outcomes.extend(gateway_tests(board, &dir, &keys));
        let (p, f) = report(board, &outcomes);
        passed += p;
        failed += f;
    }
    println!("\nqemu: all boards in {:.1?}", started.elapsed());
    println!("qemu: {passed} passed, {failed} failed");
    if failed == 0 {
        Ok(())
    } else {
        Err(format!("{failed} on-target test(s) failed"))
    }
}

/// Prints each outcome and the board's `N passed, N failed` line.
fn report(board: Board, outcomes: &[Outcome]) -> (usize, usize) {
    let (mut p, mut f) = (0, 0);
    for o in outcomes {
        match &o.result {
            Ok(detail) => {
                p += 1;
                println!("  ok    {} — {detail}", o.name);
            }
            Err(why) => {
                f += 1;
                println!(
                    "  FAIL  {}\n        {}",
                    o.name,
                    why.replace('\n', "\n        ")
                );
            }
        }
    }
    println!("{}: {p} passed, {f} failed", board.machine);
    (p, f)
}

fn ensure_qemu() -> Result<(), String> {
    if BOARDS
        .iter()
        .any(|b| toolchain::route_for(b.target) == toolchain::Route::DebianBuildStd)
    {
        toolchain::ensure_debian_tools()?;
    }
    let found = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if found {
        Ok(())
    } else {
        Err("qemu-system-arm not found (Debian: apt-get install qemu-system-arm)".into())
    }
}

/// Builds the test firmware and the gateway for `board`. Two cargo runs:
/// in one, feature unification would hand the gateway the test binaries'
/// semihosting panic handler and the tests the gateway's defmt.
/// The gateway gets the test public key (`SHIELD_PUBLIC_KEY`).
fn build_tests(board: Board, key_file: &std::ffi::OsStr) -> Result<(), String> {
    build_package(board, "qemu-tests", key_file)?;
    build_package(board, "shield-gateway", key_file)
}

/// Builds one firmware package for `board` (the gateway with the public
/// keys in the path list `key_file` and product id
/// [`gateway::TEST_PRODUCT_ID`]); `cargo xtask demo` builds the gateway
/// this way too, with the same test keys, so the two share the build.
pub(crate) fn build_package(
    board: Board,
    package: &str,
    key_file: &std::ffi::OsStr,
) -> Result<(), String> {
    let mut cmd = toolchain::cargo_build(board.target)?;
    if package == "shield-gateway" {
        cmd.env("SHIELD_PUBLIC_KEY", key_file)
            .env("SHIELD_PRODUCT_ID", gateway::TEST_PRODUCT_ID.to_string());
    }
    cmd.args([
        "--release",
        "-p",
        package,
        "--features",
        &format!("{package}/{}", board.machine),
    ]);
    toolchain::run(&mut cmd)
}

/// One table the tests load.
struct Case {
    name: String,
    /// The bytes placed at the start of the slot A region.
    table: Vec<u8>,
    /// The script for `shield-check` (valid tables only).
    script: Option<(Vec<u8>, u32)>,
    /// The line the target must print for the load: the host's own result.
    expect_load: String,
    /// Whether the instruction-count test runs on this table.
    count_steps: bool,
}

/// The slot contents QEMU presents: the table, then zeroed memory.
fn slot(table: &[u8]) -> Vec<u8> {
    let mut s = table.to_vec();
    s.resize(TABLE_LEN.max(table.len()), 0);
    s
}

/// What `shield-check` prints for loading `table` from its slot, computed
/// with the host's loader.
fn expected_load(table: &[u8]) -> String {
    let region = slot(table);
    let line = match Table::from_prefix(&region) {
        Ok(t) => format!(
            "load: Ok(S={}, Q={}, K={})",
            t.num_states(),
            t.dfa_states(),
            t.num_actions()
        ),
        Err(e) => format!("load: Err({e:?})"),
    };
    line
}

/// The tables of the tests.
fn cases() -> Result<Vec<Case>, String> {
    use tables::Shape;
    let shapes = [
        (
            "random S=10 Q=4 K=5 with safety values",
            Shape {
                states: 10,
                classes: 3,
                dfa: 4,
                bad: 1,
                actions: 5,
                masks: 6,
                shuffled_orders: false,
                quant: true,
            },
            true,
        ),
        (
            "random S=60 Q=9 K=32 shuffled fallback orders",
            Shape {
                states: 60,
                classes: 7,
                dfa: 9,
                bad: 2,
                actions: 32,
                masks: 40,
                shuffled_orders: true,
                quant: false,
            },
            // 61 × 61 state pairs × 35 proposals would trace for minutes;
            // the two smaller tables cover the same code.
            false,
        ),
        (
            "minimal S=1 Q=1 K=1",
            Shape {
                states: 1,
                classes: 1,
                dfa: 1,
                bad: 0,
                actions: 1,
                masks: 1,
                shuffled_orders: false,
                quant: false,
            },
            false,
        ),
    ];
    let max_steps = MAX_SCRIPT_RECORDS;
    let mut cases = Vec::new();
    let mut valid = vec![(
        "example (2 states, stay/go)".to_string(),
        shield_core::example_table(),
        true,
    )];
    for (i, (name, shape, count)) in shapes.into_iter().enumerate() {
        valid.push((
            name.to_string(),
            tables::generate(shape, 0x5eed + i as u64)?,
            count,
        ));
    }
    for (i, (name, table, count_steps)) in valid.iter().enumerate() {
        if table.len() > TABLE_LEN {
            return Err(format!(
                "test table `{name}` does not fit the slot A region"
            ));
        }
        let parsed = Table::from_bytes(table).map_err(|e| format!("{name}: {e}"))?;
        let script = script::build(&parsed, 0xabc + i as u64, max_steps.min(12_000));
        cases.push(Case {
            name: name.clone(),
            expect_load: expected_load(table),
            table: table.clone(),
            script: Some(script),
            count_steps: *count_steps,
        });
    }
    for (name, bytes) in tables::corruptions(&valid[1].1, TABLE_LEN)? {
        let expect_load = expected_load(&bytes);
        if !expect_load.starts_with("load: Err(") {
            return Err(format!(
                "corruption `{name}` is accepted by the host loader"
            ));
        }
        cases.push(Case {
            name: format!("{name} → {}", expect_load.trim_start_matches("load: ")),
            table: bytes,
            script: None,
            expect_load,
            count_steps: false,
        });
    }
    Ok(cases)
}

/// A file name for `name`.
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// `qemu-system-arm` for `board` running `elf` with `table` and `script`
/// loaded into their regions.
fn qemu(board: Board, elf: &Path, table: Option<&Path>, script: Option<&Path>) -> Command {
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-machine", board.machine, "-cpu", board.cpu])
        .args(["-nographic", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(elf);
    for (file, addr) in [(table, TABLE_ADDR), (script, SCRIPT_ADDR)] {
        if let Some(f) = file {
            cmd.arg("-device").arg(format!(
                "loader,file={},addr={addr:#x},force-raw=on",
                f.display()
            ));
        }
    }
    cmd
}

/// Runs `cmd` to completion (killed after [`QEMU_TIMEOUT`]), returning its
/// exit status and stdout.
fn run_qemu(mut cmd: Command, stdout_file: &Path) -> Result<(i32, String), String> {
    let out = std::fs::File::create(stdout_file)
        .map_err(|e| format!("{}: {e}", stdout_file.display()))?;
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("could not start qemu-system-arm: {e}"))?;
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if started.elapsed() > QEMU_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("QEMU did not finish within {QEMU_TIMEOUT:?}"));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("waiting for QEMU: {e}")),
        }
    };
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    let stdout = std::fs::read_to_string(stdout_file)
        .map_err(|e| format!("{}: {e}", stdout_file.display()))?;
    match status.code() {
        Some(code) => Ok((code, stdout)),
        None => Err(format!("QEMU was killed by a signal; stderr: {stderr}")),
    }
}

/// Runs `shield-check` on one case and compares with the host.
fn run_check(board: Board, dir: &Path, case: &Case) -> Result<String, String> {
    let stem = file_stem(&case.name);
    let table_path = dir.join(format!("{stem}.table.bin"));
    write(&table_path, &case.table)?;
    let script_path = match &case.script {
        Some((bytes, _)) => {
            let p = dir.join(format!("{stem}.script.bin"));
            write(&p, bytes)?;
            Some(p)
        }
        None => None,
    };
    let elf = toolchain::firmware_binary(board.target, "shield-check");
    let table_arg = (!case.table.is_empty()).then_some(table_path.as_path());
    let cmd = qemu(board, &elf, table_arg, script_path.as_deref());
    let (code, out) = run_qemu(cmd, &dir.join(format!("{stem}.out.txt")))?;
    let load = out
        .lines()
        .find(|l| l.starts_with("load: "))
        .ok_or_else(|| format!("no `load:` line in the output:\n{out}"))?;
    if load != case.expect_load {
        return Err(format!(
            "target says `{load}`, host says `{}`",
            case.expect_load
        ));
    }
    let steps = case.script.as_ref().map_or(0, |(_, n)| *n);
    let want = format!("checked {steps} steps, 0 mismatches");
    if !out.lines().any(|l| l == want) || code != 0 {
        return Err(format!(
            "expected `{want}` and exit 0, got exit {code}:\n{}",
            tail(&out, 20)
        ));
    }
    Ok(if steps == 0 {
        "rejected like on the host".to_string()
    } else {
        format!("{steps} steps match the host")
    })
}

/// The last `n` lines of `s`.
fn tail(s: &str, n: usize) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Runs `step-count` under the instruction trace and checks that every call
/// of `observe` and of `filter` takes the same number of instructions.
fn run_step_count(board: Board, dir: &Path, case: &Case) -> Result<String, String> {
    let elf_path = toolchain::firmware_binary(board.target, "step-count");
    let elf_bytes = elf::read(&elf_path)?;
    let observe = elf::function(&elf_bytes, "6Shield7observe")?;
    let filter = elf::function(&elf_bytes, "6Shield6filter")?;
    let stem = file_stem(&case.name);
    let table_path = dir.join(format!("{stem}.table.bin"));
    write(&table_path, &case.table)?;
    let log = dir.join(format!("{stem}.trace.log"));
    let mut cmd = qemu(board, &elf_path, Some(&table_path), None);
    cmd.args(["-singlestep", "-d", "exec,nochain", "-D"])
        .arg(&log);
    let (code, out) = run_qemu(cmd, &dir.join(format!("{stem}.count.txt")))?;
    if code != 0 {
        return Err(format!("step-count exited with {code}:\n{out}"));
    }
    let calls_line = out
        .lines()
        .find(|l| l.starts_with("calls: "))
        .ok_or_else(|| format!("no `calls:` line:\n{out}"))?;
    let trace_text =
        std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let _ = std::fs::remove_file(&log); // large; the counts are what matter
    let calls = trace::count_calls(&trace_text, &[observe, filter]);
    let (obs, fil) = (&calls.counts[0], &calls.counts[1]);
    let seen = format!("calls: observe={} filter={}", obs.len(), fil.len());
    if seen != calls_line {
        return Err(format!(
            "the trace shows `{seen}`, the firmware made `{calls_line}`"
        ));
    }
    let (d_obs, d_fil) = (trace::distinct(obs), trace::distinct(fil));
    let summary = format!(
        "observe {:?} + filter {:?} instructions over {} + {} calls (code {} + {} bytes)",
        d_obs,
        d_fil,
        obs.len(),
        fil.len(),
        observe.len(),
        filter.len()
    );
    if d_obs.len() != 1 || d_fil.len() != 1 {
        return Err(format!("not constant time: {summary}"));
    }
    let total = d_obs[0] + d_fil[0];
    println!(
        "  step path on {}: observe = {} + filter = {} = {} instructions, same for all {} (state, proposal) calls",
        board.cpu, d_obs[0], d_fil[0], total, fil.len()
    );
    if board.cpu == "cortex-m4" && total > STEP_TARGET_M4 {
        return Err(format!(
            "{summary}: {total} instructions exceed the target of {STEP_TARGET_M4}"
        ));
    }
    Ok(format!("{total} instructions per step; {summary}"))
}

/// Prints the flash/RAM footprint of the test firmware.
fn report_footprint(board: Board) -> Result<String, String> {
    let path: PathBuf = toolchain::firmware_binary(board.target, "shield-check");
    let fp = elf::footprint(&elf::read(&path)?)?;
    Ok(format!(
        "shield-check: flash {} B, static RAM {} B",
        fp.flash, fp.static_ram
    ))
}

/// Flash budget of the whole gateway image (without the table), Ed25519
/// signature verification included: the target.
const GATEWAY_FLASH_MAX: u64 = 32 * 1024;
/// Symbols of the signature verifier (mangled-name fragments): salty, its
/// Cortex-M4 assembly field arithmetic (`fe25519_*`), shield-core's
/// `table::ed25519` steps and the gateway's `boot::verify`, into which LTO
/// inlines the rest of it.
const VERIFIER_SYMBOLS: &[&str] = &["5salty", "fe25519_", "5table7ed25519", "4boot6verify"];
/// RAM budget of the gateway: static RAM plus the stack high-water mark,
/// at boot (table, signature and binding checked) and in service.
const GATEWAY_RAM_MAX: u64 = 8 * 1024;
/// Code budget of the step path (`observe` + `filter`).
const STEP_CODE_MAX: u64 = 2 * 1024;

/// One gateway test.
struct GatewayCase {
    name: String,
    /// Slot images of slot A and B (None: erased).
    slots: [Option<Vec<u8>>; 2],
    /// The security version floor preloaded into the gateway's record
    /// region (None: erased, floor 0).
    record: Option<u32>,
    trace: Vec<gateway::Step>,
    /// The boot status the firmware must report: (verdict, fault, active
    /// slot, sequence).
    boot: (u8, u8, u8, u16),
    /// Fault codes some status frame must carry.
    faults: Vec<u8>,
    /// Messages the defmt log must contain.
    log: Vec<String>,
    /// Trace indices of command frames that must get the table's fail-safe
    /// action (asserted on the host's decisions, which the target's frames
    /// must equal bit for bit).
    fail_safe_at: Vec<usize>,
}

/// Fault codes of the status frame (`firmware/gateway/src/status.rs`).
mod fault {
    /// Shielded, no fault.
    pub const NONE: u8 = 0;
    /// Both slots erased.
    pub const NO_TABLE: u8 = 1;
    /// No valid slot, one corrupt.
    pub const CORRUPT: u8 = 2;
    /// No valid slot, one unsigned or badly signed.
    pub const BAD_SIGNATURE: u8 = 3;
    /// The chosen table has no usable binding.
    pub const BAD_BINDING: u8 = 4;
    /// A signal is stale or missing.
    pub const STALE: u8 = 5;
    /// The valuation is no model state (or an unreachable product state).
    pub const UNKNOWN_STATE: u8 = 6;
    /// Outside the winning region.
    pub const OUTSIDE: u8 = 7;
    /// The command frame could not be read.
    pub const UNREADABLE: u8 = 8;
    /// No acceptable slot, one below the security version floor.
    pub const ROLLED_BACK: u8 = 9;
    /// No acceptable slot, one for another product.
    pub const WRONG_PRODUCT: u8 = 10;
}

/// Verdict byte of the status frame without a shield.
const NO_SHIELD: u8 = 3;
/// Verdict byte "out of model" (the boot status of a shield that has
/// observed nothing yet).
const OUT_OF_MODEL: u8 = 2;

/// The gateway tests: the end-to-end trace, A/B slot selection, every
/// fault case and the rejection of changed or foreign-signed tables.
fn gateway_cases(keys: &gateway::TestKeys) -> Result<Vec<GatewayCase>, String> {
    use fault::*;
    let (unsigned, binding) = gateway::test_table()?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let foreign = gateway::sign(&unsigned, &keys.other)?;
    let unknown = gateway::sign(&gateway::unknown_state_table()?, &keys.trusted)?;
    let no_binding = gateway::sign(&shield_core::example_table(), &keys.trusted)?;
    let image = |seq, t: &[u8]| Some(shield_core::slot::image(seq, t));
    let short = gateway::short_trace(&binding)?;
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut cases = vec![
        GatewayCase {
            record: None,
            name: "example table, SPEED/ACC_CONTROL trace (interventions, stale signal, violation)"
                .into(),
            slots: [image(1, &table), None],
            trace: gateway::example_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, STALE, OUTSIDE],
            log: s(&[
                "signature verified",
                "running slot A",
                "table loaded",
                "intervened",
                "stale signal",
                "outside the winning region",
                "channel closed",
            ]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "A/B: slot B newer (sequence 2) → runs slot B".into(),
            slots: [image(1, &table), image(2, &table)],
            trace: short.clone(),
            boot: (OUT_OF_MODEL, NONE, 2, 2),
            faults: vec![NONE],
            log: s(&["running slot B (security version 0, sequence 2)"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "A/B: torn update (slot B sequence 2 truncated) → previous shield in slot A keeps running".into(),
            slots: [image(1, &table), {
                let full = shield_core::slot::image(2, &table);
                Some(full[..full.len() / 2].to_vec())
            }],
            trace: short.clone(),
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE],
            log: s(&["slot B rejected", "running slot A (security version 0, sequence 1)"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "A/B: newer slot A signed with another key → runs slot B".into(),
            slots: [image(7, &foreign), image(6, &table)],
            trace: short.clone(),
            boot: (OUT_OF_MODEL, NONE, 2, 6),
            faults: vec![NONE],
            log: s(&["slot A rejected", "running slot B (security version 0, sequence 6)"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: no table → fail-safe commands, forwarding continues".into(),
            slots: [None, None],
            trace: short.clone(),
            boot: (NO_SHIELD, NO_TABLE, 0, 0),
            faults: vec![NO_TABLE],
            log: s(&[
                "slot A: empty",
                "no valid shield table (NoTable)",
                "replaced by the fail-safe",
                "channel closed",
            ]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: corrupted table → fail-safe commands, forwarding continues".into(),
            slots: [
                {
                    let mut t = table.clone();
                    let mid = t.len() / 2;
                    t[mid] ^= 0x04;
                    image(1, &t)
                },
                None,
            ],
            trace: short.clone(),
            boot: (NO_SHIELD, CORRUPT, 0, 0),
            faults: vec![CORRUPT],
            log: s(&[
                "slot A rejected: Table(BodyCrc)",
                "no valid shield table (CorruptTable)",
                "replaced by the fail-safe",
            ]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: unsigned table → rejected, fail-safe commands".into(),
            slots: [image(1, &unsigned), None],
            trace: short.clone(),
            boot: (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            faults: vec![BAD_SIGNATURE],
            log: s(&["slot A rejected: Table(Unsigned)", "no valid shield table (BadSignature)"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: table signed with another key → rejected, fail-safe commands".into(),
            slots: [image(1, &foreign), None],
            trace: short.clone(),
            boot: (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            faults: vec![BAD_SIGNATURE],
            log: s(&[
                "slot A rejected: Table(BadSignature)",
                "no valid shield table (BadSignature)",
            ]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: signed table without a binding section → fail-safe commands".into(),
            slots: [image(1, &no_binding), None],
            trace: short.clone(),
            boot: (NO_SHIELD, BAD_BINDING, 1, 1),
            faults: vec![BAD_BINDING],
            log: s(&["table has no usable binding (Missing)"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: unreadable command frame (wrong checksum) → not an action".into(),
            slots: [image(1, &table), None],
            trace: gateway::unreadable_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, UNREADABLE],
            log: s(&["unreadable command frame"]),
            fail_safe_at: vec![],
        },
        GatewayCase {
            record: None,
            name: "fault: stale signal → the table's fail-safe action".into(),
            slots: [image(1, &table), None],
            trace: gateway::stale_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, STALE],
            log: s(&["stale signal: shield out of model"]),
            fail_safe_at: vec![2, 4],
        },
        GatewayCase {
            record: None,
            name: "fault: unknown state (valuation not in the model) → the table's fail-safe action"
                .into(),
            slots: [image(1, &unknown), None],
            trace: gateway::unknown_state_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, UNKNOWN_STATE],
            log: s(&["unknown state (valuation not in the model)"]),
            fail_safe_at: vec![3, 4],
        },
        GatewayCase {
            record: None,
            name: "fault: outside the winning region after a violation → the table's fail-safe action"
                .into(),
            slots: [image(1, &table), None],
            trace: gateway::violation_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, OUTSIDE],
            log: s(&["outside the winning region"]),
            fail_safe_at: vec![3, 5],
        },
    ];
    cases.extend(rollback_cases(keys, &unsigned, &short)?);
    // Any single byte changed, at positions across the table's header,
    // body and signature (and the slot header): the target rejects it.
    let len = table.len();
    let header = shield_core::HEADER_LEN;
    let positions = [
        0,
        5,
        9,
        13,
        17,
        29,
        header,
        header + (len - header - 64) / 3,
        header + 2 * (len - header - 64) / 3,
        len - 65,
        len - 64,
        len - 33,
        len - 1,
    ];
    for &p in &positions {
        let mut t = table.clone();
        t[p] ^= 0x20;
        let part = if p < header {
            "header"
        } else if p < len - 64 {
            "body"
        } else {
            "signature"
        };
        let expect = if p >= len - 64 {
            BAD_SIGNATURE
        } else {
            CORRUPT
        };
        cases.push(GatewayCase {
            record: None,
            name: format!("rejected: table byte {p} ({part}) changed"),
            slots: [image(1, &t), None],
            trace: short.clone(),
            boot: (NO_SHIELD, expect, 0, 0),
            faults: vec![expect],
            log: s(&["slot A rejected"]),
            fail_safe_at: vec![],
        });
    }
    for p in [4usize, 8, 12] {
        let mut img = shield_core::slot::image(1, &table);
        img[p] ^= 0x01;
        cases.push(GatewayCase {
            record: None,
            name: format!("rejected: slot header byte {p} changed"),
            slots: [Some(img), None],
            trace: short.clone(),
            boot: (NO_SHIELD, CORRUPT, 0, 0),
            faults: vec![CORRUPT],
            log: s(&["slot A rejected: BadHeader"]),
            fail_safe_at: vec![],
        });
    }
    Ok(cases)
}

/// The anti-rollback cases of issue 24: a newer table (security version
/// 2) and a genuine, correctly signed older one (version 1) under a higher
/// sequence, up to `u32::MAX`; the floor preloaded into the record region
/// (refusal) or raised by the boot; key rotation by key id; the product id.
fn rollback_cases(
    keys: &gateway::TestKeys,
    unsigned: &[u8],
    short: &[gateway::Step],
) -> Result<Vec<GatewayCase>, String> {
    use fault::*;
    let product = gateway::TEST_PRODUCT_ID;
    let v1 = gateway::release(unsigned, 1, 0, &keys.trusted)?;
    let v2 = gateway::release(unsigned, 2, product, &keys.trusted)?;
    let image = |seq, t: &[u8]| Some(shield_core::slot::image(seq, t));
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let case = |name: &str, slots, record, boot, log: &[&str]| GatewayCase {
        name: name.into(),
        slots,
        record,
        trace: short.to_vec(),
        boot,
        faults: vec![boot.1],
        log: s(log),
        fail_safe_at: vec![],
    };
    Ok(vec![
        case(
            "rollback: slot A version 1 at sequence u32::MAX, slot B version 2 at sequence 1 → runs slot B, floor raised to 2",
            [image(u32::MAX, &v1), image(1, &v2)],
            None,
            (OUT_OF_MODEL, NONE, 2, 1),
            &[
                "slot A: security version 1, sequence 4294967295",
                "running slot B (security version 2, sequence 1)",
                "security version floor raised from 0 to 2",
            ],
        ),
        case(
            "rollback: slot A version 2 at sequence 1, slot B version 1 at sequence u32::MAX → runs slot A",
            [image(1, &v2), image(u32::MAX, &v1)],
            None,
            (OUT_OF_MODEL, NONE, 1, 1),
            &["running slot A (security version 2, sequence 1)"],
        ),
        case(
            "rollback: floor 1 in the record, version 2 (sequence 3) and version 1 (sequence 4) → runs version 2, floor raised from 1 to 2",
            [image(3, &v2), image(4, &v1)],
            Some(1),
            (OUT_OF_MODEL, NONE, 1, 3),
            &[
                "running slot A (security version 2, sequence 3)",
                "security version floor raised from 1 to 2",
            ],
        ),
        case(
            "rollback: floor 2 in the record, only version 1 (sequence 9) → refused, fail-safe commands",
            [image(9, &v1), None],
            Some(2),
            (NO_SHIELD, ROLLED_BACK, 0, 0),
            &[
                "security version floor 2",
                "slot A rejected: Table(RolledBack)",
                "no valid shield table (RolledBack)",
                "replaced by the fail-safe",
            ],
        ),
        case(
            "rollback: floor 2 in the record, version 1 at sequence u32::MAX, version 2 at sequence 1 → version 1 refused, runs version 2",
            [image(u32::MAX, &v1), image(1, &v2)],
            Some(2),
            (OUT_OF_MODEL, NONE, 2, 1),
            &[
                "slot A rejected: Table(RolledBack)",
                "running slot B (security version 2, sequence 1)",
            ],
        ),
        case(
            "key rotation: version 2 signed with the second built-in key (chosen by key id) → runs",
            [image(1, &gateway::release(unsigned, 2, product, &keys.rotated)?), None],
            None,
            (OUT_OF_MODEL, NONE, 1, 1),
            &["slot A: security version 2", "signature verified", "running slot A"],
        ),
        case(
            "key rotation: a key id the gateway does not have → rejected",
            [image(1, &gateway::release(unsigned, 2, 0, &keys.other)?), None],
            None,
            (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            &["slot A rejected: Table(UnknownKey)", "no valid shield table (BadSignature)"],
        ),
        case(
            "product: a table for product 4243 on the gateway of product 4242 → rejected",
            [image(1, &gateway::release(unsigned, 2, product + 1, &keys.trusted)?), None],
            None,
            (NO_SHIELD, WRONG_PRODUCT, 0, 0),
            &[
                "slot A rejected: Table(WrongProduct)",
                "no valid shield table (WrongProduct)",
            ],
        ),
    ])
}

/// The gateway tests ([`gateway_cases`]), then the gateway's footprint.
fn gateway_tests(board: Board, dir: &Path, keys: &gateway::TestKeys) -> Vec<Outcome> {
    let mut out = Vec::new();
    let (reference, _) = match gateway::test_table() {
        Ok(t) => t,
        Err(e) => {
            out.push(Outcome {
                name: "gateway: test table".into(),
                result: Err(e),
            });
            return out;
        }
    };
    let cases = match gateway_cases(keys) {
        Ok(c) => c,
        Err(e) => {
            out.push(Outcome {
                name: "gateway: test cases".into(),
                result: Err(e),
            });
            return out;
        }
    };
    let elf = toolchain::firmware_binary(board.target, "shield-gateway");
    let mut peak_ram = 0u64;
    for (i, case) in cases.iter().enumerate() {
        let stem = format!("gateway{i}");
        let result = run_gateway_case(board, dir, &elf, &stem, case, &reference, keys);
        if let Ok((_, ram)) = &result {
            peak_ram = peak_ram.max(*ram);
        }
        out.push(Outcome {
            name: format!("gateway: {}", case.name),
            result: result.map(|(detail, _)| detail),
        });
    }
    if let Some(first) = cases.first() {
        out.push(Outcome {
            name: format!("gateway step-count: {}", first.name),
            result: run_gateway_step_count(board, dir, &elf, first, keys),
        });
    }
    out.push(Outcome {
        name: "gateway footprint".into(),
        result: gateway_footprint(&elf, peak_ram),
    });
    out
}

/// The constant-time check of `step-count`, repeated on the gateway image
/// itself: runs `case` again under the instruction trace and checks that
/// every call of `Shield::observe` and of `Shield::filter` the gateway
/// makes executes the same number of instructions, at most
/// [`STEP_TARGET_M4`] together on Cortex-M4. The symbols are those of the
/// gateway's own ELF (after its LTO), so the check covers the code that
/// ships, not a test build of it.
fn run_gateway_step_count(
    board: Board,
    dir: &Path,
    elf_path: &Path,
    case: &GatewayCase,
    keys: &gateway::TestKeys,
) -> Result<String, String> {
    let elf_bytes = elf::read(elf_path)?;
    let observe = elf::function(&elf_bytes, "6Shield7observe")?;
    let filter = elf::function(&elf_bytes, "6Shield6filter")?;
    let stem = "gateway-step-count";
    let paths = case_files(dir, stem, case)?;
    let (chosen, ..) = host_boot(case, keys);
    let table = chosen.ok_or("the case boots no table on the host")?;
    // One `filter` per command frame (the host gateway's decisions), one
    // `observe` per command frame once every signal has been seen.
    let commands = gateway::host_commands(&table, &case.trace)?.len();
    let log = dir.join(format!("{stem}.trace.log"));
    let _ = std::fs::remove_file(&log);
    // Only the two functions are logged (`-dfilter`): the boot's signature
    // check and the UART polling would fill gigabytes. Calls are then told
    // apart by their entry address (trace::count_calls), which a straight
    // line function executes once per call.
    let ranges = format!(
        "{:#x}+{:#x},{:#x}+{:#x}",
        observe.start,
        observe.len(),
        filter.start,
        filter.len()
    );
    let args: Vec<std::ffi::OsString> = vec![
        "-singlestep".into(),
        "-d".into(),
        "exec,nochain".into(),
        "-dfilter".into(),
        ranges.into(),
        "-D".into(),
        log.clone().into(),
    ];
    let run = gateway::run(
        board,
        elf_path,
        [
            paths[0].as_deref(),
            paths[1].as_deref(),
            paths[2].as_deref(),
        ],
        &case.trace,
        dir,
        stem,
        &args,
    )?;
    if run.status != 0 {
        return Err(format!(
            "the traced gateway exited with {}; log:\n{}",
            run.status,
            run.log.join("\n")
        ));
    }
    let trace_text =
        std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let _ = std::fs::remove_file(&log);
    let calls = trace::count_calls(&trace_text, &[observe, filter]);
    let (obs, fil) = (&calls.counts[0], &calls.counts[1]);
    if fil.len() != commands || obs.is_empty() || obs.len() > fil.len() {
        return Err(format!(
            "the trace shows {} observe and {} filter calls; the trace has {commands} \
             command frames (one filter each, at most one observe each)",
            obs.len(),
            fil.len()
        ));
    }
    let (d_obs, d_fil) = (trace::distinct(obs), trace::distinct(fil));
    let summary = format!(
        "observe {d_obs:?} + filter {d_fil:?} instructions over {} + {} calls (code {} + {} bytes)",
        obs.len(),
        fil.len(),
        observe.len(),
        filter.len()
    );
    if d_obs.len() != 1 || d_fil.len() != 1 {
        return Err(format!("not constant time in the gateway: {summary}"));
    }
    let total = d_obs[0] + d_fil[0];
    println!(
        "  gateway step path on {}: observe = {} + filter = {} = {total} instructions, \
         same for all {} observe and {} filter calls",
        board.cpu,
        d_obs[0],
        d_fil[0],
        obs.len(),
        fil.len()
    );
    if board.cpu == "cortex-m4" && total > STEP_TARGET_M4 {
        return Err(format!(
            "{summary}: {total} instructions exceed the target of {STEP_TARGET_M4}"
        ));
    }
    Ok(format!("{total} instructions per step; {summary}"))
}

/// Writes the case's slot images and security record into `dir`: the
/// files for slot A, slot B and the record region (None: erased).
fn case_files(dir: &Path, stem: &str, case: &GatewayCase) -> Result<[Option<PathBuf>; 3], String> {
    let mut paths = [None, None, None];
    for (k, slot) in case.slots.iter().enumerate() {
        if let Some(img) = slot {
            let p = dir.join(format!("{stem}.slot{}.bin", ["a", "b"][k]));
            write(&p, img)?;
            paths[k] = Some(p);
        }
    }
    if let Some(floor) = case.record {
        let p = dir.join(format!("{stem}.record.bin"));
        write(&p, &gateway::record_image(floor))?;
        paths[2] = Some(p);
    }
    Ok(paths)
}

/// [`gateway::host_boot`] for a case, with the gateway's keys, floor and
/// product id.
fn host_boot(case: &GatewayCase, keys: &gateway::TestKeys) -> (Option<Vec<u8>>, u8, u32, u8) {
    gateway::host_boot(
        &case.slots,
        &keys.gateway_keys(),
        case.record.unwrap_or(0),
        gateway::TEST_PRODUCT_ID,
    )
}

/// Runs one gateway case; on success the detail line and the RAM peak
/// (static RAM plus the larger stack high-water of boot and service).
fn run_gateway_case(
    board: Board,
    dir: &Path,
    elf: &Path,
    stem: &str,
    case: &GatewayCase,
    reference: &[u8],
    keys: &gateway::TestKeys,
) -> Result<(String, u64), String> {
    let paths = case_files(dir, stem, case)?;
    let (mut chosen, active, sequence, mut boot_fault) = host_boot(case, keys);
    // A chosen table without a usable binding: the firmware runs the
    // built-in fail-safe.
    let unusable = chosen.as_deref().is_some_and(|t| {
        Table::from_bytes(t).map_or(true, |table| {
            shield_core::binding::Gateway::new(&table).is_err()
        })
    });
    if unusable {
        chosen = None;
        boot_fault = fault::BAD_BINDING;
    }
    // The case's own expectation must agree with the host's mirror of the
    // boot (so neither can drift silently).
    if (case.boot.1, case.boot.2, case.boot.3) != (boot_fault, active, sequence as u16) {
        return Err(format!(
            "the host boots (fault {boot_fault}, slot {active}, sequence {sequence}), \
             the case expects {:?}",
            case.boot
        ));
    }
    let expected = gateway::expected_lines(chosen.as_deref(), reference, &case.trace)?;
    if let Some(t) = &chosen {
        let decisions = gateway::host_commands(t, &case.trace)?;
        let fail_safe = Table::from_bytes(t).map_err(|e| e.to_string())?.fail_safe();
        for &at in &case.fail_safe_at {
            match decisions.iter().find(|d| d.0 == at) {
                Some(&(_, action, safe)) if action == fail_safe && !safe => {}
                other => {
                    return Err(format!(
                        "trace frame {at} must get the fail-safe action {fail_safe} \
                         with a verdict other than safe; the host decided {other:?}"
                    ))
                }
            }
        }
    }
    let run = gateway::run(
        board,
        elf,
        [
            paths[0].as_deref(),
            paths[1].as_deref(),
            paths[2].as_deref(),
        ],
        &case.trace,
        dir,
        stem,
        &[],
    )?;
    let log_text = run.log.join("\n");
    if run.status != 0 {
        return Err(format!(
            "gateway exited with {}; log:\n{log_text}",
            run.status
        ));
    }
    let (status, bus): (Vec<&String>, Vec<&String>) = run
        .lines
        .iter()
        .partition(|l| gateway::parse_status(l).is_some());
    let status: Vec<gateway::Status> = status
        .iter()
        .filter_map(|l| gateway::parse_status(l))
        .collect();
    if bus.len() != expected.len() || bus.iter().zip(&expected).any(|(a, b)| *a != b) {
        let first = bus
            .iter()
            .zip(&expected)
            .position(|(a, b)| *a != b)
            .unwrap_or(bus.len().min(expected.len()));
        return Err(format!(
            "emitted frames differ from the host gateway at frame {first} \
             (target {} frames, host {}): target {:?}, host {:?}; log:\n{log_text}",
            bus.len(),
            expected.len(),
            bus.get(first),
            expected.get(first)
        ));
    }
    // The first frame on the bus is the boot status.
    let first = run
        .lines
        .first()
        .and_then(|l| gateway::parse_status(l))
        .ok_or_else(|| {
            format!(
                "the first frame is not a status frame: {:?}",
                run.lines.first()
            )
        })?;
    let (verdict, fault, active, sequence) = case.boot;
    if (first.verdict, first.fault, first.active, first.sequence)
        != (verdict, fault, active, sequence)
        || !first.signed
    {
        return Err(format!(
            "boot status {first:?}, expected verdict {verdict}, fault {fault}, slot {active}, \
             sequence {sequence}, signatures checked"
        ));
    }
    for f in &case.faults {
        if !status.iter().any(|s| s.fault == *f) {
            return Err(format!(
                "no status frame reports fault {f}; status frames: {status:?}"
            ));
        }
    }
    let last = status.last().copied().unwrap_or(first);
    for w in &case.log {
        if !run.log.iter().any(|l| l.contains(w.as_str())) {
            return Err(format!("defmt log lacks `{w}`:\n{log_text}"));
        }
    }
    if std::env::var_os("SHIELD_QEMU_VERBOSE").is_some() {
        println!("  defmt log of `{}`:", case.name);
        for l in &run.log {
            println!("    {l}");
        }
    }
    let stack_of = |what: &str| {
        run.log
            .iter()
            .find_map(|l| l.split(what).nth(1))
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse::<u64>().ok())
            .ok_or_else(|| format!("no `{what}` in the log:\n{log_text}"))
    };
    let boot = stack_of("stack high-water at boot ")?;
    let service = stack_of("stack high-water in service ")?;
    let fp = elf::footprint(&elf::read(elf)?)?;
    let ram = fp.static_ram + service;
    let peak = fp.static_ram + boot.max(service);
    if peak > GATEWAY_RAM_MAX {
        return Err(format!(
            "RAM {peak} B (static {} + stack at boot {boot}, in service {service}) \
             exceeds the budget of {GATEWAY_RAM_MAX} B",
            fp.static_ram
        ));
    }
    Ok((
        format!(
            "{} frames bit-identical to the host gateway, {} status frames (last: verdict {}, \
             fault {}, {} interventions); {} defmt messages; RAM in service {ram} B, at boot {peak} B",
            expected.len(),
            status.len(),
            last.verdict,
            last.fault,
            last.interventions,
            run.log.len(),
        ),
        peak,
    ))
}

/// The gateway's flash/RAM and the step path's code size, against budgets
/// (`peak_ram`: the largest RAM use measured by the gateway tests).
fn gateway_footprint(elf_path: &Path, peak_ram: u64) -> Result<String, String> {
    let bytes = elf::read(elf_path)?;
    let fp = elf::footprint(&bytes)?;
    let observe = elf::function(&bytes, "6Shield7observe")?;
    let filter = elf::function(&bytes, "6Shield6filter")?;
    let step = observe.len() + filter.len();
    let verifier = elf::symbols_size(&bytes, VERIFIER_SYMBOLS)?;
    let summary = format!(
        "flash {} B (budget {GATEWAY_FLASH_MAX}) including Ed25519 verification ({verifier} B), \
         RAM {} B peak (static {} + stack; budget {GATEWAY_RAM_MAX}), step path {} B \
         (observe {} + filter {}, budget {STEP_CODE_MAX})",
        fp.flash,
        peak_ram,
        fp.static_ram,
        step,
        observe.len(),
        filter.len()
    );
    println!("  gateway size: {summary}");
    if fp.flash > GATEWAY_FLASH_MAX
        || verifier == 0
        || peak_ram > GATEWAY_RAM_MAX
        || peak_ram == 0
        || step > STEP_CODE_MAX
    {
        Err(format!("over budget: {summary}"))
    } else {
        Ok(summary)
    }
}
