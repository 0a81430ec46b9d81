"""Which modes a sensor set sees: the PBH test per mode of (A, C) on the Eq. (31) model.

A mode with right eigenvector v (A v = lambda v) is observable through the outputs y = C x exactly
when C v != 0 (Popov-Belevitch-Hautus). Its observability here is |C_b v_b| / |v_b| in the balanced
state of the modal analysis (angles as arc lengths over the tether, rates over Omega_c:
``modal._state_scale``) with every sensor's row of C_b scaled to unit norm, so that sensors in N, m and
rad weigh alike; a mode counts as seen when its observability exceeds ``tolerance`` times the best
seen mode's (unseen modes sit at round-off, ~1e-16 of it). The modes are those of
``tc.modal_analysis`` (index, kind, tether), so what a sensor set misses is named as the LQR's
unreachable modes are.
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
    """

    mode: Mode
    observability: float
    observed: bool
    by_sensor: dict[str, float]

    def as_dict(self) -> dict:
        """JSON-ready: the mode's :meth:`~tethercontrol.analysis.modal.Mode.as_dict` (index, lambda /
        Omega_c, kind, tether, ...) with ``observability``, ``observed`` and ``by_sensor``."""
        return {
            **self.mode.as_dict(),
            "observability": self.observability,
            "observed": self.observed,
            "by_sensor": dict(self.by_sensor),
        }


class Observability(Sequence[ModeObservation]):
    """The modes of a linear model with their observability through its sensors, in modal-table
    order; ``ranked`` best seen first, ``unseen`` the modes no sensor sees; ``str`` is a table,
    ``to_dict()`` its data."""

    def __init__(self, observations: list[ModeObservation], sensor_names: tuple[str, ...]):
        self._observations = observations
        self.sensor_names = sensor_names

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
    def unseen(self) -> list[Mode]:
        """The modes the sensors do not see (their states cannot be estimated from the outputs)."""
        return [o.mode for o in self._observations if not o.observed]

    def to_dict(self) -> dict:
        """JSON-ready (the ``observability --json`` output): ``sensors`` (their names), ``modes`` (each
        :meth:`ModeObservation.as_dict`, in modal-table order) and ``unseen`` (the indices of the modes
        no sensor sees)."""
        return {
            "sensors": list(self.sensor_names),
            "modes": [o.as_dict() for o in self._observations],
            "unseen": [m.index for m in self.unseen],
        }

    def __str__(self) -> str:
        lines = [f"{'mode':>4} {'Re/Omega':>10} {'Im/Omega':>10}  {'kind':<24} {'tether':>6} {'observability':>13}  best sensor"]
        for o in self.ranked:
            m = o.mode
            best = max(o.by_sensor, key=o.by_sensor.get) if o.observed else "NOT SEEN"
            lines.append(
                f"{m.index:>4} {m.eigenvalue.real:>10.4f} {m.eigenvalue.imag:>10.4f}  {m.kind:<24} {m.tether:>6} "
                f"{o.observability:>13.3e}  {best}"
            )
        return "\n".join(lines)


def observability(lin: LinearModel, sensors: Sequence[str | Sensor] | None = None, *, tolerance: float = 1e-9) -> Observability:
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

    Returns
    -------
    Observability
        One :class:`ModeObservation` per mode of ``tc.modal_analysis(lin)``.
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    tolerance = checks.positive_number(tolerance, "tolerance")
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
        [ModeObservation(mode, value, value > tolerance * best, by) for mode, value, by in observations], measured.output_names
    )
