//! The on-target tests of the state encoder (table format 3, issue 16):
//! `Shield::observe_valuation` under QEMU.
//!
//! * **Decisions through the encoder** (`shield-check` cases): for random
//!   PRISM models and the examples (seed, minipacman, drone, ACC), the
//!   xtask compiles two tables with a release `shieldc`: the default one,
//!   indexed by quotient classes, and `--quotient off`, indexed by model
//!   states. The host enumerates every valuation of the model-state table's
//!   encoder to find each model state's valuation, and writes a script
//!   whose every result is what the *model-state* table gives through
//!   `Shield::observe(s)`. The target runs the *class* table through
//!   `observe_valuation` and must reproduce each result bit for bit: every
//!   model state from a fresh shield (verdict, DFA state, allowed set,
//!   every proposal filtered), then a random run with mode switches and
//!   out-of-range valuations. The host checks the same equality on its own
//!   shield-core first. (The model-state table itself need not fit the
//!   slot: only the class table goes to the target.)
//! * **Constant time** (`step-count-valuation` cases): for tables with each
//!   encoder form — identity, dense and decision diagram, with 2- and
//!   4-byte entries — the firmware observes every reachable valuation,
//!   in-range valuations without a row, values below and above every range
//!   (`i32::MIN` and `i32::MAX` among them) and slices one too short, one
//!   too long and empty, each followed by `filter` (every proposal in turn), under
//!   the instruction trace. Every `observe_valuation` call (encoder and
//!   `observe` included) must take the same number of instructions, and so
//!   must every `filter` call; the valuations without a row must give
//!   `OutOfModel` (the host checks this on its shield, the target
//!   reproduces every result).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

use shield_core::writer::{OwnedEncoder, OwnedEncoderMap, NO_ROW};
use shield_core::{Encoder, Mode, Shield, Table, Verdict};

use super::script::{self, Op, Records};
use super::tables::{self, Rng, Shape};
use super::{elf, toolchain, trace, Board, Case};

/// The most valuations of a variable space the host enumerates.
const MAX_SPACE: u64 = 1 << 16;

/// Records of a decision script beyond the sweep over the model states
/// (the random run); keeps QEMU time small.
const RANDOM_RECORDS: usize = 4000;

/// Random models compiled for the decision cases.
const RANDOM_MODELS: u64 = 4;

/// A table for the instruction count of `observe_valuation` + `filter`.
pub struct CountCase {
    /// What the table is.
    pub name: String,
    table: Vec<u8>,
    script: Vec<u8>,
    /// The calls the script makes: `observe_valuation`, `filter`.
    calls: (u32, u32),
    /// What the valuations are, for the report.
    inputs: String,
}

/// The cases of this module.
pub(super) struct Cases {
    /// `shield-check` cases: class tables driven through the encoder.
    pub(super) check: Vec<Case>,
    /// `step-count-valuation` cases.
    pub(super) count: Vec<CountCase>,
}

/// A model compiled twice: by quotient classes and by model states.
struct Compiled {
    name: String,
    classes: Vec<u8>,
    states: Vec<u8>,
}

/// Compiles the examples and random models and builds every case; `work`
/// receives the generated models and tables.
pub(super) fn cases(work: &Path, max_steps: usize) -> Result<Cases, String> {
    let dir = work.join("valuations");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let shieldc = crate::bench::release_shieldc()?;
    let root = crate::util::repo_root();
    let mut compiled = Vec::new();
    for (name, config) in [
        ("seed", "examples/seed/four_state.toml"),
        ("minipacman", "examples/minipacman/shield.toml"),
        ("drone", "examples/drone/shield.toml"),
        ("acc", "examples/acc/shield.toml"),
    ] {
        let args = vec![OsString::from(root.join(config))];
        compiled.push(compile_twice(&shieldc, &dir, name, &args)?);
    }
    let mut rng = Rng::new(0x16_5eed);
    for i in 0..RANDOM_MODELS {
        let model = dir.join(format!("random{i}.prism"));
        std::fs::write(&model, random_prism(&mut rng))
            .map_err(|e| format!("{}: {e}", model.display()))?;
        let args = vec![
            "--model".into(),
            model.into_os_string(),
            "--formula".into(),
            "G !bad".into(),
        ];
        compiled.push(compile_twice(
            &shieldc,
            &dir,
            &format!("random model {i}"),
            &args,
        )?);
    }
    let mut check = Vec::new();
    for (i, c) in compiled.iter().enumerate() {
        let classes = Table::from_bytes(&c.classes).map_err(|e| format!("{}: {e}", c.name))?;
        let states = Table::from_bytes(&c.states).map_err(|e| format!("{}: {e}", c.name))?;
        let script = decision_script(&classes, &states, 0x16 + i as u64, max_steps)
            .map_err(|e| format!("{}: {e}", c.name))?;
        check.push(Case {
            name: format!(
                "observe_valuation = observe: {} ({} model states, {} classes, {} encoder, {} B)",
                c.name,
                states.num_states(),
                classes.num_states(),
                form(classes.encoder()),
                c.classes.len()
            ),
            expect_load: super::expected_load(&c.classes),
            table: c.classes.clone(),
            script: Some(script),
            count_steps: false,
        });
    }
    let mut count = Vec::new();
    for (name, table) in count_tables()? {
        count.push(count_case(name, table, max_steps)?);
    }
    // Encoders as shieldc chooses them for real models.
    for c in compiled
        .iter()
        .filter(|c| c.name == "acc" || c.name == "minipacman")
    {
        let t = Table::from_bytes(&c.classes).map_err(|e| e.to_string())?;
        let name = format!("{} class table, {} encoder", c.name, form(t.encoder()));
        count.push(count_case(name, c.classes.clone(), max_steps)?);
    }
    Ok(Cases { check, count })
}

