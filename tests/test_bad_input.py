"""Bad input and faults: every case exits with status 2 and prints one line on stderr that names the
system file and the key (or the flag), before any work starts, and no traceback; a simulation that
stops at a slack tether exits with status 3; ``info`` answers for any size without building a model."""

import importlib
import math
import subprocess
import sys
from pathlib import Path

import pytest

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.system.inputs import input_names

from .cli_patch import patch_cli
from .systems import DUMBBELL
from .systems import REELED as REELED_TETHER

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ROOT / "examples" / "systems"

GOOD = DUMBBELL
PRESCRIBED = GOOD + 'length_control = "prescribed"\nprofile = { kind = "table", file = "profile.csv" }\n'
REELED = GOOD + REELED_TETHER


def _tecs_with_stiffness(tether: int, stiffness: float) -> str:
    parts = (SYSTEMS / "tecs.toml").read_text().split("[[tethers]]")
    parts[tether] = parts[tether].replace("axial_stiffness = 61575.2", f"axial_stiffness = {stiffness}")
    return "[[tethers]]".join(parts)


def _orbit(lines: str) -> str:
    return GOOD.replace("radius = 6.9e6", lines)


# label -> (system file text, command, key named in the message)
FILE_CASES = {
    "orbit radius 1e-308": (_orbit("radius = 1e-308"), "equilibrium", "orbit.radius"),
    "orbit radius 1e308": (_orbit("radius = 1e308"), "modes", "orbit.radius"),
    "orbit inside the Earth": (_orbit("radius = 6.0e6"), "equilibrium", "orbit.radius"),
    "orbit on the Earth's surface": (_orbit("radius = 6378137.0"), "equilibrium", "orbit.radius"),
    "perigee inside the Earth": (_orbit("semi_major_axis = 7.0e6\neccentricity = 0.1"), "info", "orbit.semi_major_axis"),
    "own mu, rate underflows": (_orbit("radius = 1.0e120\nmu = 1.0"), "equilibrium", "orbit.radius"),
    "own mu, rate overflows": (_orbit("radius = 1.0e4\nmu = 1.0e300"), "equilibrium", "orbit.radius"),
    "chain longer than the orbit": (_orbit("radius = 500.0\nmu = 1.0"), "equilibrium", "tethers"),
    "100000 modes": (GOOD + "modes = { in_plane = 100000 }\n", "modes", "tethers[1].modes.in_plane"),
    "11 longitudinal modes": (GOOD + "modes = { longitudinal = 11 }\n", "modes", "tethers[1].modes.longitudinal"),
    "massless tether with modes": (GOOD.replace("density = 1.0e-3", "density = 0.0"), "modes", "tethers[1].modes"),
    "NaN initial angle": (GOOD + "[initial]\ntheta = [nan]\n", "simulate", "initial.theta[1]"),
    "inf initial rate": (GOOD + "[initial]\ntheta_dot = [inf]\n", "simulate", "initial.theta_dot[1]"),
    "inf initial amplitude": (GOOD + "[initial]\nxi = [[-inf]]\n", "simulate", "initial.xi[1][1]"),
    "negative initial length": (REELED + "[initial]\nlength = [-5.0]\n", "simulate", "initial.length[1]"),
    "zero initial length": (REELED + "[initial]\nlength = [0.0]\n", "simulate", "initial.length[1]"),
    "compressed tether (EA = 1 N)": (_tecs_with_stiffness(1, 1.0), "equilibrium", "tethers[1]"),
    "compressed middle tether": (_tecs_with_stiffness(2, 1.0), "modes", "tethers[2]"),
    "damping without a longitudinal mode": (
        "structural_damping_ratio = 0.01\n" + GOOD + "modes = { longitudinal = 0 }\n",
        "modes",
        "structural_damping_ratio",
    ),
    "equilibrium on an elliptic orbit": (_orbit("semi_major_axis = 7.0e6\neccentricity = 0.05"), "modes", "orbit.eccentricity"),
    "floquet with a prescribed length": (
        GOOD + 'length_control = "prescribed"\nprofile = { kind = "paper-eq32", final_length = 2e3, duration = 100.0 }\n',
        "floquet",
        "tethers[1].length_control",
    ),
    "floquet with the perigee inside the Earth": (
        _orbit("semi_major_axis = 7.0e6\neccentricity = 0.1"),
        "floquet",
        "orbit.semi_major_axis",
    ),
    "equilibrium with a prescribed length": (
        GOOD + 'length_control = "prescribed"\nprofile = { kind = "paper-eq32", final_length = 2e3, duration = 100.0 }\n',
        "equilibrium",
        "tethers[1].length_control",
    ),
    # More of the same kind: wrong types, huge and tiny numbers, negative zero, booleans.
    "boolean for a number": (GOOD.replace("mass = 100.0", "mass = true"), "info", "bodies[2].mass"),
    "boolean for a mode count": (GOOD + "modes = { in_plane = true }\n", "info", "tethers[1].modes.in_plane"),
    "negative zero length": (GOOD.replace("length = 1.0e3", "length = -0.0"), "info", "tethers[1].length"),
    "negative zero duration": (GOOD + "[simulation]\nduration = -0.0\n", "info", "simulation.duration"),
    "string inf radius": (_orbit('radius = "inf"'), "info", "orbit.radius"),
    "length whose square underflows": (GOOD.replace("length = 1.0e3", "length = 1e-300"), "equilibrium", "tethers[1].length"),
    "masses that overflow": (
        GOOD.replace("mass = 1000.0", "mass = 1e308").replace("mass = 100.0", "mass = 1e308"),
        "info",
        "bodies",
    ),
    "profile kind not a string": (
        GOOD + 'length_control = "prescribed"\nprofile = { kind = ["table"] }\n',
        "info",
        "tethers[1].profile.kind",
    ),
    "unknown profile kind": (
        GOOD + 'length_control = "prescribed"\nprofile = { kind = "spiral" }\n',
        "info",
        "tethers[1].profile.kind",
    ),
    "profile number as text": (
        GOOD + 'length_control = "prescribed"\nprofile = { kind = "paper-eq32", final_length = "2e3", duration = 9.0 }\n',
        "info",
        "tethers[1].profile.final_length",
    ),
    "initial as a number": (GOOD.replace("[orbit]", "initial = 5\n[orbit]"), "info", "initial"),
    "modes as a number": (GOOD + "modes = 5\n", "info", "tethers[1].modes"),
}

