"""Which modes a sensor set sees: the PBH test per mode of (A, C) on the Eq. (31) model.

A mode with right eigenvector v (A v = lambda v) is observable through the outputs y = C x exactly
when C v != 0 (Popov-Belevitch-Hautus). Its observability here is |C_b v_b| / |v_b| in the balanced
state of the modal analysis (angles as arc lengths over the tether, rates over Omega_c:
``modal._state_scale``) with every sensor's row of C_b scaled to unit norm, so that sensors in N, m and
rad weigh alike; a mode counts as seen when its observability exceeds ``tolerance`` times the best
seen mode's (unseen modes sit at round-off, ~1e-16 of it). The modes are those of
``tc.modal_analysis`` (index, kind, tether), so what a sensor set misses is named as the LQR's
unreachable modes are.

The Gramian measure ranks the seen modes by how much output they give over a horizon T (default
one orbit): the output energy of the mode from unit amplitude,
g = int_0^T |C_b e^(A t) v_b|^2 dt / |v_b|^2 = |C_b v_b|^2 / |v_b|^2 (e^(2 sigma T) - 1) / (2 sigma)
[s] (sigma = Re lambda [1/s]; T where sigma = 0), the diagonal of the finite-horizon observability
Gramian in the modal coordinates; a damped mode gives less than an undamped one seen alike.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.modal import Mode, _state_scale, modal_analysis
from tethercontrol.analysis.sensors import Sensor, with_sensors

__all__ = ["ModeObservation", "Observability", "observability"]


@dataclass(frozen=True)
class ModeObservation:
    """One mode as the sensors see it.

    Attributes
    ----------
    mode : Mode
        The mode (``tc.modal_analysis``: index, eigenvalue / Omega_c, kind, tether).
    observability : float
        |C_b v_b| / |v_b| (module docstring), in [0, 1].
    observed : bool
        Whether it exceeds the tolerance times the best-seen mode's.
    by_sensor : dict of str to float
        Each sensor's own |c_b v_b| / |v_b|: which sensors see the mode.
    gramian : float
        The output energy over the horizon from unit amplitude [s] (module docstring).
    """

    mode: Mode
    observability: float
    observed: bool
    by_sensor: dict[str, float]
    gramian: float

    def as_dict(self) -> dict:
        """JSON-ready: the mode's :meth:`~tethercontrol.analysis.modal.Mode.as_dict` (index, lambda /
        Omega_c, kind, tether, ...) with ``observability``, ``observed``, ``by_sensor`` and ``gramian`` [s]."""
        return {
            **self.mode.as_dict(),
            "observability": self.observability,
            "observed": self.observed,
            "by_sensor": dict(self.by_sensor),
            "gramian": self.gramian,
        }


class Observability(Sequence[ModeObservation]):
    """The modes of a linear model with their observability through its sensors, in modal-table
    order; ``ranked`` best seen first, ``ranked_by_gramian`` by output energy over ``horizon`` [s],
    ``unseen`` the modes no sensor sees; ``str`` is a table, ``to_dict()`` its data."""

    def __init__(self, observations: list[ModeObservation], sensor_names: tuple[str, ...], horizon: float):
        self._observations = observations
        self.sensor_names = sensor_names
        self.horizon = horizon

    def __getitem__(self, item):  # type: ignore[override]
        return self._observations[item]

    def __len__(self) -> int:
        return len(self._observations)

    def __iter__(self) -> Iterator[ModeObservation]:
        return iter(self._observations)

    @property
    def ranked(self) -> list[ModeObservation]:
        """Every mode, the best seen first."""
        return sorted(self._observations, key=lambda o: -o.observability)

    @property
    def ranked_by_gramian(self) -> list[ModeObservation]:
        """Every mode, the most output energy over the horizon first (seen modes before unseen)."""
        return sorted(self._observations, key=lambda o: (not o.observed, -o.gramian))

    @property
    def unseen(self) -> list[Mode]:
        """The modes the sensors do not see (their states cannot be estimated from the outputs)."""
        return [o.mode for o in self._observations if not o.observed]

    def to_dict(self) -> dict:
        """JSON-ready (the ``observability --json`` output): ``sensors`` (their names), ``horizon`` [s]
        of the Gramian measure, ``modes`` (each :meth:`ModeObservation.as_dict`, in modal-table order)
        and ``unseen`` (the indices of the modes no sensor sees)."""
        return {
            "sensors": list(self.sensor_names),
            "horizon": self.horizon,
            "modes": [o.as_dict() for o in self._observations],
            "unseen": [m.index for m in self.unseen],
        }

    def __str__(self) -> str:
        lines = [
            f"{'mode':>4} {'Re/Omega':>10} {'Im/Omega':>10}  {'kind':<24} {'tether':>6} {'observability':>13} "
            f"{'gramian [s]':>12}  best sensor"
        ]
        for o in self.ranked:
            m = o.mode
            best = max(o.by_sensor, key=o.by_sensor.get) if o.observed else "NOT SEEN"
            lines.append(
                f"{m.index:>4} {m.eigenvalue.real:>10.4f} {m.eigenvalue.imag:>10.4f}  {m.kind:<24} {m.tether:>6} "
                f"{o.observability:>13.3e} {o.gramian:>12.3e}  {best}"
            )
        return "\n".join(lines)


def observability(
    lin: LinearModel, sensors: Sequence[str | Sensor] | None = None, *, tolerance: float = 1e-9, horizon: float | None = None
) -> Observability:
    """The PBH observability of every mode of ``lin`` through a sensor set (module docstring).

    Parameters
    ----------
    lin
        The linear model (``tc.linearize``).
    sensors
        Sensor names or :class:`~tethercontrol.system.sensor_declarations.Sensor` objects; default: ``lin``'s own
        outputs (C as it stands, e.g. from ``tc.with_sensors``).
    tolerance
        A mode is seen when its observability exceeds this times the best-seen mode's.
    horizon
        T of the Gramian measure [s]; default one orbit, 2 pi / Omega_c.

    Returns
    -------
    Observability
        One :class:`ModeObservation` per mode of ``tc.modal_analysis(lin)``.
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    tolerance = checks.positive_number(tolerance, "tolerance")
    horizon = 2.0 * np.pi / lin.orbital_rate if horizon is None else checks.positive_number(horizon, "horizon")
    measured = lin if sensors is None else with_sensors(lin, sensors)
    scale = _state_scale(lin)
    rows = measured.C / scale[None, :]  # C in the balanced state z = S x: C S^-1
    rows = rows / np.linalg.norm(rows, axis=1, keepdims=True).clip(1e-300)
    observations = []
    for mode in modal_analysis(lin):
        v = mode.vector * scale  # S v
        seen = np.abs(rows @ v) / np.linalg.norm(v)
        observations.append((mode, float(np.linalg.norm(seen)), dict(zip(measured.output_names, seen.tolist(), strict=True))))
    best = max(value for _, value, _ in observations)
    return Observability(
        [
            ModeObservation(mode, value, value > tolerance * best, by, value**2 * _energy_time(mode, lin.orbital_rate, horizon))
            for mode, value, by in observations
        ],
        measured.output_names,
        horizon,
    )


def _energy_time(mode: Mode, orbital_rate: float, horizon: float) -> float:
    """int_0^T e^(2 sigma t) dt [s], sigma = Re lambda [1/s]: T where sigma T is at round-off."""
    sigma2 = 2.0 * mode.eigenvalue.real * orbital_rate
    if abs(sigma2 * horizon) < 1e-12:
        return horizon
    return float(np.expm1(sigma2 * horizon) / sigma2)
