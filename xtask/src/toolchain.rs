//! Choosing how to build for bare-metal Arm targets.
//!
//! Two routes produce the same binaries:
//!
//! * **rustup**: the target's prebuilt `core` is installed
//!   (`rustup target add thumbv7em-none-eabihf`); a plain
//!   `cargo build --target ...` with the toolchain running the xtask.
//! * **Debian**: no prebuilt `core` (rustup cannot download it here). Debian's
//!   `rustc-web`/`cargo-web` (in `/usr/bin`) compile `core` from
//!   `rust-web-src` with `-Zbuild-std=core` (enabled on a stable compiler by
//!   `RUSTC_BOOTSTRAP=1` in the process environment), linking with `ld.lld`
//!   from `lld`.
//!
//! The route is chosen per target at run time, so nothing in the
//! repository's cargo configuration forces build-std on users of the normal
//! route. On the Debian route the xtask installs the missing packages with
//! `apt-get` when it runs as root on Debian, and says what it installs.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// How to build for one target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// rustup has the target's standard library: plain `cargo build`.
    Rustup,
    /// Debian's toolchain compiles `core` itself (`-Zbuild-std=core`).
    DebianBuildStd,
}

/// Debian's cargo and rustc (rustc-web/cargo-web install them here).
const DEBIAN_BIN: &str = "/usr/bin";
/// Where rust-web-src puts the standard library sources build-std needs.
const DEBIAN_RUST_SRC: &str = "/usr/lib/rustlib/src/rust/library/core";

/// The tools of the Debian route and the packages that provide them.
const DEBIAN_TOOLS: [(&str, &str); 5] = [
    ("/usr/bin/cargo", "cargo-web"),
    ("/usr/bin/rustc", "rustc-web"),
    (DEBIAN_RUST_SRC, "rust-web-src"),
    ("/usr/bin/ld.lld", "lld"),
    ("/usr/bin/qemu-system-arm", "qemu-system-arm"),
];

/// The route for `target`: rustup when `rustup target list --installed`
/// names it, else the Debian route.
pub fn route_for(target: &str) -> Route {
    let installed = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .stderr(Stdio::null())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    if installed.lines().any(|l| l.trim() == target) {
        Route::Rustup
    } else {
        Route::DebianBuildStd
    }
}

/// The packages the Arm build of `target` lacks, without installing
/// anything (empty: it can build; `cargo xtask demo` asks before it
/// builds the firmware).
pub fn missing_for(target: &str) -> Vec<&'static str> {
    if route_for(target) == Route::Rustup {
        return Vec::new();
    }
    DEBIAN_TOOLS
        .iter()
        .filter(|(path, _)| !Path::new(path).exists())
        .map(|(_, pkg)| *pkg)
        .collect()
}

/// The C cross-compiler of the C interface's QEMU test firmware (`cargo
/// xtask ffi`) and its package.
const ARM_C_TOOLS: [(&str, &str); 1] = [("/usr/bin/arm-none-eabi-gcc", "gcc-arm-none-eabi")];

/// The Arm C compiler `cargo xtask ffi` links its C test firmware with.
pub const ARM_CC: &str = ARM_C_TOOLS[0].0;

/// Makes sure the tools of the Debian route (and QEMU) are present,
/// installing the missing packages with `apt-get` when running as root on
/// Debian. Returns an error naming what to install otherwise.
pub fn ensure_debian_tools() -> Result<(), String> {
    ensure_packages(
        &DEBIAN_TOOLS,
        "Arm build (core from source, lld, QEMU)",
        ", or a rustup toolchain with the thumbv* targets installed",
    )
}

/// Makes sure Debian's `gcc-arm-none-eabi` (the C compiler of the C
/// interface's test firmware) is present, installing it like
/// [`ensure_debian_tools`].
pub fn ensure_arm_c_compiler() -> Result<(), String> {
    ensure_packages(&ARM_C_TOOLS, "C test firmware of shield-ffi", "")
}

