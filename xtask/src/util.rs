//! Running commands from the task runner.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The repository root (the parent of `xtask/`).
///
/// From `CARGO_MANIFEST_DIR` as `cargo run` (the `cargo xtask` alias) sets
/// it for this run, and only without it from the value compiled in: the
/// xtask binary is reused by every checkout that shares a cargo target
/// directory, so the compiled-in path may name another checkout (one whose
/// sources are older, or gone).
pub fn repo_root() -> PathBuf {
    let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    manifest_dir
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// A command to run, printed before it runs.
pub struct Cmd {
    inner: Command,
    quiet: bool,
}

impl Cmd {
    /// A command running `program` in the repository root.
    pub fn new(program: &str) -> Self {
        let mut inner = Command::new(program);
        inner.current_dir(repo_root());
        Cmd {
            inner,
            quiet: false,
        }
    }

    /// Adds arguments.
    pub fn args<I, S>(mut self, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<std::ffi::OsStr>,
    {
        self.inner.args(args);
        self
    }

    /// Adds a path argument.
    pub fn arg_path(mut self, path: &Path) -> Self {
        self.inner.arg(path);
        self
    }

    /// Runs with stdout and stderr appended to `log` (and echoed command);
    /// reports whether it exited with 0.
    pub fn run_logged(mut self, log: &Path) -> bool {
        println!("$ {}  > {}", describe(&self.inner), log.display());
        let Ok(file) = std::fs::File::create(log) else {
            return false;
        };
        let Ok(err) = file.try_clone() else {
            return false;
        };
        self.inner.stdout(file).stderr(err);
        self.inner.status().map(|s| s.success()).unwrap_or(false)
    }

    /// Sets an environment variable.
    pub fn env(mut self, key: &str, value: impl AsRef<std::ffi::OsStr>) -> Self {
        self.inner.env(key, value);
        self
    }

    /// Runs in `dir`.
    pub fn dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.inner.current_dir(dir);
        self
    }

    /// Neither echo the command nor show its output.
    pub fn quiet(mut self) -> Self {
        self.quiet = true;
        self.inner.stdout(Stdio::null()).stderr(Stdio::null());
        self
    }

    /// Runs and reports whether it exited with 0 (false if it could not start).
    pub fn status_ok(mut self) -> bool {
        if !self.quiet {
            println!("$ {}", describe(&self.inner));
        }
        self.inner.status().map(|s| s.success()).unwrap_or(false)
    }
}

fn describe(c: &Command) -> String {
    let mut s = c.get_program().to_string_lossy().into_owned();
    for a in c.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// `cargo` of the toolchain running the xtask.
pub fn cargo() -> Cmd {
    Cmd::new(&std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

/// Runs a command; an error names it and its exit status.
pub fn run(mut cmd: Cmd) -> Result<(), String> {
    println!("$ {}", describe(&cmd.inner));
    let status = cmd
        .inner
        .status()
        .map_err(|e| format!("could not start `{}`: {e}", describe(&cmd.inner)))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("`{}` failed with {status}", describe(&cmd.inner)))
    }
}

/// Whether `program` is on the PATH.
pub fn command_exists(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}
