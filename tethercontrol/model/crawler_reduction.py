"""Crawlers: a body that climbs a continuous tether (the elevator of TECS), and general reeling.

A crawler on body k (``system.Crawler``) rides the tether that its tethers j = k - 1 (below) and
j + 1 = k (above) form, anchored at bodies k - 1 and k + 1. After covering s(t) [m] towards body k + 1,
l_j = l_j0 + s and l_{j+1} = l_{j+1,0} - s; the material stays with the anchors (alpha_j = 0: nothing is
paid out at body k - 1; alpha_{j+1} = 1: body k + 1 takes nothing in) and passes through the crawler,
whose mass Eq. (1) keeps constant because both sides are one material.

* Prescribed (a law s(t)): the two tethers carry the complementary length laws l_j0 + s(t) and
  l_{j+1,0} - s(t) (:func:`crawling` builds them), the motion written as two prescribed tethers.
* Driven: s is one coordinate, ``crawler_k``, and the drive force along the tether, ``drive_k`` [N],
  is an input. The model is that of the structure in which both tethers' lengths are coordinates
  (reel-controlled, with those alphas), reduced by the constant map q_full = E q + e0 (e0 holds the
  lengths at t = 0): R = E^T R_full(E q + e0, E q', E q'', U u), whose Jacobians are E^T J E. With
  the drive force F on s and no reel, the length rows' reel inputs are U u = (-F, 0), so the s row
  reads R_full,l_j - R_full,l_{j+1} = F: the generalised force on s.
"""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

from tethercontrol.system.parameters import Structure


def full_structure(structure: Structure) -> Structure:
    """The structure without its crawler couplings: every crawler tether an independent tether."""
    return dataclasses.replace(structure, crawlers=())


