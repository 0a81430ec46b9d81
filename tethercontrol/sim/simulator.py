"""Nonlinear simulation of a tethered system: ``tc.simulate(system, duration, ...)``.

Method (chosen by measurement, benchmarks/simulate.py): the equations M(q,t) q'' = f are integrated
as the index-1 DAE  q' = v,  v' = a,  0 = M(q,t) a - f(q,v,u,t)  with SUNDIALS IDAS (variable-order
BDF, the Gear method of the paper) through CasADi. The residual and its exact Jacobian are compiled to
C once per model and cached (``compiled.py``). Writing the DAE instead of the ODE a = M^-1 f keeps
the Jacobian small (no symbolic inverse of M).

Physical guards, checked after every integrator call at its output times; the first time one is
crossed is located by bisection in time and reported (``events``) with what crossed it and the time:

* a tether can only pull: a negative tension at one of the 21 points along a tether (``on_slack``:
  "stop", "warn" or "raise"; status "slack");
* nothing goes underground: a body or tether point below the surface (``surface.py``) stops the run
  with status "below surface" (with no surface, ``orbit.surface`` = 0, it is not checked).

Controllers (one contract, docs/conventions.md "Inputs"): a controller names the model inputs it sets
(``controller.inputs``) and returns their absolute values; every other input keeps its nominal value
(the stationkeeping equilibrium's reel tensions and zero thrust, or the ``inputs=`` given), and the
simulator adds nothing to what a controller returns. A :class:`ContinuousController` gives its inputs
as CasADi expressions of (x, t), integrated inside the same DAE; a :class:`SampledController` is
called every ``sample_time`` seconds with the state and its output is held (zero-order hold) until
the next sample. The families are built by ``tethercontrol.controllers``.

Native solver output (CasADi warnings, IDAS messages) never reaches the console: every integrator
call runs inside ``solver_output.captured()``, and a failure becomes one line in
:class:`SimulationError`.
"""

from __future__ import annotations

import functools
import json
import numbers
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from tethercontrol import checks, solver_output
from tethercontrol.analysis.equilibrium import reference_equilibrium
from tethercontrol.analysis.linear import damping_coefficient
from tethercontrol.errors import InputError, SolverError, UnknownNameError
from tethercontrol.model.compiled import compiled
from tethercontrol.model.plant import Model, model_of
from tethercontrol.model.rigid_tension import rigid_tethers
from tethercontrol.model.surface import first_below, require_above_surface
from tethercontrol.system.definition import InitialConditions, TetheredSystem

EVENT_BISECTIONS = 40
DEFAULT_OUTPUTS = 4001


class ContinuousController:
    """A feedback law written as CasADi expressions of the state, integrated inside the DAE.

    ``inputs`` names the model inputs it sets (e.g. ``("tension_1", "thrust_4_x")``); ``law`` returns
    their absolute values [N] in that order; every other input keeps its nominal value. Numbers that
    change between designs (gains, set points, limits) belong in ``parameters()``: the compiled DAE
    depends only on ``structure()`` and ``inputs``, so a new gain reuses it.
    """

    inputs: tuple[str, ...] = ()
    sample_time: float | None = None
    state_names: tuple[str, ...] | None = None  # the states it was designed on; None: any model

    def parameters(self) -> np.ndarray:
        """The law's numbers (gains, set points, limits), passed to :meth:`law` as ``p``."""
        return np.zeros(0)

    def structure(self) -> tuple:
        """Hashable description of the law's form; equal structures share one compiled DAE."""
        return (type(self).__name__, id(self))

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        """The absolute values of ``inputs`` [N] (a column of ``len(inputs)``) at state x = [q; q'],
        time t [s] and parameters p (``parameters()``)."""
        raise NotImplementedError


class SampledController:
    """A sampled-data law: ``compute(t, x)`` every ``sample_time`` s, held constant in between.

    ``compute`` returns the absolute values [N] of the model inputs named by ``inputs``, in that
    order; every other input keeps its nominal value.
    """

    inputs: tuple[str, ...] = ()
    sample_time: float = 1.0
    state_names: tuple[str, ...] | None = None  # the states it was designed on; None: any model

    def take_events(self) -> list[tuple[float, str]]:
        """(t [s], description) of what happened since the last call (e.g. a solver that failed and
        the fallback applied); the simulator adds them to the result's ``events``."""
        return []

    def compute(self, t: float, x: np.ndarray) -> np.ndarray:
        """The absolute values [N] of ``inputs``, in that order, at time ``t`` [s] and state
        x = [q; qdot] (model order, SI); held until the next sample."""
        raise NotImplementedError


class SimulationError(SolverError):
    """The integrator could not proceed; ``result`` holds everything computed up to ``result.t[-1]``."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


class SlackTetherError(SimulationError):
    """A tether's tension went negative (``on_slack="raise"``)."""