/// Runs `shieldc compile ARGS` into `NAME-classes.bin` and, with
/// `--quotient off`, into `NAME-states.bin`.
fn compile_twice(
    shieldc: &Path,
    dir: &Path,
    name: &str,
    args: &[OsString],
) -> Result<Compiled, String> {
    let stem = super::file_stem(name);
    let mut out = Vec::new();
    for (suffix, extra) in [("classes", &[][..]), ("states", &["--quotient", "off"][..])] {
        let path: PathBuf = dir.join(format!("{stem}-{suffix}.bin"));
        let output = Command::new(shieldc)
            .arg("compile")
            .args(args)
            .args(extra)
            .arg("-o")
            .arg(&path)
            .output()
            .map_err(|e| format!("could not start {}: {e}", shieldc.display()))?;
        // Exit status 1 with this warning: the table was written (its
        // shield emits the fail-safe from the start), as good a test.
        let stderr = String::from_utf8_lossy(&output.stderr);
        let unsafe_start =
            output.status.code() == Some(1) && stderr.contains("the initial state is not safe");
        if !output.status.success() && !unsafe_start {
            return Err(format!(
                "shieldc compile {args:?} {extra:?} failed:\n{stderr}"
            ));
        }
        out.push(std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?);
    }
    let states = out.pop().unwrap_or_default();
    let classes = out.pop().unwrap_or_default();
    if classes.len() > super::TABLE_LEN {
        return Err(format!(
            "{name}: the class table ({} B) does not fit the slot",
            classes.len()
        ));
    }
    Ok(Compiled {
        name: name.to_string(),
        classes,
        states,
    })
}

/// A random MDP in PRISM: two variables `x ∈ [0, 5]` and `y ∈ [-3, 2]`,
/// 6–30 distinct cells with one to three actions each and one or two
/// successors per action, label `bad` on some cells. Few labels and
/// actions make many states alike, so the quotient has fewer classes.
fn random_prism(rng: &mut Rng) -> String {
    let mut cells: Vec<(i32, i32)> = (0..6).flat_map(|x| (-3..3).map(move |y| (x, y))).collect();
    for i in (1..cells.len()).rev() {
        cells.swap(i, rng.below(i as u32 + 1) as usize);
    }
    let n = 6 + rng.below(25) as usize;
    let cells = &cells[..n];
    let at = |c: (i32, i32)| format!("x={} & y={}", c.0, c.1);
    let to = |c: (i32, i32)| format!("(x'={})&(y'={})", c.0, c.1);
    let mut text = format!(
        "// generated by cargo xtask qemu (qemu::valuations)\nmdp\n\nmodule random\n  \
         x : [0..5] init {};\n  y : [-3..2] init {};\n",
        cells[0].0, cells[0].1
    );
    for &c in cells {
        for action in ["go", "stay", "jump"]
            .iter()
            .take(1 + rng.below(3) as usize)
        {
            let a = cells[rng.below(n as u32) as usize];
            let b = cells[rng.below(n as u32) as usize];
            let update = if a == b || rng.below(2) == 0 {
                to(a)
            } else {
                format!("0.5:{} + 0.5:{}", to(a), to(b))
            };
            text.push_str(&format!("  [{action}] {} -> {update};\n", at(c)));
        }
    }
    text.push_str("endmodule\n\nlabel \"bad\" = false");
    for &c in &cells[1..] {
        if rng.below(4) == 0 {
            text.push_str(&format!(" | ({})", at(c)));
        }
    }
    text.push_str(";\n");
    text
}

