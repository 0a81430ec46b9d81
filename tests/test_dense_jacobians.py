"""The residual Jacobians as numpy arrays (``Model.jacobian_arrays``): assembled in numpy from the
structured factors (``Assembly.factored_jacobians``) they equal the MX route's ``residual_jacobians``
to round-off, 1e-14 of each matrix's largest entry (measured 3e-16); a chain of at least
``FACTORED_FROM`` coordinates reaches its equilibrium and linearisation without building the
n_q x n_q MX graph; ``BoundFunction.numeric`` gives np.array of each DM, bit for bit."""

import dataclasses
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.model.plant import FACTORED_FROM
from tethercontrol.model.structured_jacobians import densified

from .conftest import random_state
from .test_parameters import _systems

ROUND_OFF = 1e-14  # of each matrix's largest entry


def _point(model, rng):
    q, qdot = random_state(model, rng)
    for j, sl in enumerate(model.coordinates.tethers):
        if sl.length is not None:
            q[sl.length] = model.system.tethers[j].length * 1.2
    return q, qdot, rng.uniform(-1e-3, 1e-3, model.n_q), rng.uniform(-5.0, 5.0, model.n_u), 400.0, 0.3


def _assert_routes_agree(model, args):
    """Formed, and as products J x and J^T z with a complex vector (to 1e-14 of the largest entry)."""
    matrices = model.functions.assembly.factored_jacobians(model.jacobian_factors.numeric(*args))
    factored = densified(matrices)
    x = np.random.default_rng(2).standard_normal((model.n_q, 2)) @ np.array([1.0, 1.0j])
    for key, reference in zip("qvua", model.residual_jacobians.numeric(*args), strict=True):
        np.testing.assert_allclose(factored[key], reference, rtol=0, atol=ROUND_OFF * np.abs(reference).max())
        if key != "u":
            for product, exact in ((matrices[key].dot(x), reference @ x), (matrices[key].rdot(x), reference.T @ x)):
                np.testing.assert_allclose(product, exact, rtol=0, atol=ROUND_OFF * np.abs(exact).max())


def _held_in_the_middle() -> tc.TetheredSystem:
    """TECS with body 2 held: two coupling groups, a pattern that is not triangular."""
    tecs = tc.presets.tecs(initial=None)
    bodies = list(tecs.bodies)
    bodies[1] = dataclasses.replace(bodies[1], mass=math.inf)
    return dataclasses.replace(tecs, bodies=tuple(bodies), name="TECS, body 2 held")


SYSTEMS = [*_systems(), _held_in_the_middle(), tc.presets.table2_two_body(1, segments=20)]


@pytest.mark.parametrize("system", SYSTEMS, ids=lambda s: s.name)
def test_factored_jacobians_equal_the_mx_ones(system):
    """Reeled, deploying, held-body (at the end, in the middle), elliptic and segmented structures,
    at three random points."""
    model = tc.Model(system)
    rng = np.random.default_rng(11)
    for _ in range(3):
        _assert_routes_agree(model, _point(model, rng))


def test_a_long_chain_never_builds_the_dense_graph():
    """101 bodies (500 coordinates): equilibrium, linearisation and the lowest modes (equal to the
    dense eigenvalues to 1e-9) without the MX Functions of dR/dq (residual_jacobians, static,
    mass_matrix); at the equilibrium the factored Jacobians equal the MX ones."""
    model = tc.Model(tc.presets.table2_two_body(1, segments=100))
    assert model.n_q == FACTORED_FROM
    lin = tc.linearize(model)
    part = tc.modal_analysis(lin, lowest=5)  # ARPACK through the factored products of M and D
    assert lin.second_order.products is not None
    full = np.linalg.eigvals(lin.A) / lin.orbital_rate
    assert all(np.min(np.abs(full - value)) <= 1e-9 * abs(value) for value in part.eigenvalues)
    assert not {"residual_jacobians", "static", "mass_matrix"} & set(vars(model.functions))
    zero = np.zeros(model.n_q)
    point = (lin.state[: model.n_q], zero, zero, lin.inputs, 0.0, 0.0)
    _assert_routes_agree(model, point)
    full, diagonal = model.jacobian_arrays(*point), model.jacobian_arrays(*point, wrt="qva", diagonal=True)
    for key in "qva":  # the diagonals alone (the equilibrium's row scale), measured 2e-16
        np.testing.assert_allclose(diagonal[key], np.diag(full[key]), rtol=0, atol=ROUND_OFF * np.abs(full[key]).max())


def test_numeric_outputs_equal_the_functions_dms():
    for specialise in (False, True):
        model = tc.Model(tc.presets.tecs_reeled(initial=None), specialise=specialise)
        rng = np.random.default_rng(3)
        q, v, a = (1e-3 * rng.standard_normal(model.n_q) for _ in range(3))
        u = rng.standard_normal(model.n_u)
        for name, args in (("residual_jacobians", (q, v, a, u, 30.0, 0.2)), ("static", (q, u)), ("mass_matrix", (q, 0.0))):
            function = getattr(model, name)
            dms = function(*args)
            for fast, dm in zip(function.numeric(*args), dms if isinstance(dms, tuple | list) else [dms], strict=True):
                assert np.array_equal(fast, np.array(dm))
