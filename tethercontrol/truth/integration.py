"""Integrating a bead chain's equations: :class:`RightHandSide` (a chain's ``ode`` and how it is
compiled), :func:`chain_right_hand_side` (a fixed chain's own, perturbed or loaded where the system
says) and :func:`integrate` (CVODES Adams or BDF in chunks of outputs, or velocity Verlet through
``explicit.py``, the unperturbed chain through the C kernel of ``chain_kernel.py``), giving a
:class:`Run`. States are the inertial x = [r; v] of ``dynamics.py`` (m, m/s), times in s.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol import solver_output
from tethercontrol.errors import InputError
from tethercontrol.model.compiled import compiled
from tethercontrol.truth.chain import BeadChain
from tethercontrol.truth.chain_kernel import chain_kernel
from tethercontrol.truth.dynamics import chain_functions
from tethercontrol.truth.explicit import step_plan, verlet
from tethercontrol.truth.loads import DistributedLoad, loaded_ode
from tethercontrol.truth.result import METHODS

CHECK_POINTS = 64  # times at which an interval that CVODES marks compressed between taut outputs is re-read


@dataclass(frozen=True)
class RightHandSide:
    """A chain's ``ode(t, x, z, p, u)`` to integrate: the Function's ``name``, the cache ``key`` of
    its compiled forms and ``build``, which makes it; ``plain``: the unperturbed chain's own, which
    Verlet integrates through the C kernel (``chain_kernel.py``)."""

    name: str
    key: tuple
    build: Callable[[], ca.Function]
    plain: bool = False

    def for_cvodes(self, method: str) -> ca.Function:
        """Compiled with its forward derivative (Adams needs none, it is cheap to compile), and for BDF
        its exact sparse Jacobian too (CVODES's Newton iteration; from forward derivatives alone
        CasADi would build it densely, one direction per state); the slack margins as quadratures
        (:func:`slack_quadratures`)."""
        derivatives = ("forward", "jacobian") if method == "bdf" else ("forward",)
        key = (self.key, "slack quadratures")
        return compiled(self.name, key, lambda: slack_quadratures(self.build()), derivatives, companions=_integrator_parts)


def symbolic_call(function: ca.Function) -> tuple[list[ca.SX], list[ca.SX]]:
    """(SX symbols of ``function``'s inputs, named as they are, and its outputs at them)."""
    inputs = [ca.SX.sym(name, function.sparsity_in(k)) for k, name in enumerate(function.name_in())]
    return inputs, function.call(inputs)


def _integrator_parts(function: ca.Function) -> tuple[list[ca.Function], str]:
    """``daeF`` (ode, alg) and ``quadF`` (quad) of ``function``, each with its own instructions only:
    CasADi's CVODES asks its right-hand side for these by name and takes a library's own, so a step
    does not evaluate the quadratures with the state's derivative, nor the derivative with them."""
    inputs, (derivative, algebraic, quadrature, _) = symbolic_call(function)
    names = function.name_in()
    return [
        ca.Function("daeF", inputs, [derivative, algebraic], names, ["ode", "alg"]),
        ca.Function("quadF", inputs, [quadrature], names, ["quad"]),
    ], ""


def slack_quadratures(function: ca.Function) -> ca.Function:
    """A chain's ``ode(t, x, z, p, u)`` with ``quad`` max(-margin, 0) per segment in place of its
    ``zero`` output, the slack margins (``dynamics.ode_function``): integrated by CVODES beside the
    state (outside its error test), it grows over an output interval exactly where the segment was
    slack in it."""
    inputs, (derivative, algebraic, _, margins) = symbolic_call(function)
    outputs = [derivative, algebraic, ca.fmax(-margins, 0.0), ca.SX(0, 1)]
    return ca.Function(function.name(), inputs, outputs, function.name_in(), function.name_out())


def chain_right_hand_side(chain: BeadChain, load: DistributedLoad | None = None) -> RightHandSide:
    """The chain's own equations (``dynamics.chain_functions``; perturbed where the system says), with
    a distributed ``load`` on its tethers if given (``loads.py``)."""
    if load is not None:
        function, digest = loaded_ode(chain, load)
        return RightHandSide("tc_beads_loaded", ("beads_loaded", chain.n_nodes, chain.air_points, digest), lambda: function)
    key = ("beads", chain.n_nodes) + (("perturbed", chain.air_points) if chain.air_points else ())
    return RightHandSide(
        "tc_beads", key, lambda: chain_functions(chain.n_nodes, chain.air_points)["ode"], plain=not chain.air_points
    )


def _options(method: str, rtol: float, atol: float, max_steps: int) -> dict:
    options = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps}
    if method == "adams":
        options.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
    return options


@dataclass
class Run:
    """What :func:`integrate` computed: output ``times`` [s], ``states`` (times x 6 nodes, inertial
    x = [r; v] node-major), ``status`` ("completed" or "failed"), ``message``, ``stats``, and
    ``least_strain`` (intervals x segments), each output interval's least slack margin: Verlet's
    over its steps (the kernel's strains, CasADi's margins; NaN interpreted), CVODES's the interval's
    mean compression -integral(max(-margin, 0)) / span where it is positive, else +inf, and for an
    interval re-read between taut outputs minus its largest compression there (``slack`` reads <= 0
    as a slack phase in the interval)."""

    times: np.ndarray
    states: np.ndarray
    status: str
    message: str
    stats: dict
    least_strain: np.ndarray | None = None