class ReducedAssembly:
    """The expressions of a structure with driven crawlers (module docstring), in its own symbols,
    built from the Functions of the full structure (``full``, a ModelFunctions): the same attributes
    as ``assembly.Assembly`` that the model's Functions use."""

    def __init__(self, structure: Structure, full):
        self.structure = structure
        self.full = full
        fa = full.assembly
        self.index = fa.index
        below = {b - 1: b for b in structure.driven_crawlers}  # tether below (1-based) -> body
        above = {b: b for b in structure.driven_crawlers}  # tether above (1-based) -> body
        kept, mapping, slot_of = [], {}, {}
        for j, spec in enumerate(structure.tethers, start=1):
            start = int(fa.offsets[j - 1])
            for local in range(spec.n_coordinates):
                position = start + local
                if local == 2 and spec.length_control == "tension" and j in above:
                    continue  # the tether above a crawler has no length coordinate of its own
                if local == 2 and spec.length_control == "tension" and j in below:
                    slot_of[below[j]] = len(kept)
                mapping[position] = len(kept)
                kept.append(position)
        n_full, n = fa.n_q, len(kept)
        e = np.zeros((n_full, n))
        for position, column in mapping.items():
            e[position, column] = 1.0
        p = ca.MX.sym("p", len(self.index))
        offset = ca.MX.zeros(n_full)
        for body in structure.driven_crawlers:
            lower_slot = int(fa.offsets[body - 2]) + 2
            upper_slot = int(fa.offsets[body - 1]) + 2
            e[upper_slot, slot_of[body]] = -1.0  # l_{j+1} = l_{j+1,0} - s (l_j = l_j0 + s: the kept slot)
            offset[lower_slot] = p[self.index[f"tethers[{body - 1}].length"]]
            offset[upper_slot] = p[self.index[f"tethers[{body}].length"]]
        # The kept slot of the tether below holds s, so its full length is l_j0 + s.
        self.n_q = n
        self.tension_tethers = tuple(j for j in fa.tension_tethers if j not in below and j not in above)
        self.n_u = len(self.tension_tethers) + len(structure.driven_crawlers) + 3 * structure.n_bodies
        self._e, self._offset, self._u = ca.DM(e), offset, ca.DM(self._input_map(fa))
        q, v, a = (ca.MX.sym(name, n) for name in ("q", "v", "a"))
        u, t, c = ca.MX.sym("u", self.n_u), ca.MX.sym("t"), ca.MX.sym("c")
        self.symbols = {"q": q, "v": v, "a": a, "u": u, "t": t, "c": c, "p": p}
        self._full_args = {
            "q": ca.mtimes(self._e, q) + offset,
            "v": ca.mtimes(self._e, v),
            "a": ca.mtimes(self._e, a),
            "u": ca.mtimes(self._u, u),
            "t": t,
            "c": c,
            "p": p,
        }

    def _input_map(self, fa) -> np.ndarray:
        """U: full inputs (every reel, then thrusts) from the reduced (own reels, drives, thrusts)."""
        structure = self.structure
        n_reels_full = len(fa.tension_tethers)
        u = np.zeros((fa.n_u, self.n_u))
        for k, j in enumerate(self.tension_tethers):
            u[fa.tension_tethers.index(j), k] = 1.0
        for k, body in enumerate(structure.driven_crawlers):
            u[fa.tension_tethers.index(body - 1), len(self.tension_tethers) + k] = -1.0  # reel -F below
        thrusts = 3 * structure.n_bodies
        u[n_reels_full:, self.n_u - thrusts :] = np.eye(thrusts)
        return u

    def _call(self, name: str, inputs: tuple[str, ...], index: int | None = None):
        outputs = getattr(self.full, name)(*[self._full_args[k] for k in inputs])
        return outputs if index is None else outputs[index]

    @functools.cached_property
    def residual(self) -> ca.MX:
        return ca.mtimes(self._e.T, self._call("residual", ("q", "v", "a", "u", "t", "c", "p")))

    @functools.cached_property
    def jacobians(self) -> dict[str, ca.MX]:
        dq, dv, du, mass = self._call("residual_jacobians", ("q", "v", "a", "u", "t", "c", "p"))
        e, e_t = self._e, self._e.T
        return {
            "q": ca.mtimes([e_t, dq, e]),
            "v": ca.mtimes([e_t, dv, e]),
            "u": ca.mtimes([e_t, du, self._u]),
            "a": ca.mtimes([e_t, mass, e]),
        }

    @functools.cached_property
    def _energies(self):
        return self._call("energies", ("q", "v", "t", "p"))

    @property
    def kinetic(self) -> ca.MX:
        return self._energies[0]

    @property
    def gravity(self) -> ca.MX:
        return self._energies[1]

    @property
    def elastic(self) -> ca.MX:
        return self._energies[2]

    @functools.cached_property
    def dissipation(self) -> ca.MX:
        return self._call("dissipation", ("q", "v", "t", "p"))

    @functools.cached_property
    def positions(self) -> ca.MX:
        return self._call("body_positions", ("q", "t", "p"))

    @functools.cached_property
    def lengths(self) -> ca.MX:
        return self._call("lengths", ("q", "t", "p"))

    @functools.cached_property
    def masses(self) -> ca.MX:
        return self._call("masses", ("q", "t", "p"))

    @functools.cached_property
    def tension(self) -> ca.MX:
        return self._call("tension", ("q", "t", "p"))

    @functools.cached_property
    def tether_tension(self) -> ca.MX:
        return self._call("tether_tension", ("q", "v", "a", "u", "t", "c", "p"))

    @functools.cached_property
    def orbit(self):
        return self._call("orbit", ("t", "p"))

    @functools.cached_property
    def stretches(self) -> ca.MX:
        # The offset moves only lengths, never the elastic amplitudes the stretches sum.
        return self.full.stretches(ca.mtimes(self._e, self.symbols["q"]))

    def tether_points(self, s: ca.MX) -> ca.MX:
        return self.full.tether_point(self._full_args["q"], self._full_args["t"], s, self._full_args["p"])


def driven_version(structure: Structure, parameter_names: tuple[str, ...]) -> tuple[Structure, tuple[str, ...]]:
    """The same structure with every prescribed crawler driven (its tethers' lengths coordinates), and
    its parameter names (the crawler tethers' profile numbers dropped)."""
    prescribed = [body for body, driven in structure.crawlers if not driven]
    moved = {j for body in prescribed for j in (body - 1, body)}
    tethers = tuple(
        dataclasses.replace(spec, length_control="tension", profile_kind=None, profile_size=0) if j in moved else spec
        for j, spec in enumerate(structure.tethers, start=1)
    )
    crawlers = tuple((body, True) for body, _ in structure.crawlers)
    names = tuple(n for n in parameter_names if not any(n.startswith(f"tethers[{j}].profile.") for j in moved))
    return dataclasses.replace(structure, tethers=tethers, crawlers=crawlers), names


