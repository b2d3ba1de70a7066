//! End-to-end tests of the gateway firmware in QEMU.
//!
//! The two simulated CAN buses are UART0 (the controller bus) and UART2
//! (the vehicle bus) in SLCAN framing, each connected to a Unix socket
//! (`-chardev socket,server=on,wait=on` + `-serial chardev:...`): the host
//! connects to both, writes each trace frame as an SLCAN line on its bus
//! ([`Step::bus`]) and reads the frames the firmware sends on the other
//! bus. The firmware's defmt log goes out on UART1, which QEMU writes to a
//! file (the second `-serial file:...`); the host decodes it with
//! `defmt-decoder` and the ELF's string table.
//!
//! Every frame the firmware emits on either bus (except its own status and
//! health frames, checked separately) is compared bit for bit with what
//! `shield_core::binding::Gateway` — the code `shieldc simulate` runs —
//! emits on the host for the same frames, time stamps and table, sent on
//! the other bus than the one it came from.
//!
//! The order across buses: the gateway's state depends on the order in
//! which it sees frames of both buses, and the firmware polls its two
//! UARTs in turn. So that it sees them in trace order, the host writes a
//! run of frames of one bus, then waits, before the first frame of the
//! other bus, until everything sent so far has come out (the host knows
//! how many frames each bus must carry); a trace whose frame before a bus
//! switch emits nothing is refused (its order could not be enforced).
//!
//! The MAVLink build's links carry raw bytes instead ([`Wire::Raw`]):
//! the same session runner ([`run_session`]) writes them, counts what
//! comes out in bytes, reads the defmt log from UART1's socket and ends
//! the session with the byte counts on UART1's receiver (MAVLink has no
//! close command).
//!
//! The gateway under test is built with a test public key
//! ([`TestKeys`]); its tables are signed, placed in slot images
//! (`shield_core::slot`) and loaded into slot A and/or B. The host mirrors
//! the firmware's boot ([`host_boot`]: load both slots, verify, choose) to
//! know which table, if any, the firmware must run.

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ed25519_compact::{KeyPair, Seed};
use shield_core::binding::{BindingSpec, Event, Frame, Gateway, Layout};
use shield_core::failsafe::{FailSafeRecord, Replacer};
use shield_core::slot::{self, SlotError, SlotId};
use shield_core::{slcan, Security, Table, TableError};

use super::tables::Rng;
use super::{write, Board, FAILSAFE_ADDR, SECURITY_ADDR, SLOT_B_ADDR, TABLE_ADDR, TABLE_LEN};

/// Identifier of the gateway's status frame (`firmware/gateway/src/status.rs`).
pub const STATUS_ID: u32 = 0x6F5;
/// Identifier of the gateway's health frame (`firmware/gateway/src/status.rs`).
pub const HEALTH_ID: u32 = 0x6F6;
/// The controller bus (UART0): the side of the controller whose commands
/// are shielded.
pub const CONTROLLER: u8 = 0;
/// The vehicle bus (UART2): the actuators' and sensors' side.
pub const VEHICLE: u8 = 1;

/// The key pairs of the tests: the two the gateway is built with (the
/// first one for tables without a security section, the rotated one
/// selected by its key id), and another one whose signatures it must
/// reject. Fixed seeds: test keys, reproducible, never used for anything
/// else.
pub struct TestKeys {
    /// The gateway's first key.
    pub trusted: KeyPair,
    /// The gateway's second key (a key rotation in progress).
    pub rotated: KeyPair,
    /// A key the gateway does not know.
    pub other: KeyPair,
}

/// The product id the QEMU gateway is built with (`SHIELD_PRODUCT_ID`).
pub const TEST_PRODUCT_ID: u32 = 4242;

impl TestKeys {
    /// The three test key pairs.
    pub fn new() -> Self {
        TestKeys {
            trusted: KeyPair::from_seed(Seed::new([0x5e; 32])),
            rotated: KeyPair::from_seed(Seed::new([0x3c; 32])),
            other: KeyPair::from_seed(Seed::new([0xa7; 32])),
        }
    }

    /// The public keys the gateway trusts, in its order.
    pub fn gateway_keys(&self) -> [[u8; 32]; 2] {
        [*self.trusted.pk, *self.rotated.pk]
    }

    /// Writes the trusted and the rotated public key as `shieldc keygen`
    /// public key files into `dir` and returns them as the path list
    /// `SHIELD_PUBLIC_KEY` takes when the gateway is built.
    pub fn write_public(&self, dir: &Path) -> Result<std::ffi::OsString, String> {
        let mut files = Vec::new();
        for (name, pair) in [
            ("test-key.pub", &self.trusted),
            ("test-key-rotated.pub", &self.rotated),
        ] {
            let hex: String = pair.pk.iter().map(|b| format!("{b:02x}")).collect();
            let path = dir.join(name);
            std::fs::write(&path, format!("shield-ed25519-public {hex}\n"))
                .map_err(|e| format!("{}: {e}", path.display()))?;
            files.push(path);
        }
        std::env::join_paths(files).map_err(|e| e.to_string())
    }
}

/// The fail-safe record of `table`'s binding (`shieldc fail-safe-record`),
/// signed by `pair`, for the product the gateway is built for.
pub fn failsafe_record(table: &[u8], pair: &KeyPair) -> Result<Vec<u8>, String> {
    let t = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let frames = shield_core::failsafe::frames_for(&t).map_err(|e| e.to_string())?;
    let id = shield_core::security::key_id(&pair.pk);
    shield_core::failsafe::sign(&frames, TEST_PRODUCT_ID, id, |m| {
        let mut out = [0u8; 64];
        out.copy_from_slice(pair.sk.sign(m, None).as_ref());
        out
    })
    .map_err(|e| e.to_string())
}

