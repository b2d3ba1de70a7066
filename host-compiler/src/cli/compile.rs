//! `shieldc compile`: model + formula → shield table.
//!
//! Settings come from flags or from a `shield.toml` file (see
//! `docs/shieldc.md`); flags given together with a file override it. The
//! work is the library's [`pipeline::compile`]: this module turns flags and
//! the file into a [`CompileRequest`] and prints the report.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use miette::{miette, IntoDiagnostic, Report, WrapErr};

use host_compiler::emit::EmitOptions;
use host_compiler::model::LoadOptions;
use host_compiler::pipeline::{self, CompileRequest, Compiled, ModelInput};
use host_compiler::synth::{self, quotient, Synthesis};

use super::synth_inputs::quant_options;
use super::synth_inputs::{Bars, Inputs, Loaded, LtlArgs, QuantArgs};

/// Arguments of `shieldc compile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A `shield.toml` with the settings (flags override it).
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub inputs: Inputs,
    #[command(flatten)]
    pub ltl: LtlArgs,
    #[command(flatten)]
    pub quant: QuantArgs,
    /// Store quantised per-action safety values so that thresholds can be
    /// changed at run time (`Shield::allowed_at_least`/`allowed_relative`).
    #[arg(long)]
    pub runtime_threshold: bool,
    /// Preference order of replacement actions, `a,b,c`.
    #[arg(long, value_delimiter = ',')]
    pub fallback: Vec<String>,
    /// The fail-safe action (default: the first `--fallback` action, else action 0).
    #[arg(long)]
    pub fail_safe: Option<String>,
    /// Where to write the table.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Refuse to write a table whose initial state is not safe.
    #[arg(long)]
    pub require_safe_init: bool,
    /// Index the table by quotient blocks of model states and write the
    /// state → block map (JSON) here; the system must then report blocks.
    #[arg(long, value_name = "FILE")]
    pub quotient_map: Option<PathBuf>,
    /// When to index the table by quotient classes of model states:
    /// `auto` (default) whenever there are fewer classes than model states
    /// (the table's encoder maps the variables to the classes); `off` never.
    #[arg(long, value_enum, value_name = "MODE")]
    pub quotient: Option<QuotientMode>,
    /// Also compute the bisimulation quotient of the product and report its
    /// size (signature refinement: one pass over the product per round, and
    /// the number of rounds can reach the product's diameter).
    #[arg(long)]
    pub bisimulation: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// A CAN binding file (`docs/binding-format.md`) compiled into the
    /// table's binding section, for the firmware gateway.
    #[arg(long, value_name = "FILE")]
    pub binding: Option<PathBuf>,
    /// Sign the table with this secret key (from `shieldc keygen`).
    #[arg(long, value_name = "KEY")]
    pub sign: Option<PathBuf>,
    /// Write the signed security section with this security version: a
    /// device refuses tables below the highest version it has accepted,
    /// and boots the higher version whatever the slot sequences say
    /// (`docs/table-format.md`, "Security section"). Raise it for every
    /// release that must replace the previous ones.
    #[arg(long, value_name = "N")]
    pub security_version: Option<u32>,
    /// Write the security section with this product id (not 0): a device
    /// built for another product refuses the table.
    #[arg(long, value_name = "ID", value_parser = clap::value_parser!(u32).range(1..))]
    pub product_id: Option<u32>,
}

/// The `shield.toml` format (every key optional; see `docs/shieldc.md`).
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct Config {
    model: Option<PathBuf>,
    #[serde(default)]
    r#const: toml::Table,
    formula: Option<String>,
    risk: Option<f64>,
    relative: Option<f64>,
    horizon: Option<u32>,
    precision: Option<f64>,
    #[serde(default)]
    runtime_threshold: bool,
    #[serde(default)]
    fallback: Vec<String>,
    fail_safe: Option<String>,
    output: Option<PathBuf>,
    #[serde(default)]
    require_safe_init: bool,
    #[serde(default)]
    fix_deadlocks: bool,
    quotient_map: Option<PathBuf>,
    quotient: Option<QuotientMode>,
    binding: Option<PathBuf>,
    sign: Option<PathBuf>,
    security_version: Option<u32>,
    product_id: Option<u32>,
}

pub use host_compiler::pipeline::QuotientMode;

/// Which action the table sends when nothing is allowed, and why: a
/// default that matters for safety is never silent.
struct FailSafeReport {
    /// Its name (as displayed).
    name: String,
    /// Why it was chosen.
    why: &'static str,
    /// Whether neither `fail-safe` nor `fallback` chose it.
    defaulted: bool,
}

