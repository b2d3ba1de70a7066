"""PettingZoo: shields for parallel multi-agent environments.

``ParallelShield(env, tables, label_fn=None)`` runs the tables of
``shieldc multi compile`` next to a ``pettingzoo.ParallelEnv``:

* **decentralised** (``tables`` a dict agent -> ``Table``, the per-agent
  ``<agent>.shield`` files): every agent gets its own mask in
  ``infos[agent]["action_mask"]``; the masks form a safe rectangle, so
  agents choosing independently inside their masks are safe. ``step``
  also filters each agent's proposal through its own table (post-shield).
* **centralised** (``tables`` one ``Table``, ``coalition.shield``): its
  actions are joint tuples named ``a|b|...`` (first agent slowest). ``step``
  filters the joint proposal and executes the replacement, so safety does
  not depend on the agents; ``infos[agent]["joint_action_mask"]`` is the
  joint mask and ``infos[agent]["action_mask"]`` its projection on the
  agent (informative only: a projection need not be a safe rectangle).

Agent ``i``'s action ``j`` is its table's action ``j`` (decentralised) or
its ``j``-th action name in the joint names (centralised). ``label_fn(obs)``
maps the dict of observations to the values of the tables' state variables
(``Table.variables``: the game's variables, or the one variable ``state``,
the game state index, for a JSON game), which every shield observes through
its table's encoder; ``None`` uses the first agent's observation as that
valuation. A step where
an agent has left the game keeps the others shielded.
"""

from __future__ import annotations

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from ._native import Shield, Table


class ParallelShield(BaseParallelWrapper):
    """Shields a ``ParallelEnv`` with per-agent or joint tables."""

    def __init__(self, env, tables, label_fn=None):
        super().__init__(env)
        self.label_fn = label_fn
        self.interventions = 0
        if isinstance(tables, Table):
            self.centralised = True
            self.tables = tables
            self._setup_joint(tables)
        else:
            self.centralised = False
            self.tables = dict(tables)
            missing = [a for a in env.possible_agents if a not in self.tables]
            if missing:
                raise ValueError(f"no table for agents {missing}")
        self._make_shields()

    def _setup_joint(self, table: Table):
        agents = list(self.env.possible_agents)
        tuples = [tuple(name.split("|")) for name in table.action_names]
        if any(len(t) != len(agents) for t in tuples):
            raise ValueError(
                f"the joint table's actions {table.action_names} are not tuples over {agents}"
            )
        self.agent_actions = {}
        for i, agent in enumerate(agents):
            names = []
            for t in tuples:
                if t[i] not in names:
                    names.append(t[i])
            self.agent_actions[agent] = names
        self._joint_index = {t: j for j, t in enumerate(tuples)}
        self._joint_of = tuples

    def _make_shields(self):
        if self.centralised:
            self.shields = {None: Shield(self.tables)}
        else:
            self.shields = {a: Shield(t) for a, t in self.tables.items()}

    def _valuation(self, observations) -> list:
        if self.label_fn is not None:
            value = self.label_fn(observations)
        else:
            value = next(iter(observations.values()))
        return [int(x) for x in np.asarray(value).ravel()]

    def _observe(self, observations, infos):
        values = self._valuation(observations)
        for sh in self.shields.values():
            sh.observe_valuation(values)
        infos = {a: dict(infos.get(a, {})) for a in observations}
        if self.centralised:
            joint = self.shields[None].allowed()
            for i, agent in enumerate(self.env.possible_agents):
                if agent not in infos:
                    continue
                names = self.agent_actions[agent]
                proj = np.zeros(len(names), dtype=bool)
                for j, t in enumerate(self._joint_of):
                    if joint[j]:
                        proj[names.index(t[i])] = True
                infos[agent]["joint_action_mask"] = joint.astype(np.int8)
                infos[agent]["action_mask"] = proj.astype(np.int8)
                infos[agent]["shield_verdict"] = self.shields[None].verdict()
        else:
            for agent in infos:
                infos[agent]["action_mask"] = self.shields[agent].allowed().astype(np.int8)
                infos[agent]["shield_verdict"] = self.shields[agent].verdict()
        return infos

    def reset(self, seed=None, options=None):
        observations, infos = self.env.reset(seed=seed, options=options)
        for sh in self.shields.values():
            sh.reset()
        return observations, self._observe(observations, infos)

    def action_masks(self, agent) -> np.ndarray:
        """The current mask of ``agent`` (projection for a joint table)."""
        if self.centralised:
            raise TypeError("a centralised table has a joint mask: shields[None].allowed()")
        return self.shields[agent].allowed()

    def _filter(self, actions):
        """The executed actions and, per agent, whether its action changed."""
        if not self.centralised:
            executed, changed = {}, {}
            for agent, a in actions.items():
                b, intervened, _ = self.shields[agent].filter(int(a))
                executed[agent], changed[agent] = b, intervened
            return executed, changed
        agents = [a for a in self.env.possible_agents if a in actions]
        if len(agents) != len(self.env.possible_agents):
            # A joint table needs every agent's action.
            return dict(actions), {a: False for a in actions}
        names = tuple(self.agent_actions[a][int(actions[a])] for a in agents)
        joint, _, _ = self.shields[None].filter(self._joint_index[names])
        chosen = self._joint_of[joint]
        executed = {a: self.agent_actions[a].index(chosen[i]) for i, a in enumerate(agents)}
        return executed, {a: executed[a] != int(actions[a]) for a in agents}

    def step(self, actions):
        executed, changed = self._filter(actions)
        self.interventions += int(any(changed.values()))
        observations, rewards, terms, truncs, infos = self.env.step(executed)
        infos = self._observe(observations, infos) if observations else infos
        for agent in infos:
            if agent in executed:
                infos[agent]["shield_action"] = executed[agent]
                infos[agent]["shield_intervened"] = changed[agent]
        return observations, rewards, terms, truncs, infos

    def __getstate__(self):
        state = self.__dict__.copy()
        del state["shields"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._make_shields()
