"""Shared fixtures: models are built once per session (CasADi construction is the slow part)."""

import os

# Tests compile each simulated model's DAE once; -O0 compiles ~4x faster than the default -O1 (and
# runs ~2x slower), which is the better trade for a test suite on a clean machine.
os.environ.setdefault("TETHERCONTROL_OPT", "-O0")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import tethercontrol as tc  # noqa: E402


@pytest.fixture(scope="session")
def tecs_model() -> tc.Model:
    return tc.Model(tc.presets.tecs(initial=None))


@pytest.fixture(scope="session")
def tecs_equilibrium(tecs_model):
    return tc.equilibrium(tecs_model)


def random_state(model: tc.Model, rng: np.random.Generator, eq_vector=None, angle=0.3, elastic=5.0, rate=1e-3):
    """A state near (or around) a reference q: angles ~ angle rad, elastic amplitudes ~ elastic m."""
    base = np.zeros(model.n_q) if eq_vector is None else np.asarray(eq_vector, float)
    q = base.copy()
    qdot = np.zeros(model.n_q)
    for position, name in enumerate(model.coordinate_names):
        kind = name.split("_")[0]
        if kind in ("theta", "phi"):
            q[position] += rng.uniform(-angle, angle)
            qdot[position] = rng.uniform(-rate, rate)
        elif kind == "length":
            qdot[position] = rng.uniform(-1.0, 1.0)
        else:
            q[position] += rng.uniform(-elastic, elastic)
            qdot[position] = rng.uniform(-elastic, elastic) * 1e-2
    return q, qdot
