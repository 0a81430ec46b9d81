"""Velocity Verlet for the undamped bead chain (tethercontrol.truth.explicit, docs/truth-model.md,
Integration and cost) against CVODES Adams at rtol 1e-12 on the soft dumbbell: the same orbit, the
same first snap, its step plan, its interpreted twin, and the choices it refuses. Tolerances are set
from the measured agreement, the margin stated at each."""

import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.truth import bead_chain, simulate_beads
from tethercontrol.truth.explicit import VERLET_STABILITY, _interpreted, step_plan, verlet
from tethercontrol.truth.integration import chain_right_hand_side
from tethercontrol.truth.simulate import prepared_run

ORBIT = tc.Orbit(radius=7000e3)
PERIOD = 2.0 * math.pi / ORBIT.mean_motion


def soft_dumbbell(damping: float = 0.0) -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (as in test_truth_beads)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT, structural_damping_ratio=damping)


def test_an_orbit_agrees_with_adams():
    """One orbit from theta_1 = 0.1 rad, 4 beads: theta within 1.0e-8 rad and the stretch within
    1.9e-5 m of Adams (Verlet's O(h^2) on the axial oscillation, h omega_max = 0.8); asserted at
    3e-8 rad and 5e-5 m. Verlet's energy error stays bounded: 5.6e-14 of E."""
    times = np.linspace(0.0, PERIOD, 501)
    runs = {
        m: simulate_beads(soft_dumbbell(), PERIOD, beads=4, initial={"theta_1": 0.1}, t_eval=times, method=m)
        for m in ("verlet", "adams")
    }
    verlet_run, adams_run = runs["verlet"], runs["adams"]
    assert np.max(np.abs(verlet_run["theta_1"] - adams_run["theta_1"])) < 3e-8
    assert np.max(np.abs(verlet_run.stretch - adams_run.stretch)) < 5e-5
    energy = verlet_run["energy"]
    assert np.max(np.abs(energy - energy[0])) < 1e-12 * abs(energy[0])
    assert verlet_run.stats["steps"] == step_plan(times, bead_chain(soft_dumbbell(), 4).highest_axial_rate())[0].sum()


def test_the_first_snap_agrees_with_adams():
    """Compressed at 0.5 m/s, the chain goes slack and snaps taut: the first snap of segment 1 peaks
    within 0.38 % of Adams's peak (both sampled every 0.1 s), the O((h omega)^2) of a step at 0.4 of
    the stability limit through the force's kink; asserted 0.5 %. (Later snaps are not compared: the
    slack motion is so sensitive that Adams at rtol 1e-10 and 1e-12 differ by 3.5 m in stretch after
    an orbit.)"""
    initial = {"theta_1": 0.1, "xi_1_1_dot": -0.5}
    times = np.linspace(0.0, 300.0, 3001)
    peaks = []
    for method in ("verlet", "adams"):
        run = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=initial, t_eval=times, refine_snaps=False, method=method)
        peaks.append([snap for snap in run.snap_loads if snap["segment"] == 1][0])
    assert peaks[0]["peak_tension"] == pytest.approx(peaks[1]["peak_tension"], rel=5e-3)
    assert peaks[0]["peak_at"] == pytest.approx(peaks[1]["peak_at"], abs=0.2)


def test_step_plan_takes_the_fewest_equal_steps_under_the_limit():
    rate = 5.0
    limit = VERLET_STABILITY * 2.0 / rate
    times = np.array([0.0, 0.01, 1.0, 1.0 + 1e-9, 7.3])
    steps, h = step_plan(times, rate)
    spans = np.diff(times)
    assert np.all(h <= limit * (1 + 1e-12)) and np.all(steps >= 1)
    assert np.allclose(steps * h, spans, rtol=1e-14)
    several = steps > 1
    assert np.all(spans[several] / (steps[several] - 1) > limit)  # one step fewer would be too long


def test_compiled_loop_is_the_interpreted_steps():
    """The C loop and the same steps through the interpreted Function agree (to the bit here, after
    600 s; asserted to 1e-11 relative, room for a compiler that contracts a * b + c into one FMA)."""
    start = prepared_run(soft_dumbbell(), 600.0, 2, {"theta_1": 0.1}, None, np.linspace(0.0, 600.0, 7))
    rhs = chain_right_hand_side(start.chain)
    p = start.chain.parameters()
    compiled_states, reached = verlet(rhs.name, rhs.key, rhs.build, start.x, p, start.outputs, start.chain.highest_axial_rate())
    steps, h = step_plan(start.outputs, start.chain.highest_axial_rate())
    interpreted_states, count = _interpreted(rhs.build(), start.x, p, steps, h, 0.0)
    assert reached == count == 6
    half = compiled_states.shape[1] // 2
    for block in (slice(0, half), slice(half, None)):  # positions [m], velocities [m/s]
        difference = np.max(np.abs(compiled_states[:, block] - interpreted_states[:, block]))
        assert difference < 1e-11 * np.max(np.abs(compiled_states[:, block]))


def test_what_verlet_cannot_do_is_refused_and_tolerances_choose_adams():
    with pytest.raises(InputError) as error:
        simulate_beads(soft_dumbbell(0.01), 10.0, beads=2, method="verlet")
    assert error.value.field == "method"  # damped: overdamped axial modes
    with pytest.raises(InputError) as error:
        simulate_beads(soft_dumbbell(), 10.0, beads=2, method="verlet", rtol=1e-8)
    assert error.value.field == "rtol"
    chosen = {
        (None, None): "verlet",
        (1e-10, None): "adams",
    }
    start = prepared_run(soft_dumbbell(), 10.0, 2, None, None, None)
    for (rtol, atol), method in chosen.items():
        assert start.integration(None, rtol, atol)["method"] == method
    damped = prepared_run(soft_dumbbell(0.01), 10.0, 2, None, None, None)
    assert damped.integration(None, None, None)["method"] == "bdf"
