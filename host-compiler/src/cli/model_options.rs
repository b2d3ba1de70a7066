//! The model-loading options every command that explores a model shares
//! (`--const`, `--max-states`, `--fix-deadlocks`; `--max-memory` is a
//! global flag of `shieldc`), and the one function that loads a model with
//! them. Every exploring command flattens [`ModelOptions`] (or, for
//! `multi`, whose games take no constants, [`StateCap`] through
//! [`StateLimit`]), so the flags and their defaults cannot drift apart.

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use miette::{miette, Report};

use host_compiler::model::error::approx_count;
use host_compiler::model::{
    drn, json, umb, ExploreProgress, Format, LoadOptions, Mdp, ProgressHook, DEFAULT_MAX_STATES,
};
use host_compiler::pipeline;

/// A `--max-states` value: a number of states, or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateCap(pub Option<u64>);

impl std::str::FromStr for StateCap {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let t = s.trim();
        if matches!(
            t.to_ascii_lowercase().as_str(),
            "off" | "none" | "unlimited"
        ) {
            return Ok(StateCap(None));
        }
        let digits: String = t.chars().filter(|&c| c != '_').collect();
        match digits.parse::<u64>() {
            Ok(n) if n > 0 => Ok(StateCap(Some(n))),
            _ => Err(format!(
                "`{s}` is not a number of states (e.g. `1000000`, `1_000_000`, `off`)"
            )),
        }
    }
}

impl std::fmt::Display for StateCap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(n) => write!(f, "{n}"),
            None => f.write_str("off"),
        }
    }
}

/// `--max-states` alone, for commands whose models take no constants.
#[derive(Debug, Clone, clap::Args)]
pub struct StateLimit {
    /// Stop with exit code 2 once the model has more states than this
    /// (`off`: no cap; the exploration then runs until `--max-memory`).
    #[arg(long, value_name = "N|off", default_value_t = StateCap(Some(DEFAULT_MAX_STATES)))]
    pub max_states: StateCap,
}

/// Model-loading options shared by every command that explores a model.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelOptions {
    /// Values of undefined constants, `N=2,K=4` (repeatable).
    #[arg(long = "const", value_name = "NAME=VALUE,...")]
    pub consts: Vec<String>,
    #[command(flatten)]
    pub limit: StateLimit,
    /// Add self-loops to deadlock states instead of reporting them as an error.
    #[arg(long)]
    pub fix_deadlocks: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            consts: Vec::new(),
            limit: StateLimit {
                max_states: StateCap(Some(DEFAULT_MAX_STATES)),
            },
            fix_deadlocks: false,
        }
    }
}

impl ModelOptions {
    /// The loader's options: the `--const` values after `before` (e.g. a
    /// `shield.toml`'s), the state cap, and a progress line on stderr.
    pub fn load_options(&self, before: Vec<(String, String)>) -> miette::Result<LoadOptions> {
        let mut consts = before;
        consts.extend(parse_consts(&self.consts)?);
        Ok(LoadOptions {
            consts,
            max_states: self.limit.max_states.0,
            fix_deadlocks: self.fix_deadlocks,
            progress: progress_lines("exploring the model"),
        })
    }
}

/// Splits `--const` values `N=2,K=4` into pairs.
pub fn parse_consts(items: &[String]) -> miette::Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    for item in items {
        out.extend(
            LoadOptions::parse_consts(item)
                .map_err(|e| miette!("--const expects NAME=VALUE: {e}"))?,
        );
    }
    Ok(out)
}

pub use host_compiler::pipeline::LoadedModel;

/// Loads `path` with `options`: the library's [`pipeline::load_model`]
/// with the terminal observer (phases for the memory budget; a note when
/// a PRISM model declares more valuations than the state cap).
pub fn load_model(path: &Path, options: &LoadOptions) -> miette::Result<LoadedModel> {
    pipeline::load_model(
        pipeline::ModelInput::File(path),
        options,
        &mut super::synth_inputs::Bars::new(),
    )
    .map_err(Report::new)
}

/// Writes `mdp` to `path` in the format of its extension: `.drn`, `.json`
/// or `.umb` (`default`, if given, for any other extension).
pub fn write_model(path: &Path, mdp: &Mdp, default: Option<Format>) -> miette::Result<()> {
    use miette::{IntoDiagnostic, WrapErr};
    let bytes = match Format::of_path(path).or(default) {
        Some(Format::Drn) => drn::write(mdp).into_bytes(),
        Some(Format::Json) => json::write(mdp).into_bytes(),
        Some(Format::Umb) => umb::write(mdp),
        _ => {
            return Err(miette!(
                "cannot write a model to {}: the extension must be .drn, .json or .umb",
                path.display()
            ))
        }
    };
    std::fs::write(path, bytes)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write {}", path.display()))
}

/// How often a long phase prints its progress line.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(3);

/// A [`ProgressHook`] that prints `phase: N states expanded, M found
/// (R states/s)` on stderr every [`PROGRESS_INTERVAL`] (the explorer calls
/// it once per [`ProgressHook::EVERY`] states, so the time check is rare).
pub fn progress_lines(phase: &'static str) -> ProgressHook {
    let start = Instant::now();
    let last = Mutex::new(start);
    ProgressHook(Some(Arc::new(move |p: ExploreProgress| {
        let now = Instant::now();
        let Ok(mut last) = last.lock() else { return };
        if now.duration_since(*last) < PROGRESS_INTERVAL {
            return;
        }
        *last = now;
        let secs = now.duration_since(start).as_secs_f64().max(1e-9);
        let line = format!(
            "{phase}: {} states expanded, {} found ({} states/s, {:.0} s)",
            p.expanded,
            p.found,
            approx_count(p.expanded as f64 / secs),
            secs
        );
        eprintln!("{line}");
    })))
}

/// The variable valuation of model state `s` as a JSON object
/// `{"x": 2, "y": 0}` (booleans as 0/1), or `None` for a model without
/// valuations (DRN, JSON).
pub fn valuation_json(mdp: &Mdp, s: u32) -> Option<serde_json::Value> {
    let v = mdp.valuations.as_ref()?;
    let w = v.names.len();
    let row = v.values.get(s as usize * w..(s as usize + 1) * w)?;
    let map: serde_json::Map<String, serde_json::Value> = v
        .names
        .iter()
        .zip(row)
        .map(|(n, &x)| (n.clone(), x.into()))
        .collect();
    Some(map.into())
}
