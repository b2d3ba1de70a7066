#!/usr/bin/env python3
"""Storm oracle for robust shields (host-compiler/tests/robust_storm.rs).

For each interval DRN file given (``@value_type: double-interval``) and a
label BAD, prints one JSON line ``{"pmax": [float per state]}``: Storm's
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
    prop = stormpy.parse_properties(f'Pmax=? [G !"{args.bad}"]')[0]
    for path in args.drn:
        model = stormpy.build_model_from_drn[stormpy.Interval](path)
        res = stormpy.model_checking(
            model,
            prop,
            uncertainty_resolution_mode=stormpy.UncertaintyResolutionMode.ROBUST,
        )
        print(json.dumps({"pmax": [res.get_value(s) for s in range(model.nr_states)]}))


if __name__ == "__main__":
    main()
