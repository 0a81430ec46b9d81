"""The flow map of the nonlinear model over (part of) an orbit, and its exact sensitivities.

Variables: the mean anomaly tau = n t [rad] (n the mean motion, t = 0 at tau = 0) and the scaled state
y = [q; q'/n], where q' = dq/dt: one orbit is tau in [0, 2 pi], and angles and their rates are both
O(1). :meth:`FlowMap.to_scaled` and :meth:`FlowMap.to_si` convert states; a sensitivity matrix S in
y becomes ``D S D^-1`` in x = [q; q'] with D = diag(1, n).

Integrator: CVODES, Adams-Moulton with functional (fixed-point) iteration. The undamped tether modes
are oscillations that the sensitivities must resolve anyway (TECS: up to 720 Omega), so nothing is
stiff in the sense BDF exploits, and functional iteration needs no Jacobian of the right-hand side.

Sensitivities: the variational equations dS/dtau = A(tau, y) S are integrated beside y (columns of S
are the directions asked for, plus optional input directions with dS_u/dtau = A S_u + dy'/du). A
comes from the exact (CasADi) Jacobian of the residual r = M(q, t) a - f(q, q', u, t, c)/n^2:
a = M^-1 f/n^2 and dA = -M^-1 (dr/dq, dr/dw). CasADi's own forward-sensitivity integrators were not
used: building them needs the second derivatives of the model (for the Newton matrices of the
augmented system, even under functional iteration), and on TECS one orbit with them did not finish in
15 minutes, against 25 s here (benchmarks/floquet.py).

Compilation: a model whose residual Jacobian has more than ``COMPILE_ABOVE`` instructions gets its
residual and Jacobian compiled to C (``compiled.py``); smaller ones run interpreted. Measured on one
orbit with sensitivities: a rigid dumbbell interpreted 0.04 s; TECS interpreted 274 s, compiled 25 s
after a 24 s compile (-O1).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from .compiled import compile_with_jacobian
from .model import Model

COMPILE_ABOVE = 20_000  # SX instructions of the residual Jacobian (dumbbell ~1.4e3, TECS ~1.9e5)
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
        out = integrator(x0=np.asarray(y0, float), p=0.0)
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
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From y0 at mean anomaly ``start`` over ``span`` [rad]: (y_end, d y_end/d y0 along the
        ``directions`` (columns; default all), d y_end/d u for the input indices ``inputs`` held
        constant over the span [per N])."""
        size = 2 * self.n_q
        directions = np.eye(size) if directions is None else np.asarray(directions, float).reshape(size, -1)
        columns = directions.shape[1]
        integrator = self._integrator(columns, (float(span),), tuple(inputs))
        start_state = np.concatenate([y0, directions.ravel(order="F"), np.zeros(size * len(inputs))])
        end = np.array(integrator(x0=start_state, p=float(start))["xf"]).ravel()
        self.last_steps = int(integrator.stats()["nsteps"])
        state = end[:size]
        sens = end[size : size * (1 + columns)].reshape(size, columns, order="F")
        input_sens = end[size * (1 + columns) :].reshape(size, len(inputs), order="F")
        return state, sens, input_sens

    # ------------------------------------------------------------------ construction
    @functools.cached_property
    def _mass_and_force(self) -> ca.Function:
        """(M(q, t), f(q, n w, u, t, c) / n^2) with t = tau / n: one interpreted SX Function."""
        n, count = self.rate, self.n_q
        q, w, tau = ca.SX.sym("q", count), ca.SX.sym("w", count), ca.SX.sym("tau")
        t = tau / n
        force = self.model.forces(q, n * w, ca.DM(self.inputs), t, self.damping) / n**2
        return ca.Function("tc_flow_mass_force", [q, w, tau], [self.model.mass_matrix(q, t), force])

    @functools.cached_property
    def _residual(self) -> tuple[ca.Function, ca.Function]:
        """(r, dr/d(q, w, a, u, tau)) of r = M(q, t) a - f(q, n w, u, t, c) / n^2, t = tau / n."""
        n, count = self.rate, self.n_q
        q, w, a = ca.SX.sym("q", count), ca.SX.sym("w", count), ca.SX.sym("a", count)
        u, tau = ca.SX.sym("u", self.model.n_u), ca.SX.sym("tau")
        t = tau / n
        force = self.model.forces(q, n * w, u, t, self.damping) / n**2
        residual = ca.mtimes(self.model.mass_matrix(q, t), a) - force
        function = ca.Function("tc_flow_residual", [q, w, a, u, tau], [residual])
        jacobian = function.jacobian()
        if jacobian.n_instructions() > COMPILE_ABOVE:
            function = compile_with_jacobian(function)
            jacobian = _finite_difference_derivatives(function.jacobian())
        return function, jacobian

    def _right_hand_side(self, y: ca.MX, tau: ca.MX, sens: ca.MX, inputs: tuple[int, ...]) -> ca.MX:
        count = self.n_q
        q, w = y[:count], y[count:]
        if sens.shape[1] == 0:  # interpreted: a plain flow at one eccentricity is not worth a compilation
            mass, force = self._mass_and_force(q, w, tau)
            return ca.vertcat(w, ca.solve(mass, force, SOLVER))
        u = ca.DM(self.inputs)
        residual, jacobian = self._residual
        zero = ca.DM.zeros(count)
        rest = residual(q, w, zero, u, tau)
        mass = jacobian(q, w, zero, u, tau, rest)[2]  # r is linear in a: dr/da = M
        acceleration = ca.solve(mass, -rest, SOLVER)
        blocks = jacobian(q, w, acceleration, u, tau, ca.DM.zeros(count))
        d_q, d_w, d_u = blocks[0], blocks[1], blocks[3]
        coupling = ca.mtimes(d_q, sens[:count, :]) + ca.mtimes(d_w, sens[count:, :])
        if inputs:
            columns = sens.shape[1] - len(inputs)
            coupling = coupling + ca.horzcat(ca.MX.zeros(count, columns), d_u[:, list(inputs)])
        sens_rate = ca.vertcat(sens[count:, :], -ca.solve(mass, coupling, SOLVER))
        return ca.vertcat(w, acceleration, ca.vec(sens_rate))

    def _integrator(self, columns: int, taus: tuple[float, ...], inputs: tuple[int, ...] = ()) -> ca.Function:
        """CVODES over the mean anomalies ``taus`` from p (the start) for y and ``columns`` state
        directions plus the directions of the input indices ``inputs``; built once per key."""
        key = (columns, taus, inputs)
        if key not in self._integrators:
            self._integrators[key] = self._new_integrator(columns, taus, inputs)
        return self._integrators[key]

    def _new_integrator(self, columns: int, taus: tuple[float, ...], inputs: tuple[int, ...]) -> ca.Function:
        size = 2 * self.n_q
        y = ca.MX.sym("y", size)
        sens = ca.MX.sym("S", size, columns + len(inputs))
        start = ca.MX.sym("start")
        s = ca.MX.sym("s")
        rhs = self._right_hand_side(y, start + s, sens, inputs)
        state = ca.vertcat(y, ca.vec(sens))
        tolerance = self.tolerance * (SENSITIVITY_TIGHTENING if columns + len(inputs) else 1.0)
        options = {
            "abstol": tolerance,
            "reltol": tolerance,
            "max_num_steps": MAX_STEPS,
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
        }
        return ca.integrator("tc_flow", "cvodes", {"x": state, "t": s, "p": start, "ode": rhs}, 0.0, list(taus), options)


def _finite_difference_derivatives(function: ca.Function) -> ca.Function:
    """``function`` wrapped so that its own derivatives are finite differences. The integrator builds
    a Jacobian of its right-hand side, which contains this Jacobian, when it is created; with
    functional iteration it never evaluates it, so the compiled second derivatives it would need are
    not generated."""
    inputs = function.mx_in()
    options = {"enable_forward": False, "enable_reverse": False, "enable_jacobian": False, "enable_fd": True}
    return ca.Function(f"{function.name()}_fd", inputs, function(*inputs), options)
