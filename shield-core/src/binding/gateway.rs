//! The CAN gateway: frames in, (possibly rewritten) frames out.

use super::frame::Frame;
use super::spec::{
    BindingSpec, CounterMode, Transport, MAX_MESSAGE_LEN, NO_STATE, OPT_PASS_UNKNOWN,
    OPT_RESET_ON_RECOVERY,
};
use super::state::variable_values;
use super::{BindingError, CounterSpec, MAX_MESSAGES, MAX_SIGNALS, MAX_VARIABLES};
use crate::{ActionId, Mode, Shield, Table, Verdict};

/// What the gateway did with one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Output {
    /// The frame to send on, if any (the input unchanged, or rewritten).
    /// `None` for a dropped frame: an unknown identifier the binding drops,
    /// or a command frame shorter than its message.
    pub frame: Option<Frame>,
    /// What happened.
    pub event: Event,
}

/// What the gateway did with one message of a MAVLink or DroneCAN binding
/// ([`Gateway::process_message`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MessageOutput {
    /// What to send on.
    pub forward: Forward,
    /// What happened.
    pub event: Event,
}

/// What a link sends on for one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Forward {
    /// The received bytes, as they came.
    Unchanged,
    /// The rewritten payload, framed again by the transport (a new CRC).
    Rewritten,
    /// Nothing: an unknown message the binding drops, or a command shorter
    /// than its message.
    Dropped,
}

/// The kind of frame processed and the shield's decision for commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Event {
    /// A frame whose identifier the binding does not know; forwarded
    /// unchanged or dropped, as the binding says.
    Unknown {
        /// Whether it was forwarded.
        forwarded: bool,
    },
    /// A frame carrying observed signals (forwarded unchanged).
    Observation {
        /// Index of the message in the binding.
        message: u8,
        /// Whether its signals were taken: false for a remote frame, a frame
        /// shorter than the message, a wrong checksum, or an alive counter
        /// that did not advance as [`CounterMode::Check`] requires (the
        /// signals then keep their old values and ages).
        accepted: bool,
    },
    /// A command frame: one step of the model.
    Command(CommandEvent),
}

/// The shield's decision on one command frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CommandEvent {
    /// The action the controller proposed, or `K` (the number of actions)
    /// when the frame could not be read (too short or wrong checksum).
    pub proposed: ActionId,
    /// The action emitted.
    pub action: ActionId,
    /// Whether the shield replaced the proposal.
    pub intervened: bool,
    /// Whether the emitted frame differs from the received one (false when
    /// nothing is emitted: a command frame shorter than its message).
    pub rewritten: bool,
    /// The shield's verdict.
    pub verdict: Verdict,
    /// Whether every observed signal was fresh.
    pub fresh: bool,
    /// The values of the variables, in the order of the table's state
    /// encoder (meaningful when `fresh`; entries past the binding's
    /// variables are 0).
    pub values: [i32; MAX_VARIABLES],
    /// The table's row (abstract state) observed: the encoder's row of
    /// `values`, or [`NO_STATE`] when a signal is stale or the valuation is
    /// no row of the table (not a reachable model state).
    pub state: u32,
}

/// Counters of what the gateway has processed since it started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Stats {
    /// Frames processed.
    pub frames: u32,
    /// Command frames.
    pub commands: u32,
    /// Command frames where the shield replaced the proposal.
    pub interventions: u32,
    /// Command frames decided while the verdict was not `Safe`.
    pub not_safe: u32,
    /// Command frames decided with a stale or missing signal.
    pub stale: u32,
    /// Frames of known messages that were rejected (length, checksum,
    /// counter check).
    pub rejected: u32,
    /// Frames of unknown messages.
    pub unknown: u32,
}

