//! DroneCAN against pydronecan (the `dronecan` package, the reference
//! Python implementation): transfers it splits into frames are reassembled
//! here and their fields read back, and the `esc.RawCommand` transfers
//! this crate encodes and splits are the frames it sends, byte for byte.
//! Without Python or the package the test prints a visible SKIP.

use std::process::Command;

use serde_json::Value;
use shield_core::dronecan::{
    split, CanId, Fields, FieldsMut, Kind, RawCommand, Reassembler, Router,
};

/// The oracle's lines, or `None` (with a SKIP line) when it cannot run.
fn oracle(seed: u64, count: u32) -> Option<Vec<Value>> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/dronecan_pydronecan.py");
    let out = Command::new("python3")
        .args([script, &seed.to_string(), &count.to_string()])
        .output();
    match out {
        Ok(o) if o.status.success() => Some(
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .map(|l| serde_json::from_str(l).expect("the oracle prints JSON"))
                .collect(),
        ),
        Ok(o) => {
            println!(
                "SKIP: pydronecan oracle unavailable (pip install dronecan): {}",
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            );
            None
        }
        Err(e) => {
            println!("SKIP: python3 not found ({e}); the pydronecan differential test is skipped");
            None
        }
    }
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// The frames of an oracle case: identifier and data (tail byte included).
fn frames_of(case: &Value) -> Vec<(u32, Vec<u8>)> {
    case["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["id"].as_u64().unwrap() as u32,
                hex(f["data"].as_str().unwrap()),
            )
        })
        .collect()
}

#[test]
fn transfers_agree_with_pydronecan() {
    let Some(cases) = oracle(20261222, 400) else {
        return;
    };
    assert_eq!(cases.len(), 400);
    let mut multi = 0;
    for case in &cases {
        let signature = case["signature"].as_u64().unwrap();
        let frames = frames_of(case);
        multi += usize::from(frames.len() > 1);
        // The identifier.
        let dtid = case["dtid"].as_u64().unwrap() as u16;
        for (id, _) in &frames {
            let id = CanId(*id);
            assert_eq!(id.kind(), Kind::Message { data_type: dtid });
            assert_eq!(u64::from(id.source()), case["node"].as_u64().unwrap());
            assert_eq!(u64::from(id.priority()), case["prio"].as_u64().unwrap());
            assert_eq!(id, CanId::message(id.priority(), dtid, id.source()));
        }
        // Reassembly (CRC included for multi-frame transfers).
        let mut rx = Reassembler::<256>::new();
        let mut payload = None;
        for (k, (_, data)) in frames.iter().enumerate() {
            let got = rx
                .push(data, k as u64 * 100, signature)
                .expect("a valid frame");
            if k + 1 == frames.len() {
                payload = got.map(<[u8]>::to_vec);
            } else {
                assert!(got.is_none());
            }
        }
        let payload = payload.expect("the last frame completes the transfer");
        let f = Fields(&payload);
        match case["kind"].as_str().unwrap() {
            "esc" => {
                let cmd: Vec<i64> = case["cmd"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_i64().unwrap())
                    .collect();
                // int14[<=20] as the last field: its length is implied.
                assert_eq!(payload.len() * 8 / 14, cmd.len());
                for (k, &c) in cmd.iter().enumerate() {
                    assert_eq!(f.int(14 * k, 14), Some(c));
                }
                let decoded = RawCommand::decode(&payload);
                assert!(decoded
                    .iter()
                    .map(|&c| i64::from(c))
                    .eq(cmd.iter().copied()));
                // Encoded and split here: pydronecan's frames.
                let mut mine = vec![0u8; (cmd.len() * 14).div_ceil(8)];
                let mut w = FieldsMut(&mut mine);
                for (k, &c) in cmd.iter().enumerate() {
                    assert!(w.set_int(14 * k, 14, c));
                }
                let mut typed = [0u8; RawCommand::MAX_PAYLOAD];
                let n = RawCommand::encode(&decoded, &mut typed).unwrap();
                assert_eq!(typed[..n], mine[..]);
                let mut out = Vec::new();
                split(
                    &mine,
                    signature,
                    case["tid"].as_u64().unwrap() as u8,
                    |fr| out.push(fr.to_vec()),
                )
                .unwrap();
                let theirs: Vec<Vec<u8>> = frames.iter().map(|f| f.1.clone()).collect();
                assert_eq!(out, theirs, "{case}");
            }
            "battery" => {
                // uavcan.equipment.power.BatteryInfo: seven float16, then
                // uint11 status_flags, uint7 state_of_health_pct, uint7
                // state_of_charge_pct, uint7 its stdev, uint8 battery_id.
                let voltage = f.float16(16).unwrap();
                let current = f.float16(32).unwrap();
                assert_eq!(f64::from(voltage), case["voltage"].as_f64().unwrap());
                assert_eq!(f64::from(current), case["current"].as_f64().unwrap());
                assert_eq!(f.uint(7 * 16 + 11 + 7, 7), case["soc"].as_u64());
                assert_eq!(f.uint(7 * 16 + 11 + 21, 8), case["battery_id"].as_u64());
            }
            other => panic!("unknown case {other}"),
        }
    }
    assert!(multi > 100, "multi-frame transfers are exercised: {multi}");
}

/// Transfers of several nodes interleaved frame by frame on one bus are
/// each reassembled by the router, and frames of other data types pass by.
#[test]
fn interleaved_transfers_are_routed_to_their_streams() {
    let Some(cases) = oracle(7, 300) else {
        return;
    };
    let mut router = Router::<2, 4, 256>::new();
    router
        .subscribe(1092, cases[1]["signature"].as_u64().unwrap())
        .unwrap();
    let mut checked = 0;
    for group in cases.chunks(3) {
        // Battery transfers only are subscribed; RawCommand frames are
        // other traffic in between.
        let keys: Vec<(u64, u64)> = group
            .iter()
            .map(|c| (c["dtid"].as_u64().unwrap(), c["node"].as_u64().unwrap()))
            .collect();
        if (1..keys.len()).any(|i| keys[..i].contains(&keys[i])) {
            continue;
        }
        let lists: Vec<Vec<(u32, Vec<u8>)>> = group.iter().map(frames_of).collect();
        let longest = lists.iter().map(Vec::len).max().unwrap();
        let mut done = vec![None; group.len()];
        for k in 0..longest {
            for (i, list) in lists.iter().enumerate() {
                let Some((id, data)) = list.get(k) else {
                    continue;
                };
                let r = router.push(CanId(*id), data, k as u64 * 10);
                let battery = group[i]["kind"] == "battery";
                match r {
                    None => assert!(!battery || k + 1 < list.len(), "{}", group[i]),
                    Some(Ok(t)) => {
                        assert!(battery && k + 1 == list.len());
                        assert_eq!(u64::from(t.source), group[i]["node"].as_u64().unwrap());
                        let voltage = Fields(t.payload).float16(16).unwrap();
                        done[i] = Some(f64::from(voltage));
                    }
                    Some(Err(e)) => panic!("{e:?} for {}", group[i]),
                }
            }
        }
        for (i, c) in group.iter().enumerate() {
            if c["kind"] == "battery" {
                assert_eq!(done[i], c["voltage"].as_f64(), "{c}");
                checked += 1;
            } else {
                assert_eq!(done[i], None);
            }
        }
    }
    assert!(checked > 100, "{checked}");
}
