//! Replays a host-generated script against the table in the slot A region
//! and checks every result against the host's (`observe` by abstract state
//! and `observe_valuation` by the values of the model's variables alike).
//!
//! Output (semihosting, one line each): `board: ...`, `load: Ok(...)` or
//! `load: Err(...)` (compared by the host with its own loader's result),
//! one `mismatch ...` line per wrong step, and finally
//! `checked N steps, M mismatches`. Exit status 0 iff nothing mismatched.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use qemu_tests::{decision_code, observe_code, Op, Record, Script, Valuation};
use semihosting::println;
use shield_boards::regions;
use shield_core::{Mode, Shield, Table};

#[entry]
fn main() -> ! {
    println!("board: {}", shield_boards::BOARD);
    let table = match Table::from_prefix(regions::table()) {
        Ok(t) => {
            println!(
                "load: Ok(S={}, Q={}, K={})",
                t.num_states(),
                t.dfa_states(),
                t.num_actions()
            );
            t
        }
        Err(e) => {
            println!("load: Err({:?})", e);
            // A rejected table is the expected outcome of the corrupt-table
            // cases; the host decides whether this error was the right one.
            println!("checked 0 steps, 0 mismatches");
            shield_boards::mps2::exit(0)
        }
    };
    let script = match Script::parse(regions::test_script()) {
        Ok(s) => s,
        Err(e) => {
            println!("script: Err({:?})", e);
            shield_boards::mps2::exit(1)
        }
    };
    let mut shield = Shield::new(&table);
    let mut valuation = Valuation::new();
    let mut mismatches = 0u32;
    for (i, record) in script.records().enumerate() {
        let record = match record {
            Ok(r) => r,
            Err(code) => {
                println!("mismatch step {}: unknown op code {}", i, code);
                mismatches += 1;
                continue;
            }
        };
        match run_step(&mut shield, &mut valuation, &record) {
            Ok(got) if got == record.expect => {}
            Ok(got) => {
                mismatches += 1;
                println!(
                    "mismatch step {}: {:?}({}) got {:#x}, host says {:#x}",
                    i, record.op, record.arg, got, record.expect
                );
            }
            Err(why) => {
                mismatches += 1;
                println!(
                    "mismatch step {}: {:?}({}): {}",
                    i, record.op, record.arg, why
                );
            }
        }
    }
    println!("checked {} steps, {} mismatches", script.len(), mismatches);
    shield_boards::mps2::exit(if mismatches == 0 { 0 } else { 1 })
}

/// Executes one step and returns the value the host recorded for it, or
/// why the step could not be run as the script says.
fn run_step(
    shield: &mut Shield<'_, '_>,
    valuation: &mut Valuation,
    r: &Record,
) -> Result<u32, &'static str> {
    Ok(match r.op {
        Op::Reset => {
            shield.reset();
            r.expect
        }
        Op::Observe => {
            shield.observe(r.arg);
            observe_code(
                shield.verdict(),
                shield.bad_prefix_seen(),
                shield.dfa_state(),
            )
        }
        Op::Filter => decision_code(&shield.filter(r.arg)),
        Op::Allowed => shield.allowed().bits(),
        Op::SetMode => {
            shield.set_mode(if r.arg == 0 {
                Mode::Enforce
            } else {
                Mode::MonitorOnly
            });
            r.expect
        }
        Op::AllowedAtLeast => shield.allowed_at_least(r.arg as u16).bits(),
        Op::Value => {
            if !valuation.push(r.arg as i32) {
                return Err("more values than a valuation can hold");
            }
            r.expect
        }
        Op::ObserveValuation => {
            let values = valuation
                .take(r.arg as usize)
                .ok_or("the number of values pushed differs from the record's")?;
            shield.observe_valuation(values);
            observe_code(
                shield.verdict(),
                shield.bad_prefix_seen(),
                shield.dfa_state(),
            )
        }
    })
}
