//! Memory bombs in a 1 GiB cgroup end with exit code 2, never with the OOM
//! killer's 137 (issue #24).
//!
//! `--max-memory auto` is three quarters of the memory available to the
//! process, which is the smaller of the physical memory and the cgroup's
//! limit; the allocator checks the live heap on every allocation and the
//! resident set every 16 MiB of heap growth (`host-compiler/src/limits.rs`).
//! The test creates a memory cgroup of 1 GiB (v2 or v1, which needs root),
//! runs each bomb inside it with the default limits, and asserts exit 2
//! (within 10 s for the budgets, which answer before memory grows). Where no cgroup can be created it prints a visible `SKIP:`.
//!
//! The bombs are written here (none is read from outside the repository):
//! a formula that doubles 24 times, six modules of ten synchronising
//! commands, a model of 10^9 states with `--max-states off`, and a formula
//! of sixteen nested `X` in an exclusive or with `--ltl-memory off` (only
//! `--max-memory auto` then stands between it and the cgroup).

mod cli_support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use cli_support::tmp as tmp_in;

fn tmp(name: &str) -> PathBuf {
    tmp_in("cgroup_memory", name)
}

/// A memory cgroup of `limit` bytes, removed on drop.
struct Cgroup {
    dir: PathBuf,
}

impl Cgroup {
    fn create(limit: u64) -> Result<Cgroup, String> {
        let name = format!("shieldc-test-{}", std::process::id());
        // cgroup v2: the unified hierarchy with the memory controller.
        for root in ["/sys/fs/cgroup", "/sys/fs/cgroup/unified"] {
            let controllers = Path::new(root).join("cgroup.controllers");
            if let Ok(c) = std::fs::read_to_string(&controllers) {
                if !c.split_whitespace().any(|x| x == "memory") {
                    continue;
                }
                let dir = Path::new(root).join(&name);
                if std::fs::create_dir(&dir).is_ok() {
                    if std::fs::write(dir.join("memory.max"), limit.to_string()).is_ok() {
                        let _ = std::fs::write(dir.join("memory.swap.max"), "0");
                        return Ok(Cgroup { dir });
                    }
                    let _ = std::fs::remove_dir(&dir);
                }
            }
        }
        // cgroup v1: the memory controller's own hierarchy.
        let root = Path::new("/sys/fs/cgroup/memory");
        let dir = root.join(&name);
        std::fs::create_dir(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let cg = Cgroup { dir };
        std::fs::write(cg.dir.join("memory.limit_in_bytes"), limit.to_string())
            .map_err(|e| format!("cannot set the cgroup's limit: {e}"))?;
        // Without swap accounting the limit is on RAM alone; with it, swap
        // is kept out too.
        let _ = std::fs::write(
            cg.dir.join("memory.memsw.limit_in_bytes"),
            limit.to_string(),
        );
        Ok(cg)
    }

    /// Runs `shieldc args` inside the cgroup: (exit code, stderr, time).
    fn run(&self, args: &[&str]) -> (Option<i32>, String, Duration) {
        let procs = self.dir.join("cgroup.procs");
        let start = Instant::now();
        let o = Command::new("sh")
            .arg("-c")
            .arg("echo $$ > \"$0\" && exec \"$@\"")
            .arg(&procs)
            .arg(env!("CARGO_BIN_EXE_shieldc"))
            .args(args)
            .output()
            .expect("sh runs");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        #[cfg(unix)]
        let code = {
            use std::os::unix::process::ExitStatusExt;
            o.status.code().or(o.status.signal().map(|s| 128 + s))
        };
        #[cfg(not(unix))]
        let code = o.status.code();
        (code, err, start.elapsed())
    }
}

impl Drop for Cgroup {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir(&self.dir);
    }
}