/// `table` signed with `pair` (what `shieldc compile --sign` writes): a
/// security section, if the table has one, gets the key's id first.
pub fn sign(table: &[u8], pair: &KeyPair) -> Result<Vec<u8>, String> {
    let table = match Table::from_bytes(table)
        .map_err(|e| e.to_string())?
        .security()
    {
        Some(s) => shield_core::writer::with_security(
            table,
            Security {
                key_id: shield_core::security::key_id(&pair.pk),
                ..s
            },
        )
        .map_err(|e| e.to_string())?,
        None => table.to_vec(),
    };
    let payload = shield_core::writer::signing_payload(&table).map_err(|e| e.to_string())?;
    let signature = pair.sk.sign(&payload, None);
    let mut out = payload;
    out.extend_from_slice(signature.as_ref());
    Table::from_bytes_signed(&out, &pair.pk).map_err(|e| format!("signed test table: {e}"))?;
    Ok(out)
}

/// `table` as a release: a security section of `version` for product
/// `product` (0: any), signed with `pair`.
pub fn release(
    table: &[u8],
    version: u32,
    product: u32,
    pair: &KeyPair,
) -> Result<Vec<u8>, String> {
    let security = Security {
        version,
        key_id: 0,
        product_id: product,
    };
    let t = shield_core::writer::with_security(table, security).map_err(|e| e.to_string())?;
    sign(&t, pair)
}

/// The security record region holding one counter record of `floor`.
pub fn record_image(floor: u32) -> Vec<u8> {
    shield_core::security::record::encode(floor).to_vec()
}

/// What the QEMU board presents in a slot region holding `image`: the
/// image, then zeroed memory (QEMU's RAM-backed "flash").
pub fn region(image: &[u8]) -> Vec<u8> {
    let mut r = image.to_vec();
    r.resize(TABLE_LEN.max(image.len()), 0);
    r
}

/// The firmware's boot, on the host: both slots loaded at or above the
/// security version `floor`, checked for `product` and verified with the
/// key of `keys` each table names, the valid one with the higher
/// (security version, sequence) chosen. Returns the chosen table's bytes
/// (None: no usable table), the active slot (0 none, 1 A, 2 B) and its
/// sequence, and the fault code the firmware reports at boot (0 none, 1 no
/// table, 2 corrupt, 3 bad signature, 9 rolled back, 10 wrong product).
pub fn host_boot(
    slots: &[Option<Vec<u8>>; 2],
    keys: &[[u8; 32]],
    floor: u32,
    product: u32,
) -> (Option<Vec<u8>>, u8, u32, u8) {
    let regions: Vec<Vec<u8>> = slots
        .iter()
        .map(|s| region(s.as_deref().unwrap_or(&[])))
        .collect();
    fn load<'a>(
        r: &'a [u8],
        keys: &[[u8; 32]],
        floor: u32,
        product: u32,
    ) -> Result<(slot::SlotHeader, Table<'a>), SlotError> {
        let (h, t) = slot::load_at_least(r, floor)?;
        t.check_product(product)?;
        t.verify_signature_by_id(keys).map_err(SlotError::Table)?;
        Ok((h, t))
    }
    let load = |r| load(r, keys, floor, product);
    let (a, b) = (load(&regions[0]), load(&regions[1]));
    let kind = |r: &Result<_, SlotError>| match r {
        Ok(_) => 0,
        Err(SlotError::Empty) => 1,
        Err(SlotError::Table(
            TableError::Unsigned | TableError::BadSignature | TableError::UnknownKey,
        )) => 3,
        Err(SlotError::Table(TableError::RolledBack)) => 9,
        Err(SlotError::Table(TableError::WrongProduct)) => 10,
        Err(_) => 2,
    };
    let (ka, kb) = (kind(&a), kind(&b));
    // Keep only the chosen slot and header (the tables borrow `regions`).
    let chosen = slot::choose(a, b).map(|(id, h, _)| (id, h));
    match chosen {
        Some((id, h)) => {
            let start = match id {
                SlotId::A => &regions[0],
                SlotId::B => &regions[1],
            };
            let end = slot::SLOT_HEADER_LEN + h.table_len as usize;
            let table = start[slot::SLOT_HEADER_LEN..end].to_vec();
            let active = if id == SlotId::A { 1 } else { 2 };
            (Some(table), active, h.sequence, 0)
        }
        None => {
            // The firmware's precedence (`boot::select`).
            let fault = [3, 9, 10, 2]
                .into_iter()
                .find(|f| ka == *f || kb == *f)
                .unwrap_or(1);
            (None, 0, 0, fault)
        }
    }
}

/// A decoded status frame (layout in `firmware/gateway/src/status.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status {
    /// 0 safe, 1 violated, 2 out of model, 3 no shield.
    pub verdict: u8,
    /// The fault code.
    pub fault: u8,
    /// Slot A state (0 valid, 1 empty, 2 corrupt, 3 signature rejected).
    pub slot_a: u8,
    /// Slot B state.
    pub slot_b: u8,
    /// Active slot: 0 none, 1 A, 2 B.
    pub active: u8,
    /// Signatures are checked.
    pub signed: bool,
    /// Low 16 bits of the active slot's sequence.
    pub sequence: u16,
    /// Interventions so far.
    pub interventions: u16,
}

/// The status frame in an SLCAN line, if it is one.
pub fn parse_status(line: &str) -> Option<Status> {
    let rest = line.strip_prefix(&format!("t{STATUS_ID:03X}8"))?;
    if rest.len() != 16 {
        return None;
    }
    let b: Vec<u8> = (0..8)
        .map(|i| u8::from_str_radix(&rest[2 * i..2 * i + 2], 16))
        .collect::<Result<_, _>>()
        .ok()?;
    Some(Status {
        verdict: b[0],
        fault: b[1],
        slot_a: b[2] & 0xF,
        slot_b: b[2] >> 4,
        active: b[3] & 3,
        signed: b[3] & 0x80 != 0,
        sequence: u16::from_le_bytes([b[4], b[5]]),
        interventions: u16::from_le_bytes([b[6], b[7]]),
    })
}

/// Whether an SLCAN line is the gateway's own status or health frame.
pub fn is_own_frame(line: &str) -> bool {
    line.starts_with(&format!("t{STATUS_ID:03X}8"))
        || line.starts_with(&format!("t{HEALTH_ID:03X}8"))
}

