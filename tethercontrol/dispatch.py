"""``tc.simulate``: one entry point for both models of a system.

``truth=None`` (the default) runs the design model (:func:`tethercontrol.sim.simulator.simulate`,
every argument as documented there). ``truth="beads"`` runs the same call in the bead truth model
(``tethercontrol.truth``): K beads per tether from ``beads=``, else the system's ``[truth] beads``,
else :data:`DEFAULT_BEADS`; a sampled controller (a measured one given its sensors' readings on the
beads, seeded by ``seed``) and thrust ``inputs`` run through
``simulate_beads_controlled``, the rest through ``simulate_beads`` (their own integrator: Verlet
undamped, BDF damped, CVODES Adams at ``rtol``/``atol`` when those are given), with a distributed
``load`` if given. What the bead model cannot run is refused before any work, naming the
argument: a continuous controller, inputs other than thrust, and the design simulator's own options
(``on_slack``, ``chunk``). Actuators (given, else the system's declared ones) act on the thrust
as in the design model (``truth.actuator_law``; an acceleration limit is refused there). The bead
model shows no progress bar (``progress`` is accepted).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping

from tethercontrol import checks
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import ContinuousController
from tethercontrol.sim.result import SimulationResult
from tethercontrol.sim.simulator import simulate as simulate_design

TRUTH_MODELS = ("beads",)
DEFAULT_BEADS = 20
DESIGN_ONLY = ("on_slack", "chunk")  # options of the design simulator the bead model has no use for
PASSED_ON = ("initial", "t_eval", "damped", "rtol", "atol", "max_steps")


def simulate(system, duration, *args, truth: str | None = None, beads=None, load=None, **kwargs) -> SimulationResult:
    """Simulate ``system`` for ``duration`` seconds in the design model or, with ``truth="beads"``, in
    the bead truth model (module docstring), with a distributed ``load`` on the tethers if given
    (``model.distributed_load``); the other arguments are :func:`~tethercontrol.sim.simulator.simulate`'s.

    Returns
    -------
    SimulationResult
        The time histories (a ``BeadResult`` from the bead model, with the bead states).

    Raises
    ------
    InputError
        ``truth`` not one of :data:`TRUTH_MODELS`, ``beads`` without ``truth``, or what the bead model
        cannot run (module docstring), named; and everything the chosen simulator refuses.
    """
    if truth is None:
        if beads is not None:
            raise InputError("beads", 'is the bead model\'s resolution: give it with truth="beads"')
        return simulate_design(system, duration, *args, load=load, **kwargs)
    if truth not in TRUTH_MODELS:
        raise InputError("truth", f"must be one of {TRUTH_MODELS} or None (got {truth!r})")
    given = inspect.signature(simulate_design).bind(system, duration, *args, **kwargs).arguments
    for name in DESIGN_ONLY:
        if name in given:
            raise InputError(name, 'applies to the design model only, not to truth="beads"')
    from tethercontrol.model.plant import model_of
    from tethercontrol.truth.simulate import simulate_beads
    from tethercontrol.truth.thrust import simulate_beads_controlled

    described = model_of(system).system
    lagged = described.actuators if given.get("actuators") is None else given["actuators"]
    declared = described.truth_beads
    count = beads if beads is not None else (declared or DEFAULT_BEADS)
    options = {name: given[name] for name in PASSED_ON if name in given}
    controller, inputs = given.get("controller"), given.get("inputs")
    if isinstance(controller, ContinuousController):
        raise InputError("controller", "the bead model takes a SampledController (zero-order hold), e.g. lqr(..., sample_time=T)")
    if inputs is not None and (not isinstance(inputs, Mapping) or any(not str(n).startswith("thrust_") for n in inputs)):
        raise InputError(
            "inputs",
            f'with truth="beads": a mapping of thrust inputs by name [N], e.g. {{"thrust_2_y": 0.1}} (got {inputs!r:.80})',
        )
    seed = checks.integer(given.get("seed", 0), "seed", 0)  # of a measured controller's sensor noise
    if controller is None and not inputs:
        return simulate_beads(system, duration, count, load=load, **options)
    return simulate_beads_controlled(
        system, duration, count, thrust=inputs, controller=controller, load=load, seed=seed, actuators=lagged, **options
    )
