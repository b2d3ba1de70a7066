#!/usr/bin/env python3
"""Side-by-side runs of shieldc, Storm (stormpy) and MASA-Safe-RL on the same
models, as ratios measured in one run.

Run by `cargo xtask bench` (or `cargo xtask bench compare`); by hand:

    python3 xtask/scripts/compare.py --shieldc target/release/shieldc \
        --runs 5 --out docs/benchmarks/compare.md

For every model and size it times, in fresh processes (one per run, so that
no tool profits from a warm cache of another and every peak RSS is its own):

- shieldc: `shieldc solve --model M --formula F --json`, the whole pipeline
  (PRISM parse, exploration, bad-prefix DFA, product, almost-sure winning
  region, allowed actions), wall time of the process;
- Storm: `stormpy.build_model` of the PRISM program plus
  `stormpy.developer.perform_prob01_min(model, ¬bad, bad)`: the states with
  Pmin(F bad) = 0 are exactly the states from which the controller can stay
  safe forever (the winning region of `G !bad`), timed inside the worker;
- MASA-Safe-RL: the construction of `PreemptiveLTLShield` (labels, DFA
  product, support, greatest fixed point) over the same MDP, handed to MASA
  as an explicit successor dictionary (built by stormpy, not timed), with the
  two-state DFA of `G !bad`.

Medians over `--runs` runs; ratios are shieldc / other (below 1: shieldc is
faster). Peak RSS comes from wait4() of each process; the Python workers'
numbers include the interpreter and the imported modules (the import-only
baseline is listed). Every worker also reports the number of model states
with a safe strategy, and the script refuses to print a ratio when the three
tools disagree on it (they must solve the same problem).

Missing tools are skipped visibly (a `SKIP:` line); a partial run prints its
page but does not overwrite `--out`, which keeps the last complete comparison.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# The QComp models (QVBS, CC-BY 4.0) are read from ../shared beside the
# checkout when it is there; the cases are skipped visibly otherwise.
SHARED = ROOT.parent / "shared" / "data" / "prism"

# name, model file (repository-relative, or under SHARED for "qcomp"),
# constants, formula, bad label, group. Group "small": all three tools;
# "large": the 10^6 grid against Storm (MASA takes minutes there); "qcomp":
# the QComp models of 3.5·10^5–1.9·10^6 states against Storm.
CASES = [
    ("grid N=32", "host-compiler/benches/models/grid.prism", {"N": 32}, 'G !"bad"', "bad", "small"),
    ("grid N=100", "host-compiler/benches/models/grid.prism", {"N": 100}, 'G !"bad"', "bad", "small"),
    ("grid N=316", "host-compiler/benches/models/grid.prism", {"N": 316}, 'G !"bad"', "bad", "small"),
    ("minipacman N=5", "examples/minipacman/minipacman.prism", {"N": 5}, "G !ghost", "ghost", "small"),
    ("minipacman N=9", "examples/minipacman/minipacman.prism", {"N": 9}, "G !ghost", "ghost", "small"),
    ("grid N=1000", "host-compiler/benches/models/grid.prism", {"N": 1000}, 'G !"bad"', "bad", "large"),
    ("consensus.6 K=2", "consensus/consensus.6.prism", {"K": 2}, 'G !"all_coins_equal_1"', "all_coins_equal_1", "qcomp"),
    ("csma.3-4", "csma/csma.3-4.prism", {}, 'G !"collision_max_backoff"', "collision_max_backoff", "qcomp"),
    ("csma.4-2", "csma/csma.4-2.prism", {}, 'G !"collision_max_backoff"', "collision_max_backoff", "qcomp"),
    ("firewire.true delay=3 deadline=400", "firewire/firewire.true.prism", {"delay": 3, "deadline": 400}, 'G !"done"', "done", "qcomp"),
    ("firewire.true delay=3 deadline=600", "firewire/firewire.true.prism", {"delay": 3, "deadline": 600}, 'G !"done"', "done", "qcomp"),
    ("firewire.true delay=3 deadline=800", "firewire/firewire.true.prism", {"delay": 3, "deadline": 800}, 'G !"done"', "done", "qcomp"),
]

# Runs of the large and QComp cases (a Storm run there takes seconds).
LARGE_RUNS = 3


# ---------------------------------------------------------------- workers


def load_storm(model: str, consts: dict):
    import stormpy

    prog = stormpy.parse_prism_program(model)
    if consts:
        em = prog.expression_manager
        prog = prog.define_undefined_constants(
            {prog.get_constant(k).expression_variable: em.integer(v) for k, v in consts.items()}
        )
    opts = stormpy.BuilderOptions()
    opts.set_build_all_labels()
    opts.set_build_choice_labels(True)
    return stormpy.build_model(prog, options=opts)


def worker_storm(model: str, consts: dict, bad: str) -> dict:
    import stormpy
    import stormpy.developer

    t0 = time.perf_counter()
    m = load_storm(model, consts)
    t1 = time.perf_counter()
    psi = m.labeling.get_states(bad)
    phi = stormpy.developer.storage.BitVector(m.nr_states, True)
    prob0, _prob1 = stormpy.developer.perform_prob01_min(m, phi, psi)
    t2 = time.perf_counter()
    return {
        "build_s": t1 - t0,
        "prob01_s": t2 - t1,
        "total_s": t2 - t0,
        "states": m.nr_states,
        "winning_states": prob0.get_number_of_set_bits(),
    }


def masa_env_from_storm(m, bad: str):
    """A MASA TabularEnv with the MDP of the Storm model `m` (state ids and
    action ids are Storm's; actions are the PRISM choice labels)."""
    import numpy as np
    from gymnasium import spaces
    from masa.envs.tabular.base import TabularEnv

    names = sorted({l for c in range(m.nr_choices) for l in m.choice_labeling.get_labels_of_choice(c)})
    index = {a: i for i, a in enumerate(names)}
    matrix = m.transition_matrix
    successors, probs = {}, {}
    for s in range(m.nr_states):
        per_action = {}
        ids = set()
        for c in range(matrix.get_row_group_start(s), matrix.get_row_group_end(s)):
            (label,) = m.choice_labeling.get_labels_of_choice(c)
            row = {e.column: float(e.value) for e in matrix.get_row(c)}
            per_action[index[label]] = row
            ids.update(row)
        ids = np.array(sorted(ids), dtype=np.int64)
        successors[s] = ids
        for a, row in per_action.items():
            probs[(s, a)] = np.array([row.get(int(t), 0.0) for t in ids])
    bad_states = set(m.labeling.get_states(bad))
    init = int(m.initial_states[0])

    class StormMdp(TabularEnv):
        def __init__(self):
            super().__init__()
            self.observation_space = spaces.Discrete(m.nr_states)
            self.action_space = spaces.Discrete(len(names))
            self._successor_states = successors
            self._transition_probs = probs
            self._state = init

        def reset(self, *, seed=None, options=None):
            self._state = init
            return init, {}

        def step(self, action):
            raise NotImplementedError("benchmark model: synthesis only")

    def label_fn(s):
        return {bad} if int(s) in bad_states else set()

    return StormMdp(), label_fn


def worker_masa(model: str, consts: dict, bad: str) -> dict:
    import numpy as np
    from masa.common.constraints.ltl_safety import LTLSafetyEnv
    from masa.common.labelled_env import LabelledEnv
    from masa.common.ltl import DFA, Atom
    from masa.deterministic_shield import PreemptiveLTLShield

    m = load_storm(model, consts)
    base, label_fn = masa_env_from_storm(m, bad)
    # G !bad: state 0 safe, state 1 the bad sink (MASA: "accepting" = violation;
    # a state without a matching edge keeps its state).
    dfa = DFA([0, 1], 0, [1])
    dfa.add_edge(0, 1, Atom(bad))
    t0 = time.perf_counter()
    shield = PreemptiveLTLShield(LTLSafetyEnv(LabelledEnv(base, label_fn), dfa=dfa, obs_type="discrete"))
    t1 = time.perf_counter()
    n_states = m.nr_states
    initial_products = shield._initial_states
    winning = int(np.count_nonzero(shield.winning_region[initial_products]))
    return {"total_s": t1 - t0, "states": n_states, "winning_states": winning}


def worker_baseline(kind: str) -> dict:
    if kind == "storm":
        import stormpy  # noqa: F401
        import stormpy.developer  # noqa: F401
    else:
        # The MASA worker reads its MDP through stormpy, so both are loaded.
        import stormpy  # noqa: F401
        import masa.deterministic_shield  # noqa: F401
        from masa.common.constraints.ltl_safety import LTLSafetyEnv  # noqa: F401
    return {"total_s": 0.0}


# ---------------------------------------------------------------- driver


def run_measured(cmd: list[str]) -> tuple[float, int, str, str, int]:
    """Runs `cmd`; returns (wall seconds, peak RSS KiB, stdout, stderr, status)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Read the pipes to completion before reaping, so that a chatty process
    # cannot block; then wait4 gives this child's own rusage.
    out, err = p.stdout.read(), p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    return wall, usage.ru_maxrss, out, err, p.returncode


def python_has(module: str) -> bool:
    r = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True)
    return r.returncode == 0


def median(xs):
    return statistics.median(xs) if xs else None


def model_copy(path: Path, tmp: Path) -> Path:
    """The model with `const int N = <v>;` made undefined, so that all three
    tools get N from the command line in the same way (`solve` gets the
    constants of every case with `--const`)."""
    text = path.read_text()
    import re

    text = re.sub(r"const\s+int\s+N\s*=\s*[^;]+;", "const int N;", text)
    out = tmp / path.name
    out.write_text(text)
    return out


def measure(args) -> dict:
    results = {"cases": [], "skipped": [], "baselines": {}, "complete": False, "load": os.getloadavg()}
    have_storm = python_has("stormpy")
    have_masa = python_has("masa.deterministic_shield")
    if not have_storm:
        print("SKIP: stormpy is not installed (pip install stormpy): no Storm and no MASA runs")
        results["skipped"].append("Storm: stormpy not installed")
    if not have_masa:
        print("SKIP: MASA-Safe-RL is not installed (pip install masa-safe-rl)")
        results["skipped"].append("MASA-Safe-RL: masa-safe-rl not installed")
    # MASA gets its MDP from stormpy.
    have_masa = have_masa and have_storm
    results["complete"] = have_storm and have_masa
    me = [sys.executable, str(Path(__file__).resolve())]
    for kind, have in (("storm", have_storm), ("masa", have_masa)):
        if have:
            rss = [run_measured(me + ["--worker", "baseline", "--kind", kind])[1] for _ in range(2)]
            results["baselines"][kind] = {"rss_kib": min(rss)}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        for name, rel, consts, formula, bad, group in CASES:
            if args.only and not any(o in name for o in args.only):
                continue
            if group == "qcomp":
                model = SHARED / rel
                if not model.exists():
                    print(f"SKIP: {name}: {model} is not present (the QComp models come from ../shared)")
                    results["skipped"].append(f"{name}: the QComp models are not beside the checkout")
                    continue
            else:
                model = model_copy(ROOT / rel, tmp)
            runs = args.runs if group == "small" else min(args.runs, LARGE_RUNS)
            n = consts
            case = {"name": name, "model": rel, "consts": consts, "formula": formula, "group": group}
            # shieldc
            times, rss, info = [], [], None
            const_arg = ",".join(f"{k}={v}" for k, v in consts.items())
            for _ in range(runs):
                cmd = [args.shieldc, "solve", "--model", str(model), "--formula", formula, "--json"]
                if const_arg:
                    cmd += ["--const", const_arg]
                wall, peak, out, err, code = run_measured(cmd)
                # Exit code 1: solved, but the initial state is not winning.
                if code not in (0, 1):
                    raise SystemExit(f"shieldc failed on {name}: {err}")
                times.append(wall)
                rss.append(peak)
                info = json.loads(out)
            case["shieldc"] = {"median_s": median(times), "rss_kib": max(rss), "runs": times, "summary": info}
            for kind, have in (("storm", have_storm), ("masa", have_masa and group == "small")):
                if not have:
                    continue
                inner, rss, last = [], [], None
                for _ in range(runs):
                    cmd = me + ["--worker", kind, "--model", str(model), "--consts", json.dumps(consts), "--bad", bad]
                    _, peak, out, err, code = run_measured(cmd)
                    if code != 0:
                        raise SystemExit(f"{kind} worker failed on {name}: {err}")
                    last = json.loads(out.strip().splitlines()[-1])
                    inner.append(last["total_s"])
                    rss.append(peak)
                case[kind] = {"median_s": median(inner), "rss_kib": max(rss), "runs": inner, **last}
            print(f"{name}: " + ", ".join(
                f"{k} {case[k]['median_s'] * 1e3:.1f} ms" for k in ("shieldc", "storm", "masa") if k in case
            ), flush=True)
            results["cases"].append(case)
    return results


def fmt_ms(s):
    return "–" if s is None else (f"{s * 1e3:.1f} ms" if s < 10 else f"{s:.2f} s")


def fmt_mib(kib):
    return "–" if kib is None else f"{kib / 1024:.0f} MiB"


def ratio(a, b):
    return "–" if a is None or b is None or b == 0 else f"{a / b:.2f}"


def page(results: dict, args) -> str:
    cmd = "cargo xtask bench compare" if args.from_xtask else " ".join(["python3", "xtask/scripts/compare.py", *sys.argv[1:]])
    lines = [
        "# Side by side: shieldc, Storm, MASA-Safe-RL",
        "",
        f"Generated by `{cmd}` (`xtask/scripts/compare.py`) on "
        f"{datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, "
        f"{platform.machine()}, {os.cpu_count()} cores shared with other jobs "
        f"(load average {results['load'][0]:.1f} at the start); "
        f"medians of {args.runs} runs, each in a fresh process, all measured in this one run. "
        "Ratios are shieldc / other: below 1 means shieldc is faster.",
        "",
        "What is timed: **shieldc** the whole `shieldc solve` process (PRISM parse, exploration, "
        "bad-prefix DFA, product, almost-sure winning region, allowed actions, process start-up); "
        "**Storm** `stormpy.build_model` + `stormpy.developer.perform_prob01_min` (states with "
        "Pmin(F bad) = 0, the winning region of `G !bad`), inside the worker; **MASA** the "
        "construction of `PreemptiveLTLShield` (labels, DFA product, support, greatest fixed point) "
        "on the MDP given to it as an explicit successor dictionary (built by stormpy, not timed, so "
        "MASA's numbers exclude parsing and exploration, which shieldc's include).",
        "",
        "| model | states | winning | shieldc | Storm | MASA | shieldc/Storm | shieldc/MASA | peak RSS shieldc / Storm / MASA |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    notes = []
    for c in results["cases"]:
        sh, st, ma = c.get("shieldc"), c.get("storm"), c.get("masa")
        summary = sh["summary"]
        # The same model: shieldc's reachable state count equals Storm's; the
        # same problem: Storm's and MASA's winning model states agree, and
        # shieldc's winning product states (one per safe model state for
        # `G !bad`) match them.
        counts = {"shieldc": summary.get("model_states")}
        wins = {"shieldc": summary.get("winning_states")}
        for k, v in (("storm", st), ("masa", ma)):
            if v:
                counts[k] = v["states"]
                wins[k] = v["winning_states"]
        agree = len(set(counts.values())) == 1 and len(set(wins.values())) == 1
        # A model with several choices of one action name in a state: the
        # shield allows names, so shieldc resolves same-named choices
        # adversarially (docs/guarantees.md) and its region can only be
        # smaller than that of Storm's scheduler, which picks choices.
        shared = (
            not agree
            and len(set(counts.values())) == 1
            and summary.get("shared_action_names")
            and all(wins["shieldc"] <= w for w in wins.values())
        )
        c["comparable"] = agree or bool(shared)
        if shared:
            notes.append(
                f"{c['name']} (†): the same model ({counts['shieldc']} states), but shieldc's winning region "
                f"is {wins['shieldc']} states against {', '.join(f'{k} {v}' for k, v in wins.items() if k != 'shieldc')}: "
                "the model has states with several choices of one action name, which a shield cannot tell "
                "apart and shieldc resolves adversarially (docs/guarantees.md), while Storm's scheduler picks "
                "among them; both compute a greatest fixed point over the same model, so the ratio is printed"
            )
        elif not agree:
            notes.append(f"{c['name']}: the tools disagree: states {counts}, winning {wins}; no ratio printed")
        agree = c["comparable"]
        states = counts["shieldc"] if len(set(counts.values())) == 1 else "/".join(str(v) for v in counts.values())
        win = wins["shieldc"] if len(set(wins.values())) == 1 else "/".join(str(v) for v in wins.values())
        name = c["name"] + (" (†)" if shared else "")
        lines.append(
            f"| {name} | {states} | {win} | {fmt_ms(sh['median_s'])} | "
            f"{fmt_ms(st['median_s']) if st else '–'} | {fmt_ms(ma['median_s']) if ma else '–'} | "
            f"{ratio(sh['median_s'], st['median_s']) if st and agree else '–'} | "
            f"{ratio(sh['median_s'], ma['median_s']) if ma and agree else '–'} | "
            f"{fmt_mib(sh['rss_kib'])} / {fmt_mib(st['rss_kib']) if st else '–'} / {fmt_mib(ma['rss_kib']) if ma else '–'} |"
        )
    lines.append("")
    qcomp = [
        c["storm"]["median_s"] / c["shieldc"]["median_s"]
        for c in results["cases"]
        if c["group"] == "qcomp" and "storm" in c and c["shieldc"]["median_s"] and c.get("comparable")
    ]
    if qcomp:
        import math

        geo = math.exp(sum(math.log(x) for x in qcomp) / len(qcomp))
        lines.append(
            f"QComp models: shieldc is {geo:.1f}× faster than Storm end to end (geometric mean of "
            f"Storm / shieldc over {len(qcomp)} models; per model "
            + ", ".join(f"{x:.1f}×" for x in qcomp)
            + "). Medians of "
            f"{min(args.runs, LARGE_RUNS)} runs for these and the 10^6 grid."
        )
        lines.append("")
    for c in results["cases"]:
        if c["name"] == "grid N=1000":
            sh = c["shieldc"]
            lines.append(
                f"The 10^6 grid end to end: {fmt_ms(sh['median_s'])} and {fmt_mib(sh['rss_kib'])} peak RSS "
                "(`shieldc solve`, whole process)."
            )
            lines.append("")
    storm_split = [
        f"{c['name']} {fmt_ms(c['storm']['build_s'])} + {fmt_ms(c['storm']['prob01_s'])}"
        for c in results["cases"]
        if "storm" in c
    ]
    if storm_split:
        lines.append("Storm's time split, build + prob01 (last run): " + "; ".join(storm_split) + ".")
        lines.append("")
    if results["baselines"]:
        lines.append(
            "Peak RSS of the Python workers includes the interpreter and the imports; import-only "
            "baselines: "
            + ", ".join(f"{k} {fmt_mib(v['rss_kib'])}" for k, v in results["baselines"].items())
            + ". MASA's worker also holds the stormpy model it was given."
        )
        lines.append("")
    for s in results["skipped"]:
        lines.append(f"_Skipped: {s}._")
        lines.append("")
    for n in notes:
        lines.append(f"_Note: {n}._")
        lines.append("")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shieldc", help="path of the shieldc binary (release build)")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--out", help="write the Markdown section here")
    ap.add_argument("--json", help="write the raw measurements here")
    ap.add_argument("--only", action="append", help="only cases whose name contains this")
    ap.add_argument("--from-xtask", action="store_true", help=argparse.SUPPRESS)
    # worker mode
    ap.add_argument("--worker", choices=["storm", "masa", "baseline"], help=argparse.SUPPRESS)
    ap.add_argument("--kind", help=argparse.SUPPRESS)
    ap.add_argument("--model", help=argparse.SUPPRESS)
    ap.add_argument("--consts", default="{}", help=argparse.SUPPRESS)
    ap.add_argument("--bad", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        fn = {"storm": worker_storm, "masa": worker_masa}.get(args.worker)
        result = worker_baseline(args.kind) if fn is None else fn(args.model, json.loads(args.consts), args.bad)
        print(json.dumps(result))
        return
    if not args.shieldc:
        ap.error("--shieldc is required")
    results = measure(args)
    text = page(results, args)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    if args.out and results["complete"]:
        Path(args.out).write_text(text + "\n")
        print(f"compare: wrote {args.out}")
    else:
        if args.out:
            # A partial run must not replace the recorded full comparison.
            print(f"SKIP: compare: not all tools present; {args.out} left unchanged")
        print(text)


if __name__ == "__main__":
    main()
