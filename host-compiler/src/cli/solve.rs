//! `shieldc solve`: the synthesis numbers without writing a table, and
//! optionally one JSON line per reachable product state.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use miette::{IntoDiagnostic, Report, WrapErr};

use host_compiler::synth::{self, Options};

use super::model_options::valuation_json;
use super::synth_inputs::{quant_options, Bars, Inputs, LtlArgs, QuantArgs};

/// Arguments of `shieldc solve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub inputs: Inputs,
    #[command(flatten)]
    pub ltl: LtlArgs,
    #[command(flatten)]
    pub quant: QuantArgs,
    /// Compute per-state safety probabilities (`pmax` in the dump).
    #[arg(long)]
    pub quantitative: bool,
    /// Print the numbers as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write one JSON line per reachable product state to this file:
    /// `{"s", "q", "winning", "allowed", "pmax"}` (`winning`: in the
    /// qualitative region; `allowed`: the table's allowed set).
    #[arg(long, value_name = "FILE")]
    pub dump: Option<PathBuf>,
    /// With `--dump`: add each state's variable valuation, `"vars": {"x":
    /// 2, "y": 0}` (PRISM models; booleans as 0/1).
    #[arg(long, requires = "dump")]
    pub valuations: bool,
}

/// Runs `shieldc solve`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let loaded = args.inputs.load(&args.ltl.options())?;
    let options = Options {
        quant: quant_options(&args.quant, args.quantitative),
    };
    let (mdp, dfa) = (&loaded.mdp, &loaded.dfa);
    let syn = synth::synthesize(mdp, dfa, &options, &mut Bars::new()).map_err(Report::new)?;
    let summary = syn.summary(mdp, dfa);
    if args.valuations && mdp.valuations.is_none() {
        return Err(miette::miette!(
            "--valuations: the model has no variable valuations (a PRISM model has them)"
        ));
    }
    if let Some(path) = &args.dump {
        let file = std::fs::File::create(path)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot create {}", path.display()))?;
        let mut w = BufWriter::new(file);
        let p = &syn.product;
        for i in 0..p.num_states() {
            let s = p.model_state[i as usize];
            let file_s = mdp.file_index.as_ref().map_or(s, |f| f[s as usize]);
            let mask = syn.table_mask(i);
            let allowed: Vec<&str> = (0..mdp.action_names.len())
                .filter(|&a| mask & (1 << a) != 0)
                .map(|a| mdp.action_names[a].as_str())
                .collect();
            let mut line = serde_json::json!({
                "s": file_s,
                "q": p.dfa_state[i as usize],
                "winning": syn.winning.winning[i as usize],
                "allowed": allowed,
            });
            if args.valuations {
                line["vars"] = valuation_json(mdp, s).into();
            }
            if let Some(q) = &syn.quant {
                line["pmax"] = q.state_lo[i as usize].into();
                line["pmax_upper"] = q.state_hi[i as usize].into();
                let mut per_action = serde_json::Map::new();
                for a in 0..mdp.action_names.len() as u32 {
                    if let Some((lo, _)) = q.action_value(mdp, &syn.groups, p, i, a) {
                        per_action.insert(mdp.action_names[a as usize].clone(), lo.into());
                    }
                }
                line["action_pmax"] = per_action.into();
            }
            writeln!(w, "{line}").into_diagnostic()?;
        }
        w.flush().into_diagnostic()?;
    }
    if args.json {
        let mut v = serde_json::to_value(&summary).into_diagnostic()?;
        v["action_names"] = serde_json::to_value(&mdp.action_names).into_diagnostic()?;
        v["shared_action_names"] = syn.groups.has_shared_names().into();
        println!("{v}");
    } else {
        println!("DFA states                 {}", summary.dfa_states);
        println!("model states               {}", summary.model_states);
        println!("reachable product states   {}", summary.product_states);
        println!("winning states             {}", summary.winning_states);
        println!("winning state-action pairs {}", summary.winning_pairs);
        if syn.quant.as_ref().is_some_and(|q| q.masks.is_some()) {
            // A threshold: the table's allowed sets are not the qualitative
            // region's (see docs/shieldc.md, "solve").
            println!("allowed states             {}", summary.allowed_states);
            println!("allowed state-action pairs {}", summary.allowed_pairs);
            println!("initial state winning      {}", summary.initial_winning);
        }
        println!("initial state safe         {}", summary.initial_allowed);
    }
    // The process ends after this command (`main`): the operating system
    // takes the model and the synthesis back at exit, which is cheaper than
    // unmapping their arrays one by one (3 % of a 10^6-state solve).
    std::mem::forget(syn);
    std::mem::forget(loaded);
    // Exit 0 iff the table allows an action in every initial state.
    Ok(if summary.initial_allowed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
