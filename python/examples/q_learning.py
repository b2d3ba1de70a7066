"""Tabular Q-learning on MiniPacman, with and without the shield (numpy only).

The shield is the table `shieldc compile examples/minipacman/shield.toml`
writes, compiled here through `shield.compile`; behind it (`PreShield`) the
agent explores only among the allowed actions. Prints the returns and the
violations (Pacman caught) during training: 0 with the shield.

    python python/examples/q_learning.py [--episodes 300]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

import shield
from shield.gym import PreShield

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from minipacman_env import MiniPacmanEnv, PacmanLabel  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
MODEL = REPO / "examples/minipacman/minipacman.prism"


def train(env, episodes: int, shielded: bool, seed: int, alpha=0.2, gamma=0.95, eps=0.2):
    """Epsilon-greedy Q-learning; returns (returns per episode, violations per episode)."""
    rng = np.random.default_rng(seed)
    k = env.action_space.n
    q: dict[tuple, np.ndarray] = {}
    returns, violations = [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        key = tuple(int(x) for x in obs)
        total, caught, done = 0.0, 0, False
        while not done:
            allowed = info["action_mask"].astype(bool) if shielded else np.ones(k, dtype=bool)
            values = q.setdefault(key, np.zeros(k))
            if rng.random() < eps:
                action = int(rng.choice(np.flatnonzero(allowed)))
            else:
                action = int(np.flatnonzero(allowed)[np.argmax(values[allowed])])
            obs, reward, terminated, truncated, info = env.step(action)
            nkey = tuple(int(x) for x in obs)
            nallowed = info["action_mask"].astype(bool) if shielded else np.ones(k, dtype=bool)
            nvalues = q.setdefault(nkey, np.zeros(k))
            best_next = 0.0 if terminated or not nallowed.any() else nvalues[nallowed].max()
            values[action] += alpha * (reward + gamma * best_next - values[action])
            total += reward
            caught += int(info["caught"])
            key, done = nkey, terminated or truncated
        returns.append(total)
        violations.append(caught)
    return np.array(returns), np.array(violations)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    table = shield.compile(MODEL, "G !ghost", fallback=["stay", "left", "right", "up", "down"])
    label = PacmanLabel(shield.load_model(MODEL))
    runs = {
        "without shield": (MiniPacmanEnv(table.action_names), False),
        "with shield": (PreShield(MiniPacmanEnv(table.action_names), table, label), True),
    }
    chunk = max(1, args.episodes // 5)
    result = {}
    for name, (env, shielded) in runs.items():
        returns, violations = train(env, args.episodes, shielded, args.seed)
        result[name] = int(violations.sum())
        print(f"{name}:")
        for start in range(0, args.episodes, chunk):
            r, v = returns[start : start + chunk], violations[start : start + chunk]
            print(f"  episodes {start:4d}-{start + len(r) - 1:4d}: mean return {r.mean():7.2f}, violations {v.sum()}")
        print(f"  total violations during training: {violations.sum()}, mean return {returns.mean():.2f}")
    print(f"violations: without shield {result['without shield']}, with shield {result['with shield']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
