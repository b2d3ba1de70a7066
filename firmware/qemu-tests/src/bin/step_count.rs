//! The instruction-count harness: calls `Shield::observe` and
//! `Shield::filter` for every pair of consecutive abstract states (including
//! one out of range) and every proposal (including one that is not an
//! action), in both modes.
//!
//! `cargo xtask qemu` runs it with QEMU's one-instruction-per-block
//! execution trace, takes the address ranges of the two functions from the
//! ELF symbol table and counts the instructions executed inside them per
//! call. Constant time means every call of a function has the same count.
//! The binary prints how many calls it made so the host can check that the
//! trace saw all of them.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use semihosting::println;
use shield_boards::regions;
use shield_core::{Mode, Shield, Table};

#[entry]
fn main() -> ! {
    let table = match Table::from_prefix(regions::table()) {
        Ok(t) => t,
        Err(e) => {
            println!("load: Err({:?})", e);
            shield_boards::mps2::exit(1)
        }
    };
    let s_max = table.num_states(); // inclusive: one state out of range
    let k_max = table.num_actions(); // inclusive: one proposal not an action
    let mut observes = 0u32;
    let mut filters = 0u32;
    let mut acc = 0u32;
    let mut shield = Shield::new(&table);
    for mode in [Mode::Enforce, Mode::MonitorOnly] {
        for s1 in 0..=s_max {
            for s2 in 0..=s_max {
                shield.reset();
                shield.set_mode(mode);
                shield.observe(black_box(s1));
                shield.observe(black_box(s2));
                observes += 2;
                for p in 0..=k_max {
                    let d = shield.filter(black_box(p));
                    acc = acc.wrapping_add(d.action as u32 + d.intervened as u32);
                    filters += 1;
                }
            }
        }
    }
    black_box(acc);
    println!("calls: observe={} filter={}", observes, filters);
    shield_boards::mps2::exit(0)
}
