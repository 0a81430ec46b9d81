"""Optimal deployment-rate profiles: a CasADi/IPOPT optimal-control problem on the model's own
expressions, replayed in the full flexible model as a tabulated profile.

Built like every family (``tethercontrol.controllers``)::

    solution = tc.controllers.optimal_deployment(system, ["tension_2"], final_length=10e3, duration=5600.0,
                                                 weights={...}, limits=Limits(...))

``inputs``: the reel of the deployed tether, ``tension_j`` (in the OCP model every tether is on a reel).
``weights`` (:data:`~tethercontrol.planning.transcription.OBJECTIVE_WEIGHTS`): ``terminal_libration``,
``integrated_libration``, ``effort``, ``final_time``. ``limits``: ``tension_window`` low side = the tension floor
(default: none), ``reel_rate`` and ``reel_acceleration`` (defaults for the same change dl in T: Eq. (32)'s peak
rate 2 |dl| / T and twice its peak acceleration, 4 pi |dl| / T^2); input bounds, a tension ceiling and a length
excursion are refused. The result, a :class:`DeploymentSolution`, replays as a prescribed length
(``solution.profile()``), or through a reel with ``tc.controllers.rupp(..., profile=solution.profile())``.
The problem (its two models, constraints and objective): docs/tutorials/optimal-deployment.md, "The problem
solved"; its transcription and the alternatives measured: docs/decisions.md, "Optimal deployment: the transcription".
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from tethercontrol.controllers.limits import Limits
from tethercontrol.errors import InputError
from tethercontrol.planning.ocp_model import OcpModel
from tethercontrol.planning.solution import DeploymentSolution, solved
from tethercontrol.planning.transcription import OcpOptions, OcpSettings, check_duration, solve_ocp
from tethercontrol.system.definition import TetheredSystem

MAX_ITERATIONS = 300  # IPOPT's default iteration cap for a deployment


def optimal_deployment(
    system: TetheredSystem,
    inputs: Sequence[str],
    *,
    final_length: float,
    duration: float,
    weights: Mapping[str, float] | None = None,
    limits: Limits | None = None,
    **options: Any,
) -> DeploymentSolution:
    """Solve the deployment OCP (module docstring): one tether from the stationkeeping equilibrium
    at its current length to ``final_length``.

    Parameters
    ----------
    system
        The system; the deployed tether starts at its ``length``.
    inputs
        The reel of the deployed tether, ``["tension_j"]`` (tether j, 1-based).
    final_length
        Unstretched length at the end [m].
    duration
        Deployment time T [s] (with ``free_final_time``, its upper bound by default).
    weights
        Objective weights over :data:`OBJECTIVE_WEIGHTS`: ``terminal_libration``,
        ``integrated_libration``, ``effort``, ``final_time``.
    limits
        ``tension_window`` = (floor, None) [N]: the floor applies to every tension the model reports
        (reel forces, or with ``flexible`` both ends of every tether) at ``samples`` points per interval
        and on both sides of every knot; ``reel_rate`` [m/s] and ``reel_acceleration`` [m/s^2]
        (defaults in the module docstring). Input bounds, a ceiling and a length excursion are refused.
    **options
        How the OCP is transcribed and solved (:class:`~tethercontrol.planning.transcription.OcpOptions`):
        ``intervals`` (28), ``samples`` (4), ``free_final_time``, ``time_bounds``, ``warm_start`` (a
        previous solution, e.g. the reduced optimum; default Eq. (32)), ``flexible`` (optimise on the
        system's modes and damping), ``max_iterations`` (300), ``progress``.

    Returns
    -------
    DeploymentSolution
        The profile at the knots and the OCP model's prediction; ``solution.profile()`` replays it.

    Raises
    ------
    PlanningError
        IPOPT did not solve the problem; ``error.last`` holds the last iterate.
    ValueError
        A bad input name, weight, limit or problem size (the message names it).
    """
    tether = _deployed_tether(system, inputs)
    if not final_length > 0:
        raise ValueError(f"final_length: must be positive (got {final_length})")
    if final_length == system.tethers[tether - 1].length:
        raise ValueError("final_length: equals the tether's initial length; nothing to deploy")
    check_duration(duration)
    transcription = OcpOptions.of("optimal_deployment", MAX_ITERATIONS, options)
    origin = system.tethers[tether - 1].length
    settings = OcpSettings.of("optimal_deployment", weights, limits, final_length - origin, duration)
    began = time.perf_counter()
    ocp = OcpModel(system, {tether: 1.0}, transcription.flexible)
    fields, _ = solve_ocp(ocp, origin, final_length, duration, settings, transcription)
    return solved(DeploymentSolution(**fields, solve_time=time.perf_counter() - began))


def _deployed_tether(system: TetheredSystem, inputs: Sequence[str]) -> int:
    """The tether j of the one reel ``inputs`` names (``tension_j``)."""
    reels = [f"tension_{j}" for j in range(1, system.n_tethers + 1)]
    names = list(inputs)
    if len(names) != 1 or names[0] not in reels:
        raise InputError("inputs", f"optimal_deployment drives one reel, one of {reels} (got {names})")
    return reels.index(names[0]) + 1