def integrate(
    chain: BeadChain,
    x0: np.ndarray,
    outputs: np.ndarray,
    parameters: np.ndarray,
    *,
    method: str = "adams",
    rtol: float = 1e-12,
    atol: float = 1e-9,
    chunk: int = 400,
    max_steps: int = 10**8,
    right_hand_side: RightHandSide | None = None,
) -> Run:
    """Integrate the chain's equations (``chain_right_hand_side``, compiled; or ``right_hand_side``,
    one of the same form) from x0 at ``outputs[0]`` through the output times [s]: with CVODES
    (``"adams"``, ``"bdf"``), ``chunk`` outputs per call, or with velocity Verlet (``"verlet"``,
    ``explicit.py``; the tolerances and ``chunk`` do not apply); a failure ends the run early (status
    "failed") with what was computed up to there."""
    if method not in METHODS:
        raise InputError("method", f"must be one of {', '.join(METHODS)} (got {method!r})")
    right_hand_side = right_hand_side or chain_right_hand_side(chain)
    if method == "verlet":
        return _integrate_verlet(chain, x0, outputs, parameters, right_hand_side)
    function = right_hand_side.for_cvodes(method)
    options = _options(method, rtol, atol, max_steps)
    begin = time.perf_counter()
    run = _cvodes(function, x0, outputs, parameters, options, chunk)
    run.least_strain = _confirmed(run, function, parameters, options)
    run.stats["wall_time"] = time.perf_counter() - begin
    return run


def _cvodes(function: ca.Function, x0, outputs: np.ndarray, parameters: np.ndarray, options: dict, chunk: int) -> Run:
    """CVODES through ``outputs``, ``chunk`` of them a call; ``least_strain`` the quadratures' proxy
    (:class:`Run`)."""
    stats = {"steps": 0, "residual_evaluations": 0, "integrator_calls": 0}
    states, times, least = [np.asarray(x0, float)], [float(outputs[0])], []
    status, message = "completed", ""
    for first in range(1, len(outputs), chunk):
        grid = outputs[first : first + chunk]
        integrator = ca.integrator("tc_beads_run", "cvodes", function, times[-1], list(grid), options)
        try:
            with solver_output.captured():
                out = integrator(x0=states[-1], p=parameters)
        except RuntimeError as exc:
            status, message = "failed", f"CVODES failed after t = {times[-1]:.6g} s: {str(exc).splitlines()[-1]}"
            break
        counts = integrator.stats()
        stats["steps"] += int(counts.get("nsteps", 0))
        stats["residual_evaluations"] += int(counts.get("nfevals", 0))
        stats["integrator_calls"] += 1
        states += list(np.array(out["xf"]).T)
        quadrature = np.array(out["qf"])  # segments x grid, from the call's start
        slack = np.diff(np.hstack([np.zeros((len(quadrature), 1)), quadrature]), axis=1).T
        spans = np.diff([times[-1], *grid])
        least.append(np.where(slack > 0.0, -slack / spans[:, None], np.inf))
        times += list(grid)
    least_strain = np.vstack(least) if least else np.zeros((0, function.size1_out(2)))
    return Run(np.array(times), np.array(states), status, message, stats, least_strain)


def _compression(function: ca.Function, times: np.ndarray, states: np.ndarray, parameters: np.ndarray) -> np.ndarray:
    """Every segment's compression max(-margin, 0) at each state (``function``'s quadrature
    integrand, :func:`slack_quadratures`), times x segments: 0 where taut."""
    count = len(states)
    empty = np.zeros((0, count))
    return np.array(function.map(count)(np.asarray(times)[None, :], states.T, empty, parameters, empty)[2]).T


def _confirmed(run: Run, function: ca.Function, parameters: np.ndarray, options: dict) -> np.ndarray:
    """``run``'s least margins: the quadratures' proxy, and for an interval they mark compressed
    whose two outputs are taut, minus the largest compression re-read at ``CHECK_POINTS`` times of
    its re-integration (+inf where there is none). A multistep formula carries a slack phase's
    integrand into the steps after it, so a taut interval that follows one can read compressed; the
    re-integration says whether it was."""
    least = run.least_strain
    if not len(least):
        return least
    taut = _compression(function, run.times, run.states, parameters) == 0.0
    candidates = np.flatnonzero(((least <= 0.0) & taut[:-1] & taut[1:]).any(axis=1))
    for i in candidates:
        grid = np.linspace(run.times[i], run.times[i + 1], CHECK_POINTS + 1)
        fine = _cvodes(function, run.states[i], grid, parameters, options, CHECK_POINTS)
        for key, value in fine.stats.items():
            run.stats[key] += value
        if fine.status == "completed":
            worst = _compression(function, fine.times[1:], fine.states[1:], parameters).max(axis=0)
            least[i] = np.where(worst > 0.0, -worst, np.inf)
    return least


def _integrate_verlet(chain: BeadChain, x0, outputs: np.ndarray, parameters: np.ndarray, rhs: RightHandSide) -> Run:
    start = time.perf_counter()
    rate = chain.highest_axial_rate()
    kernel = chain_kernel(chain.n_nodes) if rhs.plain else None
    watch = np.full((len(outputs) - 1, chain.n_segments), np.inf)
    loop = None if kernel is None else kernel.loop
    states, reached = verlet(rhs.name, rhs.key, rhs.build, x0, parameters, outputs, rate, loop=loop, watch=watch)
    steps = int(step_plan(outputs[: reached + 1], rate)[0].sum())
    stats = {"steps": steps, "residual_evaluations": steps + 1, "integrator_calls": 1}
    status, message = "completed", ""
    if reached < len(outputs) - 1:
        status, message = "failed", f"Verlet: the state is not finite after t = {outputs[reached]:.6g} s"
    stats["wall_time"] = time.perf_counter() - start
    return Run(outputs[: reached + 1], np.vstack([x0, states[:reached]]), status, message, stats, watch[:reached])
