"""The LQR design workflow in one call: stationkeeping equilibrium -> Eq. (31) -> LQR -> the closed
loop in the full nonlinear model, beside the passive system (every reel locked).

``design_lqr(system, inputs, limits=...)`` is what ``tethercontrol design``, the closed-loop cases, the
``lqr`` sweep scenario and the README run; it returns an :class:`LQRStudy` that holds every step
(model, equilibrium, linear model, controller, runs) and compares the runs
(``controllers.ClosedLoopComparison``). Inputs by model name, limits in N, durations in s; the
runs start from the system's own initial conditions.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from tethercontrol import checks
from tethercontrol.analysis.actuation import ActuatorCheck
from tethercontrol.analysis.equilibrium import Equilibrium, equilibrium
from tethercontrol.analysis.linear import LinearModel, linearize
from tethercontrol.controllers.analysis import ClosedLoopComparison
from tethercontrol.controllers.limits import Limits
from tethercontrol.controllers.linear_quadratic import LQRController, LQRDesign, SampledLQRController, lqr
from tethercontrol.dispatch import simulate
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.sim.result import SimulationError, SimulationResult
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.variants import passive_system

OPEN_LOOP = "open loop (reels locked)"
CLOSED_LOOP = "LQR"


@dataclass(frozen=True)
class LQRStudy:
    """Every step of :func:`design_lqr`.

    Attributes
    ----------
    model, equilibrium, lin
        The model, its stationkeeping equilibrium and its Eq. (31) linearisation there.
    controller
        The LQR controller (``controller.design`` is the :class:`LQRDesign`).
    runs
        The nonlinear runs by label: ``"LQR"`` and, when compared, ``"open loop (reels locked)"``;
        empty when no duration was asked for (:meth:`run` adds them). A run that failed holds what
        was computed (its ``status`` says why) when ``keep_failed`` was set.
    actuators
        The actuators (``tc.Actuator``) the LQR run integrates between its commands and the plant.
    actuator_check
        The design closed through the actuators' lags (``LQRDesign.actuator_check``); None when none
        were declared, the design is sampled or it is on the actuators' states.
    """

    model: Model
    equilibrium: Equilibrium
    lin: LinearModel
    controller: LQRController | SampledLQRController
    runs: Mapping[str, SimulationResult] = field(default_factory=dict)
    actuators: tuple[Actuator, ...] = ()
    actuator_check: ActuatorCheck | None = None

    @property
    def design(self) -> LQRDesign:
        """The LQR design: gain, weights, open- and closed-loop modes."""
        return self.controller.design

    @property
    def closed_loop(self) -> SimulationResult:
        """The LQR run (a KeyError naming the fix when no run was asked for)."""
        if CLOSED_LOOP not in self.runs:
            raise KeyError("no closed-loop run: call design_lqr(..., duration=...)")
        return self.runs[CLOSED_LOOP]

    @property
    def comparison(self) -> ClosedLoopComparison:
        """The runs side by side with the design's open- and closed-loop modes (a design on actuator
        states has no closed-loop modal table: its loop's poles are ``design.closed_loop_matrix``'s)."""
        closed = None if self.design.actuated is not None else self.design.closed_loop_modes()
        return ClosedLoopComparison(self.runs, self.design.modes, closed)

    def run(
        self, duration: float, *, compare: bool = True, keep_failed: bool = False, progress: bool = False, **simulate_options: Any
    ) -> LQRStudy:
        """This design closed in the nonlinear model for ``duration`` [s] (beside the passive system
        when ``compare``): a new study with those runs (arguments as :func:`design_lqr`)."""
        duration = checks.positive_number(duration, "duration")
        checks.boolean(compare, "compare")
        checks.boolean(keep_failed, "keep_failed")
        plants = [(OPEN_LOOP, passive_system(self.model.system), None)] if compare else []
        plants.append((CLOSED_LOOP, self.model, self.controller))
        runs = {}
        for label, plant, law in plants:
            lags = self.actuators if law is not None else ()  # the passive system commands nothing
            try:
                runs[label] = simulate(plant, duration, controller=law, progress=progress, actuators=lags, **simulate_options)
            except SimulationError as exc:
                if not keep_failed:
                    raise
                runs[label] = exc.result
        return dataclasses.replace(self, runs=runs)

    def to_dict(self) -> dict:
        """JSON-ready: the system, the inputs, the design (``LQRDesign.to_dict``), the comparison and,
        where actuators were declared, ``actuator_check`` (``ActuatorCheck.to_dict``)."""
        data = {
            "system": self.model.system.name,
            "input_names": list(self.design.lin.input_names),
            "design": self.design.to_dict(),
            "comparison": self.comparison.to_dict(),
        }
        if self.actuator_check is not None:
            data["actuator_check"] = self.actuator_check.to_dict()
        return data

    def to_dataframe(self):
        """The runs' key figures, one row per run (``ClosedLoopComparison.to_dataframe``)."""
        return self.comparison.to_dataframe()

    def plot(self, panels: Sequence[str | Sequence[str]] | None = None, title: str = ""):
        """The runs' libration histories (``ClosedLoopComparison.plot``)."""
        return self.comparison.plot(panels, title or f"{self.model.system.name}: librations, open loop vs LQR")


