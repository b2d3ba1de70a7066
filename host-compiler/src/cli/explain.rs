//! `shieldc explain`: why an action is blocked in a state.

use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, Report};

use host_compiler::emit::display_action;
use host_compiler::model::Mdp;
use host_compiler::synth::explain::{explain, Explanation};
use host_compiler::synth::{self, Options};

use super::compile::{load_inputs, Bars, Inputs};

/// Arguments of `shieldc explain`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub inputs: Inputs,
    /// The state: its index in the model file, or a valuation `x=1,y=2`.
    #[arg(long)]
    pub state: String,
    /// The action name.
    #[arg(long)]
    pub action: String,
    /// The DFA state (default: every reachable one).
    #[arg(long)]
    pub dfa_state: Option<u32>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Resolves `--state` to an internal model state index.
fn find_state(mdp: &Mdp, spec: &str) -> miette::Result<u32> {
    if spec.contains('=') {
        let vals = mdp
            .valuations
            .as_ref()
            .ok_or_else(|| miette!("the model has no variable valuations; give a state index"))?;
        let mut want = Vec::new();
        for part in spec.split(',') {
            let (n, v) = part
                .split_once('=')
                .ok_or_else(|| miette!("expected NAME=VALUE in `{part}`"))?;
            let i = vals
                .names
                .iter()
                .position(|x| x == n.trim())
                .ok_or_else(|| {
                    miette!(
                        "unknown variable `{}` (variables: {})",
                        n.trim(),
                        vals.names.join(", ")
                    )
                })?;
            let v = match v.trim() {
                "true" => 1,
                "false" => 0,
                t => t
                    .parse::<i32>()
                    .map_err(|_| miette!("`{t}` is not a value"))?,
            };
            want.push((i, v));
        }
        let w = vals.names.len();
        let matching: Vec<u32> = (0..mdp.num_states)
            .filter(|&s| {
                want.iter()
                    .all(|&(i, v)| vals.values[s as usize * w + i] == v)
            })
            .collect();
        match matching[..] {
            [] => Err(miette!("no reachable model state has {spec}")),
            [s] => Ok(s),
            _ => {
                const SHOWN: usize = 10;
                let mut list: Vec<String> = matching
                    .iter()
                    .take(SHOWN)
                    .map(|&s| format!("  {}", describe_state(mdp, s)))
                    .collect();
                if matching.len() > SHOWN {
                    list.push(format!("  ... {} more", matching.len() - SHOWN));
                }
                Err(miette!(
                    help = format!(
                        "give more variables (the model's are {}) or a state number",
                        vals.names.join(", ")
                    ),
                    "`{spec}` matches {} reachable states, not one:\n{}",
                    matching.len(),
                    list.join("\n")
                ))
            }
        }
    } else {
        let n: u32 = spec
            .trim()
            .parse()
            .map_err(|_| miette!("`{spec}` is neither a state index nor a valuation"))?;
        match &mdp.file_index {
            Some(f) => f
                .iter()
                .position(|&x| x == n)
                .map(|i| i as u32)
                .ok_or_else(|| miette!("the model file has no state {n}")),
            None if n < mdp.num_states => Ok(n),
            None => Err(miette!(
                "state {n} out of range (the model has {} states)",
                mdp.num_states
            )),
        }
    }
}

/// A readable name of model state `s`: file index and valuation.
pub fn describe_state(mdp: &Mdp, s: u32) -> String {
    let idx = mdp.file_index.as_ref().map_or(s, |f| f[s as usize]);
    let mut out = format!("state {idx}");
    if let Some(v) = &mdp.valuations {
        let w = v.names.len();
        let vals: Vec<String> = (0..w)
            .map(|i| format!("{}={}", v.names[i], v.values[s as usize * w + i]))
            .collect();
        out.push_str(&format!(" ({})", vals.join(", ")));
    }
    let labels: Vec<&str> = mdp
        .labels
        .iter()
        .filter(|l| l.name != "init" && l.contains(s))
        .map(|l| l.name.as_str())
        .collect();
    if !labels.is_empty() {
        out.push_str(&format!(" [{}]", labels.join(", ")));
    }
    out
}

/// Runs `shieldc explain`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let loaded = load_inputs(
        args.inputs.model.as_deref(),
        &args.inputs.load.load_options(Vec::new())?,
        args.inputs.formula.as_deref(),
    )?;
    let (mdp, dfa) = (&loaded.mdp, &loaded.dfa);
    let s = find_state(mdp, &args.state)?;
    let action = mdp
        .action_names
        .iter()
        .position(|n| *n == args.action)
        .ok_or_else(|| {
            miette!(
                "`{}` is not an action of the model (actions: {})",
                args.action,
                mdp.action_names
                    .iter()
                    .map(|n| display_action(n))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })? as u32;
    let syn =
        synth::synthesize(mdp, dfa, &Options::default(), &mut Bars::new()).map_err(Report::new)?;
    let qs: Vec<u32> = match args.dfa_state {
        Some(q) => vec![q],
        None => (0..dfa.num_states)
            .filter(|&q| syn.product.id(s, q).is_some())
            .collect(),
    };
    if qs.is_empty() {
        return Err(miette!("{} is not reachable", describe_state(mdp, s)));
    }
    let mut out = Vec::new();
    for q in qs {
        let p = syn.product.id(s, q).ok_or_else(|| {
            miette!(
                "{} with DFA state {q} is not reachable",
                describe_state(mdp, s)
            )
        })?;
        let e = explain(mdp, &syn.groups, &syn.product, &syn.winning, p, action);
        if args.json {
            out.push(serde_json::json!({"q": q, "explanation": e}));
            continue;
        }
        let head = format!("{} with DFA state {q}", describe_state(mdp, s));
        match e {
            Explanation::Allowed => println!(
                "{head}: `{}` is allowed (it keeps the system in the winning region)",
                args.action
            ),
            Explanation::Unavailable => {
                println!("{head}: the state has no action `{}`", args.action)
            }
            Explanation::AlreadyBad => println!(
                "{head}: the formula is already violated here (a bad prefix has been read)"
            ),
            Explanation::Blocked {
                path,
                probability,
                ends_in_deadlock,
                state_losing,
            } => {
                if state_losing {
                    println!(
                        "{head} is losing: every action can lead to a violation; with `{}`:",
                        args.action
                    );
                } else {
                    println!("{head}: `{}` is blocked; taking it, the environment can force a violation:", args.action);
                }
                for (i, st) in path.iter().enumerate() {
                    let what = describe_state(mdp, st.state);
                    match st.action {
                        Some(a) => println!(
                            "  {i}. {what}, DFA state {}: take `{}`{} -> with probability {}",
                            st.dfa_state,
                            display_action(&mdp.action_names[a as usize]),
                            if i == 0 {
                                ""
                            } else {
                                " (the action that delays the violation longest)"
                            },
                            st.prob
                        ),
                        None => println!("  {i}. {what}, DFA state {}", st.dfa_state),
                    }
                }
                if ends_in_deadlock {
                    println!("  the last state has no actions (a deadlock)");
                } else {
                    println!("  the last state's label takes the formula's DFA to a bad state: the safety property is violated");
                }
                println!("  probability of this path {probability}");
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string(&out).into_diagnostic()?);
    }
    Ok(ExitCode::SUCCESS)
}
