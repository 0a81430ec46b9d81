"""The forms of a long chain's DAE (``sim/integration.py``, ``sim/newton_matrix.py``): with IDAS's
Newton matrix from the structured Jacobians, the compiled DAE's forward derivative in 64 directions
is the expanded residual's own, for seeds in every input and at two points in turn (its blocks are
kept per point), IDAS's Jacobian blocks equal automatic differentiation of the residual, and a run
through it follows the run without it; the MX form of the DAE (not expanded) runs as the SX form.

Plant: the paper's 100 km probe in 5 segments (6 bodies, 25 coordinates), below the size the
structured matrix is used from and above the size the DAE is expanded up to, which the tests set."""

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.sim import integration, newton_matrix
from tethercontrol.sim.simulator import _setup


@pytest.fixture(scope="module")
def probe():
    return tc.Model(tc.presets.table2_two_body(1, segments=5))


@pytest.fixture
def structured(monkeypatch):
    monkeypatch.setattr(newton_matrix, "STRUCTURED_FROM", 1)


def _reference(model: tc.Model, dae: ca.Function) -> tuple[ca.Function, ca.Function]:
    """The DAE (t, x, z, p, u) -> (ode, alg) from the expanded residual, and its (d alg/dx, d alg/dz)
    by automatic differentiation."""
    n = model.n_q
    t, x, z, p, u = (ca.SX.sym(name, dae.sparsity_in(i)) for i, name in enumerate(dae.name_in()))
    residual = model.functions.expanded("residual")(x[:n], x[n:], z, u, t, p[0], p[1:])
    inputs = [t, x, z, p, u]
    return (
        ca.Function("reference", inputs, [ca.vertcat(x[n:], z), residual]),
        ca.Function("exact", inputs, [ca.jacobian(residual, x), ca.jacobian(residual, z)]),
    )


def _relative(a, b) -> float:
    return float(np.abs(np.array(a) - np.array(b)).max() / np.abs(np.array(b)).max())


@pytest.mark.parametrize("directions", [64, 48, 1])
def test_the_forward_derivative_and_the_jacobian_are_the_residuals_own(probe, structured, directions):
    """At two random points, one after the other: the forward derivative in 64 directions, in 48
    (not a power of two: CasADi maps the library's fwd1 over them) and in 1, with random seeds in t,
    x, z, p and u (the t, p, u parts through the exact derivative) matches the expanded residual's
    (measured 4.2e-16 and 4.7e-16 relative; bound 1e-13, round-off of another summation order), and
    IDAS's blocks d alg/dx, d alg/dz match its Jacobian (measured 2.1e-16 and 4.6e-16; bound 1e-13),
    as do those the library gives IDAS by name (``jacF``; d ode/d[x; z] = [[0, I, 0], [0, 0, I]]
    exactly)."""
    dae = integration.dae_function(probe, None, ()).compiled
    reference, exact = _reference(probe, dae)
    forward, forward_reference = dae.forward(directions), reference.forward(directions)
    blocks = dae.factory("newton", dae.name_in(), ["jac:alg:x", "jac:alg:z"])
    # the library's own blocks, by the name IDAS asks for them (found there, CasADi builds nothing)
    library = dae.factory("jacF", dae.name_in(), ["jac:ode:x", "jac:alg:x", "jac:ode:z", "jac:alg:z"])
    setup, rng = _setup(probe, None, None, None), np.random.default_rng(0)
    for _ in range(2):
        point = [
            rng.uniform(0.0, 100.0),
            setup.x0 + 1e-3 * rng.standard_normal(setup.x0.size),
            rng.standard_normal(probe.n_q),
            np.concatenate([[rng.uniform(0.0, 1.0)], probe.p]),
            setup.inputs + rng.standard_normal(probe.n_u),
        ]
        seeds = [rng.standard_normal((dae.size1_in(i), directions)) for i in range(5)]
        outputs = dae(*point)
        got = forward(*point, *outputs, *seeds)
        expected = forward_reference(*point, *outputs[:2], *seeds)
        assert _relative(got[0], expected[0]) < 1e-13 and _relative(got[1], expected[1]) < 1e-13
        for block, value in zip(blocks(*point), exact(*point), strict=True):
            assert _relative(block, value) < 1e-13
        ode_x, alg_x, ode_z, alg_z = (np.array(block) for block in library(*point))
        np.testing.assert_array_equal(np.hstack([ode_x, ode_z]), np.eye(2 * probe.n_q, 3 * probe.n_q, probe.n_q))
        assert _relative(alg_x, exact(*point)[0]) < 1e-13 and _relative(alg_z, exact(*point)[1]) < 1e-13


