"""Canonical closed-loop scenarios and their key figures (examples, regression baselines and tests).

Each scenario is a nonlinear simulation of a controller in the full model:

* ``tecs_lqr_tensions`` / ``tecs_lqr_tensions_thrusters`` — TECS with all three reels, Fig. 3 initial conditions,
  two orbits: LQR on the three reel tensions only / the same with 3-axis thrusters on both end platforms;
* ``retrieval_prescribed`` / ``retrieval_rupp`` / ``retrieval_libration`` — the 500 kg subsatellite retrieved from
  20 km to 2 km in six orbits, then one orbit of stationkeeping: by a prescribed Eq. (32) length law (no feedback),
  and commanded to the reel through Rupp's length/rate law and through the law with libration feedback
  (controllers/tension.py);
* ``tecs_window_lqr`` / ``tecs_window_mpc`` — TECS with reels and the paper's 1.2 % structural damping, one orbit
  from the Fig. 3 initial conditions, under a tension window of [350, 410] N: saturated LQR, and linear MPC holding
  the window (3 N margin inside it);
* ``tecs_transfer_open_loop`` / ``tecs_transfer_lqr`` — TECS's elevator (body 3) from 1 km above the station to 1 km
  below the upper platform (8 km in 5,600 s at constant speed, 560 s ramps), then one orbit at rest, from 0.02 rad
  in-plane librations of every tether: the prescribed law on the fixed-length TECS, and ``transfer_lqr`` on the drive
  force and the reel of tether 1 (controllers/transfer.py).

Key figures: ``sim.metrics.key_figures``; what a baseline holds and when it may move: docs/validation.md, section 9.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tethercontrol.analysis.linear import linearize
from tethercontrol.controllers.limits import Limits
from tethercontrol.controllers.linear_quadratic import LQRController, lqr
from tethercontrol.controllers.predictive import MPCController, mpc
from tethercontrol.controllers.tension import libration_feedback, rupp
from tethercontrol.controllers.transfer import TransferLQRController, TransferSolution, optimal_transfer, transfer_lqr
from tethercontrol.model.plant import Model
from tethercontrol.sim.contract import ContinuousController
from tethercontrol.sim.metrics import least_dip
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate
from tethercontrol.system import presets
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.profiles import ConstantSpeed, LengthProfile, PaperEq32
from tethercontrol.system.variants import crawling
from tethercontrol.workflows import design_lqr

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
TRANSFER_BODY = 3  # TECS's elevator
TRANSFER_LAW = ConstantSpeed(final_length=8.0e3, duration=5600.0, ramp=560.0)  # s from 0 [m], [s]
TRANSFER_DISTURBANCE = {"theta_1": 0.02, "theta_2": 0.02, "theta_3": 0.02}  # rad
TRANSFER_FLOOR = 50.0  # N: the optimal transfer's tension floor


@dataclass
class Scenario:
    name: str
    result: SimulationResult
    controller: LQRController | MPCController | TransferLQRController | ContinuousController | None = None


def _orbit(system: TetheredSystem) -> float:
    return 2.0 * math.pi / system.orbit.mean_motion


def tecs_lqr(inputs: list[str], name: str, orbits: float = 2.0) -> Scenario:
    system = presets.tecs_reeled()
    duration = orbits * _orbit(system)
    times = np.linspace(0.0, duration, OUTPUTS)
    study = design_lqr(system, inputs, TECS_LIMITS, duration=duration, compare=False, t_eval=times, rtol=RTOL, atol=ATOL)
    return Scenario(name, study.closed_loop, study.controller)


def tecs_window(controller: str) -> Scenario:
    """``controller``: "lqr" (saturated LQR) or "mpc", on the damped reeled TECS (module docstring)."""
    system = dataclasses.replace(presets.tecs_reeled(), structural_damping_ratio=0.012)
    model = Model(system)
    lin = linearize(model)
    duration = _orbit(system)
    times = np.linspace(0.0, duration, OUTPUTS)
    inputs = TENSIONS + END_THRUSTERS
    if controller == "lqr":
        law = lqr(lin, inputs, limits=TECS_LIMITS)
    else:
        window = (WINDOW[0] + WINDOW_MARGIN, WINDOW[1] - WINDOW_MARGIN)
        limits = dataclasses.replace(TECS_LIMITS, tension_window=window)
        law = mpc(lin, inputs, sample_time=MPC_SAMPLE_TIME, horizon=MPC_HORIZON, limits=limits)
    result = simulate(model, duration, controller=law, t_eval=times, rtol=RTOL, atol=ATOL, progress=False)
    return Scenario(f"tecs_window_{controller}", result, law)


def tecs_one_km() -> TetheredSystem:
    """TECS with tether 2 at 1 km and fixed lengths: the start of the paper's deployment, at rest."""
    base = presets.tecs(initial=None)
    tethers = (base.tethers[0], dataclasses.replace(base.tethers[1], length=1.0e3), base.tethers[2])
    return dataclasses.replace(base, tethers=tethers, name="TECS, tether 2 at 1 km")


def deployment_replays(solution) -> dict[str, SimulationResult]:
    """Eq. (32) and an optimal profile (a DeploymentSolution) replayed in the flexible TECS from the
    equilibrium at 1 km: 5,600 s of deployment, then two orbits of stationkeeping."""
    system = presets.tecs_deployment(initial=None)
    duration = 5600.0 + 2.0 * _orbit(system)
    times = np.linspace(0.0, duration, 4001)
    optimal = dataclasses.replace(system.tethers[1], profile=solution.profile())
    runs = {}
    for label, spec in (
        ("Eq. (32)", system),
        ("optimal", dataclasses.replace(system, tethers=(system.tethers[0], optimal, system.tethers[2]))),
    ):
        runs[label] = simulate(spec, duration, t_eval=times, rtol=RTOL, atol=ATOL, progress=False)
    return runs


