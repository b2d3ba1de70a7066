//! `cargo xtask demo`: the main job on a bundled example.
//!
//! 1. Compiles the adaptive-cruise-control shield of `examples/acc` (model,
//!    formula and the CAN binding on the example's own Toyota DBC,
//!    `examples/acc/acc.dbc`), prints what the table holds and checks it
//!    independently of synthesis.
//! 2. Replays the bundled CAN trace with `shieldc simulate`: the gateway
//!    code of the firmware (`shield_core::binding::Gateway`) on the host.
//! 3. When `qemu-system-arm` and an Arm toolchain are present, runs the
//!    gateway firmware itself on the emulated Cortex-M4F (`mps2-an386`):
//!    the table signed and placed in flash slot A, the trace fed over the
//!    emulated CAN bus at its own pace (about 40 s), and checks that every
//!    frame the firmware sends on is bit for bit the frame `shieldc
//!    simulate` wrote. Without QEMU or the toolchain it says so and stops
//!    after step 2.

use std::path::Path;

use shield_core::binding::Frame;
use shield_core::slcan;

use crate::qemu::{self, gateway};
use crate::toolchain;
use crate::util::{cargo, command_exists, repo_root, run};

/// Pauses of at least this long between trace frames are waited out in
/// real time when the trace is fed to the firmware: the ~95 ms between the
/// trace's 100 ms sensor cycles, not the 1 ms between frames of one cycle.
const DEMO_REAL_PAUSE_MS: u64 = 20;

/// Runs the demo.
pub fn run_demo() -> Result<(), String> {
    let root = repo_root();
    let out = root.join("target/demo");
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
    let table = out.join("acc.bin");
    let emitted = out.join("acc-emitted.candump");
    let ex = root.join("examples/acc");
    let trace = ex.join("trace.candump");
    let formula = std::fs::read_to_string(ex.join("formula.ltl")).map_err(|e| e.to_string())?;
    let shieldc = |args: &[&str]| {
        run(cargo()
            .args(["run", "--quiet", "--release", "--bin", "shieldc", "--"])
            .args(args))
    };
    let p = |path: &Path| path.display().to_string();
    println!("demo: compiling the ACC shield (examples/acc/shield.toml)");
    shieldc(&["compile", &p(&ex.join("shield.toml")), "-o", &p(&table)])?;
    shieldc(&["inspect", &p(&table)])?;
    println!("demo: re-verifying the table independently of synthesis");
    shieldc(&[
        "check",
        &p(&table),
        "--model",
        &p(&ex.join("acc.prism")),
        "--formula",
        formula.trim(),
        "--maximal",
        // The table is indexed by row classes; the binding maps to them.
        "--binding",
        &p(&ex.join("binding.toml")),
    ])?;
    println!("demo: replaying examples/acc/trace.candump through the gateway code on the host");
    shieldc(&[
        "simulate",
        &p(&table),
        "--trace",
        &p(&trace),
        "--out",
        &p(&emitted),
    ])?;
    println!("demo: emitted frames written to {}", emitted.display());
    run_on_qemu(&table, &trace, &emitted)
}

