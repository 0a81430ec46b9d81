"""``simulate_beads``: the bead truth model integrated in the inertial frame.

Every node (bodies and beads) moves under the exact inverse-square gravity of the system's orbit and
its segments' tensions (``dynamics.py``); the orbit of the centre of mass is propagated, not
prescribed. The initial state is the assumed-mode model's (its stationkeeping equilibrium with the
system's or the given initial conditions, exactly as ``tc.simulate`` starts), mapped onto the beads
(``initial.py``). Undamped, the chain's axial modes up to its highest, about 2 (K+1) sqrt(EA/rho) / l,
are oscillatory and every integrator must resolve them, so the cost grows as K times the duration
(the guard ``truth.result.MAX_AXIAL_PERIODS``). The default there is velocity Verlet at a fixed step under
that mode's stability limit, in one compiled C loop (``method="verlet"``, ``explicit.py``; for an
unperturbed chain through the hand-written kernel of ``chain_kernel.py``: 59 times faster than
CVODES Adams on a TECS orbit, docs/truth-model.md); given tolerances, CVODES Adams
(``"adams"``, non-stiff, functional iteration; BDF of order 3-5 is unstable on those modes). Damped,
the high axial modes are overdamped (damping ratio zeta omega_k / omega_L1) and very stiff, and the
default is CVODES BDF (``"bdf"``, Newton on the exact sparse Jacobian, compiled with the right-hand
side): 100 times fewer steps than Adams needs undamped (measured on TECS, docs/truth-model.md).
The right-hand side is compiled to C once per node count (``tethercontrol.model.compiled``, or
the kernel); so are an unperturbed chain's tensions and energy (the kernel).

The result is a :class:`BeadResult`, a ``tc.SimulationResult`` whose coordinates are the librations
``theta_j``, ``phi_j`` of the chords (``frames.py``) and whose ``stretch_j`` is the chord length minus
the unstretched length: the design model's definitions, so the columns compare one to one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.model.tether_templates import TENSION_POINTS
from tethercontrol.sim.result import SimulationError
from tethercontrol.sim.simulator import DEFAULT_OUTPUTS, _setup
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.truth.chain import BeadChain, bead_chain
from tethercontrol.truth.chain_kernel import chain_kernel
from tethercontrol.truth.dynamics import chain_functions
from tethercontrol.truth.frames import chord_coordinates
from tethercontrol.truth.initial import initial_state
from tethercontrol.truth.integration import Run, chain_right_hand_side, integrate
from tethercontrol.truth.loads import DistributedLoad, check_finite_start
from tethercontrol.truth.reeling import has_reels
from tethercontrol.truth.result import BeadResult, check_axial_resolution, integration_options
from tethercontrol.truth.slack import slack_events, slack_history

REFINE_POINTS = 50  # per output interval, where a snap's peak is located between the output times


@dataclass(frozen=True)
class PreparedRun:
    """Where a bead run starts: its chain, the design model whose initial state it takes, the bead
    state x (inertial, SI), the output times [s] and the damping coefficient c [s]."""

    chain: BeadChain
    model: Model
    x: np.ndarray
    outputs: np.ndarray
    damping: float

    def integration(self, method: str | None, rtol: float | None, atol: float | None) -> dict:
        """The checked ``method``, ``rtol`` and ``atol`` of the run (``result.integration_options``)."""
        return integration_options(method, rtol, atol, self.damping)


def prepared_run(system, duration, beads, initial, damped, t_eval) -> PreparedRun:
    """The checked start of a bead run: the duration, the chain of ``beads`` per tether (its axial wave
    resolvable over ``duration``) and the initial state where ``tc.simulate`` would start."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError("duration", f"must be a positive number of seconds (got {duration!r})")
    model = system if isinstance(system, Model) else Model(system)
    chain = bead_chain(model.system, beads)
    check_axial_resolution(chain, duration)
    setup = _setup(model, initial, None, damped)
    n = model.n_q
    x = initial_state(model, chain, setup.x0[:n], setup.x0[n:])
    return PreparedRun(chain, model, x, _output_times(duration, t_eval), setup.damping)


