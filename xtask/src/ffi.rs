//! `cargo xtask ffi`: the C interface of shield-core (`shield-ffi`, issue
//! #19), end to end.
//!
//! 1. Generates `shield-ffi/include/shield.h` with cbindgen (as a library,
//!    `shield-ffi/cbindgen.toml`) and fails when it differs from the
//!    checked-in header; `cargo xtask ffi --bless` rewrites it.
//! 2. Writes the scenario (`shield-ffi/tests/scenario`, on the qemu stage's
//!    diagram-encoder table of `qemu/valuations.rs`) as a C header: the
//!    table as an array, the steps as an array of structs; computes the
//!    lines the Rust API (`shield_core::Shield`) gives for it.
//! 3. Builds the host static library, compiles the C test program
//!    `shield-ffi/tests/c/shield_test.c` with `gcc -std=c99 -Wall -Wextra
//!    -Werror` against it, runs it and compares its lines with the Rust
//!    API's, exactly.
//! 4. For the Cortex-M4F (`thumbv7em-none-eabihf`, `mps2-an386`) and the
//!    Cortex-M3 (`thumbv7m-none-eabi`, `mps2-an385`): builds the static
//!    library (the firmware's toolchain route), links the same C program
//!    with a C startup file and linker script (`shield-ffi/tests/c/firmware`)
//!    into a firmware image with `arm-none-eabi-gcc` (Debian's
//!    `gcc-arm-none-eabi`, installed when missing), runs it under QEMU and
//!    compares its output with the Rust lines and with the host's output;
//!    checks that the linked image contains no panic handler (no panic path
//!    of the library is reachable from the interface).
//!
//! Prints one line per check and `ffi: N passed, N failed`.

use std::path::{Path, PathBuf};
use std::process::Command;

use shield_core::Table;

use crate::qemu::{Board, BOARDS};
use crate::toolchain;
use crate::util::repo_root;

#[path = "../../shield-ffi/tests/scenario/mod.rs"]
mod scenario;

/// The qemu stage's table the scenario runs on (`qemu/valuations.rs`): a
/// decision-diagram encoder over four variables, some valuations without
/// a row.
const SCENARIO_TABLE: &str = "diagram 2-byte, 4 variables, L=10, S=12";

/// Native libraries the host static library needs (Rust's std on Linux).
const HOST_LIBS: [&str; 6] = ["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl"];

/// The C compiler's warnings, as issue #19 asks, for every C build.
const C_FLAGS: [&str; 5] = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"];

/// One check of the stage.
struct Outcome {
    name: String,
    result: Result<String, String>,
}

/// `cargo xtask ffi [--bless]`.
pub fn run_cli(args: &[String]) -> Result<(), String> {
    match args {
        [] => run(false),
        [flag] if flag == "--bless" => run(true),
        _ => Err("usage: cargo xtask ffi [--bless]".into()),
    }
}

/// The stage of `cargo xtask ci` (the header must be current).
pub fn run_stage() -> Result<(), String> {
    run(false)
}

fn ffi_dir() -> PathBuf {
    repo_root().join("shield-ffi")
}

