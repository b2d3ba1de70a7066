"""shield.compile: same tables and same diagnostics as `shieldc compile`."""

from __future__ import annotations

import os
import pathlib
import pickle
import subprocess

import pytest

import shield
from conftest import EXAMPLES, REPO

SHIELDC = os.environ.get("SHIELD_SHIELDC")

FOUR_STATE = REPO / "examples/seed/four_state.json"


@pytest.mark.skipif(
    not (SHIELDC and pathlib.Path(SHIELDC).is_file()),
    reason="SKIP: SHIELD_SHIELDC (the shieldc binary) not built; `cargo xtask python` builds it",
)
@pytest.mark.parametrize("name,toml", EXAMPLES)
def test_same_bytes_as_shieldc(name, toml, example_tables, tmp_path):
    out = tmp_path / f"{name}.bin"
    # The binding of `acc` is not part of the Python spec (see conftest).
    args = [SHIELDC, "compile", str(REPO / toml), "-o", str(out)]
    cfg = (REPO / toml).read_text()
    if "binding" in cfg:
        stripped = tmp_path / "shield.toml"
        lines = [l for l in cfg.splitlines() if not l.startswith("binding")]
        text = "\n".join(lines).replace('model = "', f'model = "{(REPO / toml).parent}/')
        stripped.write_text(text)
        args[2] = str(stripped)
    subprocess.run(args, check=False, capture_output=True)
    table, _ = example_tables[name]
    assert out.read_bytes() == table.to_bytes(), name


def test_model_text_and_path_give_the_same_table():
    from_path = shield.compile(FOUR_STATE, "G !bad", fallback=["stay", "go"])
    from_text = shield.compile(FOUR_STATE.read_text(), "G !bad", fallback=["stay", "go"])
    # Three row classes of the four states (the default), reached through the
    # table's encoder over the model's one variable `x`.
    assert from_path.num_states == 3 and from_path.action_names == ["stay", "go"]
    assert from_path.variables == [("x", 0, 3)]
    rows = [from_path.row_of([s]) for s in range(4)]
    assert sorted(set(rows)) == [0, 1, 2], rows
    assert from_path.row_of([4]) is None and from_path.row_of([-1]) is None
    assert from_path.row_of([2**40]) is None and from_path.row_of([0, 0]) is None
    by_states = shield.compile(FOUR_STATE, "G !bad", fallback=["stay", "go"], quotient="off")
    assert by_states.num_states == 4
    assert [by_states.row_of([s]) for s in range(4)] == [0, 1, 2, 3]
    # Same decisions; the bytes differ only where the source name is
    # fingerprinted (they fingerprint the same model bytes here).
    assert from_path.to_bytes() == from_text.to_bytes()


def test_table_bytes_round_trip_and_pickle(tmp_path):
    table = shield.compile(FOUR_STATE, "G !bad")
    again = shield.Table.from_bytes(table.to_bytes())
    assert again == table and len(again) == len(table.to_bytes())
    table.save(tmp_path / "t.bin")
    assert shield.Table.load(tmp_path / "t.bin") == table
    assert (tmp_path / "t.bin").read_bytes() == table.to_bytes()
    unpickled = pickle.loads(pickle.dumps(table))
    assert isinstance(unpickled, shield.Table) and unpickled == table


