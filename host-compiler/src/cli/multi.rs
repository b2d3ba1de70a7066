//! `shieldc multi`: multi-agent shields (coalition winning regions,
//! centralised and decentralised per-agent tables, certificate check, and
//! the platoon example).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, WrapErr};
use shield_core::Table;

use host_compiler::emit;
use host_compiler::multi::certificate::{check_centralised, check_decentralised};
use host_compiler::multi::pipeline::{self, GameTableRequest, LoadedProblem, Spec};
use host_compiler::multi::platoon::{self, Leader, PlatoonConfig};
use host_compiler::multi::tables::{Indexing, TableOptions};
use host_compiler::pipeline::QuotientMode;

use super::model_options::StateLimit;

/// Arguments of `shieldc multi`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Compute the coalition's winning region and write one table per
    /// coalition agent (and, with --centralised, one coalition table).
    Compile(CompileArgs),
    /// Verify per-agent (or centralised) tables against the game:
    /// ∀ a_C ∈ ∏ M_i(s), ∀ a_C̄: supp ⊆ W.
    Check(CheckArgs),
    /// Compile the seed's platoon (local views, assume-guarantee order)
    /// and optionally simulate it with and without the shields.
    Platoon(PlatoonArgs),
}

/// The game, the coalition and the specification.
#[derive(Debug, clap::Args)]
struct Problem {
    /// The game: `.json` (joint-action JSON) or `.prism` / `.csg` (PRISM-games).
    model: PathBuf,
    /// The coalition's agents, comma separated (default: all agents).
    #[arg(long, value_delimiter = ',')]
    coalition: Vec<String>,
    /// Labels the coalition must never enter (the invariant `G ¬(l1 ∨ …)`).
    #[arg(long, value_delimiter = ',', conflicts_with = "formula")]
    avoid: Vec<String>,
    /// A safety LTL formula over the game's labels.
    #[arg(long)]
    formula: Option<String>,
    #[command(flatten)]
    limit: StateLimit,
}

#[derive(Debug, clap::Args)]
struct CompileArgs {
    #[command(flatten)]
    problem: Problem,
    /// Output directory; tables are written as `<agent>.shield`.
    #[arg(short, long)]
    output: PathBuf,
    /// Also write `coalition.shield`, whose actions are the coalition's
    /// joint actions (at most 32 of them).
    #[arg(long)]
    centralised: bool,
    /// Fail-safe actions, `agent=action` pairs (default: each agent's first action).
    #[arg(long, value_delimiter = ',')]
    fail_safe: Vec<String>,
    /// When to index the tables by row classes of game states: `auto`
    /// (default) whenever there are fewer classes than states (each table's
    /// encoder maps the game's variables to the classes); `off` never.
    #[arg(long, value_enum, default_value_t = QuotientMode::Auto)]
    quotient: QuotientMode,
}

#[derive(Debug, clap::Args)]
struct CheckArgs {
    #[command(flatten)]
    problem: Problem,
    /// Directory with the per-agent tables `<agent>.shield`.
    #[arg(long)]
    tables: Option<PathBuf>,
    /// A centralised table to check instead.
    #[arg(long, conflicts_with = "tables")]
    centralised: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct PlatoonArgs {
    /// Number of cars, the leader included.
    #[arg(long, default_value_t = 4)]
    cars: usize,
    /// Top speed in m/s (even).
    #[arg(long, default_value_t = 20)]
    v_max: i32,
    /// Output directory for `car<i>.shield`.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Simulate this many steps with and without shields.
    #[arg(long)]
    simulate: Option<u64>,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The leader's behaviour in the simulation.
    #[arg(long, value_enum, default_value_t = LeaderArg::Adversarial)]
    leader: LeaderArg,
    /// When to index the tables by row classes of local states: `auto`
    /// (default) or `off` (by local states).
    #[arg(long, value_enum, default_value_t = QuotientMode::Auto)]
    quotient: QuotientMode,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum LeaderArg {
    Random,
    Adversarial,
}

/// Runs `shieldc multi`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    match args.command {
        Command::Compile(a) => compile(a),
        Command::Check(a) => check(a),
        Command::Platoon(a) => platoon_cmd(a),
    }
}

