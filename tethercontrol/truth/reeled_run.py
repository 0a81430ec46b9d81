"""``simulate_beads`` of a system with reeled tethers (a length law or a reel tension input): the
chain of ``reeling.py`` integrated between configuration checks, beads born and absorbed at them;
``reeled_plant.ReeledPlant`` puts it in a sampled loop (``thrust.py``).

The checks are at the output times (and samples) and, for a law, between them often enough that
lambda moves at most L0 / ``CHECKS_PER_PIECE`` from one to the next, so it stays near
[ABSORPTION L0, BIRTH L0]. Each piece between checks is one call of the run's integrator
(``truth.result.integration_options``: Verlet undamped, CVODES BDF damped) on CasADi's code of
``reel_function``, compiled once per node count and laws. The start is the design model's initial
state at t = 0 (as ``tc.simulate``), each bead at its material point; a material point of a reeled
tether moves along it as well, at s' = (alpha - s) l' / l (docs/model.md), a stowed bead with its
deployer.

The result is a ``BeadResult`` whose stretches are the chord minus l(t),
whose tension points are those of the segment holding each s = x / l(t), with ``beads_out_j`` (the
beads paid out) and the chain's ``angular_momentum_x|y|z`` in ``signals``; its slack events and
snap loads are those seen at the output times and, through the integrators' slack margins,
between them (``truth.slack``; a segment on the reel is neither slack nor taut), their peaks not
refined between outputs.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.model.tether_templates import TENSION_POINTS
from tethercontrol.sim.result import SimulationError
from tethercontrol.sim.simulator import _output_times, _setup
from tethercontrol.truth.chain import beads_per_tether, supported
from tethercontrol.truth.crawlers import check_crawlers, crawler_signals
from tethercontrol.truth.explicit import VERLET_STABILITY, verlet
from tethercontrol.truth.frames import chord_coordinates, orbit_state, to_inertial
from tethercontrol.truth.integration import RightHandSide, integrate
from tethercontrol.truth.loads import digest
from tethercontrol.truth.reeled_chain import ReeledChain
from tethercontrol.truth.reeling import ABSORPTION, BIRTH, CHECKS_PER_PIECE, reel_function, reel_parameters
from tethercontrol.truth.result import BeadResult, check_axial_resolution, integration_options
from tethercontrol.truth.slack import slack_events, slack_history

LAW_SAMPLES = 4001  # where the laws' largest rate is looked for


def initial_state(model, reeled: ReeledChain, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The inertial state at t = 0 for the design model's (q, q'): each paid-out bead at its material
    point s, moving at the point's rate along q' and along the tether (s' = (alpha - s) l' / l); a
    body or a stowed bead at its body's point, moving with it."""
    qs, dq = ca.MX.sym("q", model.n_q), ca.MX.sym("qdot", model.n_q)
    t, s, ds = ca.MX.sym("t"), ca.MX.sym("s"), ca.MX.sym("s_dot")
    point = model.functions.tether_point(qs, t, s, model.p)
    rate = ca.Function("rate", [qs, t, s, dq, ds], [point, ca.jtimes(point, ca.vertcat(qs, t, s), ca.vertcat(dq, 1.0, ds))])
    rho, rho_dot = np.zeros((reeled.n_nodes, 3)), np.zeros((reeled.n_nodes, 3))
    system = reeled.system
    for j, tether in enumerate(system.tethers):
        low, high = reeled.body_nodes[j], reeled.body_nodes[j + 1]
        reels = reeled.of_tether(j)
        nodes = [low, *range(low + 1, high), high]
        # the stowed beads sit at their deployer's end
        below, above = (sum(reel.stowed for reel in reels if reel.lower is side) for side in (True, False))
        s_values = np.concatenate([[0.0] * below, np.linspace(0.0, 1.0, reeled.beads[j] + 2), [1.0] * above])
        stowed = {node for reel in reels for node in reel.nodes[: reel.stowed]}
        rate_of_l = _length_rate(model, tether, j, qdot) if reels else 0.0
        alpha = tether.reel_alpha
        for node, s_k in zip(nodes, s_values, strict=True):
            material = 0 < s_k < 1 and node not in stowed
            s_rate = (alpha - s_k) * rate_of_l / tether.length if material else 0.0
            r, v = rate(q, 0.0, s_k, qdot, s_rate)
            rho[node], rho_dot[node] = np.array(r)[:, j], np.array(v)[:, j]
    position, velocity = orbit_state(system.orbit)
    r, v = to_inertial(reeled.masses, rho, rho_dot, position, velocity)
    return np.concatenate([r.ravel(), v.ravel()])


