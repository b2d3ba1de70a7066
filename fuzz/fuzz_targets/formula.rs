//! The LTL front end on arbitrary text: parse, safety check and DFA
//! construction with a small state limit and work budget (so every input
//! is answered in well under a second, even instrumented). Errors are
//! fine; panics, hangs and unbounded memory are not.
#![no_main]

use host_compiler::ltl::{compile_with, CompileOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let opts = CompileOptions {
            max_states: 2_000,
            max_work: 1_000_000,
            ..CompileOptions::default()
        };
        let _ = compile_with(text, &opts);
    }
});
