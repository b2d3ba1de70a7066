#!/usr/bin/env python3
"""Compares two `shieldc` binaries output for output on every QVBS
parameter set in ../shared/data/prism, also those above the state limit of
the stored fingerprints: `explore --json` (with its exit code) and the
`--valuations` file of each set, with `--max-states off`.

    python3 xtask/scripts/compare_binaries.py OLD_SHIELDC NEW_SHIELDC [MAX_STATES]

Sets with more published states than MAX_STATES (default 3·10^6, above
the explorer's default cap of 2·10^6) are listed as skipped.

Prints one line per case and `N identical, N different`; exits 1 when any
output differs. Used to show that a refactoring leaves every output
byte-identical (issue #17) where the stored fingerprints
(host-compiler/tests/fingerprints.rs) stop at 3·10^5 states for CI time.
Prints SKIP and exits 0 when ../shared/data/prism is absent.
"""
import hashlib
import json
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data" / "prism"


def cases():
    for family in ["consensus", "csma", "firewire"]:
        index = json.loads((SHARED / family / "index.json").read_text())
        for f in index["files"]:
            prism = next((x for x in f.get("original-file", []) if x.endswith(".prism")), None)
            if prism is None:
                continue
            for s in f["open-parameter-values"]:
                consts = ",".join(f"{v['name']}={json.dumps(v['value'])}" for v in s.get("values", []))
                states = s["states"][0]["number"]
                yield f"{prism} {consts}", SHARED / family / prism, consts, states


def run(binary, model, consts, tmp):
    vals = pathlib.Path(tmp) / "vals.txt"
    args = [binary, "explore", "--model", str(model), "--json", "--max-states", "off",
            "--valuations", str(vals)]
    if consts:
        args += ["--const", consts]
    p = subprocess.run(args, capture_output=True)
    digest = hashlib.sha256(p.stdout + bytes([p.returncode & 0xFF]))
    if vals.exists():
        digest.update(vals.read_bytes())
        vals.unlink()
    return digest.hexdigest(), p.stdout[:200]


def main():
    if len(sys.argv) not in (3, 4):
        print(__doc__)
        return 2
    limit = int(float(sys.argv[3])) if len(sys.argv) == 4 else 3_000_000
    if not SHARED.is_dir():
        print(f"SKIP: {SHARED} is not present")
        return 0
    old, new = sys.argv[1], sys.argv[2]
    same = differ = 0
    with tempfile.TemporaryDirectory() as tmp:
        for key, model, consts, states in cases():
            if states > limit:
                print(f"skipped {key} ({states} states > {limit})", flush=True)
                continue
            a, out_a = run(old, model, consts, tmp)
            b, out_b = run(new, model, consts, tmp)
            ok = a == b
            same += ok
            differ += not ok
            print(f"{'same' if ok else 'DIFFERENT'} {key} ({states} states) {b[:16]}", flush=True)
            if not ok:
                print(f"  old: {out_a!r}\n  new: {out_b!r}")
    print(f"{same} identical, {differ} different")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