/// Installs the packages of `tools` whose files are missing (`why` says
/// what they are for; `otherwise` is appended to the error without root
/// or apt-get).
fn ensure_packages(tools: &[(&str, &str)], why: &str, otherwise: &str) -> Result<(), String> {
    let missing: Vec<&str> = tools
        .iter()
        .filter(|(path, _)| !Path::new(path).exists())
        .map(|(_, pkg)| *pkg)
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    let is_root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    let has_apt = Path::new("/usr/bin/apt-get").exists();
    if !(is_root && has_apt) {
        return Err(format!(
            "the {why} needs {} (Debian: `sudo apt-get install {}`){otherwise}",
            missing.join(", "),
            missing.join(" ")
        ));
    }
    println!(
        "toolchain: installing {} with apt-get ({why})",
        missing.join(", ")
    );
    let apt = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .map_err(|e| format!("could not run apt-get: {e}"))
            .and_then(|s| {
                if s.success() {
                    Ok(())
                } else {
                    Err(format!("apt-get {} failed with {s}", args.join(" ")))
                }
            })
    };
    apt(&["update", "-qq"])?;
    let mut args = vec!["install", "-y", "-qq", "--no-install-recommends"];
    args.extend(&missing);
    apt(&args)
}

pub use crate::util::repo_root;

/// The firmware workspace.
pub fn firmware_dir() -> PathBuf {
    repo_root().join("firmware")
}

/// The firmware workspace's target directory (kept between runs so that
/// build-std compiles `core` once per target).
pub fn firmware_target_dir() -> PathBuf {
    std::env::var_os("SHIELD_FIRMWARE_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| firmware_dir().join("target"))
}

/// A `cargo build --target <target>` command in the firmware workspace,
/// set up for the target's route. Add `-p`, `--features`, `--release`.
pub fn cargo_build(target: &str) -> Result<Command, String> {
    cargo_build_in(target, &firmware_dir(), &firmware_target_dir())
}

/// [`cargo_build`] in the workspace at `dir`, building into `target_dir`
/// (`cargo xtask ffi` builds the root workspace's `shield-ffi` this way).
pub fn cargo_build_in(target: &str, dir: &Path, target_dir: &Path) -> Result<Command, String> {
    let route = route_for(target);
    let mut cmd;
    match route {
        Route::Rustup => {
            cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
            cmd.args(["build", "--target", target]);
        }
        Route::DebianBuildStd => {
            ensure_debian_tools()?;
            cmd = Command::new(Path::new(DEBIAN_BIN).join("cargo"));
            // Debian's cargo must drive Debian's rustc: put /usr/bin first
            // and drop what a rustup proxy may have set.
            let path = std::env::var_os("PATH").unwrap_or_default();
            let mut paths = vec![PathBuf::from(DEBIAN_BIN)];
            paths.extend(std::env::split_paths(&path));
            let joined = std::env::join_paths(paths).map_err(|e| e.to_string())?;
            cmd.env("PATH", joined)
                .env_remove("RUSTUP_TOOLCHAIN")
                .env_remove("RUSTC")
                .env_remove("RUSTDOC")
                .env_remove("CARGO")
                .env("RUSTC_BOOTSTRAP", "1")
                .env(linker_env(target), "ld.lld");
            cmd.args(["build", "-Zbuild-std=core", "--target", target]);
        }
    }
    // The xtask runs under the root workspace's cargo, whose variables must
    // not leak into the firmware build.
    for var in ["CARGO_TARGET_DIR", "CARGO_MANIFEST_DIR", "CARGO_PKG_NAME"] {
        cmd.env_remove(var);
    }
    cmd.current_dir(dir).env("CARGO_TARGET_DIR", target_dir);
    Ok(cmd)
}

/// `CARGO_TARGET_<TRIPLE>_LINKER` for `target`.
fn linker_env(target: &str) -> String {
    format!(
        "CARGO_TARGET_{}_LINKER",
        target.to_uppercase().replace(['-', '.'], "_")
    )
}

/// Runs `cmd`, echoing it; an error names it and its status.
pub fn run(cmd: &mut Command) -> Result<(), String> {
    let shown = describe(cmd);
    println!("$ {shown}");
    let status = cmd
        .status()
        .map_err(|e| format!("could not start `{shown}`: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("`{shown}` failed with {status}"))
    }
}

/// The command line of `cmd`, for messages.
pub fn describe(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Where the firmware build put binary `bin` for `target` (release profile).
pub fn firmware_binary(target: &str, bin: &str) -> PathBuf {
    firmware_target_dir().join(target).join("release").join(bin)
}
