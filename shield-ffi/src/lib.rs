//! # shield-ffi
//!
//! The C interface of [`shield_core`]: a static library (`libshield_ffi.a`)
//! and its header `include/shield.h`, generated from this file by cbindgen
//! (`cargo xtask ffi --bless`; `cargo xtask ffi` fails when the checked-in
//! header differs from the generated one).
//!
//! * **No allocation.** The caller provides both the table bytes and the
//!   storage of the running shield, a [`ShieldHandle`] of the fixed size
//!   [`SHIELD_HANDLE_SIZE`] bytes (8-byte aligned). The table bytes must
//!   stay valid and unchanged while the handle is used (on a
//!   microcontroller: a table in flash, or a `static const` array); the
//!   handle must not be moved or copied after [`shield_load`] (a copied
//!   handle is refused with [`ShieldStatus::HandleMoved`]).
//! * **No panics across the boundary.** Every function checks its pointers
//!   and lengths and returns a [`ShieldStatus`]; nothing indexes a slice in
//!   a way that can panic on bad input. On bare metal the library carries a
//!   `#[panic_handler]` (feature `panic-handler`, on by default, only for
//!   `target_os = "none"`); hosted builds keep std's.
//! * **The same decisions as the Rust API.** Every call is one call of
//!   [`Shield`]: an out-of-range state, a valuation of the wrong length or
//!   one that cannot be read makes the shield `OutOfModel` until
//!   [`shield_reset`], as [`Shield::observe`] and
//!   [`Shield::observe_valuation`] do for an unknown state, and the
//!   function reports why in its status. `cargo xtask ffi` runs the same
//!   scenario through the C test program on the host and under QEMU
//!   (Cortex-M4F and M3) and compares every line with the Rust API's.
//!
//! Not thread-safe: a handle is used by one thread (or interrupt level) at
//! a time.
#![no_std]

#[cfg(not(target_os = "none"))]
extern crate std;

use core::ffi::c_char;
use core::mem::{align_of, size_of};
use core::ptr::{self, addr_of, addr_of_mut};

use shield_core::encoder::MAX_ENCODER_VARIABLES;
use shield_core::{Mode, Shield, Table, TableError, Verdict};

/// Size in bytes of the storage a [`ShieldHandle`] occupies, on every
/// target (32-bit MCUs and 64-bit hosts alike; a compile-time assertion
/// checks that the running shield fits).
pub const SHIELD_HANDLE_SIZE: usize = 1024;

/// [`SHIELD_HANDLE_SIZE`] in 8-byte words (the element count of
/// [`ShieldHandle`]'s storage array).
pub const SHIELD_HANDLE_WORDS: usize = 128;

/// Caller-allocated storage of a running shield: a validated view of the
/// table and the shield's state. Declare one (static storage, or on the
/// stack zero-initialised: `ShieldHandle h = {{0}};`), pass its address to
/// [`shield_load`], and do not move or copy it afterwards. Its contents are
/// private.
#[repr(C)]
pub struct ShieldHandle {
    /// Opaque storage; 8-byte aligned through its element type.
    _opaque: [u64; SHIELD_HANDLE_WORDS],
}

impl ShieldHandle {
    /// An unloaded handle (all zero), for Rust callers of the interface.
    pub const fn new() -> Self {
        ShieldHandle {
            _opaque: [0; SHIELD_HANDLE_WORDS],
        }
    }
}

impl Default for ShieldHandle {
    fn default() -> Self {
        Self::new()
    }
}

