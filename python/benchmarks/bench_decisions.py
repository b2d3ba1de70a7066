"""Shield decisions per second from Python (docs/benchmarks/python.md).

A decision is one observed abstract state and the allowed-action mask of
the state entered. Measured on the MiniPacman example table
(examples/minipacman) with uniformly random valid states:

* `Shield.observe` + `Shield.allowed_bits`  (single calls, an int mask)
* `Shield.observe` + `Shield.allowed`       (single calls, a numpy mask)
* `Shield.observe` + `Shield.filter`        (single calls, post-shield)
* `VectorShield.observe_many`               (batched: N shields, one state each)
* `Shield.observe_many`                     (batched: one shield, a sequence)
* `PurePythonShield.step`                   (pure Python DFA step + mask lookup
                                             over the same table's arrays)

    python python/benchmarks/bench_decisions.py [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import pathlib
import platform
import time

import numpy as np

import shield
from shield.reference import PurePythonShield

REPO = pathlib.Path(__file__).resolve().parents[2]


def rate(fn, decisions_per_call: int, seconds: float) -> float:
    """Decisions per second of `fn` (median of 5 runs of about `seconds / 5`)."""
    fn()
    rates = []
    for _ in range(5):
        calls, start = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / 5:
                break
        rates.append(calls * decisions_per_call / elapsed)
    return float(np.median(rates))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0)
    args = parser.parse_args(argv)
    table = shield.compile(
        REPO / "examples/minipacman/minipacman.prism",
        "G !ghost",
        fallback=["stay", "left", "right", "up", "down"],
    )
    rng = np.random.default_rng(0)
    single = rng.integers(table.num_states, size=1000).tolist()
    sh = shield.Shield(table)

    def observe_bits():
        for s in single:
            sh.observe(s)
            sh.allowed_bits()

    def observe_mask():
        for s in single:
            sh.observe(s)
            sh.allowed()

    def observe_filter():
        for s in single:
            sh.observe(s)
            sh.filter(0)

    ref = PurePythonShield(table)

    def pure_python():
        for s in single:
            ref.step(s)

    results = [
        ("Shield.observe + allowed_bits (single)", rate(observe_bits, len(single), args.seconds)),
        ("Shield.observe + allowed (single, numpy mask)", rate(observe_mask, len(single), args.seconds)),
        ("Shield.observe + filter (single)", rate(observe_filter, len(single), args.seconds)),
    ]
    for n in (64, 1024, 65536):
        vec = shield.VectorShield(table, n)
        states = rng.integers(table.num_states, size=n)
        results.append(
            (f"VectorShield.observe_many, {n} envs (batched)", rate(lambda: vec.observe_many(states), n, args.seconds))
        )
    seq = rng.integers(table.num_states, size=1_000_000)
    results.append(
        ("Shield.observe_many, 10^6 states (batched)", rate(lambda: sh.observe_many(seq), len(seq), args.seconds))
    )
    results.append(("pure-Python DFA + mask step (single)", rate(pure_python, len(single), args.seconds)))
    print(f"table: minipacman, {table.num_states} states, {table.num_actions} actions; "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print("| calls | decisions/s |")
    print("|---|---:|")
    for name, r in results:
        print(f"| {name} | {r:,.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
