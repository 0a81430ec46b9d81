"""Systems derived from a system: every function that takes a :class:`TetheredSystem` and returns
another one, so that what a model, an analysis or a controller builds on can be read in one place.

* :func:`segmented`, :func:`chain`: the paper's segmented tethers and a chain of identical tethers;
* :func:`crawling`: a body that climbs its two tethers (by a law of its travel s(t), or driven);
* :func:`reference_system`: the stationkeeping system whose equilibrium initial states start from;
* :func:`passive_system`: a design's open-loop reference, every reel locked;
* :func:`ocp_system`, :func:`transfer_system`, :func:`without_crawler`: the optimal-control models
  of deployment and of a crawler's transfer.

Every function returns a new validated system and leaves its argument unchanged (systems are
immutable); body and tether indices are 1-based, lengths in m, masses in kg.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Sequence
from dataclasses import replace

from tethercontrol.system.components import Body, Modes, Tether
from tethercontrol.system.definition import Crawler, InitialConditions, TetheredSystem
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.profiles import ConstantSpeed, LengthProfile, PaperEq32, TabulatedProfile
from tethercontrol.system.validation import SystemDefinitionError, require


def segmented(
    system: TetheredSystem,
    tether: int,
    segments: int,
    joint_mass: float = 1.0e-3,
) -> TetheredSystem:
    """Split one tether into equal sub-tethers joined by small masses: the paper's segmented-tether
    model (Tables 2-3), in which the higher tether frequencies appear as the modes of a chain of
    short tethers, each with the mode counts of the original.

    Parameters
    ----------
    system
        The system.
    tether
        The tether to split, 1-based; it must have a fixed length.
    segments
        Number of sub-tethers, >= 1.
    joint_mass
        Mass of each joint [kg].

    Returns
    -------
    TetheredSystem
        ``segments - 1`` more bodies and tethers; initial conditions, sensors, actuators and truth beads dropped (the indices
        moved).
    """
    require(isinstance(segments, int) and segments >= 1, "segments", f"must be an integer >= 1 (got {segments!r})")
    require(1 <= tether <= system.n_tethers, "tether", f"must be in 1..{system.n_tethers} (got {tether})")
    require(joint_mass > 0.0, "joint_mass", f"must be positive (got {joint_mass})")
    original = system.tethers[tether - 1]
    require(original.length_control == "fixed", f"tethers[{tether}].length_control", "only fixed tethers can be segmented")
    piece = replace(original, length=original.length / segments)
    joints = tuple(Body(joint_mass, f"joint {tether}.{k}") for k in range(1, segments))
    bodies = system.bodies[:tether] + joints + system.bodies[tether:]
    tethers = system.tethers[: tether - 1] + (piece,) * segments + system.tethers[tether:]
    # Bodies above the split move up by the joints inserted below them.
    crawlers = tuple(replace(c, body=c.body + segments - 1) if c.body > tether else c for c in system.crawlers)
    return replace(
        system,
        bodies=bodies,
        tethers=tethers,
        initial=InitialConditions(),
        crawlers=crawlers,
        sensors=(),
        truth_beads=(),
        actuators=(),
    )


def chain(
    masses: Sequence[float],
    lengths: Sequence[float],
    density: float,
    axial_stiffness: float,
    orbit: Orbit,
    modes: Modes = Modes(),
    name: str = "system",
    structural_damping_ratio: float = 0.0,
) -> TetheredSystem:
    """A chain of bodies with identical tethers (a convenience for presets and tests).

    Parameters
    ----------
    masses
        Body masses from the lowest up [kg].
    lengths
        Unstretched tether lengths [m], one fewer than ``masses``.
    density
        Tether density [kg/m].
    axial_stiffness
        Tether EA [N].
    orbit
        The orbit.
    modes
        Assumed modes per direction of every tether.
    name
        The system's label.
    structural_damping_ratio
        zeta of the lowest longitudinal mode.

    Returns
    -------
    TetheredSystem
        Fixed-length tethers, deployed from their lower body.
    """
    bodies = tuple(Body(m, f"body {i}") for i, m in enumerate(masses, start=1))
    tethers = tuple(Tether(length, density, axial_stiffness, modes) for length in lengths)
    return TetheredSystem(bodies, tethers, orbit, name=name, structural_damping_ratio=structural_damping_ratio)


def shifted(profile: LengthProfile, offset: float, sign: float) -> LengthProfile:
    """The length law offset + sign * s(t) for a law of s (its "length", from 0): Eq. (32), constant
    speed and tables are linear in their lengths, so the result is the same kind of law."""
    if isinstance(profile, PaperEq32 | ConstantSpeed):
        return dataclasses.replace(profile, final_length=offset + sign * profile.final_length)
    if isinstance(profile, TabulatedProfile):
        rates = None if profile.rates is None else tuple(sign * r for r in profile.rates)
        return dataclasses.replace(profile, lengths=tuple(offset + sign * v for v in profile.lengths), rates=rates)
    raise SystemDefinitionError("crawlers.profile", f"cannot shift a {type(profile).__name__}")


def _check_travel(profile: LengthProfile, below: float, above: float, body: int, where: str) -> None:
    """A law of s keeps the crawler strictly between its neighbours: -below < s(t) < above [m]."""
    if isinstance(profile, TabulatedProfile):
        field, low, high = f"{where}.profile", min(profile.lengths), max(profile.lengths)
        got = f"s from {low:g} to {high:g} m"
    elif isinstance(profile, PaperEq32 | ConstantSpeed):
        field, low, high = f"{where}.profile.distance", min(0.0, profile.final_length), max(0.0, profile.final_length)
        got = f"got {profile.final_length:g}"
    else:
        return
    if not -below < low <= high < above:
        raise SystemDefinitionError(field, f"must keep body {body} between its neighbours, in ({-below:g}, {above:g}) m ({got})")


def crawling(system: TetheredSystem, body: int, profile: LengthProfile | None = None, *, driven: bool = False) -> TetheredSystem:
    """``system`` with body ``body`` (1-based) a crawler: moved by the law ``profile`` of s(t)
    (a PaperEq32 or ConstantSpeed whose final_length is the distance [m], or a TabulatedProfile of s,
    from 0), or
    ``driven`` by its drive force. Its two tethers are set up as the module docstring says."""
    where = f"crawlers[{len(system.crawlers) + 1}]"
    if not (isinstance(body, numbers.Integral) and not isinstance(body, bool) and 2 <= body <= system.n_bodies - 1):
        raise SystemDefinitionError(
            f"{where}.body", f"must be a body with a tether below and above it, 2..{system.n_bodies - 1} (got {body!r})"
        )
    body = int(body)  # numpy's integers too
    below, above = body - 1, body
    for other in system.crawlers:
        if {other.below, other.above} & {below, above}:
            raise SystemDefinitionError(
                f"{where}.body",
                f"body {body} shares a tether with the crawler on body {other.body}: each crawler needs tethers of its own",
            )
    if profile is not None:
        _check_travel(profile, system.tethers[below - 1].length, system.tethers[above - 1].length, body, where)
    tethers = list(system.tethers)
    for j, alpha, sign in ((below, 0.0, 1.0), (above, 1.0, -1.0)):
        tether = tethers[j - 1]
        if driven:
            tethers[j - 1] = dataclasses.replace(tether, length_control="tension", profile=None, alpha=alpha)
        else:
            law = shifted(profile, tether.length, sign)  # type: ignore[arg-type]
            tethers[j - 1] = dataclasses.replace(tether, length_control="prescribed", profile=law, alpha=alpha)
    crawler = Crawler(body, None if driven else profile, driven)
    return dataclasses.replace(system, tethers=tuple(tethers), crawlers=system.crawlers + (crawler,))


def reference_system(system: TetheredSystem) -> TetheredSystem:
    """The stationkeeping version of a system, whose equilibrium initial states start from.

    Parameters
    ----------
    system
        Any system.

    Returns
    -------
    TetheredSystem
        ``system`` with prescribed lengths frozen at their initial value (``length_control =
        "fixed"``), an elliptic orbit replaced by the circular one of the same semi-major axis, and no
        initial conditions or sensors.
    """
    tethers = tuple(
        dataclasses.replace(t, length_control="fixed", profile=None) if t.length_control == "prescribed" else t
        for t in system.tethers
    )
    orbit = (
        system.orbit
        if system.orbit.is_circular
        else Orbit(radius=system.orbit.a, mu=system.orbit.mu, surface_radius=system.orbit.surface_radius)
    )
    crawlers = tuple(c for c in system.crawlers if c.driven)  # a prescribed crawler stands still too
    return dataclasses.replace(system, tethers=tethers, orbit=orbit, initial=InitialConditions(), crawlers=crawlers, sensors=())


def passive_system(system: TetheredSystem) -> TetheredSystem:
    """The open-loop reference of a design: every reel locked at its equilibrium length.

    Parameters
    ----------
    system
        The system.

    Returns
    -------
    TetheredSystem
        ``system`` with each tension-controlled tether a fixed tether of its unstretched length (the
        length the stationkeeping equilibrium keeps), initial values of the locked lengths and their
        rates dropped, and so are the reel sensors and reel actuators of the locked tethers, named "..., reels locked";
        ``system`` itself when it has no reel.
    """
    locked = [j for j, t in enumerate(system.tethers, start=1) if t.length_control == "tension"]
    reels = {f"length_{j}" for j in locked}
    if not reels:
        return system
    tethers = tuple(
        dataclasses.replace(t, length_control="fixed") if t.length_control == "tension" else t for t in system.tethers
    )
    initial = InitialConditions(
        {k: v for k, v in system.initial.q.items() if k.removesuffix("_dot") not in reels},
        {k: v for k, v in system.initial.qdot.items() if k.removesuffix("_dot") not in reels},
    )
    reel_sensors = {f"reel_{kind}_{j}" for j in locked for kind in ("length", "rate")}
    sensors = tuple(s for s in system.sensors if s.name not in reel_sensors)
    actuators = tuple(a for a in system.actuators if a.input not in {f"tension_{j}" for j in locked})
    name = f"{system.name}, reels locked"
    return dataclasses.replace(system, tethers=tethers, initial=initial, sensors=sensors, actuators=actuators, name=name)


def ocp_system(system: TetheredSystem, flexible: bool = False) -> TetheredSystem:
    """The OCP's model of ``system``: every tether length a coordinate, no initial conditions.
    Reduced (default): rigid tethers (mode counts 0), no damping; ``flexible``: the system's own
    modes and structural damping."""
    tethers = tuple(
        dataclasses.replace(spec, length_control="tension", profile=None, modes=spec.modes if flexible else Modes(0, 0, 0))
        for spec in system.tethers
    )
    damping = system.structural_damping_ratio if flexible else 0.0
    return dataclasses.replace(system, tethers=tethers, initial=InitialConditions(), structural_damping_ratio=damping)


def without_crawler(system: TetheredSystem, body: int) -> TetheredSystem:
    """``system`` without a crawler declaration of ``body`` (its tethers keep their lengths at t = 0),
    and without the actuator of its drive."""
    crawlers = tuple(c for c in system.crawlers if c.body != body)
    if len(crawlers) == len(system.crawlers):
        return system
    actuators = tuple(a for a in system.actuators if a.input != f"drive_{body}")
    return dataclasses.replace(system, crawlers=crawlers, actuators=actuators)


def transfer_system(system: TetheredSystem, body: int) -> TetheredSystem:
    """The OCP's system: the tethers of ``body`` on reels with the crawler's alphas (0 below, 1 above),
    independent tethers (no crawler declaration); the OCP model moves them together."""
    driven = crawling(without_crawler(system, body), body, driven=True)
    return without_crawler(driven, body)
