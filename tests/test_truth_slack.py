"""Slack phases between two outputs (tethercontrol.truth.slack, the Verlet loop's watch in
tethercontrol.truth.chain_kernel): the loop keeps every segment's least strain over each output
interval's steps, and a segment that goes slack and taut again between two outputs is reported as a
slack phase with its snap load. Plant: the soft dumbbell of test_truth_verlet, 4 beads, compressed
at 0.5 m/s so that its segments go slack and snap (as in test_truth_verlet's snap test)."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.truth import simulate_beads
from tethercontrol.truth.chain_kernel import chain_kernel
from tethercontrol.truth.integration import integrate
from tethercontrol.truth.simulate import prepared_run

from .test_truth_verlet import soft_dumbbell

START = {"theta_1": 0.1, "xi_1_1_dot": -0.5}


def _strains(chain, states: np.ndarray) -> np.ndarray:
    """Every segment's strain |d| / L0 - 1 at each state (samples x 6 nodes)."""
    r = states[:, : 3 * chain.n_nodes].reshape(len(states), chain.n_nodes, 3)
    rest = chain.parameters()[6 + chain.n_nodes + chain.n_segments :]
    return np.linalg.norm(np.diff(r, axis=1), axis=2) / rest - 1.0


def _prepared(times):
    start = prepared_run(soft_dumbbell(), float(times[-1]), 4, START, None, times)
    if chain_kernel(start.chain.n_nodes) is None:
        pytest.skip("no C compiler: the loop that watches the strains is the kernel's")
    return start


def test_the_loop_keeps_each_intervals_least_strain():
    """Outputs closer than the step limit (one step an interval): the least strain of each interval
    is the strain at its end, to round-off (measured at most 2.7e-16; bound 1e-14). Outputs 2 s apart
    (13 steps an interval): it is at most the end's, and below zero in some intervals whose ends are
    both taut (the segment went slack and taut again in between)."""
    fine = np.linspace(0.0, 20.0, 201)
    start = _prepared(fine)
    run = integrate(start.chain, start.x, start.outputs, start.chain.parameters(), method="verlet")
    assert run.stats["steps"] == len(fine) - 1
    assert np.abs(run.least_strain - _strains(start.chain, run.states[1:])).max() < 1e-14
    coarse = np.linspace(0.0, 300.0, 151)
    start = _prepared(coarse)
    run = integrate(start.chain, start.x, start.outputs, start.chain.parameters(), method="verlet")
    ends = _strains(start.chain, run.states)
    assert np.all(run.least_strain <= ends[1:] + 1e-15)
    assert ((run.least_strain <= 0.0) & (ends[:-1] > 0.0) & (ends[1:] > 0.0)).any()


def _real_phases_between_outputs(run, times: np.ndarray, **options) -> list[tuple[dict, int, int]]:
    """(phase, output index before it, segment index) of every phase ``run`` reports between two
    outputs, each checked real: taut at both outputs, and re-integrated (``options``) from the run's
    state at the first with outputs 0.01 s apart, the segment's strain goes below zero in between
    (the re-integration's other steps move the end by a little, so only the inside is compared); and
    in the events. At least one."""
    chain, p, found = run.chain, run.chain.parameters(), []
    for phase in (phase for phase in run.snap_loads if phase.get("between_outputs")):
        k = int(np.flatnonzero(times == phase["slack_at"])[0])
        x = np.concatenate([run.positions[k].ravel(), run.velocities[k].ravel()])
        fine = integrate(chain, x, np.linspace(times[k], times[k + 1], 501), p, **options)
        m = int(chain.tether_segments(phase["tether"] - 1)[phase["segment"] - 1])
        assert min(run.segment_tension[k, m], run.segment_tension[k + 1, m]) > 0.0  # taut at both outputs
        assert _strains(chain, fine.states)[1:-1, m].min() < 0.0  # and slack in between
        assert any("between t = " in text and f"segment {phase['segment']}" in text for _, text in run.events)
        found.append((phase, k, m))
    assert found
    return found


def test_a_slack_phase_between_two_outputs_is_reported_and_true():
    """300 s with outputs 5 s apart: every phase reported between two outputs is real (taut at both
    outputs, and re-integrated from the run's state at the first with outputs 0.01 s apart, the
    segment's strain goes below zero in between; the re-integration's other steps move the end by a
    little, so only the inside is compared), is in the events, and its snap load is at least the
    largest sampled tension after it (refined between the outputs)."""
    times = np.linspace(0.0, 300.0, 61)
    run = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=START, t_eval=times)
    for phase, k, m in _real_phases_between_outputs(run, times, method="verlet"):
        later = run.segment_tension[k + 1 :, m]
        assert phase["peak_tension"] >= later[: max(1, int(np.argmax(later <= 0.0)))].max()


def _zero_load(r, v, t, tangent, tether):  # noqa: ARG001 (the load signature)
    return 0.0 * r


def test_casadis_verlet_loop_watches_the_margins_as_the_kernel_does():
    """A chain off the kernel (here: a distributed load of zero, so CasADi's own loop runs the same
    steps) keeps each interval's least slack margin as the kernel keeps its least strain: outputs 2 s
    apart over 40 s, the two agree to 1e-9 (measured ~1e-12: the two codes' round-off)."""
    from tethercontrol.truth.integration import chain_right_hand_side

    times = np.linspace(0.0, 40.0, 21)
    start = _prepared(times)
    p = start.chain.parameters()
    kernel = integrate(start.chain, start.x, start.outputs, p, method="verlet")
    loaded = chain_right_hand_side(start.chain, _zero_load)
    casadi = integrate(start.chain, start.x, start.outputs, p, method="verlet", right_hand_side=loaded)
    assert not loaded.plain and (kernel.least_strain <= 0.0).any()
    assert np.abs(casadi.least_strain - kernel.least_strain).max() < 1e-9


@pytest.mark.parametrize("method", ["adams", "bdf"])
def test_cvodes_reports_a_slack_phase_between_two_outputs(method):
    """CVODES (Adams at rtol 1e-10, and BDF: a damped chain's integrator) integrates each segment's
    compression beside the state: compressed at 0.2 m/s (brief slack phases; 12-13 snaps), over 300 s
    with outputs 5 s apart it reports a phase between two outputs (one each: BDF's quadrature also
    marks the interval after it, which the re-reading drops), each real (taut at both
    outputs, and slack in between when re-integrated from the first with outputs 0.01 s apart) and
    in the events."""
    times = np.linspace(0.0, 300.0, 61)
    start = {"theta_1": 0.1, "xi_1_1_dot": -0.2}
    tolerances = {"method": method, "rtol": 1e-10, "atol": 1e-8}
    run = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=start, t_eval=times, **tolerances)
    assert _real_phases_between_outputs(run, times, **tolerances)


def test_a_controlled_run_reports_the_phases_between_its_outputs():
    """The thrust loop (its integrations cut at every sample) folds each cut's margins into the
    output intervals: with zero thrust the same phases between outputs as the plain run (the same
    physics; the loop's restarts at the samples move the states by round-off)."""
    times = np.linspace(0.0, 300.0, 61)
    plain = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=START, t_eval=times)
    controlled = tc.simulate(soft_dumbbell(), 300.0, START, inputs={"thrust_2_y": 0.0}, truth="beads", beads=4, t_eval=times)
    found = [(p["segment"], p["slack_at"]) for p in controlled.snap_loads if p.get("between_outputs")]
    assert found and found == [(p["segment"], p["slack_at"]) for p in plain.snap_loads if p.get("between_outputs")]
