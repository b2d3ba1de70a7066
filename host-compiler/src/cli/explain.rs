//! `shieldc explain`: why an action is blocked in a state.

use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, Report};

use host_compiler::emit::display_action;
use host_compiler::model::Mdp;
use host_compiler::synth::explain::{explain, Explanation};
use host_compiler::synth::{self, Options};

use super::synth_inputs::{Bars, Inputs};

/// Arguments of `shieldc explain`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub inputs: Inputs,
    /// Answer from this table alone (no model, no formula): the row its
    /// encoder gives the valuation `--state x=2,y=0`, and per DFA state the
    /// verdict, the allowed actions and what replaces `--action`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["model", "formula"])]
    pub table: Option<std::path::PathBuf>,
    /// The state: its index in the model file, or a valuation `x=1,y=2`
    /// (with `--table`: a valuation of the table's variables).
    #[arg(long)]
    pub state: String,
    /// The action name (required with a model).
    #[arg(long)]
    pub action: Option<String>,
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
    if let Some(path) = &args.table {
        return explain_table(&args, path);
    }
    let action_name = args
        .action
        .clone()
        .ok_or_else(|| miette!("--action NAME is required with a model"))?;
    let loaded = args
        .inputs
        .load(&host_compiler::ltl::CompileOptions::default())?;
    let (mdp, dfa) = (&loaded.mdp, &loaded.dfa);
    let s = find_state(mdp, &args.state)?;
    let action = mdp
        .action_names
        .iter()
        .position(|n| *n == action_name)
        .ok_or_else(|| {
            miette!(
                "`{action_name}` is not an action of the model (actions: {})",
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
                "{head}: `{action_name}` is allowed (it keeps the system in the winning region)"
            ),
            Explanation::Unavailable => {
                println!("{head}: the state has no action `{action_name}`")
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
                        "{head} is losing: every action can lead to a violation; with `{action_name}`:"
                    );
                } else {
                    println!("{head}: `{action_name}` is blocked; taking it, the environment can force a violation:");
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

/// Parses `x=2,y=0` into one value per variable of `encoder`, in its order.
fn parse_valuation(encoder: &shield_core::Encoder<'_>, spec: &str) -> miette::Result<Vec<i32>> {
    let names: Vec<&str> = encoder.variables().map(|(n, _, _)| n).collect();
    let mut values: Vec<Option<i32>> = vec![None; names.len()];
    for part in spec.split(',').filter(|p| !p.trim().is_empty()) {
        let (n, v) = match part.split_once('=') {
            Some(nv) => nv,
            // A bare number names the one variable of a one-variable table.
            None if names.len() == 1 => (names[0], part),
            None => return Err(miette!("expected NAME=VALUE in `{part}`")),
        };
        let i = encoder.variable_index(n.trim()).ok_or_else(|| {
            miette!(
                "the table has no variable `{}` (its variables: {})",
                n.trim(),
                names.join(", ")
            )
        })?;
        values[i] = Some(match v.trim() {
            "true" => 1,
            "false" => 0,
            t => t
                .parse::<i32>()
                .map_err(|_| miette!("`{t}` is not a value"))?,
        });
    }
    names
        .iter()
        .zip(values)
        .map(|(n, v)| v.ok_or_else(|| miette!("no value given for the variable `{n}`")))
        .collect()
}

/// `shieldc explain --table`: what the table decides for a valuation.
fn explain_table(args: &Args, path: &std::path::Path) -> miette::Result<ExitCode> {
    use shield_core::{Table, MASK_LOSING, MASK_UNKNOWN};
    let bytes = std::fs::read(path)
        .into_diagnostic()
        .map_err(|e| miette!("cannot read {}: {e}", path.display()))?;
    let table = Table::from_bytes(&bytes)
        .map_err(|e| miette!("{} is not a valid shield table: {e}", path.display()))?;
    let values = parse_valuation(table.encoder(), &args.state)?;
    let action = match &args.action {
        Some(name) => Some(table.action_by_name(name).ok_or_else(|| {
            let names: Vec<&str> = (0..table.num_actions() as u8)
                .filter_map(|a| table.action_name(a))
                .collect();
            miette!(
                "`{name}` is not an action of the table (actions: {})",
                names.join(", ")
            )
        })?),
        None => None,
    };
    let row = table.row_of(&values);
    let name = |a: u8| table.action_name(a).unwrap_or("?").to_string();
    let mut per_q = Vec::new();
    if let Some(r) = row {
        for q in 0..table.dfa_states() {
            let id = table.mask_id(r, q);
            if id == MASK_UNKNOWN {
                continue;
            }
            let allowed: Vec<String> = table.allowed_in(r, q).iter().map(name).collect();
            let verdict = if table.is_bad(q) {
                "violated (a bad prefix has been read)"
            } else if id == MASK_LOSING {
                "losing (outside the winning region)"
            } else {
                "safe"
            };
            let replacement = action.map(|a| {
                let allowed = table.allowed_in(r, q);
                if allowed.contains(a) {
                    name(a)
                } else {
                    let order = &table.body().fallback_order
                        [a as usize * table.num_actions() as usize..]
                        [..table.num_actions() as usize];
                    order
                        .iter()
                        .copied()
                        .find(|&b| allowed.contains(b))
                        .map_or_else(|| name(table.fail_safe()), name)
                }
            });
            per_q.push((q, verdict, allowed, replacement));
        }
    }
    if args.json {
        let v = serde_json::json!({
            "valuation": values,
            "row": row,
            "dfa_states": per_q.iter().map(|(q, verdict, allowed, rep)| serde_json::json!({
                "q": q, "verdict": verdict, "allowed": allowed, "emitted": rep,
            })).collect::<Vec<_>>(),
        });
        println!("{v}");
        return Ok(ExitCode::SUCCESS);
    }
    let shown: Vec<String> = table
        .encoder()
        .variables()
        .zip(&values)
        .map(|((n, _, _), v)| format!("{n}={v}"))
        .collect();
    let shown = shown.join(", ");
    let Some(r) = row else {
        println!(
            "{shown}: not a state the table knows (out of its variables' ranges or unreachable \
             when it was compiled): the shield reports out-of-model and emits the fail-safe `{}`",
            name(table.fail_safe())
        );
        return Ok(ExitCode::SUCCESS);
    };
    println!("{shown}: table row {r}");
    if per_q.is_empty() {
        println!("  no DFA state was reachable with this row at compile time: out-of-model");
    }
    for (q, verdict, allowed, rep) in per_q {
        print!(
            "  DFA state {q}: {verdict}; allowed: {}",
            if allowed.is_empty() {
                "none".to_string()
            } else {
                allowed.join(", ")
            }
        );
        if let (Some(a), Some(rep)) = (&args.action, rep) {
            if *a == rep {
                print!("; `{a}` passes");
            } else {
                print!("; `{a}` is replaced by `{rep}`");
            }
        }
        println!();
    }
    Ok(ExitCode::SUCCESS)
}
