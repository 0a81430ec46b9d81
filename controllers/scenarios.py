"""Canonical closed-loop scenarios and their key figures (examples, regression baselines and tests).

Each scenario is a nonlinear simulation of a controller in the full model:

* ``tecs_lqr_tensions`` — TECS with all three reels, Fig. 3 initial conditions, LQR on the three reel
  tensions only, two orbits;
* ``tecs_lqr_tensions_thrusters`` — the same with 3-axis thrusters on both end platforms;
* ``retrieval_prescribed`` — the 500 kg subsatellite retrieved from 20 km to 2 km in six orbits by a
  prescribed Eq. (32) length law (no feedback), then one orbit of stationkeeping;
* ``retrieval_rupp`` / ``retrieval_libration`` — the same retrieval commanded to the reel through
  Rupp's length/rate law and through the law with libration feedback (controllers/tension.py);
* ``tecs_window_lqr`` / ``tecs_window_mpc`` — TECS with reels and the paper's 1.2 % structural
  damping, one orbit from the Fig. 3 initial conditions, under a tension window of
  [350, 410] N: saturated LQR, and linear MPC holding the window (3 N margin inside it).

``analysis.key_figures`` reduces a result to the numbers the regression tests compare: settling time
of each libration angle (last time |angle| exceeds 10 % of its initial value), peak and minimum
tension, and control energy (integral of the squared input deviation, per input kind).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import tethercontrol as tc
from tethercontrol.profiles import PaperEq32

from .limits import Limits
from .linear_quadratic import LQRController, lqr
from .predictive import MPCController, mpc
from .tension import libration_feedback, rupp

TECS_LIMITS = Limits(bounds={"tension": (1.0, 2000.0), "thrust": (-20.0, 20.0)})  # N
RETRIEVAL_LIMITS = Limits(bounds={"tension": (1.0, None)})  # N: a reel keeps the tether taut
TENSIONS = ["tension_1", "tension_2", "tension_3"]
END_THRUSTERS = [f"thrust_{i}_{axis}" for i in (1, 4) for axis in "xyz"]
RETRIEVAL_ORBITS = 6.0
OUTPUTS = 2001
RTOL = ATOL = 1e-7
# The retrievals end near slack with lightly damped tether oscillations: their minimum tension
# converges only below rtol 1e-9 (1.2 % apart between 1e-7 and 1e-9, 6e-4 between 1e-10 and 1e-11).
RETRIEVAL_TOL = 1e-10
WINDOW = (350.0, 410.0)  # N, tension window of the MPC scenario
WINDOW_MARGIN = 3.0  # N, how far inside the window the MPC constrains its linear prediction
MPC_SAMPLE_TIME = 30.0  # s
MPC_HORIZON = 20


@dataclass
class Scenario:
    name: str
    result: tc.SimulationResult
    controller: LQRController | MPCController | tc.ContinuousController | None = None


def _orbit(system: tc.TetheredSystem) -> float:
    return 2.0 * math.pi / system.orbit.mean_motion


def tecs_lqr(inputs: list[str], name: str, orbits: float = 2.0) -> Scenario:
    system = tc.presets.tecs_reeled()
    model = tc.Model(system)
    lin = tc.linearize(model)
    controller = lqr(lin, inputs, limits=TECS_LIMITS)
    duration = orbits * _orbit(system)
    result = tc.simulate(
        model,
        duration,
        controller=controller,
        t_eval=np.linspace(0.0, duration, OUTPUTS),
        rtol=RTOL,
        atol=ATOL,
        progress=False,
    )
    return Scenario(name, result, controller)


def tecs_window(controller: str) -> Scenario:
    """``controller``: "lqr" (saturated LQR) or "mpc", on the damped reeled TECS (module docstring)."""
    system = dataclasses.replace(tc.presets.tecs_reeled(), structural_damping_ratio=0.012)
    model = tc.Model(system)
    lin = tc.linearize(model)
    duration = _orbit(system)
    times = np.linspace(0.0, duration, OUTPUTS)
    inputs = TENSIONS + END_THRUSTERS
    if controller == "lqr":
        law = lqr(lin, inputs, limits=TECS_LIMITS)
    else:
        window = (WINDOW[0] + WINDOW_MARGIN, WINDOW[1] - WINDOW_MARGIN)
        limits = dataclasses.replace(TECS_LIMITS, tension_window=window)
        law = mpc(lin, inputs, sample_time=MPC_SAMPLE_TIME, horizon=MPC_HORIZON, limits=limits)
    result = tc.simulate(model, duration, controller=law, t_eval=times, rtol=RTOL, atol=ATOL, progress=False)
    return Scenario(f"tecs_window_{controller}", result, law)


def tecs_one_km() -> tc.TetheredSystem:
    """TECS with tether 2 at 1 km and fixed lengths: the start of the paper's deployment, at rest."""
    base = tc.presets.tecs(initial=None)
    tethers = (base.tethers[0], dataclasses.replace(base.tethers[1], length=1.0e3), base.tethers[2])
    return dataclasses.replace(base, tethers=tethers, name="TECS, tether 2 at 1 km")