# label -> profile.csv bytes for PRESCRIBED; the message names the system file, the key and the CSV.
PROFILE_CASES = {
    "empty profile": b"",
    "header only": b"t,length\n",
    "ragged profile": b"t,length\n0,1000\n10\n20,1100\n30,1200\n",
    "words in a profile": b"t,length\n0,1000\n10,long\n20,1100\n30,1200\n",
    "non-UTF-8 profile": b"t,length\n0,1000\n10,1050\xff\n20,1100\n30,1200\n",
    "repeated column": b"t,length,t\n0,1000,0\n10,1050,1\n20,1100,2\n30,1200,3\n",
    "NaN in a profile": b"t,length\n0,1000\n10,nan\n20,1100\n30,1200\n",
}


def _one_error_line(capsys, status: int, *names: str) -> str:
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert status == cli.EXIT_BAD_INPUT, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in captured.err
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


@pytest.mark.parametrize("label", sorted(FILE_CASES))
def test_bad_system_file_gets_one_line_naming_file_and_key(tmp_path, capsys, label):
    text, command, key = FILE_CASES[label]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    line = _one_error_line(capsys, cli.main([command, str(path)]), str(path), key)
    assert f"{key}: " in line


@pytest.mark.parametrize("label", sorted(PROFILE_CASES))
def test_bad_profile_table_names_system_file_key_and_table(tmp_path, capsys, label):
    path = tmp_path / "deploy.toml"
    path.write_text(PRESCRIBED)
    (tmp_path / "profile.csv").write_bytes(PROFILE_CASES[label])
    _one_error_line(capsys, cli.main(["info", str(path)]), str(path), "tethers[1].profile.file", "profile.csv")


def test_non_utf8_system_file_is_named(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace('"two"', '"zwei \xfc"').encode("latin-1"))
    line = _one_error_line(capsys, cli.main(["info", str(path)]), str(path), "file")
    assert "UTF-8" in line


@pytest.fixture
def no_work(monkeypatch):
    """Fails the test if a model is built or a simulation or an optimisation starts."""

    def started(*args, **kwargs):
        raise AssertionError("work started before the bad input was reported")

    patch_cli(monkeypatch, "Model", started)
    # workflows binds simulate when first imported: patch it there first, so that it is imported (and
    # restored) with the real one.
    monkeypatch.setattr(importlib.import_module("tethercontrol.workflows"), "simulate", started)
    monkeypatch.setattr(importlib.import_module("tethercontrol.sim.simulator"), "simulate", started)
    monkeypatch.setattr(importlib.import_module("tethercontrol.controllers.deployment"), "optimal_deployment", started)
    monkeypatch.setattr(importlib.import_module("tethercontrol.controllers.transfer"), "optimal_transfer", started)


TECS = str(SYSTEMS / "tecs.toml")
DEPLOY = str(SYSTEMS / "tecs_deployment.toml")
OPTIMIZE = ["optimize-deployment", DEPLOY, "--tether", "2", "--final-length", "5000", "--duration", "600"]
TRANSFER = ["optimize-transfer", TECS, "--crawler", "3", "--distance", "8000", "--duration", "5600"]

