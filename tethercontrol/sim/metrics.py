"""The figures of a run, reduced from its ``SimulationResult`` (SI units), defined once for the
closed-loop comparison, the regression baselines, the cases and the sweeps.

* signal figures: :func:`settling_time` (10 % of the start), :func:`tail_amplitude` (last tenth of
  the run), :func:`decay_rate` (fit to the local peaks), :func:`least_dip` (the lowest interior
  minimum);
* run figures: :func:`tension_figures` (peak and least dip of the tension), :func:`control_energy`
  (integral of the squared deviation of one kind of input from the run's nominal inputs),
  :func:`key_figures` (all of them, what the regression tests compare) and
  :func:`periodic_figures` (deviation from a periodic solution at the end of every orbit).
"""

from __future__ import annotations

import numpy as np

from tethercontrol.analysis.periodic import state_deviation
from tethercontrol.analysis.periodic_results import PeriodicOrbit
from tethercontrol.sim.result import SimulationResult

INPUT_KINDS = ("tension", "drive", "thrust")


def input_columns(result: SimulationResult, kind: str) -> list[int]:
    """The columns of ``result.inputs`` of one kind (``tension``, ``drive`` or ``thrust``)."""
    return [k for k, name in enumerate(result.input_names) if name.startswith(kind)]


def control_energy(result: SimulationResult, kind: str) -> float:
    """Integral over the run of the squared deviation of the inputs of ``kind`` from the run's nominal
    inputs (``result.nominal_inputs``: the stationkeeping equilibrium's reel tensions and zero thrust,
    or the inputs the run was given) [N^2 s]."""
    columns = input_columns(result, kind)
    squared = ((result.inputs[:, columns] - result.nominal_inputs[columns]) ** 2).sum(axis=1)
    return float(np.trapezoid(squared, result.t))


def decay_rate(t: np.ndarray, signal: np.ndarray) -> float:
    """The exponential decay rate of an oscillating signal.

    Parameters
    ----------
    t
        Times [s].
    signal
        The signal at those times (any unit).

    Returns
    -------
    float
        sigma [1/s] of |signal| ~ exp(-sigma t), a least-squares fit to the log of its local peaks.

    Raises
    ------
    ValueError
        Fewer than three peaks.
    """
    magnitude = np.abs(np.asarray(signal, float))
    peaks = np.flatnonzero((magnitude[1:-1] >= magnitude[:-2]) & (magnitude[1:-1] > magnitude[2:])) + 1
    if peaks.size < 3:
        raise ValueError("decay_rate: need at least three peaks; simulate longer or sample finer")
    slope, _ = np.polyfit(t[peaks], np.log(magnitude[peaks]), 1)
    return float(-slope)


def settling_time(t: np.ndarray, signal: np.ndarray, fraction: float = 0.1) -> float:
    """When a signal settles.

    Parameters
    ----------
    t
        Times [s].
    signal
        The signal at those times (any unit).
    fraction
        The threshold, as a fraction of |signal[0]|.

    Returns
    -------
    float
        The last time [s] at which |signal| exceeds the threshold (0 if it never does).
    """
    threshold = fraction * abs(signal[0])
    outside = np.flatnonzero(np.abs(signal) > threshold)
    return float(t[outside[-1]]) if outside.size else 0.0


TAIL = 0.1  # the last tenth of a run, for tail_amplitude


def tail_amplitude(t: np.ndarray, signal: np.ndarray) -> float:
    """Largest |signal| over the last tenth of the run, as a fraction of |signal[0]|."""
    tail = t >= t[-1] - TAIL * (t[-1] - t[0])
    return float(np.abs(signal[tail]).max() / abs(signal[0]))


def least_dip(values: np.ndarray) -> float | None:
    """The least interior local minimum in time (rows: samples, columns: e.g. tethers), or None
    where every column is monotone: the lowest a quantity dips during a run. A least value at the
    first or last sample is not a dip: it is the initial state's or where the run stops."""
    inner = values[1:-1]
    dips = (inner < values[:-2]) & (inner <= values[2:])
    return float(inner[dips].min()) if dips.any() else None


def key_figures(result: SimulationResult) -> dict[str, float]:
    """The numbers the closed-loop regression tests compare, for one run.

    Parameters
    ----------
    result
        A simulation result.

    Returns
    -------
    dict of str to float
        For every libration angle that starts away from zero: ``settling_<angle>`` [s]
        (:func:`settling_time`, 10 %) where the angle is inside that band at the end of the run,
        else ``tail_amplitude_<angle>`` (:func:`tail_amplitude`: a settling time the run does not
        reach would only repeat the duration). ``peak_tension`` [N] over every tether and point,
        ``min_tension`` [N] the least dip of the least tension along each tether (:func:`least_dip`;
        absent where none dips), ``control_energy_<kind>`` [N^2 s] for each kind of input the model
        has (tension, drive, thrust: the integral of the squared deviation of the inputs from the
        run's nominal inputs, :func:`control_energy`) and ``final_time`` [s].
    """
    figures: dict[str, float] = {}
    for name in result.coordinate_names:
        if name.split("_")[0] in ("theta", "phi") and abs(result[name][0]) > 0:
            settled = settling_time(result.t, result[name])
            if settled < result.t[-1]:
                figures[f"settling_{name}"] = settled
            else:
                figures[f"tail_amplitude_{name}"] = tail_amplitude(result.t, result[name])
    figures.update(tension_figures(result))
    for kind in INPUT_KINDS:
        if input_columns(result, kind):
            figures[f"control_energy_{kind}"] = control_energy(result, kind)
    figures["final_time"] = float(result.t[-1])
    return figures


def tension_figures(result: SimulationResult, prefix: str = "") -> dict[str, float]:
    """``<prefix>peak_tension`` and ``<prefix>min_tension`` of :func:`key_figures` [N]."""
    figures = {f"{prefix}peak_tension": float(result.tension.max())}
    dip = least_dip(result.tension_min)
    if dip is not None:
        figures[f"{prefix}min_tension"] = dip
    return figures


def periodic_deviations(result: SimulationResult, orbit: PeriodicOrbit, orbits: int) -> np.ndarray:
    """The periodic solver's measure (``analysis.periodic.state_deviation``) between the state at the
    output time nearest t = k T and the solution's, k = 0..``orbits``."""
    ends = [int(np.argmin(np.abs(result.t - k * orbit.period))) for k in range(orbits + 1)]
    return np.array([state_deviation(orbit.model, result.state[i], orbit.state) for i in ends])


def periodic_figures(result: SimulationResult, orbit: PeriodicOrbit, orbits: int) -> dict[str, float]:
    """The figures of a run about a periodic solution: ``deviation_orbit_k`` (the periodic solver's
    measure between the state at t = k T and the solution's, k = 1..``orbits``), ``peak_thrust`` [N],
    ``control_energy_thrust`` [N^2 s], for elastic tethers :func:`tension_figures`, and ``final_time``."""
    deviations = periodic_deviations(result, orbit, orbits)
    figures = {f"deviation_orbit_{k}": float(deviations[k]) for k in range(1, orbits + 1)}
    thrust = input_columns(result, "thrust")
    figures["peak_thrust"] = float(np.abs(result.inputs[:, thrust]).max())
    figures["control_energy_thrust"] = control_energy(result, "thrust")
    if any(t.modes.longitudinal for t in result.system.tethers):
        figures.update(tension_figures(result))
    figures["final_time"] = float(result.t[-1])
    return figures
