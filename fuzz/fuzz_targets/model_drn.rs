//! The drn model reader on arbitrary text, with a state limit so that a
//! small input cannot describe a huge model.
#![no_main]

use host_compiler::model::{load_str, Format, LoadOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let options = LoadOptions {
            max_states: Some(5_000),
            ..LoadOptions::default()
        };
        let _ = load_str(Format::Drn, "fuzz.drn", text, &options);
    }
});