/// The name of an encoder's form with its entry width.
fn form(e: &Encoder<'_>) -> String {
    match &e.map {
        shield_core::EncoderMap::Identity => "identity".into(),
        shield_core::EncoderMap::Dense { width, .. } => format!("dense {width}-byte"),
        shield_core::EncoderMap::Diagram { width, .. } => format!("diagram {width}-byte"),
    }
}

/// Every valuation of the encoder's variable space, in mixed-radix order.
fn space(e: &Encoder<'_>) -> Result<Vec<Vec<i32>>, String> {
    let n = e.valuations().filter(|&n| n <= MAX_SPACE).ok_or(format!(
        "the variable space of the encoder has more than {MAX_SPACE} valuations"
    ))?;
    let ranges: Vec<(i32, i32)> = (0..e.num_variables()).map(|i| e.range(i)).collect();
    let mut out = Vec::with_capacity(n as usize);
    let mut v: Vec<i32> = ranges.iter().map(|r| r.0).collect();
    for _ in 0..n {
        out.push(v.clone());
        // Increment the last digit, carrying into the earlier ones.
        for i in (0..v.len()).rev() {
            if v[i] < ranges[i].1 {
                v[i] += 1;
                break;
            }
            v[i] = ranges[i].0;
        }
    }
    Ok(out)
}

/// The valuation of every model state of a table by model states, indexed
/// by state: each row must be the image of exactly one valuation.
fn model_state_valuations(states: &Table<'_>) -> Result<Vec<Vec<i32>>, String> {
    let mut of: Vec<Option<Vec<i32>>> = vec![None; states.num_states() as usize];
    for v in space(states.encoder())? {
        if let Some(s) = states.row_of(&v) {
            let slot = &mut of[s as usize];
            if slot.is_some() {
                return Err(format!(
                    "the model-state table maps two valuations to state {s}"
                ));
            }
            *slot = Some(v);
        }
    }
    of.into_iter()
        .enumerate()
        .map(|(s, v)| v.ok_or(format!("model state {s} has no valuation")))
        .collect()
}

/// The two host shields of a decision script and its records: `states`
/// (the reference) is driven by model state, `classes` by valuation.
struct Pair<'t, 'a> {
    states: Shield<'t, 'a>,
    classes: Shield<'t, 'a>,
    records: Records,
}

impl Pair<'_, '_> {
    fn same(&self, what: &str, a: u32, b: u32) -> Result<u32, String> {
        if a == b {
            Ok(a)
        } else {
            Err(format!(
                "on the host, {what} gives {a:#x} by model state and {b:#x} through the encoder"
            ))
        }
    }

    fn reset(&mut self) {
        self.states.reset();
        self.classes.reset();
        self.records.push(Op::Reset, 0, 0);
    }

    fn mode(&mut self, monitor: bool) {
        let m = if monitor {
            Mode::MonitorOnly
        } else {
            Mode::Enforce
        };
        self.states.set_mode(m);
        self.classes.set_mode(m);
        self.records.push(Op::SetMode, monitor as u32, 0);
    }

    /// Model state `s` (the lost row for a state the table does not have),
    /// whose valuation is `values`.
    fn observe(&mut self, s: u32, values: &[i32]) -> Result<(), String> {
        self.states.observe(s);
        self.classes.observe_valuation(values);
        let e = self.same(
            &format!("observing state {s} = {values:?}"),
            script::observe_code(&self.states),
            script::observe_code(&self.classes),
        )?;
        self.records.observe_valuation(values, e);
        Ok(())
    }

    fn allowed(&mut self) -> Result<(), String> {
        let e = self.same(
            "allowed",
            self.states.allowed().bits(),
            self.classes.allowed().bits(),
        )?;
        self.records.push(Op::Allowed, 0, e);
        Ok(())
    }

    fn filter(&mut self, p: u32) -> Result<(), String> {
        let e = self.same(
            &format!("filter({p})"),
            script::decision_code(&self.states.filter(p)),
            script::decision_code(&self.classes.filter(p)),
        )?;
        self.records.push(Op::Filter, p, e);
        Ok(())
    }
}