/// The result of every function of the interface.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShieldStatus {
    /// Success.
    Ok = 0,
    /// A required pointer argument is NULL.
    NullPointer = 1,
    /// The handle is not loaded: [`shield_load`] has not succeeded on it
    /// (or failed last).
    NotLoaded = 2,
    /// The handle was moved or copied after [`shield_load`]; load it again
    /// where it stays.
    HandleMoved = 3,
    /// The handle is not 8-byte aligned.
    Misaligned = 4,
    /// A length is too large to be an object size.
    InvalidLength = 5,
    /// The table bytes overlap the handle's storage.
    Overlap = 6,
    /// The observed state index is not a state of the table (`>=`
    /// `num_states`): the shield is `OutOfModel` until [`shield_reset`].
    StateOutOfRange = 7,
    /// The valuation has a different number of values than the table's
    /// encoder has variables: the shield is `OutOfModel` until
    /// [`shield_reset`].
    ValuationLength = 8,
    /// The valuation is out of a variable's range or no reachable state of
    /// the model: the shield is `OutOfModel` until [`shield_reset`].
    UnknownValuation = 9,
    /// The action is not an action of the table (`>= num_actions`). For
    /// [`shield_filter`] the decision is still written: the proposal is
    /// refused and replaced following the fail-safe action's order.
    ActionOutOfRange = 10,
    /// The mode is neither [`ShieldMode::Enforce`] nor
    /// [`ShieldMode::MonitorOnly`]; the mode is unchanged.
    InvalidMode = 11,
    /// Table rejected: fewer bytes than the header or its body length say.
    TableTruncated = 32,
    /// Table rejected: more bytes after the table than its header accounts for.
    TableTrailingBytes = 33,
    /// Table rejected: the first four bytes are not `SHLD`.
    TableBadMagic = 34,
    /// Table rejected: a format version this library does not read.
    TableUnsupportedVersion = 35,
    /// Table rejected: an unknown flag bit is set.
    TableUnsupportedFlags = 36,
    /// Table rejected: the header's CRC-32 does not match.
    TableHeaderCrc = 37,
    /// Table rejected: the body's CRC-32 does not match.
    TableBodyCrc = 38,
    /// Table rejected: the body is not a valid encoding.
    TableMalformed = 39,
    /// Table rejected: the flags and the optional sections disagree.
    TableSectionMismatch = 40,
    /// Table rejected: a dimension is zero, too large or inconsistent.
    TableBadDimensions = 41,
    /// Table rejected: a stored index is out of range.
    TableIndexOutOfRange = 42,
    /// Table rejected: the action-mask dictionary is invalid.
    TableBadMask = 43,
    /// Table rejected: a fallback entry or preference order is invalid.
    TableBadFallback = 44,
    /// Table rejected: a bad DFA state allows actions.
    TableBadState = 45,
    /// Table rejected: a precomputed step record is inconsistent.
    TableBadStep = 46,
    /// Table rejected: the state encoder is malformed.
    TableBadEncoder = 47,
    /// Table rejected for a reason this interface has no code for (a
    /// signature or security check of a newer shield-core).
    TableOther = 63,
}

impl ShieldStatus {
    /// The status of a loader error.
    pub fn of_table_error(e: TableError) -> ShieldStatus {
        match e {
            TableError::Truncated => ShieldStatus::TableTruncated,
            TableError::TrailingBytes => ShieldStatus::TableTrailingBytes,
            TableError::BadMagic => ShieldStatus::TableBadMagic,
            TableError::UnsupportedVersion(_) => ShieldStatus::TableUnsupportedVersion,
            TableError::UnsupportedFlags(_) => ShieldStatus::TableUnsupportedFlags,
            TableError::HeaderCrc => ShieldStatus::TableHeaderCrc,
            TableError::BodyCrc => ShieldStatus::TableBodyCrc,
            TableError::Malformed => ShieldStatus::TableMalformed,
            TableError::SectionMismatch => ShieldStatus::TableSectionMismatch,
            TableError::BadDimensions => ShieldStatus::TableBadDimensions,
            TableError::IndexOutOfRange => ShieldStatus::TableIndexOutOfRange,
            TableError::BadMask => ShieldStatus::TableBadMask,
            TableError::BadFallback => ShieldStatus::TableBadFallback,
            TableError::BadState => ShieldStatus::TableBadState,
            TableError::BadStep => ShieldStatus::TableBadStep,
            TableError::BadEncoder => ShieldStatus::TableBadEncoder,
            _ => ShieldStatus::TableOther,
        }
    }