/// A shield gateway: a binding, a [`Shield`] and the latest value and age
/// of every observed signal.
///
/// Fixed capacity, no heap: at most [`MAX_MESSAGES`](super::MAX_MESSAGES)
/// messages, [`MAX_SIGNALS`] signals, [`MAX_VARIABLES`] variables and
/// [`MAX_AFFINE_MAPS`](super::MAX_AFFINE_MAPS) affine maps of
/// [`AFFINE_DIM`](super::AFFINE_DIM)² weights. Its size is
/// `size_of::<Gateway>()` (about 2 KiB, most of it the decoded
/// descriptors: binding format 3 added 456 B, the 16-byte AUTOSAR data-ID
/// list in every message descriptor and the per-message counter-check
/// state; format 4 about 90 B, the DroneCAN signatures and the layouts'
/// window offsets); the large arrays stay in the table.
///
/// Protocol: pass every received frame to [`process`](Gateway::process)
/// with a monotonic timestamp in microseconds and send on the frame it
/// returns. Every command frame is one step of the model: the gateway maps
/// the latest signal values to an abstract state, lets the shield
/// [`observe`](Shield::observe) it, classifies the proposed command into an
/// action and [`filter`](Shield::filter)s it. Until every signal has been
/// received once the shield has observed nothing and the fail-safe command
/// goes out; afterwards a stale signal makes the shield
/// [`OutOfModel`](Verdict::OutOfModel) (latched, or reset on recovery if the
/// binding says so).
///
/// ```
/// # let (table_bytes, _) = shield_core::binding::example();
/// use shield_core::binding::{Event, Frame, Gateway};
/// use shield_core::Table;
/// let table = Table::from_bytes(&table_bytes).unwrap();
/// let mut gw = Gateway::new(&table).unwrap();
/// // SPEED (0xB4) = 10 km/h, then ACC_CONTROL (835) proposing +2 m/s^2.
/// let speed = Frame::new(0xB4, false, &[0, 0, 0, 0, 0, 0x03, 0xE8, 0xA7]).unwrap();
/// gw.process(&speed, 0);
/// let cmd = Frame::new(835, false, &[0x07, 0xD0, 0, 0, 0, 0, 0, 0x25]).unwrap();
/// let out = gw.process(&cmd, 1_000);
/// assert!(matches!(out.event, Event::Command(_)));
/// ```
#[derive(Debug, Clone)]
pub struct Gateway<'t, 'a> {
    spec: BindingSpec<'a>,
    shield: Shield<'t, 'a>,
    values: [i64; MAX_SIGNALS],
    stamp: [u64; MAX_SIGNALS],
    /// Bit `i`: signal `i` has been received at least once.
    seen: u32,
    /// Set once every signal has been received: from then on every command
    /// frame is an observation.
    started: bool,
    /// A staleness episode is in progress (for the reset-on-recovery option).
    stale_episode: bool,
    /// The gateway's own counter ([`CounterMode::Own`]).
    counter: u32,
    /// Per message with [`CounterMode::Check`]: the counter of the last
    /// frame that passed its length and checksum checks (the reference the
    /// next frame's counter must advance from).
    last_counter: [u32; MAX_MESSAGES],
    /// Bit `m`: message `m` has had such a frame since start.
    counter_seen: u32,
    stats: Stats,
}

impl<'t, 'a> Gateway<'t, 'a> {
    /// A gateway for the binding section stored in `table`, decoded
    /// straight into the gateway ([`BindingSpec::decode_in_place`]) and
    /// validated against `table`.
    pub fn new(table: &'t Table<'a>) -> Result<Self, BindingError> {
        let bytes = table.body().binding.ok_or(BindingError::Missing)?;
        let mut gw = Self::unchecked(table, BindingSpec::empty());
        gw.spec.decode_in_place(bytes)?;
        gw.spec.validate(table)?;
        Ok(gw)
    }

    /// A gateway for `spec` (validated here against `table`).
    pub fn with_binding(table: &'t Table<'a>, spec: BindingSpec<'a>) -> Result<Self, BindingError> {
        spec.validate(table)?;
        Ok(Self::unchecked(table, spec))
    }

    /// The gateway's initial state around `spec`, not yet validated.
    fn unchecked(table: &'t Table<'a>, spec: BindingSpec<'a>) -> Self {
        Gateway {
            spec,
            shield: Shield::new(table),
            values: [0; MAX_SIGNALS],
            stamp: [0; MAX_SIGNALS],
            seen: 0,
            started: false,
            stale_episode: false,
            counter: 0,
            last_counter: [0; MAX_MESSAGES],
            counter_seen: 0,
            stats: Stats::default(),
        }
    }

