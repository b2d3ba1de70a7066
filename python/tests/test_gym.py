"""Gymnasium wrappers: API checks, pickling, vector envs, and 10^5
shielded random steps on every example environment without a violation."""

from __future__ import annotations

import functools
import pickle
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import shield
from shield.envs import ModelEnv
from shield.gym import PostShield, PreShield
from shield.reference import PurePythonShield
from conftest import EXAMPLES, REPO, example_spec

sys.path.insert(0, str(REPO / "python" / "examples"))
from minipacman_env import MiniPacmanEnv, PacmanLabel  # noqa: E402

PACMAN_MODEL = REPO / "examples/minipacman/minipacman.prism"

# The label whose states the example's formula forbids outright (G !label).
BAD_LABELS = {
    "acc": ["collision"],
    "drone": ["outside"],
    "minipacman": ["ghost"],
    "four_state": ["bad"],
    "product": [],
}


@pytest.fixture(scope="module")
def pacman():
    table = shield.compile(PACMAN_MODEL, "G !ghost", fallback=["stay", "left", "right", "up", "down"])
    return table, PacmanLabel(shield.load_model(PACMAN_MODEL))


def make_pacman(table, label, wrapper=PreShield):
    return wrapper(MiniPacmanEnv(table.action_names), table, label)


def test_wrappers_pass_check_env(pacman):
    table, label = pacman
    for wrapper in (PreShield, PostShield):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(make_pacman(table, label, wrapper), skip_render_check=True)
    model = shield.load_model(REPO / "examples/seed/four_state.json")
    four = shield.compile(REPO / "examples/seed/four_state.json", "G !bad")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        menv = ModelEnv(model, four.action_names, ["bad"])
        check_env(PostShield(menv, four, menv.valuation), skip_render_check=True)


def test_pre_shield_reports_the_mask(pacman):
    table, label = pacman
    env = make_pacman(table, label)
    obs, info = env.reset(seed=0)
    ref = shield.Shield(table)
    ref.observe_valuation(label(obs))
    assert info["action_mask"].tolist() == ref.allowed().tolist()
    assert env.action_masks().tolist() == ref.allowed().tolist()
    assert info["shield_verdict"] == "safe"
    for _ in range(50):
        allowed = np.flatnonzero(env.action_masks())
        obs, _, term, trunc, info = env.step(int(allowed[0]))
        ref.observe_valuation(label(obs))
        assert info["action_mask"].tolist() == ref.allowed().tolist()
        assert info["shield_unsafe_action"] is False
        if term or trunc:
            break


def test_post_shield_replaces_unsafe_actions(pacman):
    table, label = pacman
    env = make_pacman(table, label, PostShield)
    obs, info = env.reset(seed=1)
    replaced = 0
    rng = np.random.default_rng(0)
    for _ in range(2000):
        mask = info["action_mask"]
        proposal = int(rng.integers(table.num_actions))
        obs, _, term, trunc, info = env.step(proposal)
        assert mask[info["shield_action"]], "the executed action is allowed"
        assert info["shield_intervened"] == (not mask[proposal])
        replaced += info["shield_intervened"]
        assert not info["caught"]
        if term or trunc:
            obs, info = env.reset()
    assert replaced > 0 and env.interventions == replaced


def test_wrappers_pickle(pacman):
    table, label = pacman
    for wrapper in (PreShield, PostShield):
        env = make_pacman(table, label, wrapper)
        env.reset(seed=3)
        clone = pickle.loads(pickle.dumps(env))
        assert clone.table == table and clone.table.to_bytes() == table.to_bytes()
        a = env.reset(seed=5)
        b = clone.reset(seed=5)
        assert np.array_equal(a[0], b[0])
        assert a[1]["action_mask"].tolist() == b[1]["action_mask"].tolist()
        for _ in range(20):
            act = int(np.flatnonzero(env.action_masks())[-1])
            ra, rb = env.step(act), clone.step(act)
            assert np.array_equal(ra[0], rb[0])
            assert ra[4]["action_mask"].tolist() == rb[4]["action_mask"].tolist()


