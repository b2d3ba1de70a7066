//! The SLCAN decoder on arbitrary bytes, fed one byte at a time as from the
//! UART; every frame it decodes must encode back to a line it decodes to
//! the same frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shield_core::slcan::{encode, parse_line, Decoder, MAX_LINE};

fuzz_target!(|data: &[u8]| {
    let mut decoder = Decoder::new();
    for &b in data {
        if let Some(Ok(frame)) = decoder.push(b) {
            let mut line = [0u8; MAX_LINE];
            let n = encode(&frame, &mut line);
            let again = parse_line(&line[..n].strip_suffix(b"\r").unwrap_or(&line[..n]));
            assert_eq!(again.ok(), Some(frame));
        }
    }
    let _ = parse_line(data);
});
