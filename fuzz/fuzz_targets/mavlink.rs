//! The MAVLink transport on arbitrary byte streams: a parser that forwards
//! unknown messages and one that rejects (rescans) them must never panic,
//! every frame they deliver must have the length its header says, every
//! field read must stay in range, and every unsigned frame must rewrite
//! (`FrameBuf::from_frame`, `write`) into a frame that parses back with the
//! same header and payload fields; a signed one must refuse the rewrite.
//!
//! Input: `[chunk: 1 byte][stream...]`, the stream fed in chunks of
//! `1 + chunk % 64` bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shield_core::mavlink::{
    Frame, FrameBuf, MessageInfo, Messages, Parser, RxError, TxError, Version, CRC_LEN, HEADER_V1,
    HEADER_V2, MAX_FRAME, SIGNATURE_LEN,
};

/// One message besides the common ones, so that `Messages::with` is reached.
const EXTRA: [MessageInfo; 1] = [MessageInfo {
    id: 300,
    crc_extra: 217,
    base_len: 12,
    len: 12,
}];

fn check(frame: &Frame<'_>, messages: Messages<'_>) {
    let header = match frame.version() {
        Version::V2 => HEADER_V2,
        Version::V1 => HEADER_V1,
    };
    let signature = if frame.is_signed() { SIGNATURE_LEN } else { 0 };
    assert_eq!(
        frame.raw().len(),
        header + frame.payload().len() + CRC_LEN + signature
    );
    let fields = frame.fields();
    for offset in 0..fields.len() + 4 {
        let _ = (
            fields.u8(offset),
            fields.i8(offset),
            fields.u16(offset),
            fields.i16(offset),
        );
        let _ = (fields.u32(offset), fields.i32(offset), fields.f32(offset));
    }
    if frame.is_signed() {
        assert_eq!(FrameBuf::from_frame(frame).err(), Some(TxError::Signed));
        return;
    }
    let Ok(tx) = FrameBuf::from_frame(frame) else {
        assert!(frame.info().is_none());
        return;
    };
    let mut out = [0u8; MAX_FRAME];
    let n = tx.write(&mut out).expect("a frame fits MAX_FRAME");
    let mut again = Parser::new(messages);
    let back = match again.push(&mut &out[..n]) {
        Some(Ok(f)) | Some(Err(RxError::WrongLength(f))) => f,
        other => panic!("a rewritten frame does not parse: {other:?}"),
    };
    assert_eq!(back.version(), frame.version());
    assert_eq!(
        (
            back.message_id(),
            back.sequence(),
            back.system_id(),
            back.component_id()
        ),
        (
            frame.message_id(),
            frame.sequence(),
            frame.system_id(),
            frame.component_id()
        )
    );
    // The same payload, zero-extended (a rewrite may trim zeros that made a
    // payload longer than its message's definition).
    let (a, b) = (frame.fields(), back.fields());
    for offset in 0..a.len().max(b.len()) {
        assert_eq!(a.u8(offset).unwrap_or(0), b.u8(offset).unwrap_or(0));
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let chunk = 1 + usize::from(chunk % 64);
    let messages = Messages::COMMON.with(&EXTRA);
    for strict in [false, true] {
        let mut parser = Parser::new(messages);
        for mut input in stream.chunks(chunk) {
            while let Some(event) = parser.push(&mut input) {
                let reject = match event {
                    Ok(frame) => {
                        check(&frame, messages);
                        false
                    }
                    Err(RxError::WrongLength(frame)) => {
                        check(&frame, messages);
                        strict
                    }
                    Err(RxError::UnknownMessage(frame)) => {
                        assert!(frame.info().is_none());
                        strict
                    }
                    Err(_) => false,
                };
                if reject {
                    parser.reject();
                }
            }
        }
    }
});
