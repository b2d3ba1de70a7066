//! The gateway on production vehicles other than the Toyota example
//! (issue 23): bindings over the Hyundai 2015 C-CAN and the VW PQ DBC
//! files of `../shared/data/dbc`, compiled by the release `shieldc` with
//! the ACC model of `examples/acc`, each run on both simulated buses
//! through traces of its own (bad checksums, frozen and replayed alive
//! counters, short and unknown frames) and through every fault case of
//! docs/firmware.md, "Fail-safe semantics". Every case is compared frame
//! for frame with the host gateway like the Toyota cases, and its
//! [`Expect`]ations — what must happen to particular trace frames — are
//! checked on the host's decisions first, so a trace that stops testing
//! what its name says fails instead of passing quietly.
//!
//! The vehicle cases are skipped, visibly, when the DBC files are absent.

use std::path::{Path, PathBuf};

use shield_core::binding::{
    BindingSpec, ChecksumSpec, CounterMode, Event, Frame, Gateway, Layout, Source,
};
use shield_core::Table;

use super::gateway::{self, Step, CONTROLLER, VEHICLE};
use super::gateway_cases::{fault, GatewayCase, NO_SHIELD, OUT_OF_MODEL};
use super::tables::Rng;

/// A vehicle binding the gateway is tested on.
pub(super) struct Vehicle {
    /// Name in the case names.
    pub(super) name: &'static str,
    /// File name in `../shared/data/dbc`.
    dbc: &'static str,
    /// The binding file after its `dbc = ...` line, shared with the host
    /// tests (`host-compiler/tests/data/vehicles`), whose signal timeouts
    /// of 100 ms are raised to the QEMU tests' timeout.
    binding: &'static str,
}

/// Hyundai 2015 C-CAN: SCC11 (lead distance; 4-bit alive counter
/// checked, no checksum), CLU11 (speed, a 4-byte message; counter
/// checked), EMS16 (engine torque; Hyundai nibble checksum and a 2-bit
/// counter checked) and the command SCC12.aReqMax (nibble checksum, the
/// controller's counter kept). The shield restarts once every signal is
/// fresh again (`on_recovery = "reset"`; the VW binding latches).
const HYUNDAI: Vehicle = Vehicle {
    name: "Hyundai 2015 C-CAN",
    dbc: "hyundai_2015_ccan.dbc",
    binding: include_str!(
        "../../../host-compiler/tests/data/vehicles/hyundai_2015_ccan.binding.toml"
    ),
};

/// VW PQ: Bremse_1 (wheel speed; 4-bit BR1_Zaehler checked, no checksum)
/// and the command ACC_System.ACS_Sollbeschl (XOR checksum in byte 0, the
/// controller's COUNTER kept); the distance and the motion flag come from
/// inline signals of identifiers the DBC does not have.
const VW_PQ: Vehicle = Vehicle {
    name: "VW PQ",
    dbc: "vw_pq.dbc",
    binding: include_str!("../../../host-compiler/tests/data/vehicles/vw_pq.binding.toml"),
};

/// The vehicles besides the Toyota example.
pub(super) const VEHICLES: [Vehicle; 2] = [HYUNDAI, VW_PQ];

/// The ACC model's formula, fallback order and fail-safe action
/// (`examples/acc/shield.toml`).
const SHIELD_TOML: &str = r#"formula = "G !collision & G(close -> X brake)"
fallback = ["brake", "coast", "accel"]
fail-safe = "brake"
"#;

/// The pause that makes a signal stale: twice the tests' timeout.
const STALE_PAUSE_MS: u64 = 2 * gateway::TEST_TIMEOUT_US as u64 / 1000;

/// An identifier none of the vehicle bindings knows (forwarded unchanged).
const UNKNOWN_ID: u32 = 0x123;

/// What must happen to one trace frame, checked on the host gateway's
/// decisions (and so, through the frame-for-frame comparison, on the
/// target's).
#[derive(Debug, Clone, Copy)]
pub(super) enum Expect {
    /// An observation frame whose signals are taken.
    Accepted,
    /// An observation frame whose signals are not taken (wrong checksum,
    /// too short, a counter that did not advance by `1..=max_gap`).
    Rejected,
    /// A command frame on which the shield emits `action` with a safe
    /// verdict (`safe`) or not.
    Decision { action: u8, safe: bool },
    /// A command frame on which the verdict is safe (whatever the action).
    Safe,
    /// A command frame that could not be read (the proposal is "not an
    /// action").
    Unreadable,
    /// A command frame on which the shield emits the table's fail-safe
    /// action with a verdict other than safe.
    FailSafe,
    /// [`Expect::FailSafe`] with the verdict `Violated`: outside the
    /// winning region after a bad prefix was read.
    Violated,
    /// Nothing is forwarded.
    Dropped,
    /// Forwarded bit for bit.
    Unchanged,
    /// Without a table: the vehicle's fail-safe frame (what its fail-safe
    /// record holds) in place of the command frame.
    RecordFrame(RecordFrame),
}

/// The properties of the fail-safe frame that replaces a command frame
/// without a table: the command signal carries the fail-safe action's
/// value, the alive counter is the replaced frame's and the checksum is
/// right. Stated from the binding, independently of how the record is
/// built.
#[derive(Debug, Clone, Copy)]
pub(super) struct RecordFrame {
    id: u32,
    len: u8,
    command: Layout,
    raw: u64,
    counter: Option<Layout>,
    checksum: Option<ChecksumSpec>,
}

