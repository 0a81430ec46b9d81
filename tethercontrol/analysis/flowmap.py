"""The flow map of the nonlinear model over (part of) an orbit, and its exact sensitivities.

Variables: the mean anomaly tau = n t [rad] (n the mean motion, t = 0 at tau = 0) and the scaled state
y = [q; q'/n], where q' = dq/dt: one orbit is tau in [0, 2 pi], and angles and their rates are both
O(1). :meth:`FlowMap.to_scaled` and :meth:`FlowMap.to_si` convert states; a sensitivity matrix S in
y becomes ``D S D^-1`` in x = [q; q'] with D = diag(1, n).

Sensitivities: the variational equations dS/dtau = A(tau, y) S are integrated beside y (CVODES, Adams-Moulton with
functional iteration); the columns of S are the directions asked for, plus optional input directions with
dS_u/dtau = A S_u + dy'/du, and A comes from the exact structured Jacobians of the model's residual
(``residual_jacobians``). The flow's functions take the parameter vector p, the mean motion and the damping
coefficient as inputs, so they are built once per structure (``model.functions.cached``) and serve every
eccentricity of a continuation (an elliptic and a circular orbit are two structures); Jacobians of more than
``COMPILE_ABOVE`` instructions are compiled to C (``compiled.py``, cached on disk by structure), smaller ones run
interpreted. Derivation, integrator and measurements: docs/decisions.md, "Flow map: variational equations of our
own under Adams-Moulton, compiled above a size".
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from tethercontrol.model.compiled import compiled
from tethercontrol.model.plant import Model

COMPILE_ABOVE = 20_000  # SX instructions of the flow Jacobians
MAX_STEPS = 5_000_000
# Sensitivities are integrated 10x tighter than states: the multipliers of TECS' 720 Omega transverse
# modes then stay within 6e-11 of the unit circle (9e-10 at 1e-14, 1e-7 at 1e-12), well inside the
# 1e-9 of the stability verdict (benchmarks/floquet.py).
SENSITIVITY_TIGHTENING = 0.1
SOLVER = "ldl"  # M is symmetric positive definite; 10 % faster than "qr" on a flexible dumbbell


class FlowMap:
    """The flow of ``model`` with constant ``inputs`` (length ``model.n_u``, SI) and Rayleigh
    coefficient ``damping`` [s] (Eq. 21), integrated to relative and absolute tolerance ``tolerance``
    in the scaled variables (module docstring), with sensitivities to a tenth of it."""

    def __init__(self, model: Model, inputs: np.ndarray, damping: float, tolerance: float = 1e-14):
        self.model = model
        self.inputs = np.asarray(inputs, float)
        self.damping = float(damping)
        self.tolerance = float(tolerance)
        self.rate = model.system.orbit.mean_motion
        self.period = 2.0 * math.pi / self.rate
        self.n_q = model.n_q
        self.scale = np.concatenate([np.ones(self.n_q), np.full(self.n_q, self.rate)])
        self._integrators: dict[tuple, ca.Function] = {}
        self.last_steps = 0  # integrator steps of the latest integration

    def to_scaled(self, x: np.ndarray) -> np.ndarray:
        """[q; q'] (SI) -> y = [q; q'/n]."""
        return np.asarray(x, float) / self.scale

    def to_si(self, y: np.ndarray) -> np.ndarray:
        return np.asarray(y, float) * self.scale

    def sensitivity_to_si(self, s: np.ndarray) -> np.ndarray:
        """d y_end / d y_start -> d x_end / d x_start."""
        return self.scale[:, None] * s / self.scale[None, :]

    # ------------------------------------------------------------------ integration
    def states(self, y0: np.ndarray, taus: np.ndarray) -> np.ndarray:
        """y at the increasing mean anomalies ``taus`` (> 0) from y0 at tau = 0, one row each."""
        taus = np.asarray(taus, float)
        integrator = self._integrator(0, tuple(taus.tolist()))
        out = integrator(x0=np.asarray(y0, float), p=np.concatenate([[0.0], self.inputs]))
        self.last_steps = int(integrator.stats()["nsteps"])
        return np.array(out["xf"]).T

    def end(self, y0: np.ndarray) -> np.ndarray:
        """y after one orbit (tau = 2 pi)."""
        return self.states(y0, np.array([2.0 * math.pi]))[-1]

    def sensitivities(
        self,
        y0: np.ndarray,
        directions: np.ndarray | None = None,
        inputs: tuple[int, ...] = (),
        start: float = 0.0,
        span: float = 2.0 * math.pi,
        held: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From y0 at mean anomaly ``start`` over ``span`` [rad]: (y_end, d y_end/d y0 along the
        ``directions`` (columns; default all), d y_end/d u for the input indices ``inputs`` held
        constant over the span [per N]); the inputs are ``held`` (all ``model.n_u``, SI; default the
        flow's own ``inputs``), so one integrator serves every held input."""
        size = 2 * self.n_q
        directions = np.eye(size) if directions is None else np.asarray(directions, float).reshape(size, -1)
        columns = directions.shape[1]
        integrator = self._integrator(columns, (float(span),), tuple(inputs))
        start_state = np.concatenate([y0, directions.ravel(order="F"), np.zeros(size * len(inputs))])
        u = self.inputs if held is None else np.asarray(held, float).ravel()
        end = np.array(integrator(x0=start_state, p=np.concatenate([[float(start)], u]))["xf"]).ravel()
        self.last_steps = int(integrator.stats()["nsteps"])
        state = end[:size]
        sens = end[size : size * (1 + columns)].reshape(size, columns, order="F")
        input_sens = end[size * (1 + columns) :].reshape(size, len(inputs), order="F")
        return state, sens, input_sens

    # ------------------------------------------------------------------ construction
    def _right_hand_side(self, y: ca.MX, tau: ca.MX, u: ca.MX, sens: ca.MX, inputs: tuple[int, ...]) -> ca.MX:
        count = self.n_q
        q, w = y[:count], y[count:]
        p = ca.DM(self.model.p)
        forces, jacobians = _flow_functions(self.model)
        mass, force = forces(q, w, tau, u, self.rate, self.damping, p)
        acceleration = ca.solve(mass, force, SOLVER)
        if sens.shape[1] == 0:
            return ca.vertcat(w, acceleration)
        d_q, d_w, d_u = jacobians(q, w, acceleration, tau, u, self.rate, self.damping, p)
        coupling = ca.mtimes(d_q, sens[:count, :]) + ca.mtimes(d_w, sens[count:, :])
        if inputs:
            columns = sens.shape[1] - len(inputs)
            coupling = coupling + ca.horzcat(ca.MX.zeros(count, columns), d_u[:, list(inputs)])
        sens_rate = ca.vertcat(sens[count:, :], -ca.solve(mass, coupling, SOLVER))
        return ca.vertcat(w, acceleration, ca.vec(sens_rate))

    def _integrator(self, columns: int, taus: tuple[float, ...], inputs: tuple[int, ...] = ()) -> ca.Function:
        """CVODES over the mean anomalies ``taus`` from p = [start; u] (the start and the held inputs)
        for y and ``columns`` state directions plus the directions of the input indices ``inputs``;
        built once per key."""
        key = (columns, taus, inputs)
        if key not in self._integrators:
            self._integrators[key] = self._new_integrator(columns, taus, inputs)
        return self._integrators[key]

    def _new_integrator(self, columns: int, taus: tuple[float, ...], inputs: tuple[int, ...]) -> ca.Function:
        size = 2 * self.n_q
        y = ca.MX.sym("y", size)
        sens = ca.MX.sym("S", size, columns + len(inputs))
        start, u = ca.MX.sym("start"), ca.MX.sym("u", self.model.n_u)
        s = ca.MX.sym("s")
        rhs = self._right_hand_side(y, start + s, u, sens, inputs)
        state = ca.vertcat(y, ca.vec(sens))
        tolerance = self.tolerance * (SENSITIVITY_TIGHTENING if columns + len(inputs) else 1.0)
        options = {
            "abstol": tolerance,
            "reltol": tolerance,
            "max_num_steps": MAX_STEPS,
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
        }
        problem = {"x": state, "t": s, "p": ca.vertcat(start, u), "ode": rhs}
        return ca.integrator("tc_flow", "cvodes", problem, 0.0, list(taus), options)


