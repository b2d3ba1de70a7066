//! The gateway cases on the simulated CAN bus: the end-to-end trace, A/B
//! slot selection, every fault case, rollback and key rotation, each
//! compared frame for frame with the host gateway, and the gateway's own
//! constant-time count.

use super::*;
/// One gateway test.
pub(super) struct GatewayCase {
    pub(super) name: String,
    /// Slot images of slot A and B (None: erased).
    pub(super) slots: [Option<Vec<u8>>; 2],
    /// The security version floor preloaded into the gateway's record
    /// region (None: erased, floor 0).
    pub(super) record: Option<u32>,
    /// The fail-safe record preloaded into the `FAILSAFE` region (None:
    /// erased): what the gateway sends without a valid table.
    pub(super) failsafe: Option<Vec<u8>>,
    pub(super) trace: Vec<gateway::Step>,
    /// The boot status the firmware must report: (verdict, fault, active
    /// slot, sequence).
    pub(super) boot: (u8, u8, u8, u16),
    /// Fault codes some status frame must carry.
    pub(super) faults: Vec<u8>,
    /// Messages the defmt log must contain.
    pub(super) log: Vec<String>,
    /// Trace indices of command frames that must get the table's fail-safe
    /// action (asserted on the host's decisions, which the target's frames
    /// must equal bit for bit).
    pub(super) fail_safe_at: Vec<usize>,
    /// What must happen to particular trace frames (trace index,
    /// expectation), checked on the host's decisions before the run.
    pub(super) expect: Vec<(usize, vehicles::Expect)>,
}