fn run(bless: bool) -> Result<(), String> {
    let mut outcomes = Vec::new();
    outcomes.push(Outcome {
        name: "shield-ffi/include/shield.h is cbindgen's output".into(),
        result: check_header(bless),
    });
    if let Some(Err(e)) = outcomes.last().map(|o| &o.result) {
        // The C program would be built against a stale header.
        return Err(e.clone());
    }
    let work = crate::bench::target_dir().join("ffi");
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;

    let tables = crate::qemu::valuations::encoder_tables()?;
    let (_, bytes) = tables
        .into_iter()
        .find(|(name, _)| name == SCENARIO_TABLE)
        .ok_or_else(|| format!("the qemu stage no longer has the table `{SCENARIO_TABLE}`"))?;
    let table = Table::from_bytes(&bytes).map_err(|e| format!("{SCENARIO_TABLE}: {e}"))?;
    let steps = scenario::steps(&table);
    let rust = scenario::rust_lines(&table, &steps);
    let header = scenario_header(&bytes, &table, &steps);
    let header_path = work.join("shield_scenario.h");
    std::fs::write(&header_path, header).map_err(|e| format!("{}: {e}", header_path.display()))?;
    println!(
        "ffi: scenario of {} steps on `{SCENARIO_TABLE}` ({} B) -> {}",
        steps.len(),
        bytes.len(),
        header_path.display()
    );

    // The host.
    let host_output = host(&work);
    let host_text = host_output.as_ref().ok().cloned();
    outcomes.push(Outcome {
        name: "host: C test program (gcc -std=c99 -Wall -Wextra -Werror)".into(),
        result: host_output.and_then(|out| program_passed(&out)),
    });
    outcomes.push(Outcome {
        name: "host: C lines = Rust API lines".into(),
        result: match &host_text {
            Some(out) => same_lines(&rust, out),
            None => Err("the host program did not run".into()),
        },
    });

    // The boards.
    toolchain::ensure_arm_c_compiler()?;
    crate::qemu::ensure_qemu()?;
    for board in BOARDS {
        println!("\n==> ffi: {} ({})", board.machine, board.target);
        let elf = firmware(board, &work);
        let output = elf
            .as_ref()
            .map_err(Clone::clone)
            .and_then(|elf| run_firmware(board, elf, &work));
        outcomes.push(Outcome {
            name: format!("{}: C test firmware under QEMU", board.machine),
            result: output.clone().and_then(|out| program_passed(&out)),
        });
        outcomes.push(Outcome {
            name: format!("{}: C lines = Rust API lines", board.machine),
            result: output
                .as_ref()
                .map_err(Clone::clone)
                .and_then(|out| same_lines(&rust, out)),
        });
        outcomes.push(Outcome {
            name: format!("{}: output = the host's, byte for byte", board.machine),
            result: match (&output, &host_text) {
                (Ok(out), Some(host)) if out == host => {
                    Ok(format!("{} lines", out.lines().count()))
                }
                (Ok(_), Some(_)) => Err("the QEMU output differs from the host's".into()),
                _ => Err("no output to compare".into()),
            },
        });
        outcomes.push(Outcome {
            name: format!("{}: no panic handler linked", board.machine),
            result: elf.and_then(|elf| no_panic_handler(&elf)),
        });
    }

    let (mut passed, mut failed) = (0, 0);
    println!();
    for o in &outcomes {
        match &o.result {
            Ok(detail) => {
                passed += 1;
                println!("  ok    {} — {detail}", o.name);
            }
            Err(why) => {
                failed += 1;
                println!(
                    "  FAIL  {}\n        {}",
                    o.name,
                    why.replace('\n', "\n        ")
                );
            }
        }
    }
    println!("ffi: {passed} passed, {failed} failed");
    if failed == 0 {
        Ok(())
    } else {
        Err(format!("{failed} check(s) of the C interface failed"))
    }
}

/// The header cbindgen generates from `shield-ffi/src/lib.rs`.
pub fn generate_header() -> Result<String, String> {
    let dir = ffi_dir();
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml"))
        .map_err(|e| format!("shield-ffi/cbindgen.toml: {e}"))?;
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .map_err(|e| format!("cbindgen: {e}"))?;
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).map_err(|e| format!("cbindgen wrote non-UTF-8: {e}"))
}

/// Compares (or with `bless`, rewrites) the checked-in header.
fn check_header(bless: bool) -> Result<String, String> {
    let generated = generate_header()?;
    let path = ffi_dir().join("include/shield.h");
    let current = std::fs::read_to_string(&path).unwrap_or_default();
    if current == generated {
        return Ok(format!("{} lines, unchanged", generated.lines().count()));
    }
    if bless {
        std::fs::write(&path, &generated).map_err(|e| format!("{}: {e}", path.display()))?;
        return Ok(format!("rewritten ({} lines)", generated.lines().count()));
    }
    let first = current
        .lines()
        .zip(generated.lines())
        .position(|(a, b)| a != b)
        .unwrap_or_else(|| current.lines().count().min(generated.lines().count()));
    Err(format!(
        "shield-ffi/include/shield.h differs from what cbindgen generates from \
         shield-ffi/src/lib.rs (first at line {}); update it with `cargo xtask ffi --bless` \
         and commit it",
        first + 1
    ))
}

/// A C literal of `x`.
fn c_int(x: i32) -> String {
    if x == i32::MIN {
        "(-2147483647 - 1)".into()
    } else {
        x.to_string()
    }
}

