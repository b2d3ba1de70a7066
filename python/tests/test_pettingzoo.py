"""PettingZoo: ParallelShield with the tables of `shieldc multi compile`
(decentralised per-agent tables and the centralised joint table)."""

from __future__ import annotations

import os
import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import shield
from shield.pettingzoo import ParallelShield
from conftest import REPO

sys.path.insert(0, str(REPO / "python" / "examples"))
from game_env import JsonGameEnv  # noqa: E402

SHIELDC = os.environ.get("SHIELD_SHIELDC")
GAME = REPO / "examples/coordination/coordination.json"


@pytest.fixture(scope="module")
def multi_tables(tmp_path_factory):
    if not (SHIELDC and pathlib.Path(SHIELDC).is_file()):
        pytest.skip("SKIP: SHIELD_SHIELDC (shieldc) not built; `cargo xtask python` builds it")
    out = tmp_path_factory.mktemp("coord")
    subprocess.run(
        [SHIELDC, "multi", "compile", str(GAME), "--avoid", "crash", "-o", str(out), "--centralised"],
        check=True,
        capture_output=True,
    )
    agents = {a: shield.Table.load(out / f"{a}.shield") for a in ("A", "B")}
    return agents, shield.Table.load(out / "coalition.shield")


def test_tables_are_the_multi_tables(multi_tables):
    agents, joint = multi_tables
    assert agents["A"].agent == (0, 2, "A") and agents["B"].agent == (1, 2, "B")
    assert joint.agent is None and joint.action_names == ["L|L", "L|R", "R|L", "R|R"]


@pytest.mark.parametrize("kind", ["decentralised", "centralised"])
def test_parallel_api(multi_tables, kind):
    agents, joint = multi_tables
    tables = agents if kind == "decentralised" else joint
    parallel_api_test(ParallelShield(JsonGameEnv(GAME), tables), num_cycles=200)


def test_decentralised_masks_are_each_agents_table(multi_tables):
    agents, _ = multi_tables
    env = ParallelShield(JsonGameEnv(GAME), agents)
    obs, infos = env.reset(seed=0)
    for a in ("A", "B"):
        ref = shield.Shield(agents[a])
        ref.observe_valuation([obs[a]])
        assert infos[a]["action_mask"].tolist() == ref.allowed().tolist()
    # The safe rectangle in `approach` is {L} x {L} (examples/coordination).
    assert infos["A"]["action_mask"].tolist() == [True, False]
    assert infos["B"]["action_mask"].tolist() == [True, False]


@pytest.mark.parametrize("kind", ["decentralised", "centralised"])
def test_random_agents_never_crash_behind_the_shield(multi_tables, kind):
    agents, joint = multi_tables
    tables = agents if kind == "decentralised" else joint
    env = ParallelShield(JsonGameEnv(GAME, max_cycles=100), tables)
    rng = np.random.default_rng(5)
    crashes, steps = 0, 0
    obs, _ = env.reset(seed=1)
    while steps < 20_000:
        actions = {a: int(rng.integers(2)) for a in env.agents}
        obs, _, terms, truncs, infos = env.step(actions)
        steps += 1
        crashes += sum(info.get("bad", False) for info in infos.values())
        if not env.agents:
            obs, _ = env.reset()
    assert crashes == 0 and env.interventions > 0


def test_unshielded_random_agents_crash():
    env = JsonGameEnv(GAME, max_cycles=100)
    rng = np.random.default_rng(5)
    env.reset(seed=1)
    crashes = 0
    for _ in range(2000):
        _, _, _, _, infos = env.step({a: int(rng.integers(2)) for a in env.agents})
        crashes += any(i["bad"] for i in infos.values())
        if not env.agents:
            env.reset()
    assert crashes > 0


def test_parallel_shield_pickles(multi_tables):
    agents, joint = multi_tables
    for tables in (agents, joint):
        env = ParallelShield(JsonGameEnv(GAME), tables)
        clone = pickle.loads(pickle.dumps(env))
        a, b = env.reset(seed=3), clone.reset(seed=3)
        assert a[0] == b[0]
        for agent in a[1]:
            assert a[1][agent]["action_mask"].tolist() == b[1][agent]["action_mask"].tolist()