# label -> (arguments, flag named in the message); {tmp} is the test's folder, {file} a file in it.
FLAG_CASES = {
    "infinite duration": (["simulate", TECS, "--duration", "inf"], "--duration"),
    "NaN duration": (["simulate", TECS, "--duration", "nan"], "--duration"),
    "negative duration": (["simulate", TECS, "--duration", "-5"], "--duration"),
    "zero duration": (["simulate", TECS, "--duration", "0"], "--duration"),
    "duration not a number": (["simulate", TECS, "--duration", "long"], "--duration"),
    "design infinite duration": (["design", "--duration", "inf"], "--duration"),
    "design NaN thrust limit": (["design", "--thrust-limit", "nan"], "--thrust-limit"),
    "design negative tension floor": (["design", "--tension-floor", "-1"], "--tension-floor"),
    "design ceiling below floor": (["design", "--tension-floor", "10", "--tension-ceiling", "5"], "--tension-ceiling"),
    "deployment tether out of range": (OPTIMIZE[:3] + ["7"] + OPTIMIZE[4:], "--tether"),
    "deployment tether zero": (OPTIMIZE[:3] + ["0"] + OPTIMIZE[4:], "--tether"),
    "deployment tether not an integer": (OPTIMIZE[:3] + ["2.5"] + OPTIMIZE[4:], "--tether"),
    "deployment infinite final length": (OPTIMIZE[:5] + ["inf"] + OPTIMIZE[6:], "--final-length"),
    "deployment final length unchanged": (OPTIMIZE[:5] + ["1000"] + OPTIMIZE[6:], "--final-length"),
    "deployment negative duration": (OPTIMIZE[:7] + ["-600"], "--duration"),
    "deployment one interval": (OPTIMIZE + ["--intervals", "1"], "--intervals"),
    "deployment zero iterations": (OPTIMIZE + ["--max-iterations", "0"], "--max-iterations"),
    "deployment NaN tension floor": (OPTIMIZE + ["--tension-floor", "nan"], "--tension-floor"),
    "deployment missing flag": (OPTIMIZE[:5], "--final-length"),
    "transfer from an end body": (TRANSFER[:3] + ["4"] + TRANSFER[4:], "--crawler"),
    "transfer from the first body": (TRANSFER[:3] + ["1"] + TRANSFER[4:], "--crawler"),
    "transfer past the upper body": (TRANSFER[:5] + ["9000"] + TRANSFER[6:], "--distance"),
    "transfer past the lower body": (TRANSFER[:5] + ["-1000"] + TRANSFER[6:], "--distance"),
    "transfer of zero distance": (TRANSFER[:5] + ["0"] + TRANSFER[6:], "--distance"),
    "transfer NaN distance": (TRANSFER[:5] + ["nan"] + TRANSFER[6:], "--distance"),
    "transfer into a missing folder": (TRANSFER + ["--out", "{tmp}/missing/transfer.csv"], "--out"),
    "CSV into a missing folder": (["simulate", TECS, "--duration", "60", "--out", "{tmp}/missing/run.csv"], "--out"),
    "CSV onto a folder": (["simulate", TECS, "--duration", "60", "--out", "{tmp}"], "--out"),
    "plot into a missing folder": (["simulate", TECS, "--duration", "60", "--plot", "{tmp}/missing/run.png"], "--plot"),
    "plot in an unknown format": (["simulate", TECS, "--duration", "60", "--plot", "{tmp}/run.xyz"], "--plot"),
    "profile into a missing folder": (OPTIMIZE + ["--out", "{tmp}/missing/profile.csv"], "--out"),
    "profile onto a folder": (OPTIMIZE + ["--out", "{tmp}"], "--out"),
    "design folder under a file": (["design", "--out", "{file}/plots"], "--out"),
    "floquet unknown flag": (["floquet", TECS, "--jsn"], "--jsn"),
    "floquet flag with a value": (["floquet", TECS, "--json=yes"], "--json"),
    "unknown command": (["simulation", TECS], "simulation"),
}


@pytest.mark.parametrize("label", sorted(FLAG_CASES))
def test_bad_flag_or_output_path_is_reported_before_any_work(tmp_path, capsys, no_work, label):
    arguments, flag = FLAG_CASES[label]
    (tmp_path / "a_file").write_text("")
    argv = [a.format(tmp=tmp_path, file=tmp_path / "a_file") for a in arguments]
    _one_error_line(capsys, cli.main(argv), flag)
    assert not (tmp_path / "missing").exists()


