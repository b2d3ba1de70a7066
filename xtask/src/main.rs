//! `cargo xtask`: the project's task runner.
//!
//! `cargo xtask ci` is the one test command; the other tasks are its stages.

use std::process::ExitCode;

mod cross;
mod qemu;
mod toolchain;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().map(String::as_str).unwrap_or("help");
    let result = match task {
        "cross" => cross::run(),
        "qemu" => qemu::run(),
        _ => {
            eprintln!("usage: cargo xtask <ci|cross|qemu>");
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
