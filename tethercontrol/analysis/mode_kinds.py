"""Mode kinds: which kind of motion each eigenmode of a linear model is (docs/conventions.md, "Mode kinds").

A mode's **participation** is the share of its displacement field carried by each kind of coordinate,
measured as mean-square displacement along the tether: an angle as the arc s c theta (c the chord
length at the operating point, :func:`chord_lengths`), a length as s dl, the longitudinal amplitudes
through the Gram matrix of X_k = s^(2k-1) (far from orthogonal, so raw amplitudes would mislead), the
transverse ones directly (the sines are orthonormal). The fractions over the kind vocabulary sum to 1.

The **kind** of each mode is then *assigned*, not just read off the largest share: every kind gets
exactly as many modes as it has degrees of freedom (coordinates), and among those assignments the one
with the largest total participation is chosen (a small integer program, ``scipy.optimize.milp``).
A listed oscillatory mode stands for one degree of freedom (a conjugate pair, one member listed); a
real eigenvalue is listed with its partner (an unstable reel length gives +-lambda, a neutral one a
double zero), so a listed real mode counts half. So an N-body chain always has N-1 in-plane
librations, even where a libration and a longitudinal mode are nearly degenerate and both lean the
same way. A mode's tether is the one carrying most of its assigned kind.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol.model import shapes
from tethercontrol.model.coordinates import Coordinates
from tethercontrol.system.definition import TetheredSystem

# Coordinate prefix -> mode kind, in the order of docs/conventions.md's vocabulary.
KINDS = {
    "theta": "in-plane libration",
    "phi": "out-of-plane libration",
    "xi": "longitudinal",
    "eta": "in-plane transverse",
    "nu": "out-of-plane transverse",
    "length": "length",
    "crawler": "length",
}
VOCABULARY = tuple(dict.fromkeys(KINDS.values()))  # each kind once


@dataclass(frozen=True)
class ModeKind:
    """The assigned ``kind``, its dominant ``tether`` (1-based) and the ``participation`` fractions by
    kind (every kind of :data:`VOCABULARY`, summing to 1)."""

    kind: str
    tether: int
    participation: dict[str, float]


@dataclass(frozen=True)
class Eigenmodes:
    """The listed eigenvalues of A [rad/s] (one per conjugate pair, Im > 0, and every real one), sorted
    by imaginary then real part, with their right and left eigenvectors as columns; ``real`` marks the
    real ones (each stands for half a degree of freedom)."""

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    real: np.ndarray


def eigenmodes(a: np.ndarray, rate: float) -> Eigenmodes:
    """Eigen-decomposition of a state matrix ``a`` [1/s]; an eigenvalue whose imaginary part is within
    1e-12 of max(|lambda|, ``rate`` [rad/s]) counts as real."""
    import scipy.linalg  # loaded on first use, like the rest of scipy (import time of the package)

    eigenvalues, left, right = scipy.linalg.eig(a, left=True, right=True)
    tolerance = 1e-12 * max(np.abs(eigenvalues).max(initial=0.0), rate)
    real = np.abs(eigenvalues.imag) <= tolerance
    keep = [k for k in range(len(eigenvalues)) if real[k] or eigenvalues[k].imag > 0]
    keep.sort(key=lambda k: (eigenvalues[k].imag, eigenvalues[k].real))
    return Eigenmodes(eigenvalues[keep], right[:, keep], left[:, keep], real[keep])


@dataclass(frozen=True)
class SecondOrder:
    """The Eq. (30)/(31) model as M dq'' + D dq' + K dq = (inputs), n_q x n_q each [SI]: ``mass`` M,
    ``damping`` D = dR/dqdot, ``stiffness`` K = dR/dq of the residual R = M q'' - f; its state
    matrix is A = [[0, I], [-M^-1 K, -M^-1 D]]. ``products``: M and D again as objects whose ``dot``
    and ``rdot`` give J x and J^T z without reading the n_q x n_q matrices (``FactoredMatrix``), where
    the model keeps them so; None: products with the arrays."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    products: tuple | None = None

    def state_matrix(self, factor: tuple[np.ndarray, bool] | None = None) -> np.ndarray:
        """A (2 n_q x 2 n_q), through M's Cholesky factorisation (``scipy.linalg.cho_factor``; made
        here unless given)."""
        import scipy.linalg

        n = self.mass.shape[0]
        factor = scipy.linalg.cho_factor(self.mass) if factor is None else factor
        lower = [-scipy.linalg.cho_solve(factor, self.stiffness), -scipy.linalg.cho_solve(factor, self.damping)]
        return np.block([[np.zeros((n, n)), np.eye(n)], lower])

    def reproduces(self, a: np.ndarray, tolerance: float = 1e-10) -> bool:
        """Whether ``a`` is this model's state matrix, checked on one fixed random vector v row by
        row: (A v)_1 = v_2 exactly and M (A v)_2 + K v_1 + D v_2 = 0 to ``tolerance`` relative to
        sqrt(M_ii) sum_j sqrt(M_jj) |(A v)_2j| + (|K| |v_1|)_i + (|D| |v_2|)_i, the size of the
        round-off of A's Cholesky solve. A state matrix replaced since (a closed loop A - B K,
        ``dataclasses.replace``) is not, and is solved as it is. Measured on A itself: at most 1.1e-16
        (TECS to 201 bodies); on a closed loop of gain 1e-3 per state unit: 5e-9 and above."""
        return self.mismatch(a) <= tolerance

    def mismatch(self, a: np.ndarray) -> float:
        """The largest relative row residual of :meth:`reproduces` (inf for a matrix of another size)."""
        n = self.mass.shape[0]
        if a.shape != (2 * n, 2 * n):
            return np.inf
        v = np.random.default_rng(0).standard_normal(2 * n)
        av = a @ v
        if not np.array_equal(av[:n], v[n:]):
            return np.inf
        residual = self.mass @ av[n:] + self.stiffness @ v[:n] + self.damping @ v[n:]
        root = np.sqrt(np.abs(np.diag(self.mass)))
        scale = root * (root @ np.abs(av[n:])) + np.abs(self.stiffness) @ np.abs(v[:n]) + np.abs(self.damping) @ np.abs(v[n:])
        return float(np.max(np.abs(residual) / np.maximum(scale, np.finfo(float).tiny)))


