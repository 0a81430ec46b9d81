"""Closed-loop analysis: linear closed-loop eigenvalues beside the nonlinear closed-loop response.

* :func:`closed_loop_linear` — A_cl = A + B_c dlaw/dx for any continuous controller (exact Jacobian
  of its CasADi law at the operating point; B_c the columns of the inputs it sets).
* :func:`passive_system` — the open-loop reference of a design: every reel locked at its equilibrium
  length (a tension-controlled tether run as a fixed tether), so the comparison shows what the
  controller adds to the passive system, not the drift of reels at constant tension.
* :func:`key_figures` — settling times, tension extremes and control energy of one run (the
  numbers the closed-loop regression tests compare); :func:`settling_time`, :func:`tail_amplitude`,
  :func:`least_dip`, :func:`decay_rate`.
* :class:`ClosedLoopComparison` — labelled runs side by side, with the open- and closed-loop modes:
  ``str()`` (tables), ``to_dataframe()``, ``to_dict()`` and ``plot()``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.modal import ModalResult
from tethercontrol.sim.contract import ContinuousController, controlled_rows
from tethercontrol.sim.result import SimulationResult
from tethercontrol.system.variants import passive_system, reference_system

TABLE_KINDS = ("in-plane libration", "out-of-plane libration", "length", "longitudinal")


def closed_loop_linear(lin: LinearModel, controller: ContinuousController, t: float = 0.0) -> LinearModel:
    """The linear closed loop of a continuous controller about a linear model's operating point.

    Parameters
    ----------
    lin
        The linear model with every model input (``tc.linearize``, not ``select_inputs``).
    controller
        A continuous controller (its CasADi law is differentiated exactly).
    t
        Time at which the law is differentiated [s] (for a time-varying profile).

    Returns
    -------
    LinearModel
        ``lin`` with A_cl = A + B_c dlaw/dx, B_c the columns of the inputs the controller sets.

    Raises
    ------
    ValueError
        ``lin`` does not carry every model input.
    """
    model = lin.model
    if lin.input_names != model.input_names:
        raise ValueError("lin: needs every model input (use tc.linearize, not select_inputs)")
    x = ca.SX.sym("x", 2 * model.n_q)
    values = np.asarray(controller.parameters(), float)
    p = ca.SX.sym("p", values.size)
    ts = ca.SX.sym("t")
    law = controller.law(model, x, ts, p)
    jacobian = np.array(ca.Function("dlaw", [x, ts, p], [ca.jacobian(law, x)])(lin.x0, t, values))
    columns = list(controlled_rows(model, controller))
    return dataclasses.replace(lin, A=lin.A + lin.B[:, columns] @ jacobian)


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
        stationkeeping equilibrium's nominal inputs) and ``final_time`` [s].
    """
    figures: dict[str, float] = {}
    for name in result.names:
        if name.split("_")[0] in ("theta", "phi") and abs(result[name][0]) > 0:
            settled = settling_time(result.t, result[name])
            if settled < result.t[-1]:
                figures[f"settling_{name}"] = settled
            else:
                figures[f"tail_amplitude_{name}"] = tail_amplitude(result.t, result[name])
    figures.update(tension_figures(result))
    nominal = equilibrium(reference_system(result.system)).inputs
    for kind in ("tension", "drive", "thrust"):
        columns = [k for k, n in enumerate(result.input_names) if n.startswith(kind)]
        if columns:
            squared = ((result.inputs[:, columns] - nominal[columns]) ** 2).sum(axis=1)
            figures[f"control_energy_{kind}"] = float(np.trapezoid(squared, result.t))
    figures["final_time"] = float(result.t[-1])
    return figures


def tension_figures(result: SimulationResult, prefix: str = "") -> dict[str, float]:
    """``<prefix>peak_tension`` and ``<prefix>min_tension`` of :func:`key_figures` [N]."""
    figures = {f"{prefix}peak_tension": float(result.tension.max())}
    dip = least_dip(result.tension_min)
    if dip is not None:
        figures[f"{prefix}min_tension"] = dip
    return figures


