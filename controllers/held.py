"""A continuous controller's law evaluated at samples and held (a zero-order hold)::

    controller = tc.controllers.sampled(tc.controllers.rupp(system, ["tension_1"], profile=...), model, 5.0)

The result is a ``SampledController`` whose ``compute(t, x)`` is the law's CasADi expression of
(x, t) at its own parameters, compiled once into a Function: so every continuous family (a reel's
``rupp`` or ``libration_feedback``, a continuous ``lqr``, a crawler's law) runs as a flight
computer would run it, every ``sample_time`` seconds, and a filter (``with_estimator``,
``with_ekf``) can stand in front of it. The held law is the continuous one to O(T) in the loop;
docs/sensors.md, "A continuous law at samples", measures it. Units: s, SI states and inputs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.sim.contract import ContinuousController, SampledController, check_controller
from tethercontrol.system.definition import TetheredSystem


class HeldLaw(SampledController):
    """``controller``'s law at the samples (module docstring); ``continuous`` is the law it holds."""

    def __init__(self, controller: ContinuousController, model: Model, sample_time: float):
        self.continuous = controller
        self.input_names = tuple(controller.input_names)
        self.state_names = controller.state_names
        self.sample_time = sample_time
        self._parameters = np.asarray(controller.parameters(), float).ravel()
        x, t = ca.SX.sym("x", 2 * model.n_q), ca.SX.sym("t")
        p = ca.SX.sym("p", self._parameters.size)
        self._law = ca.Function("held_law", [x, t, p], [controller.law(model, x, t, p)])

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.array(self._law(x, t, self._parameters)).ravel()


def sampled(controller: ContinuousController, system: TetheredSystem | Model, sample_time: float) -> HeldLaw:
    """``controller`` evaluated every ``sample_time`` [s] and held (module docstring).

    Parameters
    ----------
    controller
        A continuous controller (``tc.controllers.rupp``, ``libration_feedback``, ``lqr`` without a
        sample time, ...), for ``system``'s model.
    system
        The system or its model (the law's expressions are of this model's state).
    sample_time
        [s], > 0.

    Raises
    ------
    InputError
        ``controller`` is not a continuous controller of this model (or reads actuator states: a
        held law cannot), or ``sample_time`` is not a finite number > 0.
    """
    checks.instance(controller, "controller", ContinuousController, "a ContinuousController (e.g. tc.controllers.rupp(...))")
    sample_time = checks.positive_number(sample_time, "sample_time")
    if controller.actuators is not None:
        raise InputError("controller", "reads its actuators' states: sample it as lqr(..., sample_time=, actuators=) instead")
    model = model_of(system)
    check_controller(model, controller)
    return HeldLaw(controller, model, sample_time)
