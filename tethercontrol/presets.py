"""The paper's systems as functions (parameters transcribed in ``shared/paper_tables.json``).

* :func:`tecs` — the tether elevator/crawler system of Fig. 2 / Table 4 (4 bodies, 15 DOF).
* :func:`tecs_deployment` — TECS with tether 2 deployed from 1 km to 10 km by Eq. (32) (Figs. 4-5).
* :func:`tecs_reeled` — TECS with all three lengths reel-controlled (inputs for tension control).
* :func:`table1_three_body` — the three-body system of Table 1 (three length ratios).
* :func:`table2_two_body` — the two-body systems of Table 2 (segmented-tether model).
* :func:`table3_ten_probe` — the 10-probe system of Table 3; the single probe is Table 2's first case.
"""

from __future__ import annotations

import dataclasses
import math

from .profiles import PaperEq32
from .system import Body, InitialConditions, Modes, Orbit, Tether, TetheredSystem, chain, segmented

TECS_ORBIT_RADIUS = 6828.0e3  # m (450 km altitude)
TABLE2_ORBIT_RADIUS = 6657.0e3  # m
# Table 1 does not state its orbit; we use Table 2's radius (docs/validation.md discusses the choice).
TABLE1_ORBIT_RADIUS = TABLE2_ORBIT_RADIUS

FIG3_INITIAL = {
    "theta": [0.07, 0.04, 0.04],
    "phi": [0.05, 0.03, 0.03],
    "xi": [64.0, 6.0, 52.0],
    "eta": [10.0, 0.0, 0.0],
    "nu": [0.0, 0.0, 5.0],
}
FIG4_INITIAL = {
    "theta": [0.07, 0.04, 0.04],
    "phi": [0.05, 0.03, 0.03],
    "xi": [64.0, 6.0, 52.0],
    "eta": [50.0, 10.0, 50.0],
    "nu": [10.0, 5.0, 10.0],
}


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

    ``structural_damping_ratio`` 0.012 is the paper's damped case; ``initial`` "fig3" sets the
    initial conditions of Fig. 3, None starts at the equilibrium.
    """
    system = chain(
        masses=[1.0e4, 3.0e5, 5000.0, 1.0e4],
        lengths=[10.5e3, 1.0e3, 9.0e3],
        density=6.0e-3,
        axial_stiffness=61575.2,
        orbit=Orbit(radius=TECS_ORBIT_RADIUS),
        modes=Modes(1, 1, 1),
        name="TECS",
        structural_damping_ratio=structural_damping_ratio,
    )
    names = ["lower platform", "station", "elevator", "upper platform"]
    bodies = tuple(Body(b.mass, n) for b, n in zip(system.bodies, names, strict=False))
    init = _one_mode_initial(FIG3_INITIAL) if initial == "fig3" else InitialConditions()
    return TetheredSystem(bodies, system.tethers, system.orbit, "TECS", structural_damping_ratio, init, 17000.0)


def tecs_deployment(initial: str | None = "fig4") -> TetheredSystem:
    """TECS with tether 2 paid out by the station from 1 km to 10 km in 5,600 s by Eq. (32)."""
    base = tecs(initial=None)
    profile = PaperEq32(final_length=10.0e3, duration=5600.0)
    tethers = list(base.tethers)
    tethers[1] = Tether(1.0e3, 6.0e-3, 61575.2, Modes(1, 1, 1), "prescribed", profile, "lower")
    init = _one_mode_initial(FIG4_INITIAL) if initial == "fig4" else InitialConditions()
    return TetheredSystem(base.bodies, tuple(tethers), base.orbit, "TECS deployment", 0.0, init, 5600.0 + 2 * 5800.0)


def tecs_reeled(initial: str | None = "fig3") -> TetheredSystem:
    """TECS with every tether on a reel at its lower body (``length_control = "tension"``): the reel
    tensions are control inputs and the lengths degrees of freedom (for tension control and LQR)."""
    base = tecs(initial=initial)
    tethers = tuple(dataclasses.replace(t, length_control="tension") for t in base.tethers)
    return dataclasses.replace(base, tethers=tethers, name="TECS (reeled)")


def retrieval_two_body(initial_length: float = 2.0e4) -> TetheredSystem:
    """Table 2's first-case bodies and tether (1e5 kg + 500 kg, 5.76 kg/km, EA 2.8e5 N, 6657 km) at
    ``initial_length`` on a reel at the lower body: the retrieval scenario of examples/retrieval.py."""
    tether = Tether(initial_length, 5.76e-3, 2.8e5, Modes(1, 1, 1), "tension", None, "lower")
    return TetheredSystem(
        (Body(1.0e5, "station"), Body(500.0, "subsatellite")), (tether,), Orbit(radius=TABLE2_ORBIT_RADIUS), "retrieval"
    )


def table1_three_body(ratio: float = 1.0 / 5.0, modes: Modes = Modes(1, 4, 4)) -> TetheredSystem:
    """Table 1: masses 1e5, 5000, 1e4 kg; l1/l2 = ``ratio`` with l1 + l2 = 10 km; rho 6 kg/km, EA 61,645 N."""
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
    """Table 2, case 1..3 (rho 5.76 kg/km, EA 2.8e5 N, R_c = 6657 km), as a ``segments``-segment model.

    Case 1: l = 100 km, m1 = 1e5 kg, m2 = 500 kg (the paper's 21-body model: 20 segments, 0.001 kg
    joints). Cases 2 and 3: l = 20 km, m1 held at the centre of mass (infinite), m2 = 576 / 115.2 kg.
    """
    length, masses = {1: (1.0e5, [1.0e5, 500.0]), 2: (2.0e4, [math.inf, 576.0]), 3: (2.0e4, [math.inf, 115.2])}[case]
    base = chain(masses, [length], 5.76e-3, 2.8e5, Orbit(radius=TABLE2_ORBIT_RADIUS), modes, name=f"Table 2 case {case}")
    return segmented(base, 1, segments) if segments > 1 else base


def table3_ten_probe(modes: Modes = Modes(2, 2, 2)) -> TetheredSystem:
    """Table 3 case 2: m1 = 1e5 kg and ten 500 kg probes; l1 = 55 km, l2..l10 = 5 km."""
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
