"""Closed-loop analysis: linear closed-loop eigenvalues beside the nonlinear closed-loop response.

* :func:`closed_loop_linear` — A_cl = A + B_c dlaw/dx for any continuous controller (exact Jacobian
  of its CasADi law at the operating point; B_c the columns of the inputs it sets).
* :class:`ClosedLoopComparison` — labelled runs side by side, with the open- and closed-loop modes
  and each run's figures (``sim.metrics.key_figures``): ``str()`` (tables), ``to_dataframe()``,
  ``to_dict()`` and ``plot()``.

The open-loop reference of a design, every reel locked, is ``system.variants.passive_system``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.modal import ModalResult
from tethercontrol.sim.contract import ContinuousController, controlled_rows
from tethercontrol.sim.metrics import key_figures
from tethercontrol.sim.result import SimulationResult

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
    jacobian = np.array(ca.Function("dlaw", [x, ts, p], [ca.jacobian(law, x)])(lin.state, t, values))
    columns = list(controlled_rows(model, controller))
    return dataclasses.replace(lin, A=lin.A + lin.B[:, columns] @ jacobian)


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


__all__ = ["ClosedLoopComparison", "closed_loop_linear"]
