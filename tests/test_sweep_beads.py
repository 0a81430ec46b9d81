"""Sweeps on the bead truth model (``truth = "beads"`` in a sweep file): a row's metrics are those
of ``tc.simulate(..., truth="beads")`` of the run's system, for the open-loop and the sampled LQR
scenarios, and what the beads need is asked for in one line naming the key."""

import math

import pytest

import tethercontrol as tc
from tethercontrol.sweeps.metrics import metrics
from tethercontrol.sweeps.runner import rerun, run_one
from tethercontrol.system.files import ConfigError
from tethercontrol.truth.result import BeadResult

DUMBBELL = """name = "dumbbell"
[orbit]
radius = 6.9e6
[[bodies]]
mass = 1000.0
[[bodies]]
mass = 200.0
[[tethers]]
length = 5000.0
density = 5.0e-3
axial_stiffness = 5.0e4
modes = { longitudinal = 1, in_plane = 0, out_of_plane = 0 }
[initial]
theta = [0.05]
"""
OPEN_LOOP = """system = "dumbbell.toml"
scenario = "simulate"
duration = 1000.0
truth = "beads"
beads = 2
[grid]
"bodies[2].mass" = [150.0, 250.0]
"""
SAMPLED_LQR = """system = "dumbbell.toml"
scenario = "lqr"
duration = 3000.0
truth = "beads"
beads = 2
runs = 1
[dispersions]
"initial.theta[1]" = { uniform = [0.03, 0.06] }
[options]
inputs = ["thrust_2_x", "thrust_2_y", "thrust_2_z"]
thrust_limit = 0.2
sample_time = 10.0
"""


def sweep_file(folder, text: str):
    (folder / "dumbbell.toml").write_text(DUMBBELL)
    path = folder / "beads.toml"
    path.write_text(text)
    return tc.load_sweep(path)


def test_an_open_loop_row_is_the_bead_models_run_of_its_system(tmp_path):
    """Each run's row holds the metrics of tc.simulate(truth="beads", beads=2) of the run's system,
    exactly (the same run), not the design model's: the least tension differs by 4.8 % and 2.5 %
    (at K = 2 a segment's tension is that of a third of the tether)."""
    spec = sweep_file(tmp_path, OPEN_LOOP)
    assert spec.simulate_options == {"truth": "beads", "beads": 2}
    for run in range(spec.runs):
        row = run_one(spec, run)
        assert row["status"] == "ok", row["message"]
        system = spec.run_system(spec.values(run))
        direct = tc.simulate(system, spec.duration, truth="beads", beads=2, progress=False)
        assert isinstance(direct, BeadResult)
        for name, value in metrics(direct, controlled=False).items():
            assert row[name] == value, name
        design = metrics(tc.simulate(system, spec.duration, progress=False), controlled=False)
        assert abs(row["min_tension"] / design["min_tension"] - 1.0) > 1e-2  # measured 4.8 % and 2.5 %


def test_a_sampled_lqr_row_runs_the_design_on_the_beads(tmp_path):
    """The lqr scenario with a sample time designs the discrete LQR at the run's numbers and closes it
    on the beads: the row is rerun's result, a BeadResult, with finite settling and control energy."""
    spec = sweep_file(tmp_path, SAMPLED_LQR)
    row = run_one(spec, 0)
    assert row["status"] == "ok", row["message"]
    result = rerun(spec, 0)
    assert isinstance(result, BeadResult)
    for name, value in metrics(result, controlled=True).items():
        assert row[name] == value or (math.isnan(row[name]) and math.isnan(value)), name
    assert math.isfinite(row["settling_theta_1"]) and row["control_energy_thrust"] > 0.0


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('truth = "beads"', 'truth = "lumped"', 'truth: must be "beads"'),
        ('truth = "beads"\n', "", 'beads: is the bead model\'s resolution: give it with truth = "beads"'),
        ("beads = 2", "beads = 0", "beads: must be >= 1 bead per tether"),
        ("sample_time = 10.0", "sample_time = -1.0", "options.sample_time: must be a positive number"),
        ("sample_time = 10.0\n", "", "options.sample_time: the bead model takes a sampled controller"),
    ],
)
def test_what_the_beads_need_is_asked_for_naming_the_key(tmp_path, old, new, message):
    text = SAMPLED_LQR.replace(old, new)
    assert text != SAMPLED_LQR
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        sweep_file(tmp_path, text)