    /// A NUL-terminated, human-readable name of the status.
    pub fn name(self) -> &'static core::ffi::CStr {
        match self {
            ShieldStatus::Ok => c"ok",
            ShieldStatus::NullPointer => c"null pointer",
            ShieldStatus::NotLoaded => c"handle not loaded",
            ShieldStatus::HandleMoved => c"handle moved or copied after loading",
            ShieldStatus::Misaligned => c"handle not 8-byte aligned",
            ShieldStatus::InvalidLength => c"length too large",
            ShieldStatus::Overlap => c"table bytes overlap the handle",
            ShieldStatus::StateOutOfRange => c"state out of range",
            ShieldStatus::ValuationLength => c"valuation of the wrong length",
            ShieldStatus::UnknownValuation => c"valuation of no reachable state",
            ShieldStatus::ActionOutOfRange => c"action out of range",
            ShieldStatus::InvalidMode => c"invalid mode",
            ShieldStatus::TableTruncated => c"table is truncated",
            ShieldStatus::TableTrailingBytes => c"unexpected bytes after the table",
            ShieldStatus::TableBadMagic => c"not a shield table (bad magic)",
            ShieldStatus::TableUnsupportedVersion => c"unsupported table format version",
            ShieldStatus::TableUnsupportedFlags => c"unsupported table flags",
            ShieldStatus::TableHeaderCrc => c"header checksum mismatch",
            ShieldStatus::TableBodyCrc => c"body checksum mismatch",
            ShieldStatus::TableMalformed => c"malformed table body",
            ShieldStatus::TableSectionMismatch => c"flags and optional sections disagree",
            ShieldStatus::TableBadDimensions => c"table dimensions are inconsistent",
            ShieldStatus::TableIndexOutOfRange => c"an index in the table is out of range",
            ShieldStatus::TableBadMask => c"invalid action-mask dictionary",
            ShieldStatus::TableBadFallback => c"invalid fallback table",
            ShieldStatus::TableBadState => c"a bad DFA state allows actions",
            ShieldStatus::TableBadStep => c"a step record disagrees with the DFA and masks",
            ShieldStatus::TableBadEncoder => c"the state encoder is malformed",
            ShieldStatus::TableOther => c"table rejected",
        }
    }
}

/// The shield's verdict about the current product state
/// ([`shield_core::Verdict`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShieldVerdict {
    /// Inside the winning region (enforcing) or no bad prefix seen
    /// (monitoring).
    Safe = 0,
    /// Outside the winning region / a bad prefix was read: the fail-safe
    /// action goes out.
    Violated = 1,
    /// Nothing observed yet, or an unknown state was observed (until
    /// [`shield_reset`]): the fail-safe action goes out.
    OutOfModel = 2,
}

impl From<Verdict> for ShieldVerdict {
    fn from(v: Verdict) -> Self {
        match v {
            Verdict::Safe => ShieldVerdict::Safe,
            Verdict::Violated => ShieldVerdict::Violated,
            _ => ShieldVerdict::OutOfModel,
        }
    }
}

/// Whether the shield enforces or only watches ([`shield_core::Mode`]),
/// the values [`shield_set_mode`] accepts.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShieldMode {
    /// Unsafe proposals are replaced (post-posed shield); the initial mode.
    Enforce = 0,
    /// Proposals that are actions pass unchanged; only verdicts are computed.
    MonitorOnly = 1,
}

/// The outcome of [`shield_filter`] ([`shield_core::Decision`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShieldDecision {
    /// The action to execute.
    pub action: u32,
    /// Whether `action` differs from the proposal.
    pub intervened: bool,
    /// The verdict for the state in which the decision was made.
    pub verdict: ShieldVerdict,
}

/// The dimensions of a loaded table ([`shield_info`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShieldInfo {
    /// Abstract states `S`: [`shield_observe_index`] takes `0..S`.
    pub num_states: u32,
    /// Actions `K` (at most 32): bit `a` of an allowed mask is action `a`.
    pub num_actions: u32,
    /// Variables of the state encoder: the length
    /// [`shield_observe_valuation`] wants.
    pub num_variables: u32,
    /// DFA states `Q` of the safety automaton.
    pub dfa_states: u32,
    /// The table's fail-safe action.
    pub fail_safe: u32,
}

/// `"SHFI"`: marks a loaded handle.
const MAGIC: u32 = u32::from_le_bytes(*b"SHFI");

/// What a [`ShieldHandle`] holds once loaded. `repr(C)` puts `magic` and
/// `this` first, so that they can be read before anything is known about
/// the rest.
#[repr(C)]
struct Inner {
    /// [`MAGIC`] when loaded, 0 otherwise.
    magic: u32,
    /// The handle's own address when it was loaded: a moved or copied
    /// handle (whose `shield` would point into the old storage) is refused.
    this: *const Inner,
    /// The validated view of the caller's table bytes.
    table: Table<'static>,
    /// The running shield; its table reference points at `table` above.
    shield: Shield<'static, 'static>,
}

