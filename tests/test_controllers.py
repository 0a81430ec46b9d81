"""The controller contract (absolute, named inputs; everything else held at its nominal value) and
how every family is built: inputs, weights with documented defaults, one Limits type."""

import math

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.controllers import Limits
from tethercontrol.system.profiles import PaperEq32

PUSH = 0.2  # N, radial thrust on the subsatellite
DURATION = 300.0  # s: a twentieth of an orbit, short against the reel's length drift at constant tension
TIMES = np.linspace(0.0, DURATION, 31)
TOLERANCE = 1e-10


@pytest.fixture(scope="module")
def reel():
    """A 500 kg subsatellite on a 20 km reeled tether, and its equilibrium (nominal reel tension)."""
    model = tc.Model(tc.presets.retrieval_two_body())
    return model, tc.equilibrium(model)


class ConstantLaw(tc.ContinuousController):
    """Sets ``input_names`` to the constant absolute ``values`` (DAE parameters)."""

    def __init__(self, inputs, values):
        self.input_names, self.values = tuple(inputs), np.asarray(values, float)

    def structure(self):
        return ("constant", self.input_names)

    def parameters(self):
        return self.values

    def law(self, model, x, t, p):
        return ca.vertcat(*[p[k] for k in range(len(self.input_names))])


class ConstantSampled(tc.SampledController):
    sample_time = 50.0

    def __init__(self, inputs, values):
        self.input_names, self.values = tuple(inputs), np.asarray(values, float)

    def compute(self, t, x):
        return self.values


def _run(model, **options):
    return tc.simulate(
        model, DURATION, {"theta_1": 0.01}, t_eval=TIMES, rtol=TOLERANCE, atol=TOLERANCE, progress=False, **options
    )


def test_controllers_set_absolute_named_inputs_and_nothing_is_added(reel):
    """A law that sets the reel tension to its nominal value and pushes radially is the open loop with
    that push held: were the nominal tension added to the law's output, the reel would pull twice as
    hard. Every input the controllers do not name stays at its nominal value."""
    model, eq = reel
    nominal = eq.inputs[model.input_names.index("tension_1")]
    held = _run(model, inputs={"thrust_2_x": PUSH})
    continuous = _run(model, controller=ConstantLaw(["tension_1", "thrust_2_x"], [nominal, PUSH]))
    sampled = _run(model, controller=ConstantSampled(["thrust_2_x"], [PUSH]))
    expected = eq.inputs.copy()
    expected[model.input_names.index("thrust_2_x")] = PUSH
    for run in (held, continuous, sampled):
        assert run.status == "completed"
        np.testing.assert_array_equal(run.inputs, np.tile(expected, (len(TIMES), 1)))
    # Three routes through the same equations (the held input, the law inside the DAE, the sampled
    # hold): the same response to the integrator tolerance (rtol = atol = 1e-10 on 1e-2 rad, 1e4 m).
    for run in (continuous, sampled):
        np.testing.assert_allclose(run["theta_1"], held["theta_1"], rtol=0, atol=1e-8)
        np.testing.assert_allclose(run.lengths, held.lengths, rtol=0, atol=1e-5)
    assert abs(held["theta_1"][-1] - _run(model)["theta_1"][-1]) > 1e-6  # and the push does move it


def test_a_controller_that_breaks_the_contract_is_told_so(reel):
    model, _ = reel
    with pytest.raises(ValueError, match=r"controller.input_names: unknown inputs \['thrust_3_x'\]"):
        _run(model, controller=ConstantSampled(["thrust_3_x"], [PUSH]))
    with pytest.raises(ValueError, match="controller.input_names: thrust_2_x given more than once"):
        _run(model, controller=ConstantSampled(["thrust_2_x", "thrust_2_x"], [PUSH, PUSH]))
    with pytest.raises(ValueError, match="controller.input_names: choose at least one input"):
        _run(model, controller=ConstantSampled([], []))
    with pytest.raises(ValueError, match=r"controller.compute: must return 1 inputs, one per controller.input_names"):
        _run(model, controller=ConstantSampled(["thrust_2_x"], [PUSH, PUSH]))
    short = ConstantLaw(["tension_1", "thrust_2_x"], [1.0, PUSH])
    short.law, short.structure = (lambda model, x, t, p: p[0]), (lambda: ("short law",))
    with pytest.raises(
        ValueError, match=r"controller.law: must return 2 inputs, one per controller.input_names \(got shape \(1, 1\)\)"
    ):
        _run(model, controller=short)