def _length_rate(model, tether, j: int, qdot: np.ndarray) -> float:
    """l' [m/s] of tether j (0-based) at t = 0: its law's, its length coordinate's rate, or +- a
    driven crawler's (below it, above it)."""
    if tether.profile is not None:
        return float(tether.profile.evaluate(0.0, tether.length)[1][0])
    for crawler in model.system.crawlers:
        if j + 1 in (crawler.below, crawler.above):
            rate = float(qdot[model.coordinate_names.index(f"crawler_{crawler.body}")])
            return rate if j + 1 == crawler.below else -rate
    return float(qdot[model.coordinate_names.index(f"length_{j + 1}")])


def check_times(reeled: ReeledChain, grid: np.ndarray) -> np.ndarray:
    """The times of ``grid`` and, between them, enough checks that no law moves more than L0 /
    CHECKS_PER_PIECE from one check to the next (its largest rate over LAW_SAMPLES times). A reel
    on a tension input is checked at the grid's times only."""
    longest = np.inf
    for reel in reeled.reels:
        if reel.profile is None:
            continue
        rates = reel.law.map(LAW_SAMPLES)(np.linspace(float(grid[0]), float(grid[-1]), LAW_SAMPLES))[1]
        fastest = float(np.max(np.abs(np.array(rates))))
        if fastest > 0.0:
            longest = min(longest, reel.piece / (CHECKS_PER_PIECE * fastest))
    spans = np.diff(grid)
    pieces = np.maximum(np.ceil(spans / longest), 1).astype(int) if np.isfinite(longest) else np.ones(len(spans), int)
    inside = [np.linspace(a, b, k + 1)[1:-1] for a, b, k in zip(grid[:-1], grid[1:], pieces, strict=True)]
    return np.unique(np.concatenate([grid, *inside]))


def reconfigure(reeled: ReeledChain, x: np.ndarray) -> str:
    """Bear or absorb beads where a reel segment has left [ABSORPTION L0, BIRTH L0] (in place in x,
    at the reels' current lengths; module docstring of ``reeling``); "" or why it cannot (a reel
    on a tension input that has paid out every bead it was given)."""
    n = reeled.n_nodes
    r, v = x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3)
    for reel in reeled.reels:
        reel_length = reel.reel_length
        d, first = reel.deployer, reel.first
        if reel_length > BIRTH * reel.piece:
            if not reel.stowed:
                return f"tether {reel.tether + 1}'s reel has paid out all {len(reel.nodes)} beads it was given"
            born = reel.nodes[reel.stowed - 1]
            f = (reel_length - reel.piece) / reel_length  # the new bead's place from the deployer, unstretched
            # the material there: the chord's point, moving with the nodes and paid out along the chord
            paid = (1.0 - f) * reel.rate / reel_length * (r[first] - r[d])
            r[born], v[born] = r[d] + f * (r[first] - r[d]), v[d] + f * (v[first] - v[d]) + paid
            reel.stowed -= 1
            masses, _ = reeled.configuration()
            v[d] -= masses[born] * paid / masses[d]  # its momentum from the deployer's: the chain's is kept
        elif reel_length < ABSORPTION * reel.piece and reel.out:
            masses, _ = reeled.configuration()
            following = reel.nodes[reel.stowed + 1] if reel.out > 1 else reel.far
            to_deployer, to_following = 0.5 * reel.density * reel.piece, 0.5 * reel.density * reel_length
            v[d] = (masses[d] * v[d] + to_deployer * v[first]) / (masses[d] + to_deployer)
            v[following] = (masses[following] * v[following] + to_following * v[first]) / (masses[following] + to_following)
            reel.stowed += 1
        for stowed in reel.nodes[: reel.stowed]:  # on the reel: with the deployer
            r[stowed], v[stowed] = r[d], v[d]
    return ""


