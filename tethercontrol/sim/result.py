"""The result of a simulation: :class:`SimulationResult`, time histories [SI, orbital frame] with
time along axis 0, by name (``result["theta_1"]``), as data (``to_dict``, ``to_dataframe``, ``save``
to CSV, Parquet or JSON by suffix) and as figures (``plot``); and the errors of a run that stops
early (:class:`SimulationError`, :class:`SlackTetherError`), which keep what was computed in
``error.result``. The bead model (``tethercontrol.truth``) returns the same type.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tethercontrol.errors import InputError, SolverError, UnknownNameError
from tethercontrol.renamed import renamed
from tethercontrol.system.definition import TetheredSystem


class SimulationError(SolverError):
    """The integrator could not proceed; ``result`` holds everything computed up to ``result.t[-1]``."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


class SlackTetherError(SimulationError):
    """A tether's tension went negative (``on_slack="raise"``)."""


@dataclass
class SimulationResult:
    """Time histories [SI, orbital frame], time along axis 0; ``result["theta_1"]`` is one by name.

    Attributes
    ----------
    system : TetheredSystem
        The simulated system.
    t : numpy.ndarray
        Output times [s], shape (n_t,).
    q, qdot : numpy.ndarray
        Generalised coordinates [rad, m] and their rates [rad/s, m/s], (n_t, n_q), columns ``names``.
    coordinate_names : tuple of str
        Coordinate names (docs/conventions.md); ``names`` is its old, deprecated name.
    lengths, stretch : numpy.ndarray
        Unstretched length and total stretch of every tether [m], (n_t, tethers).
    tension : numpy.ndarray
        Tension [N] at the 21 points s = 0, 0.05, ..., 1 of every tether, (n_t, tethers, 21).
    hamiltonian : numpy.ndarray or None
        The Jacobi integral [J], (n_t,); None on an elliptic orbit.
    inputs : numpy.ndarray
        Applied inputs, absolute [N], (n_t, n_u), columns ``input_names``.
    input_names : tuple of str
        Input names: ``tension_j``, then ``drive_k``, then ``thrust_i_x|y|z``.
    status : str
        "completed", "slack" (stopped at a slack tether), "below surface" (stopped where a body or
        tether point reached the surface) or "failed".
    message : str
        What stopped the run early (empty when completed).
    events : list of (float, str)
        (t [s], description) of what happened during the run (a tether going slack, a point reaching
        the surface).
    stats : dict
        Integrator ``steps``, ``residual_evaluations``, ``jacobian_evaluations``,
        ``integrator_calls`` and ``wall_time`` [s].
    signals : dict of str to numpy.ndarray
        Derived time histories by name: for every crawler k, ``crawler_k`` s [m] and ``crawler_k_dot``
        [m/s] when prescribed (else they are coordinates), ``drive_k`` [N] when prescribed (else it is
        an input), ``drive_power_k`` = drive s' [W], ``tension_below_k`` and ``tension_above_k`` [N]
        on both sides of it.
    nominal_inputs : numpy.ndarray or None
        The inputs the run held every input at that no controller set [N], (n_u,), columns
        ``input_names``: the stationkeeping equilibrium's reel tensions and zero thrust, or the
        ``inputs=`` the run was given (None for a result built without them).
    """

    system: TetheredSystem
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    coordinate_names: tuple[str, ...]
    lengths: np.ndarray
    stretch: np.ndarray
    tension: np.ndarray
    hamiltonian: np.ndarray | None
    inputs: np.ndarray
    input_names: tuple[str, ...]
    status: str = "completed"
    message: str = ""
    events: list[tuple[float, str]] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    nominal_inputs: np.ndarray | None = None

    names = renamed("names", "coordinate_names")

    def __getitem__(self, name: str) -> np.ndarray:
        """Time history by name: coordinate (``theta_1``), velocity (``theta_1_dot``), input
        (``tension_2``, ``thrust_1_x``), ``length_j``, ``stretch_j`` or a derived signal (``signals``)."""
        if name in self.signals:
            return self.signals[name]
        if name in self.coordinate_names:
            return self.q[:, self.coordinate_names.index(name)]
        if name.endswith("_dot") and name[:-4] in self.coordinate_names:
            return self.qdot[:, self.coordinate_names.index(name[:-4])]
        if name in self.input_names:
            return self.inputs[:, self.input_names.index(name)]
        prefix, _, number = name.rpartition("_")
        if prefix in ("length", "stretch") and number.isdigit() and 1 <= int(number) <= self.system.n_tethers:
            return (self.lengths if prefix == "length" else self.stretch)[:, int(number) - 1]
        raise UnknownNameError("name", f"unknown signal {name!r}; available: {', '.join(self.signal_names())}")

    @property
    def state(self) -> np.ndarray:
        """The state x = [q, qdot] at every output time, (n_t, 2 n_q) [SI]."""
        return np.hstack([self.q, self.qdot])

    x = renamed("x", "state")

    @property
    def tension_lower(self) -> np.ndarray:
        """Tension at s = 0 (body j end) of every tether [N], n_t x tethers."""
        return self.tension[:, :, 0]

    @property
    def tension_upper(self) -> np.ndarray:
        """Tension at s = 1 (body j+1 end) of every tether [N], n_t x tethers."""
        return self.tension[:, :, -1]

    @property
    def tension_min(self) -> np.ndarray:
        """Smallest tension along each tether [N], n_t x tethers."""
        return self.tension.min(axis=2)

    def deployer_tension(self) -> np.ndarray:
        """Tension at each tether's deployer end [N] (the CSV's ``tension_j``): s = 0 when the lower
        body pays out most of it (alpha >= 1/2), else s = 1."""
        ends = [0 if t.reel_alpha >= 0.5 else -1 for t in self.system.tethers]
        return np.column_stack([self.tension[:, j, end] for j, end in enumerate(ends)])

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns, name -> time history: ``t`` [s], every coordinate and its ``_dot``,
        ``length_j`` and ``stretch_j`` [m], ``tension_j`` at the deployer end [N], ``u_<input>`` [N]
        for every input that is not zero throughout, and ``hamiltonian`` [J] (NaN on an elliptic orbit)."""
        data: dict[str, np.ndarray] = {"t": self.t}
        for k, name in enumerate(self.coordinate_names):
            data[name] = self.q[:, k]
        for k, name in enumerate(self.coordinate_names):
            data[f"{name}_dot"] = self.qdot[:, k]
        tensions = self.deployer_tension()
        for j in range(self.system.n_tethers):
            data.setdefault(f"length_{j + 1}", self.lengths[:, j])
            data[f"stretch_{j + 1}"] = self.stretch[:, j]
            data[f"tension_{j + 1}"] = tensions[:, j]
        for k, name in enumerate(self.input_names):
            if np.any(self.inputs[:, k] != 0.0):
                data[f"u_{name}"] = self.inputs[:, k]
        data.update(self.signals)
        data["hamiltonian"] = self.hamiltonian if self.hamiltonian is not None else np.full_like(self.t, np.nan)
        return data

    def to_dataframe(self):
        """The time histories as a pandas DataFrame, one column per :meth:`columns` entry."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_dict(self) -> dict:
        """JSON-ready: ``system``, ``status``, ``message``, ``events`` [{t [s], description}], ``stats``,
        ``nominal_inputs`` (name -> N) and ``columns`` (name -> list, as :meth:`columns`; ``hamiltonian`` is None on an elliptic orbit)."""
        columns = {name: values.tolist() for name, values in self.columns().items()}
        if self.hamiltonian is None:
            columns["hamiltonian"] = None
        return {
            "system": self.system.name,
            "status": self.status,
            "message": self.message,
            "events": [{"t": float(t), "description": text} for t, text in self.events],
            "stats": {key: float(value) for key, value in self.stats.items()},
            "nominal_inputs": None
            if self.nominal_inputs is None
            else dict(zip(self.input_names, self.nominal_inputs.tolist(), strict=True)),
            "columns": columns,
        }

    def plot(self, panels=None, title: str = ""):
        """A matplotlib Figure of time histories: one panel per entry of ``panels`` (a signal name as
        for ``result[name]``, or a list of names drawn together); default: in-plane and out-of-plane
        librations [deg] and stretches [m] of every tether, then the reel tensions and the thrusts
        that vary [N]."""
        from tethercontrol.analysis.plotting import time_histories

        chosen = self._default_panels() if panels is None else self._checked_panels(panels)
        return time_histories({self.system.name: self}, chosen, title or self.system.name)

    def signal_names(self) -> list[str]:
        """Every name ``result[name]`` answers: coordinates and their ``_dot``, inputs, ``length_j``,
        ``stretch_j`` and the derived signals."""
        tethers = range(1, self.system.n_tethers + 1)
        velocities = [f"{name}_dot" for name in self.coordinate_names]
        return [
            *self.coordinate_names,
            *velocities,
            *self.input_names,
            *(f"{k}_{j}" for k in ("length", "stretch") for j in tethers),
            *self.signals,
        ]

    def _checked_panels(self, panels) -> list[list[str]]:
        """``panels`` as lists of names, each a signal of this result (else an InputError naming
        ``panels`` and listing the signals)."""
        if isinstance(panels, str):
            panels = [panels]
        if not isinstance(panels, Iterable) or any(not isinstance(p, (str, Iterable)) for p in panels):
            raise InputError("panels", f"must be signal names or lists of them (got {panels!r})")
        groups = [[panel] if isinstance(panel, str) else list(panel) for panel in panels]
        if not groups or not all(groups):
            raise InputError("panels", f"must name at least one signal per panel (got {panels!r})")
        known = self.signal_names()
        unknown = [name for group in groups for name in group if name not in known]
        if unknown:
            raise UnknownNameError("panels", f"unknown signals {unknown}; available: {', '.join(known)}")
        return groups

    def _default_panels(self) -> list[list[str]]:
        tethers = range(1, self.system.n_tethers + 1)
        panels = [[f"{kind}_{j}" for j in tethers] for kind in ("theta", "phi", "stretch")]
        varying = [name for k, name in enumerate(self.input_names) if np.ptp(self.inputs[:, k]) > 0.0]
        for kind in ("tension", "thrust"):
            panels.append([name for name in varying if name.startswith(kind)])
        return [panel for panel in panels if panel]

    def to_csv(self, path: str | Path) -> None:
        """Write :meth:`columns` to the CSV file ``path``, with a header line of the names."""
        data = self.columns()
        header = ",".join(data)
        np.savetxt(path, np.column_stack(list(data.values())), delimiter=",", header=header, comments="", fmt="%.12g")

    def save(self, path: str | Path) -> Path:
        """Write the result in the format its suffix names (:data:`RESULT_FORMATS`): ``.csv``
        (:meth:`to_csv`), ``.parquet`` (:meth:`to_dataframe`, one column per name) or ``.json``
        (:meth:`to_dict`); another suffix is an InputError naming ``path``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in RESULT_FORMATS:
            raise InputError("path", f"{path}: the file name must end in one of {', '.join(RESULT_FORMATS)}")
        if suffix == ".csv":
            self.to_csv(path)
        elif suffix == ".parquet":
            self.to_dataframe().to_parquet(path, index=False)
        else:
            path.write_text(json.dumps(self.to_dict(), allow_nan=True))
        return path


RESULT_FORMATS = (".csv", ".parquet", ".json")
