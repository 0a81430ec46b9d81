"""The bead model's result type and the checks of a run: :class:`BeadResult` (a
``tc.SimulationResult`` with the bead states), :func:`check_axial_resolution` (a run may span at
most :data:`MAX_AXIAL_PERIODS` periods of the chain's highest axial mode) and
:func:`integration_options` (its integrator and tolerances)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.sim.result import SimulationResult
from tethercontrol.truth.chain import BeadChain

# The most periods of the chain's highest axial mode a run may span: CVODES Adams takes about 22
# steps per period at about 38,000 steps a second for TECS's 64 nodes here, a run of about 20
# minutes; Verlet 7.9 steps per period at about 400,000 a second, about 40 s (benchmarks/truth_beads.py).
MAX_AXIAL_PERIODS = 2.0e6


@dataclass
class BeadResult(SimulationResult):
    """A ``tc.SimulationResult`` of the bead model (coordinates ``theta_j``, ``phi_j``; no inputs;
    ``hamiltonian`` None), with the bead states.

    Attributes
    ----------
    chain : BeadChain
        The discretisation (node masses, segments).
    positions, velocities : numpy.ndarray
        Inertial node states [m, m/s], (n_t, nodes, 3), nodes numbered from body 1 up.
    segment_tension : numpy.ndarray
        Tension of every segment [N], (n_t, segments); 0 where slack.
    snap_loads : list of dict
        One entry per retightening of a segment seen at the output times: ``tether`` and
        ``segment`` (1-based, from body j up), ``slack_at`` and ``taut_at`` [s] (first output time
        slack, first output time taut again), ``peak_tension`` [N] and ``peak_at`` [s] (the largest
        tension until it is slack again or the run ends, located between the output times around
        the largest sampled one, :func:`refine_peaks`). Where Verlet ran through the kernel, also one
        per slack phase that began and ended between two outputs (``truth.slack``), with
        ``between_outputs`` True and those outputs' times as ``slack_at`` and ``taut_at``.
    """

    chain: BeadChain | None = None
    positions: np.ndarray | None = None
    velocities: np.ndarray | None = None
    segment_tension: np.ndarray | None = None
    snap_loads: list[dict] = field(default_factory=list)


def check_axial_resolution(chain: BeadChain, duration: float, highest_rate: float | None = None) -> None:
    """InputError naming ``beads`` when the run would span more than :data:`MAX_AXIAL_PERIODS`
    periods of the chain's highest axial mode (``highest_rate`` [rad/s], default the chain's), with
    the largest bead count that fits."""
    rate = chain.highest_axial_rate() if highest_rate is None else highest_rate
    periods = duration * rate / (2.0 * math.pi)
    if periods <= MAX_AXIAL_PERIODS:
        return
    most = max(chain.beads)
    fitting = int((most + 1) * MAX_AXIAL_PERIODS / periods) - 1  # the highest rate grows as K + 1
    advice = f"use beads <= {fitting}" if fitting >= 1 else "shorten the duration: even 1 bead is too stiff for it"
    raise InputError(
        "beads",
        f"{most} beads per tether make the axial wave too stiff for {duration:.6g} s: its highest mode "
        f"(period {2 * math.pi / rate:.3g} s) would be resolved over {periods:.3g} periods, "
        f"more than {MAX_AXIAL_PERIODS:.0e}; {advice}",
    )


METHODS = ("adams", "bdf", "verlet")


def integration_options(method: str | None, rtol: float | None, atol: float | None, damping: float) -> dict:
    """The checked ``method``, ``rtol`` and ``atol`` of a bead run with the segment damping
    coefficient ``damping`` [s]: by default BDF when damped (its axial modes are then overdamped),
    Adams when tolerances are given, Verlet otherwise; Verlet refuses a damped chain and tolerances
    (it has a fixed step); default tolerances 1e-12 and 1e-9."""
    if method is not None and method not in METHODS:
        raise InputError("method", f"must be one of {', '.join(METHODS)} (got {method!r})")
    given = rtol is not None or atol is not None
    method = method or ("bdf" if damping > 0.0 else "adams" if given else "verlet")
    if method == "verlet":
        if damping > 0.0:
            raise InputError(
                "method", '"verlet" needs an undamped chain (its overdamped axial modes are stiff): use "bdf" or damped=False'
            )
        if given:
            raise InputError("rtol" if rtol is not None else "atol", 'sets a CVODES tolerance: "verlet" has a fixed step')
    return {"method": method, "rtol": 1e-12 if rtol is None else rtol, "atol": 1e-9 if atol is None else atol}
