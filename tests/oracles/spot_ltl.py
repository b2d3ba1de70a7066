#!/usr/bin/env python3
"""Differential test of `shieldc monitor` against Spot.

For random formulas from `spot.randltl` that Spot classifies as safety
(`spot.mp_class(f) in 'SB'`), it checks that

* shieldc accepts every one of them (its safety decision is exact);
* our DFA (JSON export) has the same language as Spot's minimised monitor
  completed with one bad sink, checked by exploring the product of the two
  automata over all letters (bad in ours iff Spot is in the sink);
* our DFA has exactly as many states as that completed Spot monitor (both
  are minimal, so this checks minimality);
* our HOA export, read back by Spot, is equivalent to the formula;

and, for random formulas Spot classifies as *not* safety (`--liveness N`),
that shieldc rejects every one with `ltl::not_safety` and a lasso word
`u v^ω` such that the word violates the formula (its automaton does not
intersect Spot's automaton of the formula) and every finite prefix of it
can be extended to a model (it is accepted by Spot's monitor of the
formula, whose language is the safety closure).

Prints `SKIP:` and exits 0 when the `spot` module is missing. Exit status 1
on any mismatch, with the offending formulas listed.
"""

import argparse
import json
import re
import subprocess
import sys


def spot_monitor(spot, f):
    """Spot's minimal deterministic monitor of the good prefixes."""
    mon = spot.translate(f, "monitor", "det")
    return spot.minimize_monitor(mon)


def expected_states(spot, f, mon):
    """States of Spot's monitor plus one bad sink when it is incomplete."""
    if mon.is_empty():
        # No infinite word satisfies f: the empty prefix is already bad.
        return 1
    return mon.num_states() + (0 if spot.is_complete(mon) else 1)


def product_mismatch(buddy, ours, mon):
    """Explores the product; returns a counterexample word or None."""
    aps = ours["aps"]
    delta = ours["delta"]
    bad = set(ours["bad"])
    names = {str(a): i for i, a in enumerate(aps)}
    # Spot's view of each of our letters, as a BDD over its propositions.
    letter_bdds = []
    for letter in range(1 << len(aps)):
        b = buddy.bddtrue
        for ap in mon.ap():
            name = ap.ap_name()
            if name not in names:
                raise RuntimeError(f"Spot proposition {name} unknown to shieldc")
            var = mon.register_ap(ap)
            lit = buddy.bdd_ithvar(var) if letter >> names[name] & 1 else buddy.bdd_nithvar(var)
            b = buddy.bdd_and(b, lit)
        letter_bdds.append(b)

    def spot_step(s, letter):
        if s is None:
            return None
        for e in mon.out(s):
            if buddy.bdd_and(e.cond, letter_bdds[letter]) != buddy.bddfalse:
                return e.dst
        return None

    start_spot = None if mon.is_empty() else mon.get_init_state_number()
    start = (ours["initial"], start_spot)
    seen = {start: []}
    queue = [start]
    while queue:
        q, s = queue.pop()
        word = seen[(q, s)]
        if (q in bad) != (s is None):
            return word
        for letter in range(1 << len(aps)):
            nxt = (delta[q][letter], spot_step(s, letter))
            if nxt not in seen:
                seen[nxt] = word + [letter]
                queue.append(nxt)
    return None


def run_shieldc(shieldc, formula, fmt):
    return subprocess.run(
        [shieldc, "monitor", formula, "--format", fmt, "--quiet"],
        capture_output=True,
        text=True,
        env={"NO_COLOR": "1", "PATH": "/usr/bin:/bin"},
    )


def parse_lasso(stderr):
    """The counterexample word of a `not_safety` diagnostic: (prefix, cycle),
    each a list of sets of true propositions; None if absent."""
    # miette wraps long lines and draws a left margin: undo both.
    flat = re.sub(r"\s*\n[\s│|]*", " ", stderr)
    m = re.search(r"the word `([^`]*)` violates it", flat)
    if m is None:
        return None
    text = m.group(1)
    tokens = re.findall(r"\(|\)\^ω|\{[^}]*\}\^ω|\{[^}]*\}", text)
    prefix, cycle, in_cycle = [], [], False
    for t in tokens:
        if t == "(":
            in_cycle = True
        elif t == ")^ω":
            in_cycle = False
        else:
            names = {n.strip() for n in t.strip("{}^ω").split(",") if n.strip()}
            if t.endswith("^ω"):
                cycle.append(names)
            elif in_cycle:
                cycle.append(names)
            else:
                prefix.append(names)
    return (prefix, cycle) if cycle else None