fn write(name: &str, text: &str) -> String {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

fn doubling_formulas(depth: u32) -> String {
    let mut s = String::from("mdp\nformula g0 = x;\n");
    for i in 0..depth {
        s.push_str(&format!("formula g{} = g{i} + g{i};\n", i + 1));
    }
    s.push_str(&format!(
        "module m\n  x : [0..1] init 0;\n  [a] g{depth} > 0 -> (x'=0);\n  [a] g{depth} = 0 -> (x'=1);\nendmodule\n"
    ));
    s
}

fn synchronising(modules: u32, commands: u32) -> String {
    let mut s = String::from("mdp\n");
    for m in 0..modules {
        s.push_str(&format!("module m{m}\n  x{m} : [0..{commands}] init 0;\n"));
        for c in 0..commands {
            s.push_str(&format!("  [go] true -> (x{m}'={c});\n"));
        }
        s.push_str("endmodule\n");
    }
    s
}

/// 10^9 reachable states: three counters of 1000 values each.
fn huge_state_space() -> String {
    let mut s = String::from("mdp\nmodule m\n");
    for v in ["a", "b", "c"] {
        s.push_str(&format!("  {v} : [0..999] init 0;\n"));
    }
    for v in ["a", "b", "c"] {
        s.push_str(&format!("  [{v}] {v} < 999 -> ({v}'={v}+1);\n"));
    }
    s.push_str("endmodule\nlabel \"bad\" = a = 999 & b = 999 & c = 999;\n");
    s
}

fn xor_formula() -> String {
    let terms: Vec<String> = (0..16).map(|i| format!("X[{i}] p{i}")).collect();
    format!("G({})", terms.join(" xor "))
}

#[test]
fn bombs_in_a_1_gib_cgroup_exit_2_not_137() {
    if !cfg!(target_os = "linux") {
        println!("SKIP: cgroups are Linux-only");
        return;
    }
    let cg = match Cgroup::create(1 << 30) {
        Ok(cg) => cg,
        Err(why) => {
            println!("SKIP: no memory cgroup of 1 GiB can be created here ({why}); the bombs are not run inside one");
            return;
        }
    };
    let fd24 = write("fd24.prism", &doubling_formulas(24));
    let sync = write("sync6x10.prism", &synchronising(6, 10));
    let huge = write("huge.prism", &huge_state_space());
    let xor = xor_formula();
    let out = tmp("out.bin").to_string_lossy().into_owned();
    let cases: Vec<(&str, Vec<&str>, &str)> = vec![
        (
            "formula doubled 24 times",
            vec![
                "compile",
                "--model",
                &fd24,
                "--formula",
                "G true",
                "-o",
                &out,
            ],
            "model::invalid",
        ),
        (
            "six modules of ten synchronising commands",
            vec!["explore", "--model", &sync, "--max-states", "1000"],
            "model::too_many_choices",
        ),
        (
            "10^9 states, --max-states off",
            vec!["explore", "--model", &huge, "--max-states", "off"],
            "limits::max_memory",
        ),
        (
            "16 nested X in an exclusive or, --ltl-memory off",
            vec!["monitor", &xor, "--ltl-memory", "off", "-o", &out],
            "limits::max_memory",
        ),
        (
            "16 nested X in an exclusive or, default limits",
            vec!["monitor", &xor, "-o", &out],
            "limits::",
        ),
    ];
    for (what, args, code) in cases {
        let (status, err, took) = cg.run(&args);
        println!("{what}: exit {status:?} in {took:.1?}");
        assert_ne!(status, Some(137), "{what}: killed by the OOM killer\n{err}");
        assert_eq!(status, Some(2), "{what}: {err}");
        assert!(err.contains(code), "{what}: expected {code} in\n{err}");
        // The budgets answer at once; the bombs that fill the memory limit
        // take as long as the machine needs to allocate 768 MiB (5 s alone,
        // 15 s beside a parallel test run), so only the budgets are timed.
        if !code.starts_with("limits::") {
            assert!(took < Duration::from_secs(10), "{what}: took {took:?}");
        }
    }
}
