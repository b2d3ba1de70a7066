"""A pure-Python shield step, for comparison only.

``PurePythonShield`` reads a table's DFA and masks (``Table.arrays()``) and
steps them in Python the way a user without this package would (a DFA
transition per observation, then a mask lookup). The benchmark
(``benchmarks/bench_decisions.py``) measures it against ``shield.Shield``;
the tests use its bad-prefix flag as a monitor that does not run
``shield-core``. It does not implement the fallback order, monitor mode or
the out-of-model handling of ``shield-core``.
"""

from __future__ import annotations

from ._native import Table


class PurePythonShield:
    """DFA-plus-mask step over plain Python lists."""

    def __init__(self, table: Table):
        a = table.arrays()
        self.state_class = a["state_class"].tolist()
        self.delta = a["delta"].tolist()
        self.dfa_bad = a["dfa_bad"].tolist()
        self.product_mask = a["product_mask"].tolist()
        self.masks = a["masks"].tolist()
        self.k = table.num_actions
        self.initial = a["dfa_initial"]
        self.q = self.initial

    def reset(self):
        self.q = self.initial

    def observe(self, s: int):
        self.q = self.delta[self.q][self.state_class[s]]

    def bad_prefix_seen(self) -> bool:
        return self.dfa_bad[self.q]

    def step(self, s: int) -> list:
        """Observe ``s`` and return the mask (list of bools) of the state entered."""
        self.q = q = self.delta[self.q][self.state_class[s]]
        if self.dfa_bad[q]:
            return [False] * self.k
        bits = self.masks[self.product_mask[s][q]]
        return [(bits >> a) & 1 == 1 for a in range(self.k)]