def deployment_replays(solution) -> dict[str, tc.SimulationResult]:
    """Eq. (32) and an optimal profile (a DeploymentSolution) replayed in the flexible TECS from the
    equilibrium at 1 km: 5,600 s of deployment, then two orbits of stationkeeping."""
    system = tc.presets.tecs_deployment(initial=None)
    duration = 5600.0 + 2.0 * _orbit(system)
    times = np.linspace(0.0, duration, 4001)
    optimal = dataclasses.replace(system.tethers[1], profile=solution.profile())
    runs = {}
    for label, spec in (
        ("Eq. (32)", system),
        ("optimal", dataclasses.replace(system, tethers=(system.tethers[0], optimal, system.tethers[2]))),
    ):
        runs[label] = tc.simulate(spec, duration, t_eval=times, rtol=RTOL, atol=ATOL, progress=False)
    return runs


def deployment_figures(solution, runs: dict[str, tc.SimulationResult]) -> dict[str, float]:
    """Key figures of an optimal deployment (a DeploymentSolution) and its replays
    (:func:`deployment_replays`): the largest |theta_j| after deployment per replay [rad], the least
    tension of each replay [N] and the optimal profile's peak rate [m/s]."""
    figures = {"peak_rate": float(np.abs(solution.rate).max())}
    for label, run in runs.items():
        key = "optimal" if label == "optimal" else "eq32"
        after = run.t > solution.duration
        for j in range(1, run.system.n_tethers + 1):
            figures[f"{key}_residual_theta_{j}"] = float(np.abs(run[f"theta_{j}"][after]).max())
        figures[f"{key}_min_tension"] = float(run.tension_min.min())
    return figures


def retrieval_profile(system: tc.TetheredSystem) -> PaperEq32:
    return PaperEq32(final_length=2.0e3, duration=RETRIEVAL_ORBITS * _orbit(system))


def retrieval(law: str) -> Scenario:
    """``law``: "prescribed", "rupp" or "libration"."""
    system = tc.presets.retrieval_two_body()
    profile = retrieval_profile(system)
    duration = (RETRIEVAL_ORBITS + 1.0) * _orbit(system)
    times = np.linspace(0.0, duration, OUTPUTS)
    initial = {"theta_1": 0.05}
    if law == "prescribed":
        tether = dataclasses.replace(system.tethers[0], length_control="prescribed", profile=profile)
        prescribed = dataclasses.replace(system, tethers=(tether,))
        result = tc.simulate(prescribed, duration, initial, t_eval=times, rtol=RETRIEVAL_TOL, atol=RETRIEVAL_TOL, progress=False)
        return Scenario("retrieval_prescribed", result)
    model = tc.Model(system)
    family = {"rupp": rupp, "libration": libration_feedback}[law]
    controller = family(model, ["tension_1"], profile=profile, limits=RETRIEVAL_LIMITS)
    result = tc.simulate(
        model, duration, initial, controller, t_eval=times, rtol=RETRIEVAL_TOL, atol=RETRIEVAL_TOL, progress=False
    )
    return Scenario(f"retrieval_{law}", result, controller)


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "tecs_lqr_tensions": lambda: tecs_lqr(TENSIONS, "tecs_lqr_tensions"),
    "tecs_lqr_tensions_thrusters": lambda: tecs_lqr(TENSIONS + END_THRUSTERS, "tecs_lqr_tensions_thrusters"),
    "retrieval_prescribed": lambda: retrieval("prescribed"),
    "retrieval_rupp": lambda: retrieval("rupp"),
    "retrieval_libration": lambda: retrieval("libration"),
    "tecs_window_lqr": lambda: tecs_window("lqr"),
    "tecs_window_mpc": lambda: tecs_window("mpc"),
}
