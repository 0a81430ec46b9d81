"""The design model against the bead truth model, side by side (docs/truth-model.md, Cross-check).

:func:`crosscheck` computes

* the modes of both models at their equilibria on a circular orbit (design: ``tc.modal_analysis`` of
  Eq. (31); beads: :func:`bead_modes`, at every bead count K given), with the same damping
  coefficient c [s]; frequency ratios are omega over each model's frame rate (Omega_c, and the bead
  chain's w, which differ at O((l/R)^2));
* their matching: modes of the same ``kind`` and ``tether``, the n-th lowest of each model's modes of
  that (kind, tether) with the n-th of the other's (the design model has fewer: one Ritz mode per
  direction where the beads have K), with the relative difference beads / design - 1 at each K and,
  with two K or more, the limit extrapolated from the two largest K at the bead model's second order,
  f(K) = L - C / (K + 1)^2. A real mode (a tension reel's length, statically unstable at +-lambda)
  is matched by its kind alone, by its signed rate Re lambda over the frame rate: the reels' rates
  lie close and their modes mix across tethers, so each model may name another tether for the same
  rate;
* one scenario's time histories in both models: the system's ``[initial]`` state, or, where it has
  none, a small in-plane libration of tether 1 (:data:`SMALL_LIBRATION` rad), over ``duration``
  seconds, compared on common output times (``theta_j``, ``phi_j`` [rad], ``stretch_j`` [m]) by their
  largest absolute difference and its time. The beads run with the largest K given. Where the design
  model stops early (slack), the comparison covers the times both reached, and the bead model's run
  goes on through the slack phase.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol.analysis.equilibrium import equilibrium as design_equilibrium
from tethercontrol.analysis.linear import linearize
from tethercontrol.analysis.modal import ModalResult, Mode, modal_analysis
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.variants import passive_system
from tethercontrol.truth.chain import bead_chain, supported
from tethercontrol.truth.equilibrium import bead_equilibrium, tension_reeled
from tethercontrol.truth.modes import bead_modes
from tethercontrol.truth.reeled_chain import ReeledChain
from tethercontrol.truth.reeling import has_reels
from tethercontrol.truth.result import MAX_AXIAL_PERIODS, check_axial_resolution
from tethercontrol.truth.simulate import simulate_beads

SMALL_LIBRATION = 0.01  # rad: theta_1's start when the system has no [initial] state
HISTORY_SAMPLES = 401  # common output times of both runs
COMPARED = ("theta", "phi", "stretch")


@dataclass(frozen=True)
class BeadTable:
    """The bead model's modes at one bead count: ``per_tether`` K (an int, or one per tether),
    ``modes`` (tether modes, the design model's kinds), ``orbit`` (the centre of mass's modes),
    ``rate`` w [rad/s]."""

    per_tether: int | tuple[int, ...]
    modes: ModalResult
    orbit: list[Mode]
    rate: float

    def to_dict(self) -> dict:
        """``per_tether``, ``orbital_rate`` (w [rad/s]) and ``modes`` (each ``Mode.as_dict``, as
        ``modes --json``); the orbit modes under ``orbit_modes``."""
        per_tether = list(self.per_tether) if isinstance(self.per_tether, tuple) else self.per_tether
        return {
            "per_tether": per_tether,
            "orbital_rate": self.rate,
            "modes": [m.as_dict() for m in self.modes],
            "orbit_modes": [m.as_dict() for m in self.orbit],
        }


@dataclass(frozen=True)
class Histories:
    """One scenario in both models: ``initial`` (coordinate name -> value), ``per_tether`` K of the
    bead run, ``design`` and ``beads`` (the two results, on the same output times), ``compared``
    (how many of the leading output times both reached: fewer than the bead run's where the design
    model stopped early), ``differences`` (column -> (largest |beads - design| over the compared
    times, its time [s]))."""

    initial: dict[str, float]
    per_tether: int | tuple[int, ...]
    design: SimulationResult
    beads: SimulationResult
    compared: int
    differences: dict[str, tuple[float, float]]

    @property
    def t(self) -> np.ndarray:
        """The compared output times [s]."""
        return np.asarray(self.beads.t)[: self.compared]

    def columns(self, result: SimulationResult, count: int | None = None) -> dict[str, np.ndarray]:
        """The compared columns (``theta_j``, ``phi_j`` [rad], ``stretch_j`` [m]) of one result, at its
        first ``count`` output times (default: the compared ones)."""
        count = self.compared if count is None else count
        tethers = result.system.n_tethers
        return {f"{kind}_{j}": np.asarray(result[f"{kind}_{j}"])[:count] for kind in COMPARED for j in range(1, tethers + 1)}

    def to_dict(self) -> dict:
        """JSON-ready: ``initial``, ``per_tether``, ``status`` of each run, ``t`` [s] (the bead run's
        output times), ``design`` and ``beads`` (column -> values; the design's only up to where it
        stopped, its first ``compared`` times), ``compared_until`` [s], ``largest_difference`` (column ->
        ``value``, ``at`` [s]), ``snap_loads`` (the bead run's retightenings, ``BeadResult.snap_loads``)."""
        per_tether = list(self.per_tether) if isinstance(self.per_tether, tuple) else self.per_tether
        return {
            "initial": dict(self.initial),
            "per_tether": per_tether,
            "status": {"design": self.design.status, "beads": self.beads.status},
            "t": np.asarray(self.beads.t).tolist(),
            "design": {k: v.tolist() for k, v in self.columns(self.design).items()},
            "beads": {k: v.tolist() for k, v in self.columns(self.beads, len(self.beads.t)).items()},
            "compared_until": float(self.t[-1]),
            "largest_difference": {k: {"value": v, "at": at} for k, (v, at) in self.differences.items()},
            "snap_loads": [dict(snap) for snap in getattr(self.beads, "snap_loads", [])],
        }


@dataclass(frozen=True)
class CrossCheck:
    """What :func:`crosscheck` computed (module docstring).

    Attributes
    ----------
    system : TetheredSystem
    design : ModalResult
        The design model's modes (ratios over Omega_c).
    beads : list of BeadTable
        The bead model's modes, one table per K, in the order given.
    pairs : list of dict
        ``kind``, ``tether``, ``order`` (1-based within that kind and tether), ``real`` (a real
        mode: matched by kind alone, ``tether`` 0), ``design`` (frequency ratio, or a real mode's
        Re lambda / Omega_c), ``beads`` (one such ratio per K, None where that K has no such mode),
        ``difference`` (beads / design - 1 per K), ``extrapolated`` (second-order limit from the two
        largest K, or None), ``extrapolated_difference``.
    histories : Histories or None
    """

    system: TetheredSystem
    design: ModalResult
    beads: list[BeadTable]
    pairs: list[dict]
    histories: Histories | None

    def to_dict(self) -> dict:
        """JSON-ready: ``system``; ``assumed_modes`` (as ``modes --json``); ``beads``: one
        :meth:`BeadTable.to_dict`, or a list of them when several K were given; ``pairs``;
        ``histories`` (:meth:`Histories.to_dict`, or None)."""
        beads = [table.to_dict() for table in self.beads]
        return {
            "system": self.system.name,
            "assumed_modes": self.design.to_dict(),
            "beads": beads[0] if len(beads) == 1 else beads,
            "pairs": self.pairs,
            "histories": None if self.histories is None else self.histories.to_dict(),
        }

    def plot(self):
        """A matplotlib Figure: the matched frequency ratios of both models (relative difference per
        pair and K, log scale) and, with histories, theta_j and stretch_j of both models against time
        (the beads' to the end, through any slack phase)."""
        import matplotlib.pyplot as plt

        rows = 3 if self.histories is not None else 1
        fig, axes = plt.subplots(rows, 1, figsize=(8, 3.5 * rows), squeeze=False)
        ax = axes[0, 0]
        for k, table in enumerate(self.beads):
            values = [(abs(p["design"]), abs(p["difference"][k])) for p in self.pairs if p["difference"][k] is not None]
            if values:
                x, y = zip(*values, strict=True)
                ax.loglog(x, np.maximum(y, 1e-16), "o", label=f"K = {table.per_tether}")
        ax.set_xlabel("design frequency ratio omega / Omega_c (a real mode's |Re lambda| / Omega_c)")
        ax.set_ylabel("|beads / design - 1|")
        ax.legend()
        if self.histories is not None:
            ax = axes[1, 0]
            h = self.histories
            design, beads = h.columns(h.design), h.columns(h.beads)
            for j in range(1, self.system.n_tethers + 1):
                (line,) = ax.plot(h.t, design[f"theta_{j}"], label=f"theta_{j} design")
                ax.plot(h.t, beads[f"theta_{j}"], "--", color=line.get_color(), label=f"theta_{j} beads")
            ax.set_ylabel("theta [rad]")
            ax.legend(fontsize="small")
            ax = axes[2, 0]
            whole = h.columns(h.beads, len(h.beads.t))
            for j in range(1, self.system.n_tethers + 1):
                (line,) = ax.plot(h.t, design[f"stretch_{j}"], label=f"stretch_{j} design")
                ax.plot(h.beads.t, whole[f"stretch_{j}"], "--", color=line.get_color(), label=f"stretch_{j} beads")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("stretch [m]")
            ax.legend(fontsize="small")
        fig.suptitle(f"{self.system.name}: design model vs beads")
        fig.tight_layout()
        return fig


def crosscheck(
    system: TetheredSystem | Model, beads: Sequence[int] = (4,), duration: float | None = None, *, samples: int = HISTORY_SAMPLES
) -> CrossCheck:
    """Both models of ``system`` side by side (module docstring).

    Parameters
    ----------
    system
        A system the bead model accepts (tethers of fixed length or on tension reels, no
        crawlers), on a circular orbit (the modes are about the relative equilibrium), or its
        design model.
    beads
        Bead counts K per tether (each an int >= 1, or one per tether), at least one.
    duration
        Simulated time of the scenario [s]; None: no histories.
    samples
        Common output times of the two runs.

    Raises
    ------
    InputError
        ``beads``, ``duration``, or the system (the field the bead model refuses).
    """
    model = system if isinstance(system, Model) else Model(system)
    system = model.system
    if not system.orbit.is_circular:
        raise InputError(
            "orbit.eccentricity", "the modes are about a relative equilibrium, which exists only on a circular orbit"
        )
    counts = list(beads)
    if not counts:
        raise InputError("beads", "needs at least one bead count")
    locked = system if tension_reeled(system) is None else passive_system(system)  # refuses laws and crawlers
    chains = [bead_chain(locked, k) for k in counts]  # checks every K and the system first
    if duration is not None:
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise InputError("duration", f"must be a positive number of seconds (got {duration!r})")
        check_axial_resolution(chains[-1], duration)
    eq = design_equilibrium(model)
    lin = linearize(model, eq)
    design = modal_analysis(lin)
    c = lin.damping_coefficient
    tables = []
    for k in counts:
        table, orbit = bead_modes(bead_equilibrium(model, k), c)
        tables.append(BeadTable(_plain(k), table, orbit, table.orbital_rate))
    histories = None if duration is None else _histories(model, counts[-1], duration, samples)
    return CrossCheck(system, design, tables, match(design, tables), histories)


def _plain(k) -> int | tuple[int, ...]:
    return int(k) if np.isscalar(k) else tuple(int(v) for v in k)


def _grouped(modes: ModalResult) -> dict[tuple[str, int], list[float]]:
    """Frequency ratios by (kind, tether), lowest first (the damped pairs only: one per oscillation);
    real modes by (kind, 0), their Re lambda over the rate (module docstring)."""
    groups: dict[tuple[str, int], list[float]] = {}
    for mode in modes:
        if mode.eigenvalue.imag < 0.0:
            continue  # the conjugate of a listed pair
        if mode.eigenvalue.imag == 0.0:
            groups.setdefault((mode.kind, 0), []).append(mode.eigenvalue.real)
        else:
            groups.setdefault((mode.kind, mode.tether), []).append(mode.frequency_ratio)
    return {key: sorted(values) for key, values in groups.items()}


def match(design: ModalResult, tables: Sequence[BeadTable]) -> list[dict]:
    """The pairs of :class:`CrossCheck` (module docstring), in the design model's frequency order."""
    reference = _grouped(design)
    per_k = [_grouped(table.modes) for table in tables]
    pairs = []
    for (kind, tether), values in reference.items():
        sizes = [_own(t.per_tether, tether) for t in tables]
        for n, value in enumerate(values):
            found = [group.get((kind, tether), []) for group in per_k]
            ratios = [g[n] if n < len(g) else None for g in found]
            difference = [None if r is None or value == 0 else r / value - 1.0 for r in ratios]
            limit = _extrapolated(sizes, ratios)
            pairs.append(
                {
                    "kind": kind,
                    "tether": tether,
                    "order": n + 1,
                    "real": tether == 0,
                    "design": value,
                    "beads": ratios,
                    "difference": difference,
                    "extrapolated": limit,
                    "extrapolated_difference": None if limit is None or value == 0 else limit / value - 1.0,
                }
            )
    return sorted(pairs, key=lambda p: p["design"])


def _own(per_tether: int | tuple[int, ...], tether: int) -> int:
    """Tether ``tether``'s bead count (1-based; 0, the orbit, takes the largest)."""
    if isinstance(per_tether, int):
        return per_tether
    return per_tether[tether - 1] if tether >= 1 else max(per_tether)


def _extrapolated(sizes: Sequence[int], ratios: Sequence[float | None]) -> float | None:
    """L of f(K) = L - C / (K + 1)^2 through the two largest distinct K with a value, or None."""
    known = sorted({k: r for k, r in zip(sizes, ratios, strict=True) if r is not None}.items())
    if len(known) < 2:
        return None
    (k1, f1), (k2, f2) = known[-2], known[-1]
    h1, h2 = (k1 + 1.0) ** -2, (k2 + 1.0) ** -2
    return (f2 * h1 - f1 * h2) / (h1 - h2)


def scenario_initial(system: TetheredSystem) -> InitialConditions:
    """The system's ``[initial]`` state, or theta_1 = :data:`SMALL_LIBRATION` rad where it has none."""
    if system.initial.q or system.initial.qdot:
        return system.initial
    return InitialConditions(q={"theta_1": SMALL_LIBRATION})


def _histories(model: Model, k, duration: float, samples: int) -> Histories:
    initial = scenario_initial(model.system)
    times = np.linspace(0.0, duration, samples)
    design = simulate(model, duration, initial=initial, t_eval=times, progress=False)
    beads = simulate_beads(model, duration, beads=k, initial=initial, t_eval=times)
    n = _common(times, design.t, beads.t)
    start = dict(initial.q) | {f"{name.removesuffix('_dot')}_dot": v for name, v in initial.qdot.items()}
    history = Histories(start, _plain(k), design, beads, n, {})
    a, b = history.columns(design), history.columns(beads)
    for name in a:
        gap = np.abs(b[name] - a[name])
        worst = int(np.argmax(gap))
        history.differences[name] = (float(gap[worst]), float(times[worst]))
    return history


def _common(times: np.ndarray, *reached: np.ndarray) -> int:
    """How many of the leading output ``times`` every run reached (a run that stopped early may end
    at its stop time, between two outputs)."""
    n = len(times)
    for t in reached:
        same = np.isclose(t[: min(n, len(t))], times[: min(n, len(t))], rtol=0.0, atol=1e-9 * times[-1])
        n = min(n, int(np.argmin(same)) if not same.all() else len(same))
    return n


def rerun_beads(system: TetheredSystem, duration: float, preferred: int = 10) -> int | None:
    """A bead count K <= ``preferred`` with which :func:`simulate_beads` accepts ``duration``
    seconds of ``system`` (:data:`MAX_AXIAL_PERIODS` periods of its highest axial mode), or None
    where the bead model refuses the system or even K = 1 is too stiff (a reeled system's chain
    included, ``reeled_run``)."""
    try:
        supported(system, reeling=True)
        one = (1,) * system.n_tethers
        rate = ReeledChain(system, one).highest_rate() if has_reels(system) else bead_chain(system, one).highest_axial_rate()
    except InputError:
        return None
    # The highest axial rate grows as K + 1: K + 1 <= 2 MAX_AXIAL_PERIODS pi / (duration rate(K = 1) / 2).
    fitting = int(2.0 * MAX_AXIAL_PERIODS * 2.0 * math.pi / (duration * rate)) - 1
    return min(preferred, fitting) if fitting >= 1 else None