const _: () = assert!(size_of::<Inner>() <= size_of::<ShieldHandle>());
const _: () = assert!(align_of::<Inner>() <= align_of::<ShieldHandle>());
const _: () = assert!(size_of::<ShieldHandle>() == SHIELD_HANDLE_SIZE);
const _: () = assert!(SHIELD_HANDLE_WORDS * 8 == SHIELD_HANDLE_SIZE);

/// The loaded state of `handle`, or why there is none. Forms no reference:
/// the caller projects the field it needs.
fn loaded(handle: *const ShieldHandle) -> Result<*mut Inner, ShieldStatus> {
    if handle.is_null() {
        return Err(ShieldStatus::NullPointer);
    }
    if !handle.is_aligned() {
        return Err(ShieldStatus::Misaligned);
    }
    let inner = handle as *mut Inner;
    // SAFETY: `handle` is non-null and aligned, and by the contract of every
    // function points to SHIELD_HANDLE_SIZE bytes of storage the caller
    // owns; `Inner` fits in it (assertion above). `magic` and `this` are
    // the first fields of the `repr(C)` `Inner`, plain integers/pointers for
    // which every bit pattern is valid, read by value (no reference formed).
    let (magic, this) = unsafe {
        (
            ptr::read(addr_of!((*inner).magic)),
            ptr::read(addr_of!((*inner).this)),
        )
    };
    if magic != MAGIC {
        Err(ShieldStatus::NotLoaded)
    } else if !ptr::eq(this, inner) {
        Err(ShieldStatus::HandleMoved)
    } else {
        Ok(inner)
    }
}

/// The shield of a loaded handle, for reading.
///
/// # Safety
/// `inner` comes from [`loaded`] and the handle is not being mutated.
unsafe fn shield_ref<'h>(inner: *mut Inner) -> &'h Shield<'static, 'static> {
    // SAFETY: `loaded` found the magic and the handle's own address, which
    // only `shield_load` writes after initialising `table` and `shield`;
    // only the `shield` field is borrowed, so the shared borrows the shield
    // holds of `table` stay valid.
    unsafe { &*addr_of!((*inner).shield) }
}

/// The shield of a loaded handle, for updating.
///
/// # Safety
/// `inner` comes from [`loaded`] on a handle passed as mutable, used by no
/// one else during the call.
unsafe fn shield_mut<'h>(inner: *mut Inner) -> &'h mut Shield<'static, 'static> {
    // SAFETY: as `shield_ref`; the exclusive borrow covers the `shield`
    // field only, never `table`, which the shield borrows shared.
    unsafe { &mut *addr_of_mut!((*inner).shield) }
}

/// Writes `value` to the caller's `out` (any alignment).
///
/// # Safety
/// `out` is non-null and points to writable storage for a `T`.
unsafe fn put<T>(out: *mut T, value: T) {
    // SAFETY: the caller checked `out` for null; the function contracts
    // require it to point to writable storage of a `T`. `write_unaligned`
    // needs no alignment, so a misaligned C pointer cannot cause UB.
    unsafe { ptr::write_unaligned(out, value) }
}

/// Returns the status of a `Result` of the checks.
fn status(r: Result<ShieldStatus, ShieldStatus>) -> ShieldStatus {
    match r {
        Ok(s) | Err(s) => s,
    }
}

