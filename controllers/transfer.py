"""Elevator transfer: a crawler's ride along its tether (``tethercontrol.model.crawler_reduction``) by an optimal
law s(t), the deployment OCP's machinery with the crawler's distance as the kinematic control.

Built like every family (``tethercontrol.controllers``)::

    solution = tc.controllers.optimal_transfer(system, ["drive_3"], distance=8.0e3, duration=5600.0,
                                               weights={...}, limits=Limits(...))
    replay = tc.simulate(tc.crawling(system, 3, solution.profile()), ...)

``inputs``: the crawler's drive, ``drive_k`` (body k rides the tether its tethers k - 1 and k form;
``system`` need not declare it a crawler). ``weights`` and ``limits`` are those of
``optimal_deployment`` (:data:`~tethercontrol.planning.transcription.OBJECTIVE_WEIGHTS`; the reel
limits bound the crawler's speed and acceleration, by default Eq. (32)'s for the same distance).
The OCP model is the deployment OCP's with the crawler's tethers moved kinematically together, l''_{k-1} = a,
l''_k = -a; ``solution.drive`` is the drive force along +s (towards body k + 1) that the law needs,
F = R_k - R_{k-1}, predicted at the tension samples. The model and the signs (a crawler that rides up above the
centre of mass brakes, F < 0): docs/decisions.md, "Optimal transfer: the deployment OCP with the crawler's two
tethers moved together".
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import equilibrium
from tethercontrol.analysis.linear import linearize
from tethercontrol.controllers.limits import Limits
from tethercontrol.controllers.linear_quadratic import lqr
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.planning.ocp_model import OcpModel
from tethercontrol.planning.solution import DeploymentSolution, solved
from tethercontrol.planning.transcription import OcpOptions, OcpSettings, check_duration, solve_ocp
from tethercontrol.sim.contract import ContinuousController
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.profiles import LengthProfile, TabulatedProfile
from tethercontrol.system.variants import crawling, passive_system, shifted, transfer_system, without_crawler


@dataclass
class TransferSolution(DeploymentSolution):
    """The optimal crawler law and the OCP model's prediction (:func:`optimal_transfer`): the fields
    of :class:`DeploymentSolution`, with ``rate`` the crawler's rate s' [m/s] at the knots, and

    Attributes
    ----------
    distance : numpy.ndarray
        The crawler's distance s [m] from its start at the knots (a property; ``length``, the field
        it is stored in as in every planner's solution, is its alias).
    body : int
        The crawler (1-based).
    drive : numpy.ndarray
        Predicted drive force along +s [N] at ``sample_times``.
    """

    body: int = 0
    drive: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def distance(self) -> np.ndarray:
        """The crawler's distance s [m] from its start at the knots (stored as ``length``)."""
        return self.length

    def profile(self) -> TabulatedProfile:
        """The optimal s(t) as a tabulated law of the crawler's distance (from 0), for
        ``tc.crawling(system, body, profile)``: the exact piecewise quadratic, as for a deployment."""
        return TabulatedProfile(tuple(self.times), tuple(self.distance), "optimal_transfer", rates=tuple(self.rate))

    def system(self, system: TetheredSystem) -> TetheredSystem:
        """``system`` with the crawler moved by :meth:`profile` (any crawler declaration of that body
        in ``system`` replaced): the flexible model that replays the transfer."""
        return crawling(without_crawler(system, self.body), self.body, self.profile())

    def columns(self) -> dict[str, np.ndarray]:
        """At the knots: ``t`` [s], ``s`` [m], ``s_dot`` [m/s], ``s_ddot`` [m/s^2] (of the interval that
        starts there), the predicted librations and tensions (as a deployment's) and
        ``predicted_drive_<body>`` [N]; ``tethercontrol optimize-transfer`` writes these as CSV, which
        a crawler's ``kind = "table"`` profile reads back."""
        base = super().columns()
        data = {"t": base.pop("t"), "s": base.pop("length"), "s_dot": base.pop("rate"), "s_ddot": base.pop("acceleration")}
        per = (len(self.sample_times) - 1) // (len(self.times) - 1)
        return {**data, **base, f"predicted_drive_{self.body}": self.drive[::per]}

    def to_dict(self) -> dict:
        """As :meth:`DeploymentSolution.to_dict`, with ``body`` and the predicted ``drive`` [N] at
        the tension samples."""
        return {**super().to_dict(), "body": self.body, "drive": self.drive.tolist()}

    def plot(self, title: str = ""):
        """A matplotlib Figure: s [km] and s' [m/s], predicted tensions and drive force [N] and
        predicted in-plane librations [deg] against time [s]."""
        fig = super().plot(title or f"optimal transfer of body {self.body}: {self.status}")
        distance, rate, tension, _ = fig.axes
        distance.set_ylabel("s [km]")
        rate.set_ylabel("s' [m/s]")
        tension.plot(self.sample_times, self.drive, lw=0.9, color="k", label=f"drive_{self.body}")
        tension.set_ylabel("tension, drive [N]")
        tension.legend(fontsize=7, loc="upper right", ncol=3)
        return fig