def crawler_drives(functions, functions_of) -> ca.MX:
    """The drive force [N] of every crawler (in the order of ``system.crawlers``), MX in the model's
    symbols (q, v, a, u, t, c, p): a driven crawler's input, and for a prescribed one the force along
    the tether that its law needs, the s row of the driven structure's residual on the actual motion
    (with no drive input, R_s = F there). ``functions_of(structure, names)`` gives the Functions of
    another structure."""
    structure = functions.structure
    assembly = functions.assembly
    sym = assembly.symbols
    if not structure.crawlers:
        return ca.MX(0, 1)
    driven_structure, names = driven_version(structure, functions.parameter_names)
    other = functions_of(driven_structure, names)
    drives = {}
    for k, body in enumerate(structure.driven_crawlers):
        drives[body] = sym["u"][len(assembly.tension_tethers) + k]
    prescribed = [body for body, driven in structure.crawlers if not driven]
    if prescribed:
        lengths = assembly.lengths
        rate = ca.jtimes(lengths, ca.vertcat(sym["q"], sym["t"]), ca.vertcat(sym["v"], 1.0))
        acceleration = ca.jtimes(rate, ca.vertcat(sym["q"], sym["v"], sym["t"]), ca.vertcat(sym["v"], sym["a"], 1.0))
        p_other = sym["p"][[functions.parameter_names.index(n) for n in names]]
        start = {body: p_other[names.index(f"tethers[{body - 1}].length")] for body in prescribed}
        values = {"q": (lengths, start), "v": (rate, None), "a": (acceleration, None)}
        args = {}
        for key, (along, offset) in values.items():
            args[key] = _with_crawler_slots(sym[key], structure, other.assembly, along, offset)
        u_other = _driven_inputs(sym["u"], structure, assembly.tension_tethers)
        residual = other.residual(args["q"], args["v"], args["a"], u_other, sym["t"], sym["c"], p_other)
        coordinates = _crawler_rows(driven_structure)
        for body in prescribed:
            drives[body] = residual[coordinates[body]]
    return ca.vertcat(*[drives[body] for body, _ in structure.crawlers])


def _crawler_rows(structure: Structure) -> dict[int, int]:
    """Row of each crawler's coordinate in a structure whose crawlers are all driven."""
    rows, position = {}, 0
    above = {body for body, _ in structure.crawlers}
    for j, spec in enumerate(structure.tethers, start=1):
        size = spec.n_coordinates - (1 if j in above else 0)
        if j + 1 in above:
            rows[j + 1] = position + 2
        position += size
    return rows


def _with_crawler_slots(values: ca.MX, structure: Structure, other, along: ca.MX, offset) -> ca.MX:
    """A vector of the prescribed-crawler model laid out for the driven one: the crawler slot of every
    prescribed crawler inserted after phi of its tether below (s = l_below - l_below0, or its rates)."""
    prescribed = {body - 1: body for body, driven in structure.crawlers if not driven}
    parts, start, position = [], 0, 0
    for j, spec in enumerate(structure.tethers, start=1):
        if j in prescribed:
            value = along[j - 1] - (offset[prescribed[j]] if offset is not None else 0.0)
            parts += [values[start : position + 2], value]
            start = position + 2
        position += spec.n_coordinates
    parts.append(values[start:])
    return ca.vertcat(*parts)


def _driven_inputs(u: ca.MX, structure: Structure, tension_tethers: tuple[int, ...]) -> ca.MX:
    """The driven structure's inputs from the model's: the same reels, every crawler's drive (a
    driven crawler's own, zero for a prescribed one), the same thrusts."""
    reels = [u[k] for k in range(len(tension_tethers))]
    own = {body: u[len(tension_tethers) + k] for k, body in enumerate(structure.driven_crawlers)}
    drives = [own.get(body, ca.MX(0.0)) for body, _ in structure.crawlers]
    thrusts = u[len(tension_tethers) + len(own) :]
    return ca.vertcat(*reels, *drives, thrusts)