/// A decoded health frame (layout in `firmware/gateway/src/status.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Health {
    /// Bus-off events of the controller and of the vehicle bus.
    pub bus_off: [u8; 2],
    /// Frames dropped.
    pub dropped: u16,
    /// Displaced frames queued again.
    pub requeued: u16,
}

/// The health frame in an SLCAN line, if it is one.
pub fn parse_health(line: &str) -> Option<Health> {
    let rest = line.strip_prefix(&format!("t{HEALTH_ID:03X}8"))?;
    if rest.len() != 16 {
        return None;
    }
    let b: Vec<u8> = (0..8)
        .map(|i| u8::from_str_radix(&rest[2 * i..2 * i + 2], 16))
        .collect::<Result<_, _>>()
        .ok()?;
    Some(Health {
        bus_off: [b[0], b[1]],
        dropped: u16::from_le_bytes([b[2], b[3]]),
        requeued: u16::from_le_bytes([b[4], b[5]]),
    })
}

/// One frame of a trace, sent after `pause_ms` of silence.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// Time since the previous frame, in milliseconds (host reference time;
    /// the host really waits this long before sending when it is large).
    pub pause_ms: u64,
    /// The frame.
    pub frame: Frame,
    /// The bus it arrives on ([`CONTROLLER`] or [`VEHICLE`]); what the
    /// gateway makes of it goes out on the other one.
    pub bus: u8,
}

/// Pauses at least this long are really waited out, so that the firmware's
/// clock sees them too (shorter gaps are sent back to back, and both sides
/// see all signals fresh).
pub const REAL_PAUSE_MS: u64 = 100;

/// The signal timeout of the test table. Long against the gaps between
/// frames sent back to back (a few ms, more on a loaded machine), so that
/// the firmware's clock and the host's reference agree on freshness.
pub const TEST_TIMEOUT_US: u32 = 1_500_000;
/// The pause that makes the signal stale: twice the timeout.
const STALE_PAUSE_MS: u64 = 3_000;

/// The example table of `shield_core::binding::example` with every signal
/// timeout set to [`TEST_TIMEOUT_US`]: (table, binding section).
pub fn test_table() -> Result<(Vec<u8>, Vec<u8>), String> {
    test_table_with(None)
}

/// The test table whose speed value 1 (20..50 km/h) is no state of the
/// model: its state encoder is the dense map `[0, no row, 2]` (the table's
/// own encoder, which the binding's values feed), so a medium speed makes
/// the shield out of model (the unknown-state fault).
pub fn unknown_state_table() -> Result<Vec<u8>, String> {
    let entries: Vec<u8> = [0u32, shield_core::encoder::no_row(4), 2]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    Ok(test_table_with(Some(&entries))?.0)
}

/// [`test_table`] with its encoder's map replaced by the dense map
/// `entries` (4-byte entries), if given.
fn test_table_with(entries: Option<&[u8]>) -> Result<(Vec<u8>, Vec<u8>), String> {
    let (table, binding) = shield_core::binding::example();
    let mut spec = BindingSpec::from_bytes(&binding).map_err(|e| e.to_string())?;
    for s in spec.signals.iter_mut() {
        s.timeout_us = TEST_TIMEOUT_US;
    }
    let binding = postcard::to_stdvec(&spec).map_err(|e| e.to_string())?;
    let bytes = {
        let parsed = Table::from_bytes(&table).map_err(|e| e.to_string())?;
        let mut body = parsed.body().clone();
        body.binding = Some(&binding);
        if let Some(entries) = entries {
            body.encoder.map = shield_core::EncoderMap::Dense { width: 4, entries };
        }
        let header = parsed.header();
        shield_core::writer::encode(
            &body,
            shield_core::writer::Provenance {
                fingerprint: header.fingerprint,
                compiler_version: header.compiler_version,
            },
        )
        .map_err(|e| e.to_string())?
    };
    Table::from_bytes(&bytes).map_err(|e| format!("re-encoded test table: {e}"))?;
    Ok((bytes, binding))
}

/// A trace step: `frame` on the controller bus after `pause_ms`
/// milliseconds.
fn step(pause_ms: u64, frame: Frame) -> Step {
    Step {
        pause_ms,
        frame,
        bus: CONTROLLER,
    }
}

/// A trace step: `frame` on the vehicle bus after `pause_ms` milliseconds.
fn vstep(pause_ms: u64, frame: Frame) -> Step {
    Step {
        pause_ms,
        frame,
        bus: VEHICLE,
    }
}

/// Builds frames of the example binding (Toyota SPEED and ACC_CONTROL).
struct Frames<'a> {
    spec: BindingSpec<'a>,
}

impl<'a> Frames<'a> {
    /// The frames of the compiled binding section `binding`.
    fn new(binding: &'a [u8]) -> Result<Self, String> {
        let spec = BindingSpec::from_bytes(binding).map_err(|e| e.to_string())?;
        Ok(Frames { spec })
    }

    /// A frame of message `m` with the signal at `layout` set to `raw`,
    /// checksum (if any) applied; `corrupt` flips a data bit afterwards.
    fn message(&self, m: usize, layout: Layout, raw: i64, corrupt: bool) -> Result<Frame, String> {
        let msg = self.spec.messages[m];
        let mut data = [0u8; 8];
        layout.insert(&mut data, raw as u64);
        if let Some(cs) = msg.checksum {
            cs.apply(msg.key, &mut data, msg.len);
        }
        if corrupt {
            data[0] ^= 0x10;
        }
        Frame::new(msg.key, false, &data[..msg.len as usize]).ok_or_else(|| "bad frame".into())
    }

    fn speed(&self, raw: i64, corrupt: bool) -> Result<Frame, String> {
        let sig = self.spec.signals[0];
        self.message(sig.message as usize, sig.layout, raw, corrupt)
    }

    fn command(&self, raw: i64) -> Result<Frame, String> {
        let c = &self.spec.command;
        self.message(c.message as usize, c.layout, raw, false)
    }