def test_help_documents_the_exit_statuses(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for status in (cli.EXIT_FAILED, cli.EXIT_BAD_INPUT, cli.EXIT_SLACK, cli.EXIT_BELOW_SURFACE):
        assert f"\n  {status}  " in text


def _chain_file(path: Path, bodies: int) -> None:
    lines = ['name = "long chain"', "[orbit]", "radius = 7.0e6"]
    lines += ["[[bodies]]\nmass = 100.0"] * bodies
    lines += ["[[tethers]]\nlength = 100.0\ndensity = 1.0e-3\naxial_stiffness = 1.0e5"] * (bodies - 1)
    path.write_text("\n".join(lines) + "\n")


def test_info_on_200_bodies_builds_no_model(tmp_path, capsys, no_work):
    path = tmp_path / "chain.toml"
    _chain_file(path, 200)
    assert cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "(200 bodies, 199 tethers, 995 DOF)" in out  # theta, phi, xi, eta, nu per tether
    inputs = out.split("inputs: ")[1].strip().split(", ")
    assert inputs == list(input_names(tc.load_system(path)))
    assert len(inputs) == 600 and inputs[-1] == "thrust_200_z"


def test_input_names_without_a_model_are_the_models():
    system = tc.presets.tecs_reeled(initial=None)
    assert input_names(system) == tc.Model(system).input_names


def test_slack_simulation_exits_with_its_own_status(tmp_path, capsys):
    """A tether compressed at t = 0 (xi_1_1 = -100 m on a 10.5 km tether) goes slack at once: the
    run stops there, the partial results are written and the status is EXIT_SLACK."""
    path = tmp_path / "slack.toml"
    path.write_text((SYSTEMS / "tecs.toml").read_text().replace("xi    = [[64.0]", "xi    = [[-100.0]"))
    out = tmp_path / "slack.csv"
    status = cli.main(["simulate", str(path), "--duration", "100", "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert status == cli.EXIT_SLACK, captured.err
    assert "tether 1 went slack" in captured.err and "Traceback" not in captured.err
    assert "status slack" in captured.out
    assert len(out.read_text().splitlines()) >= 2  # header and the rows up to the slack time


@pytest.mark.parametrize(
    ("initial", "key"),
    [
        ({"theta_2": math.nan}, "initial.theta[2]"),
        ({"xi_1_1_dot": math.inf}, "initial.xi_dot[1][1]"),
        (tc.InitialConditions(qdot={"phi_3": -math.inf}), "initial.phi_dot[3]"),
        ({"length_2": -3.0}, "initial.length[2]"),
    ],
)
def test_simulate_rejects_non_finite_programmatic_initial_states(initial, key):
    system = tc.presets.tecs_reeled(initial=None)
    with pytest.raises(tc.SystemDefinitionError) as info:
        tc.simulate(system, 10.0, initial, progress=False)
    assert info.value.field == key


def test_simulate_rejects_a_full_state_with_a_zero_length():
    model = tc.Model(tc.presets.tecs_reeled(initial=None))
    x0 = tc.equilibrium(model).state[: model.n_q].tolist() + [0.0] * model.n_q
    x0[model.coordinates.index("length_3")] = 0.0
    with pytest.raises(tc.SystemDefinitionError, match=r"initial\.length\[3\]: must be positive"):
        tc.simulate(model, 10.0, x0, progress=False)


def _real_process(*arguments: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tethercontrol.cli", *arguments], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


@pytest.mark.parametrize(
    ("label", "arguments", "named"),
    [
        ("radius 1e308", ["modes", "{bad}"], "orbit.radius"),
        ("infinite duration", ["simulate", TECS, "--duration", "inf"], "--duration"),
        ("CSV into a missing folder", ["simulate", TECS, "--duration", "60", "--out", "{tmp}/missing/x.csv"], "--out"),
        ("deployment tether out of range", OPTIMIZE[:3] + ["9"] + OPTIMIZE[4:], "--tether"),
    ],
)
def test_bad_input_in_a_real_process(tmp_path, label, arguments, named):
    bad = tmp_path / "bad.toml"
    bad.write_text(_orbit("radius = 1e308"))
    proc = _real_process(*(a.format(bad=bad, tmp=tmp_path) for a in arguments))
    assert proc.returncode == cli.EXIT_BAD_INPUT, proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1 and named in proc.stderr, proc.stderr
    assert proc.stdout == ""


def test_info_on_200_bodies_in_a_real_process(tmp_path):
    path = tmp_path / "chain.toml"
    _chain_file(path, 200)
    proc = _real_process("info", str(path), timeout=60.0)
    assert proc.returncode == 0, proc.stderr
    assert "(200 bodies, 199 tethers, 995 DOF)" in proc.stdout


def test_a_preset_name_stands_for_a_system_file(capsys):
    assert cli.main(["info", "tecs-reeled"]) == 0
    assert "TECS (reeled)" in capsys.readouterr().out


def test_a_name_that_is_neither_a_file_nor_a_preset_lists_the_presets(capsys):
    line = _one_error_line(capsys, cli.main(["info", "tecs-upside-down"]), "file", "neither a .toml system file nor a preset")
    assert "tecs-reeled" in line
