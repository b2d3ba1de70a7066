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

/// The limit the allocator checks now, in bytes; `usize::MAX` means none.
/// It is [`GLOBAL`], or lower while the formula's DFA is built
/// ([`FORMULA_BUDGET`]).
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);
/// The `--max-memory` limit in bytes; `usize::MAX` means none.
static GLOBAL: AtomicUsize = AtomicUsize::new(usize::MAX);
/// The `--ltl-memory` budget: bytes the DFA construction may add to the
/// heap in use when it starts; `usize::MAX` means none.
static FORMULA_BUDGET: AtomicUsize = AtomicUsize::new(usize::MAX);
/// Live heap bytes.
static IN_USE: AtomicUsize = AtomicUsize::new(0);
/// Set once the limit tripped: from then on allocations pass unchecked.
static TRIPPED: AtomicBool = AtomicBool::new(false);
/// Heap size at which the resident set is read next ([`check_resident`]).
static NEXT_RSS_CHECK: AtomicUsize = AtomicUsize::new(RSS_CHECK_STEP);
/// Set while [`check_resident`] runs, so that it never re-enters itself.
static CHECKING_RSS: AtomicBool = AtomicBool::new(false);
/// The resident set is read whenever the live heap has grown by this much
/// since the last reading.
const RSS_CHECK_STEP: usize = 16 << 20;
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

/// Records the phase that a tripped limit reports. Entering
/// [`Phase::Formula`] arms the formula budget ([`set_formula_budget`]) on
/// top of the heap in use at that moment (the model already read); any
/// other phase restores the `--max-memory` limit.
pub fn set_phase(phase: Phase) {
    PHASE.store(phase as u8, Ordering::Relaxed);
    let global = GLOBAL.load(Ordering::Relaxed);
    let limit = if phase == Phase::Formula {
        let budget = FORMULA_BUDGET.load(Ordering::Relaxed);
        global.min(IN_USE.load(Ordering::Relaxed).saturating_add(budget))
    } else {
        global
    };
    LIMIT.store(limit, Ordering::Relaxed);
}

/// Sets the heap limit in bytes (`None`: no limit).
pub fn set_limit(bytes: Option<usize>) {
    GLOBAL.store(bytes.unwrap_or(usize::MAX), Ordering::Relaxed);
    LIMIT.store(bytes.unwrap_or(usize::MAX), Ordering::Relaxed);
}