def deployment_figures(solution, runs: dict[str, SimulationResult]) -> dict[str, float]:
    """Key figures of an optimal deployment (a DeploymentSolution) and its replays
    (:func:`deployment_replays`): the largest |theta_j| after deployment per replay [rad], the least
    dip of each replay's tension [N] (``sim.metrics.least_dip``) and the optimal profile's peak rate [m/s]."""
    figures = {"peak_rate": float(np.abs(solution.rate).max())}
    for label, run in runs.items():
        key = "optimal" if label == "optimal" else "eq32"
        after = run.t > solution.duration
        for j in range(1, run.system.n_tethers + 1):
            figures[f"{key}_residual_theta_{j}"] = float(np.abs(run[f"theta_{j}"][after]).max())
        dip = least_dip(run.tension_min)
        if dip is not None:
            figures[f"{key}_min_tension"] = dip
    return figures


def retrieval_profile(system: TetheredSystem) -> PaperEq32:
    return PaperEq32(final_length=2.0e3, duration=RETRIEVAL_ORBITS * _orbit(system))


def retrieval(law: str) -> Scenario:
    """``law``: "prescribed", "rupp" or "libration"."""
    system = presets.retrieval_two_body()
    profile = retrieval_profile(system)
    duration = (RETRIEVAL_ORBITS + 1.0) * _orbit(system)
    times = np.linspace(0.0, duration, OUTPUTS)
    initial = {"theta_1": 0.05}
    if law == "prescribed":
        tether = dataclasses.replace(system.tethers[0], length_control="prescribed", profile=profile)
        prescribed = dataclasses.replace(system, tethers=(tether,))
        result = simulate(prescribed, duration, initial, t_eval=times, rtol=RETRIEVAL_TOL, atol=RETRIEVAL_TOL, progress=False)
        return Scenario("retrieval_prescribed", result)
    model = Model(system)
    family = {"rupp": rupp, "libration": libration_feedback}[law]
    controller = family(model, ["tension_1"], profile=profile, limits=RETRIEVAL_LIMITS)
    result = simulate(model, duration, initial, controller, t_eval=times, rtol=RETRIEVAL_TOL, atol=RETRIEVAL_TOL, progress=False)
    return Scenario(f"retrieval_{law}", result, controller)


def transfer_duration(system: TetheredSystem) -> float:
    """The transfer and one orbit at rest [s]."""
    return TRANSFER_LAW.duration + _orbit(system)


def transfer_replay(law: LengthProfile, initial: dict[str, float] | None = None) -> SimulationResult:
    """TECS (fixed tethers) with its elevator moved by ``law`` (s from 0 [m]) over the transfer and
    one orbit at rest, from the equilibrium or ``initial`` (absolute coordinates [rad, m])."""
    system = crawling(presets.tecs(initial=None), TRANSFER_BODY, law)
    times = np.linspace(0.0, transfer_duration(system), OUTPUTS)
    return simulate(system, times[-1], initial, t_eval=times, rtol=RTOL, atol=ATOL, progress=False)


def optimal_tecs_transfer(progress: bool = False) -> TransferSolution:
    """The optimal law of TECS's transfer (``TRANSFER_LAW``'s distance and duration, tensions above
    ``TRANSFER_FLOOR``) from ``optimal_transfer`` on the rigid reduced model."""
    return optimal_transfer(
        presets.tecs(initial=None),
        [f"drive_{TRANSFER_BODY}"],
        distance=TRANSFER_LAW.final_length,
        duration=TRANSFER_LAW.duration,
        limits=Limits(tension_window=(TRANSFER_FLOOR, None)),
        progress=progress,
    )


def tecs_transfer(law: str) -> Scenario:
    """``law``: "open_loop" (the prescribed constant-speed law, fixed tethers) or "lqr"
    (``transfer_lqr`` on drive_3 and tension_1, TECS with reels)."""
    if law == "open_loop":
        return Scenario("tecs_transfer_open_loop", transfer_replay(TRANSFER_LAW, TRANSFER_DISTURBANCE))
    times = np.linspace(0.0, transfer_duration(presets.tecs()), OUTPUTS)
    inputs = [f"drive_{TRANSFER_BODY}", "tension_1"]
    controller = transfer_lqr(presets.tecs_reeled(initial=None), inputs, profile=TRANSFER_LAW)
    result = simulate(
        controller.model, times[-1], TRANSFER_DISTURBANCE, controller, t_eval=times, rtol=RTOL, atol=ATOL, progress=False
    )
    return Scenario("tecs_transfer_lqr", result, controller)


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "tecs_lqr_tensions": lambda: tecs_lqr(TENSIONS, "tecs_lqr_tensions"),
    "tecs_lqr_tensions_thrusters": lambda: tecs_lqr(TENSIONS + END_THRUSTERS, "tecs_lqr_tensions_thrusters"),
    "retrieval_prescribed": lambda: retrieval("prescribed"),
    "retrieval_rupp": lambda: retrieval("rupp"),
    "retrieval_libration": lambda: retrieval("libration"),
    "tecs_window_lqr": lambda: tecs_window("lqr"),
    "tecs_window_mpc": lambda: tecs_window("mpc"),
    "tecs_transfer_open_loop": lambda: tecs_transfer("open_loop"),
    "tecs_transfer_lqr": lambda: tecs_transfer("lqr"),
}
