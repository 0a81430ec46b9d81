"""The paper's systems as functions; the paper's tables and the TECS simulation inputs are data in
``tethercontrol/system/data/paper_tables.json`` (:func:`paper_tables`).

* :func:`tecs` — the tether elevator/crawler system of Fig. 2 / Table 4 (4 bodies, 15 DOF).
* :func:`tecs_deployment` — TECS with tether 2 deployed from 1 km to 10 km by Eq. (32) (Figs. 4-5).
* :func:`tecs_reeled` — TECS with all three lengths reel-controlled (inputs for tension control).
* :func:`table1_three_body` — the three-body system of Table 1 (three length ratios).
* :func:`table2_two_body` — the two-body systems of Table 2 (segmented-tether model).
* :func:`table3_ten_probe` — the 10-probe system of Table 3; the single probe is Table 2's first case.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
import json
import math
from pathlib import Path

from tethercontrol.system.components import Body, Modes, Tether
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.files import load_system
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.system.variants import chain, segmented

TABLE2_ORBIT_RADIUS = 6657.0e3  # m
# Table 1 does not state its orbit; we use Table 2's radius (docs/validation.md discusses the choice).
TABLE1_ORBIT_RADIUS = TABLE2_ORBIT_RADIUS


@functools.cache
def paper_tables() -> dict:
    """The paper's Tables 1-4 and the TECS simulation inputs (Figs. 3-5), transcribed as printed.

    Returns
    -------
    dict
        ``table1_three_body_in_plane``, ``table2_two_body_in_plane``, ``table3_first_ten``,
        ``table4_tecs`` (frequency ratios omega/Omega_c; system data in SI units) and
        ``tecs_simulations`` (initial conditions and the deployment of Figs. 3-5), with ``about``.
    """
    text = importlib.resources.files(__package__).joinpath("data/paper_tables.json").read_text(encoding="utf-8")
    return json.loads(text)


def _figure_initial(name: str) -> dict[str, list[float]]:
    """Initial conditions of a TECS figure, one value per tether (one mode per direction)."""
    initial = paper_tables()["tecs_simulations"][name]["initial"]
    return {key: [v[0] if isinstance(v, list) else v for v in values] for key, values in initial.items()}


def _one_mode_initial(values: dict[str, list[float]]) -> InitialConditions:
    q: dict[str, float] = {}
    for j in range(3):
        for name in ("theta", "phi"):
            q[f"{name}_{j + 1}"] = values[name][j]
        for name in ("xi", "eta", "nu"):
            q[f"{name}_{j + 1}_1"] = values[name][j]
    return InitialConditions(q=q)


def tecs(structural_damping_ratio: float = 0.0, initial: str | None = "fig3") -> TetheredSystem:
    """TECS (Fig. 2): lower platform, station, elevator, upper platform; one mode per direction.

    Parameters
    ----------
    structural_damping_ratio
        zeta of the lowest longitudinal mode; 0.012 is the paper's damped case.
    initial
        ``"fig3"``: the initial conditions of Fig. 3; None: start at the equilibrium.

    Returns
    -------
    TetheredSystem
        Masses 1e4, 3e5, 5e3, 1e4 kg; tethers 10.5, 1 and 9 km of 6 kg/km, EA 61,575.2 N, fixed
        lengths; circular orbit of 6,828 km.
    """
    spec = paper_tables()["table4_tecs"]["system"]
    counts = spec["modes_per_tether"]
    system = chain(
        masses=spec["masses"],
        lengths=spec["lengths"],
        density=spec["density"],
        axial_stiffness=spec["axial_stiffness"],
        orbit=Orbit(radius=spec["orbit_radius"]),
        modes=Modes(counts["longitudinal"], counts["in_plane"], counts["out_of_plane"]),
        name="TECS",
        structural_damping_ratio=structural_damping_ratio,
    )
    names = ["lower platform", "station", "elevator", "upper platform"]
    bodies = tuple(Body(b.mass, n) for b, n in zip(system.bodies, names, strict=False))
    init = _one_mode_initial(_figure_initial("stationkeeping_fig3")) if initial == "fig3" else InitialConditions()
    duration = paper_tables()["tecs_simulations"]["stationkeeping_fig3"]["duration"]
    return TetheredSystem(bodies, system.tethers, system.orbit, "TECS", structural_damping_ratio, init, duration)


def tecs_deployment(initial: str | None = "fig4") -> TetheredSystem:
    """TECS with tether 2 paid out by the station from 1 km to 10 km in 5,600 s by Eq. (32) (Figs. 4-5).

    Parameters
    ----------
    initial
        ``"fig4"``: the initial conditions of Figs. 4-5; None: start at the equilibrium.

    Returns
    -------
    TetheredSystem
        Tether 2 with ``length_control = "prescribed"`` and a :class:`PaperEq32` profile.
    """
    base = tecs(initial=None)
    spec = paper_tables()["tecs_simulations"]["deployment_figs4_5"]
    j = spec["tether"]
    start = spec["initial_length"]
    profile = PaperEq32(final_length=start + spec["delta_length"], duration=spec["duration_T"])
    tethers = list(base.tethers)
    tethers[j - 1] = dataclasses.replace(base.tethers[j - 1], length=start, length_control="prescribed", profile=profile)
    init = _one_mode_initial(_figure_initial("deployment_figs4_5")) if initial == "fig4" else InitialConditions()
    # Simulated: the deployment, then two orbits of about 5,800 s.
    return TetheredSystem(base.bodies, tuple(tethers), base.orbit, "TECS deployment", 0.0, init, spec["duration_T"] + 2 * 5800.0)


def tecs_reeled(initial: str | None = "fig3") -> TetheredSystem:
    """TECS with every tether on a reel at its lower body: the reel tensions are control inputs and
    the lengths degrees of freedom (for tension control and LQR).

    Parameters
    ----------
    initial
        ``"fig3"``: the initial conditions of Fig. 3; None: start at the equilibrium.

    Returns
    -------
    TetheredSystem
        :func:`tecs` with ``length_control = "tension"`` on every tether (inputs ``tension_1`` to
        ``tension_3`` [N]).
    """
    base = tecs(initial=initial)
    tethers = tuple(dataclasses.replace(t, length_control="tension") for t in base.tethers)
    return dataclasses.replace(base, tethers=tethers, name="TECS (reeled)")


def retrieval_two_body(initial_length: float = 2.0e4) -> TetheredSystem:
    """Table 2's first-case bodies and tether (1e5 kg + 500 kg, 5.76 kg/km, EA 2.8e5 N, 6657 km) on a
    reel at the lower body: the retrieval scenario of examples/retrieval.py.

    Parameters
    ----------
    initial_length
        Unstretched tether length at t = 0 [m].

    Returns
    -------
    TetheredSystem
        Two bodies, one tether with ``length_control = "tension"`` (input ``tension_1`` [N]).
    """
    tether = Tether(initial_length, 5.76e-3, 2.8e5, Modes(1, 1, 1), "tension", None, "lower")
    return TetheredSystem(
        (Body(1.0e5, "station"), Body(500.0, "subsatellite")), (tether,), Orbit(radius=TABLE2_ORBIT_RADIUS), "retrieval"
    )


def table1_three_body(ratio: float = 1.0 / 5.0, modes: Modes = Modes(1, 4, 4)) -> TetheredSystem:
    """Table 1's three-body system: masses 1e5, 5000, 1e4 kg; rho 6 kg/km, EA 61,645 N.

    Parameters
    ----------
    ratio
        l1/l2, with l1 + l2 = 10 km (the paper's cases: 1/5, 1/3, 1).
    modes
        Assumed modes per direction (four in-plane modes reproduce the table, docs/validation.md).

    Returns
    -------
    TetheredSystem
        On a 6,657 km circular orbit (Table 2's; Table 1 does not state its orbit).
    """
    l1 = 1.0e4 * ratio / (1.0 + ratio)
    return chain(
        [1.0e5, 5000.0, 1.0e4],
        [l1, 1.0e4 - l1],
        6.0e-3,
        61645.0,
        Orbit(radius=TABLE1_ORBIT_RADIUS),
        modes,
        name=f"Table 1, l1/l2 = {ratio:.4g}",
    )


def table2_two_body(case: int = 1, segments: int = 20, modes: Modes = Modes(1, 1, 1)) -> TetheredSystem:
    """Table 2's two-body systems (rho 5.76 kg/km, EA 2.8e5 N, R_c = 6657 km) as segmented models.

    Parameters
    ----------
    case
        1: l = 100 km, m1 = 1e5 kg, m2 = 500 kg (with 20 segments and 0.001 kg joints, the paper's
        21-body model); 2 and 3: l = 20 km, m1 held at the centre of mass (infinite), m2 = 576 and
        115.2 kg.
    segments
        Sub-tethers of the one tether (:func:`tethercontrol.system.variants.segmented`).
    modes
        Assumed modes per direction of each segment.

    Returns
    -------
    TetheredSystem
        ``segments + 1`` bodies.
    """
    length, masses = {1: (1.0e5, [1.0e5, 500.0]), 2: (2.0e4, [math.inf, 576.0]), 3: (2.0e4, [math.inf, 115.2])}[case]
    base = chain(masses, [length], 5.76e-3, 2.8e5, Orbit(radius=TABLE2_ORBIT_RADIUS), modes, name=f"Table 2 case {case}")
    return segmented(base, 1, segments) if segments > 1 else base


def table3_ten_probe(modes: Modes = Modes(2, 2, 2)) -> TetheredSystem:
    """Table 3 case 2: m1 = 1e5 kg and ten 500 kg probes; l1 = 55 km, l2..l10 = 5 km.

    Parameters
    ----------
    modes
        Assumed modes per direction of every tether (the paper does not state them; two reproduce
        the table, docs/validation.md).

    Returns
    -------
    TetheredSystem
        Eleven bodies on ten tethers of 5.76 kg/km, EA 2.8e5 N, on a 6,657 km circular orbit.
    """
    return chain(
        [1.0e5] + [500.0] * 10,
        [5.5e4] + [5.0e3] * 9,
        5.76e-3,
        2.8e5,
        Orbit(radius=TABLE2_ORBIT_RADIUS),
        modes,
        name="Table 3 ten-probe",
    )


PRESETS = {
    "tecs": tecs,
    "tecs-damped": lambda: tecs(0.012),
    "tecs-deployment": tecs_deployment,
    "tecs-reeled": tecs_reeled,
    "retrieval": retrieval_two_body,
    "table1-case1": lambda: table1_three_body(1 / 5),
    "table1-case2": lambda: table1_three_body(1 / 3),
    "table1-case3": lambda: table1_three_body(1.0),
    "table2-case1": lambda: table2_two_body(1),
    "table2-case2": lambda: table2_two_body(2),
    "table2-case3": lambda: table2_two_body(3),
    "table3-ten-probe": table3_ten_probe,
}


def resolve_system(name: str | Path, base: Path | None = None, field: str = "system") -> TetheredSystem:
    """The system a name gives, as the command line and sweep files read it: a system file (a path
    that exists or ends in ``.toml``; relative to ``base`` when given) or a preset name
    (:data:`PRESETS`; a file of that name wins). Otherwise a SystemDefinitionError naming ``field``."""
    text = str(name)
    path = Path(text) if base is None else base / text
    if path.exists() or text.endswith(".toml"):
        return load_system(path)
    if text in PRESETS:
        return PRESETS[text]()
    raise SystemDefinitionError(field, f"{text!r} is neither a .toml system file nor a preset ({', '.join(PRESETS)})")