def design_lqr(
    system: TetheredSystem | Model,
    inputs: Sequence[str],
    limits: Limits | None = None,
    weights: Mapping[str, float] | None = None,
    *,
    sample_time: float | None = None,
    duration: float | None = None,
    compare: bool = True,
    keep_failed: bool = False,
    progress: bool = False,
    actuators: Sequence[Actuator] | None = None,
    actuator_states: bool = False,
    **simulate_options: Any,
) -> LQRStudy:
    """Design an LQR at the stationkeeping equilibrium and close it in the nonlinear model.

    Parameters
    ----------
    system
        The system or its model (a model is reused with what it has compiled).
    inputs, limits, weights, sample_time
        As ``tc.controllers.lqr``: the model inputs the LQR sets, their bounds [N], Q/R overrides and
        a sample time [s] (default continuous).
    duration
        Length of the nonlinear runs [s]; default: none (the design only).
    compare
        Also run the passive system (every reel locked; the system itself when it has no reel).
    keep_failed
        Keep a run that stops early (its status and message say why) instead of raising.
    progress
        Show the simulator's progress bars.
    actuators
        The actuators of the inputs (``tc.Actuator``: input, bandwidth [rad/s], rate and acceleration
        limits, latency, impulse bit): a continuous design is checked against their lags, second-order
        elements and Pade delays (``LQRStudy.actuator_check``), with a ``RuntimeWarning`` when a pole
        is beyond a bandwidth or the loop through them is unstable; the LQR run integrates them
        (``tc.simulate(..., actuators=)``, which holds latencies and impulse bits for a sampled design
        only and refuses them, naming ``actuators[k].latency``, under a continuous one). Default
        (None): the system's declared ``actuators``; ``()``: none.
    actuator_states
        Design on the model with the actuators' states (``tc.controllers.lqr(..., actuators=)``)
        instead of checking a design made without them: the loop through them is then the design's
        own (no ``actuator_check``; ``design.closed_loop_matrix``).
    **simulate_options
        Passed to ``tc.simulate`` for every run (``t_eval``, ``rtol``, ``atol``, ``truth="beads"`` and
        ``beads`` for the bead truth model, which takes a sampled design, ...).

    Returns
    -------
    LQRStudy
        Model, equilibrium, linear model, controller and the runs.

    Raises
    ------
    InputError
        A bad argument (named), inputs that cannot stabilise the model (``NotStabilizableError``).
    SimulationError
        A run that stops early, unless ``keep_failed``.
    """
    checks.boolean(actuator_states, "actuator_states")
    model = model_of(system)
    actuators = checked_actuators(model.system.actuators if actuators is None else actuators, model.input_names, "model")
    if actuator_states and not actuators:
        raise InputError("actuator_states", "the system declares no actuators and none were given")
    eq = equilibrium(model)
    lin = linearize(model, eq)
    on_states = actuators if actuator_states else None
    controller = lqr(lin, inputs, weights=weights, limits=limits, sample_time=sample_time, actuators=on_states)
    check = controller.design.actuator_check(actuators) if actuators and sample_time is None and not actuator_states else None
    if check is not None and (check.beyond or not check.stable):
        warnings.warn(f"{model.system.name}: {check.summary()}", RuntimeWarning, stacklevel=2)
    study = LQRStudy(model, eq, lin, controller, actuators=actuators, actuator_check=check)
    if duration is None:
        return study
    return study.run(duration, compare=compare, keep_failed=keep_failed, progress=progress, **simulate_options)