@pytest.fixture(scope="module")
def reeled_tecs():
    return tc.linearize(tc.Model(tc.presets.tecs_reeled(initial=None)))


def test_lqr_default_weights_are_the_documented_scales(reeled_tecs):
    lin = reeled_tecs
    controller = tc.controllers.lqr(lin, ["tension_2", "thrust_4_y"])
    design = controller.design
    q = dict(zip(lin.state_names, np.diag(design.Q), strict=True))
    assert q["theta_1"] == q["phi_3"] == pytest.approx(1 / 0.01**2)
    assert q["theta_2_dot"] == pytest.approx(1 / (0.01 * lin.orbital_rate) ** 2)
    assert q["length_2"] == q["xi_2_1"] == pytest.approx(1.0)
    assert q["length_2_dot"] == pytest.approx(1 / 0.1**2) and q["xi_2_1_dot"] == q["eta_1_1_dot"] == 0.0
    np.testing.assert_allclose(np.diag(design.R), [1 / 10.0**2, 1.0])
    assert controller.input_names == ("tension_2", "thrust_4_y")
    tuned = tc.controllers.lqr(lin, ["tension_2", "thrust_4_y"], weights={"theta_1": 5.0, "thrust_4_y": 2.0}).design
    assert tuned.Q[0, 0] == 5.0 and tuned.R[1, 1] == 2.0
    with pytest.raises(ValueError, match=r"weights: unknown name 'theta_9'"):
        tc.controllers.lqr(lin, ["tension_2"], weights={"theta_9": 1.0})
    with pytest.raises(ValueError, match=r"weights\['theta_1'\]: must be a finite number >= 0"):
        tc.controllers.lqr(lin, ["tension_2"], weights={"theta_1": math.nan})


def test_lqr_limits_clip_absolute_inputs(reeled_tecs):
    """The sampled design returns clip(u0 - K dx): far from the operating point the limits hold."""
    lin = reeled_tecs
    limits = Limits(bounds={"tension": (300.0, 450.0), "thrust": (-2.0, 2.0), "thrust_4_z": (-0.5, 0.5)})
    inputs = ["tension_2", "thrust_1_x", "thrust_4_z"]
    controller = tc.controllers.lqr(lin, inputs, limits=limits, sample_time=20.0)
    low, high = limits.input_bounds(inputs)
    np.testing.assert_array_equal(low, [300.0, -2.0, -0.5])
    np.testing.assert_array_equal(high, [450.0, 2.0, 0.5])
    for sign in (1.0, -1.0):
        x = lin.state.copy()
        x[lin.state_names.index("theta_2")] += sign * 0.5
        x[lin.state_names.index("phi_3")] += sign * 0.5
        u = controller.compute(0.0, x)
        unclipped = lin.select_inputs(inputs).inputs - controller.design.K @ (x - lin.state)
        assert np.any((unclipped < low) | (unclipped > high))  # the limits bind here
        np.testing.assert_array_equal(u, np.clip(unclipped, low, high))
    near = controller.compute(0.0, lin.state)
    np.testing.assert_allclose(near, lin.select_inputs(inputs).inputs, rtol=0, atol=1e-12)  # absolute: u0 at x0