impl FailSafeReport {
    fn of(name: &str, opts: &EmitOptions) -> Self {
        let name = name.to_string();
        let (why, defaulted) = match (&opts.fail_safe, opts.fallback.first()) {
            (Some(_), _) => ("given by fail-safe", false),
            (None, Some(_)) => ("the first fallback action; no fail-safe given", false),
            (None, None) => (
                "no fail-safe or fallback given: the first action of the model, in declaration order",
                true,
            ),
        };
        FailSafeReport {
            name,
            why,
            defaulted,
        }
    }
}

/// What `compile` reports about the quotient.
struct QuotientReport {
    /// Row classes.
    blocks: u32,
    /// Whether the table is indexed by them.
    used: bool,
    /// Why (not).
    why: &'static str,
    /// Encoded size of the table by model states and by classes, both
    /// without binding and signature, when they differ.
    sizes: Option<(usize, usize)>,
}

fn quotient_reason(
    mode: QuotientMode,
    map: &Option<PathBuf>,
    binding: &Option<PathBuf>,
    rows: &quotient::Partition,
    mdp: &host_compiler::model::Mdp,
) -> &'static str {
    match mode {
        QuotientMode::Off => "quotient = off",
        _ if map.is_some() => "--quotient-map: the map is written too",
        _ if rows.blocks >= mdp.num_states => "no two model states are alike",
        _ if binding.is_some() => {
            "the table's encoder leads from the binding's variables to the classes"
        }
        _ => "the table's encoder leads from the variables to the classes",
    }
}

fn load_config(path: &Path) -> miette::Result<Config> {
    let text = std::fs::read_to_string(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {}", path.display()))?;
    let cfg: Config = toml::from_str(&text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        miette!(
            labels = vec![miette::LabeledSpan::at(span, "here")],
            "invalid shield.toml: {}",
            e.message()
        )
        .with_source_code(miette::NamedSource::new(
            path.display().to_string(),
            text.clone(),
        ))
    })?;
    // Paths in the file are relative to the file.
    let base = path.parent().unwrap_or(Path::new("."));
    let rel = |p: Option<PathBuf>| p.map(|p| if p.is_absolute() { p } else { base.join(p) });
    Ok(Config {
        model: rel(cfg.model),
        output: rel(cfg.output),
        quotient_map: rel(cfg.quotient_map),
        binding: rel(cfg.binding),
        sign: rel(cfg.sign),
        ..cfg
    })
}

fn ms(d: Duration) -> String {
    let ms = d.as_secs_f64() * 1e3;
    if ms < 1.0 {
        format!("{:.0} µs", ms * 1e3)
    } else {
        format!("{ms:.1} ms")
    }
}

