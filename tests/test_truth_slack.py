"""Slack phases between two outputs (tethercontrol.truth.slack, the Verlet loop's watch in
tethercontrol.truth.chain_kernel): the loop keeps every segment's least strain over each output
interval's steps, and a segment that goes slack and taut again between two outputs is reported as a
slack phase with its snap load. Plant: the soft dumbbell of test_truth_verlet, 4 beads, compressed
at 0.5 m/s so that its segments go slack and snap (as in test_truth_verlet's snap test)."""

import numpy as np
import pytest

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


def test_a_slack_phase_between_two_outputs_is_reported_and_true():
    """300 s with outputs 5 s apart: every phase reported between two outputs is real (taut at both
    outputs, and re-integrated from the run's state at the first with outputs 0.01 s apart, the
    segment's strain goes below zero in between; the re-integration's other steps move the end by a
    little, so only the inside is compared), is in the events, and its snap load is at least the
    largest sampled tension after it (refined between the outputs)."""
    times = np.linspace(0.0, 300.0, 61)
    run = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=START, t_eval=times)
    between = [phase for phase in run.snap_loads if phase.get("between_outputs")]
    assert between
    chain, p = run.chain, run.chain.parameters()
    for phase in between:
        k = int(np.flatnonzero(times == phase["slack_at"])[0])
        x = np.concatenate([run.positions[k].ravel(), run.velocities[k].ravel()])
        fine = integrate(chain, x, np.linspace(times[k], times[k + 1], 501), p, method="verlet")
        m = int(chain.tether_segments(phase["tether"] - 1)[phase["segment"] - 1])
        assert min(run.segment_tension[k, m], run.segment_tension[k + 1, m]) > 0.0  # taut at both outputs
        assert _strains(chain, fine.states)[1:-1, m].min() < 0.0  # and slack in between
        assert any("between t = " in text and f"segment {phase['segment']}" in text for _, text in run.events)
        later = run.segment_tension[k + 1 :, m]
        assert phase["peak_tension"] >= later[: max(1, int(np.argmax(later <= 0.0)))].max()
