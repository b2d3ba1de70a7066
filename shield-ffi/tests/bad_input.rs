//! Every function of the C interface on bad input: NULL pointers, a
//! misaligned, unloaded, moved or overlapping handle, truncated and
//! corrupted tables, wrong-length valuations, out-of-range states, actions
//! and modes. Each gets its status code and none panics.

use core::ptr::null_mut;
use std::ptr::null;

use shield_ffi::*;

fn table() -> Vec<u8> {
    shield_core::example_table()
}

fn verdict(h: *const ShieldHandle) -> ShieldVerdict {
    let mut v = ShieldVerdict::Safe;
    // SAFETY: `h` is a live handle; `v` a live local.
    assert_eq!(unsafe { shield_verdict(h, &mut v) }, ShieldStatus::Ok);
    v
}

#[test]
fn handle_fits_and_is_documented_size() {
    assert_eq!(core::mem::size_of::<ShieldHandle>(), SHIELD_HANDLE_SIZE);
    assert_eq!(core::mem::align_of::<ShieldHandle>(), 8);
}

#[test]
fn null_pointers() {
    let bytes = table();
    let mut h = ShieldHandle::new();
    let hp: *mut ShieldHandle = &mut h;
    // SAFETY: every pointer is NULL or live.
    unsafe {
        assert_eq!(
            shield_load(null(), bytes.len(), hp),
            ShieldStatus::NullPointer
        );
        assert_eq!(
            shield_load(bytes.as_ptr(), bytes.len(), null_mut()),
            ShieldStatus::NullPointer
        );
        assert_eq!(
            shield_observe_index(null_mut(), 0),
            ShieldStatus::NullPointer
        );
        assert_eq!(shield_reset(null_mut()), ShieldStatus::NullPointer);
        assert_eq!(
            shield_load(bytes.as_ptr(), bytes.len(), hp),
            ShieldStatus::Ok
        );
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::Ok);
        assert_eq!(shield_filter(hp, 0, null_mut()), ShieldStatus::NullPointer);
        assert_eq!(shield_verdict(hp, null_mut()), ShieldStatus::NullPointer);
        assert_eq!(
            shield_allowed_mask(hp, null_mut()),
            ShieldStatus::NullPointer
        );
        assert_eq!(shield_allowed(hp, 0, null_mut()), ShieldStatus::NullPointer);
        assert_eq!(shield_info(hp, null_mut()), ShieldStatus::NullPointer);
        assert_eq!(verdict(hp), ShieldVerdict::Safe);
        // A NULL valuation cannot be read: out of the model, like an
        // unknown state.
        assert_eq!(
            shield_observe_valuation(hp, null(), 1),
            ShieldStatus::NullPointer
        );
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
    }
}

#[test]
fn unloaded_misaligned_moved_overlapping() {
    let bytes = table();
    let mut h = ShieldHandle::new();
    let hp: *mut ShieldHandle = &mut h;
    let mut v = ShieldVerdict::Safe;
    // SAFETY: every pointer is NULL, live, or (misaligned) rejected before use.
    unsafe {
        assert_eq!(shield_verdict(hp, &mut v), ShieldStatus::NotLoaded);
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::NotLoaded);
        let mut storage = [ShieldHandle::new(), ShieldHandle::new()];
        let odd = (storage.as_mut_ptr() as *mut u8).add(4) as *mut ShieldHandle;
        assert_eq!(
            shield_load(bytes.as_ptr(), bytes.len(), odd),
            ShieldStatus::Misaligned
        );
        assert_eq!(shield_observe_index(odd, 0), ShieldStatus::Misaligned);
        assert_eq!(
            shield_load(bytes.as_ptr(), bytes.len(), hp),
            ShieldStatus::Ok
        );
        // A copy of a loaded handle is refused.
        let copy = storage.as_mut_ptr();
        core::ptr::copy_nonoverlapping(hp, copy, 1);
        assert_eq!(shield_observe_index(copy, 0), ShieldStatus::HandleMoved);
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::Ok);
        // Table bytes inside the handle's storage.
        let inside = copy as *const u8;
        assert_eq!(shield_load(inside, 64, copy), ShieldStatus::Overlap);
        assert_eq!(
            shield_load(bytes.as_ptr(), usize::MAX, hp),
            ShieldStatus::InvalidLength
        );
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::NotLoaded);
    }
}

