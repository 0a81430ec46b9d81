"""Admissible functions, Eq. (16), and the integrals of their products used by the energies.

X_k(s) = s^(2k-1) (longitudinal), Y_k(s) = Z_k(s) = sqrt(2) sin(k pi s) (transverse), s = x/l in [0, 1].
Every tether integral in the energies is a polynomial in the modal amplitudes whose coefficients are
integrals over s of products of these functions and their derivatives; they are computed once per mode
count with Gauss-Legendre quadrature (exact for the polynomial parts, to round-off for the sines).
"""

from __future__ import annotations

from functools import cache

import numpy as np

QUADRATURE_POINTS = 160


@cache
def gauss_legendre_01(n: int = QUADRATURE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of n-point Gauss-Legendre quadrature on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def longitudinal(s: np.ndarray, count: int) -> np.ndarray:
    """X_k(s), shape (count, len(s))."""
    k = np.arange(1, count + 1)[:, None]
    return np.asarray(s)[None, :] ** (2 * k - 1)


def longitudinal_slope(s: np.ndarray, count: int) -> np.ndarray:
    """dX_k/ds, shape (count, len(s))."""
    k = np.arange(1, count + 1)[:, None]
    return (2 * k - 1) * np.asarray(s)[None, :] ** (2 * k - 2)


def transverse(s: np.ndarray, count: int) -> np.ndarray:
    """Y_k(s) = Z_k(s), shape (count, len(s))."""
    k = np.arange(1, count + 1)[:, None]
    return np.sqrt(2.0) * np.sin(k * np.pi * np.asarray(s)[None, :])


def transverse_slope(s: np.ndarray, count: int) -> np.ndarray:
    """dY_k/ds = dZ_k/ds, shape (count, len(s))."""
    k = np.arange(1, count + 1)[:, None]
    return np.sqrt(2.0) * k * np.pi * np.cos(k * np.pi * np.asarray(s)[None, :])


def integrate(values: np.ndarray) -> np.ndarray:
    """Integral over s in [0, 1] of sampled functions (last axis on the quadrature nodes)."""
    _, w = gauss_legendre_01()
    return values @ w


def gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """G_ij = integral of a_i(s) b_j(s) ds for functions sampled on the quadrature nodes."""
    _, w = gauss_legendre_01()
    return (a * w) @ b.T


def pair_products(values: np.ndarray) -> np.ndarray:
    """All products f_a(s) f_b(s), flattened row-major to shape (count**2, len(s))."""
    return (values[:, None, :] * values[None, :, :]).reshape(-1, values.shape[-1])
