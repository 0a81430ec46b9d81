"""The controller contract (docs/conventions.md "Inputs"): a controller names the model inputs it
sets (``controller.input_names``) and returns their absolute values [N]; every other input keeps its
nominal value (the stationkeeping equilibrium's reel tensions and zero thrust, or the ``inputs=``
given to ``tc.simulate``), and the simulator adds nothing to what a controller returns.

* :class:`ContinuousController`: CasADi expressions of (x, t), integrated inside the simulator's DAE;
  its numbers are DAE parameters, so designs of one structure share one compiled DAE.
* :class:`SampledController`: numpy, called every ``sample_time`` seconds with the state; its output
  is held (zero-order hold) until the next sample.

The checks here (a controller's inputs against a model, a sampled output's shape and finiteness)
raise ``InputError`` naming ``controller``; the families are built by ``tethercontrol.controllers``.
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.actuator_states import actuator_state_names
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.renamed import renamed, warn_renamed
from tethercontrol.sim.reading_pattern import ReadingPattern


class NamedInputs:
    """What every controller shares: ``input_names``, the model inputs it sets, in the order its law
    returns them. ``input_names`` is the old name of the attribute: it still reads and writes
    ``input_names``, and a subclass that sets ``inputs = (...)`` in its body gets ``input_names``,
    each with a ``DeprecationWarning``."""

    input_names: tuple[str, ...] = ()
    inputs = renamed("inputs", "input_names", settable=True)
    # The actuators whose states the law reads (a design on the model with actuator states): the
    # simulator then gives it x = [q; q'; forces; rates] (sim/actuation.py's order) and runs only with
    # these actuators. None: it reads [q; q'].
    actuators: tuple | None = None

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        declared = cls.__dict__.get("inputs")
        if declared is not None and not isinstance(declared, property):
            warn_renamed(cls.__name__, "inputs", "input_names")
            delattr(cls, "inputs")
            cls.input_names = tuple(declared)


class ContinuousController(NamedInputs):
    """A feedback law written as CasADi expressions of the state, integrated inside the DAE.

    ``input_names`` names the model inputs it sets (e.g. ``("tension_1", "thrust_4_x")``); ``law`` returns
    their absolute values [N] in that order; every other input keeps its nominal value. Numbers that
    change between designs (gains, set points, limits) belong in ``parameters()``: the compiled DAE
    depends only on ``structure()`` and ``input_names``, so a new gain reuses it.
    """

    sample_time: float | None = None
    state_names: tuple[str, ...] | None = None  # the states it was designed on; None: any model

    def parameters(self) -> np.ndarray:
        """The law's numbers (gains, set points, limits), passed to :meth:`law` as ``p``."""
        return np.zeros(0)

    def structure(self) -> tuple:
        """Hashable description of the law's form; equal structures share one compiled DAE."""
        return (type(self).__name__, id(self))

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        """The absolute values of ``input_names`` [N] (a column of ``len(input_names)``) at state x = [q; q']
        (then the actuators' forces and rates where ``actuators`` is set), time t [s] and parameters p
        (``parameters()``)."""
        raise NotImplementedError


class SampledController(NamedInputs):
    """A sampled-data law: ``compute(t, x)`` every ``sample_time`` s, held constant in between.

    ``compute`` returns the absolute values [N] of the model inputs named by ``input_names``, in that
    order; every other input keeps its nominal value.
    """

    sample_time: float = 1.0
    state_names: tuple[str, ...] | None = None  # the states it was designed on; None: any model

    def take_events(self) -> list[tuple[float, str]]:
        """(t [s], description) of what happened since the last call (e.g. a solver that failed and
        the fallback applied); the simulator adds them to the result's ``events``."""
        return []

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        """The absolute values [N] of ``input_names``, in that order, at time ``t`` [s] and state
        x = [q; qdot] (model order, SI; then the actuators' forces and rates where ``actuators`` is
        set); held until the next sample."""
        raise NotImplementedError


class MeasuredController(SampledController):
    """A sampled-data law that sees the plant only through its ``sensors``: every ``sample_time`` s
    the simulator hands ``update(t, y)`` the latest readings y of the sensors, in that order (each
    read ``latency`` s before t as h(x, u) + bias + noise, the noise from the run's seeded generator:
    ``tc.simulate(..., seed=)``), and holds what it returns. ``compute`` is not called. A sensor
    with a ``sample_period`` P of its own is read at j P - ``latency`` and each sample is given its
    newest reading (for P = m T a fresh one at the samples k = 0, m, 2m, ..., repeated at the others):
    which readings are fresh follows from the periods alone (``sim.reading_pattern``).

    ``state_estimate()`` may give its estimate of x = [q; qdot] (model order, SI) after the last
    update; the result then records it with the estimation error (``estimate_<state>``,
    ``estimation_error_<state>``), beside the readings (``measured_<sensor>``).
    """

    sensors: tuple = ()  # tethercontrol.analysis.sensors.Sensor, each a distinct output of the model

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        """The absolute values [N] of ``input_names``, in that order, at time ``t`` [s] from the readings
        ``y`` (one per sensor, SI); held until the next sample."""
        raise NotImplementedError

    def state_estimate(self) -> np.ndarray | None:
        """The controller's estimate of the state after the last update (None: it keeps none)."""
        return None

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        raise InputError("controller", "a MeasuredController is given readings, not the state: the simulator calls update(t, y)")