    /// A command frame whose checksum does not match.
    fn bad_command(&self, raw: i64) -> Result<Frame, String> {
        let c = &self.spec.command;
        self.message(c.message as usize, c.layout, raw, true)
    }
}

/// The trace of the end-to-end test over the example binding: a command
/// before any observation, a random phase of speeds, commands, unknown
/// frames and frames with a wrong checksum, then a fast speed that leaves
/// the winning region for good, and a pause that makes the speed signal
/// stale.
pub fn example_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    let mut rng = Rng::new(0x6a7e);
    let mut t = vec![step(1, f.command(1000)?)];
    let speeds = [500, 1500, 3000, 4500]; // 5..45 km/h in 0.01 km/h
                                          // Sensor frames arrive on the vehicle bus, commands on the controller
                                          // bus, unknown frames on either (forwarded both ways).
    for _ in 0..60 {
        let s = match rng.below(10) {
            0..=3 => vstep(1, f.speed(speeds[rng.below(4) as usize], false)?),
            4 => vstep(1, f.speed(1500, true)?), // wrong checksum: rejected
            5 => {
                let frame =
                    Frame::new(0x123, false, &rng.next_u64().to_le_bytes()).ok_or("frame")?;
                if rng.below(2) == 0 {
                    step(1, frame)
                } else {
                    vstep(1, frame)
                }
            }
            _ => step(1, f.command(rng.below(4000) as i64 - 2000)?),
        };
        t.push(s);
    }
    t.push(vstep(1, f.speed(6000, false)?)); // 60 km/h: fast
    t.push(step(1, f.command(-200)?)); // violated: fail-safe
    t.push(vstep(1, f.speed(1000, false)?));
    t.push(step(1, f.command(1000)?)); // still violated (bad prefix read)
    t.push(step(STALE_PAUSE_MS, f.command(1000)?)); // stale: out of model
    t.push(vstep(1, f.speed(1000, false)?));
    t.push(step(1, f.command(1000)?)); // out of model (latched)
    Ok(t)
}

/// A short trace without long pauses, for the table fault cases: commands
/// before and after observations at every speed, an unknown frame.
pub fn short_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    let mut t = vec![step(1, f.command(1000)?)];
    for (k, (speed, cmd)) in [(500, 1000), (1500, -200), (3000, 1000), (500, 0)]
        .into_iter()
        .enumerate()
    {
        t.push(vstep(1, f.speed(speed, false)?));
        t.push(step(1, f.command(cmd)?));
        // An unknown frame, in turn from either bus (forwarded both ways).
        let unknown = Frame::new(0x123, false, &[1, 2, 3]).ok_or("frame")?;
        t.push(if k % 2 == 0 {
            step(1, unknown)
        } else {
            vstep(1, unknown)
        });
    }
    Ok(t)
}

/// Slow speed and fresh commands, then a pause that makes the speed signal
/// stale, then commands (the stale-signal fault).
pub fn stale_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    Ok(vec![
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?),              // accel allowed when slow
        step(STALE_PAUSE_MS, f.command(1000)?), // stale: fail-safe
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?), // still out of model (latched)
    ])
}

/// A medium speed (no state of [`unknown_state_table`]) then commands (the
/// unknown-state fault), after a slow phase.
pub fn unknown_state_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    Ok(vec![
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?),
        vstep(1, f.speed(3000, false)?), // valuation 1: not a model state
        step(1, f.command(1000)?),
        step(1, f.command(0)?),
    ])
}

/// A command frame with a wrong checksum between good ones (the
/// unreadable-command fault: the proposal is not an action).
pub fn unreadable_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    Ok(vec![
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?),
        step(1, f.bad_command(1000)?),
        step(1, f.command(1000)?),
    ])
}

/// Slow, then fast (outside the winning region: `G !fast` violated), then
/// slow again (the violation is remembered: still fail-safe).
pub fn violation_trace(binding: &[u8]) -> Result<Vec<Step>, String> {
    let f = Frames::new(binding)?;
    Ok(vec![
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?),
        vstep(1, f.speed(6000, false)?), // 60 km/h
        step(1, f.command(1000)?),
        vstep(1, f.speed(500, false)?),
        step(1, f.command(1000)?),
    ])
}

/// The host gateway's decisions on the command frames of `trace`: for each,
/// (index in the trace, emitted action, verdict is safe).
pub fn host_commands(table: &[u8], trace: &[Step]) -> Result<Vec<(usize, u8, bool)>, String> {
    let table = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let mut gw = Gateway::new(&table).map_err(|e| e.to_string())?;
    let mut now_us = 0u64;
    let mut out = Vec::new();
    for (i, s) in trace.iter().enumerate() {
        now_us += s.pause_ms * 1000;
        if let Event::Command(c) = gw.process(&s.frame, now_us).event {
            out.push((i, c.action, c.verdict == shield_core::Verdict::Safe));
        }
    }
    Ok(out)
}

/// The SLCAN line of a frame (without `\r`).
pub fn line_of(f: &Frame) -> String {
    let mut buf = [0u8; slcan::MAX_LINE];
    let n = slcan::encode(f, &mut buf);
    String::from_utf8_lossy(&buf[..n.saturating_sub(1)]).into_owned()
}