def segment_tensions(reeled: ReeledChain, x: np.ndarray, tensions: np.ndarray) -> np.ndarray:
    """Every segment's tension [N] at the state x by ``reel_function``'s law, at the reels' current
    lengths: EA (e + c e') where the segment is out of the reel, taut and pulling (e' leaving a law's
    payout out), a reel's on a tension input its input and a grip's its pair (``tensions``: the
    reels' inputs, ``ReeledChain.update``'s)."""
    _, rest = reeled.configuration()
    active = reeled.active_segments()
    n = reeled.n_nodes
    r, v = x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3)
    d, d_dot = r[1:] - r[:-1], v[1:] - v[:-1]
    length = np.where(active, np.linalg.norm(d, axis=1), 1.0)
    rest_rate = np.zeros(reeled.n_segments)
    for reel in reeled.reels:
        if reel.profile is not None:
            rest_rate[reel.reel_segment] = reel.rate
    strain = length / rest - 1.0
    pull = reeled.stiffness * (
        strain + reeled.damping * (np.sum(d * d_dot, axis=1) / (length * rest) - length * rest_rate / rest**2)
    )
    out = np.where(active & (strain > 0.0) & (pull > 0.0), pull, 0.0)
    tensioned = len(reeled.tension_reels)
    for reel, u in zip(reeled.tension_reels, tensions[:tensioned], strict=True):
        out[reel.reel_segment] = max(float(u), 0.0)
    for (below, above), drive in zip(reeled.grips, tensions[tensioned:], strict=True):  # at the split the update set
        pull = below.stiffness * (float(np.linalg.norm(r[below.first] - r[below.deployer])) / below.reel_length - 1.0)
        out[below.reel_segment], out[above.reel_segment] = max(pull, 0.0), max(pull + float(drive), 0.0)
    return out


class ReeledRecord:
    """The reeled chain's samples: times, states, masses, rest lengths, active segments, segment
    tensions, and beads out and l' [m/s] per reel, appended by :func:`advance`; ``least``: every
    segment's least slack margin since the last sample (``integration.Run.least_strain``), one row
    per interval between samples in ``rows["least"]``."""

    def __init__(self, reeled: ReeledChain, x: np.ndarray, tensions: np.ndarray):
        names = ("times", "states", "masses", "rest", "active", "tensions", "out", "rates", "least")
        self.rows: dict[str, list] = {name: [] for name in names}
        self.steps = 0
        self.least = np.full(reeled.n_segments, np.inf)
        self.add(reeled, 0.0, x, tensions)

    def watched(self, margins: np.ndarray | None) -> None:
        """Fold the least slack margins of an integration (intervals x segments) into :attr:`least`."""
        if margins is not None and len(margins):
            self.least = np.fmin(self.least, np.fmin.reduce(margins, axis=0))  # NaN: not watched

    def add(self, reeled: ReeledChain, t: float, x: np.ndarray, tensions: np.ndarray) -> None:
        """The sample at ``t`` [s] of state x, the reels on tension inputs holding ``tensions`` [N]."""
        if self.rows["times"]:
            self.rows["least"].append(self.least)
            self.least = np.full(reeled.n_segments, np.inf)
        masses, rest = reeled.configuration()
        values = (t, x.copy(), masses, rest, reeled.active_segments(), segment_tensions(reeled, x, tensions),
                  [reel.out for reel in reeled.reels], [reel.rate for reel in reeled.reels])  # fmt: skip
        for name, value in zip(self.rows, values, strict=False):  # "least" appended above
            self.rows[name].append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.array(values) for name, values in self.rows.items()}


def advance(reeled: ReeledChain, x: np.ndarray, grid: np.ndarray, inputs: np.ndarray, tension_at, record: ReeledRecord,
            kept: set, lagged: bool = False) -> tuple[np.ndarray, str]:  # fmt: skip
    """From x at ``grid[0]`` through ``grid`` [s] under the ``inputs`` of :func:`reel_function` (thrust,
    3 per body [N], then the reel tensions [N]; ``lagged``: their actuators' laws), the reels'
    tensions at t being ``tension_at(t)``, by ``reeled.integration`` (Verlet, or CVODES for a damped
    chain); the configuration checked at the grid's times and between them (:func:`check_times`),
    the times in ``kept`` recorded; (state at the end, "" or why it stopped)."""
    rhs = reeled_right_hand_side(reeled, lagged)
    rate, integration = reeled.highest_rate(), reeled.integration
    checks = check_times(reeled, grid)
    for t_a, t_b in zip(checks[:-1], checks[1:], strict=True):
        reeled.update(float(t_a), x, tension_at(float(t_a)))
        p = np.concatenate([reeled_parameters(reeled), inputs])
        if integration["method"] == "verlet":
            watch = np.full((1, reeled.n_segments), np.inf)
            states, reached = verlet(rhs.name, rhs.key, rhs.build, x, p, np.array([t_a, t_b]), rate, watch=watch)
            record.watched(watch)
            record.steps += int(np.ceil((t_b - t_a) / (VERLET_STABILITY * 2.0 / rate)))
            if reached < 1:
                return x, f"Verlet: the state is not finite after t = {t_a:.6g} s"
            x = states[0]
        else:
            run = integrate(reeled.as_chain(), x, np.array([t_a, t_b]), p, **integration, right_hand_side=rhs)
            record.watched(run.least_strain)
            record.steps += run.stats["steps"]
            if run.status == "failed":
                return x, run.message
            x = run.states[-1]
        reeled.update(float(t_b), x, tension_at(float(t_b)))
        why = reconfigure(reeled, x)
        if why:
            return x, f"at t = {t_b:.6g} s {why}"
        if float(t_b) in kept:
            record.add(reeled, float(t_b), x, tension_at(float(t_b)))
    return x, ""