def check_liveness(spot, shieldc, formulas):
    """Every formula must be rejected with a lasso that violates it and
    that lies in its safety closure. Returns the failures."""
    failures = []
    for f in formulas:
        text = str(f)
        res = run_shieldc(shieldc, text, "json")
        if res.returncode == 0 or "not_safety" not in res.stderr:
            failures.append(f"{text}: not rejected as not safety:\n{res.stderr}")
            continue
        lasso = parse_lasso(res.stderr)
        if lasso is None:
            failures.append(f"{text}: no lasso word in the diagnostic:\n{res.stderr}")
            continue
        aps = sorted(str(a) for a in spot.atomic_prop_collect(f))

        def letter(names):
            unknown = names - set(aps)
            if unknown:
                raise RuntimeError(f"unknown propositions {unknown}")
            return " & ".join(a if a in names else f"!{a}" for a in aps) or "1"

        prefix, cycle = lasso
        word = "; ".join([letter(x) for x in prefix] + [f"cycle{{{'; '.join(letter(x) for x in cycle)}}}"])
        try:
            w = spot.parse_word(word).as_automaton()
        except (RuntimeError, SyntaxError) as e:
            failures.append(f"{text}: cannot read the lasso {word}: {e}")
            continue
        if w.intersects(spot.translate(f)):
            failures.append(f"{text}: the lasso {word} satisfies the formula")
        if not w.intersects(spot.translate(f, "monitor", "det")):
            failures.append(f"{text}: the lasso {word} has a bad prefix")
    return failures


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--shieldc", required=True, help="path of the shieldc binary")
    p.add_argument("--count", type=int, default=300, help="safety formulas to test")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--aps", type=int, default=3, help="propositions p0, p1, ...")
    p.add_argument("--tree-size", type=int, default=15)
    p.add_argument("--liveness", type=int, default=0, help="non-safety formulas to test")
    p.add_argument("--liveness-seed", type=int, default=2)
    args = p.parse_args()
    try:
        import spot  # noqa: I001 (spot puts its `buddy` module on the path)
        import buddy
    except ImportError:
        print("SKIP: the Python module `spot` is not installed (pip install spottl)")
        return 0

    formulas = []
    seen = set()
    for f in spot.randltl(args.aps, seed=args.seed, tree_size=(3, args.tree_size)):
        if len(formulas) >= args.count:
            break
        if spot.mp_class(f) not in ("S", "B"):
            continue
        text = str(f)
        if text in seen:
            continue
        seen.add(text)
        formulas.append(f)

    failures = []
    accepted = syntactic = 0
    max_states = 0
    for f in formulas:
        text = str(f)
        if f.is_syntactic_safety():
            syntactic += 1
        res = run_shieldc(args.shieldc, text, "json")
        if res.returncode != 0:
            failures.append(f"{text}: shieldc failed:\n{res.stderr}")
            continue
        accepted += 1
        ours = json.loads(res.stdout)
        mon = spot_monitor(spot, f)
        want = expected_states(spot, f, mon)
        max_states = max(max_states, ours["states"])
        if ours["states"] != want:
            failures.append(f"{text}: {ours['states']} states, Spot monitor + sink has {want}")
        cex = product_mismatch(buddy, ours, mon)
        if cex is not None:
            failures.append(f"{text}: languages differ after the word {cex} (letters over {ours['aps']})")
        hoa = run_shieldc(args.shieldc, text, "hoa")
        if hoa.returncode != 0:
            failures.append(f"{text}: HOA export failed: {hoa.stderr}")
        elif not spot.are_equivalent(spot.automaton(hoa.stdout), f):
            failures.append(f"{text}: HOA export is not equivalent to the formula")

    live = []
    seen = set()
    for f in spot.randltl(args.aps, seed=args.liveness_seed, tree_size=(3, args.tree_size)):
        if len(live) >= args.liveness:
            break
        text = str(f)
        if text in seen or spot.mp_class(f) in ("S", "B"):
            continue
        seen.add(text)
        live.append(f)
    live_failures = check_liveness(spot, args.shieldc, live)
    failures.extend(live_failures)

    print(
        f"spot differential: {len(formulas)} safety formulas (seed {args.seed}, {syntactic} syntactic), "
        f"{accepted} compiled and compared, largest DFA {max_states} states; "
        f"{len(live)} non-safety formulas (seed {args.liveness_seed}), "
        f"{len(live) - len(live_failures)} rejected with a checked lasso; {len(failures)} failures"
    )
    for msg in failures[:20]:
        print("FAIL:", msg)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