/// What the host's gateway emits for each step of `trace`, as an SLCAN
/// line (None: dropped); it goes out on the other bus than the step's.
/// `table` None: no valid table, so the fail-safe of last resort: the
/// frames the fail-safe record `failsafe` names replaced by its frames, if
/// the record passes the gateway's checks with `keys`; without a valid
/// record nothing is forwarded.
pub fn expected_outputs(
    table: Option<&[u8]>,
    failsafe: Option<&[u8]>,
    keys: &[[u8; 32]],
    trace: &[Step],
) -> Result<Vec<Option<String>>, String> {
    let mut out = Vec::new();
    match table {
        Some(bytes) => {
            let table = Table::from_bytes(bytes).map_err(|e| e.to_string())?;
            let mut gw = Gateway::new(&table).map_err(|e| e.to_string())?;
            let mut now_us = 0u64;
            for s in trace {
                now_us += s.pause_ms * 1000;
                out.push(gw.process(&s.frame, now_us).frame.as_ref().map(line_of));
            }
        }
        None => {
            // The firmware's fail-safe (`firmware/gateway/src/failsafe.rs`):
            // the record checked as the gateway checks it, then
            // `Replacer`; without a valid record nothing is forwarded.
            let record = failsafe.and_then(|bytes| {
                let r = FailSafeRecord::parse(bytes).ok()?;
                r.verify_signature_by_id(keys).ok()?;
                r.check_product(TEST_PRODUCT_ID).ok()?;
                Some(r)
            });
            let mut replacer = record.map(Replacer::new);
            for s in trace {
                let sent = replacer.as_mut().and_then(|r| r.process(&s.frame));
                out.push(sent.as_ref().map(line_of));
            }
        }
    }
    Ok(out)
}

/// The frames each bus must carry for `trace` given the per-step outputs
/// `outputs` (the frames each step makes the gateway send, in order:
/// [`expected_outputs`] has at most one): `[controller bus, vehicle bus]`.
pub fn per_bus(trace: &[Step], outputs: &[Vec<String>]) -> [Vec<String>; 2] {
    let mut buses = [Vec::new(), Vec::new()];
    for (s, o) in trace.iter().zip(outputs) {
        for line in o {
            buses[1 - s.bus as usize].push(line.clone());
        }
    }
    buses
}

/// What one gateway run produced.
pub struct Run {
    /// SLCAN lines the firmware sent (without `\r`): the controller bus's,
    /// then the vehicle bus's.
    pub lines: Vec<String>,
    /// The same per bus: `[controller bus, vehicle bus]`.
    pub buses: [Vec<String>; 2],
    /// The decoded defmt log, one message per entry.
    pub log: Vec<String>,
    /// QEMU's exit status.
    pub status: i32,
}

/// Runs the gateway `elf` on `board` with the slot images `slots` (A, B,
/// the security record region and the fail-safe record region; None:
/// erased) loaded, feeding `trace` over the simulated buses and
/// closing both with `C`. `emits[i]`: how many frames trace step `i` makes
/// the gateway emit (the host's [`expected_outputs`]), which the host
/// uses to keep the order across buses (see the module documentation).
/// `extra_args` go to QEMU as they are (the instruction trace of the
/// gateway's step-count test).
pub fn run(
    board: Board,
    elf: &Path,
    slots: [Option<&Path>; 4],
    (trace, emits): (&[Step], &[usize]),
    dir: &Path,
    stem: &str,
    extra_args: &[std::ffi::OsString],
) -> Result<Run, String> {
    run_inner(
        board,
        elf,
        slots,
        (trace, Some(emits)),
        (dir, stem),
        (extra_args, None),
        REAL_PAUSE_MS,
    )
}

/// [`run`] with QEMU's log (`-d log_items`, with `-D` and `-dfilter` in
/// `extra_args`) switched on through the monitor only once the gateway
/// has booted (its boot status frame came out) and before the first trace
/// frame is sent: the boot's signature check, which on the Cortex-M3 runs
/// millions of instructions through the `memcpy`/`memset` helpers the
/// frame path uses too, stays out of the log.
pub fn run_logged_after_boot(
    board: Board,
    elf: &Path,
    slots: [Option<&Path>; 4],
    (trace, emits): (&[Step], &[usize]),
    (dir, stem): (&Path, &str),
    extra_args: &[std::ffi::OsString],
    log_items: &str,
) -> Result<Run, String> {
    run_inner(
        board,
        elf,
        slots,
        (trace, Some(emits)),
        (dir, stem),
        (extra_args, Some(log_items)),
        REAL_PAUSE_MS,
    )
}

/// [`run`], really waiting out every pause of at least `real_pause_ms`
/// (`cargo xtask demo` replays a recorded trace at its own pace, 1 ms
/// gaps back to back and the ~100 ms gaps between sensor cycles waited,
/// so that the firmware's clock sees a radar dropout go stale as the
/// trace's time stamps do). `(dir, stem)` name the run's files. The run
/// may take 60 s plus the waited pauses. The trace must be on one bus
/// (no order across buses to keep).
pub fn run_paced(
    board: Board,
    elf: &Path,
    slots: [Option<&Path>; 4],
    trace: &[Step],
    (dir, stem): (&Path, &str),
    extra_args: &[std::ffi::OsString],
    real_pause_ms: u64,
) -> Result<Run, String> {
    if trace.windows(2).any(|w| w[0].bus != w[1].bus) {
        return Err("run_paced: the trace uses both buses; use `run`".into());
    }
    run_inner(
        board,
        elf,
        slots,
        (trace, None),
        (dir, stem),
        (extra_args, None),
        real_pause_ms,
    )
}

/// How long the host waits for the firmware to emit what it sent before a
/// bus switch.
const SYNC_TIMEOUT: Duration = Duration::from_secs(20);

/// How the two simulated links carry bytes, which decides how the host
/// counts what came out, how it knows the gateway booted and how it ends
/// the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// CAN frames as SLCAN lines (the CAN and DroneCAN builds): counted in
    /// lines that are not the gateway's status or health frames; booted
    /// once the boot status frame came out; ended by SLCAN's close `C\r`
    /// on both buses. UART1 (the defmt log) is written to a file.
    Slcan,
    /// Raw bytes (the MAVLink build): counted in bytes; booted once the
    /// defmt log says `stack high-water at boot`; ended by the session-end
    /// command on UART1's receiver (`firmware/boards/src/mps2/session.rs`:
    /// the byte counts written to each link, two little-endian `u32`s), so
    /// UART1 is a socket whose output the host reads as the defmt log.
    Raw,
}

