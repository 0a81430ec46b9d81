"""Closed-loop scenarios of periodic LQR on elliptic orbits (examples, regression baselines, tests).

* ``dumbbell_periodic_lqr`` -- a rigid dumbbell (1,000 kg and 200 kg, 5 km) on an e = 0.1 orbit
  (a = 8,000 km: perigee 7,200 km),
  thrust on the 200 kg body along Y_c and Z_c, 60 holds per orbit; it starts 0.05 rad off the
  periodic solution in theta and in phi and runs three orbits.
* ``tecs_periodic_lqr`` -- TECS with the paper's 1.2 % structural damping on an e = 0.05 orbit,
  3-axis thrusters on both end platforms (20 N limit), 120 holds per orbit; it starts 0.02 rad off
  the periodic solution in every libration angle and runs three orbits.

:func:`periodic_key_figures` reduces a run to the numbers the regression test compares: the
deviation from the periodic solution at the end of each orbit (the periodic solver's measure:
angles in rad, amplitudes as fractions of their tether's length, rates per radian of mean anomaly),
the peak thrust, the thrust control energy and, for elastic tethers, the peak and least tension.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tethercontrol.analysis.periodic import periodic_orbit
from tethercontrol.controllers.limits import Limits
from tethercontrol.controllers.periodic_quadratic import PeriodicLQRDesign, periodic_lqr
from tethercontrol.model.plant import Model
from tethercontrol.sim.metrics import periodic_deviations, periodic_figures
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate
from tethercontrol.system import presets
from tethercontrol.system.components import Modes
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.variants import chain

ORBITS = 3
OUTPUTS_PER_ORBIT = 600
# Integration tolerances (rtol, atol). The dumbbell's third-orbit deviation (3e-10) is compared with
# the linear loop's: at 1e-10 its integration error is 7e-11 (20 %), at 1e-12 5e-12 (1.6 %).
DUMBBELL_TOLERANCES = (1e-12, 1e-14)
TECS_TOLERANCES = (1e-10, 1e-12)
END_THRUSTERS = [f"thrust_{i}_{axis}" for i in (1, 4) for axis in "xyz"]


@dataclass
class PeriodicScenario:
    name: str
    result: SimulationResult
    design: PeriodicLQRDesign


def _run(
    name: str,
    system: TetheredSystem,
    inputs: list[str],
    samples: int,
    offset: float,
    limits: Limits,
    tolerances: tuple[float, float],
) -> PeriodicScenario:
    model = Model(system)
    orbit = periodic_orbit(model)
    controller = periodic_lqr(orbit, inputs, limits=limits, samples=samples)
    start = orbit.state.copy()
    for k, coordinate in enumerate(model.coordinate_names):
        if coordinate.split("_")[0] in ("theta", "phi"):
            start[k] += offset
    duration = ORBITS * orbit.period
    times = np.linspace(0.0, duration, ORBITS * OUTPUTS_PER_ORBIT + 1)
    rtol, atol = tolerances
    result = simulate(model, duration, start, controller, t_eval=times, rtol=rtol, atol=atol, progress=False)
    return PeriodicScenario(name, result, controller.design)


def dumbbell_periodic_lqr() -> PeriodicScenario:
    orbit = Orbit(semi_major_axis=8.0e6, eccentricity=0.1)
    system = chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, Modes(0, 0, 0), name="dumbbell")
    return _run("dumbbell_periodic_lqr", system, ["thrust_2_y", "thrust_2_z"], 60, 0.05, Limits(), DUMBBELL_TOLERANCES)


def tecs_periodic_lqr() -> PeriodicScenario:
    base = presets.tecs(structural_damping_ratio=0.012, initial=None)
    system = dataclasses.replace(base, orbit=Orbit(semi_major_axis=base.orbit.a, eccentricity=0.05))
    return _run("tecs_periodic_lqr", system, END_THRUSTERS, 120, 0.02, Limits(bounds={"thrust": (-20.0, 20.0)}), TECS_TOLERANCES)


PERIODIC_SCENARIOS: dict[str, Callable[[], PeriodicScenario]] = {
    "dumbbell_periodic_lqr": dumbbell_periodic_lqr,
    "tecs_periodic_lqr": tecs_periodic_lqr,
}


def deviations(scenario: PeriodicScenario) -> np.ndarray:
    """Deviation from the periodic solution at t = 0, T, 2T, ... (module docstring's measure)."""
    return periodic_deviations(scenario.result, scenario.design.orbit, ORBITS)


def periodic_key_figures(scenario: PeriodicScenario) -> dict[str, float]:
    """The figures the regression test compares (``sim.metrics.periodic_figures`` over ``ORBITS``)."""
    return periodic_figures(scenario.result, scenario.design.orbit, ORBITS)
