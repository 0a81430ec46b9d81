"""A reeled bead chain in a sampled loop (``thrust.simulate_beads_controlled``): :class:`ReeledPlant`
starts it (``reeled_run.prepared_reels``), gives the design model's state of its beads (each
paid-out bead at its material coordinate, moving along the tether; a tension reel's length
coordinate fixed at the beads' own), what its sensors read (``sensing.bead_outputs``), a held
interval (``reeled_run.advance``) and the result.
"""

from __future__ import annotations

import time

import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.truth.actuator_law import LAW_PARAMETERS
from tethercontrol.truth.design_state import design_state
from tethercontrol.truth.dynamics import chain_functions, parameter_count
from tethercontrol.truth.reeled_run import (
    ReeledRecord,
    advance,
    prepared_reels,
    reel_inputs,
    reeled_parameters,
    reeled_result,
    reeled_right_hand_side,
    segment_tensions,
)
from tethercontrol.truth.result import BeadResult


class ReeledPlant:
    """A reeled chain in a sampled loop (``thrust.simulate_beads_controlled``): its start
    (:func:`prepared_reels`), the design model's state of its beads (:meth:`design`), a held
    interval (:meth:`advance`) and the result (:meth:`result`)."""

    def __init__(self, model: Model, duration: float, beads, initial, damped, unused: dict):
        self.model = model
        self.reeled, self.x, self.setup = prepared_reels(model, duration, beads, initial, damped, unused)
        self.record = ReeledRecord(self.reeled, self.x, reel_inputs(model, self.reeled, self.setup.inputs)[1])
        self.started = time.perf_counter()

    def design(self, x: np.ndarray, t: float, u: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
        """x = [q; q'] of the design model for the bead state x at ``t`` [s] under the inputs u (the
        design model's order): ``design_state`` with each paid-out bead at its material coordinate,
        moving along the tether, and a tension reel's length coordinate (a driven crawler's distance)
        fixed at the beads' own."""
        reeled, model = self.reeled, self.model
        _, tensions = reel_inputs(model, reeled, u)
        reeled.update(t, x, tensions)
        chain = reeled.current_chain()
        n = reeled.n_nodes
        r, v = x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3)
        s_all, rates, held = [], [], {}
        for j, count in enumerate(reeled.counts):
            reels = reeled.of_tether(j)
            if not reels:
                s_all.append(np.linspace(0.0, 1.0, count + 2))
                rates.append(np.zeros(count + 2))
                continue
            # l, l' [m, m/s] (the update above): one reel's, or two reels' parts together
            length, rate = sum(reel.current for reel in reels), sum(reel.rate for reel in reels)
            alpha = reeled.system.tethers[j].reel_alpha
            s_j, s_dot = np.zeros(count + 2), np.zeros(count + 2)
            s_j[-1] = 1.0
            if len(reels) == 2:  # the bead that joins the two reels' sides: the lower part's end
                joint = reels[0].far - reeled.body_nodes[j]
                s_j[joint] = reels[0].current / length
                s_dot[joint] = (alpha - s_j[joint]) * rate / length
            for reel in reels:
                for k, node in enumerate(reel.nodes):
                    index = node - reeled.body_nodes[j]
                    if k < reel.stowed:
                        s_j[index] = 0.0 if reel.lower else 1.0
                        continue
                    along = (reel.reel_length + (k - reel.stowed) * reel.piece) / length
                    s_j[index] = along if reel.lower else 1.0 - along
                    s_dot[index] = (alpha - s_j[index]) * rate / length
            s_all.append(s_j)
            rates.append(s_dot)
            if reels[0].profile is None and not reels[0].gripped:
                held[model.coordinate_names.index(f"length_{j + 1}")] = (length, rate)
        for below, _ in reeled.grips:  # a driven crawler's distance: what its tether below has grown by
            body = below.tether + 2
            held[model.coordinate_names.index(f"crawler_{body}")] = (below.current - below.initial_length, below.rate)
        return design_state(model, chain, r, v, guess, t=t, s=s_all, s_rate=rates, held=held)

    def sensed(self, x: np.ndarray, u: np.ndarray, t: float) -> dict:
        """What the sensors read at the bead state x, inputs u (the design model's order), time
        ``t`` [s] (``sensing.bead_outputs``): node ``masses``, segment ``tensions`` [N] (a tension
        reel's segment at its input), the ``ends`` (tether, "lower" | "upper") -> the active segment
        there, and each reeled tether's ``lengths`` [m] and ``rates`` [m/s]."""
        reeled = self.reeled
        _, tensions = reel_inputs(self.model, reeled, u)
        reeled.update(t, x, tensions)
        masses, _ = reeled.configuration()
        active = reeled.active_segments()
        ends = {}
        for j in range(reeled.system.n_tethers):
            own = np.flatnonzero((reeled.owner == j) & active)
            ends[j, "lower"], ends[j, "upper"] = int(own[0]), int(own[-1])
        # a tether's l and l' [m, m/s]: its reels' parts together
        reels = {j: reeled.of_tether(j) for j in {reel.tether for reel in reeled.reels}}
        lengths = {j: sum(reel.current for reel in own) for j, own in reels.items()}
        rates = {j: sum(reel.rate for reel in own) for j, own in reels.items()}
        return {"masses": masses, "tensions": segment_tensions(reeled, x, tensions), "ends": ends, "lengths": lengths,
                "rates": rates}  # fmt: skip

    def advance(self, x: np.ndarray, grid: np.ndarray, u: np.ndarray, kept: set, lags=None) -> tuple[np.ndarray, str]:
        """:func:`advance` through ``grid`` under the inputs u (the design model's order) or, with
        ``lags`` (``actuator_law.ActuatorLaws`` over the model's inputs), under the laws u of its
        plan's cut that ``grid`` lies in (``LAW_PARAMETERS`` per input, the model's order)."""
        model, reeled = self.model, self.reeled
        if lags is None:
            thrust, tensions = reel_inputs(model, reeled, u)
            return advance(reeled, x, grid, np.concatenate([thrust, tensions]), lambda t: tensions, self.record, kept)
        laws = np.asarray(u, float).reshape(-1, LAW_PARAMETERS)  # one row per model input
        order = [model.input_names.index(f"thrust_{i}_{a}") for i in range(1, model.system.n_bodies + 1) for a in "xyz"]
        order += [model.input_names.index(f"tension_{r.tether + 1}") for r in reeled.tension_reels]
        order += [model.input_names.index(f"drive_{c.body}") for c in model.system.crawlers if c.driven]

        def tension_at(t: float) -> np.ndarray:
            return reel_inputs(model, reeled, lags.at(np.array([t]))[0])[1]

        return advance(reeled, x, grid, laws[order].ravel(), tension_at, self.record, kept, lagged=True)

    def felt(self, x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """bodies x 3 [m/s^2]: each body's node's acceleration less gravity and J2 at the bead state
        x under the inputs u (the design model's order) at ``t`` [s], inertial components: the
        chain's own right-hand side (its reels' mass in transit included) less ``dynamics``'
        gravity."""
        reeled, n = self.reeled, self.reeled.n_nodes
        thrust, inputs = reel_inputs(self.model, reeled, u)
        reeled.update(t, x, inputs)
        p = np.concatenate([reeled_parameters(reeled), thrust, inputs])
        rate = np.array(reeled_right_hand_side(reeled).build()(t, x, [], p, [])[0]).ravel()
        air = reeled.as_chain().air_points
        gravity = np.array(chain_functions(n, air)["gravity"](x, p[: parameter_count(n, air)])).T
        return (rate[3 * n :].reshape(n, 3) - gravity)[reeled.body_nodes]

    def result(self, message: str) -> BeadResult:
        return reeled_result(self.reeled, self.record, message, time.perf_counter() - self.started)