impl RecordFrame {
    /// Whether `out` is the fail-safe frame in place of `input`.
    fn holds(&self, input: &Frame, out: &Frame) -> Result<(), String> {
        let d = out.padded();
        if out.id() != self.id || out.len() != self.len {
            return Err(format!(
                "frame {:#x} of {} bytes, not {:#x} of {}",
                out.id(),
                out.len(),
                self.id,
                self.len
            ));
        }
        if self.command.extract(d) != self.raw & self.command.mask() {
            return Err(format!(
                "the command signal carries raw {}, not the fail-safe action's {}",
                self.command.extract(d),
                self.raw & self.command.mask()
            ));
        }
        if let Some(c) = self.counter {
            if c.extract(d) != c.extract(input.padded()) {
                return Err("the alive counter is not the replaced frame's".into());
            }
        }
        if let Some(cs) = self.checksum {
            if !cs.verify(self.id, d, self.len) {
                return Err("the checksum is wrong".into());
            }
        }
        Ok(())
    }
}

/// Checks the case's expectations on the host: `chosen` is the table the
/// gateway runs (None: the fail-safe of last resort), `outputs` what the
/// host emits per trace step (`gateway::expected_outputs`).
pub(super) fn check_expectations(
    case: &GatewayCase,
    chosen: Option<&[u8]>,
    outputs: &[Option<String>],
) -> Result<(), String> {
    if case.expect.is_empty() {
        return Ok(());
    }
    let table = chosen
        .map(Table::from_bytes)
        .transpose()
        .map_err(|e| e.to_string())?;
    let mut events = Vec::new();
    if let Some(table) = &table {
        let mut gw = Gateway::new(table).map_err(|e| e.to_string())?;
        let mut now_us = 0u64;
        let verbose = std::env::var_os("SHIELD_QEMU_VERBOSE").is_some();
        for (i, s) in case.trace.iter().enumerate() {
            now_us += s.pause_ms * 1000;
            let event = gw.process(&s.frame, now_us).event;
            if verbose {
                println!("  host, trace frame {i} ({:#x}): {event:?}", s.frame.id());
            }
            events.push(event);
        }
    }
    for &(at, want) in &case.expect {
        let step = case.trace.get(at).ok_or("expectation past the trace")?;
        let out = outputs.get(at).cloned().flatten();
        let event = events.get(at).copied();
        let fail_safe = table.as_ref().map(|t| t.fail_safe());
        let ok = match (want, event) {
            (Expect::Accepted, Some(Event::Observation { accepted, .. })) => accepted,
            (Expect::Rejected, Some(Event::Observation { accepted, .. })) => !accepted,
            (Expect::Decision { action, safe }, Some(Event::Command(c))) => {
                c.action == action && (c.verdict == shield_core::Verdict::Safe) == safe
            }
            (Expect::Safe, Some(Event::Command(c))) => c.verdict == shield_core::Verdict::Safe,
            (Expect::Unreadable, Some(Event::Command(c))) => table
                .as_ref()
                .is_some_and(|t| c.proposed as u32 == t.num_actions()),
            (Expect::FailSafe, Some(Event::Command(c))) => {
                Some(c.action) == fail_safe && c.verdict != shield_core::Verdict::Safe
            }
            (Expect::Violated, Some(Event::Command(c))) => {
                Some(c.action) == fail_safe && c.verdict == shield_core::Verdict::Violated
            }
            (Expect::Dropped, _) => out.is_none(),
            (Expect::Unchanged, _) => {
                out.as_deref() == Some(gateway::line_of(&step.frame).as_str())
            }
            (Expect::RecordFrame(r), None) => {
                let line = out
                    .as_deref()
                    .ok_or("the command frame was not replaced but dropped")?;
                let frame = shield_core::slcan::parse_line(line.as_bytes())
                    .map_err(|e| format!("host output `{line}`: {e:?}"))?;
                r.holds(&step.frame, &frame)
                    .map_err(|e| format!("trace frame {at}: not the fail-safe frame: {e}"))?;
                true
            }
            _ => false,
        };
        if !ok {
            return Err(format!(
                "trace frame {at} ({:#x}): expected {want:?}; the host gateway: {event:?}, output {out:?}",
                step.frame.id()
            ));
        }
    }
    Ok(())
}

/// How a frame's alive counter is set.
#[derive(Debug, Clone, Copy)]
enum Counter {
    /// The sender's next value.
    Next,
    /// The value of the sender's last frame again (a frozen sender).
    Same,
    /// `k` values behind the sender's last frame (a replayed frame).
    Back(u64),
    /// The sender's next value, without using it up: for a frame the
    /// gateway refuses before it looks at the counter (a wrong checksum, a
    /// short frame), which is then no reference for the next one, so the
    /// sender's next frame carries the same value.
    Peek,
}

/// Builds a vehicle's frames from its compiled binding: the valuation of
/// the model variables written into the observed signals, alive counters
/// numbered per message, checksums applied.
struct Frames<'a> {
    spec: BindingSpec<'a>,
    /// The variables' names, in the binding's (the encoder's) order.
    names: Vec<String>,
    /// The next counter value per message.
    counters: Vec<u64>,
}

impl<'a> Frames<'a> {
    fn new(table: &Table<'a>) -> Result<Self, String> {
        let section = table
            .body()
            .binding
            .ok_or("the vehicle table has no binding")?;
        let spec = BindingSpec::from_bytes(section).map_err(|e| e.to_string())?;
        let names = table
            .encoder()
            .names
            .split('\n')
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect();
        let counters = vec![0; spec.messages.len()];
        Ok(Frames {
            spec,
            names,
            counters,
        })
    }

