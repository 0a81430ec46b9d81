"""What a simulation keeps and what it watches: the :class:`Recorder` accumulates the samples and
derives the result's tether quantities (lengths, stretches, tensions along every tether, the
applied inputs, the crawler signals); the guards (:class:`Guard`) are the physical limits checked after
every integrator call at its output times:

* a tether can only pull: a negative tension at one of the 21 points along a tether (``on_slack``:
  "stop", "warn" or "raise"; status "slack");
* nothing goes underground: a body or tether point below the surface (``model.surface``) stops the
  run with status "below surface" (with no surface, ``orbit.surface`` = 0, it is not checked).

The first time one is crossed is located by bisection in time (``EVENT_BISECTIONS`` halvings, to
1e-9 relative) and reported in ``result.events`` with what crossed it and the time.
"""

from __future__ import annotations

import functools
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.model.rigid_tension import rigid_tethers
from tethercontrol.model.sample_outputs import COMPILED_FROM, SampleOutputs, sample_outputs
from tethercontrol.model.surface import first_below
from tethercontrol.sim.contract import MeasuredController
from tethercontrol.sim.result import SimulationError, SimulationResult, SlackTetherError

if TYPE_CHECKING:
    from tethercontrol.sim.integration import Integrator
    from tethercontrol.sim.measurement import Readings

EVENT_BISECTIONS = 40


def latest_at(times, t: np.ndarray) -> np.ndarray:
    """For each of ``t`` [s], the index of the latest of ``times`` (increasing) at or before it (0
    before them all): a value held from each of ``times`` to the next."""
    return np.maximum(np.searchsorted(times, t, side="right") - 1, 0)


def reading_signals(readings: Readings, t: np.ndarray) -> dict[str, np.ndarray]:
    """``measured_<sensor>`` at the output times ``t``: every sensor's latest reading, held."""
    times, values = zip(*readings.history, strict=True)
    latest = latest_at(times, t)
    return {f"measured_{name}": np.array(values)[latest, i] for i, name in enumerate(readings.sensor_names)}


@dataclass(frozen=True)
class Guard:
    """A physical limit checked at the output times (module docstring). ``first(times, states,
    accelerations, u)`` gives (sample, what) of the first sample past it, or None; ``event(what, t)``
    describes the crossing; ``policy`` is "stop", "warn" or "raise" (raising ``error``); a run it
    stops has ``status``."""

    status: str
    first: Callable
    event: Callable[[object, float], str]
    policy: str
    error: type[SimulationError] = SimulationError


def run_guards(record: Recorder, on_slack: str) -> tuple[Guard, ...]:
    """The guards of a run, in the order that breaks a tie: a slack tether, then (where the orbit has
    a surface) a point below it."""
    slack = Guard(
        "slack",
        record.first_slack,
        lambda j, t: f"tether {j} went slack (negative tension) at t = {t:.6g} s",
        on_slack,
        SlackTetherError,
    )
    if record.model.system.orbit.surface <= 0.0:
        return (slack,)
    below = Guard(
        "below surface", record.first_below_surface, lambda point, t: f"{point} reached the surface at t = {t:.6g} s", "stop"
    )
    return slack, below


def first_crossing(guards, times, states, accelerations, u) -> tuple[int, Guard, object] | None:
    """(sample, guard, what) of the earliest sample past any guard (ties: the first guard), or None."""
    hits = [(hit[0], k, guard, hit[1]) for k, guard in enumerate(guards) if (hit := guard.first(times, states, accelerations, u))]
    if not hits:
        return None
    sample, _, guard, what = min(hits, key=lambda h: h[:2])
    return sample, guard, what