fn load(p: &Problem) -> miette::Result<LoadedProblem> {
    crate::limits::set_phase(crate::limits::Phase::Model);
    let spec = match &p.formula {
        Some(f) => Spec::Formula(f),
        None if !p.avoid.is_empty() => Spec::Avoid(&p.avoid),
        None => {
            return Err(miette!(
                "give the specification with --avoid LABELS or --formula F"
            ))
        }
    };
    Ok(pipeline::load_problem(&pipeline::Problem {
        model: &p.model,
        max_states: p.limit.max_states.0,
        coalition: &p.coalition,
        spec,
    })?)
}

fn write(path: &Path, bytes: &[u8]) -> miette::Result<()> {
    std::fs::write(path, bytes)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write {}", path.display()))
}

fn compile(a: CompileArgs) -> miette::Result<ExitCode> {
    let l = load(&a.problem)?;
    let mut tables = TableOptions::default();
    for pair in &a.fail_safe {
        let (agent, action) = pair
            .split_once('=')
            .ok_or_else(|| miette!("--fail-safe expects agent=action, got `{pair}`"))?;
        tables
            .fail_safe
            .insert(agent.to_string(), action.to_string());
    }
    crate::limits::set_phase(crate::limits::Phase::Synthesis);
    let out = pipeline::compile_tables(
        &l,
        &GameTableRequest {
            tables,
            quotient: a.quotient,
            centralised: a.centralised,
        },
    )?;
    crate::limits::set_phase(crate::limits::Phase::Output);
    std::fs::create_dir_all(&a.output).into_diagnostic()?;
    print_indexing(&out.agent_indexing, l.game.num_states, "game states");
    for (name, bytes) in &out.agents {
        let path = a.output.join(format!("{name}.shield"));
        write(&path, bytes)?;
        println!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
    if let Some((bytes, indexing)) = &out.centralised {
        print_indexing(indexing, l.game.num_states, "game states (coalition table)");
        let path = a.output.join("coalition.shield");
        write(&path, bytes)?;
        println!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
    let syn = &out.synthesis;
    let d = &syn.decentralised;
    println!(
        "product states: {}, winning: {}, winning coalition tuples: {}, rectangle tuples: {}",
        syn.product.num_states(),
        syn.region.num_winning(),
        d.winning_tuples,
        d.rectangle_tuples
    );
    println!(
        "states whose projection was an unsound factorisation (refused): {}; greedy rectangles: {}",
        d.refused_projections, d.greedy_states
    );
    if syn.initial_winning() {
        Ok(ExitCode::SUCCESS)
    } else {
        println!("no safe initial state: the coalition cannot guarantee the specification");
        Ok(ExitCode::from(1))
    }
}

/// How the tables are indexed and the encoder they carry.
fn print_indexing(ix: &Indexing, states: u32, what: &str) {
    if ix.by_classes {
        println!("rows: {} classes of {states} {what}", ix.rows);
    } else {
        println!("rows: the {states} {what}");
    }
    println!("encoder: {}", ix.encoder.describe());
    if let Some(note) = &ix.encoder.note {
        println!("         {note}");
    }
}

fn read(path: &Path) -> miette::Result<Vec<u8>> {
    std::fs::read(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {}", path.display()))
}

fn check(a: CheckArgs) -> miette::Result<ExitCode> {
    let l = load(&a.problem)?;
    let verdict = if let Some(path) = &a.centralised {
        let bytes = read(path)?;
        let table = Table::from_bytes(&bytes).map_err(|e| miette!("{}: {e}", path.display()))?;
        warn_fingerprint(&table, l.fingerprint, "coalition");
        check_centralised(&l.game, &l.dfa, &l.coalition, &table)?
    } else {
        let dir = a
            .tables
            .as_ref()
            .ok_or_else(|| miette!("give --tables DIR or --centralised FILE"))?;
        let files: Vec<Vec<u8>> = l
            .coalition
            .agents
            .iter()
            .map(|&i| read(&dir.join(format!("{}.shield", l.game.agents[i].name))))
            .collect::<Result<_, _>>()?;
        let tables: Vec<Table<'_>> = files
            .iter()
            .map(|b| Table::from_bytes(b).map_err(|e| miette!("{e}")))
            .collect::<Result<_, _>>()?;
        for (t, &i) in tables.iter().zip(&l.coalition.agents) {
            warn_fingerprint(t, l.fingerprint, &l.game.agents[i].name);
        }
        let refs: Vec<&Table<'_>> = tables.iter().collect();
        check_decentralised(&l.game, &l.dfa, &l.coalition, &refs)?
    };
    match verdict {
        Ok(r) => {
            println!(
                "certificate holds: {} cells, {} joint actions, {} transitions checked",
                r.region_cells, r.joint_actions, r.transitions
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("{e}");
            Ok(ExitCode::from(1))
        }
    }
}

/// The certificate is checked against the given game whatever the table
/// says, but a fingerprint that differs from this model, specification and
/// coalition means the table was compiled from something else: say so.
fn warn_fingerprint(table: &Table<'_>, expected: u64, who: &str) {
    if table.header().fingerprint != expected {
        eprintln!(
            "warning: {who}'s table was not compiled from this model, specification and coalition \
             (fingerprint {:016x}, expected {expected:016x})",
            table.header().fingerprint
        );
    }
}

fn platoon_cmd(a: PlatoonArgs) -> miette::Result<ExitCode> {
    let config = PlatoonConfig {
        cars: a.cars,
        v_max: a.v_max,
        quotient: a.quotient,
        ..PlatoonConfig::default()
    };
    let shields = platoon::compile(&config)?;
    let fingerprint = emit::fingerprint(
        format!("{config:?}").as_bytes(),
        "G (0 < d_i < 200)",
        "platoon",
    );
    let bytes: Vec<Vec<u8>> = shields
        .iter()
        .map(|s| emit::write_table(&s.body, fingerprint))
        .collect::<Result<_, _>>()?;
    for (s, b) in shields.iter().zip(&bytes) {
        println!(
            "car{}: {} local states, {} winning, {} table rows, table {} bytes (encoder {})",
            s.car,
            s.game.num_states,
            s.synthesis.region.num_winning(),
            s.indexing.rows,
            b.len(),
            s.indexing.encoder.describe()
        );
    }
    if let Some(dir) = &a.output {
        std::fs::create_dir_all(dir).into_diagnostic()?;
        for (s, b) in shields.iter().zip(&bytes) {
            write(&dir.join(format!("car{}.shield", s.car)), b)?;
        }
        println!("wrote {} tables to {}", bytes.len(), dir.display());
    }
    if let Some(steps) = a.simulate {
        let tables: Vec<Table<'_>> = bytes
            .iter()
            .map(|b| Table::from_bytes(b).map_err(|e| miette!("{e}")))
            .collect::<Result<_, _>>()?;
        let leader = match a.leader {
            LeaderArg::Random => Leader::Random,
            LeaderArg::Adversarial => Leader::Adversarial,
        };
        let with = platoon::simulate(&config, Some(&tables), leader, steps, a.seed);
        let without = platoon::simulate(&config, None, leader, steps, a.seed);
        let leader_name = match a.leader {
            LeaderArg::Random => "random",
            LeaderArg::Adversarial => "adversarial",
        };
        println!(
            "simulation: {steps} steps, {} cars, {leader_name} leader, seed {}",
            a.cars, a.seed
        );
        println!("{}", sim_line("shielded", &with));
        println!("{}", sim_line("unshielded", &without));
        if with.collisions + with.gap_breaks + with.shield_empty > 0 {
            return Ok(ExitCode::from(1));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One readable line of a platoon simulation report.
fn sim_line(what: &str, r: &platoon::SimReport) -> String {
    format!(
        "{what:<11} {} collisions (gap <= 0), {} gap breaks (gap >= 200), \
         {} steps with an empty shield, gaps {}..{} m",
        r.collisions, r.gap_breaks, r.shield_empty, r.min_gap, r.max_gap
    )
}