def test_limits_are_checked_and_a_limit_a_family_cannot_hold_is_refused(reeled_tecs):
    with pytest.raises(ValueError, match=r"limits.bounds\['tension'\]: low 5.0 is above high 1.0"):
        Limits(bounds={"tension": (5.0, 1.0)})
    with pytest.raises(ValueError, match=r"limits.tension_window\[0\]: must be a number or None"):
        Limits(tension_window=(math.nan, None))
    with pytest.raises(ValueError, match=r"limits.reel_rate: must be a finite number > 0"):
        Limits(reel_rate=-1.0)
    with pytest.raises(ValueError, match=r"limits.bounds: \['thrust_9_x'\] is neither an input kind"):
        Limits(bounds={"thrust_9_x": (0.0, 1.0)}).input_bounds(["thrust_1_x"])
    assert Limits(bounds={"tension": (None, math.inf)}).input_bounds(["tension_1"]) == (-np.inf, np.inf)
    lin = reeled_tecs
    with pytest.raises(ValueError, match=r"limits.tension_window: lqr cannot hold it"):
        tc.controllers.lqr(lin, ["tension_1"], limits=Limits(tension_window=(350.0, None)))
    with pytest.raises(ValueError, match=r"limits.reel_rate: mpc cannot hold it"):
        tc.controllers.mpc(lin, ["tension_1"], sample_time=30.0, limits=Limits(reel_rate=1.0))


def test_reel_laws_drive_one_reel_with_documented_default_gains():
    system = tc.presets.retrieval_two_body()
    profile = PaperEq32(final_length=2.0e3, duration=30000.0)
    law = tc.controllers.libration_feedback(system, ["tension_1"], profile=profile)
    assert law.input_names == ("tension_1",) and law.gains == {
        "k_length": 4.0,
        "k_rate": 1.4,
        "k_angle": 0.0,
        "k_angle_rate": 1.0,
    }
    assert (law.floor, law.ceiling) == (0.0, math.inf)  # default: a tether can only pull
    tuned = tc.controllers.rupp(
        system, ["tension_1"], profile=profile, weights={"k_rate": 2.0}, limits=Limits({"tension": (1.0, 60.0)})
    )
    assert tuned.gains == {"k_length": 4.0, "k_rate": 2.0} and (tuned.floor, tuned.ceiling) == (1.0, 60.0)
    with pytest.raises(ValueError, match=r"inputs: rupp drives one reel tension, one of \['tension_1'\]"):
        tc.controllers.rupp(system, ["thrust_2_x"], profile=profile)
    with pytest.raises(ValueError, match=r"weights: unknown name 'k_angle'"):
        tc.controllers.rupp(system, ["tension_1"], profile=profile, weights={"k_angle": 1.0})
    with pytest.raises(ValueError, match=r"limits.tension_window: libration_feedback cannot hold it"):
        tc.controllers.libration_feedback(system, ["tension_1"], profile=profile, limits=Limits(tension_window=(1.0, None)))


def test_controller_families_are_reached_through_tc_controllers():
    for name in ("lqr", "mpc", "rupp", "libration_feedback", "optimal_deployment", "Limits", "ClosedLoopComparison"):
        assert name in dir(tc.controllers)
        assert callable(getattr(tc.controllers, name)), name
    import tethercontrol.controllers.linear_quadratic  # noqa: F401  (importing a submodule hides no family)
    from tethercontrol.sim.contract import ContinuousController, SampledController

    assert callable(tc.controllers.lqr) and callable(tc.controllers.mpc)
    assert tc.ContinuousController is ContinuousController and tc.SampledController is SampledController


def test_design_limit_flags_that_make_no_limits_exit_2_before_any_work(capsys):
    from tethercontrol.cli import main

    assert main(["design", "--thrust-limit", "-5", "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    # One line naming the flag, from the argument check that runs before any work.
    assert captured.err.count("\n") == 1
    assert captured.err.startswith("error: argument --thrust-limit: must be a finite number > 0")
