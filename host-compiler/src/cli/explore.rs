//! `shieldc explore`: load a model and print its size.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use host_compiler::model::{self, LoadOptions, Mdp};

/// Arguments of `shieldc explore`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model file (.prism/.nm/.pm, .drn or .json).
    #[arg(long)]
    pub model: PathBuf,
    /// Values of undefined constants, e.g. `N=2,K=4` (may be repeated).
    #[arg(long = "const", value_name = "NAME=VALUE,...")]
    pub consts: Vec<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Refuse models with more states than this.
    #[arg(long)]
    pub max_states: Option<u64>,
    /// Add a self-loop to deadlock states instead of reporting them.
    #[arg(long)]
    pub fix_deadlocks: bool,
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
    let mut consts = Vec::new();
    for c in &args.consts {
        consts.extend(LoadOptions::parse_consts(c).map_err(|e| miette::miette!("--const: {e}"))?);
    }
    let options = LoadOptions {
        consts,
        max_states: args.max_states,
        fix_deadlocks: args.fix_deadlocks,
    };
    let start = Instant::now();
    crate::limits::set_phase(crate::limits::Phase::Model);
    let mdp = model::load(&args.model, &options)?;
    let elapsed = start.elapsed();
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