def simulate_beads(
    system: TetheredSystem | Model,
    duration: float,
    beads: int | Sequence[int] = 20,
    initial=None,
    *,
    t_eval=None,
    damped: bool | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    chunk: int = 400,
    max_steps: int = 10**8,
    refine_snaps: bool = True,
    load: DistributedLoad | None = None,
) -> BeadResult:
    """Integrate the bead model of ``system`` for ``duration`` seconds from t = 0.

    Parameters
    ----------
    system
        The system (reeled tethers and crawlers through ``truth.reeled_run``; a held body, infinite
        mass, ``chain.body_masses``), or its assumed-mode model.
    duration
        Simulated time [s], positive.
    beads
        Beads per tether K >= 1 (an int, or one per tether); each tether is K + 1 segments.
    initial
        As for ``tc.simulate``: None (the system's ``[initial]`` over the stationkeeping equilibrium),
        a mapping of assumed-mode coordinate names to absolute values, an InitialConditions, or a
        full assumed-mode state; mapped onto the beads (``truth.initial``).
    t_eval
        Output times [s] in [0, duration], increasing (0 added); default: 4001 equally spaced.
    damped
        Segment damping c EA e' with the design model's c = 2 zeta / omega_L1 (``tc.linear``);
        default: when the system has a damping ratio.
    method
        ``"verlet"``, ``"adams"`` or ``"bdf"``; default: ``"bdf"`` when damped, else ``"adams"`` when
        ``rtol`` or ``atol`` is given, else ``"verlet"`` (module docstring).
    rtol, atol
        CVODES relative and absolute tolerances (states in m and m/s, inertial: |r| ~ 7e6 m);
        default 1e-12 and 1e-9.
    chunk
        Output times per integrator call.
    max_steps
        Integrator steps allowed per call.
    refine_snaps
        Locate every snap's peak tension between the output times (:func:`refine_peaks`); off: the
        largest at the output times.
    load
        A distributed load on the tethers, ``load(r, v, t, tangent, tether)`` -> N/m (inertial; CasADi
        SX expressions, ``truth.loads``), e.g. a Lorentz force; default none.

    Returns
    -------
    BeadResult
        Librations, stretches, tensions (21 points per tether, the segment's at each), the inertial
        ``energy`` [J] and ``angular_momentum_x|y|z`` [kg m^2/s] in ``signals``, slack events and
        snap loads.

    Raises
    ------
    InputError
        ``duration``, ``beads``, ``method``, ``t_eval``, ``load``, or a system the model lacks (its
        field named).
    SimulationError
        The integration failed; ``error.result`` holds the result up to there.
    """
    model = system if isinstance(system, Model) else Model(system)
    if has_reels(model.system):
        from tethercontrol.truth.reeled_run import simulate_reeled  # it builds on this module

        options = {"method": method, "rtol": rtol, "atol": atol, "load": load}
        return simulate_reeled(model, duration, beads, initial, t_eval=t_eval, damped=damped, **options)
    start = prepared_run(model, duration, beads, initial, damped, t_eval)
    chain, x, outputs = start.chain, start.x, start.outputs
    parameters = chain.parameters(start.damping, perturbed=bool(chain.air_points))
    options = {**start.integration(method, rtol, atol), "max_steps": max_steps}
    if load is not None:
        options["right_hand_side"] = chain_right_hand_side(chain, load)
        check_finite_start(options["right_hand_side"].build(), x, parameters)
    run = integrate(chain, x, outputs, parameters, chunk=chunk, **options)
    result = _result(chain, run, parameters, refine_snaps, **options)
    if run.status == "failed":
        raise SimulationError(f"{start.model.system.name} (beads): {run.message}", result)
    return result


def _output_times(duration: float, t_eval) -> np.ndarray:
    if t_eval is None:
        return np.linspace(0.0, duration, DEFAULT_OUTPUTS)
    times = np.asarray(t_eval, float)
    if times.ndim != 1 or np.any(np.diff(times) <= 0) or times[0] < 0 or times[-1] > duration * (1 + 1e-12):
        raise InputError("t_eval", "must be increasing times in [0, duration]")
    return times if times[0] == 0.0 else np.concatenate([[0.0], times])


