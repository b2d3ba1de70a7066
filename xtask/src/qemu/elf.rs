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
/// (e.g. `6Shield7observe` for `shield_core::shield::Shield::observe`), or
/// with a trailing `$`, whose name ends with the rest of `needle` (a
/// function, not its closures).
pub fn function(elf: &[u8], needle: &str) -> Result<Range, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    let found: Vec<Range> = file
        .symbols()
        .filter(|s| s.kind() == object::SymbolKind::Text && s.size() > 0)
        .filter(|s| {
            s.name().is_ok_and(|n| match needle.strip_suffix('$') {
                Some(end) => n.ends_with(end),
                None => n.contains(needle),
            })
        })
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

/// The function symbols of `elf` (Thumb bit cleared, sized ones only).
pub fn functions(elf: &[u8]) -> Result<Vec<Range>, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    let mut v: Vec<Range> = file
        .symbols()
        .filter(|s| s.kind() == object::SymbolKind::Text && s.size() > 0)
        .map(|s| {
            let start = s.address() & !1;
            Range {
                start,
                end: start + s.size(),
            }
        })
        .collect();
    v.sort_by_key(|r| r.start);
    v.dedup();
    Ok(v)
}

/// The bytes of `elf` at the addresses of `range` (from its sections).
fn bytes_at(file: &object::File<'_>, range: Range) -> Option<Vec<u8>> {
    file.sections().find_map(|s| {
        let (start, size) = (s.address(), s.size());
        if range.start >= start && range.end <= start + size {
            let data = s.data().ok()?;
            let from = (range.start - start) as usize;
            data.get(from..from + range.len() as usize)
                .map(<[u8]>::to_vec)
        } else {
            None
        }
    })
}

/// The targets of the Thumb-2 `BL` and `B.W` instructions in `code`,
/// which starts at address `base`. Literal pools decoded as instructions
/// may add spurious targets; callers keep only function entries.
fn branch_targets(code: &[u8], base: u64) -> Vec<u64> {
    let half = |i: usize| u16::from_le_bytes([code[i], code[i + 1]]);
    let mut out = Vec::new();
    let mut i = 0;
    while i + 1 < code.len() {
        let h1 = half(i);
        let wide = matches!(h1 >> 11, 0b11101..=0b11111);
        if wide && i + 3 < code.len() {
            let h2 = half(i + 2);
            // BL (T1): 11110 S imm10, 11 J1 1 J2 imm11; B.W (T4): 10 J1 1 J2.
            let is_bl_or_bw = h1 >> 11 == 0b11110 && (h2 >> 12) & 1 == 1 && h2 >> 15 == 1;
            if is_bl_or_bw {
                let s = ((h1 >> 10) & 1) as u32;
                let imm10 = (h1 & 0x3FF) as u32;
                let j1 = ((h2 >> 13) & 1) as u32;
                let j2 = ((h2 >> 11) & 1) as u32;
                let imm11 = (h2 & 0x7FF) as u32;
                let i1 = !(j1 ^ s) & 1;
                let i2 = !(j2 ^ s) & 1;
                let imm = (s << 24) | (i1 << 23) | (i2 << 22) | (imm10 << 12) | (imm11 << 1);
                // Sign-extend 25 bits.
                let offset = ((imm << 7) as i32) >> 7;
                let target = (base as i64 + i as i64 + 4 + offset as i64) as u64;
                out.push(target);
            }
            i += 4;
        } else {
            i += 2;
        }
    }
    out
}

/// The functions reachable from `root` through direct calls and tail
/// branches (`BL`, `B.W`), `root` included: what one call of `root` may
/// execute, short of indirect calls (the gateway makes none on its frame
/// path; an indirect call would show as instructions outside these
/// functions, which the per-frame count then misses — see its test).
pub fn reachable(elf: &[u8], root: Range) -> Result<Vec<Range>, String> {
    let file = object::File::parse(elf).map_err(|e| format!("not an ELF file: {e}"))?;
    let all = functions(elf)?;
    let mut seen = vec![root];
    let mut todo = vec![root];
    while let Some(f) = todo.pop() {
        let Some(code) = bytes_at(&file, f) else {
            continue;
        };
        for t in branch_targets(&code, f.start) {
            if f.contains(t) {
                continue;
            }
            if let Some(g) = all.iter().find(|g| g.start == t) {
                if !seen.contains(g) {
                    seen.push(*g);
                    todo.push(*g);
                }
            }
        }
    }
    Ok(seen)
}