def optimal_transfer(
    system: TetheredSystem,
    inputs: Sequence[str],
    *,
    distance: float,
    duration: float,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    **options: Any,
) -> TransferSolution:
    """Solve the transfer OCP (module docstring): the crawler from rest at the stationkeeping
    equilibrium to rest ``distance`` further along its tether.

    Parameters
    ----------
    system
        The system; the crawler starts where its tethers' lengths put it.
    inputs
        The crawler's drive, ``["drive_k"]`` (body k, 1-based, between tethers k - 1 and k).
    distance
        The distance s to cover [m], towards body k + 1 when positive; the crawler must stay strictly
        between bodies k - 1 and k + 1.
    duration, weights, limits, **options
        As :func:`~tethercontrol.controllers.deployment.optimal_deployment` (``max_iterations``
        default 100); the reel rate and
        acceleration limits bound |s'| [m/s] and |s''| [m/s^2], the tension floor every tension the
        OCP model reports (not the drive).

    Returns
    -------
    TransferSolution
        The law at the knots and the OCP model's prediction; ``solution.system(system)`` replays it.

    Raises
    ------
    PlanningError
        IPOPT did not solve the problem; ``error.last`` holds the last iterate.
    ValueError
        A bad input name, distance, weight, limit or problem size (the message names it).
    """
    body = _crawler_body(system, inputs)
    below, above = system.tethers[body - 2].length, system.tethers[body - 1].length
    if not (-below < distance < above and distance != 0.0):
        raise ValueError(
            f"distance: must be nonzero and keep body {body} between bodies {body - 1} and {body + 1}, "
            f"in ({-below:g}, {above:g}) m (got {distance!r})"
        )
    check_duration(duration)
    transcription = OcpOptions.of("optimal_transfer", MAX_ITERATIONS, options)
    settings = OcpSettings.of("optimal_transfer", weights, limits, distance, duration)
    began = time.perf_counter()
    ocp = OcpModel(transfer_system(system, body), {body - 1: 1.0, body: -1.0}, transcription.flexible, crawlers=(body,))
    fields, drives = solve_ocp(ocp, 0.0, distance, duration, settings, transcription, acceptable=ACCEPTABLE)
    solution = TransferSolution(**fields, solve_time=time.perf_counter() - began, body=body, drive=drives[:, 0])
    return solved(solution)


# IPOPT's acceptable level for the transfer: near its optimum the TECS transfer's objective stalls at
# ~2e-3 (the effort term) while the dual infeasibility jumps between 1e-4 and 1 (L-BFGS in a narrow
# valley of three lightly damped librations; measured), so tol = 1e-6 is never met. Accept once three
# successive iterates change the objective by < 1e-3 (its unit: the residual of a 0.01 rad libration)
# with a scaled NLP error < 1e-2.
MAX_ITERATIONS = 100  # IPOPT's default iteration cap for a transfer
ACCEPTABLE = {"acceptable_tol": 1e-2, "acceptable_obj_change_tol": 1e-3, "acceptable_iter": 3}


def _crawler_body(system: TetheredSystem, inputs: Sequence[str]) -> int:
    """The body k of the one drive ``inputs`` names (``drive_k``)."""
    drives = [f"drive_{k}" for k in range(2, system.n_bodies)]
    names = list(inputs)
    if len(names) != 1 or names[0] not in drives:
        raise InputError("inputs", f"optimal_transfer drives one crawler, one of {drives} (got {names})")
    return drives.index(names[0]) + 2


