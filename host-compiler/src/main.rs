//! `shieldc`, the shield compiler.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
mod limits;

/// Every heap allocation of `shieldc` is counted, for `--max-memory`.
#[global_allocator]
static ALLOC: limits::CountingAlloc = limits::CountingAlloc;

/// Compiles safety LTL formulas and labelled MDPs into shield tables.
#[derive(Debug, Parser)]
#[command(name = "shieldc", version = version_text(), about)]
struct Cli {
    /// Heap limit: `auto` (3/4 of the physical memory), `off`, or a size
    /// such as `4GiB`, `512MiB`. Past it shieldc stops with exit code 2
    /// and names the phase (model, formula, synthesis, output).
    #[arg(long, global = true, value_name = "SIZE", default_value = "auto")]
    max_memory: limits::MemoryLimit,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Compile a shield table from a model and a formula.
    Compile(cli::compile::Args),
    /// Compute the winning region and allowed actions without writing a table.
    Solve(cli::solve::Args),
    /// Print what a table holds.
    Inspect(cli::inspect::Args),
    /// Re-verify a table against its model and formula.
    Check(cli::check::Args),
    /// Explain why an action is blocked in a state.
    Explain(cli::explain::Args),
    /// Build the bad-prefix DFA of a formula and export it.
    Monitor(cli::monitor::Args),
    /// Explore a model and print its size.
    Explore(cli::explore::Args),
    /// Learn an interval MDP from a skeleton model and traces.
    Learn(cli::learn::Args),
    /// Run a table over a CAN log on the host.
    Simulate(cli::simulate::Args),
    /// Write a table to a microcontroller's table region with probe-rs.
    Flash(cli::flash::Args),
    /// Draw a DFA or a heat map of the winning region.
    Render(cli::render::Args),
    /// Generate an Ed25519 key pair for signing tables.
    Keygen(cli::keygen::Args),
    /// Sign a table with a secret key.
    Sign(cli::sign::Args),
    /// Write the fail-safe record of a table's binding (for a gateway
    /// without a valid table).
    FailSafeRecord(cli::failsafe::Args),
    /// Multi-agent shields: coalition regions and per-agent tables.
    Multi(cli::multi::Args),
}

/// What `shieldc --version` prints after the name: the crate version and
/// the formats the tables it writes use (taken from `shield-core`, the
/// runtime that reads them), so a user can match a compiler to a firmware.
fn version_text() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        format!(
            "{} (writes table format {}, binding section version {})",
            env!("CARGO_PKG_VERSION"),
            shield_core::header::FORMAT_VERSION,
            shield_core::binding::BINDING_VERSION,
        )
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    limits::set_limit(cli.max_memory.bytes());
    let result = match cli.command {
        Command::Compile(a) => cli::compile::run(a),
        Command::Solve(a) => cli::solve::run(a),
        Command::Inspect(a) => cli::inspect::run(a),
        Command::FailSafeRecord(a) => cli::failsafe::run(a),
        Command::Check(a) => cli::check::run(a),
        Command::Explain(a) => cli::explain::run(a),
        Command::Monitor(a) => cli::monitor::run(a),
        Command::Explore(a) => cli::explore::run(a),
        Command::Learn(a) => cli::learn::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Flash(a) => cli::flash::run(a),
        Command::Render(a) => cli::render::run(a),
        Command::Keygen(a) => cli::keygen::run(a),
        Command::Sign(a) => cli::sign::run(a),
        Command::Multi(a) => cli::multi::run(a),
    };
    match result {
        Ok(code) => code,
        Err(report) => {
            eprintln!("{report:?}");
            ExitCode::from(2)
        }
    }
}
