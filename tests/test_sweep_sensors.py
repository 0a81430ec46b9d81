"""Sweeps through sensors: the ``lqg`` scenario closes the loop through the system file's
``[[sensors]]`` (``tc.controllers.lqg``), its noise drawn from each run's own seed, and sensor values
are dispersions by path (``sensors[k].noise``, ``.bias``, ``.latency``)."""

import math
from pathlib import Path

import pytest

import tethercontrol as tc
from tethercontrol.sweeps import rerun

# The rigid reeled 20 km retrieval dumbbell of tests/test_lqg.py, with its three sensors.
SYSTEM = """name = "reeled dumbbell"
[orbit]
radius = 6.657e6
[[bodies]]
mass = 1.0e5
[[bodies]]
mass = 500.0
[[tethers]]
length = 20.0e3
density = 5.76e-3
axial_stiffness = 2.8e5
modes = { longitudinal = 0, in_plane = 0, out_of_plane = 0 }
length_control = "tension"
[[sensors]]
name = "los_theta_1"
noise = 1.0e-4
sample_time = 5.0
[[sensors]]
name = "los_phi_1"
noise = 1.0e-4
sample_time = 5.0
[[sensors]]
name = "reel_length_1"
noise = 0.1
sample_time = 5.0
[initial]
theta = [0.02]
phi = [0.02]
"""
SWEEP = """system = "reeled.toml"
scenario = "lqg"
duration = 600.0
runs = 3
seed = 11
[dispersions]
"sensors[1].noise" = { uniform = [5.0e-5, 2.0e-4] }   # rad
[options]
inputs = ["tension_1", "thrust_2_y", "thrust_2_z"]
"""


def _write(folder: Path, sweep: str = SWEEP) -> Path:
    (folder / "reeled.toml").write_text(SYSTEM)
    (folder / "lqg.toml").write_text(sweep)
    return folder / "lqg.toml"


def test_an_lqg_sweep_disperses_the_sensor_noise_and_reruns_each_run_exactly(tmp_path):
    path = _write(tmp_path)
    result = tc.sweep(path, tmp_path / "out", workers=1, progress=False)
    frame = result.frame
    assert list(frame["status"]) == ["ok"] * 3
    assert frame["sensors[1].noise"].between(5.0e-5, 2.0e-4).all() and frame["sensors[1].noise"].nunique() == 3
    spec = tc.load_sweep(path)
    # A rerun draws the same parameters and the same sensor noise (the run's seed): the same run.
    again = rerun(spec, 1)
    row = frame.loc[frame["run"] == 1].iloc[0]
    assert float(abs(again["theta_1"]).max()) == row["max_abs_theta_1"]
    assert math.isfinite(row["control_energy_tension"])


@pytest.mark.parametrize(
    ("dispersion", "message"),
    [
        ('"sensors[4].noise" = { uniform = [0.0, 1.0] }', "declares 3 sensor"),
        ('"sensors[1].gain" = { uniform = [0.0, 1.0] }', "not a sensor value"),
    ],
)
def test_bad_sensor_paths_are_named(tmp_path, dispersion, message):
    sweep = SWEEP.replace('"sensors[1].noise" = { uniform = [5.0e-5, 2.0e-4] }   # rad', dispersion)
    with pytest.raises(tc.InputError, match=message):
        tc.load_sweep(_write(tmp_path, sweep))


def test_the_lqg_scenario_needs_declared_sensors(tmp_path):
    path = _write(
        tmp_path,
        SWEEP.replace(
            '"sensors[1].noise" = { uniform = [5.0e-5, 2.0e-4] }   # rad', '"bodies[2].mass" = { uniform = [400.0, 600.0] }'
        ),
    )
    (tmp_path / "reeled.toml").write_text(SYSTEM.split("[[sensors]]")[0] + "[initial]\ntheta = [0.02]\n")
    with pytest.raises(tc.InputError, match="declare \\[\\[sensors\\]\\]"):
        tc.load_sweep(path)


def test_a_negative_noise_fails_that_run_naming_the_path(tmp_path):
    sweep = SWEEP.replace("uniform = [5.0e-5, 2.0e-4]", "uniform = [-2.0e-4, -1.0e-4]").replace("runs = 3", "runs = 1")
    spec = tc.load_sweep(_write(tmp_path, sweep))
    with pytest.raises(tc.InputError, match=r"sensors\[1\]\.noise"):
        spec.run_system(spec.values(0))


def test_an_lqg_sweep_runs_on_the_bead_model_through_the_same_sensors(tmp_path):
    """With ``truth = "beads"`` the lqg scenario closes the same LQG on the beads (the sensors read
    there, truth/sensing.py): the row is the metrics of ``rerun``'s BeadResult."""
    from tethercontrol.sweeps.metrics import metrics
    from tethercontrol.sweeps.runner import run_one
    from tethercontrol.truth.result import BeadResult

    spec = tc.load_sweep(_write(tmp_path, SWEEP.replace("duration = 600.0", 'duration = 600.0\ntruth = "beads"\nbeads = 2')))
    row = run_one(spec, 0)
    assert row["status"] == "ok", row["message"]
    result = rerun(spec, 0)
    assert isinstance(result, BeadResult)
    for name, value in metrics(result, controlled=True).items():
        assert row[name] == value or (math.isnan(row[name]) and math.isnan(value)), name