def controlled_rows(model: Model, controller: ContinuousController | SampledController | None) -> tuple[int, ...]:
    """Positions in ``model.input_names`` of the inputs a controller sets (``controller.input_names``)."""
    if controller is None:
        return ()
    names = checks.names(controller.input_names, "controller.input_names", model.input_names, what="input")
    return tuple(model.input_names.index(name) for name in names)


def check_controller(model: Model, controller, actuators: tuple = ()) -> None:
    """Refuse, before any work, a controller that is not one, that sets inputs the model does not
    have, that was designed on a model with other states, that reads the states of other actuators
    than the run's ``actuators``, or whose sample time is not positive."""
    if controller is None:
        return
    checks.instance(
        controller, "controller", (ContinuousController, SampledController),
        "a ContinuousController or a SampledController (e.g. from tethercontrol.controllers)",
    )  # fmt: skip
    controlled_rows(model, controller)
    read = controller.actuators
    if read is not None and tuple(read) != tuple(actuators):
        raise InputError(
            "actuators",
            f"the controller reads the states of the actuators it was designed on ({', '.join(a.input for a in read)}); "
            f"this run has {', '.join(a.input for a in actuators) or 'none'}: give tc.simulate actuators=controller.actuators",
        )
    expected = model.state_names if read is None else (*model.state_names, *actuator_state_names(read))
    designed = controller.state_names
    if designed is not None and tuple(designed) != expected:
        raise InputError(
            "controller",
            f"designed on a model with {len(designed)} states ({', '.join(designed[:4])}, ...), not this "
            f"{model.system.name!r} model's {2 * model.n_q}; design it on this system's linear model",
        )
    if isinstance(controller, SampledController):
        checks.positive_number(controller.sample_time, "controller.sample_time")
    if isinstance(controller, MeasuredController):
        from tethercontrol.analysis.sensors import Sensor, sensor_names

        sensors = controller.sensors
        if not sensors or any(not isinstance(s, Sensor) for s in sensors):
            raise InputError("controller.sensors", f"must be a non-empty tuple of tc.Sensor (got {sensors!r:.80})")
        checks.names([s.name for s in sensors], "controller.sensors", sensor_names(model), what="sensor")
        ReadingPattern.of(sensors, controller.sample_time, "controller.sensors")  # each period a ratio of the sample time


def check_latencies(controller: object, duration: float) -> None:
    """Refuse a measured controller's sensor whose latency is not shorter than the run [s]: it would
    only ever deliver the reading at t = 0."""
    for k, sensor in enumerate(getattr(controller, "sensors", ()) if isinstance(controller, MeasuredController) else ()):
        if sensor.latency >= duration:
            raise InputError(
                f"controller.sensors[{k}].latency",
                f"{sensor.latency:g} s is not shorter than the run ({duration:g} s): every sample would get the reading at t = 0",
            )


def with_controlled(held, rows: tuple[int, ...], values):
    """The input vector ``held`` (CasADi column) with the entries ``rows`` replaced by ``values``."""
    entries = ca.vertsplit(held)
    for k, row in enumerate(rows):
        entries[row] = values[k]
    return ca.vertcat(*entries)


def controller_events(sampled: SampledController | None) -> list[tuple[float, str]]:
    """The sampled controller's events of this run (``take_events``), with one warning that sums them up."""
    events = [] if sampled is None else list(sampled.take_events())
    if events:
        first = events[0][1]
        more = f" (and {len(events) - 1} more; see result.events)" if len(events) > 1 else ""
        warnings.warn(f"controller: {first}{more}", RuntimeWarning, stacklevel=3)
    return events


def checked_input(sampled: SampledController, t: float, x: np.ndarray, readings: np.ndarray | None = None) -> np.ndarray:
    """``sampled.compute(t, x)`` (``update(t, readings)`` for a :class:`MeasuredController`): one
    finite value per ``sampled.input_names``."""
    measured = isinstance(sampled, MeasuredController)
    method = "controller.update" if measured else "controller.compute"
    u = np.asarray(sampled.update(t, readings) if measured else sampled.compute(t, x), float).ravel()
    count = len(sampled.input_names)
    if u.shape != (count,):
        raise InputError(method, f"must return {count} inputs, one per controller.input_names, at t = {t} (got shape {u.shape})")
    if not np.all(np.isfinite(u)):
        raise InputError(method, f"returned a non-finite input at t = {t}")
    return u