/// Fault codes of the status frame (`firmware/gateway/src/status.rs`).
pub(super) mod fault {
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
pub(super) const NO_SHIELD: u8 = 3;
/// Verdict byte "out of model" (the boot status of a shield that has
/// observed nothing yet).
pub(super) const OUT_OF_MODEL: u8 = 2;

/// The gateway tests: the end-to-end trace, A/B slot selection, every
/// fault case and the rejection of changed or foreign-signed tables.
pub(super) fn gateway_cases(keys: &gateway::TestKeys) -> Result<Vec<GatewayCase>, String> {
    use fault::*;
    let (unsigned, binding) = gateway::test_table()?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let failsafe = Some(gateway::failsafe_record(&unsigned, &keys.trusted)?);
    let foreign = gateway::sign(&unsigned, &keys.other)?;
    let unknown = gateway::sign(&gateway::unknown_state_table()?, &keys.trusted)?;
    let no_binding = gateway::sign(&shield_core::example_table(), &keys.trusted)?;
    let image = |seq, t: &[u8]| Some(shield_core::slot::image(seq, t));
    let short = gateway::short_trace(&binding)?;
    // The short trace on the controller bus alone: a gateway that forwards
    // nothing gives the host no output to keep the order across buses by.
    let one_bus: Vec<gateway::Step> = short
        .iter()
        .map(|s| gateway::Step {
            bus: gateway::CONTROLLER,
            ..*s
        })
        .collect();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut cases = vec![
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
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
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "A/B: slot B newer (sequence 2) → runs slot B".into(),
            slots: [image(1, &table), image(2, &table)],
            trace: short.clone(),
            boot: (OUT_OF_MODEL, NONE, 2, 2),
            faults: vec![NONE],
            log: s(&["running slot B (security version 0, sequence 2)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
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
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "A/B: newer slot A signed with another key → runs slot B".into(),
            slots: [image(7, &foreign), image(6, &table)],
            trace: short.clone(),
            boot: (OUT_OF_MODEL, NONE, 2, 6),
            faults: vec![NONE],
            log: s(&["slot A rejected", "running slot B (security version 0, sequence 6)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: no table → the fail-safe record's commands, forwarding continues".into(),
            slots: [None, None],
            trace: short.clone(),
            boot: (NO_SHIELD, NO_TABLE, 0, 0),
            faults: vec![NO_TABLE],
            log: s(&[
                "slot A: empty",
                "no valid shield table (NoTable)",
                "fail-safe record: 1 frame(s), signature verified",
                "replaced by the fail-safe",
                "channel closed",
            ]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: None,
            name: "fault: no table and no fail-safe record → no frame is forwarded".into(),
            slots: [None, None],
            trace: one_bus.clone(),
            boot: (NO_SHIELD, NO_TABLE, 0, 0),
            faults: vec![NO_TABLE],
            log: s(&[
                "no valid fail-safe record (Missing): no frame is forwarded",
                "frames blocked (no table)",
            ]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: Some(gateway::failsafe_record(&unsigned, &keys.other)?),
            name: "fault: no table, fail-safe record signed with another key → no frame is forwarded"
                .into(),
            slots: [None, None],
            trace: one_bus.clone(),
            boot: (NO_SHIELD, NO_TABLE, 0, 0),
            faults: vec![NO_TABLE],
            log: s(&["no valid fail-safe record (UnknownKey)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: {
                // A payload byte (before the CRC and the signature).
                let mut r = gateway::failsafe_record(&unsigned, &keys.trusted)?;
                let at = r.len() - 64 - 4 - 1;
                r[at] ^= 0x01;
                Some(r)
            },
            name: "fault: no table, damaged fail-safe record → no frame is forwarded".into(),
            slots: [None, None],
            trace: one_bus.clone(),
            boot: (NO_SHIELD, NO_TABLE, 0, 0),
            faults: vec![NO_TABLE],
            log: s(&["no valid fail-safe record (BadCrc)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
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
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: unsigned table → rejected, fail-safe commands".into(),
            slots: [image(1, &unsigned), None],
            trace: short.clone(),
            boot: (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            faults: vec![BAD_SIGNATURE],
            log: s(&["slot A rejected: Table(Unsigned)", "no valid shield table (BadSignature)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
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
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: signed table without a binding section → fail-safe commands".into(),
            slots: [image(1, &no_binding), None],
            trace: short.clone(),
            boot: (NO_SHIELD, BAD_BINDING, 1, 1),
            faults: vec![BAD_BINDING],
            log: s(&["table has no usable binding (Missing)"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: unreadable command frame (wrong checksum) → not an action".into(),
            slots: [image(1, &table), None],
            trace: gateway::unreadable_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, UNREADABLE],
            log: s(&["unreadable command frame"]),
            fail_safe_at: vec![],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: stale signal → the table's fail-safe action".into(),
            slots: [image(1, &table), None],
            trace: gateway::stale_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, STALE],
            log: s(&["stale signal: shield out of model"]),
            fail_safe_at: vec![2, 4],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: unknown state (valuation not in the model) → the table's fail-safe action"
                .into(),
            slots: [image(1, &unknown), None],
            trace: gateway::unknown_state_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, UNKNOWN_STATE],
            log: s(&["unknown state (valuation not in the model)"]),
            fail_safe_at: vec![3, 4],
            expect: vec![],
        },
        GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: "fault: outside the winning region after a violation → the table's fail-safe action"
                .into(),
            slots: [image(1, &table), None],
            trace: gateway::violation_trace(&binding)?,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults: vec![NONE, OUTSIDE],
            log: s(&["outside the winning region"]),
            fail_safe_at: vec![3, 5],
            expect: vec![],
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
            failsafe: failsafe.clone(),
            name: format!("rejected: table byte {p} ({part}) changed"),
            slots: [image(1, &t), None],
            trace: short.clone(),
            boot: (NO_SHIELD, expect, 0, 0),
            faults: vec![expect],
            log: s(&["slot A rejected"]),
            fail_safe_at: vec![],
            expect: vec![],
        });
    }
    for p in [4usize, 8, 12] {
        let mut img = shield_core::slot::image(1, &table);
        img[p] ^= 0x01;
        cases.push(GatewayCase {
            record: None,
            failsafe: failsafe.clone(),
            name: format!("rejected: slot header byte {p} changed"),
            slots: [Some(img), None],
            trace: short.clone(),
            boot: (NO_SHIELD, CORRUPT, 0, 0),
            faults: vec![CORRUPT],
            log: s(&["slot A rejected: BadHeader"]),
            fail_safe_at: vec![],
            expect: vec![],
        });
    }
    Ok(cases)
}

/// The anti-rollback cases of issue 24: a newer table (security version
/// 2) and a genuine, correctly signed older one (version 1) under a higher
/// sequence, up to `u32::MAX`; the floor preloaded into the record region
/// (refusal) or raised by the boot; key rotation by key id; the product id.
pub(super) fn rollback_cases(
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
    let failsafe = Some(gateway::failsafe_record(unsigned, &keys.trusted)?);
    let case = |name: &str, slots, record, boot, log: &[&str]| GatewayCase {
        name: name.into(),
        slots,
        record,
        failsafe: failsafe.clone(),
        trace: short.to_vec(),
        boot,
        faults: vec![boot.1],
        log: s(log),
        fail_safe_at: vec![],
        expect: vec![],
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
pub(super) fn gateway_tests(board: Board, dir: &Path, keys: &gateway::TestKeys) -> Vec<Outcome> {
    let mut out = Vec::new();
    let cases = match gateway_cases(keys).and_then(|mut c| {
        c.extend(vehicles::vehicle_cases(dir, keys)?);
        c.push(drone::can_build_refuses(dir, keys, "dronecan")?);
        c.push(drone::can_build_refuses(dir, keys, "mavlink")?);
        Ok(c)
    }) {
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
        if !selected(&format!("gateway: {}", case.name)) {
            continue;
        }
        let stem = format!("gateway{i}");
        let result = run_gateway_case(board, dir, &elf, &stem, case, keys);
        if let Ok((_, ram)) = &result {
            peak_ram = peak_ram.max(*ram);
        }
        out.push(Outcome {
            name: format!("gateway: {}", case.name),
            result: result.map(|(detail, _)| detail),
        });
    }
    if let Some(first) = cases
        .first()
        .filter(|c| selected(&format!("gateway step-count: {}", c.name)))
    {
        out.push(Outcome {
            name: format!("gateway step-count: {}", first.name),
            result: run_gateway_step_count(board, dir, &elf, first, keys),
        });
    }
    for (name, setup) in [
        (
            "example binding (Toyota SPEED/ACC_CONTROL), end-to-end trace",
            PerFrame::Example,
        ),
        (
            "examples/acc binding, examples/acc/trace.candump",
            PerFrame::Acc,
        ),
    ] {
        let name = format!("gateway per-frame: {name}");
        if selected(&name) {
            out.push(Outcome {
                result: setup.case(dir, keys).and_then(|(table, trace)| {
                    run_gateway_frame_count(board, dir, &elf, &table, &trace, keys)
                }),
                name,
            });
        }
    }
    match vehicles::per_frame_cases(dir, keys) {
        Ok(list) => {
            for (name, table, trace) in list {
                let name = format!("gateway per-frame: {name}");
                if selected(&name) {
                    out.push(Outcome {
                        result: run_gateway_frame_count(board, dir, &elf, &table, &trace, keys),
                        name,
                    });
                }
            }
        }
        Err(e) => out.push(Outcome {
            name: "gateway per-frame: vehicle bindings".into(),
            result: Err(e),
        }),
    }
    if !selected("gateway footprint") {
        return out;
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
pub(super) fn run_gateway_step_count(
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
    let emits: Vec<usize> = gateway::expected_outputs(Some(&table), None, &[], &case.trace)?
        .iter()
        .map(|o| usize::from(o.is_some()))
        .collect();
    let run = gateway::run(
        board,
        elf_path,
        [
            paths[0].as_deref(),
            paths[1].as_deref(),
            paths[2].as_deref(),
            paths[3].as_deref(),
        ],
        (&case.trace, &emits),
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
pub(super) fn case_files(
    dir: &Path,
    stem: &str,
    case: &GatewayCase,
) -> Result<[Option<PathBuf>; 4], String> {
    let mut paths = [None, None, None, None];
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
    if let Some(record) = &case.failsafe {
        let p = dir.join(format!("{stem}.failsafe.bin"));
        write(&p, record)?;
        paths[3] = Some(p);
    }
    Ok(paths)
}

/// [`gateway::host_boot`] for a case, with the gateway's keys, floor and
/// product id.
pub(super) fn host_boot(
    case: &GatewayCase,
    keys: &gateway::TestKeys,
) -> (Option<Vec<u8>>, u8, u32, u8) {
    gateway::host_boot(
        &case.slots,
        &keys.gateway_keys(),
        case.record.unwrap_or(0),
        gateway::TEST_PRODUCT_ID,
    )
}

/// Runs one gateway case; on success the detail line and the RAM peak
/// (static RAM plus the larger stack high-water of boot and service).
pub(super) fn run_gateway_case(
    board: Board,
    dir: &Path,
    elf: &Path,
    stem: &str,
    case: &GatewayCase,
    keys: &gateway::TestKeys,
) -> Result<(String, u64), String> {
    run_case_on(board, dir, (elf, Build::Can), stem, case, keys)
}

/// Which gateway build an ELF is: what transports it serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Build {
    /// The default build: CAN bindings only.
    Can,
    /// Built with the `dronecan` feature: CAN and DroneCAN bindings.
    DroneCan,
}

impl Build {
    /// Whether the build runs a table whose binding has `transport`
    /// (`serves` in `firmware/gateway/src/main.rs`).
    pub(super) fn serves(self, transport: shield_core::binding::Transport) -> bool {
        use shield_core::binding::Transport;
        match transport {
            Transport::Can => true,
            Transport::DroneCan => self == Build::DroneCan,
            _ => false,
        }
    }
}

/// [`run_gateway_case`] on the gateway `elf` of `build`: a table whose
/// transport the build does not serve is refused like a missing binding,
/// and a DroneCAN table's frames are computed by the host's
/// `DroneCanLink` (one frame may make several).
pub(super) fn run_case_on(
    board: Board,
    dir: &Path,
    (elf, build): (&Path, Build),
    stem: &str,
    case: &GatewayCase,
    keys: &gateway::TestKeys,
) -> Result<(String, u64), String> {
    let paths = case_files(dir, stem, case)?;
    let (mut chosen, active, sequence, mut boot_fault) = host_boot(case, keys);
    // A chosen table without a usable binding: the firmware runs the
    // fail-safe of last resort (the fail-safe record).
    let unusable = chosen.as_deref().is_some_and(|t| {
        Table::from_bytes(t).map_or(true, |table| {
            shield_core::binding::Gateway::new(&table)
                .map_or(true, |gw| !build.serves(gw.binding().transport))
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
    let dronecan = chosen.as_deref().is_some_and(|t| {
        Table::from_bytes(t).ok().and_then(|table| {
            shield_core::binding::Gateway::new(&table)
                .ok()
                .map(|gw| gw.binding().transport)
        }) == Some(shield_core::binding::Transport::DroneCan)
    });
    let outputs: Vec<Vec<String>> = match chosen.as_deref() {
        Some(t) if dronecan => {
            if !case.expect.is_empty() || !case.fail_safe_at.is_empty() {
                return Err("DroneCAN cases check their traces when they are built".into());
            }
            drone::host_run(t, &case.trace)?.lines
        }
        _ => {
            let outputs = gateway::expected_outputs(
                chosen.as_deref(),
                case.failsafe.as_deref(),
                &keys.gateway_keys(),
                &case.trace,
            )?;
            vehicles::check_expectations(case, chosen.as_deref(), &outputs)?;
            outputs
                .into_iter()
                .map(|o| o.into_iter().collect())
                .collect()
        }
    };
    let emits: Vec<usize> = outputs.iter().map(Vec::len).collect();
    let expected = gateway::per_bus(&case.trace, &outputs);
    if let Some(t) = chosen.as_deref().filter(|_| !dronecan) {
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
            paths[3].as_deref(),
        ],
        (&case.trace, &emits),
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
    let status: Vec<gateway::Status> = run.buses[0]
        .iter()
        .filter_map(|l| gateway::parse_status(l))
        .collect();
    let health: Vec<gateway::Health> = run.buses[0]
        .iter()
        .filter_map(|l| gateway::parse_health(l))
        .collect();
    if run.buses[1].iter().any(|l| gateway::is_own_frame(l)) {
        return Err("a status or health frame went out on the vehicle bus".into());
    }
    if health.len() != status.len() {
        return Err(format!(
            "{} status frames but {} health frames (one follows each status frame)",
            status.len(),
            health.len()
        ));
    }
    if let Some(h) = health
        .iter()
        .find(|h| h.dropped != 0 || h.bus_off != [0, 0])
    {
        return Err(format!(
            "the health frame reports a loss on a simulated bus: {h:?}"
        ));
    }
    let names = ["controller bus", "vehicle bus"];
    for b in 0..2 {
        let bus: Vec<&String> = run.buses[b]
            .iter()
            .filter(|l| !gateway::is_own_frame(l))
            .collect();
        let want = &expected[b];
        if bus.len() != want.len() || bus.iter().zip(want).any(|(a, b)| *a != b) {
            let first = bus
                .iter()
                .zip(want)
                .position(|(a, b)| *a != b)
                .unwrap_or(bus.len().min(want.len()));
            return Err(format!(
                "frames emitted on the {} differ from the host gateway at frame {first} \
                 (target {} frames, host {}): target {:?}, host {:?}; log:\n{log_text}",
                names[b],
                bus.len(),
                want.len(),
                bus.get(first),
                want.get(first)
            ));
        }
    }
    // The first frame on the bus is the boot status.
    let first = run.buses[0]
        .first()
        .and_then(|l| gateway::parse_status(l))
        .ok_or_else(|| {
            format!(
                "the first frame on the controller bus is not a status frame: {:?}",
                run.buses[0].first()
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
    let (ram, peak) = check_log(case, elf, &run.log)?;
    Ok((
        format!(
            "{} + {} frames (controller → vehicle bus + vehicle → controller bus) bit-identical \
             to the host gateway, {} status frames (last: verdict {}, \
             fault {}, {} interventions); {} defmt messages; RAM in service {ram} B, at boot {peak} B",
            expected[1].len(),
            expected[0].len(),
            status.len(),
            last.verdict,
            last.fault,
            last.interventions,
            run.log.len(),
        ),
        peak,
    ))
}

/// Checks that the defmt `log` of a run of `case` on `elf` has every
/// message the case names (and prints it with `SHIELD_QEMU_VERBOSE`);
/// returns [`ram_from_log`].
pub(super) fn check_log(
    case: &GatewayCase,
    elf: &Path,
    log: &[String],
) -> Result<(u64, u64), String> {
    for w in &case.log {
        if !log.iter().any(|l| l.contains(w.as_str())) {
            return Err(format!("defmt log lacks `{w}`:\n{}", log.join("\n")));
        }
    }
    if std::env::var_os("SHIELD_QEMU_VERBOSE").is_some() {
        println!("  defmt log of `{}`:", case.name);
        for l in log {
            println!("    {l}");
        }
    }
    ram_from_log(elf, log)
}

/// The RAM a gateway run used, from its log's stack high-water marks and
/// the ELF's static RAM: (in service, peak of boot and service), checked
/// against [`GATEWAY_RAM_MAX`].
pub(super) fn ram_from_log(elf: &Path, log: &[String]) -> Result<(u64, u64), String> {
    let stack_of = |what: &str| {
        log.iter()
            .find_map(|l| l.split(what).nth(1))
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse::<u64>().ok())
            .ok_or_else(|| format!("no `{what}` in the log:\n{}", log.join("\n")))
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
    Ok((ram, peak))
}

/// The bindings whose per-frame cost the qemu stage measures.
#[derive(Debug, Clone, Copy)]
enum PerFrame {
    /// The gateway tests' table (`shield_core::binding::example`, signal
    /// timeouts of the tests) on the end-to-end trace (both buses, a stale
    /// signal, a violation).
    Example,
    /// `examples/acc` compiled by the release `shieldc`, on its recorded
    /// trace with every pause cut to 1 ms (40 s of real time would take
    /// minutes under the instruction trace; the example's stale path is
    /// covered by the other case).
    Acc,
}

impl PerFrame {
    /// The signed table and the trace.
    fn case(
        self,
        dir: &Path,
        keys: &gateway::TestKeys,
    ) -> Result<(Vec<u8>, Vec<gateway::Step>), String> {
        match self {
            PerFrame::Example => {
                let (unsigned, binding) = gateway::test_table()?;
                Ok((
                    gateway::sign(&unsigned, &keys.trusted)?,
                    gateway::example_trace(&binding)?,
                ))
            }
            PerFrame::Acc => {
                let root = crate::util::repo_root().join("examples/acc");
                let table =
                    shieldc_compile(&root.join("shield.toml"), &dir.join("per-frame-acc.bin"))?;
                let text = std::fs::read_to_string(root.join("trace.candump"))
                    .map_err(|e| format!("examples/acc/trace.candump: {e}"))?;
                let mut trace = Vec::new();
                for (i, line) in text.lines().enumerate() {
                    let line = line.trim();
                    if line.is_empty() || line.starts_with('#') {
                        continue;
                    }
                    let bad = || format!("examples/acc/trace.candump:{}: {line}", i + 1);
                    let frame_text = line.split_whitespace().nth(2).ok_or_else(bad)?;
                    let (id, data) = frame_text.split_once('#').ok_or_else(bad)?;
                    let bytes = (0..data.len() / 2)
                        .map(|k| u8::from_str_radix(data.get(2 * k..2 * k + 2).unwrap_or("?"), 16))
                        .collect::<Result<Vec<u8>, _>>()
                        .map_err(|_| bad())?;
                    let id = u32::from_str_radix(id, 16).map_err(|_| bad())?;
                    let frame =
                        shield_core::binding::Frame::new(id, id > 0x7FF, &bytes).ok_or_else(bad)?;
                    trace.push(gateway::Step {
                        pause_ms: 1,
                        frame,
                        bus: gateway::CONTROLLER,
                    });
                }
                Ok((gateway::sign(&table, &keys.trusted)?, trace))
            }
        }
    }
}

/// `shieldc compile SHIELD_TOML -o OUT` with the release `shieldc`; the
/// table's bytes, or the command's error output.
pub(super) fn shieldc_compile(shield_toml: &Path, out: &Path) -> Result<Vec<u8>, String> {
    let shieldc = crate::bench::release_shieldc()?;
    let o = Command::new(&shieldc)
        .arg("compile")
        .arg(shield_toml)
        .arg("-o")
        .arg(out)
        .stdout(Stdio::null())
        .output()
        .map_err(|e| format!("could not start {}: {e}", shieldc.display()))?;
    if !o.status.success() {
        return Err(format!(
            "shieldc compile {}: {}",
            shield_toml.display(),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    std::fs::read(out).map_err(|e| format!("{}: {e}", out.display()))
}

/// The most instructions the gateway may execute for one received frame
/// (`decide`: the binding's decoding, the shield's step, the re-encoding
/// and the frame's logs), per board: set at the measured worst frame of the
/// example bindings (M4F: 2 875, a command frame of `examples/acc`) plus
/// about 20 %; the vehicle bindings measured since (M3: 3 221, the
/// Hyundai command after a violation) left 8 % (docs/firmware.md,
/// "Per-frame instruction budget"). Binding format 4 (layouts on payload
/// windows for the MAVLink and DroneCAN transports) raised the CAN frames'
/// worst case by about 8 % (M4F: 3 480, an `examples/acc` command frame
/// whose path depends on the trace's timing, measured once at 3 629 before
/// the layout's integer fast path), so the budget is 4 000: about 15 %
/// over the worst measured frame. The SLCAN or bxCAN port's own work is not
/// included.
pub(super) const PER_FRAME_MAX: [(&str, u64); 2] = [("cortex-m4", 4_000), ("cortex-m3", 4_000)];

/// The per-frame instruction count: runs `trace` through the gateway
/// under QEMU's instruction trace, restricted (`-dfilter`) to the
/// gateway's per-frame function `decide` and every function it can call
/// (its call graph, [`elf::reachable`]), counts each call of `decide`
/// with its callees, and checks the worst one against [`PER_FRAME_MAX`].
fn run_gateway_frame_count(
    board: Board,
    dir: &Path,
    elf_path: &Path,
    table: &[u8],
    trace: &[gateway::Step],
    _keys: &gateway::TestKeys,
) -> Result<String, String> {
    let emits: Vec<usize> = gateway::expected_outputs(Some(table), None, &[], trace)?
        .iter()
        .map(|o| usize::from(o.is_some()))
        .collect();
    count_frames_on(
        (board, dir, elf_path, "gateway-per-frame"),
        "14shield_gateway6decide",
        (table, trace, &emits),
        per_frame_budget(board),
    )
}

/// [`run_gateway_frame_count`] for the function `root` (a mangled-name
/// fragment: `decide`, `decide_dronecan`), which the gateway calls once
/// per received frame of `trace`; `emits`: what each frame makes it send;
/// `budget`: the most instructions a frame may take.
pub(super) fn count_frames_on(
    (board, dir, elf_path, stem): (Board, &Path, &Path, &str),
    root: &str,
    (table, trace, emits): (&[u8], &[gateway::Step], &[usize]),
    budget: u64,
) -> Result<String, String> {
    let slot = dir.join(format!("{stem}.slota.bin"));
    write(&slot, &shield_core::slot::image(1, table))?;
    let (calls, functions) =
        count_root_calls_in((board, dir, elf_path, stem), root, |args, log_items| {
            let run = gateway::run_logged_after_boot(
                board,
                elf_path,
                [Some(&slot), None, None, None],
                (trace, emits),
                (dir, stem),
                args,
                log_items,
            )?;
            Ok((run.status, run.log))
        })?;
    if calls.len() != trace.len() {
        return Err(format!(
            "{} calls of the frame function for {} received frames",
            calls.len(),
            trace.len()
        ));
    }
    let (worst_at, worst) = worst(&calls);
    let median = median(&calls);
    let summary = format!(
        "worst frame {worst} instructions (trace frame {worst_at}, id {:#x}), median {median}, \
         over {} frames; {functions} functions on the frame path; budget {budget}",
        trace[worst_at].frame.id(),
        calls.len(),
    );
    println!("  gateway per-frame path on {}: {summary}", board.cpu);
    if worst > budget {
        return Err(format!("over the per-frame budget: {summary}"));
    }
    Ok(summary)
}

/// [`PER_FRAME_MAX`] of `board`'s core.
pub(super) fn per_frame_budget(board: Board) -> u64 {
    budget_for(board, &PER_FRAME_MAX)
}

/// The entry of `board`'s core in a per-core budget table (0: none).
pub(super) fn budget_for(board: Board, table: &[(&str, u64)]) -> u64 {
    table
        .iter()
        .find(|(cpu, _)| *cpu == board.cpu)
        .map_or(0, |(_, b)| *b)
}

/// The largest of `counts` and its index (the first one; (0, 0) when
/// empty).
pub(super) fn worst(counts: &[u64]) -> (usize, u64) {
    counts.iter().copied().enumerate().fold(
        (0, 0),
        |best, (i, n)| if n > best.1 { (i, n) } else { best },
    )
}

/// The median of `counts` (0 when empty).
pub(super) fn median(counts: &[u64]) -> u64 {
    let mut sorted = counts.to_vec();
    sorted.sort_unstable();
    sorted.get(sorted.len() / 2).copied().unwrap_or(0)
}

/// The instruction count of every call of the gateway function `root`
/// (a mangled-name fragment) with its callees: `run` runs the gateway
/// with the QEMU arguments and log items it is given (logging switched on
/// after the boot: `gateway::run_logged_after_boot` or a raw-wire session)
/// and returns its exit status and defmt log. Returns the calls' counts
/// and the number of functions on the path.
pub(super) fn count_root_calls_in(
    (_board, dir, elf_path, stem): (Board, &Path, &Path, &str),
    root: &str,
    run: impl FnOnce(&[std::ffi::OsString], &str) -> Result<(i32, Vec<String>), String>,
) -> Result<(Vec<u64>, usize), String> {
    let elf_bytes = elf::read(elf_path)?;
    let decide = elf::function(&elf_bytes, root)?;
    let reach = elf::reachable(&elf_bytes, decide)?;
    let log = dir.join(format!("{stem}.trace.log"));
    let _ = std::fs::remove_file(&log);
    let ranges: Vec<String> = reach
        .iter()
        .map(|r| format!("{:#x}+{:#x}", r.start, r.len()))
        .collect();
    // The log is switched on once the gateway has booted (the boot's
    // signature check would fill gigabytes on the M3, whose portable
    // field arithmetic runs through memcpy/memset, which the frame path
    // uses too).
    let args: Vec<std::ffi::OsString> = vec![
        "-singlestep".into(),
        "-dfilter".into(),
        ranges.join(",").into(),
        "-D".into(),
        log.clone().into(),
    ];
    let (status, defmt_log) = run(&args, "exec,nochain")?;
    if status != 0 {
        return Err(format!(
            "the traced gateway exited with {status}; log:\n{}",
            defmt_log.join("\n")
        ));
    }
    let text = std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let _ = std::fs::remove_file(&log);
    let (calls, _outside) = trace::count_root_calls(&text, decide);
    Ok((calls, reach.len()))
}

/// The gateway built with `table-in-ram` (the verified table copied into
/// the board's `TABLE_RAM` region and run from there): built after the
/// other gateway tests, its ELF kept beside the default one
/// (`shield-gateway-table-in-ram`) and the default build restored, then
/// the end-to-end cases (the Toyota example's and each vehicle's) run on
/// it frame for frame against the host like on the default build, the log
/// must say that the table was copied, and the step-count check runs on it.
pub(super) fn table_in_ram_tests(
    board: Board,
    dir: &Path,
    keys: &gateway::TestKeys,
    key_file: &std::ffi::OsStr,
) -> Vec<Outcome> {
    const PREFIX: &str = "gateway (table in RAM): ";
    let mut out = Vec::new();
    let cases = match gateway_cases(keys).and_then(|c| {
        let mut chosen: Vec<GatewayCase> = c.into_iter().take(1).collect();
        chosen.extend(
            vehicles::vehicle_cases(dir, keys)?
                .into_iter()
                .filter(|v| v.name.contains("end-to-end")),
        );
        Ok(chosen)
    }) {
        Ok(c) => c,
        Err(e) => {
            out.push(Outcome {
                name: format!("{PREFIX}test cases"),
                result: Err(e),
            });
            return out;
        }
    };
    if !cases
        .iter()
        .any(|c| selected(&format!("{PREFIX}{}", c.name)))
    {
        return out;
    }
    let built = build_gateway_variant(board, key_file, "table-in-ram");
    let ram_elf = match built {
        Ok(path) => path,
        Err(e) => {
            out.push(Outcome {
                name: format!("{PREFIX}build"),
                result: Err(e),
            });
            return out;
        }
    };
    for (i, case) in cases.into_iter().enumerate() {
        let name = format!("{PREFIX}{}", case.name);
        if !selected(&name) {
            continue;
        }
        let mut case = case;
        case.log.push("table copied into RAM at 0x".into());
        let stem = format!("gateway-ram{i}");
        let result =
            run_gateway_case(board, dir, &ram_elf, &stem, &case, keys).map(|(detail, _)| detail);
        out.push(Outcome { name, result });
        if i == 0 {
            let name = format!("{PREFIX}step-count: {}", case.name);
            if selected(&name) {
                out.push(Outcome {
                    result: run_gateway_step_count(board, dir, &ram_elf, &case, keys),
                    name,
                });
            }
        }
    }
    out
}

/// Builds the gateway with `feature` for `board`, keeps that image as
/// `shield-gateway-FEATURE` beside the default one, and builds the default
/// image again (the other cases run it). Returns the variant's path.
pub(super) fn build_gateway_variant(
    board: Board,
    key_file: &std::ffi::OsStr,
    feature: &str,
) -> Result<PathBuf, String> {
    let elf = toolchain::firmware_binary(board.target, "shield-gateway");
    let variant = elf.with_file_name(format!("shield-gateway-{feature}"));
    build_package_with(board, "shield-gateway", key_file, &[feature])?;
    std::fs::copy(&elf, &variant)
        .map_err(|e| format!("{} → {}: {e}", elf.display(), variant.display()))?;
    build_package(board, "shield-gateway", key_file)?;
    Ok(variant)
}