/// The script of a decision case: results by model state through
/// `observe` on `states`, which the target must reproduce through
/// `observe_valuation` on `classes` (module docs).
fn decision_script(
    classes: &Table<'_>,
    states: &Table<'_>,
    seed: u64,
    max_steps: usize,
) -> Result<(Vec<u8>, u32), String> {
    let vars = |t: &Table<'_>| {
        t.encoder()
            .variables()
            .map(|(n, lo, hi)| (n.to_string(), lo, hi))
            .collect::<Vec<_>>()
    };
    if vars(classes) != vars(states) || classes.num_actions() != states.num_actions() {
        return Err("the two tables differ in their variables or actions".into());
    }
    let valuations = model_state_valuations(states)?;
    let k = states.num_actions();
    let proposals: Vec<u32> = (0..k + 2).chain([u32::MAX]).collect();
    let mut pair = Pair {
        states: Shield::new(states),
        classes: Shield::new(classes),
        records: Records::default(),
    };
    // Every model state from a fresh shield.
    for (s, v) in valuations.iter().enumerate() {
        pair.reset();
        pair.observe(s as u32, v)?;
        pair.allowed()?;
        for &p in &proposals {
            pair.filter(p)?;
        }
    }
    // A random run over the model states (not only the model's
    // transitions: every DFA state the letters reach), with mode switches
    // and valuations out of range, which lose both shields until a reset.
    let mut rng = Rng::new(seed);
    let budget = max_steps.min(pair.records.len() + RANDOM_RECORDS);
    pair.reset();
    while pair.records.len() + 40 < budget {
        match rng.below(100) {
            0 => pair.reset(),
            1 => pair.mode(rng.below(2) == 1),
            2 => {
                let mut v = valuations[rng.below(valuations.len() as u32) as usize].clone();
                let i = rng.below(v.len() as u32) as usize;
                let (_, hi) = states.encoder().range(i);
                v[i] = if rng.below(2) == 0 {
                    i32::MIN
                } else {
                    hi.saturating_add(1)
                };
                pair.observe(states.num_states(), &v)?;
            }
            3..=50 => {
                let s = rng.below(valuations.len() as u32);
                pair.observe(s, &valuations[s as usize])?;
            }
            51..=60 => pair.allowed()?,
            _ => pair.filter(proposals[rng.below(proposals.len() as u32) as usize])?,
        }
    }
    if pair.records.len() > max_steps {
        return Err(format!(
            "the script has {} records, the script region holds {max_steps}",
            pair.records.len()
        ));
    }
    Ok(pair.records.finish())
}

/// The generated count tables: each encoder form and entry width.
fn count_tables() -> Result<Vec<(String, Vec<u8>)>, String> {
    let shape = |states| Shape {
        states,
        classes: 3,
        dfa: 4,
        bad: 1,
        actions: 5,
        masks: 6,
        shuffled_orders: false,
        quant: false,
    };
    let vars = |v: &[(&str, i32, i32)]| {
        v.iter()
            .map(|&(n, lo, hi)| (n.to_string(), lo, hi))
            .collect::<Vec<_>>()
    };
    let mut out = Vec::new();
    // Identity over two variables: indices 0..12, rows 0..9, so the last
    // three in-range valuations have no row.
    let identity = OwnedEncoder {
        variables: vars(&[("x", 0, 2), ("y", -1, 2)]),
        map: OwnedEncoderMap::Identity,
    };
    out.push((
        "identity, 2 variables, S=9".to_string(),
        tables::generate_with_encoder(shape(9), 0x1d, Some(identity))?,
    ));
    // Dense over three variables, a quarter of the valuations without row.
    let mut rng = Rng::new(0xde45e);
    let dense_vars = vars(&[("a", -1, 1), ("b", 0, 3), ("c", 5, 6)]);
    let entries: Vec<u32> = (0..3 * 4 * 2)
        .map(|_| {
            if rng.below(4) == 0 {
                NO_ROW
            } else {
                rng.below(12)
            }
        })
        .collect();
    let dense = tables::generate_with_encoder(
        shape(12),
        0xde,
        Some(OwnedEncoder {
            variables: dense_vars,
            map: OwnedEncoderMap::Dense(entries),
        }),
    )?;
    out.push(("dense 2-byte, 3 variables, S=12".into(), dense.clone()));
    out.push((
        "dense 4-byte, 3 variables, S=12".into(),
        tables::widen_encoder(&dense)?,
    ));
    // A diagram over four variables (L = 3 + 2 + 1 + 4 = 10 key bits) whose
    // row depends on some variables only in some regions, so paths skip
    // levels; `x = 4, y = -3` and `x = 5, w odd` have no row.
    let ranges = [(0, 5), (-3, 0), (0, 1), (0, 9)];
    let map = tables::diagram(&ranges, |v| {
        let (x, y, z, w) = (v[0], v[1], v[2], v[3]);
        match x {
            0 | 1 => (y + 3) as u32,
            2 => 4 + z as u32,
            3 => 6 + (w % 3) as u32,
            4 if y == -3 => NO_ROW,
            4 => 9,
            _ if w % 2 == 1 => NO_ROW,
            _ => 10 + z as u32,
        }
    });
    let diagram = tables::generate_with_encoder(
        shape(12),
        0xdd,
        Some(OwnedEncoder {
            variables: vars(&[("x", 0, 5), ("y", -3, 0), ("z", 0, 1), ("w", 0, 9)]),
            map,
        }),
    )?;
    out.push((
        "diagram 2-byte, 4 variables, L=10, S=12".into(),
        diagram.clone(),
    ));
    out.push((
        "diagram 4-byte, 4 variables, L=10, S=12".into(),
        tables::widen_encoder(&diagram)?,
    ));
    Ok(out)
}