/// A run of bytes written on one bus: first wait until each bus carried
/// `wait_for` units (lines or bytes, see [`Wire`]; None: do not wait),
/// then `pause_ms`.
pub struct Batch {
    /// The pause to wait out before the bytes.
    pub pause_ms: u64,
    /// What each bus must have carried first.
    pub wait_for: Option<[usize; 2]>,
    /// The bus ([`CONTROLLER`] or [`VEHICLE`]).
    pub bus: usize,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// One trace item for [`plan`]: its pause, bus, wire bytes, and what it
/// makes the gateway emit on the other bus (units of the [`Wire`]).
pub struct Item<'a> {
    /// Time since the previous item (ms).
    pub pause_ms: u64,
    /// The bus it is written on.
    pub bus: u8,
    /// Its bytes on the wire.
    pub bytes: &'a [u8],
}

/// The writer's plan for `items`: runs of bytes per bus, a new run at
/// every bus switch and before every pause of at least `real_pause_ms`
/// (which is waited out). With `emits` (per item, what it makes the
/// gateway emit), each run first waits until everything before it came
/// out, and the final wait is returned; an item right before a bus switch
/// that emits nothing is refused (the order across buses could not be
/// enforced).
pub fn plan(
    items: &[Item<'_>],
    emits: Option<&[usize]>,
    real_pause_ms: u64,
) -> Result<(Vec<Batch>, Option<[usize; 2]>), String> {
    if let Some(e) = emits {
        if e.len() != items.len() {
            return Err("emits and trace differ in length".into());
        }
        for i in 1..items.len() {
            if items[i].bus != items[i - 1].bus && e[i - 1] == 0 {
                return Err(format!(
                    "trace step {} emits nothing right before a switch of buses: the order \
                     across buses could not be enforced",
                    i - 1
                ));
            }
        }
    }
    let mut batches: Vec<Batch> = Vec::new();
    let mut carried = [0usize; 2];
    for (i, s) in items.iter().enumerate() {
        let switch = i > 0 && items[i - 1].bus != s.bus;
        let pause = s.pause_ms >= real_pause_ms;
        if i == 0 || switch || pause {
            batches.push(Batch {
                pause_ms: if pause { s.pause_ms } else { 0 },
                wait_for: emits.map(|_| carried),
                bus: s.bus as usize,
                bytes: Vec::new(),
            });
        }
        if let Some(b) = batches.last_mut() {
            b.bytes.extend_from_slice(s.bytes);
        }
        if let Some(e) = emits {
            carried[1 - s.bus as usize] += e[i];
        }
    }
    Ok((batches, emits.map(|_| carried)))
}

/// Bytes read from one bus, and how many units ([`Wire`]) of them are not
/// the gateway's own.
struct Received {
    wire: Wire,
    bytes: Vec<u8>,
    /// Complete lines that are not status or health frames (SLCAN), or
    /// bytes (raw).
    forwarded: usize,
    /// Length of the complete lines counted so far.
    scanned: usize,
}

impl Received {
    fn new(wire: Wire) -> Received {
        Received {
            wire,
            bytes: Vec::new(),
            forwarded: 0,
            scanned: 0,
        }
    }

    fn push(&mut self, chunk: &[u8]) {
        self.bytes.extend_from_slice(chunk);
        if self.wire == Wire::Raw {
            self.forwarded = self.bytes.len();
            return;
        }
        while let Some(end) = self.bytes[self.scanned..].iter().position(|&b| b == b'\r') {
            let line = String::from_utf8_lossy(&self.bytes[self.scanned..self.scanned + end])
                .trim()
                .to_string();
            if !line.is_empty() && !is_own_frame(&line) {
                self.forwarded += 1;
            }
            self.scanned += end + 1;
        }
    }
}

/// One QEMU session of the gateway: what to run and what to write.
pub struct Session<'a> {
    /// The board.
    pub board: Board,
    /// The gateway image.
    pub elf: &'a Path,
    /// Slot A, slot B, the security record and the fail-safe record
    /// region (None: erased).
    pub slots: [Option<&'a Path>; 4],
    /// The run's directory and file stem.
    pub files: (&'a Path, &'a str),
    /// Further QEMU arguments.
    pub extra_args: &'a [std::ffi::OsString],
    /// QEMU log items switched on through the monitor once the gateway
    /// booted (see [`run_logged_after_boot`]).
    pub log_after_boot: Option<&'a str>,
    /// How the links carry bytes.
    pub wire: Wire,
    /// What to write ([`plan`]).
    pub batches: Vec<Batch>,
    /// What each bus must carry before the session is ended (None: end
    /// right after the last batch).
    pub final_wait: Option<[usize; 2]>,
}

/// What a [`Session`] produced: the bytes each bus carried, the decoded
/// defmt log and QEMU's exit status.
pub struct SessionRun {
    /// Bytes sent by the firmware, `[controller bus, vehicle bus]`.
    pub bytes: [Vec<u8>; 2],
    /// The decoded defmt log, one message per entry.
    pub log: Vec<String>,
    /// QEMU's exit status.
    pub status: i32,
}

/// The run behind [`run`] and [`run_paced`]; `emits` None: no
/// synchronisation at bus switches (single-bus traces).
fn run_inner(
    board: Board,
    elf: &Path,
    slots: [Option<&Path>; 4],
    (trace, emits): (&[Step], Option<&[usize]>),
    (dir, stem): (&Path, &str),
    (extra_args, log_after_boot): (&[std::ffi::OsString], Option<&str>),
    real_pause_ms: u64,
) -> Result<Run, String> {
    let lines: Vec<Vec<u8>> = trace
        .iter()
        .map(|s| {
            let mut buf = [0u8; slcan::MAX_LINE];
            let n = slcan::encode(&s.frame, &mut buf);
            buf[..n].to_vec()
        })
        .collect();
    let items: Vec<Item<'_>> = trace
        .iter()
        .zip(&lines)
        .map(|(s, l)| Item {
            pause_ms: s.pause_ms,
            bus: s.bus,
            bytes: l,
        })
        .collect();
    let (batches, final_wait) = plan(&items, emits, real_pause_ms)?;
    let run = run_session(Session {
        board,
        elf,
        slots,
        files: (dir, stem),
        extra_args,
        log_after_boot,
        wire: Wire::Slcan,
        batches,
        final_wait,
    })?;
    let buses: [Vec<String>; 2] = run.bytes.map(|bytes| {
        String::from_utf8_lossy(&bytes)
            .split(['\r', '\n'])
            .filter(|l| !l.is_empty())
            .map(str::to_string)
            .collect()
    });
    Ok(Run {
        lines: buses.concat(),
        buses,
        log: run.log,
        status: run.status,
    })
}

/// Runs one gateway session under QEMU: connects to the links' sockets,
/// writes the batches (keeping the order across buses by waiting for
/// what each must have carried), ends the session as its [`Wire`] does
/// and collects what came out.
pub fn run_session(session: Session<'_>) -> Result<SessionRun, String> {
    use std::sync::{Arc, Mutex};
    let Session {
        board,
        elf,
        slots,
        files: (dir, stem),
        extra_args,
        log_after_boot,
        wire,
        batches,
        final_wait,
    } = session;
    // The pauses really waited out (each opens its batch) extend the time limit.
    let waited_ms: u64 = batches.iter().map(|b| b.pause_ms).sum();
    let raw = wire == Wire::Raw;
    let elf_bytes = super::elf::read(elf)?;
    let defmt_path = dir.join(format!("{stem}.defmt.bin"));
    let _ = std::fs::remove_file(&defmt_path);
    // In the temporary directory: a Unix socket path must stay under 108
    // bytes, which a deep checkout's target directory may not. The raw
    // wire adds UART1's socket (the defmt log and the session-end command).
    let names: &[&str] = if raw {
        &["ctl", "veh", "log"]
    } else {
        &["ctl", "veh"]
    };
    let sockets: Vec<std::path::PathBuf> = names
        .iter()
        .map(|bus| {
            std::env::temp_dir().join(format!(
                "shield-{}-{}-{stem}.{bus}.sock",
                std::process::id(),
                board.machine
            ))
        })
        .collect();
    for s in &sockets {
        let _ = std::fs::remove_file(s);
    }
    let mut cmd = Command::new("qemu-system-arm");
    cmd.args(["-machine", board.machine, "-cpu", board.cpu])
        .args(["-display", "none", "-monitor", "none"]);
    for (i, s) in sockets.iter().enumerate() {
        cmd.arg("-chardev").arg(format!(
            "socket,id=can{i},path={},server=on,wait=on",
            s.display()
        ));
    }
    // UART0: controller bus, UART1: defmt log, UART2: vehicle bus.
    cmd.args(["-serial", "chardev:can0"]);
    if raw {
        cmd.args(["-serial", "chardev:can2"]);
    } else {
        cmd.arg("-serial")
            .arg(format!("file:{}", defmt_path.display()));
    }
    cmd.args(["-serial", "chardev:can1"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(elf);
    for (file, addr) in slots
        .iter()
        .zip([TABLE_ADDR, SLOT_B_ADDR, SECURITY_ADDR, FAILSAFE_ADDR])
    {
        if let Some(f) = file {
            cmd.arg("-device").arg(format!(
                "loader,file={},addr={addr:#x},force-raw=on",
                f.display()
            ));
        }
    }
    cmd.args(extra_args);
    let monitor = std::env::temp_dir().join(format!(
        "shield-{}-{}-{stem}.mon.sock",
        std::process::id(),
        board.machine
    ));
    let _ = std::fs::remove_file(&monitor);
    if log_after_boot.is_some() {
        cmd.arg("-chardev")
            .arg(format!(
                "socket,id=mon,path={},server=on,wait=off",
                monitor.display()
            ))
            .args(["-mon", "chardev=mon,mode=readline"]);
    }
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("could not start qemu-system-arm: {e}"))?;
    let mut stdout = child.stdout.take().ok_or("no stdout")?;
    // QEMU creates each socket, then waits for its connection before it
    // creates the next one and starts the guest.
    let connect_by = Instant::now() + Duration::from_secs(20);
    let mut streams = Vec::new();
    for s in &sockets {
        let stream = loop {
            match UnixStream::connect(s) {
                Ok(st) => break st,
                Err(_) if Instant::now() < connect_by => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                Err(e) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(format!("cannot connect to QEMU's socket: {e}"));
                }
            }
        };
        streams.push(stream);
    }
    // Index 2 (raw wire): UART1's output, the defmt log.
    let received: Vec<Arc<Mutex<Received>>> = (0..streams.len())
        .map(|_| Arc::new(Mutex::new(Received::new(Wire::Raw))))
        .collect();
    for r in received.iter().take(2) {
        if let Ok(mut r) = r.lock() {
            r.wire = wire;
        }
    }
    let mut writers = Vec::new();
    let mut readers = Vec::new();
    for (i, st) in streams.into_iter().enumerate() {
        writers.push(st.try_clone().map_err(|e| e.to_string())?);
        let sink = Arc::clone(&received[i]);
        let mut st = st;
        readers.push(std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            loop {
                match st.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => {
                        if let Ok(mut r) = sink.lock() {
                            r.push(&buf[..n]);
                        }
                    }
                }
            }
        }));
    }
    let written: [u32; 2] = [0, 1].map(|bus| {
        batches
            .iter()
            .filter(|b| b.bus == bus)
            .map(|b| b.bytes.len() as u32)
            .sum()
    });
    let counts = received.clone();
    let log_command = log_after_boot.map(|items| (monitor.clone(), format!("log {items}\n")));
    let boot_elf = elf_bytes.clone();
    let writer = std::thread::spawn(move || -> std::io::Result<()> {
        let wait = |target: [usize; 2]| {
            let until = Instant::now() + SYNC_TIMEOUT;
            while Instant::now() < until {
                let done =
                    (0..2).all(|b| counts[b].lock().map_or(true, |r| r.forwarded >= target[b]));
                if done {
                    return;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        };
        // Let the firmware boot and validate its table first.
        std::thread::sleep(Duration::from_millis(200));
        if let Some((path, command)) = &log_command {
            // Booted: the boot status frame is out on the controller bus
            // (SLCAN), or the log says the boot is done (raw).
            let booted = || {
                if raw {
                    counts[2].lock().is_ok_and(|r| {
                        decode_defmt(&boot_elf, &r.bytes).is_ok_and(|log| {
                            log.iter().any(|l| l.contains("stack high-water at boot"))
                        })
                    })
                } else {
                    counts[0].lock().is_ok_and(|r| !r.bytes.is_empty())
                }
            };
            let until = Instant::now() + SYNC_TIMEOUT;
            while Instant::now() < until && !booted() {
                std::thread::sleep(Duration::from_millis(5));
            }
            let mut mon = UnixStream::connect(path)?;
            mon.write_all(command.as_bytes())?;
            mon.flush()?;
            // The banner's prompt, then the prompt after the command: it ran.
            mon.set_read_timeout(Some(Duration::from_secs(10)))?;
            let mut seen = Vec::new();
            let mut buf = [0u8; 256];
            while String::from_utf8_lossy(&seen).matches("(qemu)").count() < 2 {
                match mon.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => seen.extend_from_slice(&buf[..n]),
                }
            }
        }
        for b in batches {
            if let Some(target) = b.wait_for {
                wait(target);
            }
            std::thread::sleep(Duration::from_millis(b.pause_ms));
            writers[b.bus].write_all(&b.bytes)?;
            writers[b.bus].flush()?;
        }
        if let Some(target) = final_wait {
            wait(target);
        }
        if raw {
            let mut end = written[0].to_le_bytes().to_vec();
            end.extend_from_slice(&written[1].to_le_bytes());
            writers[2].write_all(&end)?;
            writers[2].flush()?;
        } else {
            for w in writers.iter_mut() {
                w.write_all(b"C\r")?;
                w.flush()?;
            }
        }
        Ok(())
    });
    let log_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = stdout.read_to_end(&mut s);
        s
    });
    let limit = Duration::from_secs(60) + Duration::from_millis(waited_ms);
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(st)) => break st,
            Ok(None) if started.elapsed() > limit => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("the gateway did not finish within {limit:?}"));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => return Err(format!("waiting for QEMU: {e}")),
        }
    };
    let _ = writer.join();
    for r in readers {
        r.join().map_err(|_| "reader thread panicked")?;
    }
    let _ = log_reader.join();
    let take = |i: usize| {
        received[i]
            .lock()
            .map(|r| r.bytes.clone())
            .unwrap_or_default()
    };
    let defmt_bytes = if raw {
        let bytes = take(2);
        write(&defmt_path, &bytes)?;
        bytes
    } else {
        std::fs::read(&defmt_path).map_err(|e| format!("{}: {e}", defmt_path.display()))?
    };
    for s in &sockets {
        let _ = std::fs::remove_file(s);
    }
    let _ = std::fs::remove_file(&monitor);
    let log = decode_defmt(&elf_bytes, &defmt_bytes)?;
    Ok(SessionRun {
        bytes: [take(0), take(1)],
        log,
        status: status.code().unwrap_or(-1),
    })
}