def _flow_functions(model: Model) -> tuple[ca.Function, ca.Function]:
    """The model's equations in the flow's variables, built (and compiled) once per structure:

    * ``forces(q, w, tau, u, n, c, p)`` -> (M(q, t), f(q, n w, u, t, c) / n^2), t = tau / n;
    * ``jacobians(q, w, a, tau, u, n, c, p)`` -> (dr/dq, dr/dw, dr/du) of the scaled residual
      r = R(q, n w, n^2 a, u, t, c, p) / n^2 = M a - f / n^2 (exact, structured: ``residual_jacobians``).

    n [rad/s] is the mean motion, c [s] the Rayleigh coefficient and p the model's parameters."""
    functions = model.functions

    def build() -> tuple[ca.Function, ca.Function]:
        q, w, a, u = (ca.SX.sym(k, n) for k, n in (("q", model.n_q), ("w", model.n_q), ("a", model.n_q), ("u", model.n_u)))
        tau, rate, c, p = ca.SX.sym("tau"), ca.SX.sym("n"), ca.SX.sym("c"), ca.SX.sym("p", model.p.size)
        t = tau / rate
        zero = ca.SX.zeros(model.n_q)
        d_q, d_w, d_u, mass = functions.expanded("residual_jacobians")(q, rate * w, rate**2 * a, u, t, c, p)
        force = -functions.expanded("residual")(q, rate * w, zero, u, t, c, p) / rate**2
        forces = ca.Function("tc_flow_forces", [q, w, tau, u, rate, c, p], [ca.cse(mass), ca.cse(force)])
        jacobians = ca.Function(
            "tc_flow_jacobians", [q, w, a, tau, u, rate, c, p], [ca.cse(m) for m in (d_q / rate**2, d_w / rate, d_u / rate**2)]
        )
        if jacobians.n_instructions() <= COMPILE_ABOVE:
            return forces, jacobians
        return tuple(
            _finite_difference_derivatives(compiled(f.name(), model.structure, lambda f=f: f, ())) for f in (forces, jacobians)
        )

    return functions.cached("flow", build)


def _finite_difference_derivatives(function: ca.Function) -> ca.Function:
    """``function`` wrapped so that its own derivatives are finite differences. The integrator builds
    a Jacobian of its right-hand side, which contains this Jacobian, when it is created; with
    functional iteration it never evaluates it, so the compiled second derivatives it would need are
    not generated."""
    inputs = function.mx_in()
    options = {"enable_forward": False, "enable_reverse": False, "enable_jacobian": False, "enable_fd": True}
    return ca.Function(f"{function.name()}_fd", inputs, function(*inputs), options)
