//! The DroneCAN transport on arbitrary frames: a router with two
//! subscriptions and three streams, and a lone reassembler, must never
//! panic, and every transfer they complete must split back into frames
//! that reassemble to the same payload.
//!
//! Input: records of `[id: 4 bytes LE][len: 1 byte][data: len % 9 bytes]
//! [time step: 1 byte, in milliseconds]`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shield_core::dronecan::{split, CanId, Fields, Reassembler, Router, TailByte};

const SIGS: [(u16, u64); 2] = [(1030, 0x217F_5C87_D7EC_951D), (1092, 0x249C_2654_8A71_1966)];

/// `payload` split with `signature` and `transfer_id` reassembles to itself.
fn round_trip(payload: &[u8], signature: u64, transfer_id: u8) {
    let mut rx = Reassembler::<256>::new();
    let mut got = None;
    split(payload, signature, transfer_id, |f| {
        assert!(f.len() <= 8);
        got = Some(rx.push(f, 0, signature).map(|p| p.map(<[u8]>::to_vec)));
    })
    .expect("a reassembled payload fits a transfer");
    assert_eq!(got, Some(Ok(Some(payload.to_vec()))));
}

fuzz_target!(|data: &[u8]| {
    let mut router = Router::<2, 3, 256>::new();
    for (d, s) in SIGS {
        router.subscribe(d, s).unwrap();
    }
    let mut lone = Reassembler::<64>::new();
    let mut now = 0u64;
    let mut rest = data;
    while rest.len() >= 5 {
        let id = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) & 0x1FFF_FFFF;
        let len = (rest[4] % 9) as usize;
        rest = &rest[5..];
        let Some(frame) = rest.get(..len) else { break };
        rest = &rest[len..];
        now += u64::from(rest.first().copied().unwrap_or(0)) * 1000;
        rest = rest.get(1..).unwrap_or(&[]);
        if let Some(Ok(t)) = router.push(CanId(id), frame, now) {
            let sig = SIGS.iter().find(|(d, _)| *d == t.data_type).unwrap().1;
            let payload = t.payload.to_vec();
            round_trip(&payload, sig, t.transfer_id);
            let f = Fields(&payload);
            for bits in [1u8, 7, 14, 16, 32, 64] {
                let _ = f.uint(payload.len(), bits);
                let _ = f.int(0, bits);
            }
            let _ = f.float16(16);
        }
        if let Ok(Some(p)) = lone.push(frame, now, SIGS[0].1) {
            let p = p.to_vec();
            let tid = frame.last().map_or(0, |&b| TailByte(b).transfer_id());
            round_trip(&p, SIGS[0].1, tid);
        }
    }
});