/// Step 3: the gateway firmware under QEMU on the same trace, compared
/// with the host's emitted frames. Returns Ok without running when QEMU or
/// the Arm toolchain is missing (and says so).
fn run_on_qemu(table_path: &Path, trace_path: &Path, emitted_path: &Path) -> Result<(), String> {
    let board = qemu::BOARDS[0];
    if !command_exists("qemu-system-arm") {
        println!(
            "demo: qemu-system-arm is not installed, so the gateway firmware is not run under \
             QEMU (Debian: `apt-get install qemu-system-arm`, or `cargo xtask setup`); the host \
             simulation above ran the firmware's gateway code"
        );
        return Ok(());
    }
    let missing = toolchain::missing_for(board.target);
    if !missing.is_empty() {
        println!(
            "demo: the Arm build of the firmware needs {} (or `rustup target add {}`); \
             not running the gateway under QEMU. `cargo xtask setup` installs them; the host \
             simulation above ran the firmware's gateway code",
            missing.join(", "),
            board.target
        );
        return Ok(());
    }
    println!(
        "demo: building the gateway firmware for {} ({}) and running it under QEMU",
        board.machine, board.cpu
    );
    let work = toolchain::firmware_target_dir().join("qemu-work");
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    // The test keys of `cargo xtask qemu` (fixed seeds, never real keys),
    // written to the same files so that both build the same gateway.
    let keys = gateway::TestKeys::new();
    let key_file = keys.write_public(&work)?;
    qemu::build_package(board, "shield-gateway", &key_file)?;
    let elf = toolchain::firmware_binary(board.target, "shield-gateway");

    let table = std::fs::read(table_path).map_err(|e| format!("{}: {e}", table_path.display()))?;
    let signed = gateway::sign(&table, &keys.trusted)?;
    let slot_a = work.join("demo-acc.slota.bin");
    std::fs::write(&slot_a, shield_core::slot::image(1, &signed))
        .map_err(|e| format!("{}: {e}", slot_a.display()))?;
    let steps = read_trace(trace_path)?;
    println!(
        "demo: feeding {} frames to the firmware over the emulated CAN bus at the trace's pace \
         (about {} s)",
        steps.len(),
        steps.iter().map(|s| s.pause_ms).sum::<u64>() / 1000
    );
    let run = gateway::run_paced(
        board,
        &elf,
        [Some(&slot_a), None, None, None],
        &steps,
        (&work, "demo-acc"),
        &[],
        DEMO_REAL_PAUSE_MS,
    )?;
    if run.status != 0 {
        return Err(format!(
            "the gateway exited with {}; log:\n{}",
            run.status,
            run.log.join("\n")
        ));
    }
    let (status, bus): (Vec<&String>, Vec<&String>) = run
        .lines
        .iter()
        .filter(|l| gateway::parse_health(l).is_none())
        .partition(|l| gateway::parse_status(l).is_some());
    let host: Vec<String> = read_trace(emitted_path)?
        .iter()
        .map(|s| slcan_line(&s.frame))
        .collect();
    if let Some(i) = (0..bus.len().max(host.len())).find(|&i| bus.get(i) != host.get(i).as_ref()) {
        return Err(format!(
            "the firmware's frame {i} differs from shieldc simulate's (firmware {} frames, \
             host {}): firmware {:?}, host {:?}; firmware log:\n{}",
            bus.len(),
            host.len(),
            bus.get(i),
            host.get(i),
            run.log.join("\n")
        ));
    }
    let last = status.last().and_then(|l| gateway::parse_status(l));
    println!("demo: the firmware's log (defmt over the second UART):");
    let shown = 12;
    for l in run.log.iter().take(shown) {
        println!("    {l}");
    }
    if run.log.len() > shown {
        println!("    ... ({} more lines)", run.log.len() - shown);
    }
    println!(
        "demo: QEMU gateway ({}, {}): {} frames sent on, bit-identical to shieldc simulate's; \
         {} status frames, the last one: verdict {}, {} interventions",
        board.machine,
        board.cpu,
        bus.len(),
        status.len(),
        last.map_or("none".to_string(), |s| verdict_name(s.verdict).to_string()),
        last.map_or(0, |s| s.interventions)
    );
    Ok(())
}

/// The name of a status frame's verdict code (`firmware/gateway/src/status.rs`).
fn verdict_name(code: u8) -> &'static str {
    match code {
        0 => "safe",
        1 => "violated",
        2 => "out of model",
        _ => "no shield",
    }
}

/// A frame as the SLCAN line the firmware sends (without `\r`).
fn slcan_line(f: &Frame) -> String {
    let mut buf = [0u8; slcan::MAX_LINE];
    let n = slcan::encode(f, &mut buf);
    String::from_utf8_lossy(&buf[..n.saturating_sub(1)]).into_owned()
}

/// A candump log (`(secs.micros) iface ID#DATA`, the format of the bundled
/// trace and of `shieldc simulate --out`) as trace steps: each frame after
/// the time since the previous one, in whole milliseconds.
fn read_trace(path: &Path) -> Result<Vec<gateway::Step>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut steps = Vec::new();
    let mut previous_us: Option<u64> = None;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = || format!("{}:{}: not a candump line: {line}", path.display(), i + 1);
        let (time, rest) = line
            .strip_prefix('(')
            .and_then(|l| l.split_once(')'))
            .ok_or_else(bad)?;
        let (secs, micros) = time.split_once('.').ok_or_else(bad)?;
        let time_us = secs.parse::<u64>().map_err(|_| bad())? * 1_000_000
            + format!("{micros:0<6}")[..6]
                .parse::<u64>()
                .map_err(|_| bad())?;
        let frame_text = rest.split_whitespace().nth(1).ok_or_else(bad)?;
        let (id, data) = frame_text.split_once('#').ok_or_else(bad)?;
        let extended = id.len() == 8;
        let id = u32::from_str_radix(id, 16).map_err(|_| bad())?;
        if data.len() % 2 != 0 || data.starts_with('R') {
            return Err(bad());
        }
        let bytes = (0..data.len() / 2)
            .map(|k| u8::from_str_radix(&data[2 * k..2 * k + 2], 16))
            .collect::<Result<Vec<u8>, _>>()
            .map_err(|_| bad())?;
        let frame = Frame::new(id, extended, &bytes).ok_or_else(bad)?;
        let pause_us = previous_us.map_or(1000, |p| time_us.saturating_sub(p));
        previous_us = Some(time_us);
        steps.push(gateway::Step {
            pause_ms: pause_us / 1000,
            frame,
            bus: gateway::CONTROLLER,
        });
    }
    Ok(steps)
}
