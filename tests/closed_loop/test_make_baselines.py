"""The baseline writer (make_baselines.py) reports every change and writes only what it is asked to."""

import json

import pytest

from .make_baselines import diff, regenerate

OLD = {"a": {"peak": 2.0, "gone": 1.0}, "b": {"peak": 5.0}}


def _compute(name):
    return {"a": {"peak": 3.0, "new": 4.0}, "b": {"peak": 5.0}}[name]


@pytest.fixture
def path(tmp_path):
    target = tmp_path / "baselines.json"
    target.write_text(json.dumps(OLD))
    return target


def test_diff_names_each_figure_old_new_and_relative_change():
    assert diff("a", OLD["a"], _compute("a")) == [
        "a:",
        "  gone: 1 (removed)",
        "  new: 4 (added)",
        "  peak: 2 -> 3 (+5.00e-01)",
    ]
    assert diff("b", OLD["b"], _compute("b")) == ["b:", "  peak: 5 -> 5 (unchanged)"]


def test_named_entries_alone_are_written(path, capsys):
    assert regenerate(["a"], False, ["a", "b"], _compute, path) == ["a"]
    assert json.loads(path.read_text()) == {"a": _compute("a"), "b": OLD["b"]}
    assert "peak: 2 -> 3" in capsys.readouterr().out


def test_no_names_prints_every_diff_and_writes_nothing_unless_asked(path, capsys):
    assert regenerate([], False, ["a", "b"], _compute, path) == []
    assert json.loads(path.read_text()) == OLD
    out = capsys.readouterr().out
    assert "a:" in out and "b:" in out and "wrote nothing" in out
    assert regenerate([], True, ["a", "b"], _compute, path) == ["a", "b"]
    assert json.loads(path.read_text()) == {"a": _compute("a"), "b": _compute("b")}


def test_unknown_names_and_names_with_write_all_are_refused(path):
    with pytest.raises(SystemExit, match="unknown baseline c"):
        regenerate(["c"], False, ["a", "b"], _compute, path)
    with pytest.raises(SystemExit, match="--write-all"):
        regenerate(["a"], True, ["a", "b"], _compute, path)
    assert json.loads(path.read_text()) == OLD