    /// The signal and a raw value of it that gives variable `name` the
    /// value `value`: the first of the candidates around the variable's
    /// thresholds that the signal can carry and that the gateway's rule
    /// (`Source::Bins`: `lo` + the number of thresholds passed) maps to
    /// `value`.
    fn raw_for(&self, name: &str, value: i32) -> Result<(usize, u64), String> {
        let var = self
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| format!("no variable `{name}`"))?;
        let v = self.spec.variables[var];
        let Source::Bins {
            signal,
            first,
            descending,
        } = v.source
        else {
            return Err(format!("variable `{name}` is not binned"));
        };
        let count = (v.hi - v.lo) as usize;
        let t: Vec<i64> = (0..count)
            .map(|i| {
                let at = (first as usize + i) * 8;
                let mut b = [0u8; 8];
                b.copy_from_slice(&self.spec.thresholds[at..at + 8]);
                i64::from_le_bytes(b)
            })
            .collect();
        let layout = self.spec.signals[signal as usize].layout;
        let mut candidates = vec![0i64];
        for &x in &t {
            candidates.extend([x - 1, x, x + 1]);
        }
        for raw in candidates {
            let mut d = [0u8; 8];
            layout.insert(&mut d, raw as u64);
            if layout.decode(&d) != raw {
                continue;
            }
            let passed = t
                .iter()
                .filter(|&&x| if descending { raw <= x } else { raw >= x })
                .count() as i32;
            if v.lo + passed == value {
                return Ok((signal as usize, raw as u64));
            }
        }
        Err(format!("no raw value of `{name}`'s signal gives {value}"))
    }

    /// The counter value for the next frame of message `m`.
    fn counter(&mut self, m: usize, how: Counter) -> Option<u64> {
        let c = self.spec.messages[m].counter?;
        let mask = c.layout.mask();
        let last = self.counters[m].wrapping_sub(1) & mask;
        Some(match how {
            Counter::Next => {
                let v = self.counters[m] & mask;
                self.counters[m] = (v + 1) & mask;
                v
            }
            Counter::Same => last,
            Counter::Back(k) => last.wrapping_sub(k) & mask,
            Counter::Peek => self.counters[m] & mask,
        })
    }

    /// A frame of message `m` carrying `raws` (layout, raw value), its
    /// counter set as `how`; `bad_checksum` writes a wrong checksum,
    /// `short` cuts the last byte off.
    fn frame(
        &mut self,
        m: usize,
        raws: &[(Layout, u64)],
        how: Counter,
        bad_checksum: bool,
        short: bool,
    ) -> Result<Frame, String> {
        let msg = self.spec.messages[m];
        let mut data = [0u8; 8];
        for &(layout, raw) in raws {
            layout.insert(&mut data, raw);
        }
        if let (Some(c), Some(v)) = (msg.counter, self.counter(m, how)) {
            c.layout.insert(&mut data, v);
        }
        let id = msg.key & !(1 << 31);
        if let Some(cs) = msg.checksum {
            cs.apply(id, &mut data, msg.len);
            if bad_checksum {
                let right = cs.layout.extract(&data);
                cs.layout.insert(&mut data, right.wrapping_add(1));
            }
        } else if bad_checksum {
            return Err(format!("message {id:#x} has no checksum"));
        }
        let len = msg.len as usize - short as usize;
        Frame::new(id, msg.key >> 31 == 1, &data[..len]).ok_or_else(|| "bad frame".into())
    }

    /// The observed messages (not the command's), in binding order.
    fn sensor_messages(&self) -> Vec<usize> {
        let mut out: Vec<usize> = self
            .spec
            .signals
            .iter()
            .map(|s| s.message as usize)
            .collect();
        out.sort_unstable();
        out.dedup();
        out.retain(|&m| m != self.spec.command.message as usize);
        out
    }

    /// The raws of message `m` for the valuation `vals`.
    fn raws(&self, m: usize, vals: &[(&str, i32)]) -> Result<Vec<(Layout, u64)>, String> {
        let mut raws = Vec::new();
        for &(name, value) in vals {
            let (signal, raw) = self.raw_for(name, value)?;
            let s = self.spec.signals[signal];
            if s.message as usize == m {
                raws.push((s.layout, raw));
            }
        }
        Ok(raws)
    }

    /// A frame of sensor message `m` with the valuation `vals`.
    fn sensor(
        &mut self,
        m: usize,
        vals: &[(&str, i32)],
        how: Counter,
        bad_checksum: bool,
        short: bool,
    ) -> Result<Frame, String> {
        let raws = self.raws(m, vals)?;
        self.frame(m, &raws, how, bad_checksum, short)
    }

    /// A command frame proposing the raw value `raw`.
    fn command(&mut self, raw: u64, bad_checksum: bool, short: bool) -> Result<Frame, String> {
        let c = &self.spec.command;
        let (m, layout) = (c.message as usize, c.layout);
        self.frame(m, &[(layout, raw)], Counter::Next, bad_checksum, short)
    }

    /// The raw value the binding sends for `action` (which it classifies
    /// as that action).
    fn proposal(&self, action: u8) -> u64 {
        self.spec.command.send_raw(action)
    }

    /// The sensor messages that have a checksum / an alive counter checked.
    fn with_checksum(&self) -> Vec<usize> {
        let mut v = self.sensor_messages();
        v.retain(|&m| self.spec.messages[m].checksum.is_some());
        v
    }
    fn with_checked_counter(&self) -> Vec<usize> {
        let mut v = self.sensor_messages();
        v.retain(|&m| {
            matches!(
                self.spec.messages[m].counter.map(|c| c.mode),
                Some(CounterMode::Check { .. })
            )
        });
        v
    }

    /// What the fail-safe frame in place of a command frame must look like.
    fn record_frame(&self, fail_safe: u8) -> RecordFrame {
        let c = &self.spec.command;
        let msg = self.spec.messages[c.message as usize];
        RecordFrame {
            id: msg.key & !(1 << 31),
            len: msg.len,
            command: c.layout,
            raw: c.send_raw(fail_safe),
            counter: msg.counter.map(|c| c.layout),
            checksum: msg.checksum,
        }
    }
}