/// The generated count tables (each encoder form, 2- and 4-byte entries):
/// also the fuzzer's seeds for the table loader (`cargo xtask fuzz
/// --write-seeds`).
pub fn encoder_tables() -> Result<Vec<(String, Vec<u8>)>, String> {
    count_tables()
}

/// What kind of input a count-script valuation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Reachable,
    Unreachable,
    OutOfRange,
    WrongLength,
}

/// The count case of `table`: every reachable valuation, up to 64
/// in-range ones without a row, values just below and above each range and
/// `i32::MIN`/`i32::MAX` per variable, and slices of the wrong length. Each
/// input `t` is observed after the previous input's reachable valuation
/// `r` (so `observe` runs from different DFA states), then two proposals
/// are filtered (the proposals in turn, and `K`, which is not an action),
/// then a reachable `r` is observed (from the lost state when `t` had no
/// row; a reset follows, outside the measured calls).
fn count_case(name: String, table: Vec<u8>, max_steps: usize) -> Result<CountCase, String> {
    let t = Table::from_bytes(&table).map_err(|e| format!("{name}: {e}"))?;
    let e = t.encoder();
    let v = e.num_variables();
    let all = space(e)?;
    let reachable: Vec<Vec<i32>> = all
        .iter()
        .filter(|x| t.row_of(x).is_some())
        .cloned()
        .collect();
    let no_row: Vec<&Vec<i32>> = all.iter().filter(|x| t.row_of(x).is_none()).collect();
    let base = reachable
        .first()
        .ok_or(format!("{name}: no valuation has a row"))?
        .clone();
    let mut inputs: Vec<(Kind, Vec<i32>)> = reachable
        .iter()
        .map(|x| (Kind::Reachable, x.clone()))
        .collect();
    let stride = no_row.len().div_ceil(64).max(1);
    inputs.extend(
        no_row
            .iter()
            .step_by(stride)
            .map(|x| (Kind::Unreachable, x.to_vec())),
    );
    for i in 0..v {
        let (lo, hi) = e.range(i);
        let mut values = vec![i32::MIN, i32::MAX];
        values.extend(lo.checked_sub(1));
        values.extend(hi.checked_add(1));
        values.dedup();
        for x in values {
            let mut o = base.clone();
            o[i] = x;
            inputs.push((Kind::OutOfRange, o));
        }
    }
    let mut longer = base.clone();
    longer.push(e.range(0).0);
    inputs.push((Kind::WrongLength, base[..v - 1].to_vec()));
    inputs.push((Kind::WrongLength, longer));
    if v > 1 {
        inputs.push((Kind::WrongLength, Vec::new()));
    }
    let k = t.num_actions();
    let mut shield = Shield::new(&t);
    let mut records = Records::default();
    let (mut observes, mut filters) = (0u32, 0u32);
    records.push(Op::Reset, 0, 0);
    for (i, (kind, x)) in inputs.iter().enumerate() {
        // The shield is not lost here (fresh, or after a reachable `r`).
        shield.observe_valuation(x);
        records.observe_valuation(x, script::observe_code(&shield));
        let lost = shield.verdict() == Verdict::OutOfModel && shield.dfa_state() == t.dfa_states();
        if (*kind == Kind::Reachable) == lost {
            return Err(format!(
                "{name}: the host observes {kind:?} valuation {x:?} as {:?} (DFA state {})",
                shield.verdict(),
                shield.dfa_state()
            ));
        }
        // Proposals in turn, and one that is not an action.
        for p in [i as u32 % (k + 1), k] {
            records.push(Op::Filter, p, script::decision_code(&shield.filter(p)));
        }
        let r = &reachable[(i * 7) % reachable.len()];
        shield.observe_valuation(r);
        records.observe_valuation(r, script::observe_code(&shield));
        observes += 2;
        filters += 2;
        if lost {
            shield.reset();
            records.push(Op::Reset, 0, 0);
        }
    }
    if records.len() > max_steps {
        return Err(format!(
            "{name}: the count script has {} records, the region holds {max_steps}",
            records.len()
        ));
    }
    let n = |kind| inputs.iter().filter(|(k, _)| *k == kind).count();
    let inputs = format!(
        "{} reachable, {} in range without a row, {} out of range, {} of the wrong length",
        n(Kind::Reachable),
        n(Kind::Unreachable),
        n(Kind::OutOfRange),
        n(Kind::WrongLength)
    );
    Ok(CountCase {
        name: format!("{name} ({} B)", table.len()),
        table: table.clone(),
        script: records.finish().0,
        calls: (observes, filters),
        inputs,
    })
}

