"""The Python examples run and show what they claim."""

from __future__ import annotations

import importlib.util
import re
import sys

import pytest

from conftest import REPO

EXAMPLES = REPO / "python" / "examples"


def _load(name):
    sys.path.insert(0, str(EXAMPLES))
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_q_learning_has_no_violation_behind_the_shield(capsys):
    assert _load("q_learning").main(["--episodes", "60"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"violations: without shield (\d+), with shield (\d+)", out)
    assert m, out
    assert int(m.group(2)) == 0
    # Without the shield the same learner is caught while it explores.
    assert int(m.group(1)) > 0
    assert "mean return" in out


def test_maskable_ppo_runs_or_skips_visibly(capsys):
    code = _load("maskable_ppo").main(["--timesteps", "512", "--eval-episodes", "2"])
    out = capsys.readouterr().out
    if importlib.util.find_spec("sb3_contrib") is None:
        assert out.startswith("SKIP:") and code == 0
        pytest.skip(out.strip())
    else:
        assert "violations 0" in out and code == 0
