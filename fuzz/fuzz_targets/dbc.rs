//! The DBC reader on arbitrary text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(dbc) =
            host_compiler::binding::dbc::Dbc::parse(std::path::Path::new("fuzz.dbc"), text)
        {
            let _ = dbc.num_signals();
        }
    }
});
