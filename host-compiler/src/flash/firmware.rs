//! The flash a firmware ELF occupies: its loadable segments.
//!
//! A segment is placed in flash at its *physical* (load) address `p_paddr`
//! with `p_filesz` bytes: that covers `.text`, `.rodata` and the initial
//! values of `.data`, whose *virtual* address is in RAM but whose bytes are
//! copied from flash at boot. Segments with no file bytes (`.bss`, stacks)
//! occupy no flash and are skipped.

use std::path::Path;

use object::elf::PT_LOAD;
use object::read::elf::{FileHeader, ProgramHeader};
use object::{Endianness, FileKind};

use super::layout::Protected;
use super::FlashError;

/// The flash ranges of the loadable segments of the ELF file at `path`.
pub fn protected_ranges(path: &Path) -> Result<Vec<Protected>, FlashError> {
    let data = std::fs::read(path).map_err(|source| FlashError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path.display().to_string();
    segments(&data)
        .map_err(|reason| FlashError::Elf {
            path: path.to_path_buf(),
            reason,
        })
        .map(|segs| {
            segs.into_iter()
                .map(|(index, range)| Protected {
                    range,
                    source: format!("ELF {name} segment {index}"),
                    segment: Some(index),
                })
                .collect()
        })
}

/// The `(program header index, paddr..paddr+filesz)` of every `PT_LOAD`
/// segment with file bytes, of a 32- or 64-bit ELF of either byte order.
pub fn segments(data: &[u8]) -> Result<Vec<(usize, std::ops::Range<u64>)>, String> {
    match FileKind::parse(data).map_err(|e| e.to_string())? {
        FileKind::Elf32 => load_segments::<object::elf::FileHeader32<Endianness>>(data),
        FileKind::Elf64 => load_segments::<object::elf::FileHeader64<Endianness>>(data),
        other => Err(format!("not an ELF file ({other:?})")),
    }
}

fn load_segments<Elf: FileHeader<Endian = Endianness>>(
    data: &[u8],
) -> Result<Vec<(usize, std::ops::Range<u64>)>, String> {
    let header = Elf::parse(data).map_err(|e| e.to_string())?;
    let endian = header.endian().map_err(|e| e.to_string())?;
    let phdrs = header
        .program_headers(endian, data)
        .map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for (index, ph) in phdrs.iter().enumerate() {
        let filesz: u64 = ph.p_filesz(endian).into();
        if ph.p_type(endian) != PT_LOAD || filesz == 0 {
            continue;
        }
        let start: u64 = ph.p_paddr(endian).into();
        let end = start
            .checked_add(filesz)
            .ok_or_else(|| format!("segment {index} wraps around the address space"))?;
        out.push((index, start..end));
    }
    if out.is_empty() {
        return Err("no loadable segment with contents (PT_LOAD, p_filesz > 0)".to_string());
    }
    Ok(out)
}

/// A minimal little-endian ELF32 (ARM) with the given `(p_type, p_vaddr,
/// p_paddr, p_filesz)` program headers and no sections: what a linker
/// writes for a Cortex-M firmware, reduced to what [`segments`] reads. For
/// tests of the overlap refusal without a firmware build.
pub fn synthetic_elf32(segments: &[(u32, u32, u32, u32)]) -> Vec<u8> {
    const EHSIZE: u16 = 52;
    const PHENTSIZE: u16 = 32;
    let phnum = u16::try_from(segments.len()).unwrap_or(u16::MAX);
    let mut out = Vec::new();
    out.extend_from_slice(&[0x7F, b'E', b'L', b'F', 1, 1, 1, 0]); // ELF32, LE, v1
    out.extend_from_slice(&[0; 8]);
    out.extend_from_slice(&2u16.to_le_bytes()); // ET_EXEC
    out.extend_from_slice(&40u16.to_le_bytes()); // EM_ARM
    out.extend_from_slice(&1u32.to_le_bytes()); // version
    out.extend_from_slice(&0x0800_0101u32.to_le_bytes()); // entry
    out.extend_from_slice(&u32::from(EHSIZE).to_le_bytes()); // phoff
    out.extend_from_slice(&0u32.to_le_bytes()); // shoff
    out.extend_from_slice(&0x0500_0400u32.to_le_bytes()); // flags: EABI5, hard float
    out.extend_from_slice(&EHSIZE.to_le_bytes());
    out.extend_from_slice(&PHENTSIZE.to_le_bytes());
    out.extend_from_slice(&phnum.to_le_bytes());
    out.extend_from_slice(&40u16.to_le_bytes()); // shentsize
    out.extend_from_slice(&0u16.to_le_bytes()); // shnum
    out.extend_from_slice(&0u16.to_le_bytes()); // shstrndx
    for &(p_type, vaddr, paddr, filesz) in segments {
        for word in [p_type, 0, vaddr, paddr, filesz, filesz, 5, 4] {
            out.extend_from_slice(&word.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_segments_use_physical_addresses() {
        let elf = synthetic_elf32(&[
            (PT_LOAD, 0x0800_0000, 0x0800_0000, 0x1234), // .vector_table + .text
            (PT_LOAD, 0x2000_0000, 0x0800_1234, 0x40),   // .data: runs in RAM, stored in flash
            (PT_LOAD, 0x2000_0040, 0x2000_0040, 0),      // .bss: no flash
            (6, 0x0800_0000, 0x0800_0000, 0x20),         // PT_PHDR: not loadable
        ]);
        let segs = segments(&elf).unwrap();
        assert_eq!(
            segs,
            vec![(0, 0x0800_0000..0x0800_1234), (1, 0x0800_1234..0x0800_1274)]
        );
    }

    #[test]
    fn non_elf_and_empty_elf_are_errors() {
        assert!(segments(b"not an elf at all, just text").is_err());
        assert!(segments(&[]).is_err());
        let e = segments(&synthetic_elf32(&[(PT_LOAD, 0, 0x2000_0000, 0)])).unwrap_err();
        assert!(e.contains("no loadable segment"), "{e}");
        // Truncated program headers.
        let mut elf = synthetic_elf32(&[(PT_LOAD, 0, 0x0800_0000, 4)]);
        elf.truncate(60);
        assert!(segments(&elf).is_err());
    }
}