def transfer_lqr(
    system: TetheredSystem,
    inputs: Sequence[str],
    *,
    profile: LengthProfile,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    stations: int = 9,
    knots: int = 57,
) -> TransferLQRController:
    """An LQR on the drive force (and reel tensions, thrusts) that holds a driven crawler on the
    transfer ``profile`` and its librations on the transfer's nominal motion.

    The crawler (``drive_k`` in ``inputs``) is a degree of freedom of the model of
    ``tc.crawling(system, k, driven=True)`` (``controller.model``). Its reference (module docstring
    of the family):

    * s_ref(t) = ``profile`` (a law of the distance, from 0);
    * the librations theta_j, phi_j and their rates of the nominal transfer: ``profile`` replayed as a
      prescribed crawler in ``system`` with every reel locked (``passive_system``), tabulated at
      ``knots`` times over the transfer and interpolated linearly; after the transfer, rest (the
      last knot is the equilibrium). A moving crawler kinks the tether (the Coriolis force
      2 m_k Omega s' across it against the tension): reels cannot remove that, so the law holds the
      system on it rather than fight it;
    * every other state, and the inputs, from the stationkeeping equilibria with the crawler held at
      ``stations`` distances evenly over the range of s_ref (x_i, u_i), interpolated linearly in
      s_ref, with u_ref on drive_k + m_k s_ref'' (the crawler's inertia, m_k its mass).

    The gains are those of :func:`~tethercontrol.controllers.linear_quadratic.lqr` at the stations,
    interpolated in s_ref: u = clip(u_ref - K(s_ref) (x - x_ref), low, high). Default weights are
    those of ``lqr`` with :data:`TRANSFER_SCALES` on the crawler and reel lengths (a libration of
    0.01 rad takes hundreds of metres of reeling or crawling to move by its Coriolis force, so a
    metre-scale weight on them would leave the librations undamped). Every station shares the compiled
    library (the lengths are parameters), and the law's numbers are DAE parameters.

    Parameters
    ----------
    system
        The system; body k need not be declared a crawler. Reels named in ``inputs`` must be
        tension-controlled tethers of ``system``.
    inputs
        ``drive_k`` and any reel tensions ``tension_j`` and thrusts ``thrust_i_x|y|z``.
    profile
        s_ref(t) [m], from 0 (ConstantSpeed, PaperEq32, or TabulatedProfile such as an optimal
        transfer's ``solution.profile()``).
    weights
        Q and R diagonals by state or input name, over the defaults above.
    limits
        As ``lqr`` (``bounds`` only; the drive has no default bound).
    stations
        Equilibria and gains along the way (>= 2).
    knots
        Times of the nominal librations' table (>= 2).

    Returns
    -------
    TransferLQRController
        For ``tc.simulate(controller.model, ..., controller=controller)``; ``controller.designs``
        holds each station's :class:`~tethercontrol.controllers.linear_quadratic.LQRDesign`,
        ``controller.nominal`` the nominal replay.
    """
    checks.distinct(inputs, "inputs")
    drives = [name for name in inputs if name.startswith("drive_")]
    if len(drives) != 1:
        raise InputError("inputs", f"transfer_lqr needs exactly one crawler drive 'drive_k' (got {list(inputs)})")
    body = _crawler_body(system, drives)
    if stations < 2 or knots < 2:
        raise InputError("stations, knots", f"need at least 2 each (got {stations}, {knots})")
    free = without_crawler(system, body)
    base = crawling(free, body, driven=True)
    for j, sign in ((body - 1, 1.0), (body, -1.0)):  # the laws the two tethers would follow
        length = base.tethers[j - 1].length
        shifted(profile, length, sign).validate(f"profile (as tethers[{j}]'s law)", length)
    below, above = base.tethers[body - 2].length, base.tethers[body - 1].length
    scales = {f"crawler_{body}": TRANSFER_SCALES["length"], f"crawler_{body}_dot": TRANSFER_SCALES["speed"]}
    for j, tether in enumerate(base.tethers, start=1):
        if tether.length_control == "tension" and j not in (body - 1, body):
            scales |= {f"length_{j}": TRANSFER_SCALES["length"], f"length_{j}_dot": TRANSFER_SCALES["speed"]}
    merged = {name: 1.0 / scale**2 for name, scale in scales.items()} | dict(weights or {})
    designs = []
    for s in np.linspace(*profile.length_range(0.0), stations):
        tethers = list(base.tethers)
        tethers[body - 2] = dataclasses.replace(tethers[body - 2], length=below + s)
        tethers[body - 1] = dataclasses.replace(tethers[body - 1], length=above - s)
        station = Model(dataclasses.replace(base, tethers=tuple(tethers), initial=InitialConditions()))
        lin = linearize(station, equilibrium(station))
        designs.append(lqr(lin, list(inputs), weights=merged, limits=limits).design)
    arrival = max(profile.breakpoints(0.0))
    times = np.linspace(0.0, arrival, knots)
    nominal_system = dataclasses.replace(crawling(passive_system(free), body, profile), initial=InitialConditions())
    nominal = simulate(nominal_system, arrival, t_eval=times, progress=False)
    controller = TransferLQRController(Model(base), body, profile, np.linspace(*profile.length_range(0.0), stations), designs)
    controller.set_nominal(nominal)
    return controller


