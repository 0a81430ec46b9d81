"""Optimal deployment (controllers/deployment.py): the paper's TECS deployment (tether 2, 1 -> 10 km in
5,600 s) from the equilibrium at 1 km, optimised on the rigid reduced model and replayed in the full
flexible model against Eq. (32)."""

import numpy as np
import pytest

from controllers.deployment import optimize_deployment
from controllers.scenarios import deployment_replays, tecs_one_km


@pytest.fixture(scope="module")
def optimal():
    solution = optimize_deployment(tecs_one_km(), 2, 10.0e3, 5600.0, progress=False)
    return solution, deployment_replays(solution)


def test_optimal_profile_respects_its_limits(optimal):
    solution, _ = optimal
    assert solution.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    # IPOPT stops at its acceptable level (constraint violation below 1e-4): millimetres here.
    assert solution.length[0] == pytest.approx(1.0e3) and solution.length[-1] == pytest.approx(10.0e3, abs=1e-3)
    assert np.abs(solution.rate).max() <= 2 * 9.0e3 / 5600.0 + 1e-9  # no faster than Eq. (32)'s peak


def test_optimal_profile_leaves_a_tenth_of_eq32_residual_libration(optimal):
    _, runs = optimal
    after = {label: run.t > 5600.0 for label, run in runs.items()}
    residual = {label: [np.abs(run[f"theta_{j}"][after[label]]).max() for j in (1, 2, 3)] for label, run in runs.items()}
    for j in (1, 2):  # tethers 2 and 3 (indices 1, 2)
        assert residual["optimal"][j] <= 0.1 * residual["Eq. (32)"][j]
    assert residual["optimal"][0] <= residual["Eq. (32)"][0]
    for run in runs.values():
        assert run.status == "completed" and run.tension_min.min() > 0.0


def test_reduced_model_prediction_agrees_with_the_flexible_replay(optimal):
    """The rigid reduced model ignores stretch and tether vibration: its terminal librations
    (~1e-5 rad) and the replay's (~5e-4 rad) agree to 1e-3 rad, a hundredth of Eq. (32)'s residual."""
    solution, runs = optimal
    replay = runs["optimal"]
    k = np.argmin(np.abs(replay.t - 5600.0))
    for name in ("theta_1", "theta_2", "theta_3", "phi_1", "phi_2", "phi_3"):
        assert abs(replay[name][k] - solution.predicted(name)[-1]) < 1e-3, name