@dataclass
class SimulationResult:
    """Time histories [SI, orbital frame], time along axis 0; ``result["theta_1"]`` is one by name.

    Attributes
    ----------
    system : TetheredSystem
        The simulated system.
    t : numpy.ndarray
        Output times [s], shape (n_t,).
    q, qdot : numpy.ndarray
        Generalised coordinates [rad, m] and their rates [rad/s, m/s], (n_t, n_q), columns ``names``.
    names : tuple of str
        Coordinate names (docs/conventions.md).
    lengths, stretch : numpy.ndarray
        Unstretched length and total stretch of every tether [m], (n_t, tethers).
    tension : numpy.ndarray
        Tension [N] at the 21 points s = 0, 0.05, ..., 1 of every tether, (n_t, tethers, 21).
    hamiltonian : numpy.ndarray or None
        The Jacobi integral [J], (n_t,); None on an elliptic orbit.
    inputs : numpy.ndarray
        Applied inputs, absolute [N], (n_t, n_u), columns ``input_names``.
    input_names : tuple of str
        Input names: ``tension_j``, then ``drive_k``, then ``thrust_i_x|y|z``.
    status : str
        "completed", "slack" (stopped at a slack tether), "below surface" (stopped where a body or
        tether point reached the surface) or "failed".
    message : str
        What stopped the run early (empty when completed).
    events : list of (float, str)
        (t [s], description) of what happened during the run (a tether going slack, a point reaching
        the surface).
    stats : dict
        Integrator ``steps``, ``residual_evaluations``, ``jacobian_evaluations``,
        ``integrator_calls`` and ``wall_time`` [s].
    signals : dict of str to numpy.ndarray
        Derived time histories by name: for every crawler k, ``crawler_k`` s [m] and ``crawler_k_dot``
        [m/s] when prescribed (else they are coordinates), ``drive_k`` [N] when prescribed (else it is
        an input), ``drive_power_k`` = drive s' [W], ``tension_below_k`` and ``tension_above_k`` [N]
        on both sides of it.
    """

    system: TetheredSystem
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    names: tuple[str, ...]
    lengths: np.ndarray
    stretch: np.ndarray
    tension: np.ndarray
    hamiltonian: np.ndarray | None
    inputs: np.ndarray
    input_names: tuple[str, ...]
    status: str = "completed"
    message: str = ""
    events: list[tuple[float, str]] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """Time history by name: coordinate (``theta_1``), velocity (``theta_1_dot``), input
        (``tension_2``, ``thrust_1_x``), ``length_j``, ``stretch_j`` or a derived signal (``signals``)."""
        if name in self.signals:
            return self.signals[name]
        if name in self.names:
            return self.q[:, self.names.index(name)]
        if name.endswith("_dot") and name[:-4] in self.names:
            return self.qdot[:, self.names.index(name[:-4])]
        if name in self.input_names:
            return self.inputs[:, self.input_names.index(name)]
        prefix, _, number = name.rpartition("_")
        if prefix in ("length", "stretch") and number.isdigit() and 1 <= int(number) <= self.system.n_tethers:
            return (self.lengths if prefix == "length" else self.stretch)[:, int(number) - 1]
        raise UnknownNameError("name", f"unknown signal {name!r}; available: {', '.join(self.signal_names())}")

    @property
    def x(self) -> np.ndarray:
        """The state x = [q, qdot] at every output time, (n_t, 2 n_q) [SI]."""
        return np.hstack([self.q, self.qdot])

    @property
    def tension_lower(self) -> np.ndarray:
        """Tension at s = 0 (body j end) of every tether [N], n_t x tethers."""
        return self.tension[:, :, 0]

    @property
    def tension_upper(self) -> np.ndarray:
        """Tension at s = 1 (body j+1 end) of every tether [N], n_t x tethers."""
        return self.tension[:, :, -1]

    @property
    def tension_min(self) -> np.ndarray:
        """Smallest tension along each tether [N], n_t x tethers."""
        return self.tension.min(axis=2)

    def deployer_tension(self) -> np.ndarray:
        """Tension at each tether's deployer end [N] (the CSV's ``tension_j``): s = 0 when the lower
        body pays out most of it (alpha >= 1/2), else s = 1."""
        ends = [0 if t.reel_alpha >= 0.5 else -1 for t in self.system.tethers]
        return np.column_stack([self.tension[:, j, end] for j, end in enumerate(ends)])

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns, name -> time history: ``t`` [s], every coordinate and its ``_dot``,
        ``length_j`` and ``stretch_j`` [m], ``tension_j`` at the deployer end [N], ``u_<input>`` [N]
        for every input that is not zero throughout, and ``hamiltonian`` [J] (NaN on an elliptic orbit)."""
        data: dict[str, np.ndarray] = {"t": self.t}
        for k, name in enumerate(self.names):
            data[name] = self.q[:, k]
        for k, name in enumerate(self.names):
            data[f"{name}_dot"] = self.qdot[:, k]
        tensions = self.deployer_tension()
        for j in range(self.system.n_tethers):
            data.setdefault(f"length_{j + 1}", self.lengths[:, j])
            data[f"stretch_{j + 1}"] = self.stretch[:, j]
            data[f"tension_{j + 1}"] = tensions[:, j]
        for k, name in enumerate(self.input_names):
            if np.any(self.inputs[:, k] != 0.0):
                data[f"u_{name}"] = self.inputs[:, k]
        data.update(self.signals)
        data["hamiltonian"] = self.hamiltonian if self.hamiltonian is not None else np.full_like(self.t, np.nan)
        return data

    def to_dataframe(self):
        """The time histories as a pandas DataFrame, one column per :meth:`columns` entry."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_dict(self) -> dict:
        """JSON-ready: ``system``, ``status``, ``message``, ``events`` [{t [s], description}], ``stats``
        and ``columns`` (name -> list, as :meth:`columns`; ``hamiltonian`` is None on an elliptic orbit)."""
        columns = {name: values.tolist() for name, values in self.columns().items()}
        if self.hamiltonian is None:
            columns["hamiltonian"] = None
        return {
            "system": self.system.name,
            "status": self.status,
            "message": self.message,
            "events": [{"t": float(t), "description": text} for t, text in self.events],
            "stats": {key: float(value) for key, value in self.stats.items()},
            "columns": columns,
        }

    def plot(self, panels=None, title: str = ""):
        """A matplotlib Figure of time histories: one panel per entry of ``panels`` (a signal name as
        for ``result[name]``, or a list of names drawn together); default: in-plane and out-of-plane
        librations [deg] and stretches [m] of every tether, then the reel tensions and the thrusts
        that vary [N]."""
        from tethercontrol.analysis.plotting import time_histories

        chosen = self._default_panels() if panels is None else self._checked_panels(panels)
        return time_histories({self.system.name: self}, chosen, title or self.system.name)

    def signal_names(self) -> list[str]:
        """Every name ``result[name]`` answers: coordinates and their ``_dot``, inputs, ``length_j``,
        ``stretch_j`` and the derived signals."""
        tethers = range(1, self.system.n_tethers + 1)
        velocities = [f"{name}_dot" for name in self.names]
        return [
            *self.names,
            *velocities,
            *self.input_names,
            *(f"{k}_{j}" for k in ("length", "stretch") for j in tethers),
            *self.signals,
        ]

    def _checked_panels(self, panels) -> list[list[str]]:
        """``panels`` as lists of names, each a signal of this result (else an InputError naming
        ``panels`` and listing the signals)."""
        if isinstance(panels, str):
            panels = [panels]
        if not isinstance(panels, Iterable) or any(not isinstance(p, (str, Iterable)) for p in panels):
            raise InputError("panels", f"must be signal names or lists of them (got {panels!r})")
        groups = [[panel] if isinstance(panel, str) else list(panel) for panel in panels]
        if not groups or not all(groups):
            raise InputError("panels", f"must name at least one signal per panel (got {panels!r})")
        known = self.signal_names()
        unknown = [name for group in groups for name in group if name not in known]
        if unknown:
            raise UnknownNameError("panels", f"unknown signals {unknown}; available: {', '.join(known)}")
        return groups

    def _default_panels(self) -> list[list[str]]:
        tethers = range(1, self.system.n_tethers + 1)
        panels = [[f"{kind}_{j}" for j in tethers] for kind in ("theta", "phi", "stretch")]
        varying = [name for k, name in enumerate(self.input_names) if np.ptp(self.inputs[:, k]) > 0.0]
        for kind in ("tension", "thrust"):
            panels.append([name for name in varying if name.startswith(kind)])
        return [panel for panel in panels if panel]

    def to_csv(self, path: str | Path) -> None:
        """Write :meth:`columns` to the CSV file ``path``, with a header line of the names."""
        data = self.columns()
        header = ",".join(data)
        np.savetxt(path, np.column_stack(list(data.values())), delimiter=",", header=header, comments="", fmt="%.12g")

    def save(self, path: str | Path) -> Path:
        """Write the result in the format its suffix names (:data:`RESULT_FORMATS`): ``.csv``
        (:meth:`to_csv`), ``.parquet`` (:meth:`to_dataframe`, one column per name) or ``.json``
        (:meth:`to_dict`); another suffix is an InputError naming ``path``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in RESULT_FORMATS:
            raise InputError("path", f"{path}: the file name must end in one of {', '.join(RESULT_FORMATS)}")
        if suffix == ".csv":
            self.to_csv(path)
        elif suffix == ".parquet":
            self.to_dataframe().to_parquet(path, index=False)
        else:
            path.write_text(json.dumps(self.to_dict(), allow_nan=True))
        return path


RESULT_FORMATS = (".csv", ".parquet", ".json")


@dataclass(frozen=True)
class _Setup:
    x0: np.ndarray
    inputs: np.ndarray
    damping: float


def _setup(model: Model, initial, inputs, damped: bool | None) -> _Setup:
    system = model.system
    reference, eq = reference_equilibrium(model)
    if not system.orbit.is_circular:  # the equilibrium checked its circular orbit; this one dips to perigee
        require_above_surface(reference, eq.vector, system.orbit, "at the stationkeeping equilibrium at perigee")
    x0 = _initial_state(model, system.initial if initial is None else initial, eq.vector)
    n = model.n_q
    InitialConditions(dict(zip(model.names, x0[:n], strict=True)), dict(zip(model.names, x0[n:], strict=True))).validate()
    u = eq.inputs.copy() if inputs is None else _input_vector(model, inputs, eq.inputs)
    use_damping = system.structural_damping_ratio > 0.0 if damped is None else damped
    c = damping_coefficient(reference, eq, system.structural_damping_ratio or None) if use_damping else 0.0
    return _Setup(x0, u, c)


INITIAL_FORMS = (
    "None, a mapping of coordinate names to values (e.g. {'theta_1': 0.05, 'theta_1_dot': 1e-4}), "
    "an InitialConditions, or a full state x = [q; qdot]"
)


def _initial_state(model: Model, initial, q_equilibrium: np.ndarray) -> np.ndarray:
    """x0 = [q; qdot] [SI] from ``initial`` (see ``simulate``): a full state as given, or the
    equilibrium at rest with the named coordinates and rates replaced."""
    if isinstance(initial, (np.ndarray, list, tuple)):
        try:
            x0 = np.asarray(initial, float)
        except (TypeError, ValueError):
            raise InputError("initial", f"a full state x = [q; qdot] must be numbers (got {initial!r:.80})") from None
        if x0.shape != (2 * model.n_q,):
            raise InputError(
                "initial",
                f"a full state x = [q; qdot] has {2 * model.n_q} values (got shape {x0.shape}); or give {INITIAL_FORMS}",
            )
        return x0
    if isinstance(initial, InitialConditions):
        values = {**initial.q, **{f"{name.removesuffix('_dot')}_dot": v for name, v in initial.qdot.items()}}
    elif isinstance(initial, Mapping):
        values = dict(initial)
    else:
        raise InputError("initial", f"must be {INITIAL_FORMS} (got {type(initial).__name__}: {initial!r:.80})")
    known = (*model.names, *model.coordinates.velocity_names)
    unknown = [name for name in values if name not in known]
    if unknown:
        raise InputError("initial", f"unknown coordinates {unknown}; available: {', '.join(known)}")
    x0 = np.concatenate([q_equilibrium, np.zeros(model.n_q)])
    for name, value in values.items():
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise InputError(f"initial[{name!r}]", f"must be a number [SI] (got {value!r})")
        x0[known.index(name)] = float(value)
    return x0


def _input_vector(model: Model, inputs, nominal: np.ndarray) -> np.ndarray:
    """The held input: a full vector as given, or the nominal one with the named entries replaced."""
    if isinstance(inputs, Mapping):
        checks.names(list(inputs), "inputs", model.input_names, what="input")
        u = nominal.copy()
        for name, value in inputs.items():
            u[model.input_names.index(name)] = checks.finite_number(value, f"inputs[{name!r}]")
        return u
    if isinstance(inputs, str):
        raise InputError("inputs", f"must be a mapping of input names to values [N] or {model.n_u} values (got {inputs!r})")
    u = np.asarray(inputs, float)
    if u.shape != (model.n_u,):
        raise InputError("inputs", f"expected {model.n_u} values, one per model.input_names (got shape {u.shape})")
    if not np.all(np.isfinite(u)):
        raise InputError("inputs", "must be finite [N]")
    return u


def controlled_rows(model: Model, controller: ContinuousController | SampledController | None) -> tuple[int, ...]:
    """Positions in ``model.input_names`` of the inputs a controller sets (``controller.inputs``)."""
    if controller is None:
        return ()
    names = checks.names(controller.inputs, "controller.inputs", model.input_names, what="input")
    return tuple(model.input_names.index(name) for name in names)


def check_controller(model: Model, controller) -> None:
    """Refuse, before any work, a controller that is not one, that sets inputs the model does not
    have, that was designed on a model with other states, or whose sample time is not positive."""
    if controller is None:
        return
    checks.instance(
        controller, "controller", (ContinuousController, SampledController),
        "a ContinuousController or a SampledController (e.g. from tethercontrol.controllers)",
    )  # fmt: skip
    controlled_rows(model, controller)
    designed = controller.state_names
    if designed is not None and tuple(designed) != model.state_names:
        raise InputError(
            "controller",
            f"designed on a model with {len(designed)} states ({', '.join(designed[:4])}, ...), not this "
            f"{model.system.name!r} model's {2 * model.n_q}; design it on this system's linear model",
        )
    if isinstance(controller, SampledController):
        checks.positive_number(controller.sample_time, "controller.sample_time")


def _with_controlled(held, rows: tuple[int, ...], values):
    """The input vector ``held`` (CasADi column) with the entries ``rows`` replaced by ``values``."""
    entries = ca.vertsplit(held)
    for k, row in enumerate(rows):
        entries[row] = values[k]
    return ca.vertcat(*entries)


@dataclass(frozen=True)
class _Dae:
    compiled: ca.Function  # (t, x, z, p, u) -> (ode, alg, quad, zero); p = [c; model parameters; controller parameters]
    applied: ca.Function  # (x, t, p_c, u) -> the input the plant sees: u with the controller's inputs set
    parameters: np.ndarray  # the controller's parameter values


def _dae_function(model: Model, controller: ContinuousController | None) -> _Dae:
    """The DAE x = [q; v], z = a: q' = v, v' = a, 0 = R(q, v, a, u', t, c, p) with the model's residual
    R = M a - f, where u' is the held input u with the controller's inputs set to law(x, t, p_c); DAE
    parameters [c; p; p_c]. Built and compiled once per model structure and controller structure
    (``compiled.py``), shared by every model of that structure."""
    values = np.zeros(0) if controller is None else np.asarray(controller.parameters(), float).ravel()
    rows = controlled_rows(model, controller)
    key = None if controller is None else controller.structure()
    functions = model.functions
    n = model.n_q

    def applied_function() -> ca.Function:
        x, t, p_c, u = ca.SX.sym("x", 2 * n), ca.SX.sym("t"), ca.SX.sym("p_c", values.size), ca.SX.sym("u", model.n_u)
        law = ca.SX(0, 1) if controller is None else controller.law(model, x, t, p_c)
        if law.shape != (len(rows), 1):
            raise ValueError(f"controller.law: must return {len(rows)} inputs, one per controller.inputs (got shape {law.shape})")
        return ca.Function("applied", [x, t, p_c, u], [_with_controlled(u, rows, law)], ["x", "t", "p_c", "u"], ["u_applied"])

    def dae_function(applied: ca.Function) -> ca.Function:
        x, a, u = ca.SX.sym("x", 2 * n), ca.SX.sym("a", n), ca.SX.sym("u", model.n_u)
        t, c, p, p_c = ca.SX.sym("t"), ca.SX.sym("c"), ca.SX.sym("p", model.p.size), ca.SX.sym("p_c", values.size)
        residual = functions.expanded("residual")(x[:n], x[n:], a, applied(x, t, p_c, u), t, c, p)
        if model.specialise:  # the numbers as constants, folded into the code
            residual = ca.substitute(residual, p, ca.DM(model.p))
        # Common subexpressions of the inlined tether templates shared: half the instructions.
        residual = ca.cse(residual)
        empty = ca.SX(0, 1)
        return ca.Function(
            "tc_dae", [t, x, a, ca.vertcat(c, p, p_c), u], [ca.vertcat(x[n:], a), residual, empty, empty],
            ["t", "x", "z", "p", "u"], ["ode", "alg", "quad", "zero"],
        )  # fmt: skip

    values_key = tuple(model.p) if model.specialise else None

    def build() -> tuple[ca.Function, ca.Function]:
        applied = applied_function()
        dae = compiled("tc_dae", (model.structure, key, rows, values_key), lambda: dae_function(applied))
        return dae, applied

    dae, applied = functions.cached(("dae", key, rows, values_key), build)
    return _Dae(dae, applied, values)


def _output_times(duration: float, t_eval) -> np.ndarray:
    if t_eval is None:
        return np.linspace(0.0, duration, DEFAULT_OUTPUTS)
    times = checks.times(t_eval, "t_eval", 0.0, duration)
    return times if times[0] == 0.0 else np.concatenate([[0.0], times])


class _Integrator:
    """Integrates the DAE between given times from a consistent (x, z)."""

    def __init__(self, model: Model, dae: _Dae, setup: _Setup, rtol: float, atol: float, max_steps: int):
        self.model, self.dae, self.setup = model, dae, setup
        self.parameters = np.concatenate([[setup.damping], model.p, dae.parameters])
        self.options = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "calc_ic": False}
        # The accelerations (algebraic) follow from q and q'. With a driven crawler they are left out of
        # IDAS's error test: kept in, restarts of a climb crawled (16,700 steps and 27,000 Jacobians
        # instead of 2,100 and 120 over 2,500 s, benchmarks/crawler.py); for every other system they
        # stay in, as the closed-loop baselines were computed.
        if model.structure.driven_crawlers:
            self.options["suppress_algebraic"] = True
        self.stats = {"steps": 0, "residual_evaluations": 0, "jacobian_evaluations": 0, "integrator_calls": 0}

    def applied(self, x: np.ndarray, t: float, u: np.ndarray) -> np.ndarray:
        return np.array(self.dae.applied(x, t, self.dae.parameters, u)).ravel()

    def consistent_z(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        n = self.model.n_q
        return self.model.acceleration(x[:n], x[n:], self.applied(x, t, u), t, self.setup.damping)

    def run(self, t0: float, times: np.ndarray, x: np.ndarray, z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Consistent initial derivatives [v; a]: IDAS would otherwise start from zero and can exhaust its
        # error-test failures at t0 when the accelerations are large.
        options = dict(self.options, init_xdot=np.concatenate([x[self.model.n_q :], z]).tolist())
        integrator = ca.integrator("tc_sim", "idas", self.dae.compiled, t0, list(times), options)
        with solver_output.captured():
            out = integrator(x0=x, z0=z, p=self.parameters, u=np.tile(u[:, None], (1, len(times))))
        stats = integrator.stats()
        self.stats["steps"] += int(stats.get("nsteps", 0))
        self.stats["residual_evaluations"] += int(stats.get("nfevals", 0))
        self.stats["jacobian_evaluations"] += int(stats.get("nlinsetups", 0))  # IDAS linear-solver setups
        self.stats["integrator_calls"] += 1
        return np.array(out["xf"]).T, np.array(out["zf"]).T


def simulate(
    system: TetheredSystem | Model,
    duration: float,
    initial=None,
    controller: ContinuousController | SampledController | None = None,
    t_eval=None,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    progress: bool = True,
    *,
    inputs=None,
    damped: bool | None = None,
    on_slack: str = "stop",
    chunk: int = 400,
    max_steps: int = 500000,
) -> SimulationResult:
    """Integrate the full nonlinear model for ``duration`` seconds from t = 0 (module docstring).

    Parameters
    ----------
    system
        The system, or its model (a model is reused with everything it has compiled and cached).
    duration
        Simulated time [s], finite and positive.
    initial
        None (the system's ``[initial]`` conditions over the stationkeeping equilibrium), a mapping
        of coordinate names to absolute values [rad, m; ``*_dot``: rad/s, m/s] (missing coordinates
        start at equilibrium), an InitialConditions, or a full state x = [q; qdot] in model order.
    controller
        A ContinuousController (integrated inside the DAE) or a SampledController (zero-order hold),
        e.g. from ``tethercontrol.controllers``; it sets the inputs it names (``controller.inputs``).
        One designed on a model with other states (``controller.state_names``) is refused. What a
        sampled controller reports (``take_events``, e.g. an MPC's LQR fallback) joins ``events``.
    t_eval
        Output times [s]: finite, strictly increasing, in [0, ``duration``] (t = 0 is added when
        missing); default: 4001 equally spaced.
    rtol, atol
        IDAS relative and absolute tolerances, finite and > 0.
    progress
        Show a progress bar (tqdm).
    inputs
        Constant open-loop inputs, absolute [N]: a full array in ``model.input_names`` order, or a
        mapping by input name whose missing inputs keep their nominal value; default: the
        equilibrium's nominal reel tensions and zero thrust. A controller overrides the inputs it names.
    damped
        Structural damping on or off (True or False); None: on when the system has a damping ratio.
    on_slack
        When a tether's tension goes negative: "stop" (return the result up to then, status
        "slack"), "warn" (continue) or "raise" (SlackTetherError).
    chunk
        Output times per integrator call (the slack check runs after each call), an integer >= 1.
    max_steps
        Integrator steps allowed per call, an integer >= 1.

    Returns
    -------
    SimulationResult
        The time histories at the output times [SI, orbital frame].

    Raises
    ------
    InputError
        An argument is not what is documented here, checked before any work: it names the argument
        (``duration``, ``t_eval``, ``initial``, ``controller``, ...).
    SimulationError
        The integrator failed; ``error.result`` holds what was computed up to then.
    SystemDefinitionError
        The system's stationkeeping equilibrium has a point below the surface (with the centre of mass
        at perigee on an elliptic orbit).
    """
    duration, rtol, atol = (checks.positive_number(v, k) for v, k in ((duration, "duration"), (rtol, "rtol"), (atol, "atol")))
    checks.boolean(progress, "progress")
    damped = checks.boolean(damped, "damped", allow_none=True)
    checks.one_of(on_slack, "on_slack", ("stop", "warn", "raise"))
    chunk, max_steps = checks.integer(chunk, "chunk", 1), checks.integer(max_steps, "max_steps", 1)
    outputs = _output_times(duration, t_eval)
    model = model_of(system)
    system = model.system
    check_controller(model, controller)
    setup = _setup(model, initial, inputs, damped)
    continuous = controller if isinstance(controller, ContinuousController) else None
    sampled = controller if isinstance(controller, SampledController) else None
    if sampled is not None:
        sampled.take_events()  # what an earlier run left
    dae = _dae_function(model, continuous)
    sampled_rows = list(controlled_rows(model, sampled))
    integ = _Integrator(model, dae, setup, rtol, atol, max_steps)
    breaks = [b for t in system.tethers if t.profile is not None for b in t.profile.breakpoints(t.length)]
    boundaries = _segment_boundaries(outputs, duration, sampled, chunk, breaks)

    start = time.perf_counter()
    x = setup.x0.copy()
    u_held = setup.inputs.copy()
    if sampled is not None:
        u_held[sampled_rows] = _checked_input(sampled, 0.0, x)
    z = integ.consistent_z(0.0, x, u_held)
    record = _Recorder(model, integ)
    record.add([0.0], x[None, :], z[None, :], u_held)
    guards = _guards(record, on_slack)

    def partial(status: str, message: str) -> SimulationResult:
        return record.result(system, status, message, integ.stats, start)

    status, message = "completed", ""
    from tqdm.auto import tqdm  # loaded on first use (0.1 s)

    bar = tqdm(total=duration, unit="s", desc=system.name, delay=2.0, disable=not progress, leave=False)
    try:
        for t_a, t_b in zip(boundaries[:-1], boundaries[1:], strict=False):
            if sampled is not None:
                u_held = setup.inputs.copy()
                u_held[sampled_rows] = _checked_input(sampled, t_a, x)
            # Restart consistently: the held input or a length law's acceleration may jump here.
            z = integ.consistent_z(t_a, x, u_held)
            times = np.concatenate([outputs[(outputs > t_a) & (outputs < t_b)], [t_b]])
            try:
                xs, zs = integ.run(t_a, times, x, z, u_held)
            except RuntimeError as exc:
                status, message = (
                    "failed",
                    f"integrator failed between t = {t_a:.6g} s and {t_b:.6g} s: {str(exc).splitlines()[-1]}",
                )
                break
            stop = _record_chunk(guards, integ, record, (t_a, x, z), (times, xs, zs), u_held, partial)
            if stop is not None:
                status, message = stop
                break
            x, z = xs[-1], zs[-1]
            bar.update(t_b - t_a)
    finally:
        bar.close()
    record.events = sorted([*record.events, *_controller_events(sampled)])
    result = record.result(system, status, message, integ.stats, start, outputs)
    if status == "failed":
        raise SimulationError(f"{system.name}: {message}; the partial result reaches t = {result.t[-1]:.6g} s", result)
    return result


def _controller_events(sampled: SampledController | None) -> list[tuple[float, str]]:
    """The sampled controller's events of this run (``take_events``), with one warning that sums them up."""
    events = [] if sampled is None else list(sampled.take_events())
    if events:
        first = events[0][1]
        more = f" (and {len(events) - 1} more; see result.events)" if len(events) > 1 else ""
        warnings.warn(f"controller: {first}{more}", RuntimeWarning, stacklevel=3)
    return events


def _checked_input(sampled: SampledController, t: float, x: np.ndarray) -> np.ndarray:
    """``sampled.compute(t, x)``: one finite value per ``sampled.inputs``."""
    u = np.asarray(sampled.compute(t, x), float).ravel()
    count = len(sampled.inputs)
    if u.shape != (count,):
        raise InputError(
            "controller.compute", f"must return {count} inputs, one per controller.inputs, at t = {t} (got shape {u.shape})"
        )
    if not np.all(np.isfinite(u)):
        raise InputError("controller.compute", f"returned a non-finite input at t = {t}")
    return u


def _segment_boundaries(
    outputs: np.ndarray, duration: float, sampled: SampledController | None, chunk: int, breaks=()
) -> np.ndarray:
    """Integrator restart times: output chunks (or samples), and the breakpoints of length laws,
    where a rate or acceleration jumps and BDF must not step across."""
    inner = [b for b in breaks if 0.0 < b < duration]
    return np.unique(np.concatenate([_base_boundaries(outputs, duration, sampled, chunk), inner]))


def _base_boundaries(outputs: np.ndarray, duration: float, sampled: SampledController | None, chunk: int) -> np.ndarray:
    if sampled is not None:
        steps = np.arange(0.0, duration, sampled.sample_time)
        return np.unique(np.concatenate([steps, [duration]]))
    return np.unique(np.concatenate([outputs[::chunk], [duration]]))


@dataclass(frozen=True)
class _Guard:
    """A physical limit checked at the output times (module docstring). ``first(times, states,
    accelerations, u)`` gives (sample, what) of the first sample past it, or None; ``event(what, t)``
    describes the crossing; ``policy`` is "stop", "warn" or "raise" (raising ``error``); a run it
    stops has ``status``."""

    status: str
    first: Callable
    event: Callable[[object, float], str]
    policy: str
    error: type[SimulationError] = SimulationError


def _guards(record: _Recorder, on_slack: str) -> tuple[_Guard, ...]:
    """The guards of a run, in the order that breaks a tie: a slack tether, then (where the orbit has
    a surface) a point below it."""
    slack = _Guard(
        "slack",
        record.first_slack,
        lambda j, t: f"tether {j} went slack (negative tension) at t = {t:.6g} s",
        on_slack,
        SlackTetherError,
    )
    if record.model.system.orbit.surface <= 0.0:
        return (slack,)
    below = _Guard(
        "below surface", record.first_below_surface, lambda point, t: f"{point} reached the surface at t = {t:.6g} s", "stop"
    )
    return slack, below


def _first_crossing(guards, times, states, accelerations, u) -> tuple[int, _Guard, object] | None:
    """(sample, guard, what) of the earliest sample past any guard (ties: the first guard), or None."""
    hits = [(hit[0], k, guard, hit[1]) for k, guard in enumerate(guards) if (hit := guard.first(times, states, accelerations, u))]
    if not hits:
        return None
    sample, _, guard, what = min(hits, key=lambda h: h[:2])
    return sample, guard, what


def _record_chunk(guards, integ: _Integrator, record: _Recorder, before, chunk, u, partial) -> tuple[str, str] | None:
    """Record one integrator call's samples ``chunk`` = (times, states, accelerations), started from
    ``before`` = (t, x, z), up to the first time a guard is crossed (bisected), and report that crossing
    by its guard's policy. Returns (status, message) when the run stops there, else None (after a
    "warn", the rest of the chunk is checked against the other guards)."""
    times, xs, zs = chunk
    while (hit := _first_crossing(guards, times, xs, zs, u)) is not None:
        k = hit[0]
        t_lo, x_lo, z_lo = before if k == 0 else (times[k - 1], xs[k - 1], zs[k - 1])
        t_s, x_s, z_s = _bisect(integ, functools.partial(_is_crossed, guards, u=u), t_lo, times[k], x_lo, z_lo, u)
        _, guard, what = _first_crossing(guards, np.array([t_s]), x_s[None, :], z_s[None, :], u) or hit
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


def _is_crossed(guards, times, states, accelerations, u) -> bool:
    """Whether any guard is crossed at any of the samples."""
    return _first_crossing(guards, times, states, accelerations, u) is not None


def _bisect(integ: _Integrator, crossed: Callable, t_lo, t_hi, x_lo, z_lo, u):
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


class _Recorder:
    """Accumulates samples and derives the tether quantities of the result."""

    def __init__(self, model: Model, integ: _Integrator):
        self.model, self.integ = model, integ
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.accelerations: list[np.ndarray] = []
        self.held: list[np.ndarray] = []
        self.events: list[tuple[float, str]] = []
        self.rigid = bool(rigid_tethers(model.structure))

    def add(self, times, states, accelerations, u) -> None:
        for t, x, a in zip(times, states, accelerations, strict=True):
            self.times.append(float(t))
            self.states.append(np.asarray(x, float))
            self.accelerations.append(np.asarray(a, float))
            self.held.append(np.asarray(u, float))

    def applied(self, t: np.ndarray, x: np.ndarray, held: np.ndarray) -> np.ndarray:
        """The inputs the plant saw (held inputs with the controller's set), samples x inputs."""
        dae, count = self.integ.dae, len(t)
        parameters = np.tile(dae.parameters[:, None], (1, count))
        return np.array(dae.applied.map(count)(x.T, np.asarray(t)[None, :], parameters, held.T)).T

    def tensions(self, t: np.ndarray, x: np.ndarray, a: np.ndarray, held: np.ndarray) -> np.ndarray:
        """Tension along every tether [N], samples x tethers x points: the strain tension, and for a
        rigid tether the constraint force (which needs the accelerations and the applied inputs)."""
        model, count = self.model, len(t)
        n = model.n_q
        times = np.asarray(t)[None, :]
        if self.rigid:
            damping = np.full((1, count), self.integ.setup.damping)
            u = self.applied(t, x, held)
            values = model.tether_tension.map(count)(x[:, :n].T, x[:, n:].T, a.T, u.T, times, damping)
        else:
            values = model.tension.map(count)(x[:, :n].T, times)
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
        return first_below(self.model, np.asarray(times), np.asarray(states)[:, : self.model.n_q])

    def result(self, system, status, message, stats, start, outputs=None) -> SimulationResult:
        model = self.model
        n = model.n_q
        t = np.array(self.times)
        x, a, held = np.array(self.states), np.array(self.accelerations), np.array(self.held)
        if outputs is not None and status == "completed":
            keep = np.isin(t, outputs)
            t, x, a, held = t[keep], x[keep], a[keep], held[keep]
        count = len(t)
        q, qdot = x[:, :n], x[:, n:]
        lengths = np.array(model.lengths.map(count)(q.T, t)).T
        stretch = np.array(model.stretches.map(count)(q.T)).T
        tension = self.tensions(t, x, a, held)
        applied = self.applied(t, x, held)
        signals = self._crawler_signals(t, x, a, applied, tension)
        hamiltonian = None
        if system.orbit.is_circular:
            hamiltonian = np.array(model.hamiltonian.map(count)(q.T, qdot.T, t)).ravel()
        stats = dict(stats, wall_time=time.perf_counter() - start)
        return SimulationResult(
            system,
            t,
            q,
            qdot,
            model.names,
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
        )

    def _crawler_signals(self, t, x, a, applied, tension) -> dict[str, np.ndarray]:
        """s, s', drive force, its power and the tensions on both sides of every crawler."""
        model, system = self.model, self.model.system
        if not system.crawlers:
            return {}
        n, count = model.n_q, len(t)
        damping = np.full((1, count), self.integ.setup.damping)
        drives = np.array(model.crawler_drive.map(count)(x[:, :n].T, x[:, n:].T, a.T, applied.T, np.asarray(t)[None, :], damping))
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
