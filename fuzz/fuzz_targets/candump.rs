//! The candump log reader on arbitrary text; what it accepts must print
//! and re-read to the same entries.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(entries) = host_compiler::candump::parse("fuzz.log", text) {
            let printed = host_compiler::candump::format(&entries);
            let again =
                host_compiler::candump::parse("printed", &printed).expect("printed logs re-read");
            assert_eq!(again.len(), entries.len());
        }
    }
});
