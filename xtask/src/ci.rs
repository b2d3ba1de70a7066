//! `cargo xtask ci`: the one test command.
//!
//! Stages, in order; the first failing stage stops the run:
//! 1. `setup`: installs what a fresh Debian machine lacks (apt packages for
//!    the Arm route, the Python oracles) and says what it installs;
//! 2. `fmt`: `cargo fmt --check` on both workspaces;
//! 3. `clippy`: `-D warnings` on all targets;
//! 4. `test`: host tests (nextest when installed, else `cargo test`) and doctests;
//!    then `python`: the Python package's wheel and pytest (`xtask/src/python.rs`);
//! 5. `readme`: every command of README.md and examples/*/README.md, as
//!    written (`cargo xtask readme`; `cargo xtask demo` among them);
//! 6. `cross`: shield-core for the four Cortex-M targets;
//! 7. `qemu`: on-target tests on the emulated Cortex-M4F and M3;
//!    then `ffi`: the C interface (`xtask/src/ffi.rs`): the checked-in
//!    `shield.h` is cbindgen's output, and the C test program gives the
//!    Rust API's decisions on the host and under QEMU;
//! 8. `fuzz`: every libFuzzer target for a short time (`SHIELD_FUZZ_SECONDS`,
//!    default 10 s each) from the seed corpora.

use std::time::Instant;

use crate::util::{cargo, command_exists, run, Cmd};

/// A stage of the run.
type Stage = fn() -> Result<(), String>;

/// Runs every stage.
pub fn run_all() -> Result<(), String> {
    let started = Instant::now();
    let mut timings = Vec::new();
    limit_disk_use();
    report_disk("start");
    let stages: [(&str, Stage); 10] = [
        ("setup", setup),
        ("fmt", fmt),
        ("clippy", clippy),
        ("test", test),
        ("python", crate::python::run_stage),
        ("readme", crate::readme::run_all),
        ("cross", crate::cross::run),
        ("qemu", crate::qemu::run),
        ("ffi", crate::ffi::run_stage),
        ("fuzz", fuzz_short),
    ];
    for (name, stage) in stages {
        println!("\n==> xtask ci: {name}");
        let t = Instant::now();
        let result = stage();
        report_disk(name);
        result.map_err(|e| format!("stage `{name}` failed: {e}"))?;
        timings.push((name, t.elapsed()));
    }
    println!(
        "\n==> xtask ci: all stages passed in {:.0?}",
        started.elapsed()
    );
    for (name, d) in timings {
        println!("    {name:<8} {d:.1?}");
    }
    Ok(())
}

/// Settings for every build of the run that keep its disk use down: no
/// incremental state (a CI build is never rebuilt in place) and line
/// tables only in dev builds (the Python stage's and the README's).
/// A setting the caller made is kept.
fn limit_disk_use() {
    for (var, value) in [
        ("CARGO_INCREMENTAL", "0"),
        ("CARGO_PROFILE_DEV_DEBUG", "line-tables-only"),
    ] {
        if std::env::var_os(var).is_none() {
            // Single-threaded here: no stage has started.
            std::env::set_var(var, value);
        }
    }
}

/// Prints the free disk and the size of the build directories after a
/// stage, so that a run that fills the disk shows which stage did.
fn report_disk(stage: &str) {
    let root = crate::util::repo_root();
    let dirs = [
        crate::bench::target_dir(),
        crate::toolchain::firmware_target_dir(),
        root.join("fuzz").join("target"),
    ];
    let mut sizes = Vec::new();
    for dir in dirs.iter().filter(|d| d.is_dir()) {
        let out = std::process::Command::new("du")
            .arg("-sm")
            .arg(dir)
            .output();
        if let Ok(out) = out {
            let text = String::from_utf8_lossy(&out.stdout);
            if let Some(mb) = text.split_whitespace().next() {
                sizes.push(format!("{} {mb} MiB", dir.display()));
            }
        }
    }
    let free = std::process::Command::new("df")
        .args(["-Pm"])
        .arg(&root)
        .output()
        .ok()
        .and_then(|out| {
            let text = String::from_utf8_lossy(&out.stdout).into_owned();
            let line = text.lines().nth(1)?.to_owned();
            line.split_whitespace().nth(3).map(str::to_owned)
        })
        .unwrap_or_else(|| "?".into());
    println!(
        "xtask ci: disk after {stage}: {free} MiB free; {}",
        if sizes.is_empty() {
            "no build directories yet".into()
        } else {
            sizes.join(", ")
        }
    );
}

/// Installs missing system packages and Python oracles.
pub fn setup() -> Result<(), String> {
    crate::toolchain::ensure_debian_tools()?;
    crate::toolchain::ensure_arm_c_compiler()?;
    println!("setup: Arm toolchain route, lld, qemu-system-arm and arm-none-eabi-gcc present");
    ensure_python_oracles();
    Ok(())
}

/// Installs `spottl`, `stormpy`, `umbi` and `dronecan` with pip when
/// Python is present and they are missing. Failure is not fatal: the
/// oracle tests then print a skip. (umbi 0.2 needs `bitstring` before 5 to
/// read valuations.)
fn ensure_python_oracles() {
    if !command_exists("python3") {
        println!(
            "setup: python3 not found; the Spot/Storm/umbi differential tests will be skipped"
        );
        return;
    }
    for (module, package) in [
        ("spot", "spottl"),
        ("stormpy", "stormpy"),
        ("umbi", "umbi bitstring<5"),
        ("dronecan", "dronecan"),
    ] {
        let present = Cmd::new("python3")
            .args(["-c", &format!("import {module}")])
            .quiet()
            .status_ok();
        if present {
            continue;
        }
        println!(
            "setup: installing the Python package `{package}` (oracle for differential tests)"
        );
        let ok = Cmd::new("python3")
            .args(["-m", "pip", "install", "--quiet"])
            .args(package.split(' '))
            .status_ok();
        if !ok {
            println!(
                "setup: could not install `{package}`; its differential tests will be skipped"
            );
        }
    }
}

fn fuzz_short() -> Result<(), String> {
    let seconds = std::env::var("SHIELD_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    // Every target, `formula` included (its timeout finding is fixed by
    // the LTL work budget, docs/reliability.md).
    crate::fuzz::run_targets(seconds, &[])
}

fn fmt() -> Result<(), String> {
    run(cargo().args(["fmt", "--all", "--check"]))?;
    run(cargo()
        .args(["fmt", "--all", "--check"])
        .dir(crate::util::repo_root().join("firmware")))
}

fn clippy() -> Result<(), String> {
    run(cargo().args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]))
}

fn test() -> Result<(), String> {
    if command_exists("cargo-nextest") {
        run(cargo().args([
            "nextest",
            "run",
            "--workspace",
            "--no-fail-fast",
            "--cargo-profile",
            "test",
        ]))?;
    } else {
        run(cargo().args(["test", "--workspace", "--no-fail-fast"]))?;
    }
    run(cargo().args(["test", "--workspace", "--doc"]))
}
