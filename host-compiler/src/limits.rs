//! Host resource limits of `shieldc`: a heap budget (`--max-memory`).
//!
//! [`CountingAlloc`] is the binary's global allocator. It forwards to the
//! system allocator and keeps the number of live heap bytes; when an
//! allocation would take them past the limit, it prints a diagnostic that
//! names the limit and the phase of the run ([`set_phase`]) and exits with
//! code 2. The check covers every allocation of every stage (model
//! parsing and exploration, the DFA construction, synthesis, output)
//! without any code in those stages, and it trips before the operating
//! system starts swapping or the OOM killer picks a victim.
//!
//! The diagnostic is formatted into a stack buffer and written with one
//! `write` to standard error: the allocator cannot allocate to report
//! that it may not allocate. After the limit tripped, allocations are no
//! longer checked (the exit path may allocate a little).

use std::alloc::{GlobalAlloc, Layout, System};
use std::fmt::Write as _;
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicUsize, Ordering};

/// The limit in bytes; `usize::MAX` means none.
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);
/// Live heap bytes.
static IN_USE: AtomicUsize = AtomicUsize::new(0);
/// Set once the limit tripped: from then on allocations pass unchecked.
static TRIPPED: AtomicBool = AtomicBool::new(false);
/// The current [`Phase`], as its discriminant.
static PHASE: AtomicU8 = AtomicU8::new(Phase::Startup as u8);

/// What `shieldc` is doing, for the diagnostic of a tripped limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// Set-up, or a command without finer phases (`inspect`, `simulate`, ...).
    Startup = 0,
    /// Reading and exploring the model.
    Model = 1,
    /// Building the formula's DFA.
    Formula = 2,
    /// Product, winning region, values and allowed actions.
    Synthesis = 3,
    /// Encoding and writing the result.
    Output = 4,
}

impl Phase {
    const ALL: [Phase; 5] = [
        Phase::Startup,
        Phase::Model,
        Phase::Formula,
        Phase::Synthesis,
        Phase::Output,
    ];

    /// The phase as the diagnostic words it.
    pub fn describe(self) -> &'static str {
        match self {
            Phase::Startup => "running the command",
            Phase::Model => "reading and exploring the model",
            Phase::Formula => "building the formula's DFA",
            Phase::Synthesis => "synthesising the shield (product, winning region, values)",
            Phase::Output => "writing the result",
        }
    }
}

/// Records the phase that a tripped limit reports.
pub fn set_phase(phase: Phase) {
    PHASE.store(phase as u8, Ordering::Relaxed);
}

/// Sets the heap limit in bytes (`None`: no limit).
pub fn set_limit(bytes: Option<usize>) {
    LIMIT.store(bytes.unwrap_or(usize::MAX), Ordering::Relaxed);
}

/// The global allocator of `shieldc`: the system allocator with a byte
/// count and the `--max-memory` check.
pub struct CountingAlloc;

impl CountingAlloc {
    /// Accounts for `size` more bytes; on exceeding the limit reports and
    /// exits (never returns then).
    #[inline]
    fn grow(size: usize) {
        let now = IN_USE
            .fetch_add(size, Ordering::Relaxed)
            .saturating_add(size);
        if now > LIMIT.load(Ordering::Relaxed) && !TRIPPED.swap(true, Ordering::Relaxed) {
            exceeded(size, now - size);
        }
    }