/// Loads and validates the table `table[0..len]` (exactly one table: what
/// `shieldc compile` wrote) into `handle`, with a fresh shield in enforcing
/// mode that has observed nothing yet (verdict `OutOfModel`).
///
/// Validation is complete (header, CRCs, version, every index bound), in
/// time proportional to the table, without allocation. On failure the
/// handle is left not loaded (unless `handle` is NULL, misaligned or the
/// table overlaps it: then it is not touched) and the status names the
/// loader's reason (`SHIELD_STATUS_TABLE_*`).
///
/// # Safety
/// `handle` is NULL or points to a writable [`ShieldHandle`]; `table` is
/// NULL or points to `len` readable bytes, which stay valid and unchanged
/// until the handle is no longer used.
#[no_mangle]
pub unsafe extern "C" fn shield_load(
    table: *const u8,
    len: usize,
    handle: *mut ShieldHandle,
) -> ShieldStatus {
    if handle.is_null() {
        return ShieldStatus::NullPointer;
    }
    if !handle.is_aligned() {
        return ShieldStatus::Misaligned;
    }
    if !table.is_null() && len <= isize::MAX as usize {
        let (t0, t1) = (table as usize, (table as usize).saturating_add(len));
        let (h0, h1) = (handle as usize, handle as usize + SHIELD_HANDLE_SIZE);
        if t0 < h1 && h0 < t1 {
            return ShieldStatus::Overlap;
        }
    }
    // SAFETY: `handle` is non-null, aligned, and points to a writable
    // ShieldHandle (contract), which the table bytes do not overlap
    // (checked above, or `table` is NULL / `len` invalid and never read).
    // All-zero bytes are a valid ShieldHandle; `magic == 0` marks it not
    // loaded until the end of this function.
    unsafe { ptr::write_bytes(handle, 0, 1) };
    if table.is_null() {
        return ShieldStatus::NullPointer;
    }
    if len > isize::MAX as usize {
        return ShieldStatus::InvalidLength;
    }
    // SAFETY: `table` is non-null and points to `len <= isize::MAX`
    // readable bytes (u8: any alignment) that stay valid and unchanged while
    // the handle is used (contract). The `'static` lifetime is that
    // contract: nothing in this library keeps the slice past the handle's
    // use, and every later call goes through `loaded`.
    let bytes: &'static [u8] = unsafe { core::slice::from_raw_parts(table, len) };
    let parsed = match Table::from_bytes(bytes) {
        Ok(t) => t,
        Err(e) => return ShieldStatus::of_table_error(e),
    };
    let inner = handle as *mut Inner;
    // SAFETY: `inner` is the caller's aligned, writable, zeroed storage,
    // large enough for `Inner` (compile-time assertions). Each field is
    // written through a raw projection (no reference to the uninitialised
    // whole). `table` is written first; the shield then borrows it where it
    // lives in the handle, for as long as the handle is loaded (`'static`
    // here: the handle's contract says it is not moved, which `this`
    // checks); `magic` is written last, so `loaded` sees a complete state.
    unsafe {
        ptr::write(addr_of_mut!((*inner).this), inner as *const Inner);
        ptr::write(addr_of_mut!((*inner).table), parsed);
        let table_ref: &'static Table<'static> = &*addr_of!((*inner).table);
        ptr::write(addr_of_mut!((*inner).shield), Shield::new(table_ref));
        ptr::write(addr_of_mut!((*inner).magic), MAGIC);
    }
    ShieldStatus::Ok
}

/// Back to the initial state with nothing observed (clears the sticky
/// `OutOfModel`); the mode is kept ([`Shield::reset`]).
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed).
#[no_mangle]
pub unsafe extern "C" fn shield_reset(handle: *mut ShieldHandle) -> ShieldStatus {
    status(loaded(handle).map(|inner| {
        // SAFETY: `inner` comes from `loaded` on the caller's mutable handle.
        unsafe { shield_mut(inner) }.reset();
        ShieldStatus::Ok
    }))
}

/// Sets the mode: `SHIELD_MODE_ENFORCE` (0) or `SHIELD_MODE_MONITOR_ONLY`
/// (1); the state is kept ([`Shield::set_mode`]). Any other value:
/// `SHIELD_STATUS_INVALID_MODE`, mode unchanged.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed).
#[no_mangle]
pub unsafe extern "C" fn shield_set_mode(handle: *mut ShieldHandle, mode: u32) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        let mode = match mode {
            m if m == ShieldMode::Enforce as u32 => Mode::Enforce,
            m if m == ShieldMode::MonitorOnly as u32 => Mode::MonitorOnly,
            _ => return Err(ShieldStatus::InvalidMode),
        };
        // SAFETY: `inner` comes from `loaded` on the caller's mutable handle.
        unsafe { shield_mut(inner) }.set_mode(mode);
        Ok(ShieldStatus::Ok)
    }))
}

/// Observes abstract state `state` (a row of the table, `0..num_states`):
/// [`Shield::observe`]. A state `>= num_states` makes the shield
/// `OutOfModel` until [`shield_reset`], as in Rust, and returns
/// `SHIELD_STATUS_STATE_OUT_OF_RANGE`.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed).
#[no_mangle]
pub unsafe extern "C" fn shield_observe_index(
    handle: *mut ShieldHandle,
    state: u32,
) -> ShieldStatus {
    status(loaded(handle).map(|inner| {
        // SAFETY: `inner` comes from `loaded` on the caller's mutable handle.
        let shield = unsafe { shield_mut(inner) };
        shield.observe(state);
        if state < shield.table().num_states() {
            ShieldStatus::Ok
        } else {
            ShieldStatus::StateOutOfRange
        }
    }))
}

