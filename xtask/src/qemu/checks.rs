//! The table checks on the target: generated tables (valid ones of
//! several shapes and corrupted images) loaded by `shield-check` and
//! stepped through host-computed scripts, and the constant-time count of
//! the step path (`step-count`).

use super::*;
/// One table the tests load.
pub(super) struct Case {
    pub(super) name: String,
    /// The bytes placed at the start of the slot A region.
    pub(super) table: Vec<u8>,
    /// The script for `shield-check` (valid tables only).
    pub(super) script: Option<(Vec<u8>, u32)>,
    /// The line the target must print for the load: the host's own result.
    pub(super) expect_load: String,
    /// Whether the instruction-count test runs on this table.
    pub(super) count_steps: bool,
}

/// The slot contents QEMU presents: the table, then zeroed memory.
pub(super) fn slot(table: &[u8]) -> Vec<u8> {
    let mut s = table.to_vec();
    s.resize(TABLE_LEN.max(table.len()), 0);
    s
}

/// What `shield-check` prints for loading `table` from its slot, computed
/// with the host's loader.
pub(super) fn expected_load(table: &[u8]) -> String {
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
pub(super) fn cases() -> Result<Vec<Case>, String> {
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

/// Runs `shield-check` on one case and compares with the host.
pub(super) fn run_check(board: Board, dir: &Path, case: &Case) -> Result<String, String> {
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

/// Runs `step-count` under the instruction trace and checks that every call
/// of `observe` and of `filter` takes the same number of instructions.
pub(super) fn run_step_count(board: Board, dir: &Path, case: &Case) -> Result<String, String> {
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
