//! The hardware side of `shieldc flash`: probe selection, reading the
//! slots, writing one slot (table first, slot header last) and reading it
//! back. Everything here needs a debug probe; the decisions are made by the
//! pure code in [`super::plan`], [`super::target`] and [`super::layout`].
//!
//! # Write order
//!
//! A slot becomes valid only when its 16-byte header is programmed, so the
//! header must reach flash last. The slot's sectors are erased first
//! (probe-rs `erase`, which erases only sectors that lie entirely inside the
//! range, and the range was checked to be whole sectors), then every
//! program page *except the first* is written, then the first page, which
//! holds the header and the first bytes of the table. Each page is
//! programmed exactly once, onto erased flash, so this also works on flash
//! with ECC that cannot be programmed twice. An interruption before the
//! last step leaves an erased header (the firmware ignores the slot); an
//! interruption inside the first page can leave a complete header over a
//! torn table start, which the table's own CRCs reject.

use std::str::FromStr;

use probe_rs::flashing::{self, DownloadOptions, FlashProgress};
use probe_rs::probe::list::Lister;
use probe_rs::probe::{DebugProbeInfo, DebugProbeSelector, Probe};
use probe_rs::{MemoryInterface, Permissions, Session, Target};
use shield_core::slot::{self, SlotHeader, SlotId, SLOT_HEADER_LEN};

use super::{AddrRange, FlashError};

/// Parses `--probe VID:PID[:SERIAL]` (hex ids), before any USB access.
pub fn parse_selector(text: &str) -> Result<DebugProbeSelector, FlashError> {
    DebugProbeSelector::from_str(text).map_err(|e| FlashError::ProbeSelector {
        text: text.to_string(),
        reason: e.to_string(),
    })
}

fn describe(p: &DebugProbeInfo) -> String {
    format!(
        "{:04x}:{:04x}{} {}",
        p.vendor_id,
        p.product_id,
        p.serial_number
            .as_deref()
            .map(|s| format!(":{s}"))
            .unwrap_or_default(),
        p.identifier
    )
}

fn probe_err(what: &'static str) -> impl FnOnce(probe_rs::Error) -> FlashError {
    move |e| FlashError::Probe {
        what,
        reason: e.to_string(),
    }
}

/// Opens the selected probe, or the only connected one.
pub fn open(selector: Option<&DebugProbeSelector>) -> Result<Probe, FlashError> {
    let lister = Lister::new();
    let all = lister.list_all();
    let matching: Vec<&DebugProbeInfo> = all
        .iter()
        .filter(|p| selector.is_none_or(|s| s.matches_probe(p)))
        .collect();
    match matching.as_slice() {
        [] => Err(FlashError::NoProbe {
            selector: selector.map(|s| s.to_string()),
            others: all.iter().map(describe).collect(),
        }),
        [one] => one.open().map_err(|e| FlashError::Probe {
            what: "opening the probe",
            reason: e.to_string(),
        }),
        several => Err(FlashError::SeveralProbes {
            probes: several.iter().map(|p| describe(p)).collect(),
        }),
    }
}

/// A debug session on the target chip.
pub struct Connection {
    session: Session,
}

impl Connection {
    /// Attaches to the target through the probe.
    pub fn attach(probe: Probe, target: Target) -> Result<Connection, FlashError> {
        let session = probe
            .attach(target, Permissions::default())
            .map_err(probe_err("attaching to the target"))?;
        Ok(Connection { session })
    }

    /// Reads `len` bytes at `addr` through core 0's memory interface.
    pub fn read(&mut self, addr: u64, len: usize) -> Result<Vec<u8>, FlashError> {
        let mut buf = vec![0u8; len];
        let mut core = self
            .session
            .core(0)
            .map_err(probe_err("selecting core 0"))?;
        core.read(addr, &mut buf)
            .map_err(probe_err("reading target memory"))?;
        Ok(buf)
    }

    /// Reads what a slot holds: its header and, when the header is valid
    /// and its length fits the slot, the table behind it (not the whole
    /// slot: an 128 KiB read would cost seconds over SWD for nothing).
    pub fn read_slot(&mut self, range: &AddrRange) -> Result<Vec<u8>, FlashError> {
        let mut bytes = self.read(range.start, SLOT_HEADER_LEN)?;
        if let Ok(h) = SlotHeader::parse(&bytes) {
            let total = SLOT_HEADER_LEN as u64 + u64::from(h.table_len);
            if total <= range.end - range.start {
                let rest = usize::try_from(h.table_len).unwrap_or(0);
                bytes.extend(self.read(range.start + SLOT_HEADER_LEN as u64, rest)?);
            }
        }
        Ok(bytes)
    }

    /// Erases the slot and writes `image` (slot header + table) into it,
    /// header page last (see the module documentation), then reads the
    /// image back and checks that it is byte-identical and loads with
    /// [`slot::load`].
    pub fn write_slot(
        &mut self,
        id: SlotId,
        range: &AddrRange,
        image: &[u8],
        page_size: u32,
    ) -> Result<(), FlashError> {
        // The chunk written last: the first program page (at least the header).
        let first_page = (page_size as usize).max(SLOT_HEADER_LEN).min(image.len());
        flashing::erase(
            &mut self.session,
            &mut FlashProgress::empty(),
            range.start,
            range.end,
            false,
        )
        .map_err(|e| FlashError::Probe {
            what: "erasing the slot",
            reason: e.to_string(),
        })?;
        if image.len() > first_page {
            self.program(range.start + first_page as u64, &image[first_page..])?;
        }
        self.program(range.start, &image[..first_page])?;
        let back = self.read(range.start, image.len())?;
        if let Some(i) = (0..image.len()).find(|&i| back[i] != image[i]) {
            return Err(FlashError::Verify {
                slot: id,
                addr: range.start + i as u64,
                wrote: image[i],
                read: back[i],
            });
        }
        slot::load(&back).map_err(|reason| FlashError::VerifyLoad { slot: id, reason })?;
        Ok(())
    }

    /// Programs `data` at `addr` onto flash that is already erased.
    fn program(&mut self, addr: u64, data: &[u8]) -> Result<(), FlashError> {
        let fail = |e: flashing::FlashError| FlashError::Probe {
            what: "programming the slot",
            reason: e.to_string(),
        };
        let mut loader = self.session.target().flash_loader();
        loader.add_data(addr, data).map_err(fail)?;
        let mut options = DownloadOptions::default();
        // The slot was erased as a whole; a second erase here would erase
        // the pages written by the previous step.
        options.skip_erase = true;
        options.keep_unwritten_bytes = false;
        options.verify = true;
        loader.commit(&mut self.session, options).map_err(fail)
    }

    /// Resets the target so that the firmware boots from the new slot.
    pub fn reset(&mut self) -> Result<(), FlashError> {
        let mut core = self
            .session
            .core(0)
            .map_err(probe_err("selecting core 0"))?;
        core.reset().map_err(probe_err("resetting the target"))
    }
}
