"""System files: the paper's systems load to the presets; every kind of bad input names file and key."""

import subprocess
import sys
from pathlib import Path

import pytest

import tethercontrol as tc
from tethercontrol.cli import main
from tethercontrol.system import presets

from .systems import DUMBBELL

SYSTEMS = Path(__file__).resolve().parents[1] / "examples" / "systems"

FILE_PRESETS = {
    "tecs.toml": presets.tecs,
    "tecs_damped.toml": lambda: presets.tecs(0.012),
    "tecs_deployment.toml": presets.tecs_deployment,
    "table1_case1.toml": lambda: presets.table1_three_body(1 / 5),
    "table1_case2.toml": lambda: presets.table1_three_body(1 / 3),
    "table1_case3.toml": lambda: presets.table1_three_body(1.0),
    "table2_case1.toml": lambda: presets.table2_two_body(1),
    "table2_case2.toml": lambda: presets.table2_two_body(2),
    "table2_case3.toml": lambda: presets.table2_two_body(3),
    "table3_ten_probe.toml": presets.table3_ten_probe,
}


@pytest.mark.parametrize("filename", sorted(FILE_PRESETS))
def test_example_files_load_to_the_presets(filename):
    loaded = tc.load_system(SYSTEMS / filename)
    preset = FILE_PRESETS[filename]()
    assert loaded.bodies == preset.bodies
    assert loaded.tethers == preset.tethers
    assert loaded.orbit == preset.orbit
    assert loaded.initial == preset.initial
    assert loaded.structural_damping_ratio == preset.structural_damping_ratio


def test_every_example_file_is_covered():
    assert {p.name for p in SYSTEMS.glob("*.toml")} == set(FILE_PRESETS)


GOOD = DUMBBELL

BAD_CASES = {
    "unknown top key": ("colour = 1\n" + GOOD, "colour"),
    "unknown tether key": (GOOD + "lenght = 3\n", "tethers[1].lenght"),
    "wrong type": (GOOD.replace("mass = 100.0", 'mass = "heavy"'), "bodies[2].mass"),
    "non-positive mass": (GOOD.replace("mass = 100.0", "mass = -5.0"), "bodies[2].mass"),
    "zero length": (GOOD.replace("length = 1.0e3", "length = 0.0"), "tethers[1].length"),
    "negative density": (GOOD.replace("density = 1.0e-3", "density = -1.0e-3"), "tethers[1].density"),
    "zero stiffness": (GOOD.replace("axial_stiffness = 1.0e5", "axial_stiffness = 0"), "tethers[1].axial_stiffness"),
    "negative modes": (GOOD + "modes = { longitudinal = -1 }\n", "tethers[1].modes.longitudinal"),
    "tether count": (GOOD + "[[tethers]]\nlength = 1.0\ndensity = 0.0\naxial_stiffness = 1.0\n", "tethers"),
    "missing orbit": (GOOD.replace("[orbit]\nradius = 6.9e6\n", ""), "orbit"),
    "bad eccentricity": (GOOD.replace("radius = 6.9e6", "semi_major_axis = 7e6\neccentricity = 1.5"), "orbit.eccentricity"),
    "bad length control": (GOOD + 'length_control = "wound"\n', "tethers[1].length_control"),
    "profile without prescribed": (
        GOOD + 'profile = { kind = "paper-eq32", final_length = 2e3, duration = 10.0 }\n',
        "tethers[1].profile",
    ),
    "bad profile kind": (GOOD + 'length_control = "prescribed"\nprofile = { kind = "spiral" }\n', "tethers[1].profile.kind"),
    "deployer emptied": (
        GOOD.replace("mass = 1000.0", "mass = 1.0")
        + 'length_control = "prescribed"\nprofile = { kind = "paper-eq32", final_length = 5e3, duration = 10.0 }\n',
        "tethers[1].profile",
    ),
    "initial wrong shape": (GOOD + "[initial]\ntheta = [0.1, 0.2]\n", "initial.theta"),
    "initial wrong modes": (GOOD + "[initial]\nxi = [[1.0, 2.0]]\n", "initial.xi[1]"),
    "two infinite bodies": (GOOD.replace("mass = 1000.0", "mass = inf").replace("mass = 100.0", "mass = inf"), "bodies"),
    "not toml": ("[[bodies]\nmass = 1", "toml"),
}


@pytest.mark.parametrize("label", sorted(BAD_CASES))
def test_bad_system_files_name_the_field_and_the_file(tmp_path, label, capsys):
    text, field = BAD_CASES[label]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(tc.ConfigError) as info:
        tc.load_system(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {field}: "), message
    assert "\n" not in message
    # The CLI prints exactly that line on stderr and exits with status 2.
    assert main(["equilibrium", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == f"error: {message}"
    assert captured.out == ""


def test_cli_bad_file_has_no_traceback_in_a_real_process(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_CASES["negative density"][0])
    proc = subprocess.run([sys.executable, "-m", "tethercontrol.cli", "modes", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().endswith("tethers[1].density: must be >= 0 (got -0.001)")


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(tc.ConfigError, match="file: cannot be read"):
        tc.load_system(tmp_path / "nope.toml")


def test_good_file_loads():
    system = tc.loads_system(GOOD, "good.toml")
    assert system.n_bodies == 2 and system.tethers[0].modes == tc.Modes(1, 1, 1)


def test_cli_simulate_writes_csv_and_plot(tmp_path, capsys):
    out, plot = tmp_path / "run.csv", tmp_path / "run.png"
    status = main(
        ["simulate", str(SYSTEMS / "tecs.toml"), "--duration", "600", "--out", str(out), "--plot", str(plot), "--no-progress"]
    )
    assert status == 0
    header = out.read_text().splitlines()[0].split(",")
    for column in ("t", "theta_1", "nu_3_1", "length_1", "stretch_3", "tension_2", "hamiltonian"):
        assert column in header
    assert plot.stat().st_size > 10_000
    assert "600 s simulated" in capsys.readouterr().out


def test_cli_simulate_without_duration_names_the_field(tmp_path, capsys):
    path = tmp_path / "nodur.toml"
    path.write_text(GOOD)
    assert main(["simulate", str(path)]) == 2
    assert "simulation.duration" in capsys.readouterr().err


def test_cli_json_outputs(capsys):
    import json

    assert main(["modes", str(SYSTEMS / "tecs.toml"), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["system"] == "TECS" and len(payload["modes"]) == 15
    assert set(payload["modes"][0]) == {
        "index",
        "real",
        "imag",
        "frequency_ratio",
        "damping_ratio",
        "kind",
        "tether",
        "participation",
    }
    assert [m["imag"] for m in payload["modes"]] == sorted(m["imag"] for m in payload["modes"])
    assert payload["equilibrium"]["stretch"][0] == pytest.approx(67.835, rel=1e-4)
    assert main(["equilibrium", str(SYSTEMS / "tecs.toml"), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload) == {"system", "orbital_rate", "q", "stretch", "tension", "hamiltonian"}
    assert payload["q"]["theta_1"] == 0.0 and payload["q"]["xi_1_1"] == pytest.approx(67.835, rel=1e-4)
