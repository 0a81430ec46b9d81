"""Controllers for tethercontrol plants: everything that decides an input.

One contract (``tethercontrol.sim.simulator``): a controller names the model inputs it sets
(``controller.input_names``) and returns their absolute values [N]; the simulator holds every other input
at its nominal (stationkeeping-equilibrium) value and adds nothing to what a controller returns.
Continuous controllers are CasADi laws integrated inside the simulator's DAE (their numbers are DAE
parameters, so designs of the same structure share one compiled DAE); sampled ones are numpy, held
by a zero-order hold.

Every family is built the same way: from the linear model or the system, the ``inputs`` by name,
``weights`` (a mapping that overrides the family's documented defaults) and ``limits`` (one
:class:`Limits` type: input bounds by name or kind, tension window, length and reel limits)::

    tc.controllers.lqr(lin, inputs, weights=..., limits=..., sample_time=None)        # linear_quadratic.py
    tc.controllers.mpc(lin, inputs, weights=..., limits=..., sample_time=30.0, horizon=20)  # predictive.py
    tc.controllers.rupp(system, ["tension_1"], profile=..., weights=..., limits=...)  # tension.py
    tc.controllers.libration_feedback(system, ["tension_1"], profile=..., weights=..., limits=...)
    tc.controllers.optimal_deployment(system, ["tension_2"], final_length=..., duration=...,
                                      weights=..., limits=...)                         # deployment.py
    tc.controllers.optimal_transfer(system, ["drive_3"], distance=..., duration=...,
                                    weights=..., limits=...)                           # transfer.py
    tc.controllers.transfer_lqr(system, ["drive_3", "tension_1"], profile=..., weights=..., limits=...)
    tc.controllers.periodic_lqr(orbit, inputs, weights=..., limits=..., samples=120)   # periodic_quadratic.py
    tc.controllers.lqg(lin, inputs, sensors, weights=..., noise=..., limits=...)       # estimation.py
    tc.controllers.with_estimator(sampled_controller, lin, sensors, noise=...)         # output_feedback.py
    tc.controllers.with_ekf(sampled_controller, lin, sensors, noise=...)               # extended_kalman.py
    tc.controllers.sampled(continuous_controller, model, sample_time)                 # held.py

The first four return controllers for ``tc.simulate(..., controller=...)``, and so do
``transfer_lqr`` (simulate its ``controller.model``, the crawler driven) and ``periodic_lqr``, which designs about a periodic solution on an elliptic orbit
(``tc.periodic_orbit``) and returns a sampled controller; the deployment OCP returns a
:class:`~tethercontrol.planning.solution.DeploymentSolution` whose ``profile()`` is replayed
as a prescribed length, or through a reel by ``rupp(..., profile=solution.profile())``; the
transfer OCP a :class:`~tethercontrol.controllers.transfer.TransferSolution`, a crawler's law
(``solution.system(system)`` replays it).
Closed-loop analysis (``analysis.py``): :func:`passive_system` (the open-loop reference, reels
locked), :class:`ClosedLoopComparison`, :func:`closed_loop_linear`, :func:`key_figures` (``sim/metrics.py``).

Names load on first use, so ``tc.controllers`` costs nothing until a family is used (python-control
for LQR and MPC, cvxpy for MPC).
"""

from __future__ import annotations

import importlib

# name -> module that defines it (PEP 562): a submodule, or a module of the package by its full name.
# The families are functions whose names differ from every
# submodule's: importing a submodule binds it as a package attribute, which would hide a function.
_EXPORTS = {
    "Limits": "limits",
    "DEFAULT_LIMITS": "limits",
    "lqr": "linear_quadratic",
    "LQRDesign": "linear_quadratic",
    "NotStabilizableError": "linear_quadratic",
    "mpc": "predictive",
    "rupp": "tension",
    "libration_feedback": "tension",
    "optimal_deployment": "deployment",
    "PlanningError": "tethercontrol.planning.solution",
    "DeploymentError": "tethercontrol.planning.solution",  # PlanningError, by its former name
    "DeploymentSolution": "tethercontrol.planning.solution",
    "optimal_transfer": "transfer",
    "TransferSolution": "transfer",
    "transfer_lqr": "transfer",
    "ClosedLoopComparison": "analysis",
    "closed_loop_linear": "analysis",
    "key_figures": "tethercontrol.sim.metrics",
    "passive_system": "tethercontrol.system.variants",
    "periodic_lqr": "periodic_quadratic",
    "PeriodicLQRDesign": "periodic_quadratic",
    "PeriodicRiccatiError": "periodic_quadratic",
    "lqg": "estimation",
    "LQGDesign": "estimation",
    "LQGController": "estimation",
    "default_process_noise": "estimation",
    "with_estimator": "output_feedback",
    "EstimatorDesign": "output_feedback",
    "EstimatedController": "output_feedback",
    "with_ekf": "extended_kalman",
    "EKFDesign": "extended_kalman",
    "ExtendedKalmanController": "extended_kalman",
    "sampled": "held",
    "HeldLaw": "held",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        module = _EXPORTS[name]
        return getattr(importlib.import_module(module if module.startswith("tethercontrol.") else f".{module}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = sorted(_EXPORTS)
