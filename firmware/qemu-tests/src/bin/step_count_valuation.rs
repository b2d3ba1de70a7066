//! The instruction-count harness of `Shield::observe_valuation`: replays a
//! host-generated script (`qemu_tests` format) that observes valuations of
//! the table's variables — every reachable one, in-range ones that map to
//! no row, values below and above each range (`i32::MIN`, `i32::MAX`
//! among them) and slices of the wrong length — with `filter` calls in
//! between, and checks every result against the host's (so the
//! valuations without a row give `OutOfModel` on the target too).
//!
//! `cargo xtask qemu` runs it with QEMU's one-instruction-per-block
//! execution trace. A measured call starts at the entry of
//! `observe_valuation` (or `filter`) and lasts until execution is back in
//! [`measure_valuation_calls`], so the count includes everything the call
//! executes: the encoder and the `observe` it ends with. Constant time
//! means every call of a function has the same count. The binary prints
//! how many calls it made so the host can check that the trace saw all of
//! them.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use qemu_tests::{decision_code, observe_code, Op, Script, Valuation};
use semihosting::println;
use shield_boards::regions;
use shield_core::{Shield, Table};

#[entry]
fn main() -> ! {
    let table = match Table::from_prefix(regions::table()) {
        Ok(t) => t,
        Err(e) => {
            println!("load: Err({:?})", e);
            shield_boards::mps2::exit(1)
        }
    };
    let script = match Script::parse(regions::test_script()) {
        Ok(s) => s,
        Err(e) => {
            println!("script: Err({:?})", e);
            shield_boards::mps2::exit(1)
        }
    };
    let counts = measure_valuation_calls(&table, &script);
    println!(
        "calls: observe_valuation={} filter={}",
        counts.observes, counts.filters
    );
    println!("mismatches: {}", counts.mismatches);
    shield_boards::mps2::exit(if counts.mismatches == 0 { 0 } else { 1 })
}

/// What [`measure_valuation_calls`] did.
struct Counts {
    observes: u32,
    filters: u32,
    mismatches: u32,
}

/// Runs the script. Kept out of line: the xtask ends each measured call at
/// the first instruction executed in this function after the call's entry.
#[inline(never)]
fn measure_valuation_calls(table: &Table<'_>, script: &Script<'_>) -> Counts {
    let mut shield = Shield::new(table);
    let mut valuation = Valuation::new();
    let mut c = Counts {
        observes: 0,
        filters: 0,
        mismatches: 0,
    };
    for (i, record) in script.records().enumerate() {
        let Ok(r) = record else {
            println!("mismatch step {}: unknown op code", i);
            c.mismatches += 1;
            continue;
        };
        let got = match r.op {
            Op::Reset => {
                shield.reset();
                continue;
            }
            Op::Value => {
                if valuation.push(r.arg as i32) {
                    continue;
                }
                None
            }
            Op::ObserveValuation => valuation.take(r.arg as usize).map(|values| {
                shield.observe_valuation(black_box(values));
                c.observes += 1;
                observe_code(
                    shield.verdict(),
                    shield.bad_prefix_seen(),
                    shield.dfa_state(),
                )
            }),
            Op::Filter => {
                let d = shield.filter(black_box(r.arg));
                c.filters += 1;
                Some(decision_code(&d))
            }
            // The count scripts use only the operations above.
            _ => None,
        };
        if got != Some(r.expect) {
            c.mismatches += 1;
            println!(
                "mismatch step {}: {:?}({}) got {:?}, host says {:#x}",
                i, r.op, r.arg, got, r.expect
            );
        }
    }
    c
}
