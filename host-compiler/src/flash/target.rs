//! The chip as probe-rs describes it, and the checks that a slot can be
//! erased and programmed on it without touching anything else.

use probe_rs::config::{FlashProperties, MemoryRegion, Registry, RegistryError, Target};
use shield_core::slot::SlotId;

use super::{fmt_range, AddrRange, FlashError};

/// Looks a chip up in probe-rs' built-in target database (case-insensitive;
/// a unique prefix such as `STM32F407VG` is accepted, as probe-rs does).
///
/// An unknown name fails with up to eight known names that share the
/// longest prefix with it.
pub fn lookup(chip: &str) -> Result<Target, FlashError> {
    let registry = Registry::from_builtin_families();
    match registry.get_target_by_name(chip) {
        Ok(target) => Ok(target),
        Err(RegistryError::ChipNotUnique(_, matches)) => Err(FlashError::AmbiguousChip {
            chip: chip.to_string(),
            matches,
        }),
        Err(_) => Err(FlashError::UnknownChip {
            chip: chip.to_string(),
            suggestions: close_matches(&registry, chip),
        }),
    }
}

/// Known chips that share the longest possible prefix with `chip`: the
/// prefix is shortened one character at a time until something matches
/// (but never below three characters, where everything would match).
fn close_matches(registry: &Registry, chip: &str) -> Vec<String> {
    const MAX: usize = 8;
    let upper: Vec<char> = chip.trim().to_uppercase().chars().collect();
    for len in (3..=upper.len()).rev() {
        let prefix: String = upper[..len].iter().collect();
        let mut names: Vec<String> = registry
            .families()
            .iter()
            .flat_map(|f| f.variants.iter())
            .flat_map(|c| c.package_variants().cloned())
            .filter(|name| name.to_uppercase().starts_with(&prefix))
            .collect();
        if !names.is_empty() {
            names.sort();
            names.dedup();
            names.truncate(MAX);
            return names;
        }
    }
    Vec::new()
}

/// Whether `range` lies inside one flash (non-alias NVM) region of the target.
pub fn in_flash(target: &Target, range: &AddrRange) -> bool {
    target
        .memory_map
        .iter()
        .filter_map(MemoryRegion::as_nvm_region)
        .filter(|r| !r.is_alias)
        .any(|r| r.range.start <= range.start && range.end <= r.range.end)
}

/// An erase sector: its first address and size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sector {
    /// First address.
    pub base: u64,
    /// Size in bytes.
    pub size: u64,
}

impl Sector {
    /// The sector's addresses.
    pub fn range(&self) -> AddrRange {
        self.base..self.base + self.size
    }
}

/// The erase sector of `props` that contains `addr` (the same rule as
/// probe-rs' `FlashAlgorithm::sector_info`: sector descriptions are runs of
/// equal-sized sectors, each starting at an offset from the flash start).
pub fn sector_at(props: &FlashProperties, addr: u64) -> Option<Sector> {
    if !props.address_range.contains(&addr) {
        return None;
    }
    let offset = addr - props.address_range.start;
    let run = props.sectors.iter().rfind(|s| s.address <= offset)?;
    if run.size == 0 {
        return None;
    }
    let index = (offset - run.address) / run.size;
    Some(Sector {
        base: props.address_range.start + run.address + index * run.size,
        size: run.size,
    })
}

/// What the checks found out about a slot on the chip.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlotOnChip {
    /// The NVM region that holds the slot.
    pub region: String,
    /// The flash algorithm that programs it.
    pub algorithm: String,
    /// The sectors that erasing the slot erases (exactly the slot).
    pub sectors: Vec<Sector>,
    /// The algorithm's program page size.
    pub page_size: u32,
}