def _shift_inverses(system: np.ndarray | SecondOrder, shift: float):
    """(A - shift I)^-1 and (A^T - shift I)^-1 as LinearOperators, from one LU factorisation: of
    A - shift I for a dense A, of P = K + shift D + shift^2 M (n_q x n_q, A never formed) for a
    :class:`SecondOrder`, where with x = [x1; x2], y = [y1; y2]:
    (A - s I) x = y  <=>  P x1 = -(M y2 + (D + s M) y1), x2 = y1 + s x1;
    (A^T - s I) w = y  <=>  P^T z = -(y1 + s y2), w1 = y2 + (D + s M)^T z, w2 = M^T z."""
    import scipy.linalg
    import scipy.sparse.linalg

    if not isinstance(system, SecondOrder):
        size = system.shape[0]
        factor = scipy.linalg.lu_factor(system - shift * np.eye(size))
        forward, backward = (lambda y: scipy.linalg.lu_solve(factor, y)), (lambda y: scipy.linalg.lu_solve(factor, y, trans=1))
    else:
        n = system.mass.shape[0]
        size = 2 * n
        pencil = shift * system.mass  # K + s (D + s M), in place (fresh n_q x n_q arrays cost their first touch)
        pencil += system.damping
        pencil *= shift
        pencil += system.stiffness
        factor = scipy.linalg.lu_factor(pencil, overwrite_a=True)
        if system.products is None:
            mass, damping = system.mass, system.damping
            m_dot, m_rdot, d_dot, d_rdot = mass.__matmul__, mass.T.__matmul__, damping.__matmul__, damping.T.__matmul__
        else:
            (m_dot, m_rdot), (d_dot, d_rdot) = ((m.dot, m.rdot) for m in system.products)

        def forward(y: np.ndarray) -> np.ndarray:  # M y2 + (D + s M) y1 = M (y2 + s y1) + D y1
            x1 = -scipy.linalg.lu_solve(factor, m_dot(y[n:] + shift * y[:n]) + d_dot(y[:n]))
            return np.concatenate([x1, y[:n] + shift * x1])

        def backward(y: np.ndarray) -> np.ndarray:
            z = -scipy.linalg.lu_solve(factor, y[:n] + shift * y[n:], trans=1)
            mz = m_rdot(z)
            return np.concatenate([y[n:] + d_rdot(z) + shift * mz, mz])

    def operator(apply) -> scipy.sparse.linalg.LinearOperator:
        return scipy.sparse.linalg.LinearOperator((size, size), matvec=apply, dtype=float)

    return operator(forward), operator(backward)