/// The generated `shield_scenario.h`: the table and the steps.
fn scenario_header(bytes: &[u8], table: &Table<'_>, steps: &[scenario::Step]) -> String {
    use std::fmt::Write;
    let max_values = steps
        .iter()
        .map(|s| s.values.len())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut h = String::new();
    let _ = writeln!(
        h,
        "/* Generated by `cargo xtask ffi` from shield-ffi/tests/scenario: the table \
         `{SCENARIO_TABLE}` of the qemu stage and {} steps. Do not edit. */",
        steps.len()
    );
    h.push_str("#ifndef SHIELD_SCENARIO_H\n#define SHIELD_SCENARIO_H\n\n#include <stdint.h>\n\n");
    for (name, v) in [
        ("SCENARIO_OP_NONE", scenario::OP_NONE),
        ("SCENARIO_OP_OBSERVE_INDEX", scenario::OP_OBSERVE_INDEX),
        (
            "SCENARIO_OP_OBSERVE_VALUATION",
            scenario::OP_OBSERVE_VALUATION,
        ),
        ("SCENARIO_OP_RESET", scenario::OP_RESET),
        ("SCENARIO_OP_MODE", scenario::OP_MODE),
        ("SCENARIO_NUM_STATES", table.num_states()),
        ("SCENARIO_NUM_ACTIONS", table.num_actions()),
        (
            "SCENARIO_NUM_VARIABLES",
            table.encoder().num_variables() as u32,
        ),
        ("SCENARIO_MAX_VALUES", max_values as u32),
        ("SCENARIO_STEP_COUNT", steps.len() as u32),
    ] {
        let _ = writeln!(h, "#define {name} {v}u");
    }
    h.push_str(
        "\ntypedef struct {\n    uint32_t op;\n    uint32_t arg;\n    uint32_t proposed;\n    \
         uint32_t n;\n    int32_t values[SCENARIO_MAX_VALUES];\n} ScenarioStep;\n\n",
    );
    h.push_str("static const uint8_t SCENARIO_TABLE[] = {");
    for (i, b) in bytes.iter().enumerate() {
        if i % 16 == 0 {
            h.push_str("\n   ");
        }
        let _ = write!(h, " 0x{b:02x},");
    }
    h.push_str("\n};\n\n");
    // The table's first 64 bytes under a signed header (valid CRC)
    // claiming a body of 0xffff_ffe0 bytes: on a 32-bit target the table
    // length 32 + body + 64 wraps to exactly 64; the loader must say
    // `Truncated`, not panic.
    h.push_str(
        "/* The table's first 64 bytes under a signed header (valid CRC) claiming a \
         0xffffffe0-byte body: 64 bytes in all, modulo 2^32. */\n\
         static const uint8_t SCENARIO_HUGE_BODY_TABLE[] = {",
    );
    for (i, b) in huge_body(bytes).iter().enumerate() {
        if i % 16 == 0 {
            h.push_str("\n   ");
        }
        let _ = write!(h, " 0x{b:02x},");
    }
    h.push_str("\n};\n\nstatic const ScenarioStep SCENARIO_STEPS[SCENARIO_STEP_COUNT] = {\n");
    for s in steps {
        let mut values: Vec<String> = s.values.iter().map(|&x| c_int(x)).collect();
        values.resize(max_values, "0".into());
        let _ = writeln!(
            h,
            "    {{{}u, {}u, {}u, {}u, {{{}}}}},",
            s.op,
            s.arg,
            s.proposed,
            s.values.len(),
            values.join(", ")
        );
    }
    h.push_str("};\n\n#endif /* SHIELD_SCENARIO_H */\n");
    h
}

/// The first 64 bytes of `table` with a header that has the signature flag
/// and claims a body of `0xffff_ffe0` bytes (header CRC recomputed): its
/// table length `32 + body + 64` is 64 modulo 2^32.
fn huge_body(table: &[u8]) -> Vec<u8> {
    let mut out = table[..64.min(table.len())].to_vec();
    if let Ok(mut h) = shield_core::Header::parse(table) {
        h.flags |= shield_core::header::flags::SIGNED;
        h.body_len = 0xffff_ffe0;
        out[..shield_core::HEADER_LEN].copy_from_slice(&h.to_bytes());
    }
    out
}

/// Builds and runs the host C test program; its stdout.
fn host(work: &Path) -> Result<String, String> {
    crate::util::run(crate::util::cargo().args(["build", "--release", "-p", "shield-ffi"]))?;
    let lib = crate::bench::target_dir().join("release/libshield_ffi.a");
    let exe = work.join("shield_test_host");
    let c = ffi_dir().join("tests/c");
    let mut cmd = Command::new("gcc");
    cmd.args(C_FLAGS)
        .arg("-I")
        .arg(ffi_dir().join("include"))
        .arg("-I")
        .arg(work)
        .arg(c.join("shield_test.c"))
        .arg(c.join("host_main.c"))
        .arg(&lib)
        .args(HOST_LIBS)
        .arg("-o")
        .arg(&exe);
    toolchain::run(&mut cmd)?;
    println!("$ {}", exe.display());
    let out = Command::new(&exe)
        .output()
        .map_err(|e| format!("could not run {}: {e}", exe.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        return Err(format!(
            "{} exited with {}:\n{}",
            exe.display(),
            out.status,
            failures(&stdout)
        ));
    }
    Ok(stdout)
}

/// The `-mcpu`/float ABI flags of `board`'s target (the hard-float ABI of
/// `thumbv7em-none-eabihf`, the soft one of `thumbv7m-none-eabi`).
fn arm_flags(board: Board) -> &'static [&'static str] {
    match board.target {
        "thumbv7em-none-eabihf" => &[
            "-mcpu=cortex-m4",
            "-mthumb",
            "-mfloat-abi=hard",
            "-mfpu=fpv4-sp-d16",
        ],
        _ => &["-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft"],
    }
}

