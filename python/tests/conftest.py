"""Shared fixtures: the repository's example models and their tables."""

from __future__ import annotations

import os
import pathlib

import pytest

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib

import shield

REPO = pathlib.Path(os.environ.get("SHIELD_REPO", pathlib.Path(__file__).resolve().parents[2]))

# (name, shield.toml) of every single-agent example. The CAN binding of
# `acc` is left out (it needs the shared DBC files and makes the table
# indexed by quotient classes instead of model states).
EXAMPLES = [
    ("acc", "examples/acc/shield.toml"),
    ("drone", "examples/drone/shield.toml"),
    ("minipacman", "examples/minipacman/shield.toml"),
    ("four_state", "examples/seed/four_state.toml"),
    ("product", "examples/seed/product.toml"),
]

# shield.toml keys -> shield.compile keywords
_KEYS = {
    "formula": "formula",
    "risk": "risk",
    "relative": "relative",
    "horizon": "horizon",
    "precision": "precision",
    "fallback": "fallback",
    "fail-safe": "fail_safe",
    "runtime-threshold": "runtime_threshold",
    "fix-deadlocks": "fix_deadlocks",
    "quotient": "quotient",
}


def example_spec(toml_path: str, qualitative: bool = False) -> dict:
    """`shield.compile` keywords equal to the settings of a shield.toml."""
    path = REPO / toml_path
    cfg = tomllib.loads(path.read_text())
    spec = {"model": str(path.parent / cfg["model"])}
    for key, kw in _KEYS.items():
        if key in cfg:
            spec[kw] = cfg[key]
    if "const" in cfg:
        spec["consts"] = dict(cfg["const"])
    if qualitative:
        for kw in ("risk", "relative", "horizon", "precision"):
            spec.pop(kw, None)
    return spec


@pytest.fixture(scope="session")
def example_tables():
    """name -> (Table, compile keywords) for every example."""
    out = {}
    for name, toml in EXAMPLES:
        spec = example_spec(toml)
        out[name] = (shield.compile(**spec), spec)
    return out