def _librating_runs(probe, monkeypatch, module, name, values, duration, outputs) -> list[tc.SimulationResult]:
    """Runs from 0.02 rad in every segment's theta, one per value of ``module.name``."""
    at_rest = tc.equilibrium(probe).q
    initial = {f"theta_{j}": at_rest[f"theta_{j}"] + 0.02 for j in range(1, 6)}
    runs = []
    for value in values:
        monkeypatch.setattr(module, name, value)
        runs.append(tc.simulate(probe, duration, initial, t_eval=np.linspace(0.0, duration, outputs), progress=False))
    return runs


def _largest_difference(runs, names) -> float:
    return max(np.abs(runs[0][name] - runs[1][name]).max() for name in names)


def test_a_run_through_it_follows_the_run_without_it(probe, monkeypatch):
    """One orbit from 0.02 rad in every segment: the librations with and without the structured
    matrix agree to 9.5e-13 rad (measured; bound 1e-9, a tenth of the runs' tolerance 1e-8), in no
    more steps than without it (10,077 against 11,464; bound 10 % more). IDAS keeps a Jacobian for
    hundreds of steps (25 setups in the orbit), so the step count follows the round-off of the matrix
    it keeps: 11,597 when the last 11 columns came from CasADi's forward derivative."""
    orbit = 2.0 * np.pi / probe.system.orbit.mean_motion
    runs = _librating_runs(probe, monkeypatch, newton_matrix, "STRUCTURED_FROM", (10**9, 1), orbit, 201)
    difference = _largest_difference(runs, [f"{k}_{j}" for k in ("theta", "phi") for j in range(1, 6)])
    assert difference < 1e-9, difference
    assert runs[1].stats["steps"] < 1.1 * runs[0].stats["steps"]


def test_the_mx_form_of_the_dae_runs_as_the_expanded_form(probe, monkeypatch):
    """A tenth of an orbit from 0.02 rad in every segment with the DAE compiled from its MX form
    (the templates as functions) and from its expanded SX form: the same steps (1,268), the same
    librations (measured: bit for bit, as both evaluate the same operations; bound 1e-12 rad)."""
    duration = 0.2 * np.pi / probe.system.orbit.mean_motion
    runs = _librating_runs(probe, monkeypatch, integration, "EXPANDED_UP_TO", (10**9, 0), duration, 51)
    assert runs[0].stats["steps"] == runs[1].stats["steps"]
    assert _largest_difference(runs, [f"theta_{j}" for j in range(1, 6)]) < 1e-12


@pytest.mark.slow
def test_the_21_body_probe_librates_through_it_as_through_the_dense_route(monkeypatch):
    """The 21-body probe (100 coordinates, above STRUCTURED_FROM), one orbit from 0.02 rad in every
    segment's theta, with and without the structured matrix: every theta and phi agrees to 5.6e-12
    rad, 2.8e-10 of the 0.02 rad start (measured; bound 1e-9 relative). The elastic coordinates
    differ at the integrator's tolerance, not the matrix's (the runs take 51,556 and 52,786 steps):
    4.6e-8 of the longitudinal amplitudes' peak, 4.3e-7 of the in-plane transverse ones'."""
    probe = tc.Model(tc.presets.table2_two_body(1, segments=20))
    at_rest = tc.equilibrium(probe).q
    initial = {f"theta_{j}": at_rest[f"theta_{j}"] + 0.02 for j in range(1, 21)}
    orbit = 2.0 * np.pi / probe.system.orbit.mean_motion
    runs = []
    for value in (10**9, newton_matrix.STRUCTURED_FROM):
        monkeypatch.setattr(newton_matrix, "STRUCTURED_FROM", value)
        runs.append(tc.simulate(probe, orbit, initial, t_eval=np.linspace(0.0, orbit, 201), progress=False))
    assert _largest_difference(runs, [f"{k}_{j}" for k in ("theta", "phi") for j in range(1, 21)]) < 1e-9 * 0.02