TRANSFER_SCALES = {"length": 500.0, "speed": 1.0}  # m, m/s: transfer_lqr's Bryson scales of lengths and s


class TransferLQRController(ContinuousController):
    """The law of :func:`transfer_lqr`, integrated inside the simulator's DAE.

    Attributes
    ----------
    model : Model
        The plant it is designed for (the crawler driven): simulate this model.
    body : int
        The crawler.
    profile : LengthProfile
        s_ref(t) [m].
    distances : numpy.ndarray
        The stations' s [m].
    designs : list of LQRDesign
        The gains at the stations.
    nominal : SimulationResult
        The nominal transfer (reels locked) whose librations are the reference.
    """

    def __init__(self, model: Model, body: int, profile: LengthProfile, distances: np.ndarray, designs: list):
        self.model, self.body, self.profile, self.distances, self.designs = model, body, profile, distances, designs
        self.input_names = designs[0].lin.input_names
        crawler = model.coordinate_names.index(f"crawler_{body}")
        self._slots = (model.n_q + crawler, self.input_names.index(f"drive_{body}"))
        self._mass = model.system.bodies[body - 1].mass
        references = []
        for s, design in zip(distances, designs, strict=True):
            x0 = design.lin.state.copy()
            x0[crawler] = s  # each station's own coordinate starts at its s
            references.append(x0)
        self._references = np.array(references)
        names = model.state_names
        self._angles = [k for k, name in enumerate(names) if name.removesuffix("_dot").split("_")[0] in ("theta", "phi")]

    def set_nominal(self, nominal: SimulationResult) -> None:
        """Take the libration reference from ``nominal`` (at its output times), ending at rest."""
        self.nominal = nominal
        names = self.model.state_names
        start = self.designs[0].lin.state[self._angles]
        table = np.column_stack([nominal[names[k]] for k in self._angles]) - start
        table[-1] = 0.0  # rest after the transfer
        self._times, self._librations = nominal.t, table

    def structure(self) -> tuple:
        sizes = (len(self.distances), len(self._times), self.designs[0].K.shape)
        return ("transfer_lqr", self.input_names, sizes, self.profile.kind, len(self.profile.parameter_values()))

    def parameters(self) -> np.ndarray:
        first = self.designs[0]
        return np.concatenate(
            [
                self.distances,
                self._references.ravel(),
                np.concatenate([d.lin.inputs for d in self.designs]),
                np.concatenate([d.K.ravel(order="F") for d in self.designs]),
                first.low,
                first.high,
                [self._mass],
                self._times,
                self._librations.ravel(),
                self.profile.parameter_values(),
            ]
        )

    def law(self, model: Model, x: ca.SX, t: ca.SX, p: ca.SX) -> ca.SX:
        n_stations, n_knots, (m, n), n_angles = len(self.distances), len(self._times), self.designs[0].K.shape, len(self._angles)
        sizes = (n_stations, n_stations * n, n_stations * m, n_stations * m * n, m, m, 1, n_knots, n_knots * n_angles)
        parts, start = [], 0
        for size in sizes:
            parts.append(p[start : start + size])
            start += size
        distances, references, nominal, gains, low, high, mass, times, librations = parts
        s_ref = type(self.profile).symbolic(t, 0.0, p[start:])
        s_dot = ca.jacobian(s_ref, t)
        x_ref, u_ref, gain = ca.SX.zeros(n), ca.SX.zeros(m), ca.SX.zeros(m, n)
        for i in range(n_stations):  # hat functions: linear interpolation in s_ref
            weight = _hat(s_ref, distances, i)
            x_ref += weight * references[i * n : (i + 1) * n]
            u_ref += weight * nominal[i * m : (i + 1) * m]
            gain += weight * ca.reshape(gains[i * m * n : (i + 1) * m * n], m, n)
        angles = ca.SX.zeros(n_angles)
        for k in range(n_knots):  # linear interpolation in t; zero after the last knot
            angles += _hat(t, times, k) * librations[k * n_angles : (k + 1) * n_angles]
        x_ref[self._angles] += angles
        velocity, drive = self._slots
        x_ref[velocity] += s_dot
        u_ref[drive] += mass * ca.jacobian(s_dot, t)
        return ca.fmin(ca.fmax(u_ref - ca.mtimes(gain, x - x_ref), low), high)


def _hat(value: ca.SX, knots: ca.SX, k: int) -> ca.SX:
    """The k-th piecewise-linear hat function over evenly spaced ``knots`` at ``value``."""
    return ca.fmax(0.0, 1.0 - ca.fabs(value - knots[k]) / (knots[1] - knots[0]))