/// Runs `shieldc compile`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let cfg = match &args.config {
        Some(p) => load_config(p)?,
        None => Config::default(),
    };
    let mut consts = Vec::new();
    for (k, v) in &cfg.r#const {
        let text = match v {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        // The same check as `--const` (one rule for every front end).
        consts.push(LoadOptions::const_pair(k, &text).map_err(|e| miette!("[const]: {e}"))?);
    }
    let load_options = args.inputs.load.load_options(consts)?;
    let model_path = args.inputs.model.clone().or(cfg.model.clone());
    let formula = args.inputs.formula.clone().or(cfg.formula.clone());
    let output = args
        .output
        .clone()
        .or(cfg.output.clone())
        .ok_or_else(|| miette!("no output file given (-o FILE)"))?;
    let qargs = QuantArgs {
        risk: args.quant.risk.or(cfg.risk),
        relative: args.quant.relative.or(if args.quant.risk.is_some() {
            None
        } else {
            cfg.relative
        }),
        horizon: args.quant.horizon.or(cfg.horizon),
        precision: args.quant.precision.or(cfg.precision),
        horizon_budget: args.quant.horizon_budget,
    };
    if qargs.risk.is_some() && qargs.relative.is_some() {
        return Err(miette!("`risk` and `relative` exclude each other"));
    }
    for warning in no_op_warnings(&qargs, &args.fallback, &cfg.fallback) {
        eprintln!("warning: {warning}");
    }
    let runtime_values = args.runtime_threshold || cfg.runtime_threshold;
    let emit_opts = EmitOptions {
        fail_safe: args.fail_safe.clone().or(cfg.fail_safe.clone()),
        fallback: if args.fallback.is_empty() {
            cfg.fallback.clone()
        } else {
            args.fallback.clone()
        },
        runtime_values,
    };
    let require_safe_init = args.require_safe_init || cfg.require_safe_init;
    let quotient_map = args.quotient_map.clone().or(cfg.quotient_map.clone());
    let quotient_mode = args.quotient.or(cfg.quotient).unwrap_or_default();
    let binding_path = args.binding.clone().or(cfg.binding.clone());
    let sign_path = args.sign.clone().or(cfg.sign.clone());
    let security_version = args.security_version.or(cfg.security_version);
    let product_id = args.product_id.or(cfg.product_id);
    if product_id == Some(0) {
        return Err(miette!(
            "`product-id = 0` means any product: leave it out instead"
        ));
    }
    let security =
        (security_version.is_some() || product_id.is_some()).then(|| shield_core::Security {
            version: security_version.unwrap_or(0),
            key_id: 0,
            product_id: product_id.unwrap_or(0),
        });
    let model_path = model_path.ok_or_else(|| miette!("no model given (--model FILE)"))?;
    let formula = formula.ok_or_else(|| miette!("no formula given (--formula F)"))?;
    let request = CompileRequest {
        model: ModelInput::File(&model_path),
        load: LoadOptions {
            fix_deadlocks: load_options.fix_deadlocks || cfg.fix_deadlocks,
            ..load_options
        },
        formula: &formula,
        ltl: args.ltl.options(),
        quant: quant_options(&qargs, runtime_values),
        emit: emit_opts,
        quotient: quotient_mode,
        quotient_map: quotient_map.is_some(),
        binding: binding_path.as_deref(),
        sign: sign_path.as_deref(),
        security,
        bisimulation: args.bisimulation,
    };
    let compiled = pipeline::compile(&request, &mut Bars::new()).map_err(Report::new)?;
    let Compiled {
        bytes,
        inputs: loaded,
        synthesis: syn,
        summary,
        rows,
        use_quotient,
        sizes,
        fail_safe,
        encoder: emitted_encoder,
        bisimulation_blocks,
        emit_time,
    } = compiled;
    let emit_opts = &request.emit;
    let fail_safe = FailSafeReport::of(&fail_safe, emit_opts);
    let quotient_report = QuotientReport {
        blocks: rows.blocks,
        used: use_quotient,
        why: quotient_reason(
            quotient_mode,
            &quotient_map,
            &binding_path,
            &rows,
            &loaded.mdp,
        ),
        sizes,
    };

    let safe_init = summary.initial_allowed;
    let written = safe_init || !require_safe_init;
    if written {
        std::fs::write(&output, &bytes)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write {}", output.display()))?;
        if let Some(map) = &quotient_map {
            let json =
                serde_json::to_string(&quotient::QuotientMap::of(&rows)).into_diagnostic()?;
            std::fs::write(map, json)
                .into_diagnostic()
                .wrap_err_with(|| format!("cannot write {}", map.display()))?;
        }
    }
    if args.json {
        let mut v = serde_json::to_value(&summary).into_diagnostic()?;
        v["bytes"] = bytes.len().into();
        v["written"] = written.into();
        v["quotient_blocks"] = rows.blocks.into();
        v["quotient_used"] = use_quotient.into();
        v["quotient_table_bytes"] = quotient_report.sizes.map(|(_, q)| q).into();
        v["model_state_table_bytes"] = quotient_report.sizes.map(|(m, _)| m).into();
        v["bisimulation_blocks"] = bisimulation_blocks.into();
        v["fail_safe"] = fail_safe.name.clone().into();
        v["fail_safe_reason"] = fail_safe.why.into();
        v["encoder_form"] = emitted_encoder.form().into();
        v["encoder_bytes"] = emitted_encoder.encoder.map_bytes().into();
        v["encoder_dense_bytes"] = emitted_encoder.dense_bytes.into();
        v["encoder_diagram_bytes"] = emitted_encoder.diagram_bytes.into();
        v["security"] = security_json(&bytes);
        println!("{v}");
    } else {
        print_summary(
            &loaded,
            &syn,
            &summary,
            bytes.len(),
            &quotient_report,
            bisimulation_blocks,
            emit_time,
        );
        println!(
            "fail-safe action         {} ({})",
            fail_safe.name, fail_safe.why
        );
        print_encoder(&emitted_encoder);
        if let Some(line) = security_line(&bytes) {
            println!("security                 {line}");
        }
        if written {
            println!("wrote {}", output.display());
        }
    }
    if fail_safe.defaulted {
        eprintln!(
            "note: no fail-safe action given: the table uses `{}` ({}); choose it with \
             `--fail-safe NAME` or `fail-safe = \"NAME\"`",
            fail_safe.name, fail_safe.why
        );
    }
    if !safe_init {
        eprintln!(
            "warning: the initial state is not safe: no strategy avoids the violation from it{}",
            if written {
                "; the table was written anyway (its shield emits the fail-safe action from the start)"
            } else {
                "; no table written (--require-safe-init)"
            }
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The written table's security section (`null` without one), as
/// `shieldc inspect --json` shows it.
fn security_json(bytes: &[u8]) -> serde_json::Value {
    shield_core::Table::from_bytes(bytes)
        .ok()
        .and_then(|t| t.security())
        .map_or(serde_json::Value::Null, |s| {
            host_compiler::signing::security_json(&s)
        })
}

/// The written table's security section as one line, if it has one.
fn security_line(bytes: &[u8]) -> Option<String> {
    let t = shield_core::Table::from_bytes(bytes).ok()?;
    t.security()
        .map(|s| host_compiler::signing::security_text(&s))
}

fn print_encoder(e: &host_compiler::encoder::EncoderChoice) {
    println!("encoder                  {}", e.describe());
    if let Some(note) = &e.note {
        println!("                         {note}");
    }
}

fn print_summary(
    l: &Loaded,
    syn: &Synthesis,
    s: &synth::Summary,
    bytes: usize,
    quotient: &QuotientReport,
    bis_blocks: Option<u32>,
    emit_time: Duration,
) {
    println!("DFA states               {}", s.dfa_states);
    println!(
        "model states             {} ({} transitions)",
        s.model_states, s.model_transitions
    );
    println!(
        "reachable product states {} ({} transitions)",
        s.product_states, s.product_transitions
    );
    println!("winning states           {}", s.winning_states);
    println!("winning state-action pairs {}", s.winning_pairs);
    println!("actions                  {}", s.actions);
    if syn.quant.as_ref().is_some_and(|q| q.masks.is_some()) {
        println!("allowed states           {}", s.allowed_states);
        println!("allowed state-action pairs {}", s.allowed_pairs);
        println!("initial state winning    {}", s.initial_winning);
    }
    println!("initial state safe       {}", s.initial_allowed);
    println!("table bytes              {bytes}");
    let sizes = match quotient.sizes {
        Some((m, q)) => format!(", {q} bytes instead of {m} without binding"),
        None => String::new(),
    };
    println!(
        "quotient                 {} table rows for {} model states{sizes}: {} ({})",
        quotient.blocks,
        s.model_states,
        if quotient.used { "used" } else { "not used" },
        quotient.why
    );
    if let Some(b) = bis_blocks {
        println!(
            "bisimulation             {b} blocks for {} product states",
            s.product_states
        );
    }
    if let Some(q) = &syn.quant {
        println!(
            "values                   {} {} (max gap {:.2e}{}{})",
            q.sweeps,
            if q.horizon.is_some() {
                "steps"
            } else {
                "sweeps"
            },
            q.max_gap,
            if q.parallel_sweeps > 0 {
                format!(", {} on two threads", q.parallel_sweeps)
            } else {
                String::new()
            },
            if q.deflations > 0 {
                format!(", {} end-component deflations", q.deflations)
            } else {
                String::new()
            }
        );
    }
    let t = &syn.timings;
    println!(
        "time                     model {}, formula {}, prepare {}, product {}, winning {}, values {}, table {}",
        ms(l.model_time),
        ms(l.dfa_time),
        ms(t.prepare),
        ms(t.product),
        ms(t.winning),
        ms(t.quant),
        ms(emit_time)
    );
}

/// Warnings for options that are accepted but change nothing, so that a
/// user who meant something else hears of it: `--risk 1` and
/// `--relative 0` allow every action (every value is at least 0), and a
/// `--fallback` action named twice has no second place in the order.
fn no_op_warnings(q: &QuantArgs, args_fallback: &[String], cfg_fallback: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    if q.risk == Some(1.0) {
        out.push(
            "--risk 1 allows every action: an action is allowed when its safety value is at \
             least 1 - risk = 0, which every value is"
                .to_string(),
        );
    }
    if q.relative == Some(0.0) {
        out.push(
            "--relative 0 allows every action: an action is allowed when its safety value is \
             at least 0 times the best, which every value is"
                .to_string(),
        );
    }
    let fallback = if args_fallback.is_empty() {
        cfg_fallback
    } else {
        args_fallback
    };
    for (i, a) in fallback.iter().enumerate() {
        if fallback[..i].contains(a) {
            out.push(format!(
                "--fallback names `{a}` twice; only its first place in the order counts"
            ));
        }
    }
    out
}