/// Checks that `range` (slot `id`) lies inside one NVM region of the
/// target, is covered by one of its flash algorithms, and starts and ends on
/// erase-sector boundaries of that algorithm — so that erasing the slot
/// erases nothing else.
pub fn check_slot(
    target: &Target,
    id: SlotId,
    range: &AddrRange,
) -> Result<SlotOnChip, FlashError> {
    let inside = |r: &AddrRange| r.start <= range.start && range.end <= r.end;
    let nvm: Vec<_> = target
        .memory_map
        .iter()
        .filter_map(MemoryRegion::as_nvm_region)
        .filter(|r| !r.is_alias)
        .collect();
    let Some(region) = nvm.iter().find(|r| inside(&r.range)) else {
        return Err(FlashError::OutsideNvm {
            slot: id,
            range: fmt_range(range),
            chip: target.name.clone(),
            regions: nvm
                .iter()
                .map(|r| {
                    format!(
                        "{} {}",
                        r.name.as_deref().unwrap_or("(unnamed)"),
                        fmt_range(&r.range)
                    )
                })
                .collect::<Vec<_>>()
                .join(", "),
        });
    };
    // Prefer the chip's default algorithm when several cover the range.
    let mut algos: Vec<_> = target
        .flash_algorithms
        .iter()
        .filter(|a| inside(&a.flash_properties.address_range))
        .collect();
    algos.sort_by_key(|a| !a.default);
    let Some(algo) = algos.first() else {
        return Err(FlashError::NoAlgorithm {
            slot: id,
            range: fmt_range(range),
            chip: target.name.clone(),
        });
    };
    let props = &algo.flash_properties;
    let misaligned =
        |which: &'static str, addr: u64, sector: Option<Sector>| FlashError::SectorAlignment {
            slot: id,
            which,
            addr,
            chip: target.name.clone(),
            sector: sector
                .map(|s| fmt_range(&s.range()))
                .unwrap_or_else(|| "unknown".to_string()),
        };
    let mut sectors = Vec::new();
    let mut at = range.start;
    match sector_at(props, at) {
        Some(s) if s.base == at => {}
        other => return Err(misaligned("start", range.start, other)),
    }
    while at < range.end {
        let Some(s) = sector_at(props, at) else {
            return Err(misaligned("end", range.end, None));
        };
        sectors.push(s);
        at = s.base + s.size;
    }
    // The walk ends on a sector boundary; past the slot's end means the
    // last sector sticks out of the slot.
    if at != range.end {
        return Err(misaligned("end", range.end, sectors.last().copied()));
    }
    Ok(SlotOnChip {
        region: region
            .name
            .clone()
            .unwrap_or_else(|| "(unnamed)".to_string()),
        algorithm: algo.name.clone(),
        sectors,
        page_size: props.page_size,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f407() -> Target {
        lookup("STM32F407VGTx").expect("STM32F407VGTx is a probe-rs target")
    }

    #[test]
    fn known_chip_is_found_case_insensitively() {
        let t = lookup("stm32f407vgtx").unwrap();
        assert_eq!(t.name, "STM32F407VGTx");
        assert!(t
            .memory_map
            .iter()
            .filter_map(MemoryRegion::as_nvm_region)
            .any(|r| r.range == (0x0800_0000..0x0810_0000)));
    }

    #[test]
    fn unknown_chip_suggests_close_names() {
        // probe-rs reads a lowercase `x` in its names as a wildcard, so
        // `STM32F407VGTz` would be found; a wrong package letter is not.
        let e = lookup("STM32F407VGZ6").unwrap_err();
        let FlashError::UnknownChip { suggestions, .. } = &e else {
            panic!("{e:?}");
        };
        assert!(
            suggestions.iter().any(|s| s == "STM32F407VGTx"),
            "{suggestions:?}"
        );
        let e = lookup("NOTACHIP9000").unwrap_err();
        assert!(matches!(e, FlashError::UnknownChip { .. }), "{e:?}");
        let e = lookup("STM32F4").unwrap_err();
        assert!(matches!(e, FlashError::AmbiguousChip { .. }), "{e:?}");
    }

    #[test]
    fn f407_sectors() {
        let t = f407();
        let algo = t
            .flash_algorithms
            .iter()
            .find(|a| a.default && a.flash_properties.address_range.start == 0x0800_0000)
            .unwrap();
        let p = &algo.flash_properties;
        let s = |a| sector_at(p, a).unwrap();
        assert_eq!(
            s(0x0800_0000),
            Sector {
                base: 0x0800_0000,
                size: 0x4000
            }
        );
        assert_eq!(
            s(0x0800_7FFF),
            Sector {
                base: 0x0800_4000,
                size: 0x4000
            }
        );
        assert_eq!(
            s(0x0801_2345),
            Sector {
                base: 0x0801_0000,
                size: 0x1_0000
            }
        );
        assert_eq!(
            s(0x080C_0010),
            Sector {
                base: 0x080C_0000,
                size: 0x2_0000
            }
        );
        assert_eq!(
            s(0x080F_FFFF),
            Sector {
                base: 0x080E_0000,
                size: 0x2_0000
            }
        );
        assert!(sector_at(p, 0x0810_0000).is_none());
    }

    #[test]
    fn gateway_slots_are_whole_sectors() {
        let t = f407();
        for (id, r) in [
            (SlotId::A, 0x080C_0000..0x080E_0000),
            (SlotId::B, 0x080E_0000..0x0810_0000),
        ] {
            let ok = check_slot(&t, id, &r).unwrap();
            assert_eq!(
                ok.sectors,
                vec![Sector {
                    base: r.start,
                    size: 0x2_0000
                }]
            );
            assert_eq!(ok.region, "BANK_1");
        }
        // Two 16 KiB sectors.
        let ok = check_slot(&t, SlotId::A, &(0x0800_8000..0x0801_0000)).unwrap();
        assert_eq!(ok.sectors.len(), 2);
    }

    #[test]
    fn misaligned_slots_are_refused() {
        let t = f407();
        let e = check_slot(&t, SlotId::A, &(0x080C_0400..0x080E_0400)).unwrap_err();
        assert!(
            matches!(e, FlashError::SectorAlignment { which: "start", .. }),
            "{e:?}"
        );
        let e = check_slot(&t, SlotId::B, &(0x080C_0000..0x080D_0000)).unwrap_err();
        assert!(
            matches!(e, FlashError::SectorAlignment { which: "end", .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("0x080c0000..0x080e0000"), "{e}");
    }

    #[test]
    fn slots_outside_flash_are_refused() {
        let t = f407();
        // Past the end of the 1 MiB flash.
        let e = check_slot(&t, SlotId::B, &(0x0810_0000..0x0812_0000)).unwrap_err();
        assert!(matches!(e, FlashError::OutsideNvm { .. }), "{e:?}");
        // Straddling the end.
        let e = check_slot(&t, SlotId::B, &(0x080E_0000..0x0812_0000)).unwrap_err();
        assert!(matches!(e, FlashError::OutsideNvm { .. }), "{e:?}");
        // RAM.
        let e = check_slot(&t, SlotId::A, &(0x2000_0000..0x2000_4000)).unwrap_err();
        let FlashError::OutsideNvm { regions, .. } = &e else {
            panic!("{e:?}");
        };
        assert!(
            regions.contains("BANK_1 0x08000000..0x08100000"),
            "{regions}"
        );
    }
}
