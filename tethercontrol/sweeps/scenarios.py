"""The scenario registry: what one run of a sweep simulates.

A :class:`Scenario` turns a run's system (the sweep's system with the run's parameters and initial
values applied) into a :class:`~tethercontrol.SimulationResult`; the sweep derives the metrics from
it (``metrics.py``). Registered scenarios (``SCENARIOS``):

* ``simulate`` -- open loop: ``tc.simulate`` from the system's initial state at the nominal inputs,
  exactly what ``tethercontrol simulate`` runs (same tolerances and output times by default).
* ``lqr`` -- closed loop: an LQR designed on the Eq. (31) model at the run's own parameters and
  equilibrium (``tc.controllers.lqr``), its inputs clipped to bounds, in the nonlinear model.
  Options: ``inputs`` (required: input names, e.g. ``["tension_1", "tension_2", "tension_3"]``),
  ``tension_floor``, ``tension_ceiling``, ``thrust_limit`` [N] (the bounds of ``Limits``; default:
  reel tensions >= 0, thrust unlimited). Every run's DAE has the same structure (the gains are parameters), so the
  sweep compiles one library.
* ``lqg`` -- closed loop through the system's ``[[sensors]]`` (``tc.controllers.lqg``: LQR and a
  Kalman filter at the run's parameters and sensor noise), the noise drawn from the run's seed; the
  options of ``lqr``. Sensor values are dispersions by path: ``sensors[k].noise``, ``.bias``,
  ``.latency``, ``.noise_density``, ``.bias_walk``, ``.quantization``.

Add a scenario with :func:`register_scenario`; its functions must be importable by the workers
(module-level functions of an installed module), since each worker looks nothing up by name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from tethercontrol.model.plant import Model
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.validation import SystemDefinitionError

if TYPE_CHECKING:
    from tethercontrol.sweeps.spec import SweepSpec

LQR_LIMITS = ("tension_floor", "tension_ceiling", "thrust_limit")


@dataclass(frozen=True)
class Scenario:
    """``run(system, spec)`` -> the run's SimulationResult (raise to fail the run: the sweep records
    the message); ``check(options, system)`` validates the sweep file's ``[options]`` (raise
    SystemDefinitionError naming ``options.<key>``); ``controlled``: the run has a controller, so
    its metrics include settling times and control energy; ``seeded``: ``run`` also takes
    ``seed=`` (the run's own seed, for its sensor noise)."""

    name: str
    run: Callable[..., SimulationResult]
    check: Callable[[Mapping[str, Any], TetheredSystem], None]
    controlled: bool
    seeded: bool = False


def open_loop(system: TetheredSystem, spec: SweepSpec) -> SimulationResult:
    return simulate(system, spec.duration, rtol=spec.rtol, atol=spec.atol, progress=False)


def check_no_options(options: Mapping[str, Any], system: TetheredSystem) -> None:  # noqa: ARG001 (the check signature)
    if options:
        raise SystemDefinitionError(f"options.{next(iter(options))}", "unknown key (this scenario takes no options)")


def lqr_limits(options: Mapping[str, Any]):
    """The Limits of the ``lqr`` scenario's options: reel tensions in [tension_floor (default 0),
    tension_ceiling], every thrust component within +-thrust_limit."""
    from tethercontrol.controllers import Limits

    bounds: dict[str, tuple[float | None, float | None]] = {
        "tension": (float(options.get("tension_floor", 0.0)), options.get("tension_ceiling"))
    }
    if "thrust_limit" in options:
        bounds["thrust"] = (-float(options["thrust_limit"]), float(options["thrust_limit"]))
    return Limits(bounds=bounds)


def lqr_closed_loop(system: TetheredSystem, spec: SweepSpec) -> SimulationResult:
    from tethercontrol.workflows import design_lqr

    inputs, limits = list(spec.options["inputs"]), lqr_limits(spec.options)
    study = design_lqr(system, inputs, limits, duration=spec.duration, compare=False, rtol=spec.rtol, atol=spec.atol)
    return study.closed_loop


def check_lqr_options(options: Mapping[str, Any], system: TetheredSystem) -> None:
    for key in options:
        if key not in ("inputs", *LQR_LIMITS):
            raise SystemDefinitionError(f"options.{key}", f"unknown key (allowed: inputs, {', '.join(LQR_LIMITS)})")
    inputs = options.get("inputs")
    available = Model(system).input_names
    if not isinstance(inputs, list) or not inputs:
        raise SystemDefinitionError("options.inputs", f"required: a list of input names (available: {', '.join(available)})")
    for name in inputs:
        if name not in available:
            raise SystemDefinitionError("options.inputs", f"unknown input {name!r} (available: {', '.join(available)})")
    for key in LQR_LIMITS:
        value = options.get(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise SystemDefinitionError(f"options.{key}", f"must be a number >= 0 [N] (got {value!r})")


def lqg_closed_loop(system: TetheredSystem, spec: SweepSpec, seed: int) -> SimulationResult:
    """LQG (``tc.controllers.lqg``) through the system's declared sensors, designed at the run's own
    parameters and sensor noise, the noise drawn from the run's seed."""
    from tethercontrol.analysis.linear import linearize
    from tethercontrol.controllers.estimation import lqg

    model = Model(system)
    controller = lqg(linearize(model), list(spec.options["inputs"]), system.sensors, limits=lqr_limits(spec.options))
    return simulate(model, spec.duration, controller=controller, rtol=spec.rtol, atol=spec.atol, progress=False, seed=seed)


def check_lqg_options(options: Mapping[str, Any], system: TetheredSystem) -> None:
    check_lqr_options(options, system)
    if not system.sensors:
        raise SystemDefinitionError("options", "the lqg scenario measures the system's sensors: declare [[sensors]] in its file")


SCENARIOS: dict[str, Scenario] = {}


def register_scenario(scenario: Scenario) -> None:
    """Add ``scenario`` to the registry under ``scenario.name`` (replacing one of that name)."""
    SCENARIOS[scenario.name] = scenario


register_scenario(Scenario("simulate", open_loop, check_no_options, controlled=False))
register_scenario(Scenario("lqr", lqr_closed_loop, check_lqr_options, controlled=True))
register_scenario(Scenario("lqg", lqg_closed_loop, check_lqg_options, controlled=True, seeded=True))
