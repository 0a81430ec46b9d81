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
  reel tensions >= 0, thrust unlimited), ``sample_time`` [s] (a discrete design held over samples;
  default continuous, which the bead model does not take). Every run's DAE has the same structure
  (the gains are parameters), so the sweep compiles one library.
* ``lqg`` -- closed loop through the system's ``[[sensors]]`` (``tc.controllers.lqg``: LQR and a
  Kalman filter at the run's parameters and sensor noise), the noise drawn from the run's seed; the
  options of ``lqr``. Sensor values are dispersions by path: ``sensors[k].noise``, ``.bias``,
  ``.latency``, ``.noise_density``, ``.bias_walk``, ``.quantization``.

A sweep file's ``truth = "beads"`` runs every scenario on the bead truth model (``tc.simulate(...,
truth="beads", beads=K)``, ``SweepSpec.simulate_options``).

Add a scenario with :func:`register_scenario`; its functions must be importable by the workers
(module-level functions of an installed module), since each worker looks nothing up by name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from tethercontrol.dispatch import simulate
from tethercontrol.model.plant import Model
from tethercontrol.sim.result import SimulationResult
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.validation import SystemDefinitionError

if TYPE_CHECKING:
    from tethercontrol.sweeps.spec import SweepSpec

LQR_LIMITS = ("tension_floor", "tension_ceiling", "thrust_limit")
LQR_OPTIONS = ("inputs", *LQR_LIMITS, "sample_time")


@dataclass(frozen=True)
class Scenario:
    """``run(system, spec)`` -> the run's SimulationResult (raise to fail the run: the sweep records
    the message); ``check(options, system)`` validates the sweep file's ``[options]`` (raise
    SystemDefinitionError naming ``options.<key>``); ``controlled``: the run has a controller, so
    its metrics include settling times and control energy; ``seeded``: ``run`` also takes
    ``seed=`` (the run's own seed, for its sensor noise); ``sampled_on_beads``: on the bead model
    its design needs ``options.sample_time``."""

    name: str
    run: Callable[..., SimulationResult]
    check: Callable[[Mapping[str, Any], TetheredSystem], None]
    controlled: bool
    seeded: bool = False
    sampled_on_beads: bool = False


def open_loop(system: TetheredSystem, spec: SweepSpec) -> SimulationResult:
    return simulate(system, spec.duration, progress=False, **spec.simulate_options)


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

    inputs, limits, sample_time = list(spec.options["inputs"]), lqr_limits(spec.options), spec.options.get("sample_time")
    study = design_lqr(
        system, inputs, limits, sample_time=sample_time, duration=spec.duration, compare=False, **spec.simulate_options
    )
    return study.closed_loop


def check_lqr_options(options: Mapping[str, Any], system: TetheredSystem) -> None:
    for key in options:
        if key not in LQR_OPTIONS:
            raise SystemDefinitionError(f"options.{key}", f"unknown key (allowed: {', '.join(LQR_OPTIONS)})")
    step = options.get("sample_time", 1.0)
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
        raise SystemDefinitionError("options.sample_time", f"must be a positive number of seconds (got {step!r})")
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
    return simulate(model, spec.duration, controller=controller, progress=False, seed=seed, **spec.simulate_options)


def check_lqg_options(options: Mapping[str, Any], system: TetheredSystem) -> None:
    check_lqr_options(options, system)
    if not system.sensors:
        raise SystemDefinitionError("options", "the lqg scenario measures the system's sensors: declare [[sensors]] in its file")


SCENARIOS: dict[str, Scenario] = {}


def register_scenario(scenario: Scenario) -> None:
    """Add ``scenario`` to the registry under ``scenario.name`` (replacing one of that name)."""
    SCENARIOS[scenario.name] = scenario


register_scenario(Scenario("simulate", open_loop, check_no_options, controlled=False))
register_scenario(Scenario("lqr", lqr_closed_loop, check_lqr_options, controlled=True, sampled_on_beads=True))
register_scenario(Scenario("lqg", lqg_closed_loop, check_lqg_options, controlled=True, seeded=True))
