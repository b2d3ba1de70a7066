"""Compile safety shields and run them from Python with ``shield-core`` itself.

The table an agent trains behind is byte for byte the one the controller
loads, and every decision comes from the same Rust step
(``shield_core::Shield``):

>>> import shield
>>> table = shield.compile("examples/minipacman/minipacman.prism", "G !ghost")
>>> s = shield.Shield(table)
>>> s.observe_valuation([1, 1, 5, 5])   # px, py, gx, gy (table.variables)
>>> s.allowed()            # numpy bool mask over the table's actions
>>> s.filter(3)            # (action, intervened, verdict)

``shield.gym`` has the Gymnasium wrappers ``PreShield`` / ``PostShield``,
``shield.pettingzoo`` the ``ParallelShield``; ``shield.envs.ModelEnv`` is
a Gymnasium environment that simulates a model.
"""

from ._native import (
    VERDICTS,
    CompileError,
    Model,
    Shield,
    Table,
    TableError,
    VectorShield,
    compile,
    load_model,
)

__all__ = [
    "VERDICTS",
    "CompileError",
    "Model",
    "Shield",
    "Table",
    "TableError",
    "VectorShield",
    "compile",
    "load_model",
]