def lowest_eigenmodes(system: np.ndarray | SecondOrder, rate: float, count: int) -> Eigenmodes:
    """The ``count`` listed modes nearest zero (lowest |lambda|; a conjugate pair is one mode) of the
    state matrix A [1/s], given densely or by its :class:`SecondOrder` pieces (then A is never formed
    and each step costs n_q x n_q products and solves, not 2 n_q x 2 n_q ones), by shift-invert Arnoldi
    (scipy's ARPACK) on A and A^T for the left eigenvectors, listed as :func:`eigenmodes` lists them.
    The shift sits just off zero, where A may be singular; ``rate`` [rad/s] scales it."""
    import scipy.sparse.linalg

    shift = -1e-6 * rate
    inverse, inverse_transposed = _shift_inverses(system, shift)
    size = inverse.shape[0]
    wanted = min(size - 2, 2 * count + 2)  # both members of every pair, and a margin for a split pair at the edge
    # With a real shift ARPACK works on the inverse alone (A's own product is never asked for).
    unused = scipy.sparse.linalg.LinearOperator((size, size), matvec=_not_needed, dtype=float)
    # A fixed start: ARPACK's own is drawn from a generator that lives on in the process, so the
    # converged digits would depend on how many solves ran before (the same model, different results).
    start = np.random.default_rng(0).standard_normal(size)
    values, right = scipy.sparse.linalg.eigs(unused, k=wanted, sigma=shift, OPinv=inverse, v0=start)
    transposed, left = scipy.sparse.linalg.eigs(unused, k=wanted, sigma=shift, OPinv=inverse_transposed, v0=start)
    tolerance = 1e-12 * max(np.abs(values).max(initial=0.0), rate)
    real = np.abs(values.imag) <= tolerance
    keep = [k for k in np.argsort(np.abs(values)) if real[k] or values[k].imag > 0][:count]
    keep.sort(key=lambda k: (values[k].imag, values[k].real))
    # A^T w = conj(lambda) w for the left eigenvector w of lambda (A real): match each by its eigenvalue.
    partner = [int(np.argmin(np.abs(transposed - np.conj(values[k])))) for k in keep]
    return Eigenmodes(values[keep], right[:, keep], left[:, partner], real[keep])


def _not_needed(x: np.ndarray) -> np.ndarray:
    raise AssertionError("ARPACK asked for A x in real shift-invert mode")


def chord_lengths(coordinates: Coordinates, system: TetheredSystem, q: np.ndarray) -> list[float]:
    """Each tether's chord length [m] at configuration ``q``: its unstretched length (the coordinate
    where the length is a degree of freedom, else the length at t = 0) plus its stretch sum_k xi_j_k."""
    chords = []
    for sl, tether in zip(coordinates.tethers, system.tethers, strict=True):
        if sl.length is not None:
            unstretched = float(q[sl.length])
        elif sl.crawler is not None:  # moved by a crawler
            unstretched = tether.length + sl.crawler_sign * float(q[sl.crawler])
        else:
            unstretched = tether.length
        chords.append(unstretched + float(np.sum(q[list(sl.xi)])))
    return chords


def displacement_weights(
    coordinates: Coordinates, chords: Sequence[float], displacements: np.ndarray
) -> dict[tuple[str, int], np.ndarray]:
    """Mean-square displacement [m^2] of each (coordinate prefix, 1-based tether) group along its
    tether, for every column of ``displacements`` (complex, in q order; one column per mode): each
    weight an array over the columns. ``chords`` are the tethers' chord lengths [m]."""
    d = np.asarray(displacements).reshape(len(coordinates), -1)
    weights: dict[tuple[str, int], np.ndarray] = {}
    for j, (sl, chord) in enumerate(zip(coordinates.tethers, chords, strict=True), start=1):
        weights[("theta", j)] = chord**2 * np.abs(d[sl.theta]) ** 2 / 3.0
        weights[("phi", j)] = chord**2 * np.abs(d[sl.phi]) ** 2 / 3.0
        if sl.length is not None:
            weights[("length", j)] = np.abs(d[sl.length]) ** 2 / 3.0
        if sl.crawler is not None and sl.crawler_sign > 0:  # counted once, with the tether below it
            weights[("crawler", j)] = np.abs(d[sl.crawler]) ** 2 / 3.0
        if sl.xi:
            xi = d[list(sl.xi)]
            weights[("xi", j)] = np.real(np.einsum("im,ij,jm->m", xi.conj(), _longitudinal_gram(len(sl.xi)), xi))
        for prefix, indices in (("eta", sl.eta), ("nu", sl.nu)):
            if indices:
                weights[(prefix, j)] = np.sum(np.abs(d[list(indices)]) ** 2, axis=0)
    return weights


