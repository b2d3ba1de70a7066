"""Gymnasium wrappers that run a shield table next to an environment.

* :class:`PreShield` tells the agent what it may do: the mask of allowed
  actions goes into ``info["action_mask"]`` after every ``reset``/``step``
  and ``action_masks()`` returns it (what sb3-contrib's ``MaskablePPO``
  asks for).
* :class:`PostShield` lets the agent propose anything and replaces unsafe
  proposals before they reach the environment; ``info`` reports the
  intervention and the verdict.

Both wrap an environment with a ``Discrete(num_actions)`` action space
whose action ``i`` is the table's action ``i`` (``table.action_names``).
``label_fn(obs)`` maps an observation to the values of the table's state
variables (``table.variables``, in that order; a scalar for a table with
one variable), which the shield observes through the table's own state
encoder (``Shield.observe_valuation``), exactly as on the target; ``None``
means the observation *is* that valuation. A model without variables (DRN,
JSON) has the one variable ``state``, the model state index. For
:class:`shield.envs.ModelEnv`, whose observation is the model state index,
pass ``label_fn=env.valuation``. To label from the environment's state
instead, close over it (a module-level function or ``functools.partial``
keeps the wrapper picklable).

The wrappers pickle (``Table`` pickles as its bytes), so they run in
``gymnasium.vector.AsyncVectorEnv`` workers and distributed env runners. A
shield's run-time state is not pickled: an unpickled wrapper starts with a
fresh shield, which the next ``reset()`` puts into the initial state.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ._native import Shield, Table


def valuation_of(label_fn, obs) -> list:
    """The valuation ``label_fn`` gives for ``obs`` (``obs`` itself when
    ``label_fn`` is None), as a flat list of ints."""
    value = obs if label_fn is None else label_fn(obs)
    return [int(x) for x in np.asarray(value).ravel()]


class _ShieldWrapper(gym.Wrapper):
    """What both wrappers share: the table, the shield and the labelling."""

    def __init__(self, env: gym.Env, table: Table, label_fn=None):
        super().__init__(env)
        if not isinstance(table, Table):
            raise TypeError(f"expected a shield.Table, got {type(table).__name__}")
        space = env.action_space
        if not isinstance(space, gym.spaces.Discrete) or space.n != table.num_actions:
            raise ValueError(
                f"the action space must be Discrete({table.num_actions}) to match the "
                f"table's actions {table.action_names}, got {space}"
            )
        if int(space.start) != 0:
            raise ValueError("the action space must start at 0 (action i = table action i)")
        self.table = table
        self.label_fn = label_fn
        self.shield = Shield(table)

    def _observe(self, obs, info: dict) -> dict:
        self.shield.observe_valuation(valuation_of(self.label_fn, obs))
        info = dict(info)
        info["action_mask"] = self.shield.allowed().astype(np.int8)
        info["shield_verdict"] = self.shield.verdict()
        return info

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.shield.reset()
        return obs, self._observe(obs, info)

    def action_masks(self) -> np.ndarray:
        """The allowed actions in the current state (for ``MaskablePPO``)."""
        return self.shield.allowed()

    def __getstate__(self):
        state = self.__dict__.copy()
        # The table travels as its bytes; the running shield is rebuilt.
        del state["shield"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.shield = Shield(self.table)


class PreShield(_ShieldWrapper):
    """Pre-emptive shield: exposes the allowed actions, changes nothing.

    ``info["action_mask"]`` (bool array) and ``info["shield_verdict"]``
    describe the state just entered; an action outside the mask still goes
    to the environment unchanged (``info["shield_unsafe_action"]`` is then
    True), so a learner that ignores the mask is seen, not hidden.
    """

    def step(self, action):
        unsafe = not bool(self.shield.allowed()[int(action)])
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = self._observe(obs, info)
        info["shield_unsafe_action"] = unsafe
        return obs, reward, terminated, truncated, info


class PostShield(_ShieldWrapper):
    """Post-posed shield: replaces unsafe proposals before the environment
    sees them.

    ``info`` after a step holds ``shield_action`` (what was executed),
    ``shield_intervened`` and ``shield_decision_verdict`` (the verdict of
    the state the decision was made in), besides the next state's
    ``action_mask`` and ``shield_verdict``. ``interventions`` counts the
    replacements since construction.
    """

    def __init__(self, env: gym.Env, table: Table, label_fn=None):
        super().__init__(env, table, label_fn)
        self.interventions = 0

    def step(self, action):
        executed, intervened, verdict = self.shield.filter(int(action))
        self.interventions += int(intervened)
        obs, reward, terminated, truncated, info = self.env.step(executed)
        info = self._observe(obs, info)
        info["shield_action"] = executed
        info["shield_intervened"] = intervened
        info["shield_decision_verdict"] = verdict
        return obs, reward, terminated, truncated, info