/// Observes the valuation `values[0..n]` of the model's variables (one per
/// variable of the table's encoder, in order; see [`ShieldInfo`]):
/// [`Shield::observe_valuation`]. A valuation out of range or of no
/// reachable state (`SHIELD_STATUS_UNKNOWN_VALUATION`), of the wrong
/// length (`SHIELD_STATUS_VALUATION_LENGTH`, `values` not read) or NULL
/// (`SHIELD_STATUS_NULL_POINTER`) makes the shield `OutOfModel` until
/// [`shield_reset`].
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `values` is NULL or points to `n` readable `int32_t`.
#[no_mangle]
pub unsafe extern "C" fn shield_observe_valuation(
    handle: *mut ShieldHandle,
    values: *const i32,
    n: usize,
) -> ShieldStatus {
    status(loaded(handle).map(|inner| {
        // SAFETY: `inner` comes from `loaded` on the caller's mutable handle.
        let shield = unsafe { shield_mut(inner) };
        let table = shield.table();
        let vars = table.encoder().num_variables();
        if values.is_null() || n != vars || n > MAX_ENCODER_VARIABLES {
            // What the Rust API observes for a valuation it cannot use:
            // the lost row (`observe` clamps to `S`).
            shield.observe(u32::MAX);
            return if values.is_null() {
                ShieldStatus::NullPointer
            } else {
                ShieldStatus::ValuationLength
            };
        }
        let mut buf = [0i32; MAX_ENCODER_VARIABLES];
        for (i, slot) in buf.iter_mut().take(n).enumerate() {
            // SAFETY: `values` is non-null and points to `n` readable
            // int32_t (contract), `i < n`; `read_unaligned` needs no
            // alignment.
            *slot = unsafe { ptr::read_unaligned(values.add(i)) };
        }
        let vals = buf.get(..n).unwrap_or(&[]);
        let known = table.row_of(vals).is_some();
        shield.observe_valuation(vals);
        if known {
            ShieldStatus::Ok
        } else {
            ShieldStatus::UnknownValuation
        }
    }))
}

/// Writes the actions allowed now (pre-emptive shield) to `*mask`: bit `a`
/// set iff action `a` is allowed ([`Shield::allowed`]); 0 when the state is
/// unknown or outside the winning region.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `mask` is NULL or points to a writable `uint32_t`.
#[no_mangle]
pub unsafe extern "C" fn shield_allowed_mask(
    handle: *const ShieldHandle,
    mask: *mut u32,
) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        if mask.is_null() {
            return Err(ShieldStatus::NullPointer);
        }
        // SAFETY: `inner` comes from `loaded`; the handle is only read.
        let bits = unsafe { shield_ref(inner) }.allowed().bits();
        // SAFETY: `mask` is non-null and writable (contract).
        unsafe { put(mask, bits) };
        Ok(ShieldStatus::Ok)
    }))
}

/// Writes whether `action` is allowed now to `*allowed`. An `action >=
/// num_actions` is never allowed: `*allowed = false` and
/// `SHIELD_STATUS_ACTION_OUT_OF_RANGE`.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `allowed` is NULL or points to a writable `bool`.
#[no_mangle]
pub unsafe extern "C" fn shield_allowed(
    handle: *const ShieldHandle,
    action: u32,
    allowed: *mut bool,
) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        if allowed.is_null() {
            return Err(ShieldStatus::NullPointer);
        }
        // SAFETY: `inner` comes from `loaded`; the handle is only read.
        let shield = unsafe { shield_ref(inner) };
        let in_range = action < shield.table().num_actions();
        let yes = in_range && shield.allowed().contains(action as u8);
        // SAFETY: `allowed` is non-null and writable (contract).
        unsafe { put(allowed, yes) };
        Ok(if in_range {
            ShieldStatus::Ok
        } else {
            ShieldStatus::ActionOutOfRange
        })
    }))
}

