//! What the tests need from a firmware ELF: the address ranges of functions
//! (from the symbol table) and the flash/RAM footprint (from the sections).

use object::{Object, ObjectSection, ObjectSymbol, SectionFlags};

/// A function's address range `[start, end)` (Thumb bit cleared).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Range {
    /// First byte.
    pub start: u64,
    /// One past the last byte.
    pub end: u64,
}

impl Range {
    /// Whether `addr` lies in the range.
    pub fn contains(&self, addr: u64) -> bool {
        (self.start..self.end).contains(&addr)
    }

    /// Size in bytes.
    pub fn len(&self) -> u64 {
        self.end - self.start
    }
}

/// Reads the ELF at `path`.
pub fn read(path: &std::path::Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The range of the one function whose mangled name contains `needle`
/// (e.g. `6Shield7observe` for `shield_core::shield::Shield::observe`).
pub fn function(elf: &[u8], needle: &str) -> Result<Range, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    let found: Vec<Range> = file
        .symbols()
        .filter(|s| s.kind() == object::SymbolKind::Text && s.size() > 0)
        .filter(|s| s.name().is_ok_and(|n| n.contains(needle)))
        .map(|s| {
            let start = s.address() & !1;
            Range {
                start,
                end: start + s.size(),
            }
        })
        .collect();
    match found.as_slice() {
        [one] => Ok(*one),
        [] => Err(format!(
            "no function symbol matching `{needle}` (inlined or renamed?)"
        )),
        _ => Err(format!("{} function symbols match `{needle}`", found.len())),
    }
}

/// The total size of the function and data symbols whose (mangled) name
/// contains any of `needles`: what one library contributes to the image.
pub fn symbols_size(elf: &[u8], needles: &[&str]) -> Result<u64, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    Ok(file
        .symbols()
        .filter(|s| {
            matches!(
                s.kind(),
                object::SymbolKind::Text | object::SymbolKind::Data
            )
        })
        .filter(|s| {
            s.name()
                .is_ok_and(|n| needles.iter().any(|k| n.contains(k)))
        })
        .map(|s| s.size())
        .sum())
}

/// Flash and RAM taken by a firmware image.
#[derive(Debug, Clone, Copy, Default)]
pub struct Footprint {
    /// Bytes stored in flash: code, read-only data and the initial values
    /// of `.data`.
    pub flash: u64,
    /// Bytes of RAM reserved statically: `.data`, `.bss` and `.uninit`
    /// (the stack is the rest of RAM and is measured separately).
    pub static_ram: u64,
}

/// The footprint of the ELF image `elf`, from its allocated sections.
pub fn footprint(elf: &[u8]) -> Result<Footprint, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    let mut fp = Footprint::default();
    for section in file.sections() {
        let SectionFlags::Elf { sh_flags } = section.flags() else {
            continue;
        };
        let alloc = sh_flags & u64::from(object::elf::SHF_ALLOC) != 0;
        if !alloc || section.size() == 0 {
            continue;
        }
        let writable = sh_flags & u64::from(object::elf::SHF_WRITE) != 0;
        let nobits = section.kind() == object::SectionKind::UninitializedData;
        let name = section.name().unwrap_or("");
        if writable {
            fp.static_ram += section.size();
            if !nobits && name != ".uninit" {
                fp.flash += section.size(); // initial values, copied at boot
            }
        } else {
            fp.flash += section.size();
        }
    }
    Ok(fp)
}