/// Runs `step-count-valuation` on `case` under the instruction trace and
/// checks that every call of `observe_valuation` (with what it calls) and
/// of `filter` takes the same number of instructions.
pub fn run_step_count(board: Board, dir: &Path, case: &CountCase) -> Result<String, String> {
    let elf_path = toolchain::firmware_binary(board.target, "step-count-valuation");
    let elf_bytes = elf::read(&elf_path)?;
    let observe = elf::function(&elf_bytes, "6Shield17observe_valuation")?;
    let filter = elf::function(&elf_bytes, "6Shield6filter")?;
    let home = elf::function(&elf_bytes, "23measure_valuation_calls")?;
    let stem = format!("count-{}", super::file_stem(&case.name));
    let table_path = dir.join(format!("{stem}.table.bin"));
    let script_path = dir.join(format!("{stem}.script.bin"));
    super::write(&table_path, &case.table)?;
    super::write(&script_path, &case.script)?;
    let log = dir.join(format!("{stem}.trace.log"));
    let mut cmd = super::qemu(board, &elf_path, Some(&table_path), Some(&script_path));
    cmd.args(["-singlestep", "-d", "exec,nochain", "-D"])
        .arg(&log);
    let (code, out) = super::run_qemu(cmd, &dir.join(format!("{stem}.count.txt")))?;
    if code != 0 || !out.lines().any(|l| l == "mismatches: 0") {
        return Err(format!(
            "step-count-valuation exited with {code}:\n{}",
            super::tail(&out, 20)
        ));
    }
    let want = format!(
        "calls: observe_valuation={} filter={}",
        case.calls.0, case.calls.1
    );
    if !out.lines().any(|l| l == want) {
        return Err(format!("expected `{want}`:\n{}", super::tail(&out, 20)));
    }
    let trace_text =
        std::fs::read_to_string(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let _ = std::fs::remove_file(&log);
    let calls = trace::count_calls_from(&trace_text, &[observe, filter], home);
    let (obs, fil) = (&calls.counts[0], &calls.counts[1]);
    let seen = format!(
        "calls: observe_valuation={} filter={}",
        obs.len(),
        fil.len()
    );
    if seen != want {
        return Err(format!(
            "the trace shows `{seen}`, the firmware made `{want}`"
        ));
    }
    let (d_obs, d_fil) = (trace::distinct(obs), trace::distinct(fil));
    let summary = format!(
        "observe_valuation {d_obs:?} + filter {d_fil:?} instructions over {} + {} calls \
         (code {} + {} bytes); inputs: {}",
        obs.len(),
        fil.len(),
        observe.len(),
        filter.len(),
        case.inputs
    );
    if d_obs.len() != 1 || d_fil.len() != 1 {
        return Err(format!("not constant time: {summary}"));
    }
    let total = d_obs[0] + d_fil[0];
    println!(
        "  valuation step path on {} ({}): observe_valuation = {} + filter = {} = {total} \
         instructions, same for all {} observe_valuation and {} filter calls",
        board.cpu,
        case.name,
        d_obs[0],
        d_fil[0],
        obs.len(),
        fil.len()
    );
    Ok(format!("{total} instructions per step; {summary}"))
}
