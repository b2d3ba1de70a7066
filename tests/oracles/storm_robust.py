#!/usr/bin/env python3
"""Storm oracle for robust shields (host-compiler/tests/robust_storm.rs).

For each interval model file given (DRN with ``@value_type:
double-interval``, or PRISM with Storm's interval updates ``[lo, hi] :
...`` when the name ends in ``.prism``) and a label BAD, prints one JSON
line ``{"pmax": [float per state], "init": float}``: Storm's
``Pmax=? [G !"BAD"]`` with the uncertainty resolved against the agent
(``UncertaintyResolutionMode.ROBUST``: nature minimises what the agent
maximises), by Storm's robust value iteration (not sound; default
precision 1e-6).

Exit code 77 with a "SKIP:" line when stormpy is missing.
"""

import argparse
import json
import sys

try:
    import stormpy
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"SKIP: stormpy is not available ({e})")
    sys.exit(77)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bad", required=True)
    ap.add_argument("drn", nargs="+")
    args = ap.parse_args()
    formula = f'Pmax=? [G !"{args.bad}"]'
    for path in args.drn:
        if path.endswith(".prism"):
            program = stormpy.parse_prism_program(path)
            prop = stormpy.parse_properties(formula, program)[0]
            model = stormpy.build_model[stormpy.Interval](program, [prop])
        else:
            prop = stormpy.parse_properties(formula)[0]
            model = stormpy.build_model_from_drn[stormpy.Interval](path)
        if not model.labeling.contains_label(args.bad):
            # No state is bad (a writer may leave an empty label out).
            print(json.dumps({"pmax": [1.0] * model.nr_states, "init": 1.0}))
            continue
        res = stormpy.model_checking(
            model,
            prop,
            uncertainty_resolution_mode=stormpy.UncertaintyResolutionMode.ROBUST,
        )
        pmax = [res.get_value(s) for s in range(model.nr_states)]
        init = pmax[model.initial_states[0]]
        print(json.dumps({"pmax": pmax, "init": init}))


if __name__ == "__main__":
    main()
