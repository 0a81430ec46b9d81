"""Output and environment paths are checked before any work, for every command that writes: one line on
stderr naming the flag (or ``TETHERCONTROL_CACHE``), exit status 2; results are written in the
format their file name's suffix asks for."""

import json

import numpy as np
import pandas as pd
import pytest

from tethercontrol import cli, paths
from tethercontrol.errors import InputError
from tethercontrol.model import compiled

from .cli_patch import patch_cli
from .systems import DUMBBELL
from .test_bad_input import DEPLOY, OPTIMIZE, TECS, TRANSFER, _one_error_line, no_work  # noqa: F401 (a fixture)

LONG_NAME = "n" * 300  # longer than any file system's 255-byte name limit

# Places that cannot be written, for root too: {tmp} is the test's folder, {file} a regular file in it,
# {folder} a folder in it with a model file's name.
UNWRITABLE = {
    "procfs": "/proc/tethercontrol-{name}",
    "sysfs": "/sys/tethercontrol-{name}",
    "under a regular file": "{file}/{name}",
    "name too long": "{tmp}/" + LONG_NAME + "-{name}",
}

# command (arguments before the flag), flag, file name it writes
WRITERS = {
    "simulate --out": (["simulate", TECS, "--duration", "60"], "--out", "run.csv"),
    "simulate --plot": (["simulate", TECS, "--duration", "60"], "--plot", "run.png"),
    "linearize --out": (["linearize", TECS], "--out", "model.npz"),
    "design --out": (["design"], "--out", "plots"),
    "optimize-deployment --out": (OPTIMIZE, "--out", "profile.csv"),
    "optimize-transfer --out": (TRANSFER, "--out", "transfer.csv"),
}


def _arguments(template: list[str], tmp_path) -> list[str]:
    (tmp_path / "a_file").write_text("")
    (tmp_path / "adir.npz").mkdir(exist_ok=True)
    return [a.format(tmp=tmp_path, file=tmp_path / "a_file") for a in template]


@pytest.mark.parametrize("place", sorted(UNWRITABLE))
@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_an_unwritable_output_is_refused_before_any_work(tmp_path, capsys, no_work, writer, place):  # noqa: F811
    before, flag, name = WRITERS[writer]
    target = UNWRITABLE[place].format(name=name, tmp=tmp_path, file=tmp_path / "a_file")
    _one_error_line(capsys, cli.main(_arguments([*before, flag, target], tmp_path)), flag)


WRONG_PLACES = {
    "model file onto an existing folder": (["linearize", TECS, "--out", "{tmp}/adir.npz"], "--out"),
    "model file of another format": (["linearize", TECS, "--out", "{tmp}/model.csv"], "--out"),
    "results in a format not written": (["simulate", TECS, "--duration", "60", "--out", "{tmp}/run.xlsx"], "--out"),
    "design folder onto a regular file": (["design", "--out", "{file}"], "--out"),
    "deployment profile not CSV": (OPTIMIZE + ["--out", "{tmp}/profile.parquet"], "--out"),
    "transfer law not CSV": (TRANSFER + ["--out", "{tmp}/transfer.json"], "--out"),
    "linearize a repeated input": (
        ["linearize", TECS, "--inputs", "thrust_1_x", "thrust_1_x", "--out", "{tmp}/m.npz"],
        "--inputs",
    ),
    "modes a repeated sensitivity": (["modes", TECS, "--sensitivity", "orbit.radius", "orbit.radius"], "--sensitivity"),
    "design a repeated input": (["design", "--inputs", "tension_1", "tension_1", "--out", "{tmp}/plots"], "--inputs"),
}


@pytest.mark.parametrize("label", sorted(WRONG_PLACES))
def test_a_wrong_output_or_repeated_name_is_refused_before_any_work(tmp_path, capsys, monkeypatch, label):
    arguments, flag = WRONG_PLACES[label]
    patch_cli(monkeypatch, "Model", _no_model)
    _one_error_line(capsys, cli.main(_arguments(arguments, tmp_path)), flag)
    assert not (tmp_path / "m.npz").exists()


def _no_model(*args, **kwargs):
    raise AssertionError("work started before the bad output was reported")


BAD_CACHES = {
    "a regular file": "{file}",
    "under a regular file": "{file}/cache",
    "procfs": "/proc/tc-cache",
    "sysfs": "/sys/tc-cache",
}
COMPILING = {
    "equilibrium": ["equilibrium", TECS],
    "modes": ["modes", TECS],
    "floquet": ["floquet", TECS],
    "simulate": ["simulate", TECS, "--duration", "60"],
    "linearize": ["linearize", TECS, "--out", "{tmp}/m.npz"],
    "design": ["design", "--out", "{tmp}/plots"],
    "optimize-deployment": OPTIMIZE + ["--out", "{tmp}/p.csv"],
    "optimize-transfer": TRANSFER + ["--out", "{tmp}/t.csv"],
    "sweep": ["sweep", "examples/sweeps/tecs_lqr.toml", "--out", "{tmp}/sweep"],
}


@pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler: no cache is used")
@pytest.mark.parametrize("cache", sorted(BAD_CACHES))
@pytest.mark.parametrize("command", sorted(COMPILING))
def test_a_cache_that_cannot_be_written_is_named_before_any_work(tmp_path, capsys, monkeypatch, no_work, command, cache):  # noqa: F811
    patch_cli(monkeypatch, "Model", _no_model)
    monkeypatch.setenv("TETHERCONTROL_CACHE", BAD_CACHES[cache].format(file=tmp_path / "a_file"))
    _one_error_line(capsys, cli.main(_arguments(COMPILING[command], tmp_path)), "TETHERCONTROL_CACHE")
    assert not (tmp_path / "sweep").exists()


def test_the_library_names_the_cache_variable(tmp_path, monkeypatch):
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path / "a_file" / "cache"))
    with pytest.raises(InputError) as info:
        compiled.cache_dir()
    assert info.value.field == "TETHERCONTROL_CACHE"


def test_a_writable_file_check_leaves_no_file_behind(tmp_path):
    assert paths.writable_file(tmp_path / "new.csv", "path") == tmp_path / "new.csv"
    assert sorted(tmp_path.iterdir()) == []
    existing = tmp_path / "kept.csv"
    existing.write_text("data")
    paths.writable_file(existing, "path")
    assert existing.read_text() == "data"


LIBRATING_DUMBBELL = DUMBBELL + "[initial]\ntheta = [0.02]\n"


def test_simulate_writes_the_format_its_suffix_names(tmp_path, capsys):
    system = tmp_path / "dumbbell.toml"
    system.write_text(LIBRATING_DUMBBELL)
    for suffix in ("csv", "parquet", "json"):
        status = cli.main(
            ["simulate", str(system), "--duration", "120", "--out", str(tmp_path / f"run.{suffix}"), "--no-progress"]
        )
        assert status == 0, capsys.readouterr().err
    table = pd.read_csv(tmp_path / "run.csv")
    parquet = pd.read_parquet(tmp_path / "run.parquet")
    document = json.loads((tmp_path / "run.json").read_text())
    assert list(parquet.columns) == list(table.columns) == list(document["columns"])
    # CSV holds 12 significant digits; Parquet and JSON hold the doubles themselves.
    np.testing.assert_allclose(table.to_numpy(), parquet.to_numpy(), rtol=1e-11, atol=1e-300)
    np.testing.assert_array_equal(parquet.to_numpy(), pd.DataFrame(document["columns"]).to_numpy())
    assert document["status"] == "completed"