def record_chunk(guards, integ: Integrator, record: Recorder, before, chunk, u, partial) -> tuple[str, str] | None:
    """Record one integrator call's samples ``chunk`` = (times, states, accelerations), started from
    ``before`` = (t, x, z), up to the first time a guard is crossed (bisected), and report that crossing
    by its guard's policy. Returns (status, message) when the run stops there, else None (after a
    "warn", the rest of the chunk is checked against the other guards)."""
    times, xs, zs = chunk
    while (hit := first_crossing(guards, times, xs, zs, u)) is not None:
        k = hit[0]
        t_lo, x_lo, z_lo = before if k == 0 else (times[k - 1], xs[k - 1], zs[k - 1])
        t_s, x_s, z_s = bisect(integ, functools.partial(is_crossed, guards, u=u), t_lo, times[k], x_lo, z_lo, u)
        _, guard, what = first_crossing(guards, np.array([t_s]), x_s[None, :], z_s[None, :], u) or hit
        keep = times[:k] <= t_s
        record.add(times[:k][keep], xs[:k][keep], zs[:k][keep], u)
        record.add([t_s], x_s[None, :], z_s[None, :], u)
        event = guard.event(what, t_s)
        record.events.append((t_s, event))
        if guard.policy == "raise":
            raise guard.error(event, partial(guard.status, event))
        warnings.warn(event, RuntimeWarning, stacklevel=3)
        if guard.policy == "stop":
            return guard.status, event
        later = times[k:] > t_s
        guards = tuple(g for g in guards if g is not guard)
        before, times, xs, zs = (t_s, x_s, z_s), times[k:][later], xs[k:][later], zs[k:][later]
    record.add(times, xs, zs, u)
    return None


def is_crossed(guards, times, states, accelerations, u) -> bool:
    """Whether any guard is crossed at any of the samples."""
    return first_crossing(guards, times, states, accelerations, u) is not None


def bisect(integ: Integrator, crossed: Callable, t_lo, t_hi, x_lo, z_lo, u):
    """Locate the first time in (t_lo, t_hi] where ``crossed(times, states, accelerations)`` holds
    (it holds at t_hi, not at t_lo): (t, x, z) there."""
    best = (t_hi, None, None)
    for _ in range(EVENT_BISECTIONS):
        if t_hi - t_lo <= 1e-9 * max(1.0, t_hi):
            break
        mid = 0.5 * (t_lo + t_hi)
        xs, zs = integ.run(t_lo, np.array([mid]), x_lo, z_lo, u)
        if crossed(np.array([mid]), xs, zs):
            t_hi, best = mid, (mid, xs[0], zs[0])
        else:
            t_lo, x_lo, z_lo = mid, xs[0], zs[0]
    if best[1] is None:
        xs, zs = integ.run(t_lo, np.array([t_hi]), x_lo, z_lo, u)
        best = (t_hi, xs[0], zs[0])
    return best