def _random_allowed(masks: np.ndarray, rng) -> np.ndarray:
    return np.array([rng.choice(np.flatnonzero(m)) for m in masks])


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_env_of_four_shielded_envs(pacman, vector):
    table, label = pacman
    fns = [functools.partial(make_pacman, table, label) for _ in range(4)]
    cls = gym.vector.AsyncVectorEnv if vector == "async" else gym.vector.SyncVectorEnv
    envs = cls(fns)
    try:
        obs, info = envs.reset(seed=7)
        rng = np.random.default_rng(1)
        caught = 0
        for _ in range(300):
            masks = info["action_mask"]
            assert masks.shape == (4, table.num_actions)
            # The masks the workers send equal the workers' action_masks().
            assert np.array_equal(np.stack(envs.call("action_masks")), masks)
            obs, _, term, trunc, info = envs.step(_random_allowed(masks, rng))
            caught += int(np.sum(info.get("caught", np.zeros(4, bool)) & info.get("_caught", True)))
        assert caught == 0
    finally:
        envs.close()


def _violations_in_random_steps(env, table, steps, seed, bad_labels_of_state):
    """Runs `steps` shielded random steps; returns (label hits, DFA bad
    prefixes) seen by monitors that do not run shield-core. `table` is the
    monitor's table, indexed by model states (`quotient="off"`): it reads
    the env's observation, the model state index, without any encoder."""
    rng = np.random.default_rng(seed)
    monitor = PurePythonShield(table)
    obs, info = env.reset(seed=seed)
    monitor.reset()
    monitor.observe(int(obs))
    label_hits = int(bad_labels_of_state[int(obs)])
    dfa_bad = int(monitor.bad_prefix_seen())
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(int(rng.integers(table.num_actions)))
        monitor.observe(int(obs))
        label_hits += int(bad_labels_of_state[int(obs)])
        dfa_bad += int(monitor.bad_prefix_seen())
        if term or trunc:
            obs, info = env.reset()
            monitor.reset()
            monitor.observe(int(obs))
    return label_hits, dfa_bad


@pytest.mark.parametrize("name,toml", EXAMPLES)
def test_100k_shielded_random_steps_never_violate(name, toml):
    # Qualitative shields (a probabilistic one, `risk`, allows violations
    # with small probability by design).
    spec = example_spec(toml, qualitative=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            table = shield.compile(**spec)
        except RuntimeWarning as w:
            pytest.skip(f"SKIP: {name}: the qualitative shield has no safe initial state ({w})")
    by_states = shield.compile(**{**spec, "quotient": "off"})
    assert by_states.num_states == shield.load_model(spec["model"], consts=spec.get("consts")).num_states
    model = shield.load_model(spec["model"], consts=spec.get("consts"))
    bad = np.zeros(model.num_states, dtype=bool)
    for label in BAD_LABELS[name]:
        bad |= model.label(label)
    # The shield runs the default table (rows are classes of model states,
    # reached through its encoder from the state's valuation).
    menv = ModelEnv(model, table.action_names, BAD_LABELS[name])
    env = PostShield(menv, table, menv.valuation)
    hits, dfa_bad = _violations_in_random_steps(env, by_states, 100_000, 11, bad)
    assert (hits, dfa_bad) == (0, 0), name
    if name == "minipacman":
        assert env.interventions > 0


def test_unshielded_random_steps_do_violate():
    """The monitors of the test above can fail: without the shield the same
    walk on MiniPacman is caught."""
    table = shield.compile(PACMAN_MODEL, "G !ghost", quotient="off")
    model = shield.load_model(PACMAN_MODEL)
    monitor_only = shield.compile(PACMAN_MODEL, "G !ghost")
    env = ModelEnv(model, table.action_names, ["ghost"])

    class Unshielded(PostShield):
        def step(self, action):
            return self.env.step(action)

    hits, dfa_bad = _violations_in_random_steps(
        Unshielded(env, monitor_only, env.valuation), table, 5_000, 12, model.label("ghost")
    )
    assert hits > 0 and dfa_bad > 0


def test_100k_shielded_random_steps_on_the_grid_env(pacman):
    table, label = pacman
    env = make_pacman(table, label, PostShield)
    env.reset(seed=2)
    rng = np.random.default_rng(3)
    caught = 0
    for _ in range(100_000):
        _, _, term, trunc, info = env.step(int(rng.integers(table.num_actions)))
        caught += info["caught"]
        if term or trunc:
            env.reset()
    assert caught == 0 and env.interventions > 0


def test_wrappers_check_the_action_space(pacman):
    table, label = pacman
    with pytest.raises(ValueError, match="Discrete"):
        PreShield(gym.make("CartPole-v1"), table, label)