/// A trace under construction with its expectations.
#[derive(Default)]
struct Trace {
    steps: Vec<Step>,
    expect: Vec<(usize, Expect)>,
}

impl Trace {
    /// Appends `frame` on `bus` after `pause_ms`, with an expectation.
    fn push(&mut self, pause_ms: u64, bus: u8, frame: Frame, expect: Option<Expect>) {
        if let Some(e) = expect {
            self.expect.push((self.steps.len(), e));
        }
        self.steps.push(Step {
            pause_ms,
            frame,
            bus,
        });
    }

    /// An unknown frame on `bus`, forwarded unchanged. (It also keeps the
    /// order across buses after a dropped frame, see `gateway::run`.)
    fn unknown(&mut self, bus: u8, payload: &[u8]) -> Result<(), String> {
        let f = Frame::new(UNKNOWN_ID, false, payload).ok_or("frame")?;
        self.push(1, bus, f, Some(Expect::Unchanged));
        Ok(())
    }
}

/// The valuation `(d, v, moving)` of the ACC model.
fn acc(d: i32, v: i32, moving: i32) -> [(&'static str, i32); 3] {
    [("d", d), ("v", v), ("moving", moving)]
}

/// One control cycle: every sensor message with `vals` (fresh counters;
/// each expected to be taken when `accepted`), then a command proposing
/// `proposal` with the expectation `decision`.
fn cycle(
    f: &mut Frames<'_>,
    t: &mut Trace,
    (vals, accepted): (&[(&str, i32)], bool),
    proposal: u8,
    decision: Option<Expect>,
) -> Result<(), String> {
    for m in f.sensor_messages() {
        let frame = f.sensor(m, vals, Counter::Next, false, false)?;
        t.push(1, VEHICLE, frame, accepted.then_some(Expect::Accepted));
    }
    let raw = f.proposal(proposal);
    let frame = f.command(raw, false, false)?;
    t.push(1, CONTROLLER, frame, decision);
    Ok(())
}

/// A command frame on which the shield lets `action` through (or emits it)
/// with a safe verdict.
fn allowed(action: u8) -> Option<Expect> {
    Some(Expect::Decision { action, safe: true })
}

/// The table's action ids the traces use.
struct Actions {
    brake: u8,
    accel: u8,
}

fn actions(table: &Table<'_>) -> Result<Actions, String> {
    let id = |n| {
        table
            .action_by_name(n)
            .ok_or_else(|| format!("no action `{n}`"))
    };
    Ok(Actions {
        brake: id("brake")?,
        accel: id("accel")?,
    })
}

/// Every kind of frame the binding must refuse or pass, each placed so
/// that taking it would change the decision: the car is close (only
/// `brake` is allowed) and the refused frame reports it far away or
/// moving, or is a command the gateway cannot read or must drop.
fn frames_trace(table: &Table<'_>) -> Result<Trace, String> {
    let mut f = Frames::new(table)?;
    let a = actions(table)?;
    let mut t = Trace::default();
    let brake = |safe| {
        Some(Expect::Decision {
            action: a.brake,
            safe,
        })
    };
    // Far: accel allowed.
    cycle(
        &mut f,
        &mut t,
        (&acc(6, 1, 1), true),
        a.accel,
        allowed(a.accel),
    )?;
    // Close and braking: only brake is allowed.
    cycle(&mut f, &mut t, (&acc(2, 1, 0), true), a.accel, brake(true))?;
    for m in f.with_checked_counter() {
        // A replayed frame (far), then a frozen one (far): both refused.
        let far = acc(6, 1, 1);
        let replayed = f.sensor(m, &far, Counter::Back(2), false, false)?;
        t.push(1, VEHICLE, replayed, Some(Expect::Rejected));
        let frozen = f.sensor(m, &far, Counter::Same, false, false)?;
        t.push(1, VEHICLE, frozen, Some(Expect::Rejected));
        let cmd = f.command(f.proposal(a.accel), false, false)?;
        t.push(1, CONTROLLER, cmd, brake(true));
        // Every intact frame is the counter's reference: the frozen frame
        // is two past the replayed one (refused), and the sender's next
        // genuine frame one past the frozen one (taken).
        let next = f.sensor(m, &acc(2, 1, 0), Counter::Next, false, false)?;
        t.push(1, VEHICLE, next, Some(Expect::Accepted));
    }
    for m in f.with_checksum() {
        // Moving after a close state would violate `close -> X brake`.
        let moving = acc(2, 1, 1);
        let bad = f.sensor(m, &moving, Counter::Peek, true, false)?;
        t.push(1, VEHICLE, bad, Some(Expect::Rejected));
        let cmd = f.command(f.proposal(a.accel), false, false)?;
        t.push(1, CONTROLLER, cmd, brake(true));
    }
    for m in f.sensor_messages() {
        // A short frame (far, moving), with a right checksum over what is
        // left: refused.
        let short = f.sensor(m, &acc(6, 1, 1), Counter::Peek, false, true)?;
        t.push(1, VEHICLE, short, Some(Expect::Rejected));
    }
    // The genuine senders again (their counters moved on).
    cycle(&mut f, &mut t, (&acc(2, 1, 0), true), a.accel, brake(true))?;
    // Unknown frames both ways.
    t.unknown(VEHICLE, &[0xde, 0xad])?;
    t.unknown(CONTROLLER, &[1, 2, 3, 4, 5, 6, 7, 8])?;
    // A command with a wrong checksum: not an action.
    let bad = f.command(f.proposal(a.accel), true, false)?;
    t.push(1, CONTROLLER, bad, Some(Expect::Unreadable));
    // A short command frame: dropped, not padded; the step still happens.
    let short = f.command(f.proposal(a.accel), false, true)?;
    t.push(1, CONTROLLER, short, Some(Expect::Dropped));
    t.unknown(CONTROLLER, &[9])?;
    cycle(
        &mut f,
        &mut t,
        (&acc(4, 1, 0), true),
        a.accel,
        allowed(a.accel),
    )?;
    Ok(t)
}

/// A random mix of control cycles, refused frames and unknown frames,
/// then a violation, a collision and a pause that makes every signal
/// stale.
fn end_to_end_trace(table: &Table<'_>, seed: u64) -> Result<Trace, String> {
    let mut f = Frames::new(table)?;
    let a = actions(table)?;
    let mut rng = Rng::new(seed);
    let mut t = Trace::default();
    // A command before any observation: the table's fail-safe. (Only when
    // the shield restarts on recovery: latched, it would stay out of
    // model for the whole trace.)
    if f.spec.options & shield_core::binding::OPT_RESET_ON_RECOVERY != 0 {
        let first = f.command(f.proposal(a.accel), false, false)?;
        t.push(1, CONTROLLER, first, Some(Expect::FailSafe));
    }
    let mut close = false;
    for _ in 0..30 {
        // A valuation that keeps `close -> X brake`: after a close state
        // the car decelerates.
        let d = 1 + rng.below(6) as i32;
        let moving = if close { 0 } else { rng.below(2) as i32 };
        let vals = acc(d, rng.below(4) as i32, moving);
        close = d <= 2;
        let proposal = rng.below(table.num_actions()) as u8;
        // The generator keeps to the model, so the shield stays safe (and
        // every decision is a real one) until the violation at the end.
        cycle(&mut f, &mut t, (&vals, false), proposal, Some(Expect::Safe))?;
        // A command frame the gateway cannot read (or drops) is a step
        // too: the shield sees the same valuation again, which violates
        // `close -> X brake` when the car is close and moving. Those
        // frames go where the valuation may repeat.
        let repeatable = !(close && moving == 1);
        match rng.below(6) {
            0 => {
                let ms = f.with_checked_counter();
                if let Some(&m) = ms.get(rng.below(ms.len().max(1) as u32) as usize) {
                    let how = if rng.below(2) == 0 {
                        Counter::Same
                    } else {
                        Counter::Back(2)
                    };
                    let frame = f.sensor(m, &acc(6, 3, 1), how, false, false)?;
                    t.push(1, VEHICLE, frame, Some(Expect::Rejected));
                    if let Counter::Back(_) = how {
                        // The replayed frame is now the counter's
                        // reference, so the sender's next frame would be
                        // refused too and the next cycle would see old
                        // values; the sender's last frame again (refused,
                        // two past the replay) puts the reference back.
                        let again = f.sensor(m, &vals, Counter::Same, false, false)?;
                        t.push(1, VEHICLE, again, Some(Expect::Rejected));
                    }
                }
            }
            1 => {
                let ms = f.with_checksum();
                if let Some(&m) = ms.first() {
                    let frame = f.sensor(m, &acc(6, 3, 1), Counter::Peek, true, false)?;
                    t.push(1, VEHICLE, frame, Some(Expect::Rejected));
                }
            }
            2 if repeatable => {
                let bad = f.command(f.proposal(proposal), true, false)?;
                t.push(1, CONTROLLER, bad, Some(Expect::Unreadable));
            }
            3 if repeatable => {
                let short = f.command(f.proposal(proposal), false, true)?;
                t.push(1, CONTROLLER, short, Some(Expect::Dropped));
                t.unknown(CONTROLLER, &rng.next_u64().to_le_bytes())?;
            }
            4 => {
                let bus = if rng.below(2) == 0 {
                    CONTROLLER
                } else {
                    VEHICLE
                };
                t.unknown(
                    bus,
                    &rng.next_u64().to_le_bytes()[..1 + rng.below(8) as usize],
                )?;
            }
            _ => {}
        }
    }
    // One more cycle, so that every sender's counter is in step again
    // after the random refused frames; then close, then moving again (a
    // violation of `close -> X brake`: outside the winning region for
    // good), then a collision (a product state the compiler never reached,
    // so out of model); everything fail-safe from the violation on.
    cycle(&mut f, &mut t, (&acc(6, 1, 0), false), a.accel, None)?;
    cycle(&mut f, &mut t, (&acc(2, 1, 0), true), a.accel, None)?;
    for vals in [acc(3, 1, 1), acc(0, 1, 0)] {
        cycle(
            &mut f,
            &mut t,
            (&vals, true),
            a.accel,
            Some(Expect::FailSafe),
        )?;
    }
    // Every signal stale.
    let cmd = f.command(f.proposal(a.accel), false, false)?;
    t.push(STALE_PAUSE_MS, CONTROLLER, cmd, Some(Expect::FailSafe));
    Ok(t)
}

/// A sender whose alive counter freezes: its frames keep arriving but are
/// refused, so its signal goes stale (the pause) and the shield ends out
/// of model while every other signal stays fresh.
fn frozen_trace(table: &Table<'_>) -> Result<Trace, String> {
    let mut f = Frames::new(table)?;
    let a = actions(table)?;
    let mut t = Trace::default();
    let far = acc(6, 1, 1);
    cycle(&mut f, &mut t, (&far, true), a.accel, allowed(a.accel))?;
    let frozen = *f
        .with_checked_counter()
        .first()
        .ok_or("the binding checks no counter")?;
    for k in 0..2 {
        let pause = if k == 0 { 1 } else { STALE_PAUSE_MS };
        let mut first = true;
        for m in f.sensor_messages() {
            let how = if m == frozen {
                Counter::Same
            } else {
                Counter::Next
            };
            let frame = f.sensor(m, &far, how, false, false)?;
            let expect = if m == frozen {
                Expect::Rejected
            } else {
                Expect::Accepted
            };
            t.push(if first { pause } else { 1 }, VEHICLE, frame, Some(expect));
            first = false;
        }
        let cmd = f.command(f.proposal(a.accel), false, false)?;
        let expect = if k == 0 {
            Expect::Decision {
                action: a.accel,
                safe: true,
            }
        } else {
            Expect::FailSafe
        };
        t.push(1, CONTROLLER, cmd, Some(expect));
    }
    Ok(t)
}

/// A valuation `(d, v, moving)` of the ACC model.
type Valuation = (i32, i32, i32);

/// Control cycles proposing `accel`, each a valuation `(d, v, moving)` and
/// what must happen to its command frame; every sensor frame is expected
/// to be taken.
fn accel_cycles(table: &Table<'_>, steps: &[(Valuation, Option<Expect>)]) -> Result<Trace, String> {
    let mut f = Frames::new(table)?;
    let a = actions(table)?;
    let mut t = Trace::default();
    for &((d, v, m), expect) in steps {
        cycle(&mut f, &mut t, (&acc(d, v, m), true), a.accel, expect)?;
    }
    Ok(t)
}

/// Far, then the valuation the unknown-state table has no row for
/// ([`UNKNOWN_VALUATION`]): out of model, the table's fail-safe, and it
/// stays so.
fn unknown_state_trace(table: &Table<'_>) -> Result<Trace, String> {
    let a = actions(table)?;
    let fail_safe = Some(Expect::FailSafe);
    accel_cycles(
        table,
        &[
            ((6, 1, 1), allowed(a.accel)),
            (UNKNOWN_VALUATION, fail_safe),
            ((6, 1, 1), fail_safe),
        ],
    )
}

/// Far, then close (only `brake` is allowed), then moving again: `close
/// -> X brake` is violated, a bad prefix is read and the shield is outside
/// the winning region; then close and moving (the violation is
/// remembered).
fn violation_trace(table: &Table<'_>) -> Result<Trace, String> {
    let a = actions(table)?;
    let violated = Some(Expect::Violated);
    accel_cycles(
        table,
        &[
            ((6, 1, 1), allowed(a.accel)),
            ((2, 1, 0), allowed(a.brake)),
            // From a close state coasting reaches at most d = 3: a product
            // state the compiler explored (a move it did not foresee,
            // d = 4, would be out of model instead).
            ((3, 1, 1), violated),
            // Still outside: the DFA stays in its bad state (another
            // valuation the compiler explored after the violation).
            ((2, 0, 1), violated),
        ],
    )
}

/// Control cycles and unknown frames for the cases without a table: each
/// command frame must be replaced by the vehicle's fail-safe frame.
fn record_trace(table: &Table<'_>) -> Result<Trace, String> {
    let mut f = Frames::new(table)?;
    let a = actions(table)?;
    let rf = Some(Expect::RecordFrame(f.record_frame(table.fail_safe())));
    let mut t = Trace::default();
    for (k, vals) in [acc(6, 1, 1), acc(2, 0, 0), acc(4, 3, 0)]
        .iter()
        .enumerate()
    {
        cycle(
            &mut f,
            &mut t,
            (vals, false),
            if k == 1 { a.brake } else { a.accel },
            rf,
        )?;
        t.unknown(if k % 2 == 0 { CONTROLLER } else { VEHICLE }, &[k as u8])?;
    }
    Ok(t)
}

/// The valuation `(d, v, moving)` the unknown-state table maps to no row.
const UNKNOWN_VALUATION: Valuation = (5, 1, 1);

/// `table` with its state encoder replaced by a dense map that gives every
/// valuation the row the table's own encoder gives it, except
/// [`UNKNOWN_VALUATION`], which gets no row (a valuation no state of the
/// model has: the unknown-state fault).
fn unknown_state_table(table: &[u8]) -> Result<Vec<u8>, String> {
    let parsed = Table::from_bytes(table).map_err(|e| e.to_string())?;
    let enc = parsed.encoder();
    let names: Vec<&str> = enc.names.split('\n').filter(|n| !n.is_empty()).collect();
    let ranges: Vec<(i32, i32)> = (0..enc.num_variables()).map(|i| enc.range(i)).collect();
    let size: usize = ranges
        .iter()
        .map(|(lo, hi)| (hi - lo + 1) as usize)
        .product();
    let (d, v, m) = UNKNOWN_VALUATION;
    let mut entries = Vec::with_capacity(size * 4);
    for index in 0..size {
        // Mixed radix, the first variable most significant.
        let mut rest = index;
        let mut values = vec![0i32; ranges.len()];
        for (i, (lo, hi)) in ranges.iter().enumerate().rev() {
            let radix = (hi - lo + 1) as usize;
            values[i] = lo + (rest % radix) as i32;
            rest /= radix;
        }
        let value = |n: &str| names.iter().position(|x| *x == n).map(|i| values[i]);
        let target = value("d") == Some(d) && value("v") == Some(v) && value("moving") == Some(m);
        let row = parsed.row_of(&values);
        let entry = match row {
            Some(r) if !target => r,
            _ => shield_core::encoder::no_row(4),
        };
        entries.extend_from_slice(&entry.to_le_bytes());
    }
    let mut body = parsed.body().clone();
    body.encoder.map = shield_core::EncoderMap::Dense {
        width: 4,
        entries: &entries,
    };
    let header = parsed.header();
    let bytes = shield_core::writer::encode(
        &body,
        shield_core::writer::Provenance {
            fingerprint: header.fingerprint,
            compiler_version: header.compiler_version,
        },
    )
    .map_err(|e| e.to_string())?;
    {
        let check = Table::from_bytes(&bytes).map_err(|e| format!("unknown-state table: {e}"))?;
        let mut vals = vec![0i32; ranges.len()];
        for (i, n) in names.iter().enumerate() {
            vals[i] = match *n {
                "d" => d,
                "v" => v,
                "moving" => m,
                _ => ranges[i].0,
            };
        }
        if check.row_of(&vals).is_some() || parsed.row_of(&vals).is_none() {
            return Err(
                "the unknown-state table does not differ from the table in one valuation".into(),
            );
        }
    }
    Ok(bytes)
}

/// `../shared/data/dbc/FILE` when it is there.
fn shared_dbc(file: &str) -> Option<PathBuf> {
    let path = crate::util::repo_root()
        .join("../shared/data/dbc")
        .join(file);
    path.is_file()
        .then(|| std::fs::canonicalize(&path).unwrap_or(path))
}

/// Compiles the ACC model with `v`'s binding over `dbc` into `dir`;
/// returns the (unsigned) table.
fn compile(v: &Vehicle, dbc: &Path, dir: &Path) -> Result<Vec<u8>, String> {
    let slug: String = v
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    let binding = dir.join(format!("vehicle-{slug}.binding.toml"));
    let timeout = (gateway::TEST_TIMEOUT_US / 1000).to_string();
    let text = format!("dbc = {:?}\n", dbc.display().to_string())
        + &v.binding
            .replace("timeout_ms = 100", &format!("timeout_ms = {timeout}"));
    std::fs::write(&binding, text).map_err(|e| format!("{}: {e}", binding.display()))?;
    let model = crate::util::repo_root().join("examples/acc/acc.prism");
    let shield = dir.join(format!("vehicle-{slug}.shield.toml"));
    let text = format!(
        "model = {:?}\nbinding = {:?}\n{SHIELD_TOML}",
        model.display().to_string(),
        binding.display().to_string()
    );
    std::fs::write(&shield, text).map_err(|e| format!("{}: {e}", shield.display()))?;
    super::gateway_cases::shieldc_compile(&shield, &dir.join(format!("vehicle-{slug}.bin")))
        .map_err(|e| format!("{} binding: {e}", v.name))
}

/// The cases of every vehicle whose DBC file is present (a visible `SKIP:`
/// line for each that is not).
pub(super) fn vehicle_cases(
    dir: &Path,
    keys: &gateway::TestKeys,
) -> Result<Vec<GatewayCase>, String> {
    let mut cases = Vec::new();
    for v in &VEHICLES {
        let Some(dbc) = shared_dbc(v.dbc) else {
            println!(
                "SKIP: gateway cases of the {} binding: ../shared/data/dbc/{} is not present",
                v.name, v.dbc
            );
            continue;
        };
        cases.extend(cases_of(v, &dbc, dir, keys)?);
    }
    Ok(cases)
}

/// A per-frame instruction count to run: its name, the signed table and
/// the trace.
pub(super) type PerFrameCase = (String, Vec<u8>, Vec<Step>);

/// For the per-frame instruction count: each present vehicle's name, its
/// signed table and its end-to-end trace.
pub(super) fn per_frame_cases(
    dir: &Path,
    keys: &gateway::TestKeys,
) -> Result<Vec<PerFrameCase>, String> {
    let mut out = Vec::new();
    for v in &VEHICLES {
        let Some(dbc) = shared_dbc(v.dbc) else {
            continue;
        };
        let unsigned = compile(v, &dbc, dir)?;
        let parsed = Table::from_bytes(&unsigned).map_err(|e| e.to_string())?;
        let trace = end_to_end_trace(&parsed, END_TO_END_SEED)?;
        out.push((
            format!("{} binding, its end-to-end trace", v.name),
            gateway::sign(&unsigned, &keys.trusted)?,
            trace.steps,
        ));
    }
    Ok(out)
}

/// The seed of the vehicles' random end-to-end traces.
const END_TO_END_SEED: u64 = 0x23_e2e;

/// The cases of one vehicle.
fn cases_of(
    v: &Vehicle,
    dbc: &Path,
    dir: &Path,
    keys: &gateway::TestKeys,
) -> Result<Vec<GatewayCase>, String> {
    use fault::*;
    let unsigned = compile(v, dbc, dir)?;
    let parsed = Table::from_bytes(&unsigned).map_err(|e| e.to_string())?;
    let table = gateway::sign(&unsigned, &keys.trusted)?;
    let record = gateway::failsafe_record(&unsigned, &keys.trusted)?;
    let image = |seq, t: &[u8]| Some(shield_core::slot::image(seq, t));
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let unknown = gateway::sign(&unknown_state_table(&unsigned)?, &keys.trusted)?;
    // The cases with a running table: (what, the table, the trace, fault
    // codes some status frame must carry, log lines).
    type Running<'a> = (&'a str, &'a [u8], Trace, Vec<u8>, &'a [&'a str]);
    let running: [Running<'_>; 5] = [
        (
            "end-to-end trace (random cycles, refused, short and unknown frames, violation, \
             collision, stale)",
            &table,
            end_to_end_trace(&parsed, END_TO_END_SEED)?,
            vec![NONE, OUTSIDE, STALE],
            &["running slot A", "outside the winning region"],
        ),
        (
            "frames: replayed, frozen, bad-checksum, short and unknown frames, unreadable and \
             short commands",
            &table,
            frames_trace(&parsed)?,
            vec![NONE, UNREADABLE],
            &["intervened", "unreadable command frame"],
        ),
        (
            "fault: a sender's alive counter freezes → stale → the table's fail-safe action",
            &table,
            frozen_trace(&parsed)?,
            vec![NONE, STALE],
            &["stale signal: shield out of model"],
        ),
        (
            "fault: unknown state → the table's fail-safe action",
            &unknown,
            unknown_state_trace(&parsed)?,
            vec![NONE, UNKNOWN_STATE],
            &["unknown state (valuation not in the model)"],
        ),
        (
            "fault: outside the winning region after a violation → the table's fail-safe action",
            &table,
            violation_trace(&parsed)?,
            vec![NONE, OUTSIDE],
            &["outside the winning region"],
        ),
    ];
    let mut cases: Vec<GatewayCase> = running
        .into_iter()
        .map(|(what, t, trace, faults, log)| GatewayCase {
            name: format!("{}: {what}", v.name),
            slots: [image(1, t), None],
            record: None,
            failsafe: Some(record.clone()),
            trace: trace.steps,
            boot: (OUT_OF_MODEL, NONE, 1, 1),
            faults,
            log: s(log),
            fail_safe_at: vec![],
            expect: trace.expect,
        })
        .collect();
    // The faults without a usable table: the vehicle's fail-safe record.
    let no_binding = gateway::sign(&shield_core::example_table(), &keys.trusted)?;
    let corrupt = {
        let mut t = table.clone();
        let mid = t.len() / 2;
        t[mid] ^= 0x04;
        t
    };
    let foreign = gateway::sign(&unsigned, &keys.other)?;
    let old = gateway::release(&unsigned, 1, 0, &keys.trusted)?;
    let other_product =
        gateway::release(&unsigned, 3, gateway::TEST_PRODUCT_ID + 1, &keys.trusted)?;
    let without = |name: &str,
                   slots,
                   floor,
                   boot: (u8, u8, u8, u16),
                   log: &[&str]|
     -> Result<GatewayCase, String> {
        let trace = record_trace(&parsed)?;
        Ok(GatewayCase {
            name: format!("{}: fault: {name} → the vehicle's fail-safe record", v.name),
            slots,
            record: floor,
            failsafe: Some(record.clone()),
            trace: trace.steps,
            boot,
            faults: vec![boot.1],
            log: s(log),
            fail_safe_at: vec![],
            expect: trace.expect,
        })
    };
    let verified = "fail-safe record: 1 frame(s), signature verified";
    // (what, slot A, security floor, boot status, log lines)
    type Fault<'a> = (
        &'a str,
        Option<Vec<u8>>,
        Option<u32>,
        (u8, u8, u8, u16),
        &'a [&'a str],
    );
    let faults: [Fault<'_>; 7] = [
        (
            "no table",
            None,
            None,
            (NO_SHIELD, NO_TABLE, 0, 0),
            &[verified, "replaced by the fail-safe"],
        ),
        (
            "corrupted table",
            image(1, &corrupt),
            None,
            (NO_SHIELD, CORRUPT, 0, 0),
            &[verified, "slot A rejected"],
        ),
        (
            "unsigned table",
            image(1, &unsigned),
            None,
            (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            &["slot A rejected: Table(Unsigned)"],
        ),
        (
            "table signed with another key",
            image(1, &foreign),
            None,
            (NO_SHIELD, BAD_SIGNATURE, 0, 0),
            &["slot A rejected: Table(BadSignature)"],
        ),
        (
            "signed table without a binding section",
            image(1, &no_binding),
            None,
            (NO_SHIELD, BAD_BINDING, 1, 1),
            &["table has no usable binding"],
        ),
        (
            "security version 1 below the floor 2",
            image(5, &old),
            Some(2),
            (NO_SHIELD, ROLLED_BACK, 0, 0),
            &["Table(RolledBack)"],
        ),
        (
            "table for another product",
            image(1, &other_product),
            None,
            (NO_SHIELD, WRONG_PRODUCT, 0, 0),
            &["Table(WrongProduct)"],
        ),
    ];
    for (what, slot_a, floor, boot, log) in faults {
        cases.push(without(what, [slot_a, None], floor, boot, log)?);
    }
    // No table and no record: nothing is forwarded (one bus: with no
    // output there is no order across buses to keep).
    let mut trace = record_trace(&parsed)?;
    for s in trace.steps.iter_mut() {
        s.bus = CONTROLLER;
    }
    let expect = (0..trace.steps.len())
        .map(|i| (i, Expect::Dropped))
        .collect();
    cases.push(GatewayCase {
        name: format!(
            "{}: fault: no table and no fail-safe record → no frame is forwarded",
            v.name
        ),
        slots: [None, None],
        record: None,
        failsafe: None,
        trace: trace.steps,
        boot: (NO_SHIELD, NO_TABLE, 0, 0),
        faults: vec![NO_TABLE],
        log: s(&["no valid fail-safe record (Missing): no frame is forwarded"]),
        fail_safe_at: vec![],
        expect,
    });
    Ok(cases)
}