def _result(chain: BeadChain, run: Run, parameters: np.ndarray, refine: bool = True, **options) -> BeadResult:
    system, t, x, nodes = chain.system, run.times, run.states, chain.n_nodes
    count = len(t)
    r, v = x[:, : 3 * nodes].reshape(count, nodes, 3), x[:, 3 * nodes :].reshape(count, nodes, 3)
    theta, phi, theta_dot, phi_dot, chord = chord_coordinates(chain.masses, chain.body_nodes, r, v)
    tension, energy = segment_outputs(chain, x, parameters)
    momentum = np.einsum("n,snk->sk", chain.masses, np.cross(r, v))
    names = tuple(f"{kind}_{j}" for j in range(1, system.n_tethers + 1) for kind in ("theta", "phi"))
    q = np.stack([theta, phi], axis=-1).reshape(count, -1)
    qdot = np.stack([theta_dot, phi_dot], axis=-1).reshape(count, -1)
    lengths = np.tile([tether.length for tether in system.tethers], (count, 1))
    signals = {"energy": energy, **{f"angular_momentum_{a}": momentum[:, k] for k, a in enumerate("xyz")}}
    phases = slack_history(chain, t, tension, run.least_strain)
    if refine:
        refine_peaks(chain, run, parameters, phases, **options)
    snaps = [{key: value for key, value in phase.items() if key != "peak_sample"} for phase in phases if "taut_at" in phase]
    events = slack_events(phases)
    return BeadResult(
        system, t, q, qdot, names, lengths, chord - lengths, _tension_points(chain, tension), None,
        np.zeros((count, 0)), (), run.status, run.message, events, run.stats, signals, np.zeros(0),
        chain=chain, positions=r, velocities=v, segment_tension=tension, snap_loads=snaps,
    )  # fmt: skip


def segment_outputs(chain: BeadChain, states: np.ndarray, parameters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(segment tensions [N], samples x segments; energy [J], samples) of ``states`` (samples x 6
    nodes): the C kernel's for an unperturbed chain, else ``dynamics.chain_functions``' (mapped)."""
    kernel = None if chain.air_points else chain_kernel(chain.n_nodes)
    if kernel is not None:
        return kernel.outputs(states, parameters)
    functions, count = chain_functions(chain.n_nodes, chain.air_points), len(states)
    tension = np.array(functions["tension"].map(count)(states.T, parameters)).reshape(count, chain.n_segments)
    return tension, np.array(functions["energy"].map(count)(states.T, parameters)).ravel()


def _tension_points(chain: BeadChain, tension: np.ndarray) -> np.ndarray:
    """(samples, tethers, 21): at each of the design model's points s = 0, 0.05, ..., 1 the tension
    of the segment that holds it (the upper one at a bead, the last at s = 1)."""
    points = np.linspace(0.0, 1.0, TENSION_POINTS)
    along = []
    for j, k in enumerate(chain.beads):
        segments = chain.tether_segments(j)
        which = np.minimum((points * (k + 1)).astype(int), k)
        along.append(tension[:, segments[which]])
    return np.stack(along, axis=1)


def refine_peaks(
    chain: BeadChain, run: Run, parameters: np.ndarray, phases: list[dict], points: int = REFINE_POINTS, **options
) -> None:
    """Locate each snap's peak between the output times: re-integrate the two output intervals
    around its sampled peak at ``points`` times each and keep the largest tension of that segment
    (in place; one integration per distinct sampled peak, shared by the segments peaking there)."""
    by_sample: dict[int, list[dict]] = {}
    for phase in phases:
        if "peak_sample" in phase:
            by_sample.setdefault(phase["peak_sample"], []).append(phase)
    last = len(run.times) - 1
    for sample, members in by_sample.items():
        first, final = max(sample - 1, 0), min(sample + 1, last)
        if final == first:
            continue
        grid = np.linspace(run.times[first], run.times[final], 2 * points + 1)
        fine = integrate(chain, run.states[first], grid, parameters, **options)
        values = segment_outputs(chain, fine.states, parameters)[0]
        for phase in members:
            m = int(chain.tether_segments(phase["tether"] - 1)[phase["segment"] - 1])
            # Only the phase's own taut stretch: from its last slack instant up to its taut output
            # (between outputs, the run's sample before it is taut too), to the next slack instant.
            slack = values[:, m] <= 0.0
            before = np.flatnonzero(slack & (fine.times <= phase["taut_at"]))
            first = int(before[-1]) + 1 if before.size else 0
            after = np.flatnonzero(slack[first:])
            stretch = values[first : first + int(after[0]) if after.size else len(values), m]
            if not stretch.size:  # the re-integration's own steps put it slack there: keep the sampled peak
                continue
            best = first + int(np.argmax(stretch))
            if values[best, m] > phase["peak_tension"]:
                phase.update(peak_tension=float(values[best, m]), peak_at=float(fine.times[best]))
