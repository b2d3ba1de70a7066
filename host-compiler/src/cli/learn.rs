//! `shieldc learn`: an interval MDP from a skeleton model and traces
//! (see [`host_compiler::learn`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use miette::{IntoDiagnostic, WrapErr};

use host_compiler::learn::{self, Counts, LearnError, StateIndex, Step};
use host_compiler::model::{Format, Mdp};

use super::model_options::{load_model, write_model, ModelOptions};

/// Arguments of `shieldc learn`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The skeleton model: which transitions are possible (its
    /// probabilities are ignored).
    #[arg(long)]
    pub model: PathBuf,
    #[command(flatten)]
    pub load: ModelOptions,
    /// Trace files: `.csv` lines `state,action,next` (state numbers), or
    /// `.jsonl` lines `{"state": S, "action": "a", "next": S}` with `S` a
    /// state number or a valuation `{"x": 2, ...}` (repeatable).
    #[arg(long, required = true)]
    pub trace: Vec<PathBuf>,
    /// Probability that every true transition probability lies in its
    /// learned interval (simultaneously).
    #[arg(long, default_value_t = 0.99)]
    pub confidence: f64,
    /// The interval model to write (`.json`, `.umb`; DRN for `.drn` and
    /// any other extension).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shieldc learn`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let options = args.load.load_options(Vec::new())?;
    let skeleton = load_model(&args.model, &options)?.mdp;
    let index = StateIndex::new(&skeleton);
    let mut counts = Counts::new(&skeleton);
    let mut steps = 0u64;
    for path in &args.trace {
        steps += read_trace(path, &skeleton, &index, &mut counts)?;
    }
    let learned = learn::learn(&skeleton, &counts, args.confidence)?;
    write_model(&args.output, &learned, Some(Format::Drn))?;
    let visited = counts.choice.iter().filter(|&&n| n > 0).count();
    let width: f64 = learned.intervals.as_ref().map_or(0.0, |iv| {
        iv.lo.iter().zip(&iv.hi).map(|(l, h)| h - l).sum::<f64>() / iv.lo.len().max(1) as f64
    });
    let summary = serde_json::json!({
        "steps": steps,
        "choices": skeleton.num_choices(),
        "visited_choices": visited,
        "triples": skeleton.num_transitions(),
        "confidence": args.confidence,
        "mean_interval_width": width,
    });
    if args.json {
        println!("{summary}");
    } else {
        println!("steps:            {steps}");
        println!("choices visited:  {visited} of {}", skeleton.num_choices());
        println!("triples:          {}", skeleton.num_transitions());
        println!("confidence:       {}", args.confidence);
        println!("mean width:       {width:.4}");
        println!("wrote {}", args.output.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Reads one trace file into `counts`; returns its number of steps.
fn read_trace(
    path: &Path,
    mdp: &Mdp,
    index: &StateIndex,
    counts: &mut Counts,
) -> Result<u64, miette::Report> {
    let text = std::fs::read_to_string(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read the trace {}", path.display()))?;
    let jsonl = path.extension().and_then(|e| e.to_str()) == Some("jsonl");
    let action_index = |name: &str| -> Result<u32, String> {
        mdp.action_names
            .iter()
            .position(|a| a == name)
            .map(|a| a as u32)
            .ok_or_else(|| format!("the skeleton has no action `{name}`"))
    };
    let mut steps = 0;
    for (i, line) in text.lines().enumerate() {
        let err = |message: String| LearnError::Trace {
            file: path.display().to_string(),
            line: i + 1,
            message,
        };
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let step = if jsonl {
            let v: serde_json::Value =
                serde_json::from_str(t).map_err(|e| err(format!("not JSON: {e}")))?;
            let state_of = |key: &str| -> Result<u32, String> {
                match v.get(key) {
                    Some(serde_json::Value::Object(vars)) => index.by_valuation(vars),
                    Some(x) => x
                        .as_u64()
                        .ok_or_else(|| format!("`{key}` must be a state number or a valuation"))
                        .and_then(|n| index.by_number(n)),
                    None => Err(format!("`{key}` is missing")),
                }
            };
            let action = v
                .get("action")
                .and_then(|a| a.as_str())
                .ok_or_else(|| err("`action` must be a string".into()))?;
            Step {
                state: state_of("state").map_err(err)?,
                action: action_index(action).map_err(err)?,
                next: state_of("next").map_err(err)?,
            }
        } else {
            let fields: Vec<&str> = t.split(',').map(str::trim).collect();
            if i == 0 && fields.first() == Some(&"state") {
                continue;
            }
            let [s, a, n] = fields[..] else {
                return Err(err("expected `state,action,next`".into()).into());
            };
            let number = |x: &str| -> Result<u32, String> {
                x.parse::<u64>()
                    .map_err(|_| format!("`{x}` is not a state number"))
                    .and_then(|n| index.by_number(n))
            };
            Step {
                state: number(s).map_err(err)?,
                action: action_index(a).map_err(err)?,
                next: number(n).map_err(err)?,
            }
        };
        counts.add(mdp, step).map_err(err)?;
        steps += 1;
    }
    Ok(steps)
}
