"""The Python decisions are shield-core's decisions.

Every call sequence runs twice: through the binding (`shield.Shield`,
`shield.VectorShield`, `Shield.observe_many`) and through the separate
Rust program `shield-core/examples/replay.rs`, which loads the same bytes
with `shield_core::Table::from_bytes` and calls `shield_core::Shield`
directly (no code of the binding). The printed results must be equal line
for line. The tables are every example table and randomly generated
models compiled through `shield.compile`.
"""

from __future__ import annotations

import json
import os
import pathlib
import random
import subprocess

import numpy as np
import pytest

import shield

REPLAY = os.environ.get("SHIELD_REPLAY")


def _replay_available() -> bool:
    return bool(REPLAY) and pathlib.Path(REPLAY).is_file()


needs_replay = pytest.mark.skipif(
    not _replay_available(),
    reason="SKIP: SHIELD_REPLAY (the shield-core replay helper) not built; "
    "`cargo xtask python` builds it",
)


def random_ops(rng: random.Random, table: shield.Table, n: int) -> list[str]:
    """A random call sequence: mostly valid observations and proposals,
    some unknown states, non-actions, resets and mode switches."""
    s, k = table.num_states, table.num_actions
    ops = []
    for _ in range(n):
        r = rng.random()
        if r < 0.45:
            state = rng.randrange(s) if rng.random() < 0.97 else rng.choice([s, s + 5, -1, 2**33])
            ops.append(f"o {state}")
        elif r < 0.65:
            ops.append("a")
        elif r < 0.9:
            prop = rng.randrange(k) if rng.random() < 0.9 else rng.choice([k, 31, 32, 40, -3])
            ops.append(f"f {prop}")
        elif r < 0.95:
            ops.append("v")
        elif r < 0.98:
            ops.append("r")
        else:
            ops.append(f"m {rng.randrange(2)}")
    return ops


def python_replay(table: shield.Table, ops: list[str]) -> list[str]:
    sh = shield.Shield(table)
    out = []
    for op in ops:
        parts = op.split()
        if parts[0] == "o":
            sh.observe(int(parts[1]))
            out.append(f"o {sh.dfa_state}")
        elif parts[0] == "a":
            mask = sh.allowed()
            bits = sh.allowed_bits()
            assert mask.dtype == np.bool_ and mask.shape == (table.num_actions,)
            assert [bool((bits >> a) & 1) for a in range(table.num_actions)] == mask.tolist()
            out.append(f"a {bits}")
        elif parts[0] == "f":
            action, intervened, verdict = sh.filter(int(parts[1]))
            out.append(f"f {action} {int(intervened)} {verdict}")
        elif parts[0] == "v":
            out.append(f"v {sh.verdict()}")
        elif parts[0] == "r":
            sh.reset()
            out.append("r")
        elif parts[0] == "m":
            sh.monitor = parts[1] == "1"
            out.append("m")
    return out


def rust_replay(tmp_path: pathlib.Path, table: shield.Table, ops: list[str]) -> list[str]:
    table_path = tmp_path / "table.bin"
    ops_path = tmp_path / "ops.txt"
    table.save(table_path)
    ops_path.write_text("\n".join(ops) + "\n")
    done = subprocess.run(
        [REPLAY, str(table_path), str(ops_path)], capture_output=True, text=True, check=True
    )
    return done.stdout.splitlines()


