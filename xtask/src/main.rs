//! `cargo xtask`: the project's task runner.
//!
//! `cargo xtask ci` is the one test command; the other tasks are its
//! stages, runnable alone.

use std::process::ExitCode;

mod bench;
mod ci;
mod cross;
mod demo;
mod ffi;
mod fuzz;
mod python;
mod qemu;
mod readme;
mod tablesize;
mod toolchain;
mod util;

const USAGE: &str = "usage: cargo xtask <task>

tasks:
  ci      everything: setup, fmt, clippy, host tests, cross-checks, QEMU tests, C interface
  setup   install missing system packages and Python oracles
  cross   build shield-core for thumbv6m/7m/7em/8m
  qemu    on-target tests under QEMU (Cortex-M4F and M3)
  ffi     the C interface (shield-ffi): header check, C test program on the host
          and as firmware under QEMU (M4F, M3); ffi --bless rewrites shield.h
  python  build the Python wheel into target/python-venv and run its pytest suite
  fuzz    run the libFuzzer targets: fuzz [--seconds N] [TARGET...];
          fuzz --write-seeds rewrites the generated table loader seeds
  bench   run the criterion benchmarks and write docs/benchmarks.md: bench [BENCH...];
          bench learn runs the drone learning experiment (docs/benchmarks/learning.md)
  bench-page  rewrite docs/benchmarks.md from the last results, without running
  demo    compile the bundled example shield and run it over its CAN trace
          (on the host, then the gateway firmware under QEMU when present)
  readme  run every command of README.md and examples/*/README.md as written";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().map(String::as_str).unwrap_or("help");
    let result = match task {
        "ci" => ci::run_all(),
        "setup" => ci::setup(),
        "cross" => cross::run(),
        "qemu" => qemu::run(),
        "ffi" => ffi::run_cli(&args[1..]),
        "python" => python::run_stage(),
        "fuzz" => fuzz::run_cli(&args[1..]),
        "bench" => bench::run_cli(&args[1..]),
        "bench-page" => bench::write_page(),
        "demo" => demo::run_demo(),
        "readme" => readme::run_all(),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask {task}: {e}");
            ExitCode::FAILURE
        }
    }
}