@functools.cache
def _longitudinal_gram(count: int) -> np.ndarray:
    values = shapes.longitudinal(shapes.gauss_legendre_01()[0], count)
    return shapes.gram(values, values)


def degrees_of_freedom(coordinates: Coordinates) -> dict[str, int]:
    """Number of coordinates of each kind."""
    counts = dict.fromkeys(VOCABULARY, 0)
    for name in coordinates.names:
        counts[KINDS[name.split("_")[0]]] += 1
    return counts


def assign(shares: Sequence[dict[str, float]], real: Sequence[bool], dofs: dict[str, int]) -> list[str]:
    """The kind of each mode: every kind k gets modes worth exactly ``dofs[k]`` degrees of freedom (an
    oscillatory mode 1, a real one 1/2), maximising the total participation of the modes in their
    kinds (weighted the same way). Raises ValueError when the modes do not add up to the degrees of
    freedom."""
    import scipy.optimize

    kinds = [k for k in VOCABULARY if dofs.get(k, 0) > 0]
    size = np.array([1 if r else 2 for r in real])  # half degrees of freedom per mode
    if size.sum() != 2 * sum(dofs[k] for k in kinds):
        raise ValueError(f"modes: {size.sum() / 2:g} degrees of freedom listed, the coordinates have {sum(dofs.values())}")
    n, m = len(shares), len(kinds)
    # x[i * m + c] = 1 when mode i is assigned kind c.
    gain = np.array([[size[i] * shares[i][k] for k in kinds] for i in range(n)]).ravel()
    one_kind_each = np.kron(np.eye(n), np.ones(m))
    filled = np.kron(size[None, :], np.eye(m))
    demand = np.array([2 * dofs[k] for k in kinds], float)
    solution = scipy.optimize.milp(
        -gain,
        constraints=[
            scipy.optimize.LinearConstraint(one_kind_each, 1.0, 1.0),
            scipy.optimize.LinearConstraint(filled, demand, demand),
        ],
        integrality=np.ones(n * m),
        bounds=scipy.optimize.Bounds(0.0, 1.0),
    )
    if not solution.success:  # not expected: with every demand even, sizes of 1 and 2 that add up always fit
        raise ValueError(f"modes: no assignment of kinds to modes ({solution.message})")
    chosen = np.round(solution.x).reshape(n, m).argmax(axis=1)
    return [kinds[c] for c in chosen]


def classify(coordinates: Coordinates, chords: Sequence[float], modes: Eigenmodes, *, balanced: bool = True) -> list[ModeKind]:
    """Participation, assigned kind and dominant tether of every listed mode (module docstring);
    ``chords`` are the tethers' chord lengths [m] at the operating point. ``balanced``: the modes are
    all of them, and every kind gets as many as it has degrees of freedom (:func:`assign`); else (a
    subset, e.g. the lowest) each mode gets the kind it participates in most."""
    n_q = len(coordinates)
    every = displacement_weights(coordinates, chords, modes.right[:n_q, :])
    groups = list(every)
    weights = np.array([every[group] for group in groups])  # (group, mode)
    kind_of = np.array([KINDS[prefix] for prefix, _ in groups])
    tether_of = np.array([j for _, j in groups])
    fractions = {kind: weights[kind_of == kind].sum(axis=0) / weights.sum(axis=0) for kind in VOCABULARY}
    shares = [{kind: float(fractions[kind][i]) for kind in VOCABULARY} for i in range(weights.shape[1])]
    if balanced:
        kinds = assign(shares, list(modes.real), degrees_of_freedom(coordinates))
    else:
        kinds = [max(share, key=share.get) for share in shares]
    result = []
    for i, (share, kind) in enumerate(zip(shares, kinds, strict=True)):
        rows = np.flatnonzero(kind_of == kind)  # one group per tether and kind
        result.append(ModeKind(kind, int(tether_of[rows[np.argmax(weights[rows, i])]]), share))
    return result


def eigenvalues_of_kind(
    a: np.ndarray, rate: float, coordinates: Coordinates, system: TetheredSystem, q: np.ndarray, kind: str
) -> list[complex]:
    """The eigenvalues lambda [rad/s] of the modes of state matrix ``a`` (linearised at configuration
    ``q``, SI; ``rate`` the orbital rate [rad/s]) that are assigned ``kind``, by ascending |Im lambda|."""
    modes = eigenmodes(a, rate)
    kinds = classify(coordinates, chord_lengths(coordinates, system, q), modes)
    chosen = [complex(lam) for lam, mk in zip(modes.eigenvalues, kinds, strict=True) if mk.kind == kind]
    return sorted(chosen, key=lambda lam: abs(lam.imag))
