"""Numeric evaluation of CasADi Functions straight into numpy arrays.

``np.array`` of a dense n x n DM costs ~0.15 s at n = 1000 (element by element through Python);
``Function.buffer`` lets CasADi write its outputs into numpy memory instead, at the cost of the
evaluation alone. The Function's outputs are densified first (:func:`densified`), so that each is a
plain column-major block; inputs must be dense (every model input is).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np


def densified(function: ca.Function) -> ca.Function:
    """``function`` with every output dense (structural zeros stored), same inputs."""
    symbols = function.mx_in()
    return ca.Function(function.name(), symbols, [ca.densify(out) for out in function.call(symbols)])


def evaluate(dense: ca.Function, values: Sequence) -> list[np.ndarray]:
    """The outputs of a :func:`densified` Function at numeric ``values`` (numbers, arrays; dense
    inputs), each a 2-D numpy array as ``np.array`` makes of a DM."""
    inputs = [np.array(np.asarray(value, float).ravel(order="F")) for value in values]
    buffer, run = dense.buffer()
    for i, value in enumerate(inputs):
        buffer.set_arg(i, memoryview(value))
    outputs = [np.zeros(dense.nnz_out(i)) for i in range(dense.n_out())]
    for i, out in enumerate(outputs):
        buffer.set_res(i, memoryview(out))
    run()
    return [np.ascontiguousarray(out.reshape(dense.size2_out(i), dense.size1_out(i)).T) for i, out in enumerate(outputs)]