def random_model(rng: random.Random) -> str:
    """A random JSON model (docs/model-formats.md) with labels p, q."""
    n = rng.randrange(2, 14)
    actions = ["a", "b", "c", "d"][: rng.randrange(1, 5)]
    transitions = []
    for _ in range(n):
        row = []
        for _ in actions:
            if rng.random() < 0.25:
                row.append(None)
                continue
            succ = rng.sample(range(n), rng.randrange(1, min(n, 3) + 1))
            w = [rng.randrange(1, 5) for _ in succ]
            row.append([[t, x / sum(w)] for t, x in zip(succ, w)])
        if all(c is None for c in row):
            row[0] = [[rng.randrange(n), 1.0]]
        transitions.append(row)
    labels = {
        "p": sorted(rng.sample(range(n), rng.randrange(0, n // 2 + 1))),
        "q": sorted(rng.sample(range(n), rng.randrange(0, n // 2 + 1))),
    }
    return json.dumps(
        {
            "states": n,
            "initial": [0],
            "actions": actions,
            "labels": labels,
            "transitions": transitions,
        }
    )


FORMULAS = ["G !p", "G(p -> X q)", "G !(p & q)", "G(p -> X !p)", "G !p & G(q -> X X !q)"]


def random_tables(count: int, seed: int):
    rng = random.Random(seed)
    made = 0
    while made < count:
        model = random_model(rng)
        formula = rng.choice(FORMULAS)
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # unsafe initial states are fine here
            table = shield.compile(model, formula, format="json")
        made += 1
        yield table


@needs_replay
def test_example_tables_decide_like_shield_core(example_tables, tmp_path):
    rng = random.Random(1)
    for name, (table, _) in example_tables.items():
        ops = random_ops(rng, table, 3000)
        assert python_replay(table, ops) == rust_replay(tmp_path, table, ops), name


@needs_replay
def test_random_tables_decide_like_shield_core(tmp_path):
    rng = random.Random(2)
    checked = 0
    for table in random_tables(60, seed=3):
        ops = random_ops(rng, table, 400)
        assert python_replay(table, ops) == rust_replay(tmp_path, table, ops)
        checked += 1
    assert checked == 60


def _masks_of(lines: list[str], k: int) -> list[list[bool]]:
    bits = [int(line.split()[1]) for line in lines if line.startswith("a ")]
    return [[bool((b >> a) & 1) for a in range(k)] for b in bits]


@needs_replay
def test_observe_many_is_a_sequence_of_observes(example_tables, tmp_path):
    rng = random.Random(4)
    tables = [t for t, _ in example_tables.values()] + list(random_tables(20, seed=5))
    for table in tables:
        states = [rng.randrange(table.num_states + 1) for _ in range(500)]
        sh = shield.Shield(table)
        masks = sh.observe_many(np.array(states))
        assert masks.shape == (len(states), table.num_actions)
        ops = []
        for s in states:
            ops += [f"o {s}", "a"]
        ops.append("f 0")
        rust = rust_replay(tmp_path, table, ops)
        assert masks.tolist() == _masks_of(rust, table.num_actions)
        # The shield is left after the last observation.
        action, intervened, verdict = sh.filter(0)
        assert rust[-1] == f"f {action} {int(intervened)} {verdict}"


@needs_replay
def test_vector_shield_runs_independent_shields(example_tables, tmp_path):
    rng = random.Random(6)
    for name, (table, _) in example_tables.items():
        n, steps = 7, 60
        vec = shield.VectorShield(table, n)
        states = [[rng.randrange(table.num_states) for _ in range(n)] for _ in range(steps)]
        props = [[rng.randrange(table.num_actions + 1) for _ in range(n)] for _ in range(steps)]
        masks, decisions = [], []
        for t in range(steps):
            if t == steps // 2:
                vec.reset(3)
            masks.append(vec.observe_many(np.array(states[t], dtype=np.int32)))
            decisions.append(vec.filter_many(props[t]))
        for i in range(n):
            ops = []
            for t in range(steps):
                if t == steps // 2 and i == 3:
                    ops.append("r")
                ops += [f"o {states[t][i]}", "a", f"f {props[t][i]}"]
            rust = rust_replay(tmp_path, table, ops)
            assert [m[i].tolist() for m in masks] == _masks_of(rust, table.num_actions), name
            rust_f = [line for line in rust if line.startswith("f ")]
            py_f = [
                f"f {d[0][i]} {int(d[1][i])} {shield.VERDICTS[d[2][i]]}" for d in decisions
            ]
            assert py_f == rust_f, name


def test_vector_shield_checks_lengths(example_tables):
    table, _ = example_tables["minipacman"]
    vec = shield.VectorShield(table, 3)
    with pytest.raises(ValueError, match="expected 3 values"):
        vec.observe_many([0, 1])
    with pytest.raises(ValueError):
        vec.reset(3)