    #[inline]
    fn shrink(size: usize) {
        IN_USE.fetch_sub(size, Ordering::Relaxed);
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments
// unchanged, so `System`'s guarantees (alignment, size, ownership) carry
// over; the bookkeeping only reads and writes atomics and never touches the
// memory handed out. `grow` may end the process (through `exceeded`) before
// an allocation is made, which returns no memory and so breaks no contract.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::grow(layout.size());
        // SAFETY: forwarded unchanged (see the impl comment).
        let p = unsafe { System.alloc(layout) };
        if p.is_null() {
            Self::shrink(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::grow(layout.size());
        // SAFETY: forwarded unchanged (see the impl comment).
        let p = unsafe { System.alloc_zeroed(layout) };
        if p.is_null() {
            Self::shrink(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged (see the impl comment).
        unsafe { System.dealloc(ptr, layout) };
        Self::shrink(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old {
            Self::grow(new_size - old);
        }
        // SAFETY: forwarded unchanged (see the impl comment).
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            // The old block is still live and unchanged.
            if new_size > old {
                Self::shrink(new_size - old);
            }
        } else if new_size < old {
            Self::shrink(old - new_size);
        }
        p
    }
}

/// A fixed buffer that `write!` fills without allocating (truncating).
struct StackText {
    buf: [u8; 512],
    len: usize,
}

impl std::fmt::Write for StackText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let n = s.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Prints the diagnostic of a tripped limit and exits with code 2.
#[cold]
fn exceeded(request: usize, in_use: usize) -> ! {
    let limit = LIMIT.load(Ordering::Relaxed);
    let phase = Phase::ALL
        .get(PHASE.load(Ordering::Relaxed) as usize)
        .copied()
        .unwrap_or(Phase::Startup);
    let mut text = StackText {
        buf: [0; 512],
        len: 0,
    };
    let _ = write!(
        text,
        "Error: limits::max_memory\n\n  x memory limit of {} exceeded while {}\n  | (an allocation of {} with {} already in use)\n  help: raise it with `--max-memory SIZE` (e.g. `--max-memory 8GiB`) or lift it with `--max-memory off`; large models also need `--max-states`\n",
        Size(limit),
        phase.describe(),
        Size(request),
        Size(in_use),
    );
    // One unbuffered write to the file descriptor: no allocation.
    let _ = std::io::stderr().write_all(&text.buf[..text.len]);
    std::process::exit(2)
}

/// A byte count shown in binary units (`4.0 GiB`), formatted without
/// allocating.
struct Size(usize);

impl std::fmt::Display for Size {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        const UNITS: [&str; 5] = ["bytes", "KiB", "MiB", "GiB", "TiB"];
        let mut v = self.0 as f64;
        let mut u = 0;
        while v >= 1024.0 && u + 1 < UNITS.len() {
            v /= 1024.0;
            u += 1;
        }
        if u == 0 {
            write!(f, "{} bytes", self.0)
        } else {
            write!(f, "{v:.1} {}", UNITS[u])
        }
    }
}

/// A `--max-memory` value: `off`, `auto`, or a size such as `4GiB`,
/// `512MiB`, `2G`, `100M`, `65536` (bytes). `K`/`M`/`G`/`T` are binary
/// multiples, like the `i` forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryLimit {
    /// No limit.
    Off,
    /// Three quarters of the physical memory (`MemTotal` of
    /// `/proc/meminfo`); no limit where that is unknown.
    Auto,
    /// This many bytes.
    Bytes(usize),
}

/// The smallest accepted limit: below it even argument parsing fails.
pub const MIN_LIMIT: usize = 1 << 20;

impl std::str::FromStr for MemoryLimit {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let t = s.trim();
        match t.to_ascii_lowercase().as_str() {
            "off" | "none" | "unlimited" => return Ok(MemoryLimit::Off),
            "auto" => return Ok(MemoryLimit::Auto),
            _ => {}
        }
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let value: f64 = num
            .parse()
            .map_err(|_| format!("`{s}` is not a size (e.g. `4GiB`, `512MiB`, `off`)"))?;
        let shift = match unit.trim().to_ascii_lowercase().as_str() {
            "" | "b" => 0,
            "k" | "kb" | "kib" => 10,
            "m" | "mb" | "mib" => 20,
            "g" | "gb" | "gib" => 30,
            "t" | "tb" | "tib" => 40,
            other => {
                return Err(format!(
                    "unknown size unit `{other}` (use KiB, MiB, GiB or TiB)"
                ))
            }
        };
        let bytes = value * (1u64 << shift) as f64;
        if !bytes.is_finite() || bytes >= usize::MAX as f64 {
            return Err(format!("`{s}` is too large"));
        }
        let bytes = bytes as usize;
        if bytes < MIN_LIMIT {
            return Err(format!("`{s}` is below the minimum of 1MiB"));
        }
        Ok(MemoryLimit::Bytes(bytes))
    }
}

impl MemoryLimit {
    /// The limit in bytes (`None`: no limit).
    pub fn bytes(self) -> Option<usize> {
        match self {
            MemoryLimit::Off => None,
            MemoryLimit::Bytes(b) => Some(b),
            MemoryLimit::Auto => physical_memory().map(|m| m / 4 * 3),
        }
    }
}

/// `MemTotal` of `/proc/meminfo`, in bytes.
fn physical_memory() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: usize = line
        .trim_start_matches("MemTotal:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    kib.checked_mul(1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_binary_units() {
        assert_eq!("4GiB".parse(), Ok(MemoryLimit::Bytes(4 << 30)));
        assert_eq!("512 MiB".parse(), Ok(MemoryLimit::Bytes(512 << 20)));
        assert_eq!("2G".parse(), Ok(MemoryLimit::Bytes(2 << 30)));
        assert_eq!("1.5g".parse(), Ok(MemoryLimit::Bytes(3 << 29)));
        assert_eq!("2097152".parse(), Ok(MemoryLimit::Bytes(2 << 20)));
        assert_eq!("off".parse(), Ok(MemoryLimit::Off));
        assert_eq!("auto".parse(), Ok(MemoryLimit::Auto));
        assert!("12 parsecs".parse::<MemoryLimit>().is_err());
        assert!(
            "100KiB".parse::<MemoryLimit>().is_err(),
            "below the minimum"
        );
        assert!("".parse::<MemoryLimit>().is_err());
    }

    #[test]
    fn sizes_print_in_binary_units() {
        assert_eq!(Size(4 << 30).to_string(), "4.0 GiB");
        assert_eq!(Size(1536).to_string(), "1.5 KiB");
        assert_eq!(Size(12).to_string(), "12 bytes");
    }

    #[test]
    fn stack_text_truncates_instead_of_allocating() {
        let mut t = StackText {
            buf: [0; 512],
            len: 0,
        };
        for _ in 0..100 {
            let _ = write!(t, "0123456789");
        }
        assert_eq!(t.len, 512);
    }
}