@dataclass
class ClosedLoopComparison:
    """Labelled nonlinear runs side by side, with the design's linear modes: ``str()`` prints the
    mode table and the key figures; ``to_dataframe()``, ``to_dict()`` and ``plot()`` are the data.

    Attributes
    ----------
    runs : mapping of str to SimulationResult
        The runs by label, e.g. ``{"open loop": ..., "LQR": ...}``.
    open_loop, closed_loop : ModalResult or None
        The design's open- and closed-loop modes (e.g. ``lqr.design.modes`` and
        ``lqr.design.closed_loop_modes()``), for the mode table.
    kinds : sequence of str
        The mode kinds the mode table pairs, in frequency order per kind.
    """

    runs: Mapping[str, SimulationResult]
    open_loop: ModalResult | None = None
    closed_loop: ModalResult | None = None
    kinds: Sequence[str] = TABLE_KINDS

    @cached_property
    def figures(self) -> dict[str, dict[str, float]]:
        """:func:`key_figures` of every run, by label."""
        return {label: key_figures(result) for label, result in self.runs.items()}

    def mode_pairs(self) -> list[dict]:
        """Open- and closed-loop modes of each kind in ``kinds``, paired in frequency order: rows with
        ``kind`` and, for ``open`` and ``closed``, ``real`` and ``imag`` (lambda / Omega_c) and ``zeta``."""
        if self.open_loop is None or self.closed_loop is None:
            return []
        rows = []
        for kind in self.kinds:
            for before, after in zip(self.open_loop.of_kind(kind), self.closed_loop.of_kind(kind), strict=False):
                row: dict = {"kind": kind}
                for side, mode in (("open", before), ("closed", after)):
                    row[side] = {"real": mode.eigenvalue.real, "imag": mode.eigenvalue.imag, "zeta": mode.damping_ratio}
                rows.append(row)
        return rows

    def modes_table(self) -> str:
        """:meth:`mode_pairs` as text."""
        lines = [
            f"{'kind':<24} {'open Re/Om':>11} {'open Im/Om':>11} {'zeta':>8} | {'closed Re/Om':>12} {'closed Im/Om':>12} {'zeta':>8}"
        ]
        for row in self.mode_pairs():
            before, after = row["open"], row["closed"]
            lines.append(
                f"{row['kind']:<24} {before['real']:>11.5f} {before['imag']:>11.4f} {before['zeta']:>8.4f} | "
                f"{after['real']:>12.5f} {after['imag']:>12.4f} {after['zeta']:>8.4f}"
            )
        return "\n".join(lines)

    def figures_table(self) -> str:
        """One line per run: its status (and message when it did not complete) and key figures."""
        lines = []
        for label, result in self.runs.items():
            note = f" ({result.message})" if result.status != "completed" else ""
            figures = ", ".join(f"{k} {v:.5g}" for k, v in self.figures[label].items())
            lines.append(f"{label}: {result.status}{note}; {figures}")
        return "\n".join(lines)

    def __str__(self) -> str:
        modes = self.modes_table() if self.mode_pairs() else ""
        return "\n\n".join(text for text in (modes, self.figures_table()) if text)

    def to_dataframe(self):
        """Key figures as a DataFrame: one row per run (index ``run``), one column per figure."""
        import pandas as pd

        frame = pd.DataFrame.from_dict(self.figures, orient="index")
        frame.index.name = "run"
        return frame

    def to_dict(self) -> dict:
        """JSON-ready: ``runs`` (label -> ``system``, ``status``, ``message``, ``figures``) and ``modes``
        (:meth:`mode_pairs`)."""
        runs = {
            label: {"system": r.system.name, "status": r.status, "message": r.message, "figures": self.figures[label]}
            for label, r in self.runs.items()
        }
        return {"runs": runs, "modes": self.mode_pairs()}

    def plot(self, panels: Sequence[str | Sequence[str]] | None = None, title: str = ""):
        """A matplotlib Figure of the runs' time histories, one panel per entry of ``panels`` (a signal
        name or names drawn together); default: every libration angle of the first run's system."""
        from tethercontrol.analysis.plotting import time_histories

        if panels is None:
            tethers = range(1, next(iter(self.runs.values())).system.n_tethers + 1)
            panels = [f"{kind}_{j}" for kind in ("theta", "phi") for j in tethers]
        return time_histories(self.runs, panels, title or " vs ".join(self.runs))


__all__ = [
    "ClosedLoopComparison",
    "closed_loop_linear",
    "decay_rate",
    "key_figures",
    "least_dip",
    "passive_system",
    "settling_time",
    "tail_amplitude",
    "tension_figures",
]
