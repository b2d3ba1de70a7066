//! `shieldc explore`: load a model and print its size.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use host_compiler::model::Mdp;

use super::model_options::{load_model, valuation_json, write_model, ModelOptions};

/// Arguments of `shieldc explore`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model file (.prism/.nm/.pm, .drn, .json or .umb).
    #[arg(long)]
    pub model: PathBuf,
    /// Write the explored model to this file, in the format of its
    /// extension: `.drn` (Storm's DRN), `.json` or `.umb` (UMB, the
    /// unified Markov binary format).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub load: ModelOptions,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write one JSON line per state with its variable valuation to this
    /// file, `{"s": 17, "vars": {"x": 2, "y": 0}}` (PRISM models; booleans
    /// as 0/1; `s` is the state number `solve --dump` and `explain
    /// --state` use).
    #[arg(long, value_name = "FILE")]
    pub valuations: Option<PathBuf>,
}

/// The JSON summary: `{"states", "choices", "transitions", "initial",
/// "labels": {name: count}}`, keys in this order, labels in model order.
#[derive(Serialize)]
struct Summary<'a> {
    states: u32,
    choices: usize,
    transitions: usize,
    initial: &'a [u32],
    labels: LabelCounts<'a>,
}

struct LabelCounts<'a>(&'a Mdp);

impl Serialize for LabelCounts<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.labels.len()))?;
        for l in &self.0.labels {
            m.serialize_entry(&l.name, &l.count())?;
        }
        m.end()
    }
}

/// Runs `shieldc explore`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let options = args.load.load_options(Vec::new())?;
    let start = Instant::now();
    let mdp = load_model(&args.model, &options)?.mdp;
    let elapsed = start.elapsed();
    if let Some(path) = &args.valuations {
        write_valuations(&mdp, path)?;
    }
    if let Some(path) = &args.output {
        write_model(path, &mdp, None)?;
    }
    if args.json {
        let summary = Summary {
            states: mdp.num_states,
            choices: mdp.num_choices(),
            transitions: mdp.num_transitions(),
            initial: &mdp.initial,
            labels: LabelCounts(&mdp),
        };
        let text = serde_json::to_string(&summary).map_err(|e| miette::miette!("{e}"))?;
        println!("{text}");
    } else {
        println!("model:       {}", args.model.display());
        println!("states:      {}", mdp.num_states);
        println!("choices:     {}", mdp.num_choices());
        println!("transitions: {}", mdp.num_transitions());
        println!("initial:     {:?}", mdp.initial);
        println!("actions:     {}", mdp.action_names.len());
        for l in &mdp.labels {
            println!("label {:?}: {} states", l.name, l.count());
        }
        println!("time:        {:.3} s", elapsed.as_secs_f64());
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes `{"s": 17, "vars": {...}}` for every state of `mdp` to `path`.
fn write_valuations(mdp: &Mdp, path: &std::path::Path) -> miette::Result<()> {
    use miette::{IntoDiagnostic, WrapErr};
    use std::io::Write;
    if mdp.valuations.is_none() {
        return Err(miette::miette!(
            "--valuations: the model has no variable valuations (a PRISM model has them)"
        ));
    }
    let file = std::fs::File::create(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot create {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    for s in 0..mdp.num_states {
        let file_s = mdp.file_index.as_ref().map_or(s, |f| f[s as usize]);
        let line = serde_json::json!({"s": file_s, "vars": valuation_json(mdp, s)});
        writeln!(w, "{line}").into_diagnostic()?;
    }
    w.flush().into_diagnostic()
}