#[test]
fn truncated_and_corrupt_tables() {
    let bytes = table();
    let mut h = ShieldHandle::new();
    let hp: *mut ShieldHandle = &mut h;
    let load = |b: &[u8]| {
        // SAFETY: `b` is live for the call; the handle is not used after a
        // failed load except through the checks.
        unsafe { shield_load(b.as_ptr(), b.len(), hp) }
    };
    assert_eq!(load(&bytes[..10]), ShieldStatus::TableTruncated);
    assert_eq!(
        load(&bytes[..bytes.len() - 1]),
        ShieldStatus::TableTruncated
    );
    assert_eq!(load(&[]), ShieldStatus::TableTruncated);
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(load(&longer), ShieldStatus::TableTrailingBytes);
    let flipped = |i: usize| {
        let mut b = bytes.clone();
        b[i] ^= 1;
        b
    };
    assert_eq!(load(&flipped(0)), ShieldStatus::TableBadMagic);
    assert_eq!(load(&flipped(9)), ShieldStatus::TableHeaderCrc);
    assert_eq!(load(&flipped(40)), ShieldStatus::TableBodyCrc);
    // A signed header (valid CRC) claiming a body of almost 4 GiB, 64
    // bytes in all: its table length wraps to 64 on a 32-bit target (the
    // QEMU run of `cargo xtask ffi` checks that case); truncated everywhere.
    let mut header = shield_core::Header::parse(&bytes).unwrap();
    header.flags |= shield_core::header::flags::SIGNED;
    header.body_len = 0xffff_ffe0;
    let mut huge = bytes[..64].to_vec();
    huge[..shield_core::HEADER_LEN].copy_from_slice(&header.to_bytes());
    assert_eq!(load(&huge), ShieldStatus::TableTruncated);
    // SAFETY: the handle is live; the failed load left it unloaded.
    assert_eq!(unsafe { shield_reset(hp) }, ShieldStatus::NotLoaded);
}

#[test]
fn out_of_range_inputs() {
    let bytes = table();
    let mut h = ShieldHandle::new();
    let hp: *mut ShieldHandle = &mut h;
    let mut info = ShieldInfo {
        num_states: 0,
        num_actions: 0,
        num_variables: 0,
        dfa_states: 0,
        fail_safe: 0,
    };
    let mut d = ShieldDecision {
        action: 99,
        intervened: false,
        verdict: ShieldVerdict::Safe,
    };
    let mut yes = true;
    // SAFETY: every pointer is live.
    unsafe {
        assert_eq!(
            shield_load(bytes.as_ptr(), bytes.len(), hp),
            ShieldStatus::Ok
        );
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
        assert_eq!(shield_info(hp, &mut info), ShieldStatus::Ok);
        assert_eq!(
            (info.num_states, info.num_actions, info.num_variables),
            (2, 2, 1)
        );
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::Ok);
        assert_eq!(
            shield_allowed(hp, 2, &mut yes),
            ShieldStatus::ActionOutOfRange
        );
        assert!(!yes);
        assert_eq!(shield_allowed(hp, 0, &mut yes), ShieldStatus::Ok);
        assert!(yes);
        assert_eq!(shield_filter(hp, 2, &mut d), ShieldStatus::ActionOutOfRange);
        assert_eq!((d.action, d.intervened), (0, true));
        assert_eq!(shield_set_mode(hp, 2), ShieldStatus::InvalidMode);
        assert_eq!(
            shield_observe_valuation(hp, [0, 0].as_ptr(), 2),
            ShieldStatus::ValuationLength
        );
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
        assert_eq!(shield_reset(hp), ShieldStatus::Ok);
        assert_eq!(
            shield_observe_valuation(hp, [7].as_ptr(), 1),
            ShieldStatus::UnknownValuation
        );
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
        assert_eq!(shield_reset(hp), ShieldStatus::Ok);
        assert_eq!(
            shield_observe_valuation(hp, [0].as_ptr(), 1),
            ShieldStatus::Ok
        );
        assert_eq!(verdict(hp), ShieldVerdict::Safe);
        assert_eq!(shield_observe_index(hp, 2), ShieldStatus::StateOutOfRange);
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
        // Sticky until reset, as in Rust.
        assert_eq!(shield_observe_index(hp, 0), ShieldStatus::Ok);
        assert_eq!(verdict(hp), ShieldVerdict::OutOfModel);
    }
}

#[test]
fn status_names() {
    for code in 0..100u32 {
        let p = shield_status_name(code);
        assert!(!p.is_null());
        // SAFETY: a static NUL-terminated string.
        let s = unsafe { core::ffi::CStr::from_ptr(p) }.to_str().unwrap();
        match status_of_code(code) {
            Some(st) => assert_eq!(st as u32, code, "{s}"),
            None => assert_eq!(s, "unknown status"),
        }
    }
    assert_eq!(
        ShieldStatus::of_table_error(shield_core::TableError::BodyCrc),
        ShieldStatus::TableBodyCrc
    );
}
