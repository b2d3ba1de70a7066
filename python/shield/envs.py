"""A Gymnasium environment that simulates a model (``shield.Model``).

``ModelEnv(model, action_names)`` samples the model's own transition
probabilities: the observation is the model state index, and
``env.valuation(state)`` its values of the model's variables (what a
shield observes: ``PostShield(env, table, env.valuation)``), action ``i``
is the model action called ``action_names[i]`` (pass a table's
``action_names`` so that env actions are table actions). An action that is
not enabled in the current state leaves the state unchanged (no model
transition happens; ``info["enabled"]`` is False): the shields never allow
one, since masks hold only enabled actions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ._native import Model


class ModelEnv(gym.Env):
    """Random simulation of a labelled MDP.

    ``reward`` is ``-1`` when the state entered has one of ``bad_labels``
    and ``0`` otherwise; an episode ends (``terminated``) in a state
    without choices and is truncated after ``max_steps``.
    """

    metadata = {"render_modes": []}

    def __init__(self, model: Model, action_names, bad_labels=(), max_steps: int = 100):
        arrays = model.arrays()
        self._state_choices = arrays["state_choices"]
        self._choice_action = arrays["choice_action"]
        self._choice_trans = arrays["choice_trans"]
        self._succ = arrays["succ"]
        self._prob = arrays["prob"]
        names = list(model.action_names)
        self.action_names = list(action_names)
        missing = [a for a in self.action_names if a not in names]
        if missing:
            raise ValueError(f"the model has no actions {missing}")
        # env action i -> model action index
        self._model_action = np.array([names.index(a) for a in self.action_names])
        n = model.num_states
        self._bad = np.zeros(n, dtype=bool)
        for label in bad_labels:
            self._bad |= model.label(label)
        # The valuation of every state: the model's variables, or the one
        # variable `state` (the index) when the model has none.
        vals = model.valuations
        self._valuations = vals if vals is not None and vals.shape[1] > 0 else None
        self._initial = list(model.initial)
        self.max_steps = max_steps
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(len(self.action_names))
        self.state = self._initial[0]
        self._steps = 0

    def valuation(self, state) -> list:
        """The values of the model's variables in model state ``state``
        (``[state]`` for a model without variables)."""
        state = int(np.asarray(state).item())
        if self._valuations is None:
            return [state]
        return [int(x) for x in self._valuations[state]]

    def _choice(self, state: int, action: int):
        lo, hi = self._state_choices[state], self._state_choices[state + 1]
        for c in range(lo, hi):
            if self._choice_action[c] == self._model_action[action]:
                return c
        return None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = int(self._initial[self.np_random.integers(len(self._initial))])
        self._steps = 0
        return self.state, {}

    def step(self, action):
        action = int(action)
        c = self._choice(self.state, action)
        if c is not None:
            lo, hi = self._choice_trans[c], self._choice_trans[c + 1]
            probs = self._prob[lo:hi]
            t = lo + int(self.np_random.choice(hi - lo, p=probs / probs.sum()))
            self.state = int(self._succ[t])
        self._steps += 1
        terminated = self._state_choices[self.state] == self._state_choices[self.state + 1]
        truncated = self._steps >= self.max_steps
        reward = -1.0 if self._bad[self.state] else 0.0
        return self.state, reward, bool(terminated), truncated, {"enabled": c is not None}