/// Sets the heap the DFA construction may add (`--ltl-memory`; `None`: only
/// `--max-memory` applies). Takes effect at the next
/// `set_phase(Phase::Formula)`.
pub fn set_formula_budget(bytes: Option<usize>) {
    FORMULA_BUDGET.store(bytes.unwrap_or(usize::MAX), Ordering::Relaxed);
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
        let limit = LIMIT.load(Ordering::Relaxed);
        if now > limit && !TRIPPED.swap(true, Ordering::Relaxed) {
            exceeded(size, now - size);
        }
        if now >= NEXT_RSS_CHECK.load(Ordering::Relaxed) {
            check_resident(now, limit);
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

/// Reads the resident set size and trips the limit when it is over it.
///
/// The counted heap is not all the memory a process holds: the allocator's
/// own bookkeeping and fragmentation, the binary and the stacks come on
/// top (resident memory ran 1.2 times the counted heap in the review's
/// measurements). The OOM killer and a cgroup judge resident memory, so
/// the limit applies to it too, read from `/proc/self/status` (`VmRSS`)
/// whenever the heap has grown by [`RSS_CHECK_STEP`]: between two readings
/// the resident set can pass the limit by about that step. The reading
/// uses a stack buffer; `File::open` converts a short path on the stack, so
/// it does not allocate either (and a re-entry is refused by a flag).
#[cold]
fn check_resident(now: usize, limit: usize) {
    use std::io::Read as _;
    if CHECKING_RSS.swap(true, Ordering::Relaxed) {
        return;
    }
    NEXT_RSS_CHECK.store(now.saturating_add(RSS_CHECK_STEP), Ordering::Relaxed);
    let mut buf = [0u8; 4096];
    let mut len = 0;
    if let Ok(mut f) = std::fs::File::open("/proc/self/status") {
        while len < buf.len() {
            match f.read(&mut buf[len..]) {
                Ok(0) | Err(_) => break,
                Ok(n) => len += n,
            }
        }
    }
    let rss = resident_bytes(&buf[..len]);
    CHECKING_RSS.store(false, Ordering::Relaxed);
    if let Some(rss) = rss {
        if rss > limit && !TRIPPED.swap(true, Ordering::Relaxed) {
            exceeded_resident(rss, now);
        }
    }
}

/// `VmRSS` of a `/proc/self/status` text, in bytes.
fn resident_bytes(status: &[u8]) -> Option<usize> {
    let text = std::str::from_utf8(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: usize = line["VmRSS:".len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    kib.checked_mul(1024)
}

/// A fixed buffer that `write!` fills without allocating (truncating).
struct StackText {
    buf: [u8; 512],
    len: usize,
}

impl StackText {
    fn new() -> Self {
        StackText {
            buf: [0; 512],
            len: 0,
        }
    }

    /// Writes the text to stderr and exits with code 2: one unbuffered
    /// write to the file descriptor, no allocation.
    fn print_and_exit(&self) -> ! {
        let _ = std::io::stderr().write_all(&self.buf[..self.len]);
        std::process::exit(2)
    }
}

/// The phase of the run as last set by [`set_phase`].
fn current_phase() -> Phase {
    Phase::ALL
        .get(PHASE.load(Ordering::Relaxed) as usize)
        .copied()
        .unwrap_or(Phase::Startup)
}

/// Whether the tripped `limit` is the formula's budget (`--ltl-memory`),
/// tighter than the global one during the formula phase.
fn formula_budget_in_force(phase: Phase, limit: usize) -> bool {
    phase == Phase::Formula && limit < GLOBAL.load(Ordering::Relaxed)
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
    let phase = current_phase();
    let mut text = StackText::new();
    let _ = if formula_budget_in_force(phase, limit) {
        write!(
            text,
            "Error: limits::ltl_memory\n\n  x the formula's memory budget of {} (--ltl-memory) was exceeded while {}\n  | (an allocation of {} with {} in use, {} of it before the construction began)\n  help: raise it with `--ltl-memory SIZE` (e.g. `--ltl-memory 8GiB`) or lift it with `--ltl-memory off`; formulas with many nested `X` over many propositions can have automata exponential in their number\n",
            Size(FORMULA_BUDGET.load(Ordering::Relaxed)),
            phase.describe(),
            Size(request),
            Size(in_use),
            Size(limit.saturating_sub(FORMULA_BUDGET.load(Ordering::Relaxed))),
        )
    } else {
        write!(
            text,
            "Error: limits::max_memory\n\n  x memory limit of {} exceeded while {}\n  | (an allocation of {} with {} already in use)\n  help: raise it with `--max-memory SIZE` (e.g. `--max-memory 8GiB`) or lift it with `--max-memory off`; large models also need `--max-states`\n",
            Size(limit),
            phase.describe(),
            Size(request),
            Size(in_use),
        )
    };
    text.print_and_exit()
}

/// Prints the diagnostic of a resident set over the limit and exits with
/// code 2.
#[cold]
fn exceeded_resident(rss: usize, heap: usize) -> ! {
    let limit = LIMIT.load(Ordering::Relaxed);
    let phase = current_phase();
    let mut text = StackText::new();
    let flag = if formula_budget_in_force(phase, limit) {
        "--ltl-memory"
    } else {
        "--max-memory"
    };
    let _ = write!(
        text,
        "Error: limits::max_memory\n\n  x memory limit of {} exceeded while {}\n  | (resident memory {} against {flag}, of it {} live heap; the rest is the allocator's overhead, the binary and the stacks)\n  help: raise it with `{flag} SIZE` or lift it with `{flag} off`\n",
        Size(limit),
        phase.describe(),
        Size(rss),
        Size(heap),
    );
    text.print_and_exit()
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
    /// Three quarters of the memory available to the process: the
    /// smaller of the physical memory (`MemTotal` of `/proc/meminfo`) and
    /// the memory limit of its cgroup and the cgroup's ancestors (v1
    /// `memory.limit_in_bytes`, v2 `memory.max`); no limit where neither
    /// is known.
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
            MemoryLimit::Auto => available_memory().map(|m| m / 4 * 3),
        }
    }
}

/// The memory available to this process: the smaller of the physical
/// memory and the cgroup limit ([`cgroup_limit`]).
pub fn available_memory() -> Option<usize> {
    match (physical_memory(), cgroup_limit()) {
        (Some(p), Some(c)) => Some(p.min(c)),
        (p, c) => p.or(c),
    }
}

/// The tightest memory limit of the cgroups this process is in, over the
/// cgroup and all its ancestors (a limit on a parent binds the children),
/// for cgroup v1 (`memory` controller, `memory.limit_in_bytes`) and v2
/// (`memory.max`). Values of 2^62 bytes and more, and `max`, mean no
/// limit. `None` when no limit is found (no cgroup file system, or none
/// set).
pub fn cgroup_limit() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let mut best: Option<usize> = None;
    for line in text.lines() {
        // `hierarchy-id:controllers:path`; v2 has id 0 and no controllers.
        let mut parts = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) = (parts.next(), parts.next(), parts.next())
        else {
            continue;
        };
        let candidates: &[(&str, &str)] = if controllers.is_empty() {
            &[
                ("/sys/fs/cgroup", "memory.max"),
                ("/sys/fs/cgroup/unified", "memory.max"),
            ]
        } else if controllers.split(',').any(|c| c == "memory") {
            &[("/sys/fs/cgroup/memory", "memory.limit_in_bytes")]
        } else {
            continue;
        };
        for (root, file) in candidates {
            // The cgroup itself and each ancestor up to the mount's root
            // (in a cgroup namespace the path may not exist under the
            // mount: the root's own file is then the nearest limit).
            let mut dir = path.trim_end_matches('/').to_string();
            loop {
                let f = format!("{root}{dir}/{file}");
                if let Some(limit) = read_limit(&f) {
                    best = Some(best.map_or(limit, |b| b.min(limit)));
                }
                match dir.rfind('/') {
                    Some(i) => dir.truncate(i),
                    None => break,
                }
                if dir.is_empty() {
                    if let Some(limit) = read_limit(&format!("{root}/{file}")) {
                        best = Some(best.map_or(limit, |b| b.min(limit)));
                    }
                    break;
                }
            }
        }
    }
    best
}

/// A cgroup memory limit file: bytes, or `None` for `max`, an unlimited
/// value (≥ 2^62) or an unreadable file.
fn read_limit(path: &str) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: u64 = text.trim().parse().ok()?;
    (v < 1 << 62).then_some(v as usize)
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
    fn resident_set_is_read_from_proc_status() {
        let status = b"Name:\tshieldc\nVmPeak:\t  20000 kB\nVmRSS:\t   1234 kB\nThreads:\t1\n";
        assert_eq!(resident_bytes(status), Some(1234 * 1024));
        assert_eq!(resident_bytes(b"Name:\tx\n"), None);
        // This process has a resident set.
        let own = std::fs::read("/proc/self/status").unwrap();
        assert!(resident_bytes(&own).is_some_and(|b| b > 0));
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
