"""The TECS LQG case of issue 23 (examples/tecs_lqg.py), shortened: the numbers of docs/validation.md,
"TECS LQG through reel tensions, reel lengths and platform GPS".

* The issue's sensor set (reel tensions, reel lengths, GPS of the end platforms) is not detectable:
  tether 2's out-of-plane transverse mode is unseen (observability ~1e-10) and neutrally stable, and
  ``with_estimator`` refuses it naming that mode; the station's GPS makes it seen (~2e-7) and the
  filter exists.
* 600 s of the nonlinear loop from 0.02 rad (seed 0, the example's process noise, 0.1x the
  default): the output-feedback run is completed; its estimation error of tether 1's librations is
  below 1e-4 rad and tether 3's below 3e-3 after 400 s, the middle tether's below 1.5e-2 after 500 s
  (the filter, told little process noise, converges over the first orbit; the goal, 1e-3 after one
  orbit, is the example's two-orbit run, docs/validation.md), and its librations stay within 0.01
  rad of the full-state sampled LQR's (the same law). About 40 s: marked slow.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tecs_lqg.py"


def _case():
    spec = importlib.util.spec_from_file_location("tecs_lqg_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def case():
    return _case()


@pytest.fixture(scope="module")
def lin(case):
    return tc.linearize(tc.Model(case.system()))


def test_end_platform_gps_is_not_detectable_and_the_station_fixes_it(case, lin):
    end_only = [s.name for s in case.sensors(station=False)]
    worst = min(tc.observability(lin, end_only), key=lambda o: o.observability)
    assert (worst.mode.kind, worst.mode.tether) == ("out-of-plane transverse", 2)
    assert worst.observability < 1e-9  # measured 1.1e-10
    assert abs(worst.mode.eigenvalue.real) < 1e-9 * abs(worst.mode.eigenvalue)  # neutrally stable
    feedback, _ = case.design(lin)
    with pytest.raises(InputError, match="out-of-plane transverse, tether 2"):
        tc.controllers.with_estimator(feedback, lin, case.sensors(station=False))
    seen = min(tc.observability(lin, [s.name for s in case.sensors()]), key=lambda o: o.observability)
    assert seen.observability > 1e-7  # measured 1.95e-7
    _, estimated = case.design(lin)
    assert np.abs(np.linalg.eigvals(estimated.design.error_matrix())).max() < 1.0


@pytest.mark.slow
def test_output_feedback_follows_the_full_state_loop(case):
    runs = case.run(600.0, seed=0, passive=False)
    lqr, _ = runs["LQR (full state)"]
    lqg, _ = runs["LQG (output feedback)"]
    for start, bound, names in (
        (400.0, 1e-4, ("theta_1", "phi_1")),  # measured 2.6e-5, 3.8e-5
        (400.0, 3e-3, ("theta_3", "phi_3")),  # measured 1.9e-3, 6.1e-4
        (500.0, 1.5e-2, ("theta_2", "phi_2")),  # the middle tether's converge slowest: measured 9.8e-3, 5.2e-3
    ):
        late = lqg.t >= start
        for name in names:
            assert np.abs(lqg[f"estimation_error_{name}"][late]).max() < bound, name
    for name in case.ANGLES:  # measured at most 6.0e-3 rad (phi_2)
        assert np.abs(lqg[name] - lqr[name]).max() < 0.01, name
