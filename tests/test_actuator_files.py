"""Actuators declared by the system (``[[actuators]]``, ``TetheredSystem.actuators``, docs/sensors.md):
read from the file with every problem named, used by the simulator and the LQR workflow unless
given others, followed by the variants, listed by ``info``, and used by the bead model."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import cli

DUMBBELL = """
name = "reeled dumbbell"
[orbit]
radius = 7.0e6
[[bodies]]
mass = 1000.0
[[bodies]]
mass = 500.0
[[tethers]]
length = 2000.0
density = 1e-3
axial_stiffness = 1e3
length_control = "tension"
"""

ACTUATORS = """
[[actuators]]
input = "tension_1"
bandwidth = 0.5
rate_limit = 0.2
[[actuators]]
input = "thrust_2_y"
bandwidth = 0.05
"""


def test_the_file_declares_the_actuators():
    system = tc.loads_system(DUMBBELL + ACTUATORS)
    assert system.actuators == (tc.Actuator("tension_1", 0.5, rate_limit=0.2), tc.Actuator("thrust_2_y", 0.05))
    assert tc.loads_system(DUMBBELL).actuators == ()


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ('input = "tension_1"', 'input = "tension_2"', "actuators[1].input"),  # no second tether
        ('input = "thrust_2_y"', 'input = "tension_1"', "actuators[2].input"),  # two on one input
        ("bandwidth = 0.5", "bandwidth = -0.5", "actuators[1].bandwidth"),
        ("bandwidth = 0.05", "", "actuators[2].bandwidth"),
        ("rate_limit = 0.2", "rate = 0.2", "actuators[1].rate"),
        ("rate_limit = 0.2", "latency = -1.0", "actuators[1].latency"),
        ("bandwidth = 0.5", "bandwidth = 0.5\nimpulse_bit = 0.1", "actuators[1].impulse_bit"),  # not a thruster
    ],
)
def test_bad_actuator_tables_name_the_key(old, new, field):
    text = DUMBBELL + ACTUATORS.replace(old, new, 1)
    with pytest.raises(tc.InputError) as error:
        tc.loads_system(text)
    assert error.value.field == field


def test_the_simulator_and_the_workflow_use_the_declared_actuators():
    """A sampled LQR's run on the declaring system equals the run given the same actuators, to the
    bit; ``actuators=()`` runs without them (and differs: the lags move the loop)."""
    declared = tc.loads_system(DUMBBELL + ACTUATORS + "[initial]\ntheta = [0.05]\n")
    plain = tc.loads_system(DUMBBELL + "[initial]\ntheta = [0.05]\n")
    model = tc.Model(declared)
    controller = tc.controllers.lqr(tc.linearize(model), ["tension_1", "thrust_2_y"], sample_time=20.0)
    times = np.linspace(0.0, 2000.0, 101)
    implicit = tc.simulate(model, 2000.0, controller=controller, t_eval=times, progress=False)
    explicit = tc.simulate(
        tc.Model(plain), 2000.0, controller=controller, t_eval=times, progress=False, actuators=declared.actuators
    )
    none = tc.simulate(model, 2000.0, controller=controller, t_eval=times, progress=False, actuators=())
    assert np.array_equal(implicit.state, explicit.state) and np.array_equal(implicit.inputs, explicit.inputs)
    assert "command_tension_1" in implicit.signals and "command_tension_1" not in none.signals
    assert np.max(np.abs(none["theta_1"] - implicit["theta_1"])) > 1e-4
    study = tc.design_lqr(model, ["tension_1", "thrust_2_y"], sample_time=20.0)
    assert study.actuators == declared.actuators


def thruster_only() -> tc.TetheredSystem:
    """The dumbbell on a fixed tether with the thruster's actuator alone."""
    return tc.loads_system(
        DUMBBELL.replace('length_control = "tension"\n', "") + "[[actuators]]" + ACTUATORS.split("[[actuators]]")[2]
    )


def test_variants_follow_their_inputs():
    system = tc.loads_system(DUMBBELL + ACTUATORS)
    assert [a.input for a in tc.system.passive_system(system).actuators] == ["thrust_2_y"]  # the reel is locked
    fixed = thruster_only()
    assert fixed.actuators == (tc.Actuator("thrust_2_y", 0.05),)
    assert tc.segmented(fixed, 1, 2).actuators == ()  # the bodies are renumbered


def test_info_lists_them_and_the_bead_model_uses_them(tmp_path, capsys):
    """``info`` lists the declared actuators; a sampled LQR on the beads goes through the declared
    thruster lag unless ``actuators=()`` (and then differs)."""
    path = tmp_path / "dumbbell.toml"
    path.write_text(DUMBBELL + ACTUATORS)
    assert cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "actuator on tension_1: bandwidth 0.5 rad/s, rate 0.2 N/s" in out and "actuator on thrust_2_y" in out
    fixed = thruster_only()
    controller = tc.controllers.lqr(tc.linearize(fixed), ["thrust_2_y"], sample_time=20.0)
    options = {"initial": {"theta_1": 0.05}, "controller": controller, "truth": "beads", "beads": 2}
    declared = tc.simulate(fixed, 200.0, **options)
    none = tc.simulate(fixed, 200.0, actuators=(), **options)
    assert "command_thrust_2_y" in declared.signals and "command_thrust_2_y" not in none.signals
    assert np.max(np.abs(declared.inputs - none.inputs)) > 1e-3


def test_the_cli_flag_takes_a_tables_keys():
    """``--actuator INPUT=BANDWIDTH[,KEY=VALUE...]`` reads the keys of an ``[[actuators]]`` table."""
    from tethercontrol.cli.arguments import actuator_flag

    assert actuator_flag("tension_1=10") == tc.Actuator("tension_1", 10.0)
    assert actuator_flag("tension_1=0.5,rate_limit=0.2,acceleration_limit=2") == tc.Actuator(
        "tension_1", 0.5, rate_limit=0.2, acceleration_limit=2.0
    )
    assert actuator_flag("thrust_2_y=0.05,latency=10,impulse_bit=0.01") == tc.Actuator(
        "thrust_2_y", 0.05, latency=10.0, impulse_bit=0.01
    )


@pytest.mark.parametrize(
    "text, named",
    [
        ("tension_1", "must be INPUT=BANDWIDTH[,KEY=VALUE...]"),
        ("tension_1=fast", "bandwidth: must be a number in rad/s"),
        ("tension_1=10,rate=5", "'rate' is not KEY=VALUE with KEY one of acceleration_limit, impulse_bit, latency, rate_limit"),
        ("tension_1=10,rate_limit=-5", "rate_limit: must be a finite number > 0"),
        ("tension_1=10,latency=x", "latency: must be a number in s"),
        ("tension_1=10,latency=1,latency=2", "latency: given twice"),
        ("tension_1=10,impulse_bit=0.1", "impulse_bit: applies to thrust inputs only"),
    ],
)
def test_a_bad_cli_actuator_exits_2_naming_the_key(capsys, text, named):
    assert cli.main(["design", "--actuator", text, "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith(f"error: argument --actuator: {named}"), captured.err
