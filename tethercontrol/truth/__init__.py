"""An independent truth model: every tether as a chain of point masses ("beads") joined by
tension-only spring-dampers, every node in the inertial frame under exact inverse-square gravity
(docs/truth-model.md).

* :func:`simulate_beads` integrates it (``tethercontrol.truth.simulate``) and returns a
  ``tc.SimulationResult`` with the design model's libration and stretch columns;
* :func:`bead_equilibrium` and :func:`bead_modes` give its relative equilibrium on a circular
  orbit and the eigenvalues of its linearisation (``tethercontrol.truth.equilibrium``, ``tethercontrol.truth.modes``);
* :func:`bead_chain` is the discretisation itself (``tethercontrol.truth.chain``);
* :func:`simulate_beads_controlled` adds thrust inputs, constant or from a sampled controller on the
  design model's state computed from the beads (``tethercontrol.truth.thrust``, ``.design_state``);
* ``tethercontrol.truth.crosscheck`` puts the two models side by side (``tethercontrol crosscheck``).
"""

from __future__ import annotations

from tethercontrol.truth.chain import BeadChain, bead_chain
from tethercontrol.truth.equilibrium import BeadEquilibrium, bead_equilibrium
from tethercontrol.truth.modes import bead_modes
from tethercontrol.truth.simulate import BeadResult, simulate_beads
from tethercontrol.truth.thrust import simulate_beads_controlled

__all__ = [
    "BeadChain",
    "BeadEquilibrium",
    "BeadResult",
    "bead_chain",
    "bead_equilibrium",
    "bead_modes",
    "simulate_beads",
    "simulate_beads_controlled",
]