def reeled_right_hand_side(reeled: ReeledChain, lagged: bool = False) -> RightHandSide:
    """The right-hand side of ``reeled``'s chain (``reel_function``: its reels, grips, perturbations
    and load; ``lagged``: the inputs through their actuators' laws), compiled once per its key."""
    body_nodes, key = reel_key(reeled)
    air, load = reeled.as_chain().air_points, reeled.load
    grips = reeled.grip_indices
    function = reel_function(reeled.n_nodes, body_nodes, key, lagged, air, load, tuple(int(j) + 1 for j in reeled.owner), grips)
    name = ("beads_reeled", reeled.n_nodes, body_nodes, key, lagged, air, grips) + (
        (digest(function),) if load is not None else ()
    )
    return RightHandSide("tc_beads_reeled", name, lambda: function)


def reel_key(reeled: ReeledChain) -> tuple[tuple[int, ...], tuple]:
    """``reel_function``'s body nodes and reels for ``reeled``, in its arguments' order."""
    key = tuple((r.deployer, r.profile, r.initial_length, r.density, r.stiffness) for r in reeled.reels)
    return tuple(int(k) for k in reeled.body_nodes), key


def reeled_parameters(reeled: ReeledChain) -> np.ndarray:
    """``reel_function``'s p at the current configuration: the chain's (its perturbations' too), then
    the reels'."""
    chain = reeled.current_chain()
    base = chain.parameters(reeled.damping, perturbed=bool(chain.air_points))
    return np.concatenate([base, reel_parameters(reeled.reels, reeled.n_nodes, reeled.n_segments)])


def reeled_result(reeled: ReeledChain, recorded: ReeledRecord, message: str, wall_time: float) -> BeadResult:
    """The BeadResult of a reeled run (module docstring); ``message`` "" when it completed."""
    record = recorded.arrays()
    status = "failed" if message else "completed"
    stats = {"steps": recorded.steps, "residual_evaluations": recorded.steps, "integrator_calls": len(record["times"]),
             "wall_time": wall_time}  # fmt: skip
    system, t, n = reeled.system, record["times"], reeled.n_nodes
    count = len(t)
    r, v = record["states"][:, : 3 * n].reshape(count, n, 3), record["states"][:, 3 * n :].reshape(count, n, 3)
    columns = [chord_coordinates(record["masses"][k], reeled.body_nodes, r[k : k + 1], v[k : k + 1]) for k in range(count)]
    theta, phi, theta_dot, phi_dot, chord = (np.vstack([c[i] for c in columns]) for i in range(5))
    theta = np.unwrap(theta, axis=0)
    active, tension = record["active"], record["tensions"]
    lengths = np.stack([np.sum(np.where(active[:, reeled.owner == j], record["rest"][:, reeled.owner == j], 0.0), axis=1)
                        for j in range(system.n_tethers)], axis=1)  # fmt: skip
    points = _tension_points(reeled, record["rest"], active, tension, lengths)
    momentum = np.einsum("sn,snk->sk", record["masses"], np.cross(r, v))
    signals = {f"angular_momentum_{a}": momentum[:, k] for k, a in enumerate("xyz")}
    signals |= {f"beads_out_{j + 1}": paid.astype(float) for j, paid in per_tether(reeled, record["out"], 1).items()}
    rates = per_tether(reeled, record["rates"])
    signals |= crawler_signals(system, reeled.owner, active, tension, lengths, rates)
    names = tuple(f"{kind}_{j}" for j in range(1, system.n_tethers + 1) for kind in ("theta", "phi"))
    q = np.stack([theta, phi], axis=-1).reshape(count, -1)
    qdot = np.stack([theta_dot, phi_dot], axis=-1).reshape(count, -1)
    chain = reeled.as_chain()
    least = record["least"].reshape(count - 1, reeled.n_segments)
    phases = slack_history(chain, t, np.where(active, tension, np.nan), least)
    snaps = [{key: value for key, value in phase.items() if key != "peak_sample"} for phase in phases if "taut_at" in phase]
    return BeadResult(
        system, t, q, qdot, names, lengths, chord - lengths, points, None, np.zeros((count, 0)), (), status, message,
        slack_events(phases), stats, signals, np.zeros(0), chain=chain, positions=r, velocities=v, segment_tension=tension,
        snap_loads=snaps,
    )  # fmt: skip