/// Builds the static library for `board` and links the C test firmware.
fn firmware(board: Board, work: &Path) -> Result<PathBuf, String> {
    let target_dir = crate::bench::target_dir().join("ffi-thumb");
    let mut cmd = toolchain::cargo_build_in(board.target, &repo_root(), &target_dir)?;
    cmd.args(["--release", "-p", "shield-ffi"]);
    toolchain::run(&mut cmd)?;
    let lib = target_dir
        .join(board.target)
        .join("release/libshield_ffi.a");
    let c = ffi_dir().join("tests/c");
    let elf = work.join(format!("shield_test_{}.elf", board.machine));
    let mut cmd = Command::new(toolchain::ARM_CC);
    cmd.args(C_FLAGS)
        .args(arm_flags(board))
        .args([
            "-ffreestanding",
            "-ffunction-sections",
            "-fdata-sections",
            "-nostdlib",
            "-Wl,--gc-sections",
            "-Wl,-z,noexecstack",
        ])
        .arg("-T")
        .arg(c.join("firmware/mps2.ld"))
        .arg("-I")
        .arg(ffi_dir().join("include"))
        .arg("-I")
        .arg(work)
        .arg(c.join("shield_test.c"))
        .arg(c.join("firmware/startup.c"))
        .arg(&lib)
        .arg("-lgcc")
        .arg("-o")
        .arg(&elf);
    toolchain::run(&mut cmd)?;
    Ok(elf)
}

/// Runs the firmware under QEMU; its semihosting output.
fn run_firmware(board: Board, elf: &Path, work: &Path) -> Result<String, String> {
    let cmd = crate::qemu::qemu(board, elf, None, None);
    println!("$ {}", toolchain::describe(&cmd));
    let log = work.join(format!("shield_test_{}.out", board.machine));
    let (code, stdout) = crate::qemu::run_qemu(cmd, &log)?;
    if code != 0 {
        return Err(format!(
            "QEMU exited with status {code}:\n{}",
            failures(&stdout)
        ));
    }
    Ok(stdout)
}

/// The `FAIL:` lines and the summary of a C test program's output (or its
/// last lines).
fn failures(out: &str) -> String {
    let picked: Vec<&str> = out
        .lines()
        .filter(|l| {
            l.starts_with("FAIL") || l.starts_with("shield_test:") || l.starts_with("fault")
        })
        .collect();
    if picked.is_empty() {
        let lines: Vec<&str> = out.lines().collect();
        lines[lines.len().saturating_sub(5)..].join("\n")
    } else {
        picked.join("\n")
    }
}

/// Whether the program's summary says every check passed.
fn program_passed(out: &str) -> Result<String, String> {
    let summary = out
        .lines()
        .find(|l| l.starts_with("shield_test: "))
        .ok_or_else(|| format!("no summary line:\n{}", failures(out)))?;
    let ok = summary.ends_with(" 0 failed") && !out.lines().any(|l| l.starts_with("FAIL"));
    if ok {
        Ok(summary.to_string())
    } else {
        Err(failures(out))
    }
}

/// Compares the `step` lines of a C output with the Rust API's.
fn same_lines(rust: &[String], out: &str) -> Result<String, String> {
    let c: Vec<&str> = out.lines().filter(|l| l.starts_with("step ")).collect();
    for (i, (r, l)) in rust.iter().zip(&c).enumerate() {
        if r != l {
            return Err(format!("step {i} differs:\n  rust: {r}\n  c:    {l}"));
        }
    }
    if c.len() != rust.len() {
        return Err(format!(
            "{} step lines from C, {} from the Rust API",
            c.len(),
            rust.len()
        ));
    }
    Ok(format!("{} step lines identical", c.len()))
}

/// Checks that the linked image has no panic handler: nothing reachable
/// from the interface can panic (`--gc-sections` drops an unreferenced
/// handler).
fn no_panic_handler(elf: &Path) -> Result<String, String> {
    use object::{Object, ObjectSymbol};
    let data = std::fs::read(elf).map_err(|e| format!("{}: {e}", elf.display()))?;
    let file = object::File::parse(&*data).map_err(|e| format!("{}: {e}", elf.display()))?;
    let panics: Vec<String> = file
        .symbols()
        .filter_map(|s| s.name().ok().map(str::to_string))
        .filter(|n| n.contains("rust_begin_unwind") || n.contains("panic"))
        .collect();
    if panics.is_empty() {
        Ok(format!(
            "{} symbols, none a panic path",
            file.symbols().count()
        ))
    } else {
        Err(format!("panic symbols linked: {}", panics.join(", ")))
    }
}