/// Post-posed shield: writes the decision for the proposal `proposed` to
/// `*decision` ([`Shield::filter`]): `proposed` when allowed, otherwise the
/// first allowed action in its fallback order, with nothing allowed the
/// table's fail-safe action. A `proposed >= num_actions` is refused and
/// replaced (the decision is written) and returns
/// `SHIELD_STATUS_ACTION_OUT_OF_RANGE`.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `decision` is NULL or points to a writable [`ShieldDecision`].
#[no_mangle]
pub unsafe extern "C" fn shield_filter(
    handle: *const ShieldHandle,
    proposed: u32,
    decision: *mut ShieldDecision,
) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        if decision.is_null() {
            return Err(ShieldStatus::NullPointer);
        }
        // SAFETY: `inner` comes from `loaded`; the handle is only read.
        let shield = unsafe { shield_ref(inner) };
        let d = shield.filter(proposed);
        let out = ShieldDecision {
            action: d.action as u32,
            intervened: d.intervened,
            verdict: d.verdict().into(),
        };
        // SAFETY: `decision` is non-null and writable (contract).
        unsafe { put(decision, out) };
        Ok(if proposed < shield.table().num_actions() {
            ShieldStatus::Ok
        } else {
            ShieldStatus::ActionOutOfRange
        })
    }))
}

/// Writes the verdict for the current state to `*verdict`
/// ([`Shield::verdict`]).
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `verdict` is NULL or points to a writable [`ShieldVerdict`].
#[no_mangle]
pub unsafe extern "C" fn shield_verdict(
    handle: *const ShieldHandle,
    verdict: *mut ShieldVerdict,
) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        if verdict.is_null() {
            return Err(ShieldStatus::NullPointer);
        }
        // SAFETY: `inner` comes from `loaded`; the handle is only read.
        let v = unsafe { shield_ref(inner) }.verdict().into();
        // SAFETY: `verdict` is non-null and writable (contract).
        unsafe { put(verdict, v) };
        Ok(ShieldStatus::Ok)
    }))
}

/// Writes the loaded table's dimensions to `*info`.
///
/// # Safety
/// `handle` is NULL or points to a [`ShieldHandle`] (loaded or zeroed);
/// `info` is NULL or points to a writable [`ShieldInfo`].
#[no_mangle]
pub unsafe extern "C" fn shield_info(
    handle: *const ShieldHandle,
    info: *mut ShieldInfo,
) -> ShieldStatus {
    status(loaded(handle).and_then(|inner| {
        if info.is_null() {
            return Err(ShieldStatus::NullPointer);
        }
        // SAFETY: `inner` comes from `loaded`; the handle is only read.
        let t = unsafe { shield_ref(inner) }.table();
        let out = ShieldInfo {
            num_states: t.num_states(),
            num_actions: t.num_actions(),
            num_variables: t.encoder().num_variables() as u32,
            dfa_states: t.dfa_states(),
            fail_safe: t.fail_safe() as u32,
        };
        // SAFETY: `info` is non-null and writable (contract).
        unsafe { put(info, out) };
        Ok(ShieldStatus::Ok)
    }))
}

/// A static, NUL-terminated description of a status code (any value:
/// `"unknown status"` for codes this library does not return). Never NULL.
#[no_mangle]
pub extern "C" fn shield_status_name(status: u32) -> *const c_char {
    status_of_code(status)
        .map_or(c"unknown status", ShieldStatus::name)
        .as_ptr()
}

/// The status with code `code`, if there is one.
pub fn status_of_code(code: u32) -> Option<ShieldStatus> {
    use ShieldStatus::*;
    const ALL: [ShieldStatus; 29] = [
        Ok,
        NullPointer,
        NotLoaded,
        HandleMoved,
        Misaligned,
        InvalidLength,
        Overlap,
        StateOutOfRange,
        ValuationLength,
        UnknownValuation,
        ActionOutOfRange,
        InvalidMode,
        TableTruncated,
        TableTrailingBytes,
        TableBadMagic,
        TableUnsupportedVersion,
        TableUnsupportedFlags,
        TableHeaderCrc,
        TableBodyCrc,
        TableMalformed,
        TableSectionMismatch,
        TableBadDimensions,
        TableIndexOutOfRange,
        TableBadMask,
        TableBadFallback,
        TableBadState,
        TableBadStep,
        TableBadEncoder,
        TableOther,
    ];
    ALL.into_iter().find(|s| *s as u32 == code)
}

/// The bare-metal panic handler of the static library. No function of the
/// interface panics on any input; this exists because a `no_std` static
/// library for `target_os = "none"` must name one. Disable the feature
/// `panic-handler` when linking the rlib into a Rust firmware with its own.
#[cfg(all(feature = "panic-handler", target_os = "none"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
