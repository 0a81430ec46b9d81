"""The tension of a rigid tether: the constraint force that holds its length.

A tether with no elastic modes has no strain, so its tension is the force that keeps its length at
the prescribed value (fixed, or a length law). That force is the generalised force conjugate to the
length: make the length a coordinate (``length_control = "tension"``) in an otherwise identical
structure, evaluate that structure's length row of the residual R = M q'' - f on the actual motion
(the length and its rates following their law), and the reel tension u that R + u = 0 needs there is
the constraint force. With the material paid out at the lower end (alpha = 1) it is the tension at
s = 0, at the upper end (alpha = 0) the tension at s = 1; a fixed tether has no material flux, so both
ends follow exactly. For a tether whose length changes, only the end that pays it out is exact (the
other end's flux would differ). A reel-controlled rigid tether's length is already a coordinate: its
tension there is u_j - R_l (R_l its own length row), the reel input wherever the motion satisfies that
row, and each side's tension under a driven crawler, whose motion does not (:func:`_reel_tension`).
The other end then takes the same value (exact for a massless link). Between the ends the
tension is interpolated linearly (exact for a massless link; for a massive rigid tether the profile
along it is a quadratic through the same end values).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from tethercontrol.model.tether_templates import TENSION_POINTS
from tethercontrol.system.parameters import Structure

ENDS = {"lower": 1.0, "upper": 0.0}  # the alpha that pays the material out at that end


def rigid_tethers(structure: Structure) -> list[int]:
    """0-based indices of the tethers without elastic modes."""
    return [j for j, spec in enumerate(structure.tethers) if spec.longitudinal + spec.in_plane + spec.out_of_plane == 0]


def _converted(structure: Structure, end: str) -> list[int]:
    """Rigid tethers whose tension at ``end`` follows from a length coordinate paid out there."""
    alpha = ENDS[end]
    return [j for j in rigid_tethers(structure) if structure.tethers[j].length_control == "fixed" or (
        structure.tethers[j].length_control == "prescribed" and structure.tethers[j].alpha == alpha)]  # fmt: skip


def tether_tension(functions, functions_of) -> ca.MX:
    """tethers x 21 [N], MX in the assembly's symbols (q, v, a, u, t, c, p): the strain tension of
    every elastic tether, the constraint force of every rigid one (module docstring). ``functions``
    are the model Functions of the structure, ``functions_of(structure, parameter_names)`` gives
    those of another structure (the one with the rigid lengths as coordinates)."""
    assembly = functions.assembly
    structure = assembly.structure
    sym = assembly.symbols
    rows = [assembly.tension[j, :] for j in range(structure.n_tethers)]
    rigid = rigid_tethers(structure)
    if not rigid:
        return assembly.tension
    lengths = assembly.lengths
    rate = ca.jtimes(lengths, ca.vertcat(sym["q"], sym["t"]), ca.vertcat(sym["v"], 1.0))
    acceleration = ca.jtimes(rate, ca.vertcat(sym["q"], sym["v"], sym["t"]), ca.vertcat(sym["v"], sym["a"], 1.0))
    end_values = {}
    for end, alpha in ENDS.items():
        converted = _converted(structure, end)
        if not converted:
            continue
        tethers = tuple(
            dataclasses.replace(spec, length_control="tension", alpha=alpha, profile_kind=None, profile_size=0)
            if j in converted
            else spec
            for j, spec in enumerate(structure.tethers)
        )
        extended = dataclasses.replace(structure, tethers=tethers)
        names = tuple(
            n for n in functions.parameter_names if not any(n.startswith(f"tethers[{j + 1}].profile.") for j in converted)
        )
        other = functions_of(extended, names)
        inserted = {j: other.assembly.offsets[j] + 2 for j in converted}
        q_ext, v_ext, a_ext = (
            _insert(sym[k], structure, converted, values) for k, values in (("q", lengths), ("v", rate), ("a", acceleration))
        )
        u_ext = _extended_inputs(sym["u"], assembly.tension_tethers, other.assembly.tension_tethers)
        p_ext = sym["p"][[functions.parameter_names.index(n) for n in names]]
        residual = other.residual(q_ext, v_ext, a_ext, u_ext, sym["t"], sym["c"], p_ext)
        for j in converted:
            end_values[(j, end)] = -residual[int(inserted[j])]
    reel = dict(zip(assembly.tension_tethers, range(len(assembly.tension_tethers)), strict=True))
    grid = ca.DM(np.linspace(0.0, 1.0, TENSION_POINTS)).T
    for j in rigid:
        if j + 1 in reel:
            lower = upper = _reel_tension(assembly, j, sym["u"][reel[j + 1]])
        else:
            lower = end_values.get((j, "lower"), end_values.get((j, "upper")))
            upper = end_values.get((j, "upper"), lower)
        rows[j] = lower + (upper - lower) * grid
    return ca.vertcat(*rows)


def _reel_tension(assembly, tether: int, reel_input: ca.MX) -> ca.MX:
    """The tension [N] at the paying-out end of the reel-controlled rigid tether ``tether`` (0-based):
    u_j - R_l, the reel force that the length row l_j of the residual R = M q'' - f + (reel inputs)
    needs on the actual motion. Where the motion satisfies that row (a reel) R_l = 0 and this is u_j.
    A driven crawler's model (crawlers.py) evaluates this structure on a motion constrained to
    l_j + l_{j+1} = const, with the drive's bookkeeping input u_j = -F, 0 above; its rows are not zero
    but equal, R_l_j = R_l_{j+1} = -lambda (the grip), and this gives T_j = lambda - F below,
    T_{j+1} = lambda above: T_{j+1} - T_j = F, the jump the drive makes across the crawler."""
    return reel_input - assembly.residual[int(assembly.offsets[tether]) + 2]


def _insert(values: ca.MX, structure: Structure, converted: list[int], lengths: ca.MX) -> ca.MX:
    """A coordinate-like vector of the structure with a length entry inserted after phi of every
    converted tether (taking that tether's entry of ``lengths``)."""
    parts, start = [], 0
    offset = 0
    for j, spec in enumerate(structure.tethers):
        end = offset + spec.n_coordinates
        if j in converted:
            parts += [values[start : offset + 2], lengths[j]]
            start = offset + 2
        offset = end
    parts.append(values[start:])
    return ca.vertcat(*parts)


def _extended_inputs(u: ca.MX, tension_tethers: tuple[int, ...], extended_tethers: tuple[int, ...]) -> ca.MX:
    """The extended structure's inputs: its reel tensions (zero for the converted tethers: their
    constraint force is what the residual's length row then shows), then the same thrusts."""
    reels = [u[tension_tethers.index(j)] if j in tension_tethers else ca.MX(0.0) for j in extended_tethers]
    return ca.vertcat(*reels, u[len(tension_tethers) :])
