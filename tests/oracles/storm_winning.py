#!/usr/bin/env python3
"""Storm oracle for the shield synthesis engine (host-compiler/tests/synth_storm.rs).

For a model (PRISM with constants, or DRN) and a label BAD, prints one JSON
object to stdout:

  {"states": [{"winning": bool, "allowed": [names], "pmax": float|null,
               "valuation": {...}|null, "bad": bool}, ...],   # by Storm state id
   "shared_names": bool, "nr_states": int, "nr_transitions": int}

* winning: the almost-sure winning region of G !BAD, computed by Storm as
  stormpy.developer.perform_prob01_min(model, all_states, bad)[0] (the states
  with Pmin(F BAD) = 0). The shield restricts action *names*; when a state has
  several choices with the same name, the engine treats the resolution among
  them as adversarial. For the support-based (qualitative) analysis that is
  the same as merging the same-named choices of a state into one choice whose
  support is the union of theirs, which is what this oracle does before
  calling Storm (only if some state has such choices; otherwise the model is
  used as built).
* allowed: the names all of whose (merged) choices keep the support inside
  the winning region, for winning states.
* pmax: Storm's Pmax=? [G !BAD] per state, only when no state has shared
  names (with shared names the engine's value is a game value that Storm's
  MDP query does not compute).

Exit code 77 with a "SKIP:" line when stormpy is missing.
"""

import argparse
import json
import sys

try:
    import stormpy
    import stormpy.developer as dev
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"SKIP: stormpy is not available ({e})")
    sys.exit(77)


def drn_action_names(path):
    """Action names per state, in file (= Storm choice) order."""
    names = []
    with open(path) as f:
        for line in f:
            t = line.strip()
            if t.startswith("state "):
                names.append([])
            elif t.startswith("action ") and names:
                names[-1].append(t[len("action "):])
    return names


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prism")
    ap.add_argument("--drn", nargs="+", help="one or more DRN files (one JSON line each)")
    ap.add_argument("--const", default="")
    ap.add_argument("--bad", required=True)
    args = ap.parse_args()

    if args.prism:
        prog = stormpy.parse_prism_program(args.prism)
        if args.const:
            prog, _ = stormpy.instantiate_constants(prog, args.const)
        opts = stormpy.BuilderOptions()
        opts.set_build_choice_labels(True)
        opts.set_build_state_valuations(True)
        opts.set_build_all_labels(True)
        model = stormpy.build_model(prog, options=opts)
        names = []
        for s in model.states:
            start = model.transition_matrix.get_row_group_start(s.id)
            row = []
            for a in s.actions:
                labels = sorted(model.choice_labeling.get_labels_of_choice(start + a.id))
                row.append(labels[0] if labels else "")
            names.append(row)
        print(json.dumps(analyse(model, names, args.bad, True)))
    else:
        for path in args.drn:
            model = stormpy.build_model_from_drn(path)
            print(json.dumps(analyse(model, drn_action_names(path), args.bad, False)))


def analyse(model, names, bad_label, prism):
    """The oracle's verdicts for one built model."""
    n = model.nr_states
    if bad_label in model.labeling.get_labels():
        bad = model.labeling.get_states(bad_label)
    else:  # a DRN file mentions only labels some state has
        bad = type(model.labeling.get_states("init"))(n, False)
    supports = []  # per state: {name: set(successors)} (union over same-named choices)
    shared = False
    for s in model.states:
        per = {}
        for a in s.actions:
            name = names[s.id][a.id]
            if name in per:
                shared = True
            per.setdefault(name, set()).update(t.column for t in a.transitions)
        supports.append(per)

    if shared:
        # Merged model: one choice per (state, name), uniform over the union
        # support, written as DRN and loaded by Storm.
        import os
        import tempfile
        lines = ["@type: MDP", "@parameters", "", "@reward_models", "",
                 "@nr_states", str(n), "@nr_choices",
                 str(sum(len(p) for p in supports)), "@model"]
        for s in range(n):
            lines.append(f"state {s}" + (" bad" if bad.get(s) else ""))
            for i, name in enumerate(sorted(supports[s])):
                succ = sorted(supports[s][name])
                lines.append(f"\taction {i}")
                for t in succ:
                    lines.append(f"\t\t{t} : {1.0 / len(succ)!r}")
        fd, tmp = tempfile.mkstemp(suffix=".drn")
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        try:
            qual_model = stormpy.build_model_from_drn(tmp)
        finally:
            os.unlink(tmp)
        if "bad" in qual_model.labeling.get_labels():
            qual_bad = qual_model.labeling.get_states("bad")
        else:
            qual_bad = type(bad)(n, False)
    else:
        qual_model = model
        qual_bad = bad

    all_states = type(bad)(n, True)
    winning_bv = dev.perform_prob01_min(qual_model, all_states, qual_bad)[0]
    winning = [winning_bv.get(i) for i in range(n)]

    pmax = [None] * n
    if not shared:
        if bad_label in model.labeling.get_labels():
            prop = stormpy.parse_properties(f'Pmax=? [G !"{bad_label}"]')[0]
            res = stormpy.model_checking(model, prop)
            pmax = list(res.get_value_vector())
        else:
            pmax = [1.0] * n

    out = []
    for s in range(n):
        allowed = []
        if winning[s]:
            allowed = sorted(nm for nm, succ in supports[s].items() if all(winning[t] for t in succ))
        val = None
        if prism:
            val = json.loads(str(model.state_valuations.to_json(s)))
        out.append({"winning": winning[s], "allowed": allowed, "pmax": pmax[s],
                    "valuation": val, "bad": bad.get(s)})
    return {"states": out, "shared_names": shared, "nr_states": n,
            "nr_transitions": model.nr_transitions}




if __name__ == "__main__":
    main()
