//! The UMB container: a POSIX tar archive, plain or gzip-compressed, of
//! named members (`index.json` and the binary arrays).
//!
//! Read: plain tar and gzip (what `umbi` writes by default); xz, bzip2
//! and zstd are recognised by their magic bytes and refused with a hint.
//! Members are read only when the caller names them, each up to a size
//! the caller gives (from the index's counts), so that a member's header
//! cannot make the reader allocate more than the model it describes
//! needs. Written: a gzip-compressed tar with the members in the order
//! given (`index.json` first, as the specification asks).

use std::collections::HashMap;
use std::io::{Cursor, Read};

use super::Fail;

/// The compression of a UMB file, from its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Compression {
    /// A plain tar archive.
    None,
    /// gzip (`1F 8B`).
    Gzip,
}

/// Recognises the compression of `bytes`; refuses the ones not read.
fn compression(bytes: &[u8]) -> Result<Compression, Fail> {
    const XZ: &[u8] = &[0xFD, b'7', b'z', b'X', b'Z', 0x00];
    const ZSTD: &[u8] = &[0x28, 0xB5, 0x2F, 0xFD];
    let refuse = |what: &str, tool: &str| {
        Fail::new(format!(
            "the file is {what}-compressed; shieldc reads plain and gzip-compressed UMB files"
        ))
        .help(format!(
            "decompress it (`{tool} model.umb > model.tar`) and give the tar file a .umb name, or recompress it with gzip"
        ))
    };
    if bytes.starts_with(&[0x1F, 0x8B]) {
        Ok(Compression::Gzip)
    } else if bytes.starts_with(XZ) {
        Err(refuse("xz", "xz -dc"))
    } else if bytes.starts_with(b"BZh") {
        Err(refuse("bzip2", "bzip2 -dc"))
    } else if bytes.starts_with(ZSTD) {
        Err(refuse("zstd", "zstd -dc"))
    } else {
        Ok(Compression::None)
    }
}

/// The tar stream of `bytes` (decompressed on the fly).
fn stream(bytes: &[u8]) -> Result<Box<dyn Read + '_>, Fail> {
    Ok(match compression(bytes)? {
        Compression::None => Box::new(Cursor::new(bytes)),
        Compression::Gzip => Box::new(flate2::read::MultiGzDecoder::new(Cursor::new(bytes))),
    })
}

/// A member's name without a leading `./` or `/`.
fn normalise(name: &str) -> &str {
    let mut n = name;
    loop {
        if let Some(rest) = n.strip_prefix("./") {
            n = rest;
        } else if let Some(rest) = n.strip_prefix('/') {
            n = rest;
        } else {
            return n;
        }
    }
}

/// How a tar error reads in a diagnostic.
fn tar_error(e: std::io::Error) -> Fail {
    Fail::new(format!(
        "not a readable UMB archive (a tar file, plain or gzip-compressed): {e}"
    ))
}

/// Reads the members `wanted` names from the archive `bytes`: `wanted`
/// returns, for a member name, the largest size the member may have
/// (`None`: the member is not read). A wanted member larger than its
/// bound is refused before any of it is read. A member given twice is
/// read twice (the last copy wins, as when a tar file is unpacked). The
/// reading stops once `stop_after` members have been read.
pub fn read_members(
    bytes: &[u8],
    mut wanted: impl FnMut(&str) -> Option<u64>,
    stop_after: usize,
) -> Result<HashMap<String, Vec<u8>>, Fail> {
    let mut found = HashMap::new();
    let reader = stream(bytes)?;
    let mut archive = tar::Archive::new(reader);
    let mut first = true;
    let mut stopped = false;
    for entry in archive.entries().map_err(tar_error)? {
        let entry = entry.map_err(|e| {
            if first {
                Fail::new(format!(
                    "not a UMB file: it is neither a tar archive nor a gzip-compressed one ({e})"
                ))
            } else {
                tar_error(e)
            }
        })?;
        first = false;
        let kind = entry.header().entry_type();
        if !(kind.is_file() || kind == tar::EntryType::Continuous) {
            continue;
        }
        let path = entry.path().map_err(tar_error)?;
        let Some(name) = path.to_str().map(|n| normalise(n).to_string()) else {
            continue;
        };
        let Some(limit) = wanted(&name) else {
            continue;
        };
        let size = entry.size();
        if size > limit {
            return Err(Fail::new(format!(
                "the member has {size} bytes, more than the {limit} the index allows"
            ))
            .member(&name));
        }
        // The buffer grows with the data actually present (no reservation
        // from the header's size), and `take` stops at the bound.
        let mut data = Vec::new();
        let mut limited = entry.take(limit);
        limited.read_to_end(&mut data).map_err(|e| {
            Fail::new(format!("the archive ends inside this member ({e})")).member(&name)
        })?;
        if (data.len() as u64) < size {
            return Err(Fail::new(format!(
                "the archive ends inside this member: {} of its {size} bytes are present",
                data.len()
            ))
            .member(&name));
        }
        found.insert(name, data);
        if found.len() >= stop_after {
            stopped = true;
            break;
        }
    }
    if first {
        return Err(Fail::new("not a UMB file: the archive is empty"));
    }
    if !stopped {
        // The rest of the stream (tar padding, the gzip trailer with its
        // checksum): a file cut short there is refused too.
        std::io::copy(&mut archive.into_inner(), &mut std::io::sink()).map_err(|e| {
            Fail::new(format!(
                "the file is damaged or cut short after its last member ({e})"
            ))
        })?;
    }
    Ok(found)
}

/// A gzip-compressed tar archive of `members`, in order (reproducible:
/// every time stamp is 0, owner root, mode 0644).
pub fn write_members(members: &[(String, Vec<u8>)]) -> Vec<u8> {
    let encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    let mut builder = tar::Builder::new(encoder);
    builder.mode(tar::HeaderMode::Deterministic);
    for (name, data) in members {
        let mut header = tar::Header::new_gnu();
        header.set_size(data.len() as u64);
        header.set_mode(0o644);
        header.set_mtime(0);
        header.set_entry_type(tar::EntryType::Regular);
        // Writing into memory cannot fail; the names are ours (ASCII,
        // relative, long ones as GNU long-name members).
        builder
            .append_data(&mut header, name, data.as_slice())
            .expect("writing a tar member into memory");
    }
    let encoder = builder
        .into_inner()
        .expect("finishing a tar archive in memory");
    encoder.finish().expect("finishing a gzip stream in memory")
}