/// Decodes a defmt byte stream with the string table of `elf`.
pub fn decode_defmt(elf: &[u8], bytes: &[u8]) -> Result<Vec<String>, String> {
    let table = defmt_decoder::Table::parse(elf)
        .map_err(|e| format!("defmt table: {e}"))?
        .ok_or("the ELF has no defmt data")?;
    let mut decoder = table.new_stream_decoder();
    decoder.received(bytes);
    let mut out = Vec::new();
    loop {
        match decoder.decode() {
            Ok(frame) => out.push(format!(
                "{} {} {}",
                frame
                    .display_timestamp()
                    .map(|t| t.to_string())
                    .unwrap_or_default(),
                frame.level().map(|l| l.as_str()).unwrap_or("print"),
                frame.display_message()
            )),
            Err(defmt_decoder::DecodeError::UnexpectedEof) => break,
            Err(defmt_decoder::DecodeError::Malformed) => {
                return Err(format!("malformed defmt stream after {} frames", out.len()))
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(pause_ms: u64, bus: u8, bytes: &[u8]) -> Item<'_> {
        Item {
            pause_ms,
            bus,
            bytes,
        }
    }

    #[test]
    fn plan_splits_at_bus_switches_and_long_pauses_and_waits_for_what_came_out() {
        let items = [
            item(0, VEHICLE, b"ab"),
            item(0, VEHICLE, b"c"),
            item(0, CONTROLLER, b"de"),
            item(500, CONTROLLER, b"f"),
            item(0, VEHICLE, b"g"),
        ];
        let (batches, last) = plan(&items, Some(&[2, 1, 2, 1, 1]), 100).unwrap();
        type Shape<'a> = (u64, Option<[usize; 2]>, usize, &'a [u8]);
        let shape: Vec<Shape<'_>> = batches
            .iter()
            .map(|b| (b.pause_ms, b.wait_for, b.bus, b.bytes.as_slice()))
            .collect();
        assert_eq!(
            shape,
            vec![
                (0, Some([0, 0]), 1, &b"abc"[..]),
                (0, Some([3, 0]), 0, &b"de"[..]),
                (500, Some([3, 2]), 0, &b"f"[..]),
                (0, Some([3, 3]), 1, &b"g"[..]),
            ]
        );
        assert_eq!(last, Some([4, 3]));
        // Without emits: no waits.
        let (batches, last) = plan(&items, None, 100).unwrap();
        assert!(batches.iter().all(|b| b.wait_for.is_none()) && last.is_none());
    }

    #[test]
    fn plan_refuses_a_silent_item_before_a_bus_switch() {
        let items = [item(0, CONTROLLER, b"a"), item(0, VEHICLE, b"b")];
        assert!(plan(&items, Some(&[0, 1]), 100).is_err());
        assert!(plan(&items, Some(&[1, 0]), 100).is_ok());
        assert!(plan(&items, Some(&[1]), 100).is_err());
    }
}