    /// The binding.
    pub fn binding(&self) -> &BindingSpec<'a> {
        &self.spec
    }

    /// The shield.
    pub fn shield(&self) -> &Shield<'t, 'a> {
        &self.shield
    }

    /// Switches the shield between enforcing and monitoring.
    pub fn set_mode(&mut self, mode: Mode) {
        self.shield.set_mode(mode);
    }

    /// What the gateway has processed so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The latest raw value of signal `i` (0 before it was received).
    pub fn signal_value(&self, i: usize) -> Option<i64> {
        (i < self.spec.signals.len()).then(|| self.values[i])
    }

    /// The index of the binding message with this key.
    fn message_of(&self, key: u32) -> Option<usize> {
        self.spec.messages.iter().position(|m| m.key == key)
    }

    /// Whether every signal is fresh at `now_us` (constant time per binding).
    fn all_fresh(&self, now_us: u64) -> bool {
        let mut fresh = 1u32;
        for (i, s) in self.spec.signals.iter().enumerate() {
            let age = now_us.saturating_sub(self.stamp[i]);
            let seen = (self.seen >> i) & 1;
            let timely = ((s.timeout_us == 0) | (age <= s.timeout_us as u64)) as u32;
            fresh &= seen & timely;
        }
        fresh == 1
    }

    /// Processes one received CAN frame at time `now_us` (microseconds,
    /// monotonic). For a binding of another transport every frame is
    /// unknown: use the transport's link
    /// ([`MavlinkLink`](super::MavlinkLink),
    /// [`DroneCanLink`](super::DroneCanLink)).
    pub fn process(&mut self, frame: &Frame, now_us: u64) -> Output {
        self.stats.frames = self.stats.frames.wrapping_add(1);
        let m = match self.spec.transport {
            Transport::Can => self.message_of(frame.key()),
            _ => None,
        };
        let Some(m) = m else {
            let forwarded = self.unknown();
            return Output {
                frame: forwarded.then_some(*frame),
                event: Event::Unknown { forwarded },
            };
        };
        let mut data = *frame.padded();
        let (event, forward) = self.step(
            m,
            frame.id(),
            &mut data,
            frame.len() as usize,
            frame.is_remote(),
            now_us,
        );
        // `step` compares the bytes before and after the rewrite, the
        // gateway's own counter and the checksum included, so its
        // `rewritten` is whether this frame differs from the received one.
        let mut out = *frame;
        out.set_padded(data);
        Output {
            frame: (forward != Forward::Dropped).then_some(out),
            event,
        }
    }

    /// Processes one message of a MAVLink or DroneCAN binding received at
    /// `now_us`: `key` is the message ID (MAVLink) or the data type ID
    /// (DroneCAN), `payload[..len]` the received payload (MAVLink 2: zero
    /// extended to the message's full length, as the protocol defines), the
    /// rest of `payload` zero. A command message is rewritten in place; the
    /// caller sends `payload` on with the transport's framing
    /// ([`Forward::Rewritten`]), the received bytes as they came
    /// ([`Forward::Unchanged`]), or nothing ([`Forward::Dropped`]).
    ///
    /// This is the same step as [`process`](Gateway::process): one path
    /// from fields to the table's row for every transport.
    pub fn process_message(
        &mut self,
        key: u32,
        payload: &mut [u8; MAX_MESSAGE_LEN],
        len: usize,
        now_us: u64,
    ) -> MessageOutput {
        self.stats.frames = self.stats.frames.wrapping_add(1);
        let m = match self.spec.transport {
            Transport::Can => None,
            _ => self.message_of(key),
        };
        let Some(m) = m else {
            let forwarded = self.unknown();
            return MessageOutput {
                forward: if forwarded {
                    Forward::Unchanged
                } else {
                    Forward::Dropped
                },
                event: Event::Unknown { forwarded },
            };
        };
        let (event, forward) = self.step(m, key, payload, len, false, now_us);
        MessageOutput { forward, event }
    }

    /// Whether the binding names the message `key` (a link's question).
    pub(crate) fn binding_has(&self, key: u32) -> bool {
        self.message_of(key).is_some()
    }

    /// Whether message `key` from `from` is blocked
    /// ([`BindingSpec::blocked`]: from the controller's side only); counts
    /// it (as a frame, and as rejected) when it is.
    pub(crate) fn blocks(&mut self, key: u32, from: super::Side) -> bool {
        let blocked = from == super::Side::Controller && self.spec.blocked.contains(&key);
        if blocked {
            self.stats.frames = self.stats.frames.wrapping_add(1);
            self.stats.rejected = self.stats.rejected.wrapping_add(1);
        }
        blocked
    }

    /// A frame a link could not give the gateway as a message (not of the
    /// transport's message kind): counted as unknown; whether the binding
    /// forwards it.
    pub(crate) fn pass_unknown(&mut self) -> bool {
        self.stats.frames = self.stats.frames.wrapping_add(1);
        self.unknown()
    }

    /// A MAVLink frame whose CRC could not be checked or whose payload is
    /// longer than its definition: refused (counted as rejected) when it is
    /// a binding message, otherwise unknown. Whether it is sent on.
    pub(crate) fn pass_unchecked(&mut self, key: u32) -> bool {
        self.stats.frames = self.stats.frames.wrapping_add(1);
        if self.binding_has(key) {
            self.stats.rejected = self.stats.rejected.wrapping_add(1);
            false
        } else {
            self.unknown()
        }
    }

    /// Counts an unknown frame or message; whether the binding forwards it.
    fn unknown(&mut self) -> bool {
        self.stats.unknown = self.stats.unknown.wrapping_add(1);
        self.spec.options & OPT_PASS_UNKNOWN != 0
    }

    /// One frame or message of binding message `m` (`data[..len]` its
    /// payload, zero past it): takes its signals and, for the command
    /// message, steps the shield and rewrites `data`.
    fn step<const N: usize>(
        &mut self,
        m: usize,
        id: u32,
        data: &mut [u8; N],
        len: usize,
        remote: bool,
        now_us: u64,
    ) -> (Event, Forward) {
        let msg = self.spec.messages[m];
        // A checksum exists on CAN messages only (checked at load), whose
        // data is exactly eight bytes.
        let checksum_ok = |data: &[u8; N]| {
            msg.checksum.is_none_or(|c| {
                <&[u8; 8]>::try_from(&data[..]).is_ok_and(|d| c.verify(id, d, len as u8))
            })
        };
        let mut intact = !remote && len >= msg.len as usize && checksum_ok(data);
        // A NaN in a float field of the message is no value. (CAN has no
        // float fields, checked at load: the loop is skipped on a table
        // constant, which keeps the CAN frame path as it was.)
        if self.spec.transport != Transport::Can {
            for s in self.spec.signals.iter() {
                intact &= !(s.message as usize == m && s.layout.is_nan(&data[..]));
            }
        }
        let accepted = match msg.counter {
            Some(
                c @ CounterSpec {
                    mode: CounterMode::Check { max_gap },
                    ..
                },
            ) => intact && self.check_counter(m, &c, max_gap, &data[..]),
            _ => intact,
        };
        if accepted {
            for (i, s) in self.spec.signals.iter().enumerate() {
                if s.message as usize == m {
                    self.values[i] = s.layout.decode(&data[..]);
                    self.stamp[i] = now_us;
                    self.seen |= 1 << i;
                }
            }
        } else {
            self.stats.rejected = self.stats.rejected.wrapping_add(1);
        }
        if m != self.spec.command.message as usize || remote {
            let event = Event::Observation {
                message: m as u8,
                accepted,
            };
            return (event, Forward::Unchanged);
        }
        self.command(id, data, len, &msg, accepted, now_us)
    }

    /// The counter check of [`CounterMode::Check`] on an intact frame of
    /// message `m` (right length, right checksum): whether it is accepted.
    ///
    /// Reasoning. The counter is the only part of a frame that tells a
    /// new frame from an old one: a sender that hangs but keeps
    /// transmitting its last frame (or a bus replaying a recorded frame)
    /// produces frames with a right checksum. Let `c` be the reference
    /// (the counter of the last intact frame) and `c'` this frame's; the
    /// step `d = (c' - c) mod 2^len` is computed in wrapping arithmetic and
    /// masked to the field, so the wrap `2^len - 1 -> 0` is the step 1.
    ///
    /// * `d = 0`: the same counter again. Frozen or repeated: rejected.
    /// * `1 <= d <= max_gap`: the counter advanced; `d - 1` frames were
    ///   lost on the way (the binding says how many it tolerates).
    ///   Accepted.
    /// * `d > max_gap`: the counter went backwards (modulo `2^len` a small
    ///   step back is a large step forward) or jumped: a replayed or
    ///   delayed frame, or a restarted sender. Rejected.
    ///
    /// Every intact frame becomes the reference, accepted or not. So a
    /// frozen counter stays rejected for as long as it is frozen (the
    /// reference does not move), and the signals of the message age until
    /// they are stale and the shield is `OutOfModel`. A single replayed
    /// frame is rejected, and so is the genuine frame after it (it is out
    /// of the window of the replayed one); the one after that is accepted
    /// again. A lost frame or a restarted sender costs one rejected frame
    /// instead of up to `2^len` (had the reference stayed at the last
    /// accepted frame, every frame would be rejected until the counter came
    /// round to the old window). A sender that replays a whole recorded
    /// sequence in order is not detected: a checksum and a counter are no
    /// authentication.
    ///
    /// The first intact frame after start has no reference and is
    /// accepted. The check costs the same instructions for every frame.
    fn check_counter(&mut self, m: usize, c: &CounterSpec, max_gap: u8, data: &[u8]) -> bool {
        let bits = (c.layout.len as u32).clamp(1, 32);
        let mask = u32::MAX >> (32 - bits);
        let value = (c.layout.extract(data) as u32) & mask;
        let bit = 1u32 << (m as u32 % 32);
        let seen = self.counter_seen & bit != 0;
        let reference = self.last_counter.get(m).copied().unwrap_or(0);
        let step = value.wrapping_sub(reference) & mask;
        let advanced = (step >= 1) & (step <= max_gap as u32);
        if let Some(r) = self.last_counter.get_mut(m) {
            *r = value;
        }
        self.counter_seen |= bit;
        !seen | advanced
    }

    /// One model step on a command frame or message (`data[..len]`).
    fn command<const N: usize>(
        &mut self,
        id: u32,
        data: &mut [u8; N],
        len: usize,
        msg: &super::MessageSpec,
        accepted: bool,
        now_us: u64,
    ) -> (Event, Forward) {
        self.stats.commands = self.stats.commands.wrapping_add(1);
        let all_seen = self.spec.signals.len() as u32;
        let all_seen = if all_seen >= 32 {
            u32::MAX
        } else {
            (1u32 << all_seen) - 1
        };
        self.started |= self.seen & all_seen == all_seen;
        let fresh = self.all_fresh(now_us);

        // The one path from signals to the table: the variables' values,
        // then the table's own encoder (constant time, `crate::encoder`),
        // which gives `S` for a valuation that is no row. The binding has
        // exactly the encoder's variables (checked at load).
        let mut values = [0i32; MAX_VARIABLES];
        variable_values(&self.spec, &self.values, &mut values);
        let table = self.shield.table();
        let n = self.spec.variables.len();
        let row = table.encode(values.get(..n).unwrap_or(&values));
        let known = (fresh & (row < table.num_states())) as u32;
        let state = crate::bytes::select(known, row, NO_STATE);
        if self.started {
            if fresh && self.stale_episode && self.spec.options & OPT_RESET_ON_RECOVERY != 0 {
                self.shield.reset();
            }
            self.stale_episode = !fresh;
            // A stale observation is an index the table does not have: the
            // shield becomes OutOfModel (sticky until reset).
            self.shield.observe(state);
        }

        let c = &self.spec.command;
        let k = self.shield.table().num_actions();
        // A NaN command (float field) proposes nothing: like an unreadable
        // frame it is classified as `K`, which the shield replaces.
        let proposed = if accepted && !c.layout.is_nan(&data[..]) {
            c.classify(&data[..]).unwrap_or(k as u8)
        } else {
            k as u8
        };
        let decision = self.shield.filter(proposed as u32);

        // A command frame shorter than its message is dropped: rebuilding it
        // would invent the missing bytes, and a zero byte is a command of its
        // own (a zero acceleration limit can mean -15 m/s², a zero counter
        // breaks the receiver's sequence). The step above still happened, so
        // the shield saw the state; the actuator sees no command and its own
        // timeout takes over. Rewrites are made on top of the received
        // frame's bytes: every signal the action does not set keeps the
        // controller's value.
        let short = len < msg.len as usize;
        let before = *data;
        let own_counter = msg.counter.filter(|c| c.mode == CounterMode::Own);
        let rewrite = decision.intervened || own_counter.is_some();
        if decision.intervened {
            c.write_action(&mut data[..], decision.action);
        }
        if let Some(counter) = own_counter {
            if !short {
                counter.layout.insert(&mut data[..], self.counter as u64);
                self.counter = self.counter.wrapping_add(1);
            }
        }
        if rewrite {
            if let Some(cs) = &msg.checksum {
                if let Ok(d) = <&mut [u8; 8]>::try_from(&mut data[..]) {
                    cs.apply(id, d, len as u8);
                }
            }
        }
        // (A short frame was counted as rejected by `step`.)
        let rewritten = !short && *data != before;
        let forward = if short {
            Forward::Dropped
        } else if rewritten {
            Forward::Rewritten
        } else {
            Forward::Unchanged
        };

        let verdict = decision.verdict();
        self.stats.interventions = self
            .stats
            .interventions
            .wrapping_add(decision.intervened as u32);
        self.stats.not_safe = self
            .stats
            .not_safe
            .wrapping_add((verdict != Verdict::Safe) as u32);
        self.stats.stale = self.stats.stale.wrapping_add(!fresh as u32);
        let event = Event::Command(CommandEvent {
            proposed,
            action: decision.action,
            intervened: decision.intervened,
            rewritten,
            verdict,
            fresh,
            values,
            state,
        });
        (event, forward)
    }
}
