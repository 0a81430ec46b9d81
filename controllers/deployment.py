"""Optimal deployment-rate profiles: a CasADi/IPOPT optimal-control problem on the model's own
expressions (reduced model: rigid tethers), replayed in the full flexible model as a tabulated profile.

Problem (``optimize_deployment``): tether j's length is driven kinematically, l'' = a(t) with a
piecewise constant on N intervals; every other coordinate follows the equations of motion, which
for a prescribed length are the rows of M q'' = f without the length row:
q_r'' = M_rr^-1 (f_r - M_rl a). Transcription: single shooting, each interval integrated by CVODES
with exact sensitivities (a first multiple-shooting/RK4 version ran out of memory with exact
Hessians; IPOPT here uses L-BFGS). Length and rate are linear in the controls, so their limits need
no integration. Constraints: start at rest at the stationkeeping equilibrium of the initial length,
end at the final length at rest, |l'| <= ``rate_limit`` and |a| <= ``acceleration_limit``.
Objective: the libration energy left at the end, sum_j (theta_j^2 + phi_j^2 + (theta_j'^2 +
phi_j'^2)/Omega^2), plus ``effort_weight`` * integral of a^2 (T/dl)^2 (scale-free).

The rigid reduced model has no tension; the tension floor is checked in the nonlinear replay, where
a slack tether is reported by the simulator.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

import tethercontrol as tc
from tethercontrol.profiles import TabulatedProfile


class DeploymentError(RuntimeError):
    """IPOPT did not solve the problem; ``last`` holds the last iterate as a DeploymentSolution."""

    def __init__(self, message: str, last: DeploymentSolution):
        super().__init__(message)
        self.last = last


@dataclass
class DeploymentSolution:
    """Time grid [s], length, rate, acceleration of the optimal profile, the predicted state of the
    reduced model at the grid times (names ``state_names``), IPOPT status, iterations, solve time."""

    times: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    states: np.ndarray
    state_names: tuple[str, ...]
    status: str
    iterations: int
    solve_time: float

    def profile(self, samples_per_interval: int = 1) -> TabulatedProfile:
        """The optimal l(t) as a tabulated profile (C2 spline through the exact piecewise quadratic)."""
        times, lengths = [self.times[0]], [self.length[0]]
        for k in range(len(self.times) - 1):
            for i in range(1, samples_per_interval + 1):
                tau = (self.times[k + 1] - self.times[k]) * i / samples_per_interval
                times.append(self.times[k] + tau)
                lengths.append(self.length[k] + self.rate[k] * tau + 0.5 * self.acceleration[k] * tau**2)
        return TabulatedProfile(tuple(times), tuple(lengths), "optimize_deployment")

    def predicted(self, name: str) -> np.ndarray:
        return self.states[:, self.state_names.index(name)]


def reduced_system(system: tc.TetheredSystem, tether: int) -> tc.TetheredSystem:
    """Rigid tethers (mode counts 0) with tether ``tether``'s length as a coordinate."""
    tethers = []
    for j, spec in enumerate(system.tethers, start=1):
        control = "tension" if j == tether else "fixed"
        tethers.append(dataclasses.replace(spec, modes=tc.Modes(0, 0, 0), length_control=control, profile=None))
    return dataclasses.replace(system, tethers=tuple(tethers), initial=tc.InitialConditions(), structural_damping_ratio=0.0)


