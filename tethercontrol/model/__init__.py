"""The model layer: one CasADi model per structure, compiled once.

``coordinates`` names the generalised coordinates of a system, ``shapes`` the assumed modes of
Eq. (16), ``tether_templates`` one tether's energies and forces as CasADi Functions, ``assembly``
their sum into the equations of motion M(q) q'' = f(q, q', t, u), ``structured_jacobians`` its
Jacobians (MX, or numpy from O(n_q) pieces), ``numeric`` the evaluation of a Function into numpy
arrays, ``crawler_reduction`` the driven
crawler's coordinate, ``rigid_tension`` the tension of an inextensible tether, ``compiled`` the C
libraries and their cache, ``plant`` the :class:`Model` that binds a system's parameters to them,
``surface`` the altitudes of its bodies and tether points, and ``sample_outputs`` a run's per-sample
Hamiltonian, lengths, stretches, tensions and positions in one (compiled) call.
"""

from tethercontrol.model.plant import Model

__all__ = ["Model"]