def _tension_points(reeled: ReeledChain, rest, active, tension, lengths) -> np.ndarray:
    """(samples, tethers, 21): at s = 0, 0.05, ..., 1 of every tether the tension of the active
    segment that holds the unstretched point s l(t) (the upper one at a node, the last at s = 1)."""
    s = np.linspace(0.0, 1.0, TENSION_POINTS)
    out = np.zeros((len(rest), reeled.system.n_tethers, TENSION_POINTS))
    for j in range(reeled.system.n_tethers):
        own = np.flatnonzero(reeled.owner == j)
        for k in range(len(rest)):
            segments = own[active[k, own]]
            ends = np.cumsum(rest[k, segments])
            which = np.minimum(np.searchsorted(ends, s * lengths[k, j], side="right"), len(segments) - 1)
            out[k, j] = tension[k, segments[which]]
    return out


def per_tether(reeled: ReeledChain, values: np.ndarray, joint: float = 0.0) -> dict[int, np.ndarray]:
    """Each reeled tether's (0-based) sum of its reels' columns of ``values`` (samples x reels): its
    l' from the reels' rates, its beads out from theirs, plus ``joint`` where two reels share it (the
    bead that joins their sides)."""
    columns = {}
    for k, reel in enumerate(reeled.reels):
        columns.setdefault(reel.tether, []).append(values[:, k])
    return {j: sum(parts) + (joint if len(parts) == 2 else 0.0) for j, parts in columns.items()}


def reel_inputs(model: Model, reeled: ReeledChain, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(thrust, the reels' inputs) [N] of the design model's input vector ``u`` (its order): 3 per
    body; then one per reel on a tension input, then each driven crawler's drive."""
    names = model.input_names
    thrust = [u[names.index(f"thrust_{i}_{a}")] for i in range(1, model.system.n_bodies + 1) for a in "xyz"]
    reels = [u[names.index(f"tension_{r.tether + 1}")] for r in reeled.tension_reels]
    drives = [u[names.index(f"drive_{c.body}")] for c in model.system.crawlers if c.driven]
    return np.array(thrust, float), np.array(reels + drives, float)


def prepared_reels(model: Model, duration: float, beads, initial, damped, unused: dict):
    """(reeled chain, its state at t = 0, the design model's start): the checked start of a reeled run."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError("duration", f"must be a positive number of seconds (got {duration!r})")
    system = model.system
    supported(system, reeling=True)
    setup = _setup(model, initial, None, damped)
    check_crawlers(system, dict(zip(model.coordinate_names, setup.x0[: model.n_q], strict=True)))
    integration = integration_options(unused.get("method"), unused.get("rtol"), unused.get("atol"), setup.damping)
    reeled = ReeledChain(system, beads_per_tether(system, beads))
    reeled.damping, reeled.integration, reeled.load = setup.damping, integration, unused.get("load")
    check_axial_resolution(reeled.as_chain(), duration, reeled.highest_rate())
    n = model.n_q
    x = initial_state(model, reeled, setup.x0[:n], setup.x0[n:])
    reeled.update(0.0, x, reel_inputs(model, reeled, setup.inputs)[1])  # a tension reel holds its input from the start
    return reeled, x, setup


def simulate_reeled(model: Model, duration: float, beads, initial=None, *, t_eval=None, damped=None, **unused) -> BeadResult:
    """``simulate_beads`` of a system with reeled tethers (module docstring): the same arguments, the
    inputs held at the stationkeeping equilibrium's (a reel on a tension input at its tension);
    ``unused`` are the options the reeled chain has no use for (refused when given: ``method`` other
    than "verlet", ``rtol``, ``atol``, ``load``)."""
    reeled, x, setup = prepared_reels(model, duration, beads, initial, damped, unused)
    outputs = _output_times(duration, t_eval)
    thrust, tensions = reel_inputs(model, reeled, setup.inputs)
    start, record = time.perf_counter(), ReeledRecord(reeled, x, tensions)
    _, message = advance(
        reeled, x, outputs, np.concatenate([thrust, tensions]), lambda t: tensions, record, set(outputs.tolist())
    )
    result = reeled_result(reeled, record, message, time.perf_counter() - start)
    if message:
        raise SimulationError(f"{model.system.name} (beads): {message}", result)
    return result