def optimize_deployment(
    system: tc.TetheredSystem,
    tether: int,
    final_length: float,
    duration: float,
    *,
    intervals: int = 28,
    rate_limit: float | None = None,
    acceleration_limit: float | None = None,
    effort_weight: float = 1e-3,
    progress: bool = True,
) -> DeploymentSolution:
    """Solve the deployment OCP (module docstring) from the equilibrium at the tether's length."""
    if not 1 <= tether <= system.n_tethers:
        raise ValueError(f"tether: must be in 1..{system.n_tethers} (got {tether})")
    if not final_length > 0 or not duration > 0:
        raise ValueError("final_length and duration: must be positive")
    initial_length = system.tethers[tether - 1].length
    delta = final_length - initial_length
    rate_limit = 2.0 * abs(delta) / duration if rate_limit is None else rate_limit  # Eq. (32)'s peak
    acceleration_limit = 4.0 * abs(delta) / duration**2 * math.pi if acceleration_limit is None else acceleration_limit
    reduced = reduced_system(system, tether)
    model = tc.Model(reduced)
    n = model.n_q
    length_index = model.coordinates.tethers[tether - 1].length
    rest = [k for k in range(n) if k != length_index]
    omega = system.orbit.mean_motion

    q, qdot, a = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("a")
    mass = model.mass_matrix(q, 0.0)
    force = model.forces(q, qdot, ca.SX.zeros(model.n_u), 0.0, 0.0)
    qddot_rest = ca.solve(mass[rest, rest], force[rest] - mass[rest, length_index] * a)
    qddot = ca.SX.zeros(n)
    qddot[rest] = qddot_rest
    qddot[length_index] = a
    x = ca.vertcat(q, qdot)
    interval = duration / intervals
    flow = ca.integrator(
        "flow", "cvodes", {"x": x, "p": a, "ode": ca.vertcat(qdot, qddot)}, 0.0, interval, {"abstol": 1e-10, "reltol": 1e-10}
    )

    eq = tc.equilibrium(
        tc.Model(
            dataclasses.replace(reduced, tethers=tuple(dataclasses.replace(t, length_control="fixed") for t in reduced.tethers))
        )
    )
    start = np.zeros(2 * n)
    start[rest] = eq.vector
    start[length_index] = initial_length

    opti = ca.Opti()
    accel = opti.variable(1, intervals)
    # Length and rate are linear in the piecewise-constant acceleration: no integration needed.
    rates = [ca.MX(0.0)]
    lengths = [ca.MX(initial_length)]
    for k in range(intervals):
        lengths.append(lengths[-1] + rates[-1] * interval + 0.5 * accel[k] * interval**2)
        rates.append(rates[-1] + accel[k] * interval)
    opti.subject_to(lengths[-1] == final_length)
    opti.subject_to(rates[-1] == 0.0)
    opti.subject_to(opti.bounded(-rate_limit, ca.vertcat(*rates[1:-1]), rate_limit))
    opti.subject_to(opti.bounded(-acceleration_limit, accel, acceleration_limit))
    state = ca.MX(start)
    trajectory = [state]
    for k in range(intervals):  # single shooting through CVODES (exact sensitivities)
        state = flow(x0=state, p=accel[k])["xf"]
        trajectory.append(state)
    states = ca.horzcat(*trajectory)
    angles = [k for k in rest]
    terminal = ca.sumsqr(states[angles, intervals]) + ca.sumsqr(states[[n + k for k in angles], intervals]) / omega**2
    effort = ca.sumsqr(accel) * (duration / intervals) * (duration / abs(delta)) ** 2 / duration
    opti.minimize(terminal / 1e-4 + effort_weight * effort)
    # Initial guess: Eq. (32).
    times = np.linspace(0.0, duration, intervals + 1)
    mid = 0.5 * (times[:-1] + times[1:])
    opti.set_initial(accel, delta / duration * 2 * math.pi / duration * np.sin(2 * math.pi * mid / duration))
    ipopt = {
        "print_level": 5 if progress else 0, "max_iter": 300, "tol": 1e-6, "acceptable_tol": 1e-4, "acceptable_iter": 5,
        "hessian_approximation": "limited-memory",
    }  # fmt: skip
    opti.solver("ipopt", {"print_time": False}, ipopt)
    began = time.perf_counter()
    try:
        sol = opti.solve()
        status, value = opti.return_status(), sol.value
    except RuntimeError:
        status, value = opti.return_status(), opti.debug.value
    elapsed = time.perf_counter() - began
    iterations = int(opti.stats().get("iter_count", -1))
    x_opt = np.array(value(states)).reshape(2 * n, intervals + 1)
    a_opt = np.array(value(accel)).ravel()
    names = tuple(model.state_names)
    solution = DeploymentSolution(
        times, x_opt[length_index], x_opt[n + length_index], a_opt, x_opt.T, names, status, iterations, elapsed
    )
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        raise DeploymentError(f"IPOPT did not converge: {status} after {iterations} iterations", solution)
    return solution
