//! The UMB model reader on arbitrary bytes (a tar archive, plain or
//! gzip-compressed), with a state limit so that a small input cannot
//! describe a huge model.
#![no_main]

use host_compiler::model::{umb, LoadOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let options = LoadOptions {
        max_states: Some(5_000),
        ..LoadOptions::default()
    };
    let _ = umb::load_bytes("fuzz.umb", data, &options);
});
