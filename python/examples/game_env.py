"""A PettingZoo ParallelEnv that plays a game in the JSON joint-action
format of `shieldc multi` (docs/multi-agent.md), e.g.
`examples/coordination/coordination.json`.

Every agent observes the game state index (position in the file's
`states` list, the abstract state of the tables `shieldc multi compile`
writes for the file when the ids are `0..n` in order, as in the examples).
Agent `i`'s action `j` is its `j`-th action name. Entering a state with one
of `bad_labels` gives every agent -1 and ends the episode; otherwise the
reward is 0 and episodes are truncated after `max_cycles`.
"""

from __future__ import annotations

import functools
import json

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv


class JsonGameEnv(ParallelEnv):
    metadata = {"name": "json_game_v0", "render_modes": []}

    def __init__(self, path, bad_labels=("crash",), max_cycles: int = 50):
        with open(path) as f:
            game = json.load(f)
        self.possible_agents = [a["name"] for a in game["agents"]]
        self._actions = {a["name"]: a["actions"] for a in game["agents"]}
        self._index = {s["id"]: i for i, s in enumerate(game["states"])}
        self._states = game["states"]
        self._initial = [self._index[i] for i in game["initial"]]
        self._bad = [bool(set(s.get("labels", [])) & set(bad_labels)) for s in self._states]
        self.max_cycles = max_cycles
        self.agents = []
        self.state_index = self._initial[0]
        self._rng = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return gymnasium.spaces.Discrete(len(self._states))

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return gymnasium.spaces.Discrete(len(self._actions[agent]))

    def _dist(self, to):
        if isinstance(to, list):
            return [self._index[t] for t, _ in to], [p for _, p in to]
        return [self._index[to]], [1.0]

    def _observations(self):
        return {a: self.state_index for a in self.agents}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.state_index = self._initial[int(self._rng.integers(len(self._initial)))]
        self.cycles = 0
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions):
        state = self._states[self.state_index]
        joint = [self._actions[a][int(actions[a])] for a in self.possible_agents]
        to = state.get("otherwise")
        for t in state.get("transitions", []):
            if t["joint"] == joint:
                to = t["to"]
        targets, probs = self._dist(to)
        self.state_index = targets[int(self._rng.choice(len(targets), p=probs))]
        self.cycles += 1
        bad = self._bad[self.state_index]
        rewards = {a: (-1.0 if bad else 0.0) for a in self.agents}
        terms = {a: bad for a in self.agents}
        truncs = {a: self.cycles >= self.max_cycles for a in self.agents}
        obs = self._observations()
        infos = {a: {"bad": bad} for a in self.agents}
        if bad or self.cycles >= self.max_cycles:
            self.agents = []
        return obs, rewards, terms, truncs, infos