class Recorder:
    """Accumulates samples and derives the tether quantities of the result. A run of ``outputs``
    output times evaluates them compiled from ``COMPILED_FROM`` on (``model/sample_outputs.py``), the
    slack guard's tensions included, once a sample: what the guards evaluated is kept for the result."""

    def __init__(self, model: Model, integ: Integrator, readings: Readings | None = None, outputs: int = 0):
        self.model, self.integ, self.readings = model, integ, readings
        self.compiled_outputs = outputs >= COMPILED_FROM
        self._checked: tuple[np.ndarray, np.ndarray, SampleOutputs] | None = None  # the chunk the guards saw last
        self.outputs: list[SampleOutputs] = []  # with a compiled run's recorded samples, one entry per add
        self.estimates: list[tuple[float, np.ndarray]] = []
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.accelerations: list[np.ndarray] = []
        self.held: list[np.ndarray] = []
        self.events: list[tuple[float, str]] = []
        self.rigid = bool(rigid_tethers(model.structure))

    def add(self, times, states, accelerations, u) -> None:
        if self.compiled_outputs:  # the result's outputs kept with the samples: the guards' own where they saw these
            checked = self._checked
            seen = checked is not None and checked[0] is times and checked[1] is states
            self.outputs.append(checked[2] if seen else self._outputs_at(np.asarray(times, float), np.asarray(states)))
        for t, x, a in zip(times, states, accelerations, strict=True):
            self.times.append(float(t))
            self.states.append(np.asarray(x, float))
            self.accelerations.append(np.asarray(a, float))
            self.held.append(np.asarray(u, float))

    def estimated(self, t: float, controller: object) -> None:
        """Keep a measured controller's state estimate after its update at ``t`` [s], if it gives one."""
        estimate = controller.state_estimate() if isinstance(controller, MeasuredController) else None
        if estimate is not None:
            self.estimates.append((float(t), np.asarray(estimate, float).ravel()))

    def applied(self, t: np.ndarray, x: np.ndarray, held: np.ndarray) -> np.ndarray:
        """The inputs the plant saw (held inputs with the controller's set, the actuators' forces where
        lagged), samples x inputs."""
        if not self.integ.dae.sets_inputs:
            return np.array(held, float)
        return self._inputs_by(self.integ.dae.applied, t, x, held)

    def _inputs_by(self, function, t: np.ndarray, x: np.ndarray, held: np.ndarray) -> np.ndarray:
        """``function`` (x, t, p_c, u) -> inputs (the DAE's ``applied`` or ``commanded``) at every
        sample, samples x inputs."""
        dae, count = self.integ.dae, len(t)
        parameters = np.tile(dae.parameters[:, None], (1, count))
        return np.array(function.map(count)(x.T, np.asarray(t)[None, :], parameters, held.T)).T

    def tensions(self, t: np.ndarray, x: np.ndarray, a: np.ndarray, held: np.ndarray, strain=None) -> np.ndarray:
        """Tension along every tether [N], samples x tethers x points: the strain tension (``strain``
        where already evaluated), and for a rigid tether the constraint force (which needs the
        accelerations and the applied inputs)."""
        model, count = self.model, len(t)
        n = model.n_q
        times = np.asarray(t)[None, :]
        if not self.rigid:
            if strain is not None:
                return strain
            if self.compiled_outputs:
                return self._chunk_outputs(t, x).tension
            values = model.tension.map(count)(x[:, :n].T, times)
            return np.array(values).reshape(model.system.n_tethers, count, -1).transpose(1, 0, 2)
        damping = np.full((1, count), self.integ.setup.damping)
        u = self.applied(t, x, held)
        values = model.tether_tension.map(count)(x[:, :n].T, x[:, n : 2 * n].T, a.T, u.T, times, damping)
        return np.array(values).reshape(model.system.n_tethers, count, -1).transpose(1, 0, 2)

    def first_slack(
        self, times: np.ndarray, states: np.ndarray, accelerations: np.ndarray, u: np.ndarray
    ) -> tuple[int, int] | None:
        """(sample, 1-based tether) of the first sample where a tension is negative, or None."""
        held = np.tile(np.asarray(u, float), (len(times), 1))
        least = self.tensions(times, np.asarray(states), np.asarray(accelerations), held).min(axis=2)  # samples x tethers
        slack = np.flatnonzero(least.min(axis=1) < 0.0)
        if slack.size == 0:
            return None
        return int(slack[0]), int(np.argmin(least[slack[0]])) + 1

    def first_below_surface(self, times, states, accelerations, u) -> tuple[int, str] | None:
        """(sample, name of the lowest point) of the first sample where a body or tether point is below
        the surface (``surface.first_below``), or None."""
        known = None
        if self.compiled_outputs:
            outputs = self._chunk_outputs(times, states)
            known = (outputs.positions, outputs.lengths)
        return first_below(self.model, np.asarray(times), np.asarray(states)[:, : self.model.n_q], known)

    def _chunk_outputs(self, times: np.ndarray, states: np.ndarray) -> SampleOutputs:
        """The compiled outputs at the samples the guards check, evaluated once for all the guards
        (and kept for the result when these samples are recorded)."""
        if self._checked is None or self._checked[0] is not times or self._checked[1] is not states:
            self._checked = (times, states, self._outputs_at(times, np.asarray(states)))
        return self._checked[2]

    def _outputs_at(self, times: np.ndarray, states: np.ndarray) -> SampleOutputs:
        n = self.model.n_q
        return sample_outputs(self.model, times, states[:, :n], states[:, n : 2 * n], compiled_form=True)

    def _recorded_outputs(self, keep: np.ndarray | None) -> SampleOutputs:
        """The outputs at every recorded sample (``keep``: those kept), from the ones evaluated as the
        samples were recorded."""
        fields = [np.concatenate([getattr(o, name) for o in self.outputs]) for name in SampleOutputs.__dataclass_fields__]
        return SampleOutputs(*(f if keep is None else f[keep] for f in fields))

    def result(self, system, status, message, stats, start, outputs=None) -> SimulationResult:
        model = self.model
        n = model.n_q
        t = np.array(self.times)
        x, a, held = np.array(self.states), np.array(self.accelerations), np.array(self.held)
        keep = np.isin(t, outputs) if outputs is not None and status == "completed" else None
        if keep is not None:
            t, x, a, held = t[keep], x[keep], a[keep], held[keep]
        q, qdot = x[:, :n], x[:, n : 2 * n]  # the actuators' forces, where any, follow
        if self.compiled_outputs:
            outputs_at = self._recorded_outputs(keep)
        else:
            outputs_at = sample_outputs(model, t, q, qdot, compiled_form=False)
        lengths, stretch = outputs_at.lengths, outputs_at.stretch
        tension = self.tensions(t, x, a, held, strain=outputs_at.tension)
        applied = self.applied(t, x, held)
        signals = (
            self._crawler_signals(t, x, a, applied, tension) | self._measurement_signals(t, x) | self._command_signals(t, x, held)
        )
        hamiltonian = None
        if system.orbit.is_circular:
            hamiltonian = outputs_at.hamiltonian
        stats = dict(stats, wall_time=time.perf_counter() - start)
        return SimulationResult(
            system,
            t,
            q,
            qdot,
            model.coordinate_names,
            lengths,
            stretch,
            tension,
            hamiltonian,
            applied,
            model.input_names,
            status,
            message,
            list(self.events),
            stats,
            signals,
            self.integ.setup.inputs.copy(),
        )

    def _command_signals(self, t: np.ndarray, x: np.ndarray, held: np.ndarray) -> dict[str, np.ndarray]:
        """Under actuators, ``command_<input>``: what each lagged input was commanded [N] (the
        result's ``inputs`` hold the forces the plant saw)."""
        dae = self.integ.dae
        if not dae.lagged or not len(t):
            return {}
        commands = self._inputs_by(dae.commanded, t, x, held)
        return {f"command_{self.model.input_names[k]}": commands[:, k] for k in dae.lagged}

    def _measurement_signals(self, t: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
        """Under a measured controller, held from each reading or sample to the next: every sensor's
        reading ``measured_<sensor>``, and, where the controller gives one, its state estimate
        ``estimate_<state>`` and ``estimation_error_<state>`` = estimate - true state."""
        if self.readings is None or not self.readings.history or not len(t):
            return {}
        signals = reading_signals(self.readings, t)
        if self.estimates:
            times, values = zip(*self.estimates, strict=True)
            held = np.array(values)[latest_at(times, t)]
            for k, name in enumerate(self.model.state_names):
                signals[f"estimate_{name}"] = held[:, k]
                signals[f"estimation_error_{name}"] = held[:, k] - x[:, k]
        return signals

    def _crawler_signals(self, t, x, a, applied, tension) -> dict[str, np.ndarray]:
        """s, s', drive force, its power and the tensions on both sides of every crawler."""
        model, system = self.model, self.model.system
        if not system.crawlers:
            return {}
        n, count = model.n_q, len(t)
        damping = np.full((1, count), self.integ.setup.damping)
        drives = np.array(
            model.crawler_drive.map(count)(x[:, :n].T, x[:, n : 2 * n].T, a.T, applied.T, np.asarray(t)[None, :], damping)
        )
        signals: dict[str, np.ndarray] = {}
        for k, crawler in enumerate(system.crawlers):
            body, below = crawler.body, system.tethers[crawler.below - 1]
            if crawler.driven:
                index = model.coordinates.index(f"crawler_{body}")
                rate = x[:, n + index]
            else:
                travelled, rate, _ = below.profile.evaluate(t, below.length)  # type: ignore[union-attr]
                signals[f"crawler_{body}"] = travelled - below.length
                signals[f"crawler_{body}_dot"] = rate
                signals[f"drive_{body}"] = drives[k]
            signals[f"drive_power_{body}"] = drives[k] * rate
            signals[f"tension_below_{body}"] = tension[:, crawler.below - 1, -1]
            signals[f"tension_above_{body}"] = tension[:, crawler.above - 1, 0]
        return signals
