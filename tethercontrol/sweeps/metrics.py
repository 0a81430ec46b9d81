"""The metrics of one sweep run, reduced from its SimulationResult (SI units).

Every run: ``max_abs_theta_j``, ``max_abs_phi_j`` [rad] (largest |angle| of tether j over the output
times), ``min_tension``, ``max_tension`` [N] (along every tether, 21 points each, at every output
time) and ``final_time`` [s] (where the result ends: before the duration for a slack or failed run).
A run with a controller adds ``settling_theta_j``, ``settling_phi_j`` [s] (last time |angle|
exceeds 10 % of its initial value; NaN for an angle that starts at 0 or is still outside that band
at the end of the run, e.g. a run that stops slack: such a run does not meet a settling limit) and
the control energy
``control_energy_tension``, ``control_energy_thrust`` [N^2 s] (integral of the squared input
deviation from the nominal inputs), both from ``sim.metrics.key_figures``.
"""

from __future__ import annotations

import math

import numpy as np

from tethercontrol.sim.result import SimulationResult
from tethercontrol.system.definition import TetheredSystem

ANGLES = ("theta", "phi")


def metric_names(system: TetheredSystem, controlled: bool) -> tuple[str, ...]:
    """The metric columns of a sweep over ``system`` (fixed by its structure, the same for every run)."""
    tethers = range(1, system.n_tethers + 1)
    names = [f"max_abs_{a}_{j}" for j in tethers for a in ANGLES] + ["min_tension", "max_tension", "final_time"]
    if controlled:
        names += [f"settling_{a}_{j}" for j in tethers for a in ANGLES]
        if any(t.length_is_dof for t in system.tethers):
            names.append("control_energy_tension")
        names.append("control_energy_thrust")
    return tuple(names)


def metrics(result: SimulationResult, controlled: bool) -> dict[str, float]:
    """The values of :func:`metric_names` for ``result``."""
    values: dict[str, float] = {}
    for j in range(1, result.system.n_tethers + 1):
        for angle in ANGLES:
            values[f"max_abs_{angle}_{j}"] = float(np.abs(result[f"{angle}_{j}"]).max())
    values["min_tension"] = float(result.tension.min())
    values["max_tension"] = float(result.tension.max())
    values["final_time"] = float(result.t[-1])
    if controlled:
        from tethercontrol.sim.metrics import key_figures

        figures = key_figures(result)
        for name in metric_names(result.system, True):
            if name.startswith(("settling_", "control_energy_")):
                values[name] = figures.get(name, math.nan)
    return values
