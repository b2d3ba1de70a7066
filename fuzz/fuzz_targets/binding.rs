//! The binding TOML reader on arbitrary text (a `dbc = ...` path resolves
//! against a directory that does not exist, so no file is read).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = host_compiler::binding::parse(
            "fuzz.toml",
            text.to_string(),
            std::path::Path::new("/nonexistent-fuzz-dir"),
        );
    }
});
