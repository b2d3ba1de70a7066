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
//! 6. runs the gateway (built with a test public key) between the two
//!    simulated CAN buses (controller bus on UART0, vehicle bus on UART2,
//!    both compared frame for frame): the end-to-end trace, A/B slot selection (a torn newer slot, a
//!    newer valid slot, a newer slot signed with another key), every fault
//!    case (no table, corrupt, unsigned, foreign key, stale signal, unknown
//!    state, outside the winning region) and tables with single bytes
//!    changed, comparing every emitted frame with the host gateway, and
//!    checking the status frames, the defmt log and the RAM/flash budgets
//!    (40 KiB flash for the whole image, signature verification included;
//!    8 KiB RAM);
//! 7. runs the gateway's example trace once more under the instruction
//!    trace and repeats the constant-time check of step 4 on the gateway
//!    image itself, printing its counts;
//! 8. measures the per-frame path (`decide` with everything it calls) of
//!    the example binding and of `examples/acc` under the instruction
//!    trace and fails when the worst frame exceeds its budget
//!    (`gateway_cases::PER_FRAME_MAX`);
//! 9. builds the drone gateways (the `dronecan` and `mavlink` features)
//!    and runs their cases on generated traces against the host's
//!    `DroneCanLink` and `MavlinkLink` ([`drone`], [`mavlink`]), with
//!    their footprints and per-frame counts.
//!
//! `SHIELD_QEMU_BOARDS=mps2-an386` and `SHIELD_QEMU_ONLY=gateway:,per-frame`
//! (substrings of test names) restrict a run for quick iteration.
//!
//! It prints `N passed, N failed` per board and in total, and fails when
//! any test failed.

mod budgets;
mod checks;
mod drone;
pub(crate) mod elf;
pub(crate) mod gateway;
mod gateway_cases;
mod mavlink;
mod script;
pub(crate) mod tables;
mod trace;
pub(crate) mod valuations;
mod vehicles;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shield_core::Table;

use crate::toolchain;
use budgets::*;
use checks::*;
use gateway_cases::*;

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
/// `FAILSAFE` (the vehicle's fail-safe record) in
/// `firmware/boards/memory/mps2.x`.
pub const FAILSAFE_ADDR: u32 = 0x0009_1000;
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
            let name = format!("shield-check: {}", case.name);
            if selected(&name) {
                outcomes.push(Outcome {
                    result: run_check(board, &dir, case),
                    name,
                });
            }
        }
        for case in cases.iter().filter(|c| c.count_steps) {
            let name = format!("step-count: {}", case.name);
            if selected(&name) {
                outcomes.push(Outcome {
                    result: run_step_count(board, &dir, case),
                    name,
                });
            }
        }
        for case in &encoder_cases.count {
            let name = format!("step-count-valuation: {}", case.name);
            if selected(&name) {
                outcomes.push(Outcome {
                    result: valuations::run_step_count(board, &dir, case),
                    name,
                });
            }
        }
        if selected("footprint of the test firmware") {
            outcomes.push(Outcome {
                name: "footprint of the test firmware".into(),
                result: report_footprint(board),
            });
        }
        if selected("watchdog") {
            outcomes.push(Outcome {
                name: "watchdog: a stalled loop resets the core (CMSDK APB watchdog → NMI → reset)"
                    .into(),
                result: run_watchdog_check(board, &dir),
            });
        }
        outcomes.extend(gateway_tests(board, &dir, &keys));
        outcomes.extend(table_in_ram_tests(board, &dir, &keys, &key_file));
        outcomes.extend(drone::dronecan_tests(board, &dir, &keys, &key_file));
        outcomes.extend(mavlink::mavlink_tests(board, &dir, &keys, &key_file));
        let (p, f) = report(board, &outcomes);
        passed += p;
        failed += f;
    }
    println!("\nqemu: all boards in {:.1?}", started.elapsed());
    println!("qemu: {passed} passed, {failed} failed");
    if let Ok(only) = std::env::var("SHIELD_QEMU_ONLY") {
        if !only.is_empty() {
            println!("qemu: restricted run (SHIELD_QEMU_ONLY={only}): not the whole stage");
        }
    }
    if failed == 0 {
        Ok(())
    } else {
        Err(format!("{failed} on-target test(s) failed"))
    }
}

/// Whether the test `name` runs: `SHIELD_QEMU_ONLY` (comma-separated
/// substrings of test names, e.g. `gateway:` or `per-frame`) restricts
/// the run for quick iteration; unset, every test runs. A restricted run
/// says so in its summary and is no substitute for the full stage.
pub(crate) fn selected(name: &str) -> bool {
    match std::env::var("SHIELD_QEMU_ONLY") {
        Ok(only) if !only.is_empty() => only.split(',').any(|o| name.contains(o)),
        _ => true,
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

pub(crate) fn ensure_qemu() -> Result<(), String> {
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
    build_package_with(board, package, key_file, &[])
}

/// [`build_package`] with further features of the package (`extra`).
pub(crate) fn build_package_with(
    board: Board,
    package: &str,
    key_file: &std::ffi::OsStr,
    extra: &[&str],
) -> Result<(), String> {
    let mut features = format!("{package}/{}", board.machine);
    for f in extra {
        features.push_str(&format!(",{package}/{f}"));
    }
    let mut cmd = toolchain::cargo_build(board.target)?;
    if package == "shield-gateway" {
        cmd.env("SHIELD_PUBLIC_KEY", key_file)
            .env("SHIELD_PRODUCT_ID", gateway::TEST_PRODUCT_ID.to_string());
    }
    cmd.args(["--release", "-p", package, "--features", &features]);
    toolchain::run(&mut cmd)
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
pub(crate) fn qemu(
    board: Board,
    elf: &Path,
    table: Option<&Path>,
    script: Option<&Path>,
) -> Command {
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
pub(crate) fn run_qemu(mut cmd: Command, stdout_file: &Path) -> Result<(i32, String), String> {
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

/// The last `n` lines of `s`.
fn tail(s: &str, n: usize) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Runs `watchdog-check` (`firmware/qemu-tests/src/bin/watchdog_check.rs`):
/// the CMSDK APB watchdog does not fire while fed, and once the loop
/// stalls its interrupt (QEMU's MPS2 wire it to the NMI) resets the core
/// through the same path as the gateway's handler; the second boot reports
/// how long after the stall.
fn run_watchdog_check(board: Board, dir: &Path) -> Result<String, String> {
    let elf = toolchain::firmware_binary(board.target, "watchdog-check");
    let (code, stdout) = run_qemu(qemu(board, &elf, None, None), &dir.join("watchdog.out"))?;
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("watchdog:"))
        .collect();
    let fed = lines.iter().any(|l| l.contains("fed for"));
    let reset = lines.iter().find(|l| l.contains("reset "));
    match (code, fed, reset) {
        (0, true, Some(r)) => Ok(r.trim_start_matches("watchdog: ").to_string()),
        _ => Err(format!("exit {code}; output:\n{}", tail(&stdout, 10))),
    }
}