def test_corrupt_bytes_raise_table_error():
    data = bytearray(shield.compile(FOUR_STATE, "G !bad").to_bytes())
    data[len(data) // 2] ^= 0xFF
    with pytest.raises(shield.TableError, match="invalid shield table"):
        shield.Table.from_bytes(bytes(data))
    with pytest.raises(shield.TableError):
        shield.Table.from_bytes(b"not a table")


def test_bad_formula_raises_with_the_diagnostic():
    with pytest.raises(shield.CompileError) as info:
        shield.compile(FOUR_STATE, "G (bad &&& x")
    e = info.value
    assert e.code is not None and e.code.startswith("ltl::")
    assert e.span is not None and e.line == 1 and e.column is not None
    # str(e) is the rendered diagnostic, with the formula and a pointer.
    assert e.message in str(e) and "G (bad &&& x" in str(e)


def test_bad_model_raises_with_line_and_column():
    text = FOUR_STATE.read_text().replace('"states": 4', '"states": "four"')
    with pytest.raises(shield.CompileError) as info:
        shield.compile(text, "G !bad", format="json")
    e = info.value
    assert e.code is not None and e.code.startswith("model::")
    assert e.line is not None and e.line > 1
    assert "states" in str(e)


def test_bad_prism_model_raises():
    with pytest.raises(shield.CompileError) as info:
        shield.compile("mdp\nmodule m\n x : [0..1] init 0;\n [a] x=0 -> (x'=y);\nendmodule\n", "G !p")
    assert "y" in str(info.value) and info.value.line == 4


def test_unknown_label_and_bad_options_raise():
    with pytest.raises(shield.CompileError):
        shield.compile(FOUR_STATE, "G !no_such_label")
    with pytest.raises(shield.CompileError, match="exclude each other"):
        shield.compile(FOUR_STATE, "G !bad", risk=0.1, relative=0.5)
    with pytest.raises(shield.CompileError):
        shield.compile(FOUR_STATE, "G !bad", fail_safe="fly")
    with pytest.raises(shield.CompileError):
        shield.compile(REPO / "examples/minipacman/minipacman.prism", "G !ghost", consts={"N": "x"})


def test_unsafe_initial_state_warns_or_raises():
    model = '{"states": 2, "initial": [0], "actions": ["a"], "labels": {"bad": [0]}, "transitions": [[[[1, 1.0]]], [[[1, 1.0]]]]}'
    with pytest.warns(RuntimeWarning, match="initial state is not safe"):
        shield.compile(model, "G !bad")
    with pytest.raises(shield.CompileError, match="require_safe_init"):
        shield.compile(model, "G !bad", require_safe_init=True)


def test_consts_are_passed(tmp_path):
    small = shield.compile(REPO / "examples/minipacman/minipacman.prism", "G !ghost")
    model = shield.load_model(REPO / "examples/minipacman/minipacman.prism")
    assert model.num_states == 441
    assert small.num_states < 441  # row classes, the default
    assert [v[0] for v in small.variables] == ["px", "py", "gx", "gy"]
    assert model.variables == ["px", "py", "gx", "gy"]
    assert model.valuations.shape == (441, 4)
    assert model.label("ghost").sum() == 21


def test_observe_valuation_by_sequence_and_dict_decides_like_model_states():
    path = REPO / "examples/minipacman/minipacman.prism"
    table = shield.compile(path, "G !ghost")
    by_states = shield.compile(path, "G !ghost", quotient="off")
    model = shield.load_model(path)
    names = [v[0] for v in table.variables]
    assert names == list(model.variables)
    assert table.num_states < by_states.num_states == model.num_states
    for s in range(model.num_states):
        values = [int(x) for x in model.valuations[s]]
        seq, by_name, ref = shield.Shield(table), shield.Shield(table), shield.Shield(by_states)
        seq.observe_valuation(values)
        by_name.observe_valuation(dict(zip(names, values)))
        ref.observe(s)
        assert seq.allowed().tolist() == by_name.allowed().tolist() == ref.allowed().tolist(), s
        assert seq.verdict() == by_name.verdict() == ref.verdict(), s
        assert table.row_of(values) == table.row_of(dict(zip(names, values))) is not None
    outside = shield.Shield(table)
    outside.observe_valuation([0, 1, 5, 5])  # px = 0 is out of range
    assert outside.verdict() == "out-of-model" and not outside.allowed().any()
    with pytest.raises(ValueError, match="no value for `gy`"):
        shield.Shield(table).observe_valuation({"px": 1, "py": 1, "gx": 5})
    with pytest.raises(ValueError, match="does not have: z"):
        shield.Shield(table).observe_valuation({"px": 1, "py": 1, "gx": 5, "gy": 5, "z": 0})


def test_quoted_expression_propositions_as_in_shieldc():
    # The library pipeline resolves a quoted PRISM expression as a label,
    # as `shieldc compile` does; an expression over an unknown variable is
    # a compile error.
    model = (
        "mdp\nmodule m x : [0..1] init 0;\n"
        "[go] x=0 -> (x'=1);\n[stay] true -> true;\nendmodule\n"
    )
    t = shield.compile(model, 'G !"x=1"', format="prism", fail_safe="stay")
    assert t.num_states >= 1
    assert t.action_names == ["go", "stay"]
    with pytest.raises(shield.CompileError) as info:
        shield.compile(model, 'G !"y=1"', format="prism")
    assert "y" in str(info.value)
